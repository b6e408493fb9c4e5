"""Ray-class stage of the ``physics`` method: which wall each ray meets, and where each
point lies against it.

Inputs: the projection (per-point bin ``pixel`` (N,), per-bin ``count`` (H, W)), the
points (N, 3), the scanner (3,) and the walls. Outputs, in :class:`Classes`:

- per pixel (H * W,): the index of the first wall its centre ray crosses (-1: none),
  and whether the pixel is *through* (most points behind the wall, or no return although
  the wall is in view), *occluded* (most points in front) or *on* the wall;
- per point (N,), int8: ``ON``, ``BEHIND`` (the ray went through the wall's plane:
  glass, an open doorway or a reflection's ghost) or ``FRONT`` (something occludes the
  wall); -1 where the pixel has no wall.

:func:`first_surface` gives the per-pixel mean range and intensity (H * W,) of the
points that are not behind a wall, which the reflection test compares ghosts with.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from glasscore import kernels
from glasscore.params import OpeningsParams
from glasscore.physics.walls import Wall
from glasscore.projection import POINT_BLOCK as CHUNK
from glasscore.projection import Projection

ON, BEHIND, FRONT = 0, 1, 2
PIXEL_CHUNK = 1_000_000
#: A return on a wall's plane dimmer than this share of the scan's typical surface may be
#: glass returning (a partial, near-specular reflection: measured on a real glass wall,
#: pane returns have a median of 25 on a 0-255 scale where nearby walls saturate).
DIM_RETURN_RATIO = 0.45
#: A ray that brings nothing back counts as through its wall only where it meets the
#: wall at no more than 70 degrees of incidence. Beyond 60 degrees the incidence angle
#: dominates the quality of a TLS point (Soudarissanane et al. 2009, "Incidence angle
#: influence on the quality of terrestrial laser scanning points", IAPRS XXXVIII-3/W8):
#: the diffuse return falls with the cosine while the footprint stretches with its
#: inverse, so a missing return there says more about the wall's sampling than about a
#: hole (the far ends of a street, 70-76 degrees from the station, gave a dozen "openings"
#: per scan in blank brick walls). Rays with returns behind the wall still count.
GRAZING_COS = float(np.cos(np.radians(70.0)))
#: Glass returns from the pane itself near normal incidence: measured on a real glass
#: wall, 96 % of the rays at 0-5 degrees, 85 % at 5-10, 66 % at 10-15 and 42 % at 15-20,
#: then 24 % and less (``real-glass-returns``: a dual-return lidar, where the returns
#: behind the pane come as the ray's later echoes). Within ``NEAR_NORMAL_DEG`` a bin's
#: rays are counted by their first returns, so a ray with a pane return and an echo
#: behind it counts as one ray that went through, not as one of two points; and a
#: window's bins there are joined into one opening diagonally too
#: (:func:`glasscore.physics.openings.wall_openings`). Beyond it two echoes of one ray
#: are mostly a mixed pixel at a frame's edge, and count as two points.
NEAR_NORMAL_DEG = 20.0
NEAR_NORMAL_COS = float(np.cos(np.radians(NEAR_NORMAL_DEG)))
#: A bin near normal incidence whose returns all lie on its wall's plane and are all
#: dimmer than this share of the scan's typical surface is a pane's own return with no
#: echo behind it, where the bins of rays that went through around it say the plane is
#: glass (:func:`dim_panes`). Measured on a real glass wall, pane returns have a median
#: of 17-29 on the 0-255 scale where the walls near the sensor saturate at 255
#: (``real-glass-returns``): about a tenth; twice that keeps most of them and stays far
#: below a painted wall.
DIM_PANE_RATIO = 0.2
#: ... where at least this share of the bins of the run of through and such dim bins it
#: lies in went through (a pane seen head-on: its middle returns, its edges at wider
#: incidence let the rays through; a simulated hall's curtain wall 7 m away had 16-35 %
#: of such a run through), and one of them holds a point behind the plane: a ray is
#: known to have passed there. A dark surface on a wall has nothing behind it.
DIM_PANE_THROUGH_SHARE = 0.15
#: The longest run of empty bins (along a row or a column of the scan's own raster)
#: that :func:`lost_returns` reads from its ends: one lost pulse, or up to three
#: scan lines of lost packets side by side. A window or a passage is wider than three
#: of the scan's own steps at any range the detector works at.
LOST_RUN_BINS = 3


def covered_pixels(proj: Projection, /) -> NDArray[np.bool_]:
    """Pixels (H * W,) inside the elevation band the scanner sampled: there, a pixel
    without a return is a ray that went through (the tripod cone is not "no return")."""
    h, w = proj.height, proj.width
    rows_with_data = np.flatnonzero(proj.count.sum(axis=1) > 0)
    covered_rows = np.zeros(h, dtype=bool)
    if len(rows_with_data):
        covered_rows[rows_with_data.min() + 1:rows_with_data.max()] = True
    return np.repeat(covered_rows, w)


@dataclass
class Classes:
    """Per-pixel wall assignment and per-point / per-pixel on-behind-front classes."""

    pix_wall: NDArray[np.int16]
    point_cls: NDArray[np.int8]
    n_all: NDArray[np.int32]
    through: NDArray[np.bool_]
    front: NDArray[np.bool_]
    on_px: NDArray[np.bool_]
    n_behind: NDArray[np.int32]  # points behind their pixel's wall, per pixel
    #: Per point: on its wall and dim for its incidence (None without intensity).
    dim_on: NDArray[np.bool_] | None = None
    #: Per pixel: on a wall, within ``NEAR_NORMAL_DEG`` of its normal (None: not worked out).
    near_normal: NDArray[np.bool_] | None = None

    def image(self) -> NDArray[np.int8]:
        """0 = no wall or unknown, 1 on, 2 through, 3 occluded."""
        img = np.zeros(len(self.pix_wall), dtype=np.int8)
        img[self.on_px] = 1
        img[self.through] = 2
        img[self.front] = 3
        return img


def _class_count(pixel: NDArray[np.int32], cls: NDArray[np.int8], k: int, npx: int,
                 ) -> NDArray[np.int32]:
    """Points of class ``k`` per pixel, scattered in place (``np.add.at``) from the
    points of that class only, chunk by chunk: no image-sized temporaries."""
    out = np.zeros(npx, dtype=np.int64)  # add.at into int32 takes a slow casting path
    for start in range(0, len(cls), CHUNK):
        sel = cls[start:start + CHUNK] == k
        if sel.any():
            np.add.at(out, pixel[start:start + CHUNK][sel].astype(np.intp), 1)
    return out.astype(np.int32)


def first_return_count(pixel: NDArray[np.int32], return_number: NDArray[np.integer],
                       npx: int, /) -> NDArray[np.int32]:
    """First returns (return number 0 or 1: one per ray) per pixel, chunk by chunk: the
    rays of each bin, for :func:`classify`."""
    out = np.zeros(npx, dtype=np.int64)
    for start in range(0, len(pixel), CHUNK):
        pix = pixel[start:start + CHUNK]
        sel = (np.asarray(return_number[start:start + CHUNK]) <= 1) & (pix >= 0)
        if sel.any():
            out += np.bincount(pix[sel], minlength=npx)
    return out.astype(np.int32)


def _mask_count(pixel: NDArray[np.int32], mask: NDArray[np.bool_], npx: int,
                ) -> NDArray[np.int32]:
    """Points in ``mask`` per pixel (chunked)."""
    out = np.zeros(npx, dtype=np.int64)
    for start in range(0, len(mask), CHUNK):
        sel = mask[start:start + CHUNK]
        if sel.any():
            np.add.at(out, pixel[start:start + CHUNK][sel].astype(np.intp), 1)
    return out.astype(np.int32)


def typical_intensity(intensity: NDArray[np.floating], /) -> float:
    """The scan's typical surface intensity: the median of every 16th point's."""
    sample = np.asarray(intensity[::16], dtype=np.float64)
    sample = sample[np.isfinite(sample)]
    return float(np.median(sample)) if len(sample) else 0.0


def _cos_incidence(proj: Projection, walls: list[Wall], pix_wall: NDArray[np.int16],
                   flat: NDArray[np.int64], /) -> NDArray[np.float64]:
    """Cosine of the angle at which the centre ray of each pixel in ``flat`` meets its
    wall (``pix_wall`` >= 0 there)."""
    if len(flat) == 0:
        return np.zeros(0)
    rows, cols = np.divmod(flat, proj.width)
    # The angles' cosines and sines per row and per column, gathered: the same values as
    # computed per pixel, without a cosine and a sine for each of millions of pixels.
    cos_az, sin_az, cos_el = _angle_tables(proj)
    k = pix_wall[flat]
    nx = np.array([wl.normal[0] for wl in walls])[k]
    ny = np.array([wl.normal[1] for wl in walls])[k]
    return np.abs(nx * cos_az[cols] + ny * sin_az[cols]) * cos_el[rows]


def _angle_tables(proj: Projection, /) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                NDArray[np.float64]]:
    """cos and sin of each column's centre azimuth, and cos of each row's elevation."""
    el = np.radians(proj.row_elevations_deg())
    az = np.radians(proj.column_azimuths_deg())
    return np.cos(az), np.sin(az), np.cos(el)


def pixel_walls(proj: Projection, walls: list[Wall], /) -> NDArray[np.int16]:
    """Index of the first wall each pixel's centre ray crosses within the wall's extent
    (-1: none).

    Walls are vertical, so for pixel (row, col) with elevation ``e`` and azimuth ``a``
    the ray meets wall ``n . x = c`` at ``t = c / (cos e * g(a))`` with
    ``g(a) = n_x cos a + n_y sin a``; the hit's ``u`` coordinate ``c * q(a) / g(a)``
    depends on the column alone and its height ``t sin e`` is separable too. Each wall
    is therefore traced only over the columns whose ``u`` lies on it, in blocks of
    columns, with no per-pixel direction vectors.
    """
    h, w = proj.height, proj.width
    best_k = np.full((h, w), -1, dtype=np.int16)  # at most max_planes walls
    if not walls:
        return best_k.reshape(-1)
    el = np.radians(proj.row_elevations_deg())
    az = np.radians(proj.column_azimuths_deg())
    cos_el, sin_el, cos_az, sin_az = np.cos(el), np.sin(el), np.cos(az), np.sin(az)
    tan_el = sin_el / cos_el
    best_t = np.full((h, w), np.inf)
    block = max(1, PIXEL_CHUNK // h)
    for k, wl in enumerate(walls):
        g = wl.normal[0] * cos_az + wl.normal[1] * sin_az
        q = wl.u_axis[0] * cos_az + wl.u_axis[1] * sin_az
        cols = np.flatnonzero(g < -1e-9)  # rays that run towards the wall's face
        u = wl.c * q[cols] / g[cols]
        cols = cols[(u >= wl.u_range[0]) & (u <= wl.u_range[1])]
        # Runs of consecutive columns, in blocks: the image is written through views.
        cuts = np.flatnonzero(np.diff(cols) != 1) + 1
        for run in np.split(cols, cuts) if len(cols) else []:
            for c0 in range(int(run[0]), int(run[-1]) + 1, block):
                c1 = min(c0 + block, int(run[-1]) + 1)
                gg = g[c0:c1]
                # The hit's height is (c / g) tan(e): only rows whose tan(e) can put it
                # inside [z0, z1] for some column of the block are traced.
                lo = min(wl.z_range[0] * float(np.max(gg)) / wl.c,
                         wl.z_range[0] * float(np.min(gg)) / wl.c)
                hi = max(wl.z_range[1] * float(np.max(gg)) / wl.c,
                         wl.z_range[1] * float(np.min(gg)) / wl.c)
                # tan_el falls with the row: rows r0..r1-1 have tan(e) in [lo, hi].
                r0 = int(np.searchsorted(-tan_el, -hi, side="left"))
                r1 = int(np.searchsorted(-tan_el, -lo, side="right"))
                r0, r1 = max(r0 - 1, 0), min(r1 + 1, h)
                if r1 <= r0:
                    continue
                t = wl.c / (cos_el[r0:r1, None] * gg[None, :])  # > 0: c, g < 0
                z = t * sin_el[r0:r1, None]
                bt = best_t[r0:r1, c0:c1]
                better = (z >= wl.z_range[0]) & (z <= wl.z_range[1]) & (t < bt)
                bt[better] = t[better]
                best_k[r0:r1, c0:c1][better] = k
    return best_k.reshape(-1)


def classify(points: NDArray[np.float64], scanner: NDArray[np.float64], proj: Projection,
              walls: list[Wall], covered: NDArray[np.bool_], *, params: OpeningsParams,
              previous: Classes | None = None,
              kept: list[int] | None = None,
              intensity: NDArray[np.floating] | None = None,
              dim_below: float | None = None,
              first_returns: NDArray[np.int32] | None = None) -> Classes:
    """Classes for ``walls``. Given the ``previous`` result for a longer wall list of
    which ``kept`` are the survivors, only points of pixels whose wall changed are
    classified again.

    With ``intensity`` (N,) and ``dim_below``, returns on a wall's plane dimmer than
    ``dim_below`` times the cosine of their incidence count with the behind-points
    towards a through pixel, wherever at
    least one point of the pixel lies behind the plane: glass that returns from the
    pane near normal incidence, with reflections or the space beyond behind it, looks
    solid otherwise. A dark surface has nothing behind it and stays on the wall.

    With ``first_returns`` (H * W, :func:`first_return_count`), a bin within
    ``NEAR_NORMAL_DEG`` of its wall's normal counts its rays by their first returns (see
    ``NEAR_NORMAL_DEG``)."""
    n = points.shape[0]
    npx = proj.height * proj.width
    pix_wall = pixel_walls(proj, walls)
    changed: NDArray[np.bool_] | None = None
    if previous is not None and kept is not None:
        old = previous.pix_wall
        lut = np.full(max(int(old.max(initial=-1)), max(kept, default=-1)) + 2, -2,
                      dtype=np.int64)
        lut[0] = -1  # lut[k + 1]: the new index of old wall k, -2 if dropped
        for k_new, k_old in enumerate(kept):
            lut[k_old + 1] = k_new
        changed = np.append(lut[old.astype(np.int64) + 1] != pix_wall, False)  # slot for -1
        cls = previous.point_cls.copy()
    else:
        cls = np.full(n, -1, dtype=np.int8)
    dim_on: NDArray[np.bool_] | None = None
    if intensity is not None and dim_below is not None:
        dim_on = (previous.dim_on.copy() if previous is not None
                  and previous.dim_on is not None else np.zeros(n, dtype=bool))
    # Per point: class relative to its pixel's first wall, from its own ray.
    normals = np.array([wl.normal for wl in walls]) if walls else np.zeros((0, 3))
    cs = np.array([wl.c for wl in walls]) if walls else np.zeros(0)
    done = kernels.wall_classes(points, proj.pixel, pix_wall, changed, normals, cs, scanner,
                                params.behind_m, params.front_m, intensity, dim_below, cls,
                                dim_on)
    for start in range(0, 0 if done else n, CHUNK):
        stop = min(start + CHUNK, n)
        pix = proj.pixel[start:stop].astype(np.int64)
        if changed is not None:
            redo = changed[pix]
            if not redo.any():
                continue
            cls[start:stop][redo] = -1
            if dim_on is not None:
                dim_on[start:stop][redo] = False
        wk = np.where(pix >= 0, pix_wall[np.maximum(pix, 0)], -1)
        sel = np.flatnonzero((wk >= 0) & redo) if changed is not None else np.flatnonzero(wk >= 0)
        if len(sel) == 0:
            continue
        # Walls are vertical (n_z = 0): the point's own ray meets its wall at range
        # t = c r / (n . rel), with n . rel from the x and y columns; 1-D temporaries only.
        block = points[start:stop]
        kk = wk[sel]
        dx = block[sel, 0] - scanner[0]
        dy = block[sel, 1] - scanner[1]
        dz = block[sel, 2] - scanner[2]
        r = np.sqrt(dx * dx + dy * dy + dz * dz)
        dot = normals[kk, 0] * dx + normals[kk, 1] * dy
        del dx, dy, dz
        with np.errstate(divide="ignore", invalid="ignore"):
            dr = r * (1.0 - cs[kk] / dot)
        c = np.full(len(sel), ON, dtype=np.int8)
        c[dr > params.behind_m] = BEHIND
        c[dr < -params.front_m] = FRONT
        cls[start + sel] = c
        if dim_on is not None and intensity is not None and dim_below is not None:
            # Lambertian surfaces dim with the cosine of incidence; glass is dim even
            # head-on, where it returns most.
            with np.errstate(divide="ignore", invalid="ignore"):
                cos_inc = np.abs(dot) / r
            inten = np.asarray(intensity[start:stop])[sel]
            dim_on[start + sel] = (c == ON) & (inten < dim_below * cos_inc)
    counted = kernels.class_counts(proj.pixel, cls, dim_on, npx)
    if counted is not None:
        n_behind, n_front, n_dim_on = counted
    else:
        n_behind = _class_count(proj.pixel, cls, BEHIND, npx)
        n_front = _class_count(proj.pixel, cls, FRONT, npx)
        if dim_on is not None:
            n_dim_on = _mask_count(proj.pixel, dim_on, npx)
    n_all = proj.count.reshape(-1)
    fast = kernels.pixel_classes(
        pix_wall, n_all, n_behind, n_front, n_dim_on if dim_on is not None else None,
        first_returns, covered, proj.width, normals, _angle_tables(proj), GRAZING_COS,
        NEAR_NORMAL_COS, params.through_fraction)
    if fast is not None:
        through, front, on_px, near_normal = fast
    else:
        on_wall = pix_wall >= 0
        passed = n_behind.astype(np.int64)
        if dim_on is not None:
            passed += np.where(n_behind > 0, n_dim_on, 0)
        empty = on_wall & (n_all == 0) & covered
        empty[empty] = _cos_incidence(proj, walls, pix_wall, np.flatnonzero(empty)) >= GRAZING_COS
        on_flat = np.flatnonzero(on_wall)
        near_normal = np.zeros(npx, dtype=bool)
        near_normal[on_flat] = _cos_incidence(proj, walls, pix_wall, on_flat) >= NEAR_NORMAL_COS
        rays = n_all.copy()
        if first_returns is not None and near_normal.any():
            by_ray = near_normal & (first_returns > 0)
            rays[by_ray] = first_returns[by_ray]
            passed = np.where(by_ray, np.minimum(passed, rays), passed)
        through = on_wall & (((n_all > 0) & (passed > params.through_fraction * rays)) | empty)
        front = on_wall & (n_all > 0) & (n_front > 0.5 * n_all) & ~through
        on_px = on_wall & (n_all > 0) & ~through & ~front
    if dim_on is not None and intensity is not None and dim_below is not None:
        panes = dim_panes(proj, cls, intensity, DIM_PANE_RATIO / DIM_RETURN_RATIO * dim_below,
                          through, on_px, n_behind, near_normal, pix_wall)
        through = through | panes
        on_px = on_px & ~panes
    through = through & ~lost_returns(through, n_all, pix_wall, covered, proj.height,
                                      proj.width)
    hidden = behind_sparse_front(through, front, n_all, pix_wall, proj.height, proj.width)
    through = through & ~hidden
    front = front | hidden
    return Classes(pix_wall=pix_wall, point_cls=cls, n_all=n_all, through=through,
                   front=front, on_px=on_px, n_behind=n_behind, dim_on=dim_on,
                   near_normal=near_normal)


def dim_panes(proj: Projection, point_cls: NDArray[np.int8], intensity: NDArray[np.floating],
              dim_below: float, through: NDArray[np.bool_], on_px: NDArray[np.bool_],
              n_behind: NDArray[np.int32], near_normal: NDArray[np.bool_],
              pix_wall: NDArray[np.int16], /) -> NDArray[np.bool_]:
    """On-wall bins (H * W,) that are a pane returning head-on: to be read as through.

    Near normal incidence glass returns from the pane itself: 96 % of the rays at 0-5
    degrees on a real glass wall, dimly (``DIM_PANE_RATIO``). Where a dual-return sensor
    also records an echo behind it, the bin is through already (:func:`classify`);
    where it does not (a quarter of the rays there; more where what is behind the pane,
    or what it mirrors, is too far to return), the bin held only the pane's return and
    stood as wall, and a pane right in front of the sensor was a wall with a ring of
    openings around it. A bin within ``NEAR_NORMAL_DEG`` of its wall's normal whose
    points all lie on the plane, dimmer than ``dim_below``, is such a pane where the run
    of through and such bins around it (4-connected, on the same wall) holds
    ``DIM_PANE_THROUGH_SHARE`` through bins and one with a point behind the plane."""
    npx = proj.height * proj.width
    out = np.zeros(npx, dtype=bool)
    candidates = on_px & near_normal
    if not candidates.any():
        return out
    picked = []  # the bins of the dim points on the plane in candidate bins
    for start in range(0, len(point_cls), CHUNK):
        stop = min(start + CHUNK, len(point_cls))
        pix = proj.pixel[start:stop]
        sel = (point_cls[start:stop] == ON) & (np.asarray(intensity[start:stop]) < dim_below)
        sel[sel] = candidates[pix[sel]]
        picked.append(pix[sel])
    n_dim = np.bincount(np.concatenate(picked), minlength=npx)
    dim = candidates & (n_dim >= proj.count.reshape(-1))
    if not dim.any():
        return out
    for k in np.unique(pix_wall[dim]):
        on_wall = pix_wall == k
        run = ((through | dim) & on_wall).reshape(proj.height, proj.width).astype(np.uint8)
        n_lab, labels = cv2.connectedComponents(run, connectivity=4)
        flat = labels.reshape(-1)
        size = np.bincount(flat, minlength=n_lab)
        n_through = np.bincount(flat[through & on_wall], minlength=n_lab)
        n_passed = np.bincount(flat[through & on_wall & (n_behind > 0)], minlength=n_lab)
        glass = (n_through >= DIM_PANE_THROUGH_SHARE * size) & (n_passed > 0)
        glass[0] = False
        out |= dim & glass[flat]
    return out


def _nearest_known(known: NDArray[np.bool_], /) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Per bin of an (H, W) image, the column of the nearest ``known`` bin at or before
    it and at or after it in its row (-1 and W where there is none)."""
    w = known.shape[1]
    cols = np.arange(w, dtype=np.int32)
    before = np.maximum.accumulate(np.where(known, cols, np.int32(-1)), axis=1)
    after = np.minimum.accumulate(np.where(known, cols, np.int32(w))[:, ::-1], axis=1)[:, ::-1]
    return before, after


