"""Fusion of the windows several stations found: one window per pane.

Input: per scan, its index and its :class:`~glasscore.result.Window` list, all in the
project's one frame (an E57's posed scans, or scans registered to each other). Output:
a :class:`FusedWindow` list, one per pane, each with the scans it was seen from.

Two windows of different scans are the same pane when

- their planes agree: normals within ``MAX_ANGLE_DEG`` of each other or of each other's
  opposite (a glass wall between two rooms is seen from both sides), and each centre
  within ``MAX_PLANE_OFFSET_M`` of the other's plane;
- their rectangles overlap in that plane by at least ``MIN_IOU`` (intersection over
  union). Two stations cut one pane differently (an occluder in front of one of them, a
  grazing view from the other), so this is looser than the 0.5 of the evaluation.

Windows of one scan are never joined: a station reports a pane once. Groups grow around
seeds, not along chains: with many stations, views that span two panes (a mullion one
station missed) would link every pane of a wall into one group. The seeds are the
*typical* views: those that the most views of other scans agree with at IoU
``AGREE_IOU`` (ties: the heavier first). In that order, each view joins the group whose
seed it matches best (the relation above, with the seed) and that has no view of its
scan yet, or else seeds a group of its own.

A group whose seed lies ``FRAGMENT_INSIDE`` (80 %) inside a bigger group's seed is a
fragment of that pane (a station saw only its top strip) and joins that group, where
the two have no scan in common: two panes never overlap in one plane.

A group's rectangle is refined from all its views: each edge (left, right, bottom, top
in the plane of the heaviest view) is the weighted median of the views' edges, the weight
of a view being its ``n_points`` times its kind confidence (0.5 where none is given). Its
kind is the kind of the greatest total weight; its confidence is that weight's share of
the group's; its basis is that of its heaviest view of that kind, and its features, the
heaviest view's, with ``views`` added. A window seen from one station keeps that view.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from glasscore.geometry import weighted_median
from glasscore.result import Window

MAX_ANGLE_DEG = 10.0
MAX_PLANE_OFFSET_M = 0.15
MIN_IOU = 0.3
#: Two views agree on a pane at this IoU: the evaluation's match.
AGREE_IOU = 0.5
#: A group whose seed lies this much inside a bigger group's seed is a fragment of it.
FRAGMENT_INSIDE = 0.8


@dataclass(frozen=True)
class FusedWindow:
    """One pane: its fused window, the scan indices it was seen from (ascending) and its
    views as ``(scan index, window id in that scan)`` pairs, the heaviest view (whose
    candidate the fused window keeps) first."""

    window: Window
    seen_from: tuple[int, ...]
    views: tuple[tuple[int, int], ...] = ()


def _weight(w: Window) -> float:
    conf = w.kind_confidence if w.kind_confidence is not None else 0.5
    return max(w.n_points, 1) * conf


def _axes(w: Window) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The window's in-plane axes: horizontal ``u`` (along the bottom edge) and ``v``."""
    u = w.corners[1] - w.corners[0]
    u = u / max(float(np.linalg.norm(u)), 1e-12)
    v = w.corners[3] - w.corners[0]
    v = v - (v @ u) * u
    return u, v / max(float(np.linalg.norm(v)), 1e-12)


