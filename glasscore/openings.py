"""The ``openings`` method (preset ``physics``): walls as planes, glass where rays went through.

The thesis looks for rectangles in an image of range variance and so depends on
contours closing (§5.4.2). This method uses what the laser physics gives instead:

1. **Walls.** Vertical planes found by sequential RANSAC on a seeded subsample of the
   points, each sample weighted by its squared range so that a plane's weight is its
   visible area, not its point count (near furniture must not outweigh far walls).
   Planes narrower or lower than ``min_wall_extent_m`` (columns, beams) are not walls.
2. **Per pixel, the first wall along the ray.** Every pixel of the scanner-centred grid
   is assigned the nearest wall plane whose extent its centre ray crosses.
3. **Per point, on / behind / in front.** Each point is compared with the range at
   which its own ray meets that wall: *behind* means the ray went through the wall's
   plane (glass, an open doorway, or the ghost of a reflection); *in front* means
   something occludes the wall (a beam, a desk) and says nothing about it.
4. **Openings.** Pixels where most points are behind, or where no point came back at
   all although the wall is in view, are *through* pixels. Occluded pixels between
   through pixels are bridged (beams in front of a curtain wall); *on* pixels never are,
   so mullions keep neighbouring panes apart. Each connected region becomes a rectangle
   in the wall's own 2D coordinates (horizontal ``u``, vertical ``z``), where the
   spherical image's perspective no longer distorts it.
5. **Kind.** Behind-points are mirrored about the wall plane; where the mirrored point
   lands on a surface the scanner saw directly, the point was a reflection (a ghost).
   Mostly reflections: ``mirror``. Pane returns (points on the plane inside the opening)
   or some reflections: ``glass``. Neither: ``opening`` (an open doorway or hole).
   Mirrored points at floor or ceiling height are not counted: a horizontal surface
   mirrored about a vertical plane lands on itself and would match for any opening.

Flat isolated surfaces and beams, the thesis's false positives, have nothing behind
them, so they produce no through pixels at all. Windows in sloped roofs are out of
scope (walls are vertical), as they are for the thesis's verticality score.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from glasscore.geometry import Rectangle, in_rectangle_slab
from glasscore.params import OpeningsParams
from glasscore.projection import Projection, angles_deg, direction_of, pixel_of
from glasscore.regions import pixel_set_indices, split_by_label
from glasscore.result import Candidate

log = logging.getLogger(__name__)

ON, BEHIND, FRONT = 0, 1, 2
CHUNK = 4_000_000
PIXEL_CHUNK = 1_000_000
STEP_SAMPLE = 1_000_000
MIN_WALL_DISTANCE_M = 0.3
MIN_WALL_COS = 0.15
GIANT_OPENING_SHARE = 0.4
MIRROR_DENSITY = 0.4
REVEAL_DEPTH_M = 0.3
DIM_GHOST_RATIO = 0.45
DIM_GHOST_SHARE = 0.03
MIN_DIM_GHOSTS = 8
MAX_MIRROR_PERPENDICULAR_SHARE = 0.5


@dataclass(frozen=True)
class Wall:
    """A vertical plane ``n . x = c`` (relative to the scanner), ``n`` horizontal, unit,
    pointing towards the scanner (``c < 0``), with its extent along ``u`` and ``z``."""

    normal: NDArray[np.float64]
    c: float
    u_axis: NDArray[np.float64]
    u_range: tuple[float, float]
    z_range: tuple[float, float]


@dataclass
class Opening:
    """One detected opening on a wall, with its evidence."""

    wall: int
    rect: Rectangle
    box: tuple[float, float, float, float]  # u0, u1, z0, z1 in the wall's coordinates
    pixels: NDArray[np.int64]
    bbox_px: tuple[int, int, int, int]
    fill: float
    score: float
    kind: str
    evidence: dict[str, float]
    ghosts: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


# --------------------------------------------------------------------------- step size

def estimate_step_deg(points: NDArray[np.float64], scanner: NDArray[np.float64], /) -> float:
    """The scan's angular sampling step, degrees, from the directions alone.

    Distinct directions are counted on a 0.02 degree occupancy grid (exact duplicates,
    common in merged or re-exported scans, fall together); the solid angle the scan
    covers is the area of the occupied 1 degree cells. ``step = sqrt(solid angle / rays)``.
    Above ``STEP_SAMPLE`` points every k-th point is used and the count of directions
    scaled by k, which holds for any point order (but cannot see exact duplicates).
    Works through the cloud in chunks; non-finite rows are skipped.
    """
    fine = 0.02
    h, w = round(180 / fine), round(360 / fine)
    keys = []
    coarse = np.zeros(180 * 360, dtype=bool)
    stride = max(1, len(points) // STEP_SAMPLE)
    sample = points[::stride]
    for start in range(0, len(sample), CHUNK):
        rel = sample[start:start + CHUNK] - scanner
        x, y, z = rel[:, 0], rel[:, 1], rel[:, 2]
        r = np.sqrt(x * x + y * y + z * z)
        ok = np.isfinite(r) & (r > 0)
        az = np.degrees(np.arctan2(y[ok], x[ok]))
        el = np.degrees(np.arcsin(np.clip(z[ok] / r[ok], -1, 1)))
        row = np.clip(((90.0 - el) / fine).astype(np.int64), 0, h - 1)
        col = np.clip(((az + 180.0) / fine).astype(np.int64), 0, w - 1)
        keys.append(row * w + col)
        crow = np.clip((90.0 - el).astype(np.int64), 0, 179)
        ccol = np.clip((az + 180.0).astype(np.int64), 0, 359)
        coarse[crow * 360 + ccol] = True
    n_dirs = _count_distinct(np.concatenate(keys)) * stride if keys else 0
    rows = np.flatnonzero(coarse) // 360
    el_c = np.radians(90.0 - (rows + 0.5))
    solid = float(np.sum(np.cos(el_c))) * np.radians(1.0) ** 2
    if n_dirs < 10 or solid <= 0:
        return 0.1
    return float(np.degrees(np.sqrt(solid / n_dirs)))


def _count_distinct(values: NDArray[np.int64], /) -> int:
    """Number of distinct values (a sort: numpy's hash-based ``unique`` is slower here)."""
    if len(values) == 0:
        return 0
    s = np.sort(values)
    return 1 + int(np.count_nonzero(s[1:] != s[:-1]))


def auto_deg_per_px(points: NDArray[np.float64], scanner: NDArray[np.float64], /, *,
                    points_per_px: float) -> float:
    """Bin size that puts about ``points_per_px`` rays into each bin."""
    step = estimate_step_deg(points, scanner)
    return float(np.clip(step * np.sqrt(points_per_px), 0.02, 3.0))


# --------------------------------------------------------------------------- walls

def sample_normals(points: NDArray[np.float64], scanner: NDArray[np.float64],
                   proj: Projection, flat_pixels: NDArray[np.integer], /) -> NDArray[np.float32]:
    """Surface normals (K, 3) at the given pixels, from their four neighbours' centroids.

    Only the pixels asked for and their neighbours are accumulated (one chunked pass of
    ``np.bincount`` over compact pixel ids), so nothing image-sized is made. Zero where a
    neighbour is empty or lies across a depth jump (more than 10 % of the range): there
    the pixel is an edge, not a surface.
    """
    h, w = proj.height, proj.width
    row, col = np.divmod(np.asarray(flat_pixels, dtype=np.int64), w)
    r_up, r_dn = np.clip(row - 1, 0, h - 1), np.clip(row + 1, 0, h - 1)
    c_l, c_r = np.mod(col - 1, w), np.mod(col + 1, w)
    ring = [row * w + col, row * w + c_r, row * w + c_l, r_dn * w + col, r_up * w + col]
    lut = np.full(h * w + 1, -1, dtype=np.int64)  # spare last slot for pixel -1
    mark = np.zeros(h * w, dtype=bool)
    for p in ring:
        mark[p] = True
    needed = np.flatnonzero(mark)  # sorted, as np.unique would give
    del mark
    lut[needed] = np.arange(len(needed))
    acc = np.zeros((4, len(needed)))
    for start in range(0, len(points), CHUNK):
        ids = lut[proj.pixel[start:start + CHUNK]]
        ok = ids >= 0
        if not ok.any():
            continue
        block = points[start:start + CHUNK][ok]
        ids = ids[ok]
        acc[3] += np.bincount(ids, minlength=len(needed))
        for k in range(3):
            acc[k] += np.bincount(ids, weights=block[:, k] - scanner[k], minlength=len(needed))
    cnt = acc[3]
    cen = (acc[:3] / np.maximum(cnt, 1)).T
    here, right, left, down, up = (cen[lut[p]] for p in ring)
    good = (row > 0) & (row < h - 1)
    for p in ring:
        good &= cnt[lut[p]] > 0
    rng_ = np.linalg.norm(here, axis=1)
    for nb in (right, left, down, up):
        good &= np.abs(np.linalg.norm(nb, axis=1) - rng_) < 0.1 * rng_
    n = np.cross(right - left, down - up)
    norm = np.linalg.norm(n, axis=1)
    good &= norm > 0
    out = np.zeros((len(row), 3), dtype=np.float32)
    out[good] = (n[good] / norm[good, None]).astype(np.float32)
    return out


def find_walls(pts: NDArray[np.float64], normals: NDArray[np.floating], /, *,
               params: OpeningsParams, step_deg: float, n_total: int) -> list[Wall]:
    """Vertical wall planes by sequential, area-weighted RANSAC.

    Parameters
    ----------
    pts : ndarray of shape (M, 3)
        A seeded subsample of the points, relative to the scanner.
    normals : ndarray of shape (M, 3)
        Their surface normals (zero where unknown). A point supports a plane only where
        its surface faces the plane's way, so bands of rays that merely cross a plane
        (floor and ceiling strips along a radial plane) support nothing.
    n_total : int
        Number of points the subsample stands for.
    """
    rng = np.random.default_rng(params.seed)
    r2 = np.einsum("ij,ij->i", pts, pts)
    # Each sample stands for n_total/M rays of solid angle step^2: area ~ r^2.
    area_per = r2 * np.radians(step_deg) ** 2 * (n_total / max(len(pts), 1))
    nrm = np.asarray(normals, dtype=np.float64)
    vertical_surface = np.abs(nrm[:, 2]) < 0.3
    z_lo, z_hi = np.percentile(pts[:, 2], [1, 99])
    alive = vertical_surface.copy()
    walls: list[Wall] = []
    for _ in range(params.max_planes * 2):
        if len(walls) >= params.max_planes:
            break
        idx = np.flatnonzero(alive)
        if len(idx) < 100:
            break
        # Hypotheses from pairs of points more than 0.5 m apart horizontally.
        a = idx[rng.integers(0, len(idx), params.ransac_iterations)]
        b = idx[rng.integers(0, len(idx), params.ransac_iterations)]
        dxy = pts[b, :2] - pts[a, :2]
        length = np.linalg.norm(dxy, axis=1)
        good = length > 0.5
        if not good.any():
            break
        t = dxy[good] / length[good, None]
        normals2 = np.column_stack([-t[:, 1], t[:, 0]])
        cs = np.einsum("ij,ij->i", normals2, pts[a[good], :2])
        far = np.abs(cs) > MIN_WALL_DISTANCE_M
        if not far.any():
            break
        normals2, cs = normals2[far], cs[far]
        ev = idx if len(idx) <= 60_000 else idx[rng.choice(len(idx), 60_000, replace=False)]
        dist = np.abs(pts[ev, :2] @ normals2.T - cs)
        facing = np.abs(nrm[ev, :2] @ normals2.T) > 0.85
        weight = ((dist < params.plane_tol_m) & facing).T.astype(np.float64) @ area_per[ev]
        best = int(np.argmax(weight))
        n2, c = normals2[best], float(cs[best])
        inl = idx[(np.abs(pts[idx, :2] @ n2 - c) < params.plane_tol_m)
                  & (np.abs(nrm[idx, :2] @ n2) > 0.85)]
        if len(inl) < 30:
            alive[idx[:1]] = False
            continue
        # Least-squares refit of the line in xy, then final inliers.
        xy = pts[inl, :2]
        mean = xy.mean(axis=0)
        _, _, vt = np.linalg.svd(xy - mean, full_matrices=False)
        n2 = vt[1] / np.linalg.norm(vt[1])
        c = float(n2 @ mean)
        near = np.abs(pts[idx, :2] @ n2 - c) < params.plane_tol_m
        alive[idx[near]] = False
        inl = idx[near & (np.abs(nrm[idx, :2] @ n2) > 0.85)]
        if abs(c) <= MIN_WALL_DISTANCE_M:
            continue
        area = float(area_per[inl].sum())
        if area < params.min_wall_area_m2:
            if area < 0.25 * params.min_wall_area_m2:
                break
            continue
        normal = np.array([n2[0], n2[1], 0.0])
        if c > 0:  # orient towards the scanner (the origin): n . 0 - c > 0
            normal, c = -normal, -c
        u_axis = np.array([-normal[1], normal[0], 0.0])
        u = pts[inl] @ u_axis
        zz = pts[inl, 2]
        u_range = _longest_run(u, gap=3.0)
        sel = (u >= u_range[0]) & (u <= u_range[1])
        if sel.sum() < 30:
            continue
        z_range = (max(float(np.percentile(zz[sel], 0.5)), float(z_lo) - 0.5),
                   min(float(np.percentile(zz[sel], 99.5)), float(z_hi) + 0.5))
        if (u_range[1] - u_range[0] < params.min_wall_extent_m
                or z_range[1] - z_range[0] < params.min_wall_extent_m):
            continue
        # A wall is seen across, not along: rays meeting its points at grazing incidence
        # only (area-weighted median cosine below 0.15) mean a band of rays that runs
        # along the plane, an artefact of the scan pattern, not a surface.
        cos_inc = np.abs(c) / np.sqrt(r2[inl][sel])
        if _weighted_median(cos_inc, area_per[inl][sel]) < MIN_WALL_COS:
            continue
        walls.append(Wall(normal=normal, c=c, u_axis=u_axis, u_range=u_range, z_range=z_range))
    walls = _drop_screens(walls)
    log.info("%d wall planes", len(walls))
    return walls


def _weighted_median(values: NDArray[np.float64], weights: NDArray[np.float64]) -> float:
    order = np.argsort(values)
    cum = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cum, 0.5 * cum[-1])])