def _leaks(empty_any: NDArray[np.bool_], no_wall: NDArray[np.bool_], /) -> NDArray[np.bool_]:
    """Per bin of an (H, W) image: ``empty_any`` and in a run of such bins along its row
    that holds a ``no_wall`` bin."""
    h, w = empty_any.shape
    flat = empty_any.reshape(-1)
    # a new run starts at every empty bin whose left neighbour (in its row) is not empty
    start = flat.copy()
    start[1:] &= ~flat[:-1]
    start[::w] = flat[::w]
    run = np.cumsum(start) - 1
    hit = np.zeros(int(start.sum()), dtype=bool)
    sel = flat & no_wall.reshape(-1)
    hit[run[sel]] = True
    out = np.zeros(h * w, dtype=bool)
    out[flat] = hit[run[flat]]
    return out.reshape(h, w)


def _ends_through(anchor: NDArray[np.bool_], passed: NDArray[np.bool_],
                  wall: NDArray[np.int16], /) -> tuple[NDArray[np.int32], NDArray[np.bool_]]:
    """Along each row of (H, W) images: per bin, the number of bins between the nearest
    ``anchor`` bins before and after it (the int32 maximum where one side has none), and
    whether one of those two went through (``passed``) the bin's own wall."""
    before, after = _nearest_known(anchor)
    w = anchor.shape[1]
    rows = np.arange(anchor.shape[0])[:, None]
    has_b, has_a = before >= 0, after < w
    gap = np.where(has_b & has_a, after - before - 1, np.iinfo(np.int32).max).astype(np.int32)
    b = np.maximum(before, 0)
    a = np.minimum(after, w - 1)
    ends = ((has_b & passed[rows, b] & (wall[rows, b] == wall))
            | (has_a & passed[rows, a] & (wall[rows, a] == wall)))
    return gap, ends


