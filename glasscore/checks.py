"""Input checks shared by the public functions: shapes, finiteness, plausibility."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore import kernels
from glasscore.errors import EmptyCloudError, ScannerPositionError


def as_points(points: Any, /, *, name: str = "points") -> NDArray[np.float64]:
    """``points`` as a float64 (N, 3) array with at least one finite row.

    Raises
    ------
    EmptyCloudError
        If the array is empty or no row is finite.
    ValueError
        If the shape is not (N, 3).
    """
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if arr.shape[0] == 0:
        raise EmptyCloudError(f"{name}: the cloud is empty (0 points)")
    fin = np.isfinite(arr)
    if not fin.all() and not (fin[:, 0] & fin[:, 1] & fin[:, 2]).any():
        raise EmptyCloudError(
            f"{name}: all {arr.shape[0]} points have NaN or infinite coordinates")
    return arr


def as_position(value: Any, /, *, name: str = "scanner") -> NDArray[np.float64]:
    """A finite position of shape (3,)."""
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise ScannerPositionError(f"{name} must be three finite numbers x y z, got {value!r}")
    return arr


def check_scanner_near(points: NDArray[np.float64], scanner: NDArray[np.float64], /, *,
                       bounds: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
                       ) -> None:
    """Refuse a reference position farther from the cloud's bounding box than its diagonal.

    Such a position is almost always a wrong frame (local vs national grid) or a typo.
    ``bounds``: the cloud's :func:`finite_bounds` where the caller has them already.
    """
    if bounds is None:
        bounds = finite_bounds(points)
    if bounds is None:
        raise EmptyCloudError(
            f"points: all {points.shape[0]} points have NaN or infinite coordinates")
    lo, hi = bounds
    diag = float(np.linalg.norm(hi - lo))
    outside = np.maximum(np.maximum(lo - scanner, scanner - hi), 0.0)
    dist = float(np.linalg.norm(outside))
    if dist > max(diag, 1e-6):
        raise ScannerPositionError(
            f"scanner position {scanner.tolist()} is {dist:.1f} m outside the cloud's bounds "
            f"({lo.round(3).tolist()} .. {hi.round(3).tolist()}, diagonal {diag:.1f} m); "
            "give the position in the cloud's own coordinates with --scanner X Y Z"
        )


#: Rows per block in :func:`finite_bounds`.
BOUNDS_CHUNK = 2_000_000


def finite_bounds(points: NDArray[np.float64], /) -> tuple[NDArray[np.float64],
                                                          NDArray[np.float64]] | None:
    """(min, max) of shape (3,) over the rows whose three coordinates are finite.

    Computed in one compiled pass (:func:`glasscore.kernels.finite_bounds`), or block
    by block in numpy, so no copy of the whole cloud is made (the values are those of
    ``points[finite].min(axis=0)`` / ``.max(axis=0)``). None if no row is finite.
    """
    found = kernels.finite_bounds(points) if points.dtype == np.float64 else None
    if found is not None:
        lo, hi = found
        return (lo, hi) if np.isfinite(lo).all() else None
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for start in range(0, points.shape[0], BOUNDS_CHUNK):
        block = points[start:start + BOUNDS_CHUNK]
        fin = np.isfinite(block)
        if not fin.all():  # one flat reduction; the per-row mask only when needed
            block = block[fin[:, 0] & fin[:, 1] & fin[:, 2]]
        if len(block):  # per column: much faster than min(axis=0) on (K, 3)
            lo = np.minimum(lo, [block[:, k].min() for k in range(3)])
            hi = np.maximum(hi, [block[:, k].max() for k in range(3)])
    return (lo, hi) if np.isfinite(lo).all() else None