def _drop_screens(walls: list[Wall]) -> list[Wall]:
    """Drop a plane that stands just in front of a parallel, overlapping wall.

    Columns and beams in front of a curtain wall (thesis §5.4.2), or a row of cupboards
    before a wall, line up into a plane of their own 0.15-1.5 m before the real wall;
    what lies between its members is that wall, not an opening.
    """
    keep = []
    for i, a in enumerate(walls):
        screen = False
        for j, b in enumerate(walls):
            if i == j or float(a.normal @ b.normal) < np.cos(np.radians(10)):
                continue
            gap = (-b.c) - (-a.c)  # b farther from the scanner than a by gap metres
            if not 0.15 <= gap <= 1.5:
                continue
            ua = np.sort([a.u_range[0], a.u_range[1]])
            ub = np.sort([b.u_range[0] * float(a.u_axis @ b.u_axis),
                          b.u_range[1] * float(a.u_axis @ b.u_axis)])
            overlap = min(ua[1], ub[1]) - max(ua[0], ub[0])
            if overlap > 0.5 * min(ua[1] - ua[0], ub[1] - ub[0]):
                screen = True
                break
        if not screen:
            keep.append(a)
    return keep


def _longest_run(u: NDArray[np.float64], *, gap: float) -> tuple[float, float]:
    """The longest stretch of ``u`` values with no empty gap wider than ``gap``."""
    s = np.sort(u)
    if len(s) == 0:
        return (0.0, 0.0)
    lo = max(int(0.002 * len(s)), 0)
    hi = min(len(s) - 1 - int(0.002 * len(s)), len(s) - 1)
    s = s[lo:hi + 1]
    breaks = np.flatnonzero(np.diff(s) > gap)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(s) - 1]])
    k = int(np.argmax(s[ends] - s[starts]))
    return float(s[starts[k]]), float(s[ends[k]])