def _near(holes: NDArray[np.bool_], /, *, along_rows: bool | None = None) -> NDArray[np.bool_]:
    """Per bin of an (H, W) image: within ``LOST_RUN_BINS`` bins of a ``holes`` bin along
    its row (``along_rows`` True), its column (False), or either (None)."""
    side = 2 * LOST_RUN_BINS + 1
    src = holes.astype(np.uint8)
    out = np.zeros(holes.shape, dtype=bool)
    if along_rows is None or along_rows:
        out |= np.asarray(cv2.dilate(src, np.ones((1, side), np.uint8))) > 0
    if along_rows is None or not along_rows:
        out |= np.asarray(cv2.dilate(src, np.ones((side, 1), np.uint8))) > 0
    return out


def _mostly(part: NDArray[np.bool_], whole: NDArray[np.bool_], /) -> NDArray[np.bool_]:
    """Per bin of an (H, W) image: ``part`` holds at least half of the ``whole`` bins in
    the box of ``2 * LOST_RUN_BINS + 1`` bins a side around it."""
    side = 2 * LOST_RUN_BINS + 1
    n_part = np.asarray(cv2.boxFilter(part.astype(np.float32), -1, (side, side),
                                      normalize=False, borderType=cv2.BORDER_CONSTANT))
    n_whole = np.asarray(cv2.boxFilter(whole.astype(np.float32), -1, (side, side),
                                       normalize=False, borderType=cv2.BORDER_CONSTANT))
    return np.asarray(n_part >= 0.5 * np.maximum(n_whole, 1.0))


