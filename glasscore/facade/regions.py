"""Region stage of the scanner-free method (step 3 of :mod:`glasscore.facade`): framed
regions.

Input: a wall's grid (:class:`~glasscore.facade.grid._Grid`) and the settings. Output:
boxes (:class:`_Box`, rows and columns of the grid, inclusive) of the connected non-wall
regions framed by wall, each with its fill, the share of its frame that is wall and
whether it reaches the ground. Regions open to the sky or past the wall's ends are left
out, bands of rows nothing was seen in are cut off, and a region is cut into rectangles
where its lower or upper edge steps and at its frame members (mullions, transoms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from glasscore.facade.grid import DOOR_HEIGHT_M, GROUND_M, _Grid
from glasscore.params import FacadeParams

#: A window holds points (glass, frames, the inside): on the measured facades they were
#: as dense as the wall. A framed region with points in fewer of its cells than this is
#: missing data (a cut-out, a shadow, a gap between scans), not a window.
MIN_SEEN = 0.2
#: ... and a band of a region's rows this high or higher with points in fewer of its
#: cells than that is left out of it (a cut-out sign between a shop window and the
#: wall above it).
EMPTY_BAND_M = 0.3
#: Frame members (mullions, transoms): cells standing this far in front of the pane's
#: median surface, holding this many times its median points, or this much less dim; a
#: line across a box is a frame where this share of its cells are.
FRAME_FORWARD_M = 0.025
FRAME_DENSITY = 2.5
FRAME_BRIGHTER = 0.3
FRAME_LINE = 0.6
#: ... and this much more than the lines two cells to either side (a member is thin).
FRAME_STANDS_OUT = 0.2
#: A frame splits a box only into pieces at least this long (a pane, not a slit).
FRAME_MIN_PIECE_M = 0.5


@dataclass
class _Box:
    wall_index: int
    r0: int
    r1: int  # inclusive
    c0: int
    c1: int
    fill: float
    frame: float
    reaches_ground: bool


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, end inclusive) of the True runs of a 1D mask."""
    m = np.r_[False, mask, False].astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist(),
                    strict=True))


def _split_columns(comp: NDArray[np.bool_], frame_col: NDArray[np.bool_],
                   step: int) -> list[tuple[int, int]]:
    """Column runs of a region with the same lower and upper edge (within ``step``
    cells), cut at frame columns."""
    present = comp.any(axis=0) & ~frame_col
    out: list[tuple[int, int]] = []
    for a, b in _runs(present):
        lo = np.array([np.flatnonzero(comp[:, j])[0] for j in range(a, b + 1)])
        hi = np.array([np.flatnonzero(comp[:, j])[-1] for j in range(a, b + 1)])
        s = a
        for j in range(a + 1, b + 1):
            k = j - a
            ref_lo = np.median(lo[s - a:k])
            ref_hi = np.median(hi[s - a:k])
            if abs(lo[k] - ref_lo) > step or abs(hi[k] - ref_hi) > step:
                out.append((s, j - 1))
                s = j
        out.append((s, b))
    return out