# --------------------------------------------------------------------------- pixels

def _pixel_dirs(proj: Projection, flat: NDArray[np.int64], du: float = 0.5,
                dv: float = 0.5) -> NDArray[np.float64]:
    rows, cols = np.divmod(flat, proj.width)
    return direction_of(cols + du, rows + dv, proj.deg_per_px)


@dataclass
class _Classes:
    """Per-pixel wall assignment and per-point / per-pixel on-behind-front classes."""

    pix_wall: NDArray[np.int16]
    point_cls: NDArray[np.int8]
    n_all: NDArray[np.int32]
    through: NDArray[np.bool_]
    front: NDArray[np.bool_]
    on_px: NDArray[np.bool_]
    n_behind: NDArray[np.int32]  # points behind their pixel's wall, per pixel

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


def _pixel_walls(proj: Projection, walls: list[Wall], /) -> NDArray[np.int16]:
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
    el = np.radians(90.0 - (np.arange(h) + 0.5) * proj.deg_per_px)
    az = np.radians(-180.0 + (np.arange(w) + 0.5) * proj.deg_per_px)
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


def _classify(points: NDArray[np.float64], scanner: NDArray[np.float64], proj: Projection,
              walls: list[Wall], covered: NDArray[np.bool_], *, params: OpeningsParams,
              previous: _Classes | None = None,
              kept: list[int] | None = None) -> _Classes:
    """Classes for ``walls``. Given the ``previous`` result for a longer wall list of
    which ``kept`` are the survivors, only points of pixels whose wall changed are
    classified again."""
    n = points.shape[0]
    npx = proj.height * proj.width
    pix_wall = _pixel_walls(proj, walls)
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
    # Per point: class relative to its pixel's first wall, from its own ray.
    normals = np.array([wl.normal for wl in walls]) if walls else np.zeros((0, 3))
    cs = np.array([wl.c for wl in walls]) if walls else np.zeros(0)
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        pix = proj.pixel[start:stop].astype(np.int64)
        if changed is not None:
            redo = changed[pix]
            if not redo.any():
                continue
            cls[start:stop][redo] = -1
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
    n_behind = _class_count(proj.pixel, cls, BEHIND, npx)
    n_front = _class_count(proj.pixel, cls, FRONT, npx)
    n_all = proj.count.reshape(-1)
    on_wall = pix_wall >= 0
    through = on_wall & (((n_all > 0) & (n_behind > params.through_fraction * n_all))
                         | ((n_all == 0) & covered))
    front = on_wall & (n_all > 0) & (n_front > 0.5 * n_all) & ~through
    on_px = on_wall & (n_all > 0) & ~through & ~front
    return _Classes(pix_wall=pix_wall, point_cls=cls, n_all=n_all, through=through,
                    front=front, on_px=on_px, n_behind=n_behind)


