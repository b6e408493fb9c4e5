"""Evidence stage of the ``physics`` method: what the points of one opening say about it.

Inputs: one :class:`~glasscore.physics.openings.Opening`, the indices (P,) of the
points of its pixels, the per-point ray classes (N,), the walls, and the first-surface
range and intensity per pixel (H * W,) from
:func:`~glasscore.physics.rays.first_surface`. Output: an :class:`Evidence` record:

- the points behind the wall's plane, the pane returns (points on the plane inside the
  rectangle) and the occluded points;
- the reflection test. Behind-points are mirrored about the wall's plane (searched up to
  ``REVEAL_DEPTH_M`` back into the reveal); a mirrored point that lands on a surface the
  scanner saw directly is a matched reflection. Its fraction, its density per ray, the
  share of matches on walls across this one, and, with intensity, how dim the matches
  are against the surfaces they image (glass reflects a few per cent);
- the chance rate of that test on the same points: the behind-points mirrored about
  *control planes* (the wall's plane shifted well beyond the reveal, or turned about the
  vertical) that no reflection follows. A mirror image exists about the pane's own plane
  only; what matches about a control plane matches by coincidence (a room behind a
  passage whose walls line up with the room in front). The best control rate is the
  chance rate, and reflections count as evidence only by their margin over it;
- what lies below the opening: how high its bottom is above the floor, and whether the
  wall itself shows between them (a sill) or not (a passage reaches the floor, perhaps
  behind furniture);
- with intensity, how bright the points behind the plane are against the wall's own
  pixels around the opening (same range and incidence): what is seen through glass, and
  its reflections, come back dim (transmission both ways through the pane; on a real
  glass wall their median was about a tenth of the walls'), what is seen through a
  passage about as bright as the wall;
- where the file records several echoes per pulse, how many behind-points are a later
  echo: the pulse's first echo then came from something on the plane, the pane;
- the share of its pixels whose rays came back with nothing: an opening to the sky
  or to beyond the scanner's range opens to the outside;
- returns in the reveal: points inside the rectangle a little behind the wall's face
  (``RECESS_MIN_M`` .. ``REVEAL_DEPTH_M``), where a recessed pane, its blind or its
  frame return;
- the point indices of the matched reflections, and which of them are dim: the ghost
  candidates that :mod:`glasscore.physics.kinds` picks from.

Mirrored points at floor or ceiling height are not tested: a horizontal surface
mirrored about a vertical plane lands on itself and would match for any opening. Nor
are the opening's own jambs (points at its edges, within ``JAMB_DEPTH_M`` of the wall's
face): perpendicular to the wall, they land on themselves the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from glasscore.geometry import in_rectangle_slab
from glasscore.params import OpeningsParams
from glasscore.physics.openings import Opening, box_classes
from glasscore.physics.rays import BEHIND, FRONT, ON
from glasscore.physics.walls import Wall
from glasscore.projection import Projection, angles_deg, image_position

REVEAL_DEPTH_M = 0.3
DIM_GHOST_RATIO = 0.45
#: The reflection test leaves out points at the opening's edges (within JAMB_BAND_M of
#: them along the wall) no deeper behind the wall's face than a reveal (plus the
#: matching tolerance): the jambs, head and sill, whose images lie in the wall itself.
JAMB_DEPTH_M = REVEAL_DEPTH_M
JAMB_BAND_M = 0.15
#: Control planes of the chance test: the wall's plane shifted (m, positive behind) to
#: where no pane is (beyond the reveal search, and in front of the wall), and turned
#: about the vertical through the opening's centre (degrees). Shifting a mirror plane by
#: d moves each image by 2 d, and turning it by 12 degrees moves the image of a point
#: 2 m behind by about 0.8 m: both far beyond the matching tolerance.
CONTROL_OFFSETS_M = (-0.6, 0.9, 1.5)
CONTROL_TILTS_DEG = (-12.0, 12.0)
#: Returns in a window's reveal: deeper than a wall's unevenness and RANSAC tolerance
#: (a few cm), no deeper than a reveal (REVEAL_DEPTH_M plus the tolerance).
RECESS_MIN_M = 0.08
#: The strip below an opening, tested for a sill, starts this far above the floor
#: (skirting boards and the floor's own returns stay out of it).
SILL_STRIP_FLOOR_M = 0.1
#: Ghosts to remove: an image also matches a surface in one of its pixel's 8 neighbours,
#: within half the tolerance (measured on simulated scans: ghost F1 0.81 -> 0.82 on a
#: TLS office, 0.45 -> 0.54 on a 64-ring glass corridor; the full tolerance there also
#: matches through-points by chance and costs precision).
GHOST_NEIGHBOURS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1),
                    (1, 1))
NEIGHBOUR_TOL_FACTOR = 0.5
#: A pane return is dimmer than this share of the wall around the opening (a real glass
#: wall: pane returns at a median of 25 on 0-255 where walls saturate).
DIM_PANE_RATIO = 0.45
#: Behind-points needed before their median intensity is taken.
MIN_THROUGH_FOR_INTENSITY = 10


@dataclass
class Evidence:
    """The measured evidence of one opening (counts are numbers of points)."""

    n_points: int  # points of the opening's pixels
    n_behind: int
    n_pane: int
    n_front: int
    n_tested: int  # behind-points tested for reflections (not at floor or ceiling height)
    n_reflect: int
    reflection_fraction: float
    reflection_density: float  # matched reflections per ray into the opening
    plane_offset_m: float
    perpendicular_share: float
    ghost_ratio: float  # median ghost / seen intensity; NaN without intensity
    n_dim: int
    pane_mean_intensity: float | None
    chance_fraction: float  # best match fraction over the control planes
    chance_dim: int  # most dim matches about a control plane
    n_recessed: int  # returns in the reveal, inside the rectangle
    n_beyond: int  # points deeper than the reveal
    empty_share: float  # share of the opening's pixels with no return at all
    area_m2: float  # of the opening's rectangle
    cos_incidence: float  # of the ray to the opening's centre on the wall
    n_later_behind: int  # behind-points that are a pulse's 2nd or later echo; -1: unknown
    through_intensity_ratio: float  # median behind-point intensity / the wall's around it
    #: Ghost candidates: point indices whose image about the best plane lands on a surface
    #: seen directly in its own or a neighbouring pixel, and which of them are dim.
    ghost_idx: NDArray[np.int64]
    ghost_dim: NDArray[np.bool_]
    floor_gap_m: float  # bottom of the opening above the floor
    top_above_floor_m: float
    sill_on_wall: float  # share of on-wall pixels in the strip below (1 where no strip)
    has_intensity: bool

    @property
    def chance_matches(self) -> float:
        """Matches expected by chance among the tested points."""
        return self.chance_fraction * self.n_tested

    @property
    def reflection_margin(self) -> float:
        """Match fraction above the chance rate."""
        return self.reflection_fraction - self.chance_fraction


def measure(op: Opening, points: NDArray[np.float64], scanner: NDArray[np.float64],
            members: NDArray[np.int64], cls: NDArray[np.int8], proj: Projection,
            walls: list[Wall], first_range: NDArray[np.float32],
            first_intensity: NDArray[np.float32] | None, z_band: tuple[float, float], *,
            params: OpeningsParams, intensity: NDArray[np.floating] | None,
            cls_img: NDArray[np.int8], typical: float | None = None,
            return_number: NDArray[np.integer] | None = None) -> Evidence:
    """The evidence of ``op`` from its ``members`` (point indices); see the module
    docstring. ``z_band`` is (floor, ceiling) height relative to the scanner;
    ``cls_img`` (H * W,) the pixel classes of :meth:`Classes.image`; ``typical`` the
    scan's typical surface intensity (:func:`~glasscore.physics.rays.typical_intensity`)."""
    rel = points[members] - scanner
    c = cls[members]
    inside = in_rectangle_slab(rel, op.rect, grow_m=-0.08, slab_m=params.behind_m)
    n_behind = int(np.count_nonzero(c == BEHIND))
    # With intensity, a return counts as the pane's only where it is dim, as glass is
    # (DIM_PANE_RATIO of the wall around the opening): bright returns inside an opening
    # are a door leaf, a frame or a reveal, not glass.
    ref = (_wall_intensity(op, proj, cls_img, first_intensity) or typical
           if intensity is not None else None)
    glassy = (np.asarray(intensity)[members] < DIM_PANE_RATIO * ref if ref
              else np.ones(len(members), dtype=bool))
    n_pane = int(np.count_nonzero((c == ON) & inside & glassy))
    n_front = int(np.count_nonzero(c == FRONT))
    # Reflections: mirror behind-points about the wall; a ghost lands on a seen surface.
    # Floor and ceiling heights are left out: a horizontal surface mirrored about a
    # vertical plane lands on itself and would match for any opening.
    is_behind = c == BEHIND
    z_floor, z_ceil = z_band
    in_band = (rel[:, 2] > z_floor + 0.15) & (rel[:, 2] < z_ceil - 0.15)
    # So are the opening's own jambs, head and sill: surfaces across the wall at its
    # edges, just behind the face. Mirrored about any plane the search tries they land
    # on themselves, inside the wall's thickness (an open shop door's jambs matched 6 %
    # of its rays, 37 times the chance rate).
    local = rel - op.rect.center
    off_u = np.abs(np.abs(local @ op.rect.u) - 0.5 * op.rect.width_m)
    off_v = np.abs(np.abs(local @ op.rect.v) - 0.5 * op.rect.height_m)
    jamb = (((off_u <= JAMB_BAND_M) | (off_v <= JAMB_BAND_M))
            & (-(local @ op.rect.normal) < JAMB_DEPTH_M + params.reflection_tol_m))
    test_idx = np.flatnonzero(is_behind & in_band & ~jamb)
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
            hit, pix = _mirror_hits(beh, dist, nrm, proj, first_range, params)
            count = int(np.count_nonzero(hit))
            if count > n_reflect:
                n_reflect, best_offset = count, float(offset)
                best_hit, best_pix = hit, pix
    n_px = len(op.pixels)
    frac_reflect = n_reflect / n_tested if n_tested else 0.0
    # The ghost density: matched reflections per ray that went into the opening.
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
    if intensity is not None and first_intensity is not None and n_reflect >= 10:
        ghost_i = np.asarray(intensity)[matched_idx].astype(np.float64)
        seen_i = first_intensity[best_pix[best_hit]]
        ok = np.isfinite(seen_i) & (seen_i > 1e-3)
        if ok.sum() >= 10:
            ratio = ghost_i[ok] / seen_i[ok]
            ghost_ratio = float(np.median(ratio))
            n_dim = int(np.count_nonzero(ratio < DIM_GHOST_RATIO))
    # Ghosts are looked for at every height: the floor and ceiling are left out of the
    # kind's evidence (they match about any vertical plane), not out of the images
    # (measured on simulated frames of a 64-ring glass corridor: ghost recall 0.44 ->
    # 0.62 at precision 0.88-0.90; the corridor's ceiling is mirrored in the glass).
    all_idx = np.flatnonzero(is_behind) if params.wide_ghost_search else test_idx
    all_beh = rel[all_idx]
    ghost_idx, ghost_dim = _ghost_candidates(
        all_beh, all_beh @ op.rect.normal - float(op.rect.center @ op.rect.normal) + best_offset,
        op.rect.normal, members[all_idx], proj, first_range, first_intensity, intensity,
        params)
    pane_mean = None
    if intensity is not None and n_pane:
        pane_mean = float(np.mean(np.asarray(intensity)[members][(c == ON) & inside & glassy]))
    ghost_i_all = (np.asarray(intensity)[members[test_idx]].astype(np.float64)
                   if intensity is not None and first_intensity is not None else None)
    chance, chance_dim = (_chance(beh, ghost_i_all, op, proj, first_range, first_intensity,
                                  params) if params.chance_test else (0.0, 0))
    # Returns in the reveal: behind the wall's face by more than its unevenness, inside
    # the rectangle (the reveal's own side faces, at the edges, stay out).
    depth = float(op.rect.center @ op.rect.normal) - rel @ op.rect.normal
    inner = in_rectangle_slab(rel, op.rect, grow_m=-0.08, slab_m=REVEAL_DEPTH_M + 0.1)
    n_recessed = int(np.count_nonzero(inner & glassy & (depth > RECESS_MIN_M)
                                      & (depth <= REVEAL_DEPTH_M + params.plane_tol_m)))
    n_beyond = int(np.count_nonzero(depth > REVEAL_DEPTH_M + params.plane_tol_m))
    empty = float(np.mean(proj.count.reshape(-1)[op.pixels] == 0)) if n_px else 0.0
    n_later = -1  # no echo numbers in the file
    if return_number is not None and params.later_echoes:
        n_later = int(np.count_nonzero(np.asarray(return_number)[members[is_behind]] >= 2))
    through_ratio = float("nan")
    if intensity is not None and n_behind >= MIN_THROUGH_FOR_INTENSITY and ref:
        behind_i = np.asarray(intensity)[members[is_behind]].astype(np.float64)
        through_ratio = float(np.median(behind_i)) / ref
    floor_gap, top, sill = _below(op, walls[op.wall], proj, cls_img, z_floor)
    return Evidence(n_points=len(members), n_behind=n_behind, n_pane=n_pane, n_front=n_front,
                    n_tested=n_tested, n_reflect=n_reflect, reflection_fraction=frac_reflect,
                    reflection_density=density, plane_offset_m=best_offset,
                    perpendicular_share=perp_share, ghost_ratio=ghost_ratio, n_dim=n_dim,
                    pane_mean_intensity=pane_mean,
                    chance_fraction=chance, chance_dim=chance_dim, n_recessed=n_recessed,
                    n_beyond=n_beyond, empty_share=empty,
                    area_m2=float(op.rect.width_m * op.rect.height_m),
                    cos_incidence=float(abs(op.rect.normal @ op.rect.center)
                                        / max(float(np.linalg.norm(op.rect.center)), 1e-9)),
                    n_later_behind=n_later,
                    through_intensity_ratio=through_ratio,
                    ghost_idx=ghost_idx, ghost_dim=ghost_dim,
                    floor_gap_m=floor_gap,
                    top_above_floor_m=top, sill_on_wall=sill,
                    has_intensity=intensity is not None)