def _regions(grid: _Grid, p: FacadeParams, wall_index: int) -> list[_Box]:
    nz, nu = grid.shape
    gap = ~grid.is_wall
    # specks of one missing cell are sampling, not windows
    gap = ndimage.binary_opening(gap, structure=np.ones((2, 2), dtype=bool))
    labels, n = ndimage.label(gap)
    if n == 0:
        return []
    objects = ndimage.find_objects(labels)
    step = max(1, round(0.15 / grid.cell))
    boxes: list[_Box] = []
    min_w = max(2, int(np.ceil(p.min_width_m / grid.cell)))
    min_h = max(2, int(np.ceil(p.min_height_m / grid.cell)))
    ground_rows = grid.ground_row + int(np.ceil(GROUND_M / grid.cell))
    empty_rows = max(2, int(np.ceil(EMPTY_BAND_M / grid.cell)))
    for k, sl in enumerate(objects, start=1):
        if sl is None:
            continue
        rs, cs = sl
        if rs.stop >= nz or cs.start == 0 or cs.stop >= nu:
            continue  # open to the sky or past the wall's ends
        comp = labels[sl] == k
        if comp.shape[1] < min_w or comp.shape[0] < min_h:
            continue
        surf = grid.surface[sl]
        seen_cells = grid.seen[sl]
        # frame columns: where the region's surface comes forward to the wall band in
        # most of its cells (a mullion or a pier in the recess)
        fwd = comp & np.isfinite(surf) & (surf <= 2.0 * grid.wall.tol_m)
        frame_col = (fwd.sum(axis=0) >= 0.6 * np.maximum(comp.sum(axis=0), 1)) & comp.any(axis=0)
        for a, b in _split_columns(comp, frame_col, step):
            sub = comp[:, a:b + 1]
            rows_present = sub.any(axis=1)
            frame_row = ((fwd[:, a:b + 1].sum(axis=1) >= 0.6 * np.maximum(sub.sum(axis=1), 1))
                         & rows_present)
            # a band of rows nothing was seen in (a cut-out sign above a shop window)
            # is missing data: it is left out, and the window ends at it
            seen = (sub & seen_cells[:, a:b + 1]).sum(axis=1)
            empty = rows_present & (seen < MIN_SEEN * np.maximum(sub.sum(axis=1), 1))
            empty = ndimage.binary_opening(empty, structure=np.ones(empty_rows, dtype=bool))
            for ra, rb in _runs(rows_present & ~frame_row & ~empty):
                piece = sub[ra:rb + 1]
                if piece.shape[0] < min_h or piece.shape[1] < min_w:
                    continue
                cols = np.flatnonzero(piece.any(axis=0))
                rws = np.flatnonzero(piece.any(axis=1))
                piece = piece[rws[0]:rws[-1] + 1, cols[0]:cols[-1] + 1]
                r0 = rs.start + ra + int(rws[0])
                r1 = rs.start + ra + int(rws[-1])
                c0 = cs.start + a + int(cols[0])
                c1 = cs.start + a + int(cols[-1])
                min_piece_h = max(min_h, int(np.ceil(FRAME_MIN_PIECE_M / grid.cell)))
                min_piece_w = max(min_w, int(np.ceil(FRAME_MIN_PIECE_M / grid.cell)))
                mine = labels == k
                cut = np.zeros(grid.shape, dtype=bool)
                pieces = _split_frames(grid, mine, r0, r1, c0, c1, min_piece_h, min_piece_w,
                                       cut, p.recess_max_m)
                for q0, q1, d0, d1 in pieces:
                    if _hidden_share(grid, q0, q1, d0, d1) > SHADOW_ROW_SHARE:
                        continue  # a shadow, not a window: nothing was seen there
                    # (a car's shadow band below a row of shop windows was one)
                    q0, q1 = _through_shadow(grid, q0, q1, d0, d1)
                    h, w = q1 - q0 + 1, d1 - d0 + 1
                    if h < min_h or w < min_w:
                        continue
                    if w * grid.cell > p.max_width_m or h * grid.cell > p.max_height_m:
                        continue
                    fill = float((labels[q0:q1 + 1, d0:d1 + 1] == k).mean())
                    ground = q0 <= ground_rows
                    # framed by wall, by a frame member cut out, or by the rest of
                    # the same region (a door beside a shop window)
                    around = grid.is_wall | cut | mine
                    frame = _frame_share(around, q0, q1, d0, d1, skip_bottom=ground)
                    boxes.append(_Box(wall_index, q0, q1, d0, d1, fill, frame, ground))
    return boxes


#: A row next to a window's box is hidden where at least this share of its cells across
#: the box are in a shadow (:attr:`_Grid.shadow`) with nothing of the wall seen.
SHADOW_ROW_SHARE = 0.5


