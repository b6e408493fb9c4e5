"""Grid stage of the ``physics`` method: the scan's own angular step, and the bin size.

Input: the points (N, 3) in the scan's frame and the scanner position (3,). Output: the
angular step between neighbouring rays, in degrees, and the bin size (degrees per pixel)
that puts about a chosen number of rays into each bin of the projection
(:func:`glasscore.projection.project`). Used when ``projection.auto_resolution`` is set.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from glasscore import kernels

STEP_SAMPLE = 1_000_000


def estimate_step_deg(points: NDArray[np.float64], scanner: NDArray[np.float64], /) -> float:
    """The scan's angular sampling step, degrees, from the directions alone.

    Distinct directions are counted on a 0.02 degree occupancy grid (exact duplicates,
    common in merged or re-exported scans, fall together); the solid angle the scan
    covers is the area of the occupied 1 degree cells. ``step = sqrt(solid angle / rays)``.
    Above ``STEP_SAMPLE`` points every k-th point is used and the count of directions
    scaled by k, which holds for any point order (but cannot see exact duplicates).
    Non-finite rows are skipped. One pass (:func:`glasscore.kernels.direction_pass`).
    """
    return _step_and_elevations(points, scanner)[0]


def _step_and_elevations(points: NDArray[np.float64], scanner: NDArray[np.float64], /,
                         ) -> tuple[float, NDArray[np.float64]]:
    """:func:`estimate_step_deg`, and the elevations (degrees) of the points it used."""
    stride = max(1, len(points) // STEP_SAMPLE)
    distinct, coarse, el = kernels.direction_pass(points, np.asarray(scanner, dtype=np.float64),
                                                  stride, 0.02)
    n_dirs = distinct * stride
    rows = np.flatnonzero(coarse) // 360
    el_c = np.radians(90.0 - (rows + 0.5))
    solid = float(np.sum(np.cos(el_c))) * np.radians(1.0) ** 2
    if n_dirs < 10 or solid <= 0:
        return 0.1, el
    return float(np.degrees(np.sqrt(solid / n_dirs))), el


#: The bin sizes the grid is chosen from: 0.1 degree times powers of 2^(1/16), 4.4 % apart.
LADDER_BASE_DEG = 0.1
LADDER_STEPS_PER_OCTAVE = 16


def snap_to_ladder(deg: float, /) -> float:
    """``deg`` rounded (geometrically) to the nearest bin size of the ladder.

    The estimated step moves a little with the scanner position (0.3 % for a position
    moved by 1 mm on a coarse room scan): fed straight into the grid, it changes the
    grid's width by a column and with it every bin. Snapped, the grid stays the same
    unless the estimate sits within that much of a rung's edge.
    """
    k = round(LADDER_STEPS_PER_OCTAVE * np.log2(deg / LADDER_BASE_DEG))
    return float(LADDER_BASE_DEG * 2.0 ** (k / LADDER_STEPS_PER_OCTAVE))


def auto_deg_per_px(points: NDArray[np.float64], scanner: NDArray[np.float64], /, *,
                    points_per_px: float) -> float:
    """Bin size that puts about ``points_per_px`` rays into each bin, on the ladder of
    :func:`snap_to_ladder`."""
    return _snapped(estimate_step_deg(points, scanner), points_per_px)


def _snapped(step: float, points_per_px: float, /) -> float:
    return float(np.clip(snap_to_ladder(step * np.sqrt(points_per_px)), 0.02, 3.0))


#: A row of the grid is empty where it holds less than this share of the median row's
#: points; such a row between two full ones is a gap between a ring lidar's rings.
EMPTY_ROW_SHARE = 0.05
#: Growth of the elevation step per try, and how far it may grow (times the isotropic
#: bin): the rings of 32-128-ring sensors lie 1-3 times their azimuth step apart.
ROW_GROWTH = 1.08
MAX_ROW_FACTOR = 4.0


def auto_grid(points: NDArray[np.float64], scanner: NDArray[np.float64], /, *,
              points_per_px: float) -> tuple[float, float]:
    """Bin sizes (azimuth, elevation), degrees, with about ``points_per_px`` rays a bin.

    A TLS samples a regular grid: square bins of :func:`auto_deg_per_px` fit it, and are
    returned for both steps. A spinning lidar's rings lie further apart than its steps
    along a ring, and unevenly: square bins of that size leave whole rows empty between
    rings, which would read as rays that went through every wall. Where rows are empty
    between full rows (isolated gaps, not the sky's band above a building), the
    elevation step grows until no such gap is left, and the azimuth step shrinks to keep
    about the same rays per bin.
    """
    step_deg, el = _step_and_elevations(points, scanner)
    square = _snapped(step_deg, points_per_px)
    if len(el) < 1000:
        return square, square
    step = square
    while step <= MAX_ROW_FACTOR * square:
        rows = np.bincount(np.floor((90.0 - el) / step).astype(np.int64))
        full = rows >= EMPTY_ROW_SHARE * np.median(rows[rows > 0])
        gaps = ~full[1:-1] & full[:-2] & full[2:]
        if np.count_nonzero(gaps) < 2:
            break
        step *= ROW_GROWTH
    if step == square:
        return square, square
    return float(max(square * square / step, 0.02)), float(min(step, 3.0 * MAX_ROW_FACTOR))
