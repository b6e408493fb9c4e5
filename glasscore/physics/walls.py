"""Walls stage of the ``physics`` method: vertical planes by area-weighted RANSAC.

Inputs: a seeded subsample of the points relative to the scanner (M, 3), their surface
normals (M, 3) from :func:`sample_normals` (four neighbouring bins of the projection),
and the scan's angular step. Output: a list of :class:`Wall` (a vertical plane
``n . x = c`` with its extent along the wall ``u`` and the height ``z``), after dropping
*screens*: planes of columns or cupboards that stand just in front of a real wall.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from glasscore import kernels
from glasscore.geometry import weighted_median
from glasscore.params import OpeningsParams
from glasscore.projection import Projection

log = logging.getLogger(__name__)

MIN_WALL_DISTANCE_M = 0.3
MIN_WALL_COS = 0.15
#: A wall's extent grows past its facing points over points on its plane that follow on
#: without a gap wider than this: the panes of a glass wall, which give no normals.
EXTEND_GAP_M = 0.5
#: Points along a gap, per metre and at least, where :func:`_seen_share` looks for
#: returns (a bin of 1-2 degrees spans 0.1-0.35 m of a wall 5-10 m away).
SEEN_SAMPLES_PER_M = 20
SEEN_MIN_SAMPLES = 8


def seen_columns(proj: Projection, /) -> NDArray[np.bool_]:
    """The projection's columns (W,) that hold any return."""
    return np.asarray(np.asarray(proj.count).reshape(proj.height, proj.width).sum(axis=0) > 0)


def _seen_share(proj: Projection, seen_cols: NDArray[np.bool_], normal: NDArray[np.float64],
                c: float, u_axis: NDArray[np.float64], u_lo: float, u_hi: float, /) -> float:
    """Share of the azimuths that look at the wall's plane between ``u_lo`` and ``u_hi``
    (relative to the scanner) in whose column of bins (``seen_cols``, from
    :func:`seen_columns`) the scan holds any return at all.

    A stretch of a wall with no return on its plane is the wall's end, a doorway or a
    pane where rays went there, whether they came back from beyond or not (the sky
    above a side street, a room out of range). A column without a single return, from
    the floor at the scanner's feet to the ceiling, is no such ray: the scan lost it.
    A ring lidar that loses a packet loses every ring over a few degrees of azimuth
    (the realistic suite's lost-packet stress: the glass corridor's 12 m glass wall
    ended at such a gap, and one frame found 4 of its 10 panes). Counted bin by bin
    over the wall's height instead, a shop street's side streets and the sky above
    them were lost data too, and the walls ran across them (five more false windows
    on a labelled Ouster street frame)."""
    n = max(SEEN_MIN_SAMPLES, int(np.ceil((u_hi - u_lo) * SEEN_SAMPLES_PER_M)))
    u = np.linspace(u_lo, u_hi, n + 2)[1:-1]
    xy = c * normal[:2][None, :] + u[:, None] * u_axis[None, :2]
    az = np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))
    _, cols = proj.pixel_of(az, np.zeros(n))
    return float(np.mean(seen_cols[np.unique(cols)]))


@dataclass(frozen=True)
class Wall:
    """A vertical plane ``n . x = c`` (relative to the scanner), ``n`` horizontal, unit,
    pointing towards the scanner (``c < 0``), with its extent along ``u`` and ``z``."""

    normal: NDArray[np.float64]
    c: float
    u_axis: NDArray[np.float64]
    u_range: tuple[float, float]
    z_range: tuple[float, float]
    #: Share of the extent ``u_range x z_range`` that the plane's own facing points
    #: cover (their footprint on the plane); 1 where unknown.
    cover: float = 1.0


@dataclass(frozen=True)
class SampleSurfaces:
    """What the wall search needs of each sample (K): its surface normal (K, 3; zero
    where unknown) and how many first returns its bin holds (K,; all its returns
    where the scan has no return numbers)."""

    normals: NDArray[np.float32]
    first_count: NDArray[np.int64]