def _wall_openings(k: int, wall: Wall, proj: Projection, cl: _Classes, cls_img: NDArray[np.int8],
                   *, params: OpeningsParams) -> tuple[list[Opening], bool]:
    """Openings of one wall, and whether the wall is no wall at all (see below)."""
    h, w = proj.height, proj.width
    mask = cl.pix_wall == k
    if not mask.any():
        return [], False
    th = (cl.through & mask).reshape(h, w).astype(np.uint8)
    n_lab, labels = cv2.connectedComponents(th, connectivity=4)
    flat_labels = labels.reshape(-1)
    lab_px = np.flatnonzero(flat_labels > 0)
    by_lab = split_by_label(lab_px, flat_labels[lab_px], n_lab)
    parts = [op for comp in by_lab if len(comp) >= 4
             if (op := _opening_from_pixels(proj, wall, k, comp)) is not None]
    merged = _merge_split_panes(parts, wall, proj, cls_img, params=params)
    wall_counts = cl.n_all[mask & (cl.n_all > 0)]
    rays_per_px = float(np.median(wall_counts)) if len(wall_counts) else 1.0
    extent = (wall.u_range[1] - wall.u_range[0]) * (wall.z_range[1] - wall.z_range[0])
    out = []
    for op in merged:
        area = (op.box[1] - op.box[0]) * (op.box[3] - op.box[2])
        if area * op.fill >= GIANT_OPENING_SHARE * extent:
            # An "opening" covering most of the plane's extent means the plane is no
            # wall: coplanar faces of a column and a beam inside the room, with the rest
            # of the room behind them.
            return [], True
        if _touches_wall_edges(op, wall) >= 2:
            continue
        op.evidence["rays_per_px"] = rays_per_px
        if (op.box[1] - op.box[0] >= params.min_size_m
                and op.box[3] - op.box[2] >= params.min_size_m and op.fill >= params.min_fill):
            out.append(op)
    return out, False


