"""Grid stage of the scanner-free method (step 2 of :mod:`glasscore.facade`): a wall's cells.

Input: the points (N, 3), their intensity (N,) or None, one
:class:`~glasscore.facade.walls.FacadeWall` and the settings. Output: the wall's grid
(:class:`_Grid`; None where too few points lie on the wall): per cell of the wall plane
(rows bottom first), the frontmost surface's depth behind the wall's own smooth local
offset, the points in the cell, seen through it and just in front of the wall, the share
of dim points, whether the cell is wall (its band's points against the wall's local
density) and whether it holds what a window or a door would.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from glasscore.facade.walls import FacadeWall
from glasscore.params import FacadeParams

#: Points further behind the wall than this are not looked at (another room, a street
#: behind the building).
BEHIND_LIMIT_M = 12.0
#: Behind a region's surface by more than this: seen through it.
THROUGH_M = 0.3
#: Dim: below this share of the wall's median intensity (the measured windows' ratio was
#: 0.10-0.46 on three of the four facades).
DIM_RATIO = 0.6
DOOR_HEIGHT_M = 1.8
#: A door reaches the ground: its box starts within this of the wall's lowest cells.
GROUND_M = 0.3
CHUNK = 4_000_000
#: The wall's local offset: blocks of this size, each from at least this many points
#: of the wall's band (a window's block takes its neighbours' offset).
OFFSET_BLOCK_M = 2.0
OFFSET_MIN_POINTS = 30
#: Something this close in front of the wall (a sign, a sill, a parked car's roof) hides
#: it: a gap behind it is a shadow, not a window, unless a recess shows through.
FRONT_M = 1.0
#: Something further in front, up to this (a parked car, a tree, a pole between the
#: street and the wall), casts a shadow on the wall: the cells it stands before, grown
#: by ``SHADOW_GROW_M`` (the scanner is not known, so the shadow is the occluder's own
#: outline on the wall; from a station 8-10 m off and 1.5-2 m high, a car's shadow ends
#: within a few centimetres of its roof line).
OCCLUDER_M = 8.0
SHADOW_GROW_M = 0.3


@dataclass
class _Grid:
    wall: FacadeWall
    #: The wall's local depth offset at (u - u0, z - z0).
    offset: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
    cell: float
    shape: tuple[int, int]  # rows (z, bottom first), cols (u)
    surface: NDArray[np.float64]  # frontmost depth behind the plane, NaN: no points
    n_any: NDArray[np.float64]
    n_through: NDArray[np.float64]
    dim: NDArray[np.float64]  # share of surface points that are dim, NaN unknown
    is_wall: NDArray[np.bool_]
    ground_row: int
    ref: NDArray[np.float64]  # the wall's local points per cell
    n_front: NDArray[np.float64]  # points up to FRONT_M in front of the plane
    seen: NDArray[np.bool_]  # cells holding what a window or door would (:func:`_seen`)
    #: cells something stands before, OCCLUDER_M or less in front (grown by SHADOW_GROW_M)
    shadow: NDArray[np.bool_]


def _wall_grid(points: NDArray[np.float64], intensity: NDArray[np.floating] | None,
               wall: FacadeWall, p: FacadeParams, /) -> _Grid | None:
    n, t = wall.normal, wall.u_axis
    u0, u1 = wall.u_range
    z0, z1 = wall.z_range
    # the wall's own spacing: its band's points per 0.5 m cell, median over occupied ones
    sel_u, sel_z, sel_d, sel_i = [], [], [], []
    occ_u, occ_z = [], []
    for s in range(0, len(points), CHUNK):
        chunk = points[s:s + CHUNK]
        depth = wall.c - chunk @ n   # positive behind the plane
        u = chunk @ t
        z = chunk[:, 2]
        inside = (u >= u0) & (u <= u1) & (z >= z0) & (z <= z1)
        keep = (depth >= -FRONT_M) & (depth <= BEHIND_LIMIT_M) & inside
        sel_u.append(u[keep])
        sel_z.append(z[keep])
        occ = (depth < -FRONT_M) & (depth >= -OCCLUDER_M) & inside
        occ_u.append(u[occ])
        occ_z.append(z[occ])
        sel_d.append(depth[keep])
        if intensity is not None:
            sel_i.append(np.asarray(intensity[s:s + CHUNK], dtype=np.float64)[keep])
    u = np.concatenate(sel_u)
    z = np.concatenate(sel_z)
    depth = np.concatenate(sel_d)
    inten = np.concatenate(sel_i) if intensity is not None else None
    # A real wall is not one plane to the centimetre (it bows, leans, and merged
    # stations are registered to a centimetre or two): depths are taken from the
    # wall's own smooth local offset, the median of its band's points per block.
    offset = _local_offset(u - u0, z - z0, depth, p.plane_tol_m)
    depth = depth - offset(u - u0, z - z0)
    band0 = np.abs(depth) <= p.plane_tol_m
    if np.count_nonzero(band0) >= 100:
        sigma = 1.4826 * float(np.median(np.abs(depth[band0] - np.median(depth[band0]))))
        tol = float(np.clip(3.0 * sigma, p.min_plane_tol_m, p.plane_tol_m))
        wall = replace(wall, tol_m=tol)
    in_front = depth < -wall.tol_m
    front_u, front_z = u[in_front], z[in_front]
    u, z, depth = u[~in_front], z[~in_front], depth[~in_front]
    if inten is not None:
        inten = inten[~in_front]
    band = depth <= wall.tol_m
    if np.count_nonzero(band) < 100:
        return None
    cell = p.cell_m
    if cell <= 0:
        coarse = 0.5
        key = (np.floor((u[band] - u0) / coarse).astype(np.int64) * 100_003
               + np.floor((z[band] - z0) / coarse).astype(np.int64))
        _, counts = np.unique(key, return_counts=True)
        spacing = coarse / np.sqrt(max(float(np.median(counts)), 1.0))
        cell = float(np.clip(2.0 * spacing, 0.05, 0.25))
    nu = int(np.ceil((u1 - u0) / cell)) + 1
    nz = int(np.ceil((z1 - z0) / cell)) + 1
    col = np.clip(((u - u0) / cell).astype(np.int64), 0, nu - 1)
    row = np.clip(((z - z0) / cell).astype(np.int64), 0, nz - 1)
    flat = row * nu + col
    size = nu * nz
    fcol = np.clip(((front_u - u0) / cell).astype(np.int64), 0, nu - 1)
    frow = np.clip(((front_z - z0) / cell).astype(np.int64), 0, nz - 1)
    n_front = np.bincount(frow * nu + fcol, minlength=size).astype(np.float64)
    ou, oz = np.concatenate(occ_u), np.concatenate(occ_z)
    ocol = np.clip(((ou - u0) / cell).astype(np.int64), 0, nu - 1)
    orow = np.clip(((oz - z0) / cell).astype(np.int64), 0, nz - 1)
    shadow = np.bincount(orow * nu + ocol, minlength=size).reshape(nz, nu) > 0
    grow = int(np.ceil(SHADOW_GROW_M / cell))
    if grow > 0 and shadow.any():
        shadow = ndimage.binary_dilation(shadow, structure=np.ones((2 * grow + 1,
                                                                     2 * grow + 1), bool))
    n_wall = np.bincount(flat[band], minlength=size).astype(np.float64)
    n_any = np.bincount(flat, minlength=size).astype(np.float64)
    # the frontmost surface of each cell: the 20th percentile of its depths
    order = np.lexsort((depth, flat))
    fs, ds = flat[order], depth[order]
    starts = np.searchsorted(fs, np.arange(size))
    counts = n_any.astype(np.int64)
    surface = np.full(size, np.nan)
    has = counts > 0
    pick = starts[has] + (0.2 * (counts[has] - 1)).astype(np.int64)
    surface[has] = ds[pick]
    through = depth > surface[flat] + THROUGH_M
    n_through = np.bincount(flat[through], minlength=size).astype(np.float64)
    dim = np.full(size, np.nan)
    if inten is not None and np.count_nonzero(band):
        ref_i = float(np.median(inten[band]))
        if ref_i > 0:
            surf_pts = ~through
            n_surf = np.bincount(flat[surf_pts], minlength=size).astype(np.float64)
            n_dim = np.bincount(flat[surf_pts & (inten < DIM_RATIO * ref_i)],
                                minlength=size).astype(np.float64)
            ok = n_surf > 0
            dim[ok] = n_dim[ok] / n_surf[ok]
    shape = (nz, nu)
    n_wall2 = n_wall.reshape(shape)
    occupied = (n_wall2 > 0).astype(np.float64)
    sig = max(p.reference_m / cell, 1.0)
    ref = ndimage.gaussian_filter(n_wall2, sig) / np.maximum(
        ndimage.gaussian_filter(occupied, sig), 1e-9)
    is_wall = (n_wall2 > 0) & (n_wall2 >= p.wall_share * ref)
    rows_with_wall = np.flatnonzero(is_wall.any(axis=1))
    ground_row = int(rows_with_wall[0]) if len(rows_with_wall) else 0
    return _Grid(wall=wall, offset=offset, cell=cell, shape=shape,
                 surface=surface.reshape(shape), n_any=n_any.reshape(shape),
                 n_through=n_through.reshape(shape), dim=dim.reshape(shape),
                 is_wall=is_wall, ground_row=ground_row, ref=ref,
                 n_front=n_front.reshape(shape),
                 seen=_seen(surface.reshape(shape), ground_row, cell, p.recess_max_m),
                 shadow=shadow)


def _local_offset(u: NDArray[np.float64], z: NDArray[np.float64], depth: NDArray[np.float64],
                  tol: float) -> Callable[[NDArray[np.float64], NDArray[np.float64]],
                                          NDArray[np.float64]]:
    """The wall's depth offset as a smooth function of (u, z) from the wall's start: the
    median depth of the points within ``tol`` of the plane in blocks of
    ``OFFSET_BLOCK_M``, blocks with too few points filled from their neighbours, then
    interpolated bilinearly."""
    band = np.abs(depth) <= tol
    if np.count_nonzero(band) < OFFSET_MIN_POINTS:
        return lambda a, b: np.zeros(len(a))
    B = OFFSET_BLOCK_M
    nu = int(u.max() // B) + 1
    nz = int(z.max() // B) + 1
    bi = (z[band] // B).astype(np.int64) * nu + (u[band] // B).astype(np.int64)
    order = np.argsort(bi, kind="stable")
    keys, starts, counts = np.unique(bi[order], return_index=True, return_counts=True)
    d_sorted = depth[band][order]
    grid = np.full(nu * nz, np.nan)
    for k, st, c in zip(keys, starts, counts, strict=True):
        if c >= OFFSET_MIN_POINTS:
            grid[k] = np.median(d_sorted[st:st + c])
    g = grid.reshape(nz, nu)
    known = np.isfinite(g)
    if not known.any():
        return lambda a, b: np.zeros(len(a))
    if not known.all():  # nearest known block
        idx = ndimage.distance_transform_edt(~known, return_distances=False,
                                             return_indices=True)
        g = g[tuple(idx)]
    g = ndimage.median_filter(g, size=3, mode="nearest")

    def at(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        coords = np.vstack([b / B - 0.5, a / B - 0.5])
        return np.asarray(ndimage.map_coordinates(g, coords, order=1, mode="nearest"))

    return at


def _seen(surface: NDArray[np.float64], ground_row: int, cell: float, recess_max: float
          ) -> NDArray[np.bool_]:
    """Cells something was seen in that a window or a door would hold: a surface in the
    wall's recess (glass, frames, a blind), or, up to a door's height above the ground,
    anything (an open door shows the inside). Points far behind the wall higher up are
    not enough: without a position, the inside seen through a shop window below projects
    onto the wall above it (the shop's ceiling behind a cut-out sign)."""
    fin = np.isfinite(surface)
    rows = np.arange(surface.shape[0])[:, None]
    door_zone = (rows - ground_row) * cell < DOOR_HEIGHT_M + GROUND_M
    return fin & ((surface <= recess_max) | door_zone)