def sample_surfaces(points: NDArray[np.float64], scanner: NDArray[np.float64],
                    proj: Projection, flat_pixels: NDArray[np.integer], /, *,
                    first: NDArray[np.bool_] | None = None) -> SampleSurfaces:
    """Surface normals (K, 3) at the given pixels, from the centroids of four neighbours
    (:func:`normal_spacing` pixels away: the next ones, on all but very fine grids),
    and the first returns of each sample's bin.

    Given which points are their rays' first returns (``first`` (N,), from the return
    numbers), each bin stands for its first returns alone: a multi-return lidar's bin
    at glass holds the pane's return and, behind it, a reflection or the room seen
    through (the measured glass wall: a reflection on a third to a half of the rays
    crossing the glass, a return from behind on a sixth to a quarter), and the centroid
    of all of them lies on no surface. A later return keeps its bin's normal.
    Without return numbers every return counts: a bin's nearest returns taken instead
    (within 5 % of the range) raised the false windows of the six single-return Ouster
    street frames from 66 to 83 (6 to 17 on the shop-front frame).

    Only the pixels asked for and their neighbours are accumulated (one pass over the
    points into compact pixel ids, :func:`glasscore.kernels.pixel_sums`), so nothing
    image-sized is made but one lookup table. Zero where a
    neighbour is empty or lies across a depth jump (more than 10 % of the range): there
    the pixel is an edge, not a surface.
    """
    h, w = proj.height, proj.width
    kr, kc = normal_spacing(proj)
    flat = np.asarray(flat_pixels, dtype=np.int64)
    ring = kernels.neighbour_pixels(flat, h, w, kr, kc)
    lut = np.full(h * w + 1, -1, dtype=np.int64)  # spare last slot for pixel -1
    mark = np.zeros(h * w, dtype=bool)
    for p in ring:
        mark[p] = True
    needed = np.flatnonzero(mark)  # sorted, as np.unique would give
    del mark
    lut[needed] = np.arange(len(needed))
    acc = kernels.pixel_sums(points, proj.pixel, lut, scanner, len(needed), keep=first)
    normals = kernels.ring_normals(acc, lut, flat, h, w, kr, kc)
    if proj.deg_per_row > proj.deg_per_px * (1.0 + ROW_GRID_MARGIN):
        _row_normals(normals, acc, lut, ring)
    return SampleSurfaces(normals=normals, first_count=acc[3, lut[flat]].astype(np.int64))


#: A bin's neighbours along its row are on one straight line through it where its own
#: centroid lies within this share of the two neighbours' distance from the line
#: between them (:func:`_row_normals`). Strict, for leaves, clutter and corners seldom
#: line up so: with the rule on every grid, at 10 % the six labelled real Ouster street
#: frames (square grids, now left alone: ``ROW_GRID_MARGIN``) got 10 more false windows
#: (64 to 74), at 3 % 5 (to 69), and the ring64 suite's halls found as many panes
#: either way. Range noise moves the centroids too: on a row 10 m away on a
#: 1.2 degree grid (0.42 m between the neighbours), 90 % of the bins pass at 1 cm of
#: noise and 45 % at 3 cm (a 64-ring head's), which was enough for the halls.
ROW_STRAIGHT_SHARE = 0.03
#: ... and the line rises by at most this share of its length (30 degrees): a row
#: across a wall, not a bin's run up a slope, a stair or a column's edge.
ROW_MAX_RISE = 0.5
#: Rows' normals are given only on grids whose rows are taller than their columns by
#: more than this share: a ring lidar's, where each row is one ring and the bins above
#: and below are the next rings (:func:`glasscore.physics.grid.auto_grid`). On square
#: grids (terrestrial scanners, the real room scans) the bins above and below sample
#: the same surface, and a bin without a normal is an edge: there the rows' normals
#: found no more windows, and on room_scan1 they made a second plane 12 cm behind a
#: wall come and go with a 0.8 mm move of the scanner (a passage moved by 11 cm).
ROW_GRID_MARGIN = 0.05