def detect_openings(points: NDArray[np.float64], scanner: NDArray[np.float64],
                    proj: Projection, /, *, params: OpeningsParams,
                    intensity: NDArray[np.floating] | None = None,
                    report: Callable[[float], None] | None = None,
                    ) -> tuple[list[Opening], list[Wall], NDArray[np.uint8]]:
    """Find openings on walls and classify them; see the module docstring.

    Returns the openings, the walls, and a diagnostic image (BGR uint8, same grid as
    ``proj``: on, occluded and through pixels, the openings' boxes coloured by kind).
    The projection's statistics images are
    released once used (:meth:`Projection.release_statistics`; its counts and bins stay),
    so they do not add to the memory peak of the reflection tests.
    """
    step = proj.deg_per_px / 2.0
    rng = np.random.default_rng(params.seed)
    n = len(points)
    rows = (np.sort(rng.choice(n, size=params.sample_points, replace=False))
            if n > params.sample_points else np.arange(n))
    rows = rows[proj.pixel[rows] >= 0]
    walls = find_walls(points[rows] - scanner,
                       sample_normals(points, scanner, proj, proj.pixel[rows]), params=params,
                       step_deg=step, n_total=int(proj.count.sum()))
    if report:
        report(0.3)
    h, w = proj.height, proj.width
    npx = h * w
    # Coverage: the elevation band the scanner sampled (the tripod cone is not "no return").
    rows_with_data = np.flatnonzero(proj.count.sum(axis=1) > 0)
    covered_rows = np.zeros(h, dtype=bool)
    if len(rows_with_data):
        covered_rows[rows_with_data.min() + 1:rows_with_data.max()] = True
    covered = np.repeat(covered_rows, w)

    # Classify, collect openings; drop planes that turn out to be no walls and redo.
    cl: _Classes | None = None
    kept: list[int] | None = None
    for _ in range(4):
        previous, cl = cl, None  # let the old classes go as soon as the new ones exist
        cl = _classify(points, scanner, proj, walls, covered, params=params, previous=previous,
                       kept=kept)
        del previous
        cls_img = cl.image()
        openings: list[Opening] = []
        not_walls = []
        for k, wall in enumerate(walls):
            ops, not_wall = _wall_openings(k, wall, proj, cl, cls_img, params=params)
            openings.extend(ops)
            if not_wall:
                not_walls.append(k)
        if not not_walls:
            break
        log.info("dropping %d planes that are not walls", len(not_walls))
        kept = [k for k in range(len(walls)) if k not in not_walls]
        walls = [walls[k] for k in kept]
    assert cl is not None
    if report:
        report(0.6)

    # First-surface range and intensity per pixel (points not behind a wall), for the
    # reflection test: the projection's per-bin sums less those of the behind-points.
    first_range, first_intensity = _first_surface(points, scanner, proj, cl,
                                                  intensity=intensity, release=True)
    # Floor and ceiling heights from every 16th point are as good as from all of them.
    z_rel = points[::16, 2][proj.pixel[::16] >= 0] - scanner[2]
    z_floor, z_ceil = np.percentile(z_rel, [0.5, 99.5])

    groups = pixel_set_indices(proj.pixel, [op.pixels for op in openings], n_pixels=npx,
                               chunk=CHUNK)
    for op, members in zip(openings, groups, strict=True):
        _evidence(op, points, scanner, members, cl.point_cls, proj, walls, first_range,
                  first_intensity,
                  (float(z_floor), float(z_ceil)), params=params, intensity=intensity)
    if report:
        report(1.0)
    vis = np.zeros((h, w, 3), dtype=np.uint8)
    vis[cl.on_px.reshape(h, w)] = (90, 90, 90)
    vis[cl.front.reshape(h, w)] = (120, 40, 40)
    vis[cl.through.reshape(h, w)] = (0, 160, 255)
    colours = {"glass": (0, 200, 0), "mirror": (255, 0, 255), "opening": (0, 220, 255)}
    for op in openings:
        c0, r0, c1, r1 = op.bbox_px
        cv2.rectangle(vis, (c0, r0), (c1, r1), colours.get(op.kind, (255, 255, 255)), 1)
    return openings, walls, vis


def _first_surface(points: NDArray[np.float64], scanner: NDArray[np.float64],
                   proj: Projection, cl: _Classes, /, *,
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


def _opening_from_pixels(proj: Projection, wall: Wall, k: int,
                         comp: NDArray[np.int64]) -> Opening | None:
    corners = []
    for du, dv in ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)):
        d = _pixel_dirs(proj, comp, du, dv)
        t = wall.c / (d @ wall.normal)
        corners.append(d * t[:, None])
    cu = np.stack([c @ wall.u_axis for c in corners], axis=1)  # (P, 4)
    cz = np.stack([c[:, 2] for c in corners], axis=1)
    if not (np.isfinite(cu).all() and np.isfinite(cz).all()):
        return None
    q = 0.005 if len(comp) > 400 else 0.0
    u0, u1 = np.quantile(cu, [q, 1 - q])
    z0, z1 = np.quantile(cz, [q, 1 - q])
    u0, u1 = max(u0, wall.u_range[0]), min(u1, wall.u_range[1])
    z0, z1 = max(z0, wall.z_range[0]), min(z1, wall.z_range[1])
    # Area of each pixel's footprint on the wall (shoelace over its four corners).
    area = 0.5 * np.abs(np.sum(cu * np.roll(cz, -1, axis=1) - np.roll(cu, -1, axis=1) * cz,
                               axis=1))
    box = (float(u0), float(u1), float(z0), float(z1))
    fill = float(area.sum() / max((u1 - u0) * (z1 - z0), 1e-9))
    rect = _rect_on_wall(wall, box)
    rows, cols = np.divmod(comp, proj.width)
    bbox = (int(cols.min()), int(rows.min()), int(cols.max()), int(rows.max()))
    return Opening(wall=k, rect=rect, box=box, pixels=comp, bbox_px=bbox,
                   fill=min(fill, 1.0), score=0.0, kind="opening", evidence={})