def _mirror_hits(beh: NDArray[np.float64], dist: NDArray[np.float64],
                 normal: NDArray[np.float64], proj: Projection,
                 first_range: NDArray[np.float32], params: OpeningsParams,
                 ) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """Which points (K, 3), relative to the scanner, at signed distances ``dist`` (K,)
    from a plane with unit ``normal``, land on a surface seen directly once mirrored
    about it; and the pixel each image falls in."""
    row, col, rr, tol = _images(_mirrored(beh, dist, normal), proj, params)
    pix = row * proj.width + col
    return np.abs(first_range[pix] - rr) < tol, pix


def _mirrored(beh: NDArray[np.float64], dist: NDArray[np.float64],
              normal: NDArray[np.float64]) -> NDArray[np.float64]:
    """The points ``beh`` (K, 3) mirrored about the plane with unit ``normal`` from
    which they lie at signed distances ``dist`` (K,)."""
    return beh - 2.0 * dist[:, None] * normal


def _images(mir: NDArray[np.float64], proj: Projection, params: OpeningsParams,
            ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64],
                       NDArray[np.float64]]:
    """The mirror images ``mir`` (:func:`_mirrored`): their pixel (row, col), range and
    the range tolerance of a match there (``reflection_tol_m`` plus 1 %)."""
    az, el, rr = angles_deg(mir)
    row, col = proj.pixel_of(az, el)
    return row, col, rr, params.reflection_tol_m + 0.01 * rr