def behind_sparse_front(through: NDArray[np.bool_], front: NDArray[np.bool_],
                        n_all: NDArray[np.int32], pix_wall: NDArray[np.int16], height: int,
                        width: int, /) -> NDArray[np.bool_]:
    """Through bins without a return (H * W,) inside the shadow of a near surface that
    kept a return in only some of its bins: no rays that went through the wall.

    A cloud thinned after the scan keeps about one point per cell of the thinning's size
    on every surface, whatever its range, while a bin's footprint shrinks with the
    range: a bin of 0.35 degrees is 1.2 cm across at 2 m, and a surface there keeps a
    point in a few of the bins a 5 cm cell covers. A near occluder, a column or a table
    in front of a window, is then a scatter of bins with one or two returns among empty
    ones (of the 4250 bins of the realistic hall whose clean scan sees something in
    front of its curtain wall, 196 are empty once thinned to 5 cm, 165 of them read as
    rays through). Across a column standing in front of a mullion they joined the panes
    on both sides into one opening. An empty bin whose nearest bins with returns along
    its row, or along its column, are both in front of the wall and at most
    ``LOST_RUN_BINS`` apart lies inside the occluder's outline, and its ray met the
    occluder too: it is read as in front. Beside an occluder, where the bins on one
    side are the window's, it stays through. (Asked instead whether most of the bins
    with returns in the box of ``2 * LOST_RUN_BINS + 1`` around it were in front, the
    ring64 halls lost three windows, whose bins are 0.2-0.3 m across on their curtain
    walls.)
    """
    h, w = height, width
    na = n_all.reshape(h, w)
    empty = through.reshape(h, w) & (na == 0)
    if not empty.any():
        return np.zeros(h * w, dtype=bool)
    known = (pix_wall.reshape(h, w) >= 0) & (na > 0)
    fr = front.reshape(h, w) & known
    inside = _between_front(known, fr) | _between_front(known.T, fr.T).T
    return (empty & inside).reshape(-1)