def _rect_on_wall(wall: Wall, box: tuple[float, float, float, float]) -> Rectangle:
    """The rectangle ``u0..u1 x z0..z1`` of a wall, corners BL, BR, TR, TL from the scanner."""
    u0, u1, z0, z1 = box
    up = np.array([0.0, 0.0, 1.0])
    # The plane is n . x = c with n unit and horizontal: n * c is its foot from the scanner.
    center = wall.normal * wall.c + wall.u_axis * 0.5 * (u0 + u1) + up * 0.5 * (z0 + z1)
    right = np.cross(up, wall.normal)  # to the right as seen from the scanner
    right_axis = wall.u_axis * (1.0 if float(right @ wall.u_axis) >= 0 else -1.0)
    hw, hh = 0.5 * (u1 - u0), 0.5 * (z1 - z0)
    corners = np.array([center - right_axis * hw - up * hh, center + right_axis * hw - up * hh,
                        center + right_axis * hw + up * hh, center - right_axis * hw + up * hh])
    return Rectangle(corners=corners, center=center, normal=wall.normal.copy(), u=right_axis,
                     v=up, width_m=u1 - u0, height_m=z1 - z0)


def _touches_wall_edges(op: Opening, wall: Wall, eps: float = 0.05) -> int:
    """On how many sides the opening reaches the wall's extent: a real opening has wall
    around it (a door or a floor-reaching pane may reach the floor, one side)."""
    u0, u1, z0, z1 = op.box
    return int(u0 <= wall.u_range[0] + eps) + int(u1 >= wall.u_range[1] - eps) + \
        int(z0 <= wall.z_range[0] + eps) + int(z1 >= wall.z_range[1] - eps)


def _gap_classes(wall: Wall, proj: Projection, cls_img: NDArray[np.int8],
                 box: tuple[float, float, float, float]) -> tuple[float, float]:
    """Fractions of (occluded, on-wall) pixels over a grid of samples in a wall box."""
    u0, u1, z0, z1 = box
    uu, zz = np.meshgrid(np.linspace(u0, u1, 9), np.linspace(z0, z1, 9))
    pts = (wall.normal * wall.c)[None, :] + uu.reshape(-1, 1) * wall.u_axis[None, :]
    pts[:, 2] = zz.reshape(-1)
    az, el, _ = angles_deg(pts)
    row, col = pixel_of(az, el, proj.deg_per_px)
    c = cls_img[row * proj.width + col]
    return float(np.mean(c == 3)), float(np.mean(c == 1))


def _gap_box(a: tuple[float, float, float, float], b: tuple[float, float, float, float],
             axis: int, *, pad: float = 0.0,
             ) -> tuple[tuple[float, float, float, float], tuple[float, float, float, float],
                        float, tuple[float, float, float, float]]:
    """Two wall boxes ``(u0, u1, z0, z1)`` side by side along ``axis`` (0: u, 1: z): the
    first and second along it, the gap between them, and the gap's own box (across their
    common extent, widened by ``pad`` at both ends along the axis)."""
    lo, hi = (0, 1) if axis == 0 else (2, 3)
    olo, ohi = (2, 3) if axis == 0 else (0, 1)
    first, second = (a, b) if a[lo] <= b[lo] else (b, a)
    g = [0.0, 0.0, 0.0, 0.0]
    g[olo], g[ohi] = max(a[olo], b[olo]), min(a[ohi], b[ohi])
    g[lo], g[hi] = first[hi] - pad, second[lo] + pad
    return first, second, second[lo] - first[hi], (g[0], g[1], g[2], g[3])


def _separator_grid(parts: list[Opening], wall: Wall, proj: Projection,
                    cls_img: NDArray[np.int8]) -> tuple[tuple[float, float] | None, ...]:
    """The regular spacing of visible mullions (along u) and transoms (along z).

    Separators are the narrow gaps between neighbouring pieces that show the wall
    itself. With three or more of them, their spacing is the median step; returns
    ``(first position, spacing)`` per axis, or None.
    """
    grids: list[tuple[float, float] | None] = []
    for axis in (0, 1):
        lo, hi = (0, 1) if axis == 0 else (2, 3)
        olo, ohi = (2, 3) if axis == 0 else (0, 1)
        seps = []
        for i, pa in enumerate(parts):
            for pb in parts[i + 1:]:
                a, b = pa.box, pb.box
                if min(a[ohi], b[ohi]) - max(a[olo], b[olo]) < 0.5 * min(
                        a[ohi] - a[olo], b[ohi] - b[olo]):
                    continue
                first, second, gap, g = _gap_box(a, b, axis, pad=0.02)
                if not -0.05 <= gap <= 0.3:
                    continue
                _, on_wall = _gap_classes(wall, proj, cls_img, g)
                if on_wall > 0.2:
                    seps.append(0.5 * (first[hi] + second[lo]))
        seps = sorted(set(np.round(seps, 1)))
        if len(seps) >= 3:
            steps = np.diff(seps)
            step = float(np.median(steps[steps > 0.3])) if np.any(steps > 0.3) else 0.0
            grids.append((float(seps[0]), step) if step > 0.3 else None)
        else:
            grids.append(None)
    return tuple(grids)


def _on_grid(x: float, grid: tuple[float, float] | None, *, tol: float) -> bool:
    if grid is None:
        return False
    x0, step = grid
    k = round((x - x0) / step)
    return abs(x - (x0 + k * step)) <= tol