def _wall_intensity(op: Opening, proj: Projection, cls_img: NDArray[np.int8],
                    first_intensity: NDArray[np.float32] | None) -> float | None:
    """Median first-surface intensity of the wall's own pixels around the opening (its
    pixel box grown by two pixels): the same surface at about the same range and
    incidence, so what is seen through is compared like with like. None with fewer
    than four such pixels."""
    if first_intensity is None:
        return None
    c0, r0, c1, r1 = op.bbox_px
    rows = np.arange(max(r0 - 2, 0), min(r1 + 3, proj.height))
    cols = np.mod(np.arange(c0 - 2, c1 + 3), proj.width)
    pix = (rows[:, None] * proj.width + cols[None, :]).reshape(-1)
    vals = first_intensity[pix[cls_img[pix] == 1]]
    vals = vals[np.isfinite(vals)]
    return float(np.median(vals)) if len(vals) >= 4 else None


def _ghost_candidates(beh: NDArray[np.float64], dist: NDArray[np.float64],
                      normal: NDArray[np.float64], idx: NDArray[np.int64], proj: Projection,
                      first_range: NDArray[np.float32],
                      first_intensity: NDArray[np.float32] | None,
                      intensity: NDArray[np.floating] | None, params: OpeningsParams,
                      ) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Which of the tested points ``beh`` (K, 3; point indices ``idx``) are ghosts about
    the plane at signed distances ``dist``, and which of those are dim.

    The kind rests on the strict test of :func:`_mirror_hits` (the image's own pixel, so
    that chance stays low); the points to remove are found by a looser one: a
    surface seen directly in the image's pixel or, within half the tolerance, in one of
    its 8 neighbours (``GHOST_NEIGHBOURS``). A pixel's mean range is that of all its
    points, and along a surface seen at a slant it differs from the range at the image's
    exact direction by more than the tolerance; a neighbour then holds the matching
    range.
    """
    if len(beh) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    mir = _mirrored(beh, dist, normal)
    row, col, rr, tol = _images(mir, proj, params)
    hit = np.zeros(len(rr), dtype=bool)
    seen_pix = np.zeros(len(rr), dtype=np.int64)
    for dr, dc in GHOST_NEIGHBOURS if params.wide_ghost_search else ((0, 0),):
        pix = np.clip(row + dr, 0, proj.height - 1) * proj.width + np.mod(col + dc, proj.width)
        scale = 1.0 if (dr, dc) == (0, 0) else NEIGHBOUR_TOL_FACTOR
        h = ~hit & (np.abs(first_range[pix] - rr) < scale * tol)
        seen_pix[h] = pix[h]
        hit |= h
    if params.wide_ghost_search:
        at, near_pix = _range_at(mir, proj, first_range)
        h = ~hit & (np.abs(at - rr) < tol)
        seen_pix[h] = near_pix[h]
        hit |= h
    found = idx[hit]
    if intensity is None or first_intensity is None:
        return found, np.ones(len(found), dtype=bool)
    seen = first_intensity[seen_pix[hit]].astype(np.float64)
    ghost_i = np.asarray(intensity)[found].astype(np.float64)
    dim = np.isfinite(seen) & (seen > 1e-3) & (ghost_i < DIM_GHOST_RATIO * seen)
    return found, dim


#: Four bins whose ranges spread by more than this share straddle a depth jump, and no
#: range is interpolated between them. A plane seen at 83 degrees of incidence changes
#: its range by 17 % across a bin of 1.2 degrees (``r d(theta) tan(theta)``): the share of
#: a depth jump between neighbouring bins (``kernels.DEPTH_JUMP_SHARE``, 10 %) took
#: a third of a slanted wall's directions for jumps.
RANGE_AT_JUMP_SHARE = 0.25


def _range_at(rel: NDArray[np.float64], proj: Projection, first_range: NDArray[np.float32],
              ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The first-surface range in the exact directions of ``rel`` (K, 3, relative to the
    scanner), interpolated between the centres of the four bins around each (NaN where
    one of them is empty or they straddle a depth jump, ``RANGE_AT_JUMP_SHARE``), and
    the nearest of those bins.

    A bin's mean range is that of its whole cell: along a surface seen at a slant it
    differs from the range in one direction within the cell by up to half the range's
    change across a bin. On a ring lidar's bins of about 1.2 x 1.8 degrees, the mirror
    images of a glass corridor's far walls, seen directly at 70-85 degrees of incidence,
    missed the tolerance of their own bin and its neighbours: 38 % of the corridor's
    reflections stayed in the cleaned cloud, and 55 % of those have a scanned point
    within 10 cm of their mirror image."""
    pos = image_position(rel, proj.deg_per_px, proj.deg_el, proj.az0_deg, proj.el0_deg)
    colf, rowf = pos[:, 0] - 0.5, pos[:, 1] - 0.5  # from the bins' centres
    c0, r0 = np.floor(colf).astype(np.int64), np.floor(rowf).astype(np.int64)
    fc, fr = colf - c0, rowf - r0
    vals, pix = [], []
    for dr, dc in ((0, 0), (0, 1), (1, 0), (1, 1)):
        p = (np.clip(r0 + dr, 0, proj.height - 1) * proj.width
             + np.mod(c0 + dc, proj.width))
        pix.append(p)
        vals.append(first_range[p].astype(np.float64))
    v = np.stack(vals)
    w = np.stack([(1 - fr) * (1 - fc), (1 - fr) * fc, fr * (1 - fc), fr * fc])
    full = np.isfinite(v).all(axis=0)
    v = np.where(full, v, 0.0)
    at = (v * w).sum(axis=0)
    jump = (v.max(axis=0) - v.min(axis=0)) > RANGE_AT_JUMP_SHARE * at
    at[~full | jump] = np.nan
    nearest = np.stack(pix)[np.argmax(w, axis=0), np.arange(len(at))]
    return at, nearest