def _hidden(grid: _Grid, r0: int, r1: int, d0: int, d1: int, /) -> NDArray[np.bool_]:
    """Cells of rows ``r0 .. r1``, columns ``d0 .. d1`` that a shadow hides: something
    stands before them and nothing of the wall or of a window was seen there."""
    rows, cols = slice(r0, r1 + 1), slice(d0, d1 + 1)
    return np.asarray(grid.shadow[rows, cols] & ~grid.seen[rows, cols]
                      & ~grid.is_wall[rows, cols])


def _hidden_share(grid: _Grid, q0: int, q1: int, d0: int, d1: int, /) -> float:
    """Share of a box's cells that a shadow hides (:func:`_hidden`)."""
    return float(_hidden(grid, q0, q1, d0, d1).mean())


def _through_shadow(grid: _Grid, q0: int, q1: int, d0: int, d1: int, /) -> tuple[int, int]:
    """Rows ``q0 .. q1`` of a window's box (columns ``d0 .. d1``) grown down and up over
    the rows next to it that a shadow hides.

    A band of rows with nothing seen in it ends a window: a sign cut out of the cloud
    leaves one above a shop window. Where something stands in front of the band (a
    parked car before a shop's door, a tree's crown before a window), the band is the
    shadow it casts, and what it hides is unknown: the window goes on into it, down to
    the first row of wall seen. Cars parked along the simulated street cut the shop
    doors and windows off at their roofs, 1.5-1.7 m up: 33 of 146 facade windows were
    lost (F1 0.915 -> 0.777; 0.800 with the shadows followed and dropped)."""
    nz = grid.shape[0]
    share = _hidden(grid, 0, nz - 1, d0, d1).mean(axis=1)
    while q0 > grid.ground_row and share[q0 - 1] >= SHADOW_ROW_SHARE:
        q0 -= 1
    while q1 < nz - 1 and share[q1 + 1] >= SHADOW_ROW_SHARE:
        q1 += 1
    return q0, q1


def _frame_cells(grid: _Grid, r0: int, r1: int, c0: int, c1: int, recess_max: float, *,
                 density: bool = True) -> NDArray[np.bool_]:
    """Cells of a box that look like a frame member, not glass: in the recess, and
    their surface stands ``FRAME_FORWARD_M`` in front of the pane (the median surface
    of the box's recess cells: frames stand proud of the glass), or they hold
    ``FRAME_DENSITY`` times the box's median points (glass returns sparsely off normal
    incidence), or they are bright where the box is dim."""
    sl = (slice(r0, r1 + 1), slice(c0, c1 + 1))
    surf = grid.surface[sl]
    n_any = grid.n_any[sl]
    dim = grid.dim[sl]
    fin = np.isfinite(surf)
    # a frame member stands in the recess: what is far inside (a display, a shelf) is
    # not; it stands in front of the pane, whose depth is the recess's median surface
    in_recess = fin & (surf <= recess_max)
    med_s = float(np.median(surf[in_recess])) if in_recess.any() else 0.0
    med_n = max(float(np.median(n_any)), 1.0)
    ref = grid.ref[sl]
    out = in_recess & (surf <= med_s - FRAME_FORWARD_M)
    if density:
        out |= in_recess & (n_any >= FRAME_DENSITY * med_n) & (n_any >= 0.5 * ref)
    dfin = np.isfinite(dim)
    if dfin.any():
        med_d = float(np.median(dim[dfin]))
        out |= in_recess & dfin & (dim <= med_d - FRAME_BRIGHTER)
    return out


