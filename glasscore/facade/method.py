"""The scanner-free method's stages in order, from the points to the windows.

Input: the points (N, 3), metres, and optionally their intensity (N,). Output
(:func:`detect_facade`): the windows, their points, the candidates (one per box), the
images of the wall with the most windows, and facts; or all of it as a
:class:`~glasscore.result.DetectionResult` whose ``scanner`` is None
(:func:`detect_without_scanner`).

Stages: :mod:`~glasscore.facade.walls` -> per wall :mod:`~glasscore.facade.grid` and
:mod:`~glasscore.facade.regions` -> per box :mod:`~glasscore.facade.kinds`, then one
window where two walls found the same.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import cv2
import numpy as np
from numpy.typing import NDArray

from glasscore.facade.grid import _Grid, _wall_grid
from glasscore.facade.kinds import _judge, _members, _suppress
from glasscore.facade.regions import _Box, _regions
from glasscore.facade.walls import find_facade_walls
from glasscore.params import FacadeParams
from glasscore.result import Candidate, DetectionResult, Window

log = logging.getLogger("glasscore.facade")  # the package's name, as its messages always had


def detect_facade(points: NDArray[np.float64], /, *, params: FacadeParams,
                  intensity: NDArray[np.floating] | None = None,
                  report: Callable[[float], None] | None = None,
                  ) -> tuple[list[Window], list[NDArray[np.int64]], list[Candidate],
                             dict[str, NDArray[np.generic]], dict[str, float]]:
    """Windows, their points, the candidates, images of the wall with the most windows,
    and facts (``walls``, ``cell_m`` of that wall's grid)."""
    p = params
    rep = report or (lambda f: None)
    walls = find_facade_walls(points, p)
    log.info("%d wall planes", len(walls))
    rep(0.3)
    grids: list[_Grid] = []
    boxes: list[_Box] = []
    for i, w in enumerate(walls):
        g = _wall_grid(points, intensity, w, p)
        if g is None:
            continue
        grids.append(g)
        boxes.extend(_regions(g, p, len(grids) - 1))
        rep(0.3 + 0.6 * (i + 1) / max(len(walls), 1))
    windows: list[Window] = []
    members: list[NDArray[np.int64]] = []
    candidates: list[Candidate] = []
    for b in boxes:
        g = grids[b.wall_index]
        ok, reason, kind, conf, feats = _judge(g, b, p)
        cid = len(candidates) + 1
        candidates.append(Candidate(
            id=cid, accepted=ok,
            polygon_px=[[b.c0, b.r0], [b.c1, b.r0], [b.c1, b.r1], [b.c0, b.r1]],
            bbox_px=(b.c0, b.r0, b.c1, b.r1), corner_angles_deg=[90.0] * 4, reason=reason))
        if not ok:
            continue
        w = g.wall
        ua = w.u_range[0] + b.c0 * g.cell
        ub = w.u_range[0] + (b.c1 + 1) * g.cell
        za = w.z_range[0] + b.r0 * g.cell
        zb = w.z_range[0] + (b.r1 + 1) * g.cell
        depth = feats["depth_m"] if np.isfinite(feats["depth_m"]) else 0.0
        depth = float(np.clip(depth, 0.0, p.recess_max_m))
        on = w.normal * (w.c - depth)  # a point of the pane's plane
        t = w.u_axis
        base = on - t * float(on @ t)
        base[2] = 0.0
        corners = np.array([base + t * ua + [0, 0, za], base + t * ub + [0, 0, za],
                            base + t * ub + [0, 0, zb], base + t * ua + [0, 0, zb]])
        score = float(np.clip(0.5 * b.fill + 0.5 * b.frame, 0.0, 1.0))
        idx = _members(points, g, ua, ub, za, zb, p)
        windows.append(Window(
            id=len(windows) + 1, candidate_id=cid, score=score, kind=kind,
            corners=corners, center=corners.mean(axis=0), normal=w.normal.copy(),
            width_m=ub - ua, height_m=zb - za, n_points=len(idx), features=feats,
            kind_confidence=conf, kind_basis=("recess_surface", "through", "dim")))
        members.append(idx)
    windows, members = _suppress(windows, members)
    # the images show the wall with the most windows
    counts = [sum(1 for b, c in zip(boxes, candidates, strict=True)
                  if c.accepted and b.wall_index == i) for i in range(len(grids))]
    shown = int(np.argmax(counts)) if grids else 0
    images = _images(grids[shown], shown, boxes, candidates) if grids else {}
    facts = {"walls": float(len(walls)), "cell_m": grids[shown].cell if grids else 0.0}
    rep(1.0)
    return windows, members, candidates, images, facts


def _images(g: _Grid, index: int, boxes: list[_Box], candidates: list[Candidate]
            ) -> dict[str, NDArray[np.generic]]:
    """Wall ``index``'s grid as images, top row up: depth behind the plane (in place of
    the variance), wall cells, and the boxes (accepted green, rejected yellow)."""
    depth = np.nan_to_num(g.surface, nan=0.0)[::-1].astype(np.float32)
    d8 = np.clip(depth / max(float(np.nanmax(depth)) if depth.size else 1.0, 1e-6) * 255,
                 0, 255).astype(np.uint8)
    wall8 = np.where(g.is_wall[::-1], 255, 0).astype(np.uint8)
    gap8 = np.where(~g.is_wall[::-1], 255, 0).astype(np.uint8)
    colour = cv2.cvtColor(wall8 // 2, cv2.COLOR_GRAY2BGR)
    nz = g.shape[0]
    for b, c in zip(boxes, candidates, strict=False):
        if b.wall_index != index:
            continue
        col = (0, 255, 0) if c.accepted else (0, 255, 255)
        cv2.rectangle(colour, (b.c0, nz - 1 - b.r1), (b.c1, nz - 1 - b.r0), col, 1)
    return {"variance": np.maximum(depth, 0.0), "variance8": d8, "clahe": wall8,
            "edges": gap8, "contours": colour}


def detect_without_scanner(points: NDArray[np.float64], /, *, params: FacadeParams,
                           intensity: NDArray[np.floating] | None = None,
                           report: Callable[[float], None] | None = None) -> DetectionResult:
    """:func:`detect_facade` as a :class:`DetectionResult` (``scanner`` None)."""
    n = len(points)
    finite = np.all(np.isfinite(points), axis=1)
    idx_map = np.flatnonzero(finite)
    pts = points[finite] if not finite.all() else points
    inten = None
    if intensity is not None:
        inten = np.asarray(intensity)[finite] if not finite.all() else np.asarray(intensity)
    windows, members, candidates, images, facts = detect_facade(
        pts, params=params, intensity=inten, report=report)
    window_id = np.zeros(n, dtype=np.int32)
    score = np.zeros(n, dtype=np.float32)
    candidate_id = np.zeros(n, dtype=np.int32)
    for w, m in sorted(zip(windows, members, strict=True), key=lambda t: t[0].score):
        rows = idx_map[m]
        window_id[rows] = w.id
        score[rows] = np.float32(w.score)
        candidate_id[rows] = w.candidate_id
    if not images:
        empty = np.zeros((1, 1), dtype=np.uint8)
        images = {"variance": np.zeros((1, 1), np.float32), "variance8": empty,
                  "clahe": empty, "edges": empty,
                  "contours": np.zeros((1, 1, 3), dtype=np.uint8)}
    h, w_ = images["variance8"].shape[:2]
    return DetectionResult(
        scanner=None, deg_per_px=0.0, image_shape=(int(h), int(w_)), candidates=candidates,
        windows=windows, window_id=window_id, candidate_id=candidate_id, score=score,
        images=images, timings_s={}, n_points=n,
        tests_not_run=("rays",), cell_m=facts["cell_m"])