def _chance(beh: NDArray[np.float64], ghost_i: NDArray[np.float64] | None, op: Opening,
            proj: Projection, first_range: NDArray[np.float32],
            first_intensity: NDArray[np.float32] | None, params: OpeningsParams,
            ) -> tuple[float, int]:
    """The chance rate of the reflection test: the best match fraction of the
    behind-points ``beh`` (K, 3) about the control planes (``CONTROL_OFFSETS_M``,
    ``CONTROL_TILTS_DEG``), and the most dim matches (``DIM_GHOST_RATIO``, with the
    points' intensities ``ghost_i`` (K,)) about any of them. (0.0, 0) without points."""
    if len(beh) == 0:
        return 0.0, 0
    nrm, centre = op.rect.normal, op.rect.center
    planes = [(nrm, (beh - centre) @ nrm + offset) for offset in CONTROL_OFFSETS_M]
    for tilt in np.radians(CONTROL_TILTS_DEG):
        ct, st = np.cos(tilt), np.sin(tilt)
        turned = np.array([ct * nrm[0] - st * nrm[1], st * nrm[0] + ct * nrm[1], nrm[2]])
        planes.append((turned, (beh - centre) @ turned))
    best, best_dim = 0, 0
    for normal, dist in planes:
        hit, pix = _mirror_hits(beh, dist, normal, proj, first_range, params)
        best = max(best, int(np.count_nonzero(hit)))
        if ghost_i is not None and first_intensity is not None and hit.any():
            seen = first_intensity[pix[hit]].astype(np.float64)
            ok = np.isfinite(seen) & (seen > 1e-3)
            best_dim = max(best_dim, int(np.count_nonzero(
                ghost_i[hit][ok] < DIM_GHOST_RATIO * seen[ok])))
    return best / len(beh), best_dim