def _between_front(known: NDArray[np.bool_], front: NDArray[np.bool_], /) -> NDArray[np.bool_]:
    """Per bin of an (H, W) image: the nearest ``known`` bins before and after it in
    its row are both ``front`` and at most ``LOST_RUN_BINS`` bins apart."""
    before, after = _nearest_known(known)
    n = known.shape[1]
    rows = np.arange(known.shape[0])[:, None]
    return ((before >= 0) & (after < n) & (after - before - 1 <= LOST_RUN_BINS)
            & front[rows, np.maximum(before, 0)] & front[rows, np.minimum(after, n - 1)])


def lost_returns(through: NDArray[np.bool_], n_all: NDArray[np.int32],
                 pix_wall: NDArray[np.int16], covered: NDArray[np.bool_], height: int,
                 width: int, /) -> NDArray[np.bool_]:
    """Through bins without a return (H * W,) that are better read as returns lost than
    as rays that went through a wall.

    A pulse that brings nothing back is a ray through glass or an opening only where
    the bins around it say so. Real scanners also lose returns of their own: single
    pulses at random (8-17 % of the pulses of a real hand-held 64-ring lidar returned
    nothing), and whole packets (an Ouster packet holds 16 azimuth columns of every
    ring), which cross walls as strips of a few scan lines in the file's order, or as
    columns across the whole view. So the empty bins on a wall are read from the bins
    around them, on the scan's own raster:

    - A run of empty bins that reaches, along its row or its column, beyond the walls
      into bins with no wall in view is returns lost (glass cannot empty the floor or
      the ceiling), except where the nearest bins across the run went through the same
      wall: a lost column across a window stays in the window.
    - A bin whose run is at most ``LOST_RUN_BINS`` long along its row or its column
      (a lost pulse, a strip of a few scan lines) went through where a bin with
      returns at an end of that short run did: inside a window it stays window, on a
      wall it stays wall. The long way along a strip is not asked for its ends (they
      are the windows the strip runs between), only whether a bin within
      ``LOST_RUN_BINS`` along it went through: a lost strip holds no return along its
      own line, a pane as narrow between its mullions does. It went through, too,
      where empty bins are half of the wall's bins in the box of
      ``2 * LOST_RUN_BINS + 1`` around it (a pane with a few returns of its own on
      its plane, over a hole: random dropouts of 5-20 %, or a strip of three lines in
      a box of seven, stay under half), or within ``LOST_RUN_BINS`` along its row or
      column of a hole (next item): the hole's ragged edge.
    - A bin whose runs are longer both ways is a hole in its own right (glass with
      nothing in range behind it, or a passage) and went through.
    """
    h, w = height, width
    out = np.zeros(h * w, dtype=bool)
    if h * w == 0:
        return out
    thr = through.reshape(h, w)
    na = n_all.reshape(h, w)
    wall = pix_wall.reshape(h, w)
    empty = thr & (na == 0)
    if not empty.any():
        return out
    known = (wall >= 0) & (na > 0)
    passed = thr & known
    empty_any = (na == 0) & covered.reshape(h, w)
    no_wall = wall < 0
    leak_r = _leaks(empty_any, no_wall)
    leak_c = _leaks(empty_any.T, no_wall.T).T
    gap_r, ends_r = _ends_through(known, passed, wall)
    gap_c, ends_c = (a.T for a in _ends_through(known.T, passed.T, wall.T))
    gap = np.minimum(gap_r, gap_c)
    leaking = empty & (leak_r | leak_c)
    inner = empty & ~leaking
    keep = (((gap_r <= LOST_RUN_BINS) & ends_r) | ((gap_c <= LOST_RUN_BINS) & ends_c)
            | ((gap_r <= LOST_RUN_BINS) & _near(passed, along_rows=False))
            | ((gap_c <= LOST_RUN_BINS) & _near(passed, along_rows=True))
            | _mostly(empty, known | empty) | _near(inner & (gap > LOST_RUN_BINS)))
    lost = inner & (gap <= LOST_RUN_BINS) & ~keep
    if leaking.any():
        # across a leaking run: the nearest bins with returns or that stay holes
        anchor = known | (inner & ~lost)
        anchor_through = passed | (inner & ~lost)
        _, across_r = _ends_through(anchor.T, anchor_through.T, wall.T)  # leak along a row
        _, across_c = _ends_through(anchor, anchor_through, wall)       # along a column
        keep = (leak_r & across_r.T) | (leak_c & across_c)
        lost |= leaking & ~keep
    return lost.reshape(-1)