def _row_normals(normals: NDArray[np.float32], acc: NDArray[np.float64],
                 lut: NDArray[np.int64], ring: list[NDArray[np.int64]], /) -> None:
    """Give the samples without a normal whose bin and its two neighbours along the row
    lie on one straight, near-horizontal line the normal of a vertical surface through
    it: the horizontal direction across the line, in place.

    The full normal needs the neighbours above and below too. On a glass wall seen by a
    ring lidar they are panes: their first returns are reflections or the room seen
    through, behind the plane, or nothing at all, and the transoms and sills between
    them (one ring across each) got no normal. A curtain wall 10 m from the 64-ring
    lidar of the ring64 suite's hall then had 28 facing samples, 1.4 m² of the 2 m² a
    wall needs, and was never found (its 34 panes all missed). Only vertical planes are
    searched for, so the row's direction alone fixes the normal. ``ring`` holds the
    samples' own pixels, then their right and left neighbours
    (:func:`glasscore.kernels.neighbour_pixels`); ``acc`` the bins' sums."""
    cnt = acc[3]
    here, right, left = lut[ring[0]], lut[ring[1]], lut[ring[2]]
    k = np.flatnonzero(~np.any(normals != 0, axis=1)
                       & (cnt[here] > 0) & (cnt[right] > 0) & (cnt[left] > 0))
    if len(k) == 0:
        return
    ch, cr, cl = ((acc[:3, s[k]] / cnt[s[k]]).T for s in (here, right, left))
    r0 = np.linalg.norm(ch, axis=1)
    t = cr - cl
    length = np.linalg.norm(t, axis=1)
    flat = np.linalg.norm(t[:, :2], axis=1)
    off = np.linalg.norm(np.cross(ch - cl, t), axis=1)  # |t| times the distance off the line
    jump = kernels.DEPTH_JUMP_SHARE * r0
    good = ((np.abs(np.linalg.norm(cr, axis=1) - r0) < jump)
            & (np.abs(np.linalg.norm(cl, axis=1) - r0) < jump)
            & (flat > 0) & (off < ROW_STRAIGHT_SHARE * length * length)
            & (np.abs(t[:, 2]) < ROW_MAX_RISE * length))
    g = np.flatnonzero(good)
    normals[k[g], 0] = -t[g, 1] / flat[g]
    normals[k[g], 1] = t[g, 0] / flat[g]
    normals[k[g], 2] = 0.0


def sample_normals(points: NDArray[np.float64], scanner: NDArray[np.float64],
                   proj: Projection, flat_pixels: NDArray[np.integer], /, *,
                   first: NDArray[np.bool_] | None = None) -> NDArray[np.float32]:
    """The normals of :func:`sample_surfaces` alone."""
    return sample_surfaces(points, scanner, proj, flat_pixels, first=first).normals


#: The angle (degrees) across which a surface normal is taken, at the least: the
#: neighbours' centroids lie ``NORMAL_SPAN_DEG / 2`` either side of the pixel, however
#: fine the grid. Range noise sets it: a TLS's 2 mm (1-3 mm in the data sheets; the
#: simulator's 2 mm + 0.1 mm/m) over a baseline of ``r * span`` tilts a normal by about
#: ``atan(sqrt(2) * sigma / (r * span))``; at 0.5 degrees and 3 m, 6 degrees from one
#: return per bin, less from the usual two to four. Neighbouring bins of a 0.027 degree
#: grid (a 200 M-point scan) lie 1.4 mm apart at 3 m, and their normals were noise: the
#: office's walls went unfound.
NORMAL_SPAN_DEG = 0.5


def normal_spacing(proj: Projection, /) -> tuple[int, int]:
    """(rows, columns) between a pixel and the neighbours its normal is taken from: 1 on
    grids of 0.25 degrees or coarser, more on finer ones (:data:`NORMAL_SPAN_DEG`)."""
    half = NORMAL_SPAN_DEG / 2
    return (max(1, int(np.ceil(half / proj.deg_per_row - 1e-9))),
            max(1, int(np.ceil(half / proj.deg_per_px - 1e-9))))


def _hypothesis_weights(xy: NDArray[np.float64], nxy: NDArray[np.float64],
                        area: NDArray[np.float64], ev: NDArray[np.integer],
                        normals2: NDArray[np.float64], cs: NDArray[np.float64],
                        tol: float) -> NDArray[np.float64]:
    """Each hypothesis' support: the area of the points ``ev`` within ``tol`` of its line
    and facing it (normals within acos 0.85), from
    :func:`glasscore.kernels.hypothesis_weights`.

    A point whose normal's horizontal part is 0.85 long or less faces no hypothesis
    (``|n . n2| <= |n_xy|``, the lines' normals being unit vectors): it is skipped first
    (15-65 % of a round's evaluation points on the office sample)."""
    return kernels.hypothesis_weights(xy, nxy, area, ev, normals2, cs, tol, 0.85)