def _below(op: Opening, wall: Wall, proj: Projection, cls_img: NDArray[np.int8],
           z_floor: float) -> tuple[float, float, float]:
    """How far the opening's bottom and top are above the floor, and the share of
    on-wall pixels in the strip between the floor and its bottom (0.0 where there is no
    strip to test: the opening reaches the floor)."""
    u0, u1, z0, z1 = op.box
    gap, top = z0 - z_floor, z1 - z_floor
    lo, hi = z_floor + SILL_STRIP_FLOOR_M, z0 - 0.05
    if hi - lo < 0.1:
        return float(gap), float(top), 0.0
    inset = 0.15 * (u1 - u0)  # the reveal's side faces stay out of the strip
    _, on_wall = box_classes(wall, proj, cls_img, (u0 + inset, u1 - inset, lo, hi))
    return float(gap), float(top), on_wall


def features(op: Opening, ev: Evidence, /) -> dict[str, float]:
    """The evidence as the ``features`` of a window in ``windows.json`` (keys appended to
    what the opening already carries, such as ``rays_per_px``)."""
    out = {
        **op.evidence,
        "through_points": float(ev.n_behind), "pane_returns": float(ev.n_pane),
        "matched_reflections": float(ev.n_reflect), "reflection_tested": float(ev.n_tested),
        "reflection_fraction": float(ev.reflection_fraction),
        "reflection_density": float(ev.reflection_density),
        "reflection_plane_offset_m": ev.plane_offset_m, "ghost_intensity_ratio": ev.ghost_ratio,
        "dim_reflections": float(ev.n_dim),
        "reflections_on_perpendicular": ev.perpendicular_share,
        "occluded_points": float(ev.n_front),
        "pixels": float(len(op.pixels)), "fill": float(op.fill),
    }
    if ev.pane_mean_intensity is not None:
        out["pane_mean_intensity"] = ev.pane_mean_intensity
    out.update({
        "reflection_chance_fraction": float(ev.chance_fraction),
        "reflection_margin": float(ev.reflection_margin),
        "dim_reflections_chance": float(ev.chance_dim),
        "recessed_returns": float(ev.n_recessed),
        "no_return_share": float(ev.empty_share),
        "later_echoes_behind": float(ev.n_later_behind),
        "through_intensity_ratio": float(ev.through_intensity_ratio),
        "floor_gap_m": float(ev.floor_gap_m),
        "sill_on_wall": float(ev.sill_on_wall),
    })
    return out
