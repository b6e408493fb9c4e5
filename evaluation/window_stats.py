"""What a scan shows in its labelled windows: returns per area against the wall around,
where along the rays they lie, and how dim and how deep the returns at the pane are.

Input: a scan's points (N, 3), its intensity (or None), the position its rays came
from, and truth regions (:class:`~glasscore.evaluation.truth.SceneTruth`). Output: one
:class:`WindowStats` per region, and a Markdown table (``glasscore-eval window-stats``).

Every ray from ``origin`` through a point is followed to the region's plane. A window's
rays are those that cross its inner 80 % (the frame left out); the wall's are those that
cross a band of ``WALL_BAND_M`` around its rectangle. Per window:

- ``returns_per_area``: returns per m² of the window plane, against the wall band's;
  a hole in the data gives 0, a window whose every ray came back about 1;
- ``near``, ``in_front``, ``behind``: shares of the window's returns within
  ``NEAR_M`` of the plane (the pane, its frames, a blind in the recess), closer to the
  scanner, or beyond it (seen through);
- ``intensity_ratio``: median intensity of the window's near-plane returns against the
  wall band's near-plane returns (NaN without intensity);
- ``depth_m``: how far behind the wall band's median depth the window's near-plane
  returns lie (a recessed pane: positive).

These are the measures the real street frames were described with (docs/results.md,
"Windows are not empty"); on a simulated scene they compare the simulator with them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from glasscore.evaluation.truth import SceneTruth

__all__ = ["WindowStats", "markdown", "window_stats"]

#: The wall band around a window's rectangle (metres), the share of the rectangle kept
#: as its inside, and how near the plane a return counts as the pane's.
WALL_BAND_M = 0.5
INNER = 0.8
NEAR_M = 0.3
#: Returns a window or its band needs before its shares are given.
MIN_RETURNS = 5


@dataclass(frozen=True)
class WindowStats:
    """One region's measures (see the module docstring); NaN where too few returns."""

    region_id: int
    kind: str
    range_m: float
    n_returns: int
    returns_per_area: float
    near: float
    in_front: float
    behind: float
    intensity_ratio: float
    depth_m: float


def window_stats(points: NDArray[np.float64], intensity: NDArray[np.floating] | None,
                 origin: NDArray[np.float64], truth: SceneTruth, /) -> list[WindowStats]:
    """The measures of every region of ``truth`` in the scan ``points`` seen from
    ``origin`` (rows with a NaN coordinate are left out)."""
    pts = np.asarray(points, dtype=np.float64)
    ok = np.all(np.isfinite(pts), axis=1)
    rel = pts[ok] - np.asarray(origin, dtype=np.float64)
    inten = None if intensity is None else np.asarray(intensity, dtype=np.float64)[ok]
    r = np.linalg.norm(rel, axis=1)
    out: list[WindowStats] = []
    for region in truth.regions:
        rect = region.rect
        c0 = np.asarray(rect.corners[0], dtype=np.float64) - origin
        u = np.asarray(rect.corners[1], dtype=np.float64) - rect.corners[0]
        v = np.asarray(rect.corners[3], dtype=np.float64) - rect.corners[0]
        w, h = float(np.linalg.norm(u)), float(np.linalg.norm(v))
        u, v = u / w, v / h
        n = np.asarray(rect.normal, dtype=np.float64)
        along = rel @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (c0 @ n) / along  # the ray reaches the plane at t * rel
        hit = rel * t[:, None] - c0
        a, b = hit @ u, hit @ v
        ahead = np.isfinite(t) & (t > 0)
        m = (1.0 - INNER) / 2
        inner = ahead & (a > m * w) & (a < (1 - m) * w) & (b > m * h) & (b < (1 - m) * h)
        inside = (a > 0) & (a < w) & (b > 0) & (b < h)
        band = (ahead & (a > -WALL_BAND_M) & (a < w + WALL_BAND_M) & (b > -WALL_BAND_M)
                & (b < h + WALL_BAND_M) & ~inside)
        beyond = np.where(ahead, r * (1.0 - 1.0 / np.where(ahead, t, 1.0)), np.nan)
        # beyond > 0: the return lies in front of the plane (the plane is further)
        nan = float("nan")
        n_in = int(np.count_nonzero(inner))
        centre = float(np.linalg.norm(np.asarray(rect.center, dtype=np.float64) - origin))
        if n_in < MIN_RETURNS or np.count_nonzero(band) < MIN_RETURNS:
            out.append(WindowStats(region.id, region.kind, centre, n_in, nan, nan, nan, nan,
                                   nan, nan))
            continue
        area_in = (INNER * w) * (INNER * h)
        area_band = (w + 2 * WALL_BAND_M) * (h + 2 * WALL_BAND_M) - w * h
        density = (n_in / area_in) / (np.count_nonzero(band) / area_band)
        d_in = beyond[inner]
        near_in = inner & (np.abs(beyond) < NEAR_M)
        near_band = band & (np.abs(beyond) < NEAR_M)
        ratio = depth = nan
        if np.count_nonzero(near_in) >= MIN_RETURNS and np.count_nonzero(near_band) >= MIN_RETURNS:
            depth = float(np.median(beyond[near_band]) - np.median(beyond[near_in]))
            if inten is not None:
                ref = float(np.median(inten[near_band]))
                ratio = float(np.median(inten[near_in])) / ref if ref > 0 else nan
        out.append(WindowStats(
            region.id, region.kind, centre, n_in, float(density),
            float(np.mean(np.abs(d_in) < NEAR_M)), float(np.mean(d_in >= NEAR_M)),
            float(np.mean(d_in <= -NEAR_M)), ratio, depth))
    return out


def markdown(stats: list[WindowStats], /) -> str:
    """A Markdown table, one row per region and the medians."""
    head = ("| region | kind | range (m) | returns | returns per area / wall around | "
            "within 0.3 m of the plane | in front | behind | near-plane intensity / wall | "
            "depth behind the wall (m) |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n")

    def f(x: float, nd: int = 2) -> str:
        return "–" if not np.isfinite(x) else f"{x:.{nd}f}"

    rows = [f"| {s.region_id} | {s.kind} | {s.range_m:.1f} | {s.n_returns} | "
            f"{f(s.returns_per_area)} | {f(s.near)} | {f(s.in_front)} | {f(s.behind)} | "
            f"{f(s.intensity_ratio)} | {f(s.depth_m, 3)} |" for s in stats]

    def med(name: str) -> float:
        vals = np.array([getattr(s, name) for s in stats], dtype=np.float64)
        vals = vals[np.isfinite(vals)]
        return float(np.median(vals)) if len(vals) else float("nan")

    rows.append(f"| **median** | | | | {f(med('returns_per_area'))} | {f(med('near'))} | "
                f"{f(med('in_front'))} | {f(med('behind'))} | {f(med('intensity_ratio'))} | "
                f"{f(med('depth_m'), 3)} |")
    return head + "\n".join(rows) + "\n"