def first_surface(points: NDArray[np.float64], scanner: NDArray[np.float64],
                   proj: Projection, cl: Classes, /, *,
                   intensity: NDArray[np.floating] | None, release: bool = False,
                   ) -> tuple[NDArray[np.float32], NDArray[np.float32] | None]:
    """Mean range and intensity per pixel of the points that are not behind a wall (NaN
    where there are none).

    All points' sums come from the projection (``mean * count``); the behind-points'
    values are taken away from them in place, in a chunked pass over those points only,
    so the cloud is not read again. A projection made without its mean (or mean
    intensity) costs one more pass. Without ``intensity`` the intensity is None. With
    ``release`` the projection's statistics images are released as soon as each has
    been used (range first, then intensity), which keeps the memory peak down.
    """
    npx = proj.height * proj.width
    n_all = proj.count.reshape(-1)
    behind = cl.point_cls == BEHIND
    n_first = n_all - cl.n_behind
    safe = np.maximum(n_first, np.int32(1))
    none = n_first == 0
    del n_first

    def first_mean(values: str) -> NDArray[np.float32]:
        mean = proj.mean if values == "range" else proj.intensity_mean
        if mean is not None and mean.size == npx:
            acc = mean.reshape(-1) * n_all
        else:  # a projection made without this statistic: sum it here
            acc = np.zeros(npx)
            _scatter_sums(points, scanner, proj.pixel, None, acc, values=values,
                          intensity=intensity, sign=1.0)
        del mean
        if release:
            proj.release_statistics("mean" if values == "range" else "intensity_mean")
        _scatter_sums(points, scanner, proj.pixel, behind, acc, values=values,
                      intensity=intensity, sign=-1.0)
        acc /= safe
        acc[none] = np.nan
        return acc.astype(np.float32)

    first_range = first_mean("range")
    first_intensity = first_mean("intensity") if intensity is not None else None
    if release:
        proj.release_statistics()
    return first_range, first_intensity