def _split_frames(grid: _Grid, comp: NDArray[np.bool_], r0: int, r1: int, c0: int, c1: int,
                  min_h: int, min_w: int, cut: NDArray[np.bool_], recess_max: float
                  ) -> list[tuple[int, int, int, int]]:
    """A box cut at the mullions (columns) and transoms (rows) that run across it; the
    members' cells are set in ``cut``."""
    frame = _frame_cells(grid, r0, r1, c0, c1, recess_max)
    out: list[tuple[int, int, int, int]] = []
    col_share = frame.mean(axis=0)
    cols = _cuts(col_share, min_w)
    if len(cols) > 1:
        keep = np.zeros(c1 - c0 + 1, dtype=bool)
        for a, b in cols:
            keep[a:b + 1] = True
        cut[r0:r1 + 1, c0:c1 + 1] |= ~keep[None, :]
    # Rows (transoms) do not count density: a spinning lidar's rings stripe the density
    # along rows, and a sensor's elevation steps do so in any scan seen from below.
    frame_rows = _frame_cells(grid, r0, r1, c0, c1, recess_max, density=False)
    # A door's leaf has rails and a push bar; only above a door's height (a transom
    # light) is a door-reaching region cut across.
    ground_lines = grid.ground_row + int(np.ceil(GROUND_M / grid.cell))
    first_cut = min_h if r0 > ground_lines else max(
        min_h, grid.ground_row + int(np.ceil(DOOR_HEIGHT_M / grid.cell)) - r0)
    for a, b in cols:
        sub = frame_rows[:, a:b + 1]
        rows = _cuts(sub.mean(axis=1), min_h, first=first_cut)
        if len(rows) > 1:
            keep_r = np.zeros(r1 - r0 + 1, dtype=bool)
            for ra, rb in rows:
                keep_r[ra:rb + 1] = True
            cut[r0:r1 + 1, c0 + a:c0 + b + 1] |= ~keep_r[:, None]
        for ra, rb in rows:
            piece = comp[r0 + ra:r0 + rb + 1, c0 + a:c0 + b + 1]
            if not piece.any():
                continue
            pr = np.flatnonzero(piece.any(axis=1))
            pc = np.flatnonzero(piece.any(axis=0))
            out.append((r0 + ra + int(pr[0]), r0 + ra + int(pr[-1]),
                        c0 + a + int(pc[0]), c0 + a + int(pc[-1])))
    return out


def _cuts(share: NDArray[np.float64], min_len: int, *, first: int | None = None
          ) -> list[tuple[int, int]]:
    """Runs between the frame lines of a profile: a line is where ``FRAME_LINE`` of the
    cells across are frame cells, at least ``min_len`` from both ends (and from
    ``first`` on)."""
    n = len(share)
    # a member is thin: a line of frame cells between lines of pane
    padded = np.r_[np.zeros(2), share, np.zeros(2)]
    line = (share >= FRAME_LINE) & (share - np.maximum(padded[:-4], padded[4:]) >= FRAME_STANDS_OUT)
    line[:max(min_len, first or 0)] = False
    line[max(n - min_len, 0):] = False
    if not line.any():
        return [(0, n - 1)]
    return _runs(~line)


def _frame_share(is_wall: NDArray[np.bool_], r0: int, r1: int, c0: int, c1: int, *,
                 skip_bottom: bool) -> float:
    """Share of the cells just outside the box (2 cells deep) that are wall, side by side:
    the weakest of left, right, top (and bottom, unless the box reaches the ground)."""
    nz, nu = is_wall.shape
    sides = [is_wall[r0:r1 + 1, max(c0 - 2, 0):c0].any(axis=1) if c0 > 0 else None,
             is_wall[r0:r1 + 1, c1 + 1:c1 + 3].any(axis=1) if c1 + 1 < nu else None,
             is_wall[r1 + 1:r1 + 3, c0:c1 + 1].any(axis=0) if r1 + 1 < nz else None]
    if not skip_bottom:
        sides.append(is_wall[max(r0 - 2, 0):r0, c0:c1 + 1].any(axis=0) if r0 > 0 else None)
    shares = [float(s.mean()) if s is not None and s.size else 0.0 for s in sides]
    return min(shares)