def _extent(w: Window, origin: NDArray[np.float64], u: NDArray[np.float64],
            v: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """``(u0, u1, v0, v1)`` of the window's corners in the frame ``origin, u, v``."""
    rel = w.corners - origin
    cu, cv = rel @ u, rel @ v
    return float(cu.min()), float(cu.max()), float(cv.min()), float(cv.max())


def _overlap(a: Window, b: Window, /) -> tuple[float, float, float] | None:
    """``(intersection, area of a, area of b)`` of two windows' rectangles in ``a``'s
    plane, or None where their planes do not agree (see the module docstring)."""
    if abs(float(a.normal @ b.normal)) < np.cos(np.radians(MAX_ANGLE_DEG)):
        return None
    if (abs(float((b.center - a.center) @ a.normal)) > MAX_PLANE_OFFSET_M
            or abs(float((a.center - b.center) @ b.normal)) > MAX_PLANE_OFFSET_M):
        return None
    u, v = _axes(a)
    ea, eb = _extent(a, a.center, u, v), _extent(b, a.center, u, v)
    iu = max(0.0, min(ea[1], eb[1]) - max(ea[0], eb[0]))
    iv = max(0.0, min(ea[3], eb[3]) - max(ea[2], eb[2]))
    return (iu * iv, (ea[1] - ea[0]) * (ea[3] - ea[2]), (eb[1] - eb[0]) * (eb[3] - eb[2]))


def pane_iou(a: Window, b: Window, /) -> float:
    """The IoU of two windows' rectangles in ``a``'s plane, or 0 where their planes do
    not agree (see the module docstring)."""
    ov = _overlap(a, b)
    if ov is None:
        return 0.0
    inter, area_a, area_b = ov
    union = area_a + area_b - inter
    return inter / union if union > 0 else 0.0


def same_pane(a: Window, b: Window, /) -> bool:
    """Whether two windows (of different scans) are views of one pane; see the module
    docstring."""
    return pane_iou(a, b) >= MIN_IOU


def fuse_windows(per_scan: Sequence[tuple[int, Sequence[Window]]], /) -> list[FusedWindow]:
    """One :class:`FusedWindow` per pane from the windows of several scans; see the
    module docstring. ``per_scan`` holds ``(scan index, windows)`` pairs. The fused
    windows are numbered 1.. in the order of their first view."""
    views = [(scan, w) for scan, ws in per_scan for w in ws]
    # Only views whose centres are closer than the largest diagonal can overlap: a
    # k-d tree gives those pairs (a building of hundreds of stations has thousands of
    # views, and all pairs would be millions).
    iou: dict[tuple[int, int], float] = {}
    if len(views) > 1:
        from scipy.spatial import cKDTree

        centres = np.array([w.center for _, w in views])
        reach = max(float(np.hypot(w.width_m, w.height_m)) for _, w in views)
        for i, j in cKDTree(centres).query_pairs(reach + MAX_PLANE_OFFSET_M):
            if views[i][0] != views[j][0]:
                v = pane_iou(views[i][1], views[j][1])
                if v >= MIN_IOU:
                    iou[(i, j)] = iou[(j, i)] = v
    support = np.zeros(len(views), dtype=np.int64)
    for (i, _j), v in iou.items():
        if v >= AGREE_IOU:
            support[i] += 1
    order = sorted(range(len(views)), key=lambda i: (-support[i], -_weight(views[i][1]), i))
    seeds: list[int] = []
    members_of: dict[int, list[int]] = {}
    scans_of: dict[int, set[int]] = {}
    for i in order:
        scan = views[i][0]
        best, best_v = None, 0.0
        for seed in seeds:
            v = iou.get((i, seed), 0.0)
            if v > best_v and scan not in scans_of[seed]:
                best, best_v = seed, v
        if best is None:
            seeds.append(i)
            members_of[i], scans_of[i] = [i], {scan}
        else:
            members_of[best].append(i)
            scans_of[best].add(scan)
    groups = _absorb_fragments({seed: sorted(m) for seed, m in members_of.items()}, views)
    out = []
    for k, members in enumerate(sorted(groups.values(), key=min), start=1):
        heaviest_first = sorted(members, key=lambda i: -_weight(views[i][1]))
        out.append(FusedWindow(window=_fused([views[i][1] for i in members], k),
                               seen_from=tuple(sorted({views[i][0] for i in members})),
                               views=tuple((views[i][0], views[i][1].id)
                                           for i in heaviest_first)))
    return out


def contained_share(a: Window, b: Window, /) -> float:
    """The share of ``b``'s rectangle that lies inside ``a``'s, in ``a``'s plane (0 where
    their planes do not agree)."""
    ov = _overlap(a, b)
    if ov is None or ov[2] <= 0:
        return 0.0
    return ov[0] / ov[2]


def _absorb_fragments(groups: dict[int, list[int]], views: list[tuple[int, Window]]
                      ) -> dict[int, list[int]]:
    """Join a group whose seed lies ``FRAGMENT_INSIDE`` within another, bigger group's
    seed into it, where the two share no scan. Two panes never overlap in one plane, so
    a view inside another is a fragment of that pane (a station that saw only its top
    strip), not a pane of its own; its IoU with the whole is too low for the grouping
    to join them."""
    def area(i: int) -> float:
        return views[i][1].width_m * views[i][1].height_m

    seeds = sorted(groups, key=lambda i: -area(i))
    scans = {seed: {views[i][0] for i in m} for seed, m in groups.items()}
    into: dict[int, int] = {}
    for k, small in enumerate(seeds):
        for big in seeds[:k]:
            if big in into or scans[big] & scans[small]:
                continue  # windows of one scan are never joined
            if contained_share(views[big][1], views[small][1]) >= FRAGMENT_INSIDE:
                scans[big] |= scans[small]
                into[small] = big
                break
    out = {seed: list(m) for seed, m in groups.items() if seed not in into}
    for small, big in into.items():
        out[big] = sorted(out[big] + groups[small])
    return out


def _fused(ws: list[Window], wid: int) -> Window:
    weights = np.array([_weight(w) for w in ws])
    best = ws[int(np.argmax(weights))]
    totals: dict[str, float] = {}
    for w, wt in zip(ws, weights, strict=True):
        totals[w.kind] = totals.get(w.kind, 0.0) + float(wt)
    kind = max(totals, key=lambda k: totals[k])
    of_kind = [w for w in ws if w.kind == kind]
    basis_from = max(of_kind, key=_weight)
    confidence = totals[kind] / float(weights.sum())
    if len(ws) == 1:
        return replace(best, id=wid)
    u, v = _axes(best)
    n = best.normal
    ext = np.array([_extent(w, best.center, u, v) for w in ws])
    u0, u1, v0, v1 = (weighted_median(ext[:, i], weights) for i in range(4))
    # The plane: the views' centres, weighted, projected on the heaviest view's normal.
    depth = float(np.average([(w.center - best.center) @ n for w in ws], weights=weights))
    origin = best.center + depth * n
    corners = np.array([origin + u * u0 + v * v0, origin + u * u1 + v * v0,
                        origin + u * u1 + v * v1, origin + u * u0 + v * v1])
    features = {**best.features, "views": float(len(ws))}
    return Window(id=wid, candidate_id=best.candidate_id,
                  score=float(max(w.score for w in ws)), kind=kind, corners=corners,
                  center=corners.mean(axis=0), normal=n.copy(), width_m=u1 - u0,
                  height_m=v1 - v0, n_points=int(sum(w.n_points for w in ws)),
                  features=features,
                  kind_confidence=(float(max(confidence, 0.5))
                                   if any(w.kind_confidence is not None for w in ws) else None),
                  kind_basis=basis_from.kind_basis)


#: A mobile run's pane is seen again and again as the sensor passes; a fragment (a strip
#: of a pane one slice cut off, a moment's through-view) is not. A fused window is kept
#: when at least this share of the slices that had it in view saw it.
MIN_SEEN_SHARE = 0.25
#: ... "in view": its centre in front of the slice's sensor (the side its normal faces),
#: at no more than this incidence, and no farther than the 95th percentile of the
#: distances at which the run's views were found.
MAX_VIEW_INCIDENCE_DEG = 60.0


def drop_transient(fused: Sequence[FusedWindow], positions: dict[int, NDArray[np.float64]],
                   /) -> list[FusedWindow]:
    """The fused windows of a mobile run without the transient ones (see
    :data:`MIN_SEEN_SHARE`), renumbered 1.. in order. ``positions`` holds each slice's
    sensor position by scan index."""
    if not fused or len(positions) < 2:
        return list(fused)
    ids = np.array(sorted(positions))
    where = np.array([positions[i] for i in ids])
    dists = [float(np.linalg.norm(f.window.center - positions[s]))
             for f in fused for s in f.seen_from if s in positions]
    reach = float(np.percentile(dists, 95)) if dists else float("inf")
    cos_max = float(np.cos(np.radians(MAX_VIEW_INCIDENCE_DEG)))
    kept = []
    for f in fused:
        rel = where - f.window.center
        r = np.linalg.norm(rel, axis=1)
        cos = (rel @ f.window.normal) / np.maximum(r, 1e-9)
        in_view = np.count_nonzero((np.abs(cos) >= cos_max) & (r <= reach))
        if in_view == 0 or len(f.seen_from) >= MIN_SEEN_SHARE * in_view:
            kept.append(f)
    return [replace(f, window=replace(f.window, id=k)) for k, f in enumerate(kept, start=1)]
