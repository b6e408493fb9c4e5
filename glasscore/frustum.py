"""Frustum lookups: the points behind sets of pixels of the projection, for both methods.

Inputs: the per-point flat bin index (N,) int32 of :func:`glasscore.projection.project`
(-1: no bin) and pixel boxes or disjoint pixel sets. Outputs: one array of point
indices per box or set.

- :func:`region_indices`: the frustum of points behind each box. The thesis's stage 5
  (thesis §4.2.9, §5.3.8): a candidate's bounding box grown by ``margin_px``
  (:func:`grow_box`) selects the bins, and the points of those bins are its region. Both
  methods also label a window's points from it.
- :func:`pixel_set_indices`: the points of disjoint pixel sets (the ``physics``
  method's openings), grouped by :func:`split_by_label`.

One pass over all points finds the points of *any* box through a per-pixel lookup
table; only those few points are then tested per box, so the cost is
O(N + sum of region sizes), with no sort of the whole cloud.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def grow_box(bbox: tuple[int, int, int, int], margin: int, height: int,
             width: int) -> tuple[int, int, int, int]:
    """(col0, row0, col1, row1) grown by ``margin`` and clipped to the image.

    A box across the azimuth seam at +-180 degrees has ``col1 >= width`` (its columns
    run on from the last column to ``col1 - width``; :func:`wrapped_bbox`); it grows
    across the seam, never beyond a full turn.
    """
    c0, r0, c1, r1 = bbox
    if c1 >= width:
        g0 = c0 - margin
        g1 = min(c1 + margin, g0 + width - 1)
        if g0 < 0:
            g0, g1 = g0 + width, g1 + width
        return (g0, max(r0 - margin, 0), g1, min(r1 + margin, height - 1))
    return (max(c0 - margin, 0), max(r0 - margin, 0),
            min(c1 + margin, width - 1), min(r1 + margin, height - 1))


def wrapped_bbox(rows: NDArray[np.int64], cols: NDArray[np.int64], width: int, /,
                 ) -> tuple[int, int, int, int]:
    """The pixel box ``(col0, row0, col1, row1)`` of a set of pixels on a panorama whose
    columns wrap (column ``width`` is column 0 again): the narrowest run of columns that
    holds them all. Where it crosses the seam, ``col1 >= width``."""
    occ = np.unique(cols)
    r0, r1 = int(rows.min()), int(rows.max())
    if len(occ) < 2:
        return (int(occ[0]), r0, int(occ[0]), r1)
    gaps = np.diff(occ)
    g = int(np.argmax(gaps))
    wrap_gap = int(occ[0]) + width - int(occ[-1])
    if wrap_gap >= int(gaps[g]):  # the widest empty run is across the seam: no wrap
        return (int(occ[0]), r0, int(occ[-1]), r1)
    return (int(occ[g + 1]), r0, int(occ[g]) + width, r1)


def union_bbox(a: tuple[int, int, int, int], b: tuple[int, int, int, int], width: int, /,
               ) -> tuple[int, int, int, int]:
    """The narrowest pixel box holding two boxes of a wrapping panorama (see
    :func:`wrapped_bbox`)."""
    best: tuple[int, int, int, int] | None = None
    for shift in (0, width, -width):
        c0, c1 = min(a[0], b[0] + shift), max(a[2], b[2] + shift)
        if best is None or c1 - c0 < best[2] - best[0]:
            best = (c0, min(a[1], b[1]), c1, max(a[3], b[3]))
    assert best is not None
    c0, r0, c1, r1 = best
    if c0 < 0:
        c0, c1 = c0 + width, c1 + width
    return (c0, r0, c1, r1)


def region_indices(pixel: NDArray[np.int32], boxes: list[tuple[int, int, int, int]], /, *,
                   height: int, width: int) -> list[NDArray[np.int64]]:
    """Indices of the points whose bin lies in each box (inclusive pixel boxes).

    Parameters
    ----------
    pixel : ndarray of shape (N,), int32
        Flat bin index per point (-1 = no bin), as from :func:`glasscore.projection.project`.
    boxes : list of (col0, row0, col1, row1)
    """
    if not boxes:
        return []
    lut = np.zeros(height * width + 1, dtype=bool)  # last slot: pixel -1
    grid = lut[:-1].reshape(height, width)
    for c0, r0, c1, r1 in boxes:
        grid[r0:r1 + 1, c0:min(c1, width - 1) + 1] = True
        if c1 >= width:  # across the azimuth seam (see grow_box)
            grid[r0:r1 + 1, 0:c1 - width + 1] = True
    hit = np.flatnonzero(lut[pixel])
    hp = pixel[hit].astype(np.int64)
    rows, cols = hp // width, hp % width
    out = []
    for c0, r0, c1, r1 in boxes:
        inside = (rows >= r0) & (rows <= r1) & (cols >= c0) & (cols <= c1)
        if c1 >= width:
            inside |= (rows >= r0) & (rows <= r1) & (cols <= c1 - width)
        out.append(hit[inside])
    return out


def split_by_label(values: NDArray[np.int64], labels: NDArray[np.integer], n_labels: int,
                   /) -> list[NDArray[np.int64]]:
    """``values`` grouped by their label, for labels ``1 .. n_labels - 1`` (label 0 is
    dropped); within a group the values keep their order. One stable sort, no loop."""
    order = np.argsort(labels, kind="stable")
    counts = np.bincount(labels, minlength=n_labels)
    return np.split(values[order], np.cumsum(counts)[:-1])[1:]


def pixel_set_indices(pixel: NDArray[np.int32], pixel_sets: list[NDArray[np.int64]], /, *,
                      n_pixels: int, chunk: int = 4_000_000) -> list[NDArray[np.int64]]:
    """Indices of the points whose bin is in each of some disjoint sets of flat pixels.

    One chunked pass over ``pixel`` through a pixel -> set lookup table, then a sort of
    the (few) points that fall in any set.
    """
    if not pixel_sets:
        return []
    lut = np.zeros(n_pixels + 1, dtype=np.int32)  # last slot: pixel -1
    for i, px in enumerate(pixel_sets, start=1):
        lut[px] = i
    idx_parts, set_parts = [], []
    for start in range(0, len(pixel), chunk):
        ids = lut[pixel[start:start + chunk]]
        hit = np.flatnonzero(ids > 0)
        idx_parts.append(hit + start)
        set_parts.append(ids[hit])
    idx = np.concatenate(idx_parts) if idx_parts else np.zeros(0, dtype=np.int64)
    sets = np.concatenate(set_parts) if set_parts else np.zeros(0, dtype=np.int32)
    return split_by_label(idx, sets, len(pixel_sets) + 1)