#: The search ends when the best hypothesis left holds less than this share of
#: ``min_wall_area_m2``: its refit could not make it a wall. (A weak refitted plane no
#: longer ends it: that depended on which hypothesis a round happened to pick.)
HOPELESS_SHARE = 0.25
#: Below this share of the samples with a normal, a wall's area counts the points on
#: its plane that got none (see :func:`find_walls`).
SPARSE_NORMALS = 0.5
#: Points that weigh each round's hypotheses.
EVAL_POINTS = 60_000
#: Pairs drawn at a time for the RANSAC hypotheses, and at most in all.
PAIR_BLOCK = 1 << 16
MAX_PAIRS = 1 << 22


class _PairPool:
    """RANSAC's point pairs, drawn once in a fixed order and reused round after round.

    Each round takes the first pairs whose two points are both still alive. Drawing
    fresh pairs from the alive points instead would make every hypothesis depend on how
    many points are alive: one point more or fewer (a scanner moved by a millimetre, the
    points rounded to float32) and every later round of the search would see other
    hypotheses, and could find other walls. Here a changed point changes only the pairs
    it is in.
    """

    def __init__(self, candidates: NDArray[np.int64], rng: np.random.Generator) -> None:
        self._cand = candidates
        self._rng = rng
        self._a = np.zeros(0, dtype=np.int64)
        self._b = np.zeros(0, dtype=np.int64)

    def alive_pairs(self, alive: NDArray[np.bool_], k: int, /
                    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Up to ``k`` pairs (a, b) of alive points, the first ones in the pool's order."""
        if len(self._cand) == 0:
            return self._a[:0], self._b[:0]
        while True:
            both = alive[self._a] & alive[self._b]
            if np.count_nonzero(both) >= k or len(self._a) >= MAX_PAIRS:
                keep = np.flatnonzero(both)[:k]
                return self._a[keep], self._b[keep]
            draw = self._rng.integers(0, len(self._cand), (2, PAIR_BLOCK))
            self._a = np.concatenate([self._a, self._cand[draw[0]]])
            self._b = np.concatenate([self._b, self._cand[draw[1]]])


def find_walls(pts: NDArray[np.float64], normals: NDArray[np.floating], /, *,
               params: OpeningsParams, solid_angle: NDArray[np.float64],
               n_total: int, proj: Projection | None = None) -> list[Wall]:
    """Vertical wall planes by sequential, area-weighted RANSAC.

    Parameters
    ----------
    pts : ndarray of shape (M, 3)
        A seeded subsample of the points, relative to the scanner.
    normals : ndarray of shape (M, 3)
        Their surface normals (zero where unknown). A point supports a plane only where
        its surface faces the plane's way, so bands of rays that merely cross a plane
        (floor and ceiling strips along a radial plane) support nothing.
    solid_angle : ndarray of shape (M,), steradians
        The solid angle each sample's return stands for, measured on the scan
        (:func:`glasscore.physics.method.return_solid_angle`): a sample's area on its
        surface is its range squared times that.
    n_total : int
        Number of points the subsample stands for.
    proj : Projection, optional
        The scan's projection: where given, a gap along a wall that the scan has no
        returns in at all (:func:`_seen_share`) does not end the wall.
    """
    if len(pts) == 0:
        return []  # nothing far enough from the scanner to be a wall
    rng = np.random.default_rng(params.seed)
    r2 = np.einsum("ij,ij->i", pts, pts)
    # Each sample stands for n_total/M returns, each of its own measured solid angle.
    area_per = r2 * np.asarray(solid_angle, dtype=np.float64) * (n_total / max(len(pts), 1))
    nrm = np.asarray(normals, dtype=np.float64)
    vertical_surface = np.abs(nrm[:, 2]) < 0.3
    has_normal = np.any(nrm != 0.0, axis=1)
    sparse_normals = bool(np.mean(has_normal) < SPARSE_NORMALS) if len(nrm) else False
    z_lo, z_hi = np.percentile(pts[:, 2], [1, 99])
    alive = vertical_surface.copy()
    pairs = _PairPool(np.flatnonzero(vertical_surface), rng)
    # The points that weigh the hypotheses: the first 60,000 alive ones in one fixed
    # random order (so a few points more or fewer change the choice by a few points).
    order = rng.permutation(len(pts))
    by_normal = order[(vertical_surface & (np.linalg.norm(nrm[:, :2], axis=1) > 0.5))[order]]
    walls: list[Wall] = []
    cols = seen_columns(proj) if proj is not None else np.zeros(0, dtype=bool)
    for _ in range(params.max_planes * 2):
        if len(walls) >= params.max_planes:
            break
        idx = np.flatnonzero(alive)
        if len(idx) < 100:
            break
        # Hypotheses from pairs of points more than 0.5 m apart horizontally.
        a, b = pairs.alive_pairs(alive, params.ransac_iterations)
        if len(a) == 0:
            break
        dxy = pts[b, :2] - pts[a, :2]
        length = np.linalg.norm(dxy, axis=1)
        good = length > 0.5
        if not good.any():
            break
        t = dxy[good] / length[good, None]
        normals2 = np.column_stack([-t[:, 1], t[:, 0]])
        cs = np.einsum("ij,ij->i", normals2, pts[a[good], :2])
        # ... and from single points with their own normals: a pair lands on one wall
        # with the square of the wall's share of the points, a single point with the
        # share itself, so the small walls (a room's end wall) are not left to luck.
        one = by_normal[alive[by_normal]][:params.ransac_iterations // 2]
        if len(one):
            n1 = nrm[one, :2] / np.linalg.norm(nrm[one, :2], axis=1)[:, None]
            normals2 = np.concatenate([normals2, n1])
            cs = np.concatenate([cs, np.einsum("ij,ij->i", n1, pts[one, :2])])
        far = np.abs(cs) > MIN_WALL_DISTANCE_M
        if not far.any():
            break
        normals2, cs = normals2[far], cs[far]
        ev = idx if len(idx) <= EVAL_POINTS else order[alive[order]][:EVAL_POINTS]
        weight = _hypothesis_weights(pts[:, :2], nrm[:, :2], area_per, ev, normals2, cs,
                                     params.plane_tol_m)
        best = int(np.argmax(weight))
        if weight[best] < HOPELESS_SHARE * params.min_wall_area_m2:
            break  # no hypothesis left holds even a quarter of a wall's area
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
        # Where most of the scan got no normal, the wall's area counts its facing points
        # and, beside them, the points on its plane that got no normal at all: on a ring
        # lidar's coarse grid most bins of a cluttered room lie across a depth jump from
        # a neighbour, and a real 64-ring office frame gave normals to 37 % of its
        # points, so its walls' facing points held 1.4-1.5 m² of walls 2.6-3.4 m²
        # large. A point whose normal disagrees (a floor, a table's edge) still counts
        # nothing. Elsewhere (75-94 % with normals on TLS scans and the real rooms) the
        # facing points alone count: there the few points without one add nothing but
        # walls at the threshold that come and go with a millimetre of the scanner.
        area = float(area_per[inl].sum())
        if sparse_normals and area >= HOPELESS_SHARE * params.min_wall_area_m2:
            area += float(area_per[idx[near & ~has_normal[idx]]].sum())
        if area < params.min_wall_area_m2:
            continue
        # The plane itself: refitted until its own inliers give it back, so that it no
        # longer depends on which hypothesis won the round (which points the round's
        # inliers are taken from still does: see _settled_plane).
        n2, c = _settled_plane(pts[idx, :2], nrm[idx, :2], n2, c, params.plane_tol_m)
        normal = np.array([n2[0], n2[1], 0.0])
        if c > 0:  # orient towards the scanner (the origin): n . 0 - c > 0
            normal, c = -normal, -c
        u_axis = np.array([-normal[1], normal[0], 0.0])
        u = pts[inl] @ u_axis
        zz = pts[inl, 2]
        # The extent along the wall: the facing points' longest run, grown over the
        # points on its plane between floor and ceiling height that continue it closely.
        # A glass wall returns from its panes near normal incidence only, and a pane or
        # mullion gives no normal (its neighbours lie across a depth jump), so the facing
        # points alone can stop short of the wall's end by several panes. The points on
        # the plane are those within the band of the first refit or of the settled plane:
        # the first depends on the hypothesis, and on room_scan1 the returns that carry
        # the wall past its passage lie 3.7-4.3 cm from the plane, in or out of the
        # first refit's 4 cm band as the scanner moves by a millimetre (the wall's end
        # moved 0.8 m, the passage's 0.6 m); the settled plane alone lost a ring-lidar
        # frame's sparse pane returns.
        on_plane = idx[near | (np.abs(pts[idx, :2] @ normal[:2] - c) < params.plane_tol_m)]
        on_plane = on_plane[(pts[on_plane, 2] > z_lo + 0.2) & (pts[on_plane, 2] < z_hi - 0.2)]
        along = pts[on_plane] @ u_axis
        seen = None if proj is None else (
            lambda a, b, n=normal, c=c, ax=u_axis: _seen_share(proj, cols, n, c, ax, a, b))
        u_range = _extend_run(_longest_run(u, gap=3.0), along,
                              gap=EXTEND_GAP_M, seen=seen)
        sel = (u >= u_range[0]) & (u <= u_range[1])
        if sel.sum() < 30:
            continue
        # The height: the facing points' own percentiles (robust to a stray point), grown
        # over the facing points that continue them closely, as the extent along the
        # wall is. No cap from the scan's overall height range: on a street, a narrow
        # tall building's top floors lie above the 99th percentile of the whole scan.
        z_range = _extend_run((float(np.percentile(zz[sel], 0.5)),
                               float(np.percentile(zz[sel], 99.5))),
                              np.concatenate([zz[sel], pts[on_plane, 2][
                                  (along >= u_range[0]) & (along <= u_range[1])]]),
                              gap=EXTEND_GAP_M)
        if (u_range[1] - u_range[0] < params.min_wall_extent_m
                or z_range[1] - z_range[0] < params.min_wall_extent_m):
            continue
        # A wall is seen across, not along: rays meeting its points at grazing incidence
        # only (area-weighted median cosine below 0.15) mean a band of rays that runs
        # along the plane, an artefact of the scan pattern, not a surface.
        cos_inc = np.abs(c) / np.sqrt(r2[inl][sel])
        if weighted_median(cos_inc, area_per[inl][sel]) < MIN_WALL_COS:
            continue
        # The footprint on the plane of each facing point: its ray's cross-section over
        # the cosine of incidence (capped where the ray grazes the plane).
        support = float(np.sum(area_per[inl][sel] / np.maximum(cos_inc, 0.2)))
        extent = (u_range[1] - u_range[0]) * (z_range[1] - z_range[0])
        walls.append(Wall(normal=normal, c=c, u_axis=u_axis, u_range=u_range, z_range=z_range,
                          cover=min(1.0, support / max(extent, 1e-9))))
        log.debug("plane c=%.2f u %.1f..%.1f z %.1f..%.1f cover %.2f", c, *u_range, *z_range,
                  walls[-1].cover)
    walls = _drop_screens(walls)
    log.info("%d wall planes", len(walls))
    return walls


#: Refits of a plane to its own inliers, at most (the walls of the real rooms and the
#: samples settle within 1-5).
SETTLE_ROUNDS = 20


def _settled_plane(xy: NDArray[np.float64], nxy: NDArray[np.float64], n2: NDArray[np.float64],
                   c: float, tol: float, /) -> tuple[NDArray[np.float64], float]:
    """The line ``n2 . xy = c`` refitted (least squares) to the points within ``tol`` of
    it that face it, again and again until those points no longer change.

    One refit of the winning hypothesis' inliers depends on the hypothesis: a scanner
    moved by half a millimetre let another pair of points win on room_scan2, and its
    3.5 m wall turned by 0.16 degrees, which moved a passage's far end by 2 cm. The
    fixed point depends on the points alone, wherever the search started near it.
    The inliers of the wall stay those of the first refit, and its extent grows over
    the points near either plane: taken from the settled plane alone, 1-2 mm away, a
    glass wall's sparse pane returns 4 m along it fell out of the band and two
    ring-lidar frames lost a pane.
    """
    prev: NDArray[np.bool_] | None = None
    for _ in range(SETTLE_ROUNDS):
        mask = (np.abs(xy @ n2 - c) < tol) & (np.abs(nxy @ n2) > 0.85)
        if np.count_nonzero(mask) < 2 or (prev is not None and np.array_equal(mask, prev)):
            break
        prev = mask
        sel = xy[mask]
        mean = sel.mean(axis=0)
        _, _, vt = np.linalg.svd(sel - mean, full_matrices=False)
        fitted = vt[1] / np.linalg.norm(vt[1])
        n2 = fitted if float(fitted @ n2) >= 0 else -fitted
        c = float(n2 @ mean)
    return n2, c


def _drop_screens(walls: list[Wall]) -> list[Wall]:
    """Drop a plane that stands just in front of a parallel, overlapping wall.

    Columns and beams in front of a curtain wall (thesis §5.4.2), or a row of cupboards
    before a wall, line up into a plane of their own 0.15-1.5 m before the real wall;
    what lies between its members is that wall, not an opening. A facade in front of
    its own recessed glass is no screen (:func:`_screens`).
    """
    keep = []
    for i, a in enumerate(walls):
        screen = False
        for j, b in enumerate(walls):
            if i == j or float(a.normal @ b.normal) < np.cos(np.radians(10)):
                continue
            gap = (-b.c) - (-a.c)  # b farther from the scanner than a by gap metres
            if not SCREEN_MIN_GAP_M <= gap <= 1.5:
                continue
            ua = np.sort([a.u_range[0], a.u_range[1]])
            ub = np.sort([b.u_range[0] * float(a.u_axis @ b.u_axis),
                          b.u_range[1] * float(a.u_axis @ b.u_axis)])
            overlap = min(ua[1], ub[1]) - max(ua[0], ub[0])
            # The wall behind a screen spans most of the screen (a facade's glass plane
            # behind one shop window does not make the facade a screen).
            if overlap > 0.5 * (ua[1] - ua[0]) and _screens(a, b):
                screen = True
                break
        if not screen:
            keep.append(a)
    return keep


#: A screen of columns and beams covers a small share of its extent (4-12 % in the
#: simulated halls); a facade, even one with many windows, covers more.
SCREEN_MAX_COVER = 0.2
#: ... and stands at least two RANSAC tolerances (``plane_tol_m`` 0.04) before the
#: wall: shop signs, sills and shutter boxes 0.1 m before a facade are a screen too.
SCREEN_MIN_GAP_M = 0.08


def _screens(a: Wall, b: Wall, /) -> bool:
    """Whether plane ``a`` screens the wall ``b`` behind it, rather than ``b`` lying in
    the recesses of wall ``a``.

    A screen (columns and beams, a row of cupboards) leaves the wall behind it in view
    over much of its extent, or is itself mostly gaps. A facade with recessed windows is
    mostly solid, and the plane of its recessed glass (panes, frames, the reveals' backs)
    is seen only through the facade's holes: far less of it than of the facade. Such a
    facade was once dropped as a screen of its own glass plane, and every window of the
    street with it.
    """
    return a.cover < SCREEN_MAX_COVER or b.cover >= 0.5 * a.cover


def _extend_run(run: tuple[float, float], u: NDArray[np.float64], *,
                gap: float, seen: Callable[[float, float], float] | None = None,
                ) -> tuple[float, float]:
    """``run`` grown at each end over the values ``u`` that continue it without an empty
    stretch wider than ``gap``. With ``seen`` (the share of a stretch the scan has data
    on, :func:`_seen_share`), a stretch counts only its seen share of its width."""
    lo, hi = run
    s = np.sort(u)

    def first_stop(start: float, ahead: NDArray[np.float64]) -> int:
        steps = np.abs(np.diff(np.concatenate([[start], ahead])))
        for k in np.flatnonzero(steps > gap):
            a = start if k == 0 else float(ahead[k - 1])
            b = float(ahead[k])
            if seen is None or steps[k] * seen(min(a, b), max(a, b)) > gap:
                return int(k)
        return -1

    above = s[s > hi]
    k = first_stop(hi, above)
    hi = float(above[k - 1]) if k > 0 else (float(above[-1]) if len(above) and k < 0 else hi)
    below = s[s < lo][::-1]
    k = first_stop(lo, below)
    lo = float(below[k - 1]) if k > 0 else (float(below[-1]) if len(below) and k < 0 else lo)
    return lo, hi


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