def _scatter_sums(points: NDArray[np.float64], scanner: NDArray[np.float64],
                  pixel: NDArray[np.int32], mask: NDArray[np.bool_] | None,
                  acc: NDArray[np.float64], /, *, values: str,
                  intensity: NDArray[np.floating] | None, sign: float) -> None:
    """Add (``sign`` 1) or take away (-1) the ``values`` (``range`` or ``intensity``)
    of the points in ``mask`` (all valid points when None) to per-pixel sums, in place,
    ``CHUNK`` points at a time."""
    for start in range(0, len(points), CHUNK):
        stop = min(start + CHUNK, len(points))
        pix = pixel[start:stop]
        sel = np.flatnonzero(pix >= 0 if mask is None else mask[start:stop])
        if len(sel) == 0:
            continue
        pix = pix[sel].astype(np.intp)
        if values == "range":
            block = points[start:stop]
            dx = block[sel, 0] - scanner[0]
            dy = block[sel, 1] - scanner[1]
            dz = block[sel, 2] - scanner[2]
            vals = np.sqrt(dx * dx + dy * dy + dz * dz)
            del dx, dy, dz
        else:
            assert intensity is not None
            vals = np.asarray(intensity[start:stop], dtype=np.float64)[sel]
        if sign < 0:
            np.negative(vals, out=vals)
        np.add.at(acc, pix, vals)
