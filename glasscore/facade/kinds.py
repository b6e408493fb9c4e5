"""Kind stage of the scanner-free method (step 4 of :mod:`glasscore.facade`): glass, an
opening, or no window.

Input: a wall's grid and a box on it (:class:`~glasscore.facade.regions._Box`). Output:
whether the box is a window, and if not why, its kind (``glass`` or ``opening``), the
confidence and the features (:func:`_judge`); a window's points, those behind the wall
band inside its rectangle (:func:`_members`); and one window where two walls' boxes
cover the same place (:func:`_suppress`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from glasscore.facade.grid import CHUNK, DOOR_HEIGHT_M, _Grid
from glasscore.facade.regions import MIN_SEEN, _Box
from glasscore.params import FacadeParams
from glasscore.result import Window


def _judge(g: _Grid, b: _Box, p: FacadeParams
           ) -> tuple[bool, str, str, float, dict[str, float]]:
    sl = (slice(b.r0, b.r1 + 1), slice(b.c0, b.c1 + 1))
    surf = g.surface[sl]
    has = np.isfinite(surf)
    recess = has & (surf > g.wall.tol_m) & (surf <= p.recess_max_m)
    n_any = float(g.n_any[sl].sum())
    through = float(g.n_through[sl].sum()) / max(n_any, 1.0)
    dim_vals = g.dim[sl][np.isfinite(g.dim[sl])]
    dim = float(np.median(dim_vals)) if len(dim_vals) else float("nan")
    depth = float(np.median(surf[recess])) if np.any(recess) else (
        float(np.median(surf[has])) if np.any(has) else float("nan"))
    flat = float(np.std(surf[recess])) if np.count_nonzero(recess) > 3 else float("nan")
    feats = {"fill": b.fill, "frame": b.frame, "recess_share": float(recess.mean()),
             "surface_share": float(has.mean()), "through_share": through,
             "dim_share": dim, "depth_m": depth, "depth_spread_m": flat,
             "reaches_ground": float(b.reaches_ground), "wall_plane": float(b.wall_index)}
    if b.fill < p.min_fill:
        return False, f"fill {b.fill:.2f} < {p.min_fill}", "", 0.0, feats
    if b.frame < p.min_frame:
        return False, f"frame {b.frame:.2f} < {p.min_frame}", "", 0.0, feats
    recess_share = float(recess.mean())
    shadow = float(((g.n_front[sl] > 0) & ~recess).mean())
    feats["shadow_share"] = shadow
    seen = float(g.seen[sl].mean())
    feats["seen_share"] = seen
    if seen < MIN_SEEN:
        why = (f"something in front ({shadow:.0%}): its shadow" if shadow > 0.3 else
               "missing data (a cut-out, an occlusion or a gap between scans), "
               "not a window")
        return False, (f"nothing seen in it ({seen:.0%} of its cells hold points) and "
                       f"no ray known to have gone through: {why}"), "", 0.0, feats
    if shadow > 0.5:
        return False, (f"hidden behind something in front of the wall ({shadow:.0%} of its "
                       "cells)"), "", 0.0, feats
    height_m = (b.r1 - b.r0 + 1) * g.cell
    door_high = height_m >= DOOR_HEIGHT_M
    if b.reaches_ground and door_high and recess_share < 0.2:
        return True, "", "opening", float(np.clip(1.0 - recess_share * 2.5, 0.5, 1.0)), feats
    evidence = [recess_share >= 0.3, through >= 0.02, np.isfinite(dim) and dim >= 0.5]
    conf = 0.5 + 0.5 * sum(evidence) / 3.0
    return True, "", "glass", conf, feats


def _members(points: NDArray[np.float64], g: _Grid, ua: float, ub: float, za: float,
             zb: float, p: FacadeParams) -> NDArray[np.int64]:
    w = g.wall
    out = []
    for s in range(0, len(points), CHUNK):
        chunk = points[s:s + CHUNK]
        u = chunk @ w.u_axis
        z = chunk[:, 2]
        near = (u >= ua) & (u <= ub) & (z >= za) & (z <= zb)
        if not near.any():
            continue
        depth = np.full(len(chunk), np.inf)
        depth[near] = (w.c - chunk[near] @ w.normal) - g.offset(u[near] - w.u_range[0],
                                                                z[near] - w.z_range[0])
        # behind the wall band: glass and frames, not the wall around them
        keep = ((depth > w.tol_m) & (depth <= p.recess_max_m) & (u >= ua) & (u <= ub)
                & (z >= za) & (z <= zb))
        out.append(np.flatnonzero(keep) + s)
    return np.concatenate(out) if out else np.zeros(0, dtype=np.int64)


def _suppress(windows: list[Window], members: list[NDArray[np.int64]]
              ) -> tuple[list[Window], list[NDArray[np.int64]]]:
    """One window where two walls' boxes cover the same place (centres within half the
    smaller size, normals parallel): the better scored stays."""
    order = sorted(range(len(windows)), key=lambda i: -windows[i].score)
    kept: list[int] = []
    for i in order:
        a = windows[i]
        dup = False
        for j in kept:
            b = windows[j]
            if abs(float(a.normal @ b.normal)) < 0.9:
                continue
            size = 0.5 * min(a.width_m, a.height_m, b.width_m, b.height_m)
            if np.linalg.norm(a.center - b.center) < max(size, 0.3):
                dup = True
                break
        if not dup:
            kept.append(i)
    kept.sort()
    out_w, out_m = [], []
    for new_id, i in enumerate(kept, start=1):
        w = windows[i]
        out_w.append(Window(id=new_id, candidate_id=w.candidate_id, score=w.score, kind=w.kind,
                            corners=w.corners, center=w.center, normal=w.normal,
                            width_m=w.width_m, height_m=w.height_m, n_points=w.n_points,
                            features=w.features, kind_confidence=w.kind_confidence,
                            kind_basis=w.kind_basis))
        out_m.append(members[i])
    return out_w, out_m