def _merge_split_panes(parts: list[Opening], wall: Wall, proj: Projection,
                       cls_img: NDArray[np.int8], *, params: OpeningsParams) -> list[Opening]:
    """Join pieces of one pane that an occluder in front (a beam, a column) cut apart.

    Two pieces join when they line up (same extent across the gap within 0.15 m or 15 %),
    the gap is at most ``bridge_m`` and is mostly occluded; a gap showing the wall itself
    (a mullion, a transom) keeps them apart.
    """
    ops = list(parts)
    # Panes of a curtain wall are alike: where a wall has a grid of them, two pieces that
    # are each nearly a whole pane are two panes with an occluded mullion between them.
    typical = (np.median([o.box[1] - o.box[0] for o in ops]),
               np.median([o.box[3] - o.box[2] for o in ops])) if len(ops) >= 4 else None
    grids = _separator_grid(ops, wall, proj, cls_img)
    changed = True
    while changed:
        changed = False
        for i in range(len(ops)):
            for j in range(i + 1, len(ops)):
                a, b = ops[i].box, ops[j].box
                for axis in (0, 1):  # 0: side by side along u, 1: stacked along z
                    lo, hi = (0, 1) if axis == 0 else (2, 3)
                    olo, ohi = (2, 3) if axis == 0 else (0, 1)
                    size = min(a[ohi] - a[olo], b[ohi] - b[olo])
                    tol = max(0.15, 0.15 * size)
                    if abs(a[olo] - b[olo]) > tol or abs(a[ohi] - b[ohi]) > tol:
                        continue
                    if typical is not None and min(a[hi] - a[lo], b[hi] - b[lo]) >= \
                            0.75 * typical[axis]:
                        continue
                    first, second, gap, g = _gap_box(a, b, axis)
                    if gap > params.bridge_m:
                        continue
                    centre = 0.5 * (first[hi] + second[lo])
                    if _on_grid(centre, grids[axis], tol=max(0.5 * gap, 0.1)):
                        continue  # a mullion (transom) of the wall's grid hides there
                    if gap > 0.02:
                        occluded, on_wall = _gap_classes(wall, proj, cls_img, g)
                        if occluded < 0.6 or on_wall > 0.2:
                            continue
                    box = (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))
                    area_a = (a[1] - a[0]) * (a[3] - a[2]) * ops[i].fill
                    area_b = (b[1] - b[0]) * (b[3] - b[2]) * ops[j].fill
                    pa, pb = ops[i].bbox_px, ops[j].bbox_px
                    ops[i] = Opening(
                        wall=ops[i].wall, rect=_rect_on_wall(wall, box), box=box,
                        pixels=np.concatenate([ops[i].pixels, ops[j].pixels]),
                        bbox_px=(min(pa[0], pb[0]), min(pa[1], pb[1]), max(pa[2], pb[2]),
                                 max(pa[3], pb[3])),
                        fill=min(1.0, (area_a + area_b) / max((box[1] - box[0])
                                                               * (box[3] - box[2]), 1e-9)),
                        score=0.0, kind="opening", evidence={})
                    del ops[j]
                    changed = True
                    break
                if changed:
                    break
            if changed:
                break
    return ops


def _evidence(op: Opening, points: NDArray[np.float64], scanner: NDArray[np.float64],
              members: NDArray[np.int64], cls: NDArray[np.int8], proj: Projection,
              walls: list[Wall], first_range: NDArray[np.float32],
              first_intensity: NDArray[np.float32] | None, z_band: tuple[float, float], *,
              params: OpeningsParams, intensity: NDArray[np.floating] | None) -> None:
    rel = points[members] - scanner
    c = cls[members]
    inside = in_rectangle_slab(rel, op.rect, grow_m=-0.08, slab_m=params.behind_m)
    n_behind = int(np.count_nonzero(c == BEHIND))
    n_pane = int(np.count_nonzero((c == ON) & inside))
    n_front = int(np.count_nonzero(c == FRONT))
    # Reflections: mirror behind-points about the wall; a ghost lands on a seen surface.
    # Floor and ceiling heights are left out: a horizontal surface mirrored about a
    # vertical plane lands on itself and would match for any opening.
    is_behind = c == BEHIND
    z_floor, z_ceil = z_band
    in_band = (rel[:, 2] > z_floor + 0.15) & (rel[:, 2] < z_ceil - 0.15)
    test_idx = np.flatnonzero(is_behind & in_band)
    beh = rel[test_idx]
    n_tested = len(beh)
    n_reflect = 0
    best_offset = 0.0
    best_hit = np.zeros(0, dtype=bool)
    best_pix = np.zeros(0, dtype=np.int64)
    if n_tested:
        # The pane may sit back in its reveal, behind the wall's plane: the reflecting
        # plane is searched in 2.5 cm steps up to REVEAL_DEPTH_M behind the wall.
        nrm = op.rect.normal
        base = beh @ nrm - float(op.rect.center @ nrm)
        for offset in np.arange(-0.05, REVEAL_DEPTH_M + 1e-9, 0.025):
            dist = base + offset  # the normal points at the scanner: behind is negative
            mir = beh - 2.0 * dist[:, None] * nrm
            az, el, rr = angles_deg(mir)
            row, col = pixel_of(az, el, proj.deg_per_px)
            seen = first_range[row * proj.width + col]
            tol = params.reflection_tol_m + 0.01 * rr
            hit = np.abs(seen - rr) < tol
            count = int(np.count_nonzero(hit))
            if count > n_reflect:
                n_reflect, best_offset = count, float(offset)
                best_hit, best_pix = hit, row * proj.width + col
    n_px = len(op.pixels)
    frac_reflect = n_reflect / n_tested if n_tested else 0.0
    n_pts = len(members)
    # Two numbers tell the three kinds apart. The ghost fraction f: of the testable
    # behind-points, how many are mirror images of surfaces the scanner saw. The ghost
    # density g: matched reflections per ray that went into the opening.
    # - mirror: nearly every ray comes back as a ghost (f and g high);
    # - glass: a minority of rays reflect (g low, f > 0) or the pane itself returns;
    # - opening: no ghosts at all, or many imperfect matches (g high, f not near 1),
    #   which a layout that repeats itself across the wall produces by coincidence (side
    #   rooms whose partitions line up with the corridor's end walls).
    rays = max(n_px * op.evidence.get("rays_per_px", 1.0), 1.0)
    density = n_reflect / rays
    # A wall across this one (a partition behind a window seen at a grazing angle, in
    # line with the corridor's end wall) keeps its own plane when mirrored: its points
    # "match" wherever that plane goes on in front, mirror or not. Matches that come
    # mostly from points on such walls say nothing about a mirror.
    perp_share = 0.0
    if n_reflect:
        matched = beh[best_hit]
        perp = np.zeros(len(matched), dtype=bool)
        for wl in walls:
            if abs(float(wl.normal @ op.rect.normal)) < 0.3:
                perp |= np.abs(matched @ wl.normal - wl.c) < 2 * params.plane_tol_m
        perp_share = float(np.mean(perp))
    # Glass reflects a few per cent of the light: its ghosts are much dimmer than the
    # surfaces they are images of. A mirror's ghosts, and points that only happen to
    # match, are about as bright as the surface seen directly.
    ghost_ratio = float("nan")
    n_dim = 0
    matched_idx = members[test_idx[best_hit]]
    dim_mask = np.ones(len(matched_idx), dtype=bool)  # without intensity: all matches
    if intensity is not None and first_intensity is not None and n_reflect >= 10:
        ghost_i = np.asarray(intensity)[matched_idx].astype(np.float64)
        seen_i = first_intensity[best_pix[best_hit]]
        ok = np.isfinite(seen_i) & (seen_i > 1e-3)
        if ok.sum() >= 10:
            ratio = ghost_i[ok] / seen_i[ok]
            ghost_ratio = float(np.median(ratio))
            n_dim = int(np.count_nonzero(ratio < DIM_GHOST_RATIO))
            dim_mask = np.zeros(len(matched_idx), dtype=bool)
            dim_mask[np.flatnonzero(ok)[ratio < DIM_GHOST_RATIO]] = True
    # Glass shows as a share of dim matches among the reflections (its ghosts); a mirror
    # or a doorway whose view only happens to match gives almost none.
    dim_ghosts = n_dim >= max(MIN_DIM_GHOSTS, params.min_evidence_points,
                              DIM_GHOST_SHARE * n_reflect)
    if (n_tested >= 20 and frac_reflect >= params.mirror_fraction and density >= MIRROR_DENSITY
            and perp_share <= MAX_MIRROR_PERPENDICULAR_SHARE):
        kind = "mirror"
    elif n_pane >= max(params.min_evidence_points, params.glass_pane_fraction * n_pts) or (
            n_reflect >= params.min_evidence_points and dim_ghosts):
        kind = "glass"
    elif (not np.isfinite(ghost_ratio) and n_reflect >= params.min_evidence_points
          and density < MIRROR_DENSITY and frac_reflect >= params.glass_reflection_fraction):
        kind = "glass"  # no intensity to judge by: sparse ghosts mean a pane
    else:
        kind = "opening"
    op.kind = kind
    if kind == "mirror" and n_reflect:
        op.ghosts = matched_idx  # a mirror returns nothing but images of the room
    elif kind == "glass" and n_reflect:
        # Behind glass, a match is a ghost when it is also dim (a partial reflection);
        # bright matches may be real things behind the pane that happen to line up.
        op.ghosts = matched_idx[dim_mask]
    through_frac = 1.0 - n_front / max(n_pts, 1)
    op.score = float(np.clip(0.5 * op.fill + 0.5 * through_frac, 0.0, 1.0))
    op.evidence = {
        **op.evidence,
        "through_points": float(n_behind), "pane_returns": float(n_pane),
        "matched_reflections": float(n_reflect), "reflection_tested": float(n_tested),
        "reflection_fraction": float(frac_reflect), "reflection_density": float(density),
        "reflection_plane_offset_m": best_offset, "ghost_intensity_ratio": ghost_ratio,
        "dim_reflections": float(n_dim),
        "reflections_on_perpendicular": perp_share, "occluded_points": float(n_front),
        "pixels": float(n_px), "fill": float(op.fill),
    }
    if intensity is not None and n_pane:
        op.evidence["pane_mean_intensity"] = float(
            np.mean(np.asarray(intensity)[members][(c == ON) & inside]))


def to_candidate(op: Opening, cid: int, /) -> Candidate:
    """The opening's pixel box as a candidate for ``windows.json``."""
    c0, r0, c1, r1 = op.bbox_px
    return Candidate(id=cid, accepted=True, polygon_px=[[c0, r0], [c1, r0], [c1, r1], [c0, r1]],
                     bbox_px=op.bbox_px, corner_angles_deg=[90.0, 90.0, 90.0, 90.0], reason="")
