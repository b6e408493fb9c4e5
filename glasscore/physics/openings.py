"""Openings stage of the ``physics`` method: through pixels become rectangles on a wall.

Inputs: one wall, the projection's grid and the ray classes
(:class:`~glasscore.physics.rays.Classes`, per-pixel arrays of H * W). Output: the
wall's :class:`Opening` list.

Each connected region of through pixels becomes a rectangle in the wall's own 2D
coordinates (horizontal ``u``, vertical ``z``), where the spherical image's perspective
no longer distorts it. Pieces of one pane that an occluder in front cut apart (a beam,
a column) are joined again; a gap that shows the wall itself (a mullion, a transom)
keeps them apart. A plane whose "opening" covers most of it is reported as no wall.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from glasscore.frustum import split_by_label, union_bbox, wrapped_bbox
from glasscore.geometry import Rectangle, weighted_median
from glasscore.params import OpeningsParams
from glasscore.physics.rays import Classes
from glasscore.physics.walls import Wall
from glasscore.projection import Projection, angles_deg

#: An opening's box in its wall's coordinates: u0, u1, z0, z1.
Box = tuple[float, float, float, float]

GIANT_OPENING_SHARE = 0.4
#: ... or most of the bins in which the plane shows at all (on it or through it):
#: where something near the scanner hides much of the plane (the person carrying a
#: hand-held sensor hid a third of the view in real frames), a plane of columns seen
#: through that is left no longer looked like one giant hole of its extent, and stood
#: as a wall before the room (a simulated hall under the operator stress: 29 windows
#: of 46 found).
GIANT_SHOWN_SHARE = 0.8
MAX_MERGED_SHARE = 1.2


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
    kind_confidence: float = 0.5
    kind_basis: tuple[str, ...] = ()


def wall_openings(k: int, wall: Wall, proj: Projection, cl: Classes, cls_img: NDArray[np.int8],
                   *, params: OpeningsParams) -> tuple[list[Opening], bool]:
    """Openings of one wall, and whether the wall is no wall at all (see below).

    An opening is at least ``min_size_m`` across. With ``refine_edges``, one short of it
    by less than a pixel is kept too, where no other opening of the wall comes within
    twice ``REFINE_REACH_PX`` pixels (the two could grow into each other), and
    :func:`large_enough` then judges the box that :func:`refine_box` finds. The pixel
    box is as coarse as the grid: the bin at each edge, part wall and part opening, is
    no through bin, so the box comes out a pixel short on the average. room_scan2's
    0.46 m window, 4.6 m away, left a single through column on 1.53 and 1.67 degree
    bins and was found only on the 1.60 degree bins between them. Next to another
    opening such a sliver is a piece of it: kept without the distance test, pieces of
    one storefront pane became windows of their own (two more false positives in the
    realistic suite; one with the test at ``REFINE_REACH_PX`` pixels).
    """
    h, w = proj.height, proj.width
    mask = cl.pix_wall == k
    if not mask.any():
        return [], False
    th = (cl.through & mask).reshape(h, w).astype(np.uint8)
    n_lab, labels = cv2.connectedComponents(th, connectivity=4)
    if cl.near_normal is not None:
        labels = _joined_diagonally(labels, n_lab, th & cl.near_normal.reshape(h, w))
    labels = _joined_across_seam(labels, n_lab, proj)
    flat_labels = labels.reshape(-1)
    lab_px = np.flatnonzero(flat_labels > 0)
    by_lab = split_by_label(lab_px, flat_labels[lab_px], n_lab)
    parts = [op for comp in by_lab if len(comp) >= 4
             if (op := _opening_from_pixels(proj, wall, k, comp)) is not None]
    merged = _merge_split_panes(parts, wall, proj, cls_img, params=params,
                                empty=cl.n_all == 0)
    wall_counts = cl.n_all[mask & (cl.n_all > 0)]
    rays_per_px = float(np.median(wall_counts)) if len(wall_counts) else 1.0
    extent = (wall.u_range[1] - wall.u_range[0]) * (wall.z_range[1] - wall.z_range[0])
    # the plane's bins that show it (on it, or through it); what stands in front hides it
    shown = int(np.count_nonzero(mask & (cl.on_px | cl.through)))
    out = []
    for op in merged:
        area = (op.box[1] - op.box[0]) * (op.box[3] - op.box[2])
        if (area * op.fill >= GIANT_OPENING_SHARE * extent
                or len(op.pixels) >= GIANT_SHOWN_SHARE * shown):
            # An "opening" covering most of the plane's extent, or of the part of it in
            # view, means the plane is no wall: coplanar faces of a column and a beam
            # inside the room, with the rest of the room behind them.
            return [], True
        if _without_wall_around(op, wall) or _open_above(op, wall, proj):
            continue
        op.evidence["rays_per_px"] = rays_per_px
        if op.fill < params.min_fill:
            continue
        if large_enough(op, params.min_size_m) or (
                params.refine_edges and _short_by_a_pixel(op, params.min_size_m)
                and not any(_within_px(op, other, 2 * REFINE_REACH_PX)
                            for other in merged if other is not op)):
            out.append(op)
    return out, False


def _short_by_a_pixel(op: Opening, min_size_m: float, /) -> bool:
    """Whether the opening's box, one pixel longer along each axis, is ``min_size_m``
    across."""
    return (op.box[1] - op.box[0] + pixel_size(op, 0) >= min_size_m
            and op.box[3] - op.box[2] + pixel_size(op, 1) >= min_size_m)


def _within_px(a: Opening, b: Opening, px: int, /) -> bool:
    """Whether the pixel boxes of ``a`` and ``b`` come within ``px`` pixels of each other."""
    ac0, ar0, ac1, ar1 = a.bbox_px
    bc0, br0, bc1, br1 = b.bbox_px
    return (max(ac0, bc0) - min(ac1, bc1) <= px + 1
            and max(ar0, br0) - min(ar1, br1) <= px + 1)


def large_enough(op: Opening, min_size_m: float, /) -> bool:
    """Whether the opening's box is at least ``min_size_m`` along both axes."""
    return op.box[1] - op.box[0] >= min_size_m and op.box[3] - op.box[2] >= min_size_m


def _joined_diagonally(labels: NDArray[np.int32], n_lab: int, near: NDArray[np.uint8],
                       ) -> NDArray[np.int32]:
    """Component labels with the pieces that touch diagonally within ``near`` (through
    bins near normal incidence) given one label.

    There the pane returns from most rays and the rest go through, so a pane's through
    bins are a random mix with its on-the-wall bins. Sites of a square grid hold
    together through their four edge neighbours only above a share of 0.593, through
    all eight above 0.407 (the site percolation thresholds of the square lattice and of
    its matching lattice; D. Stauffer and A. Aharony, *Introduction to Percolation
    Theory*, 2nd ed., Taylor & Francis 1994, table 2): a pane half of whose bins went
    through falls apart into specks with four, and stays whole with eight. Elsewhere
    four are kept: a thin frame member, curved in the image, is crossed diagonally."""
    if n_lab < 3 or not near.any():
        return labels
    n8, lab8 = cv2.connectedComponents(near, connectivity=8)
    if n8 < 2:
        return labels
    sel = near.astype(bool)
    first: dict[int, int] = {}
    pairs = []
    for g, lab in np.unique(np.stack([lab8[sel], labels[sel]], axis=1), axis=0):
        g, lab = int(g), int(lab)
        if g in first:
            pairs.append((first[g], lab))
        else:
            first[g] = lab
    return _merged_labels(labels, n_lab, pairs)


def _merged_labels(labels: NDArray[np.int32], n_lab: int,
                   pairs: Iterable[tuple[int, int]]) -> NDArray[np.int32]:
    """``labels`` (values below ``n_lab``) with the two labels of each pair made one, the
    first's group's (union-find)."""
    parent = list(range(n_lab))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in pairs:
        parent[find(b)] = find(a)
    lut = np.array([find(i) for i in range(n_lab)], dtype=labels.dtype)
    return lut[labels]


def _joined_across_seam(labels: NDArray[np.int32], n_lab: int, proj: Projection,
                        ) -> NDArray[np.int32]:
    """Component labels with the pieces that meet across the azimuth seam (the first and
    the last column of a full turn are neighbours) given one label: a window right behind
    the scanner's azimuth of +-180 degrees is one opening, not two."""
    if n_lab < 3 or proj.width * proj.deg_per_px < 360.0 - proj.deg_per_px:
        return labels
    left, right = labels[:, 0], labels[:, -1]
    pairs = {(int(a), int(b)) for a, b in zip(left, right, strict=True) if a > 0 and b > 0
             and a != b}
    if not pairs:
        return labels
    return _merged_labels(labels, n_lab, pairs)


def _pixel_dirs(proj: Projection, flat: NDArray[np.int64], du: float = 0.5,
                dv: float = 0.5) -> NDArray[np.float64]:
    rows, cols = np.divmod(flat, proj.width)
    return proj.direction_of(cols + du, rows + dv)


def _pixel_corners(proj: Projection, wall: Wall, comp: NDArray[np.int64],
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """The four corners of each pixel of ``comp`` on the wall's plane: ``u`` and ``z``,
    (P, 4) each; None where a pixel's ray misses the plane."""
    corners = []
    for du, dv in ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)):
        d = _pixel_dirs(proj, comp, du, dv)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = wall.c / (d @ wall.normal)
        corners.append(d * t[:, None])
    cu = np.stack([c @ wall.u_axis for c in corners], axis=1)
    cz = np.stack([c[:, 2] for c in corners], axis=1)
    if not (np.isfinite(cu).all() and np.isfinite(cz).all()):
        return None
    return cu, cz


def pixel_extent(proj: Projection, wall: Wall, comp: NDArray[np.int64],
                 ) -> tuple[float, float, float, float] | None:
    """The whole extent (u0, u1, z0, z1) of the pixels ``comp`` on the wall, none
    trimmed; None where a pixel's ray misses the plane."""
    corners = _pixel_corners(proj, wall, comp)
    if corners is None:
        return None
    cu, cz = corners
    return float(cu.min()), float(cu.max()), float(cz.min()), float(cz.max())


def _opening_from_pixels(proj: Projection, wall: Wall, k: int,
                         comp: NDArray[np.int64]) -> Opening | None:
    corners = _pixel_corners(proj, wall, comp)
    if corners is None:
        return None
    cu, cz = corners  # (P, 4)
    # A large opening's box leaves out the outermost half per cent of its pixels'
    # corners (a stray pixel at its edge); refine_box walks from it out to where the
    # points say the edge is, up to REFINE_REACH_PX beyond all of them.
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
    bbox = wrapped_bbox(rows, cols, proj.width)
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


def _without_wall_around(op: Opening, wall: Wall, eps: float = 0.05) -> bool:
    """Whether the opening lacks the wall around it that a real opening has.

    A door or a floor-reaching pane reaches the floor, and floor-to-ceiling glazing (a
    glass wall between columns or frames) the ceiling too: an opening may reach both of
    the wall's height limits. One that reaches both of its ends, or three sides, is the
    gap between two planes, not a hole in one.
    """
    u0, u1, z0, z1 = op.box
    left, right = u0 <= wall.u_range[0] + eps, u1 >= wall.u_range[1] - eps
    low, high = z0 <= wall.z_range[0] + eps, z1 >= wall.z_range[1] - eps
    return (left and right) or int(left) + int(right) + int(low) + int(high) >= 3


#: The strip tested above an opening for a lintel: this high, or two pixels where
#: those are larger.
ABOVE_STRIP_M = 0.2


def _open_above(op: Opening, wall: Wall, proj: Projection) -> bool:
    """Whether the opening is open to the sky at its top: across most of its width, no
    ray just above it, on the wall's plane, brought anything back. A window or a door
    has a lintel above it (or a ceiling, for floor-to-ceiling glass), which returns; the
    sky above a lower roof between two taller neighbours, inside a street facade's
    rectangle, does not."""
    u0, u1, _, z1 = op.box
    strip = max(ABOVE_STRIP_M, 2.0 * pixel_size(op, 1))
    # Rows of samples from just above the edge to the strip's top, columns across the
    # opening: a column is closed where any of its samples returned (a transom between
    # two stacked panes is a few centimetres high, and the pane above returns nothing).
    uu, zz = np.meshgrid(np.linspace(u0, u1, 9), np.linspace(z1 + 0.1 * strip, z1 + strip, 8))
    returned = proj.count.reshape(-1)[_sample_pixels(wall, proj, uu, zz)] > 0
    return bool(np.mean(~returned.any(axis=0)) >= 0.5)


def _on_wall(wall: Wall, uu: NDArray[np.float64], zz: NDArray[np.float64],
             ) -> NDArray[np.float64]:
    """The points (K, 3), relative to the scanner, at ``(uu, zz)`` of the wall's plane."""
    pts = (wall.normal * wall.c)[None, :] + uu.reshape(-1, 1) * wall.u_axis[None, :]
    pts[:, 2] = zz.reshape(-1)
    return pts


def _sample_pixels(wall: Wall, proj: Projection, uu: NDArray[np.float64],
                   zz: NDArray[np.float64]) -> NDArray[np.int64]:
    """Flat pixel index of each point ``(uu, zz)`` of the wall (any shape, kept)."""
    az, el, _ = angles_deg(_on_wall(wall, uu, zz))
    row, col = proj.pixel_of(az, el)  # rows clipped into the image
    return (row * proj.width + col).reshape(uu.shape)


#: :func:`box_classes` samples a box this many times per pixel it spans, along each
#: axis, with at least ``BOX_SAMPLES_MIN`` and at most ``BOX_SAMPLES_MAX`` samples.
BOX_SAMPLES_PER_PX = 4
BOX_SAMPLES_MIN = 9
BOX_SAMPLES_MAX = 128


def _pixels_spanned(wall: Wall, proj: Projection, u: tuple[float, float],
                    z: tuple[float, float]) -> float:
    """How many pixels the wall segment from ``(u[0], z[0])`` to ``(u[1], z[1])`` spans."""
    az, el, _ = angles_deg(_on_wall(wall, np.array(u), np.array(z)))
    d_az = (az[1] - az[0] + 180.0) % 360.0 - 180.0
    return float(max(abs(d_az) / proj.deg_per_px, abs(el[1] - el[0]) / proj.deg_per_row))


def box_classes(wall: Wall, proj: Projection, cls_img: NDArray[np.int8],
                box: tuple[float, float, float, float]) -> tuple[float, float]:
    """Fractions of a wall box's area on (occluded, on-wall) pixels.

    The area is sampled at the centres of a grid of cells, ``BOX_SAMPLES_PER_PX`` of
    them a pixel along each axis. A grid through the box's corners (9 x 9 before) put
    its outer samples on the box's edges, and a pane's edge, and so a strip's beside
    it, lies on a pixel boundary: under a 0.6 mm move of the scanner a whole column of
    samples changed pixel, and a strip's occluded share went from 0.37 to 0.44 on the
    hall sample.
    """
    u0, u1, z0, z1 = box
    zm, um = 0.5 * (z0 + z1), 0.5 * (u0 + u1)
    n_u, n_z = (int(np.clip(np.ceil(BOX_SAMPLES_PER_PX * _pixels_spanned(wall, proj, uu, zz)),
                            BOX_SAMPLES_MIN, BOX_SAMPLES_MAX))
                for uu, zz in (((u0, u1), (zm, zm)), ((um, um), (z0, z1))))
    cu = u0 + (np.arange(n_u) + 0.5) * ((u1 - u0) / n_u)
    cz = z0 + (np.arange(n_z) + 0.5) * ((z1 - z0) / n_z)
    uu, zz = np.meshgrid(cu, cz)
    c = cls_img[_sample_pixels(wall, proj, uu, zz)]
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
    for axis, (lo, hi) in enumerate(((0, 1), (2, 3))):
        seps = [0.5 * (first[hi] + second[lo])
                for first, second in _separated_pairs(parts, wall, proj, cls_img, axis)]
        grids.append(_regular_grid(np.asarray(seps, dtype=np.float64)))
    return tuple(grids)


def _separated_pairs(parts: list[Opening], wall: Wall, proj: Projection,
                     cls_img: NDArray[np.int8], axis: int, *,
                     keep: Callable[[Box, Box], bool] | None = None,
                     ) -> Iterator[tuple[Box, Box]]:
    """The boxes (first, second along ``axis``) of each pair of neighbouring pieces
    that a narrow gap showing the wall itself parts: side by side along ``u`` (a
    mullion) for ``axis`` 0, one above the other (a transom) for 1. The pieces overlap
    across the gap by half the shorter one, the gap is at most 0.3 m, and more than a
    fifth of it is wall. ``keep`` (first, second) picks pairs before the gap is looked
    at in the image."""
    olo, ohi = (2, 3) if axis == 0 else (0, 1)
    for i, pa in enumerate(parts):
        for pb in parts[i + 1:]:
            a, b = pa.box, pb.box
            if min(a[ohi], b[ohi]) - max(a[olo], b[olo]) < 0.5 * min(
                    a[ohi] - a[olo], b[ohi] - b[olo]):
                continue
            first, second, gap, g = _gap_box(a, b, axis, pad=0.02)
            if not -0.05 <= gap <= 0.3:
                continue
            if keep is not None and not keep(first, second):
                continue
            _, on_wall = box_classes(wall, proj, cls_img, g)
            if on_wall > 0.2:
                yield first, second


#: The spacings a grid of separators is sought at (metres): a mullion pitch under
#: 0.4 m is a frame's glazing bars, not panes a scan resolves.
GRID_PITCH_RANGE_M = (0.4, 4.0)
#: A pitch fits when lines of its comb (within ``GRID_TOL_SHARE`` of the pitch) hold at
#: least ``GRID_MIN_SHARE`` of the separators, on at least two distinct lines, and at
#: least ``GRID_MIN_TEETH`` of the comb's lines between the first and the last of those
#: hold one.
GRID_TOL_SHARE = 0.05
GRID_MIN_SHARE = 0.75
GRID_MIN_TEETH = 0.6
#: Separators closer than this are one line (the pairs of pieces on either side of a
#: mullion each report it).
GRID_LINE_GAP_M = 0.1


def _regular_grid(seps: NDArray[np.float64], /) -> tuple[float, float] | None:
    """``(first position, spacing)`` of the regular grid the separator positions lie on,
    or None (fewer than three separators, or no pitch that fits).

    ``seps`` holds one position per pair of pieces with a strip of wall between them, so
    a mullion that parts several pairs counts several times, and a stray gap (an
    occluder's shadow, a column) once or a few times. They are grouped into lines; the
    pitch is the longest at which a comb's lines hold most of the separators with few
    of its lines empty (see the constants), since every whole fraction of the pitch
    fits too. A comb's coherence (``|mean exp(2 pi i x / p)|``), used before, fell
    below its bar at the true pitch when one stray line was seen by five pairs, and a
    half or third of the pitch then fitted by chance (0.98 m for a 1.96 m
    curtain wall, 0.93 m for 2.72 m transoms, once the grid's bins started elsewhere).
    Pitch and first position are then fitted by least squares over the lines on it.
    """
    xs = np.sort(np.asarray(seps, dtype=np.float64))
    if len(xs) < 3 or np.ptp(xs) < GRID_PITCH_RANGE_M[0]:
        return None
    groups = np.split(xs, np.flatnonzero(np.diff(xs) > GRID_LINE_GAP_M) + 1)
    pos = np.array([float(np.mean(g)) for g in groups])
    weight = np.array([len(g) for g in groups], dtype=np.float64)
    total = float(weight.sum())
    pitches = np.arange(GRID_PITCH_RANGE_M[1], GRID_PITCH_RANGE_M[0], -0.002)
    # each line as the comb's anchor: which lines lie on that comb
    d = pos[None, :] - pos[:, None]
    for p in pitches:
        tol = GRID_TOL_SHARE * p
        off = d - p * np.round(d / p)
        on = np.abs(off) <= tol
        held = on.astype(np.float64) @ weight
        best = int(np.argmax(held))
        if held[best] < GRID_MIN_SHARE * total:
            continue
        lines = np.flatnonzero(on[best])
        if len(lines) < 2:
            continue
        n = np.round((pos[lines] - pos[best]) / p).astype(np.int64)
        teeth = int(n.max() - n.min()) + 1
        # (two lines on one tooth and no other give no pitch to fit: the least squares
        # over a single tooth is singular, and numpy's SVD failed on it)
        if len(np.unique(n)) < max(2.0, GRID_MIN_TEETH * teeth):
            continue
        step, x0 = (float(v) for v in np.polyfit(n, pos[lines], 1, w=np.sqrt(weight[lines])))
        return x0, step
    return None


def _on_grid(x: float, grid: tuple[float, float] | None, *, tol: float) -> bool:
    if grid is None:
        return False
    x0, step = grid
    k = round((x - x0) / step)
    return abs(x - (x0 + k * step)) <= tol


def _merge_split_panes(parts: list[Opening], wall: Wall, proj: Projection,
                       cls_img: NDArray[np.int8], *, params: OpeningsParams,
                       empty: NDArray[np.bool_] | None = None) -> list[Opening]:
    """Join pieces of one pane that an occluder in front (a beam, a column) cut apart.

    Two pieces join when they line up (same extent across the gap within 0.15 m or 15 %),
    the gap is at most ``bridge_m`` and is mostly occluded; a gap showing the wall itself
    (a mullion, a transom) keeps them apart. With ``empty`` (H * W, the bins without a
    return), an opening wider than a pane is then cut where a strip of lost data crosses
    it (:func:`_split_on_lost_strips`). An opening that spans two panes stacked
    elsewhere on the wall is cut at the transom between them (:func:`_split_at_transoms`).
    """
    ops = list(parts)
    # Panes of a curtain wall are alike: where a wall has a grid of them, two pieces that
    # are each nearly a whole pane are two panes with an occluded mullion between them.
    # A pane is no larger than the wall's large pieces: two pieces join only where the
    # result is no more than MAX_MERGED_SHARE times the area-weighted median size of the
    # pieces along the join. Two near-whole panes with an occluded mullion between them
    # stay apart, and the fragments an occluder leaves (often most of the pieces, but
    # little of their area) do not shrink that size as a plain median would.
    typical = None
    if len(ops) >= 4:
        areas = np.array([(o.box[1] - o.box[0]) * (o.box[3] - o.box[2]) for o in ops])
        typical = tuple(weighted_median(np.array([o.box[hi] - o.box[lo] for o in ops]), areas)
                        for lo, hi in ((0, 1), (2, 3)))
    grids = _separator_grid(ops, wall, proj, cls_img)
    # The first pair (in the order of the list) that joins is joined, then the search
    # starts again. A pair's answer depends on its two pieces only, so it is kept: after
    # a join only the pairs with the new piece are worked out (a wall of a thinned or
    # packet-lossy scan falls into hundreds of pieces, and searching every pair again
    # after every join took tens of minutes). The cheap tests come first, for all pairs
    # at once; they are the loop's own, in the same order.
    answers: dict[tuple[int, int], Opening | None] = {}
    alive = list(ops)  # every piece made here stays referenced, so ids stay unique
    while True:
        joined: tuple[int, int, Opening] | None = None
        for i, j in _join_candidates(ops, typical, params.bridge_m):
            key = (id(ops[i]), id(ops[j]))
            if key not in answers:
                answers[key] = _try_join(ops[i], ops[j], wall, proj, cls_img, grids,
                                         typical, params=params)
            found = answers[key]
            if found is not None:
                joined = (i, j, found)
                break
        if joined is None:
            break
        i, j, merged = joined
        ops[i] = merged
        alive.append(merged)
        del ops[j]
    if empty is not None and typical is not None:
        ops = [part for op in ops
               for part in _split_on_lost_strips(op, wall, proj, grids, typical, empty)]
    transoms = _transom_lines(ops, wall, proj, cls_img)
    if transoms:
        ops = [part for op in ops for part in _split_at_transoms(op, transoms, wall, proj)]
    return _completed_to_grid(ops, wall, proj, cls_img, grids, params=params)


#: A strip across an opening is lost data where at least this share of the samples
#: along it, across the opening, fall in bins without a return, and as large a share
#: does so for ``LOST_LINE_BEYOND_PX`` pixels past the opening's edges on both sides:
#: the empty strip runs on out of the opening, as a lost packet's columns run across
#: the whole view. A pane's glass with nothing in range behind it is empty
#: too, but its frame beyond its edges is not. Counting a strip past one edge only, two
#: of the six labelled real street frames got 3 more false windows.
LOST_LINE_SHARE = 0.8
LOST_LINE_BEYOND_PX = 3


def _split_on_lost_strips(op: Opening, wall: Wall, proj: Projection,
                          grids: tuple[tuple[float, float] | None, ...],
                          typical: tuple[float, ...], empty: NDArray[np.bool_],
                          ) -> list[Opening]:
    """``op`` cut where a strip of lost data crosses it, if it is larger than one of its
    wall's panes; ``[op]`` otherwise.

    A scan that loses a packet loses a band of azimuth columns of every ring, and
    :func:`glasscore.physics.rays.lost_returns` keeps such a band where it crosses a
    window inside the window (the bins on both sides of it went through). Where the
    band covers a mullion of a curtain wall, the two panes beside it become one
    opening, wider than ``MAX_MERGED_SHARE`` times the wall's typical pane (the
    area-weighted median of its pieces, as :func:`_merge_split_panes` joins no larger).
    Such an opening is cut in each strip of lost data across it (see
    :data:`LOST_LINE_SHARE`) at least ``MIN_PANE_M`` from its edges: at the line of the
    wall's mullion grid in the strip where the wall has one, else in the strip's
    middle, where the unseen mullion is most likely to be. Only mullions are sought
    so (strips along ``z``, cut in ``u``): a lost packet takes columns, and on the
    shared real street frames of a 32-ring lidar, empty rows (between its rings) cut
    narrow openings into stacked pieces.
    """
    u0, u1, z0, z1 = op.box
    n_panes = round((u1 - u0) / typical[0])
    if u1 - u0 <= MAX_MERGED_SHARE * typical[0] or n_panes < 2 or u1 - u0 < 2 * MIN_PANE_M:
        return [op]
    px = pixel_size(op, 0)
    xs = np.arange(u0 + MIN_PANE_M, u1 - MIN_PANE_M + 1e-9, max(0.5 * px, 0.01))
    lost = np.flatnonzero([_lost_line(wall, proj, empty, float(x), z0, z1, pixel_size(op, 1))
                           for x in xs])
    cuts = []
    for run in np.split(lost, np.flatnonzero(np.diff(lost) > 1) + 1):
        if len(run) == 0:
            continue
        a, b = float(xs[run[0]]), float(xs[run[-1]])
        cut = 0.5 * (a + b)
        if grids[0] is not None:
            x0, step = grids[0]
            line = x0 + step * np.round((cut - x0) / step)
            if a - 0.5 * px <= line <= b + 0.5 * px:
                cut = float(line)
        cuts.append(cut)
    # as many cuts as the opening is panes, each the strip nearest a pane's edge if the
    # opening were that many typical panes
    chosen = set()
    for k in range(1, n_panes):
        want = u0 + k * (u1 - u0) / n_panes
        near = [c for c in cuts if abs(c - want) <= 0.5 * typical[0]]
        if near:
            chosen.add(min(near, key=lambda c: abs(c - want)))
    if not chosen:
        return [op]
    edges = [u0, *sorted(chosen), u1]
    return _parts_in_boxes(op, [(e0, e1, z0, z1) for e0, e1 in itertools.pairwise(edges)],
                           wall, proj)


#: A transom is a line of wall parting two stacked pieces of the same column with a gap
#: of at most 0.3 m (:func:`_separated_pairs`, as the separator grid has them), seen
#: between at least this many such pairs along the wall ...
TRANSOM_MIN_PAIRS = 2
#: ... where each of the two pieces is at least this share of the pair's height: two
#: panes, not a pane and a sliver (a ring's gap or an occluder's shadow across one pane
#: leaves a piece a quarter of its height or less) ...
TRANSOM_MIN_PIECE_SHARE = 0.3
#: ... and an opening is two panes stacked where its bottom and top lie within this of
#: the lower piece's bottom and the upper piece's top of one of those pairs.
TRANSOM_MATCH_M = 0.25


def _transom_lines(ops: list[Opening], wall: Wall, proj: Projection,
                   cls_img: NDArray[np.int8]) -> list[tuple[float, list[tuple[float, float]]]]:
    """The transoms seen on a wall: per line (``z``), the bottom and top of each pair of
    stacked pieces it parts (see :data:`TRANSOM_MIN_PAIRS`)."""
    def two_panes(first: Box, second: Box) -> bool:
        span = second[3] - first[2]
        return min(first[3] - first[2], second[3] - second[2]) >= TRANSOM_MIN_PIECE_SHARE * span

    seps = [(0.5 * (first[3] + second[2]), first[2], second[3]) for first, second
            in _separated_pairs(ops, wall, proj, cls_img, 1, keep=two_panes)]
    if not seps:
        return []
    seps.sort()
    zs = np.array([q[0] for q in seps])
    lines = []
    for group in np.split(np.arange(len(zs)), np.flatnonzero(np.diff(zs) > GRID_LINE_GAP_M) + 1):
        if len(group) >= TRANSOM_MIN_PAIRS:
            lines.append((float(np.mean(zs[group])), [(seps[k][1], seps[k][2]) for k in group]))
    return lines


def _split_at_transoms(op: Opening, lines: list[tuple[float, list[tuple[float, float]]]],
                       wall: Wall, proj: Projection) -> list[Opening]:
    """``op`` cut at each transom line across it where it spans what a pair of stacked
    pieces parted at that line spans elsewhere on the wall; ``[op]`` otherwise.

    A ring lidar's rings lie 0.2-0.3 m apart on a curtain wall 7-10 m away, so a
    transom a few centimetres high between two rings returns nothing, and two panes
    stacked in a column read as one opening: the ring64 suite's halls had eight such
    pairs of panes merged (each two misses and a false window). Where a ring did hit the
    same transom in other columns, the pieces there are parted at its line; an opening
    that reaches from the lower piece's bottom to the upper piece's top of such a pair
    (within ``TRANSOM_MATCH_M``) is the same two panes, and is cut at the line. Each
    piece is at least twice ``MIN_PANE_M`` high."""
    u0, u1, z0, z1 = op.box
    cuts = [z for z, pairs in lines
            if z0 + 2 * MIN_PANE_M < z < z1 - 2 * MIN_PANE_M
            and any(abs(z0 - b) <= TRANSOM_MATCH_M and abs(z1 - t) <= TRANSOM_MATCH_M
                    for b, t in pairs)]
    if not cuts:
        return [op]
    edges = [z0, *sorted(cuts), z1]
    return _parts_in_boxes(op, [(u0, u1, e0, e1) for e0, e1 in itertools.pairwise(edges)],
                           wall, proj)


def _lost_line(wall: Wall, proj: Projection, empty: NDArray[np.bool_], u: float,
               z0: float, z1: float, px: float) -> bool:
    """Whether the wall's vertical line at ``u`` from ``z0`` to ``z1`` lies in lost data
    (see :data:`LOST_LINE_SHARE`); ``px`` is a pixel's height on the wall."""
    n = int(np.clip(np.ceil(4 * (z1 - z0) / max(px, 1e-3)), BOX_SAMPLES_MIN, BOX_SAMPLES_MAX))
    across = z0 + (np.arange(n) + 0.5) * ((z1 - z0) / n)
    beyond = (np.arange(1, 4 * LOST_LINE_BEYOND_PX + 1) / 4) * px
    shares = [float(np.mean(empty[_sample_pixels(wall, proj, np.full(len(zz), u), zz)]))
              for zz in (across, z0 - beyond, z1 + beyond)]
    return shares[0] >= LOST_LINE_SHARE and min(shares[1], shares[2]) >= LOST_LINE_SHARE


def _join_candidates(ops: list[Opening], typical: tuple[float, ...] | None,
                     bridge_m: float) -> list[tuple[int, int]]:
    """The pairs ``(i, j)``, ``i < j`` in order, that pass the cheap tests of
    :func:`_try_join` along either axis (aligned across the gap, not larger than a pane,
    a gap no wider than ``bridge_m``), worked out for all pairs at once."""
    n = len(ops)
    if n < 2:
        return []
    b = np.array([o.box for o in ops], dtype=np.float64)
    ok = np.zeros((n, n), dtype=bool)
    for axis in (0, 1):
        lo, hi = (0, 1) if axis == 0 else (2, 3)
        olo, ohi = (2, 3) if axis == 0 else (0, 1)
        ext = b[:, ohi] - b[:, olo]
        size = np.minimum(ext[:, None], ext[None, :])
        tol = np.maximum(0.15, 0.15 * size)
        good = ((np.abs(b[:, None, olo] - b[None, :, olo]) <= tol)
                & (np.abs(b[:, None, ohi] - b[None, :, ohi]) <= tol))
        if typical is not None:
            span = (np.maximum(b[:, None, hi], b[None, :, hi])
                    - np.minimum(b[:, None, lo], b[None, :, lo]))
            good &= ~(span > MAX_MERGED_SHARE * typical[axis])
        a_first = b[:, None, lo] <= b[None, :, lo]
        gap = np.where(a_first, b[None, :, lo] - b[:, None, hi], b[:, None, lo] - b[None, :, hi])
        good &= ~(gap > bridge_m)
        ok |= good
    i, j = np.nonzero(np.triu(ok, k=1))
    return list(zip(i.tolist(), j.tolist(), strict=True))


def _try_join(pa: Opening, pb: Opening, wall: Wall, proj: Projection,
              cls_img: NDArray[np.int8], grids: tuple[tuple[float, float] | None, ...],
              typical: tuple[float, ...] | None, *, params: OpeningsParams) -> Opening | None:
    """``pa`` and ``pb`` joined into one opening where they are pieces of one pane (see
    :func:`_merge_split_panes`), else None."""
    a, b = pa.box, pb.box
    for axis in (0, 1):  # 0: side by side along u, 1: stacked along z
        lo, hi = (0, 1) if axis == 0 else (2, 3)
        olo, ohi = (2, 3) if axis == 0 else (0, 1)
        size = min(a[ohi] - a[olo], b[ohi] - b[olo])
        tol = max(0.15, 0.15 * size)
        if abs(a[olo] - b[olo]) > tol or abs(a[ohi] - b[ohi]) > tol:
            continue
        if typical is not None and max(a[hi], b[hi]) - min(a[lo], b[lo]) > \
                MAX_MERGED_SHARE * typical[axis]:
            continue
        first, second, gap, g = _gap_box(a, b, axis)
        if gap > params.bridge_m:
            continue
        centre = 0.5 * (first[hi] + second[lo])
        if _on_grid(centre, grids[axis], tol=max(0.5 * gap, 0.1)):
            continue  # a mullion (transom) of the wall's grid hides there
        if gap > 0.02:
            occluded, on_wall = box_classes(wall, proj, cls_img, g)
            if occluded < 0.6 or on_wall > 0.2:
                continue
        else:
            # Touching pieces: the pixels between them were no through pixels. Wall
            # there (a mullion narrower than a pixel) keeps them apart; an occluder's
            # edge does not.
            _, _, _, g = _gap_box(a, b, axis, pad=0.5 * pixel_size(pa, axis))
            _, on_wall = box_classes(wall, proj, cls_img, g)
            if on_wall > 0.2:
                continue
        box = (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))
        area_a = (a[1] - a[0]) * (a[3] - a[2]) * pa.fill
        area_b = (b[1] - b[0]) * (b[3] - b[2]) * pb.fill
        return Opening(
            wall=pa.wall, rect=_rect_on_wall(wall, box), box=box,
            pixels=np.concatenate([pa.pixels, pb.pixels]),
            bbox_px=union_bbox(pa.bbox_px, pb.bbox_px, proj.width),
            fill=min(1.0, (area_a + area_b) / max((box[1] - box[0]) * (box[3] - box[2]), 1e-9)),
            score=0.0, kind="opening", evidence={})
    return None


def pixel_size(op: Opening, axis: int) -> float:
    """The size on the wall of one of the opening's pixels along ``axis`` (0: u, 1: z)."""
    c0, r0, c1, r1 = op.bbox_px
    if axis == 0:
        return (op.box[1] - op.box[0]) / (c1 - c0 + 1)
    return (op.box[3] - op.box[2]) / (r1 - r0 + 1)


def _overlap(a: list[float] | tuple[float, ...], b: tuple[float, float, float, float]) -> bool:
    """Whether two wall boxes ``(u0, u1, z0, z1)`` overlap with positive area."""
    return min(a[1], b[1]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[2], b[2])


#: A pane cut short is grown to its grid line across an occluded strip up to this share
#: of the grid's step (the line is where the pane's edge can be; a strip of a whole step
#: would be a pane of its own).
GRID_COMPLETE_SHARE = 0.75


#: A strip between a pane's edge and its grid line is the shadow of something in front
#: (a column, the mullion's own depth) where at least this share of it is occluded. On
#: the hall sample the strips in a mullion's shadow are 0.37-0.80 occluded, the rest of
#: them mostly the mullion's face, and the other strips 0.00-0.16: 0.6, the bar before,
#: lay inside the first group, and a 0.53 mm move of the scanner took one strip
#: from 0.556 to 0.63 (a pane's edge moved 15 cm), another from 0.494 to 0.605.
GRID_OCCLUDED_SHARE = 0.3


#: An edge within a pixel of its grid line moves to it; from ``1 - GRID_SNAP_FADE`` to
#: ``1 + GRID_SNAP_FADE`` pixels away it moves by a share of the gap that falls
#: linearly from all to none. On the hall sample one pane's gap was 0.0577 m against
#: its 0.0575 m pixel, and a 0.98 mm move of the scanner made it 0.0570 m, which
#: moved the edge by 5.7 cm; with the fade, no window centre moves more than 0.9 cm
#: under 24 moves of the hall sample.
#: Wider fades move more edges part of the way (measured on the suites and 16 moves of
#: the hall sample): all the way at half a pixel and none at one narrowed hall_s2's
#: panes, and one lost its kind; all the way at one pixel and none at two moved a hall
#: pane's edge 2.7 cm under a move; all at half a pixel and none at one and a half
#: split a hall pane under one of the 16 moves.
GRID_SNAP_FADE = 0.05


def _completed_to_grid(ops: list[Opening], wall: Wall, proj: Projection,
                       cls_img: NDArray[np.int8], grids: tuple[tuple[float, float] | None, ...],
                       *, params: OpeningsParams) -> list[Opening]:
    """Each pane cut short by an occluder in front, grown to its wall's separator grid.

    On a wall with a regular grid of mullions (transoms), a column standing in front of
    one hides the edge of the pane beside it: the pane is found only as far as the
    column's shadow. Where the strip between an edge and the next separator line beyond
    it is mostly occluded, free of other pieces that could be panes themselves (at least
    ``min_size_m`` across) and no wider than ``bridge_m`` or
    ``GRID_COMPLETE_SHARE`` of the grid's step, whichever is more, the edge moves to that
    line. The grid comes from the separators seen elsewhere on the wall. (A column's
    shadow at oblique incidence is wider than the column: 1.1 m beside a 1.95 m pane of
    the simulated hall, at 51 degrees.)
    """
    out = []
    # Pieces that are no opening by themselves (under min_size_m across: a sliver of
    # through pixels in a transom's strip, which a 0.6 mm move of the scanner can make
    # or lose on the hall sample) do not hold a strip against its pane.
    panes = [o for o in ops if large_enough(o, params.min_size_m)]
    for op in ops:
        box = list(op.box)
        for axis in (0, 1):
            grid = grids[axis]
            if grid is None:
                continue
            x0, step = grid
            for side in (0, 1):
                i = 2 * axis + side
                edge = box[i]
                # the next line outwards, however close: an edge a little short of a
                # line moves to it only a little, so no size of the shortfall is a
                # cut-off where the edge jumps (0.05 m once was: a 0.6 mm move of the
                # scanner moved a hall pane's edge by 5 cm)
                k = np.floor((edge - x0) / step) + (1 if side else 0)
                line = x0 + k * step
                gap = abs(line - edge)
                if not 0.0 < gap <= max(params.bridge_m, GRID_COMPLETE_SHARE * step):
                    continue
                strip = list(box)
                strip[2 * axis], strip[2 * axis + 1] = sorted((edge, line))
                if any(_overlap(strip, other.box) for other in panes if other is not op):
                    continue  # the strip holds another pane's piece: not this pane's
                occluded, _ = box_classes(wall, proj, cls_img,
                                          (strip[0], strip[1], strip[2], strip[3]))
                if occluded >= GRID_OCCLUDED_SHARE:
                    box[i] = float(line)
                    continue
                # Within a pixel of the line the pixels cannot tell where between the
                # two the pane ends, and the separator is there: the edge moves to it,
                # by less and less over GRID_SNAP_FADE either side of a pixel.
                share = (1.0 + GRID_SNAP_FADE - gap / pixel_size(op, axis)) / (2 * GRID_SNAP_FADE)
                move = gap * float(np.clip(share, 0.0, 1.0))
                if move > 0.0:
                    box[i] = float(edge + (move if side else -move))
        lo_u, hi_u = max(box[0], wall.u_range[0]), min(box[1], wall.u_range[1])
        lo_z, hi_z = max(box[2], wall.z_range[0]), min(box[3], wall.z_range[1])
        grown = (lo_u, hi_u, lo_z, hi_z)
        if grown == op.box:
            out.append(op)
            continue
        # The fill stays: what the occluder hides is unknown, not wall.
        out.append(Opening(wall=op.wall, rect=_rect_on_wall(wall, grown), box=grown,
                           pixels=op.pixels, bbox_px=op.bbox_px, fill=op.fill,
                           score=op.score, kind=op.kind, evidence=op.evidence))
    return out


#: Edge refinement: points deeper than this behind the wall's face are the opening's
#: (through, a recessed pane, ghosts); within it they are the wall's face or frame. The
#: same depth as :data:`glasscore.physics.evidence.RECESS_MIN_M`.
FACE_DEPTH_M = 0.08


def _cut_with_wall(wall: Wall, rel: NDArray[np.float64], /,
                   ) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64],
                              NDArray[np.float64]]:
    """Each point's ray (``rel`` (K, 3), relative to the scanner) cut with the wall's
    plane: which rays meet it, and for those the crossing's ``u`` and ``z`` and the
    point's depth behind the wall's face (> 0 behind; the normal points at the scanner)."""
    dot = rel[:, :2] @ wall.normal[:2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = wall.c / dot
    ok = np.isfinite(t) & (t > 0)
    cross = rel[ok] * t[ok, None]
    return ok, cross @ wall.u_axis, cross[:, 2], wall.c - dot[ok]


#: Strips per pixel in which :func:`refine_box` walks an edge out. On the scanner's
#: raster a bin is 7/4 of a step across (:func:`glasscore.physics.grid.raster_ratio`)
#: and starts an eighth of a step before a ray, so strips of a quarter step from the
#: bin's edge have each column of rays in their middle. Thirds of a pixel cut through
#: the columns: on the hall sample a ray that lay on a strip's boundary put a pane's
#: edge one strip (8 cm) further out, or not, under a 0.5 mm move of the scanner. On
#: other grids the strips are only finer.
REFINE_STRIPS_PER_PIXEL = 7
#: Pixels out from the pixel box that :func:`refine_box` can move an edge, at most.
REFINE_REACH_PX = 2


def refine_box(op: Opening, wall: Wall, rel: NDArray[np.float64], /,
               *, footprint_m: tuple[float, float],
               extent: tuple[float, float, float, float] | None = None) -> Opening:
    """The opening's box with each edge moved to where the points say it is.

    The pixel box is as coarse as the grid: an edge pixel that is part wall, part
    opening is not a through pixel, so narrow windows come out a pixel or two short.
    ``rel`` (K, 3) are the points, relative to the scanner, around the box (its pixels
    and one or two pixels beyond). Each point's ray is cut with the wall's plane; points
    more than ``FACE_DEPTH_M`` behind the face belong to the opening, those from
    ``FACE_DEPTH_M`` behind to ``FRAME_FRONT_M`` in front of it to the wall or its frame
    (a curtain wall's transom stands up to 0.2 m before the glass, whose plane is the
    wall's: counted as saying nothing, it let a hall pane's edge step over the transom
    onto the next pane, or not, as one return fell 2 mm either side of the face's
    depth); points further in front (occluders) say nothing. Outwards from each edge,
    in strips ``1 / REFINE_STRIPS_PER_PIXEL`` of a pixel's ``footprint_m`` (along u,
    along z) wide, the edge moves past each strip where the opening's points are the
    majority, up to the first strip where the wall's are, and at most
    ``REFINE_REACH_PX`` pixels beyond the outer of the box's edge and ``extent`` (the
    whole extent of the opening's pixels, of which the box may leave a few out). It
    goes half a strip beyond the strip's outermost opening point: on the scanner's
    raster, where the rays lie in the strips' middles, the strip's outer side; off it,
    with the rays, not by a strip as a column of them crosses a strip's boundary.
    Strips with no point are passed over. Edges only move outwards: a pane that returns
    points close to the wall's face (a flush pane) looks like wall here, so the points
    cannot show that the pixel box is too large.
    """
    _, u, z, depth = _cut_with_wall(wall, rel)
    deep = depth > FACE_DEPTH_M
    face = (depth <= FACE_DEPTH_M) & (depth >= -FRAME_FRONT_M)
    box = list(op.box)
    for side in range(4):
        strip = footprint_m[0 if side < 2 else 1] / REFINE_STRIPS_PER_PIXEL
        along, other = (u, z) if side < 2 else (z, u)
        lo_o, hi_o = (box[2], box[3]) if side < 2 else (box[0], box[1])
        pad = 0.1 * (hi_o - lo_o)
        across = (other >= lo_o + pad) & (other <= hi_o - pad)
        sign = -1.0 if side % 2 == 0 else 1.0  # outwards: -u, +u, -z, +z
        edge = box[side]
        pos = sign * (along - edge)  # > 0 outside the box
        # The reach counts from the outer of the box's edge and its pixels' (the box
        # may leave a few out): the walk then ends at the same place whichever of the
        # edge's sparse pixels the box kept. It did not on room_scan1: its passage's
        # bottom row held one pixel and the row above two or three, the box's edge
        # moved a row as a 1 mm move of the scanner took the third, and the walk, over
        # floor returns behind the wall all the way, ended 6 cm higher or lower.
        beyond = 0.0 if extent is None else max(0.0, sign * (extent[side] - edge))
        n_strips = int(np.ceil(beyond / strip - 1e-9)) + REFINE_REACH_PX * REFINE_STRIPS_PER_PIXEL
        for k in range(n_strips):
            in_strip = across & (pos >= k * strip) & (pos < (k + 1) * strip)
            n_deep = int(np.count_nonzero(in_strip & deep))
            n_face = int(np.count_nonzero(in_strip & face))
            if n_deep + n_face == 0:
                continue
            if n_deep <= n_face:
                break  # the wall's face beyond the box: the edge is found
            # Half a strip beyond the strip's outermost opening point. Off the raster a
            # column of rays may lie on a strip's boundary: room_scan1's passage W2 had
            # an edge one strip (2.7 cm) further out, or not, as a 1 mm move took it
            # from one strip to the next.
            outer = float(pos[in_strip & deep].max()) + 0.5 * strip
            box[side] = edge + sign * outer
    u0, u1 = max(box[0], wall.u_range[0]), min(box[1], wall.u_range[1])
    z0, z1 = max(box[2], wall.z_range[0]), min(box[3], wall.z_range[1])
    if u1 - u0 <= 0 or z1 - z0 <= 0:
        return op
    refined = (float(u0), float(u1), float(z0), float(z1))
    return Opening(wall=op.wall, rect=_rect_on_wall(wall, refined), box=refined,
                   pixels=op.pixels, bbox_px=op.bbox_px, fill=op.fill, score=op.score,
                   kind=op.kind, evidence=op.evidence, ghosts=op.ghosts)


#: Frame members that split one opening into panes: a strip of returns on the wall's
#: face or in its reveal (``-FRAME_FRONT_M`` .. ``FRAME_BACK_M`` from the face: a
#: mullion's face stands up to 0.2 m before the glass on a curtain wall and a recessed
#: window's sits in the reveal, up to 0.3 m behind the facade), that are not dim
#: (glass returns dimly even head-on), running over most of the opening's height
#: (``FRAME_RUN_SHARE``), with panes on both sides whose own strips have such returns
#: over less than ``PANE_RUN_SHARE`` of it and that are at least ``MIN_PANE_M`` wide
#: (a quarter of the narrowest pane the simulated layouts have, 1.0 m).
FRAME_FRONT_M = 0.2
FRAME_BACK_M = 0.35
FRAME_RUN_SHARE = 0.6
PANE_RUN_SHARE = 0.3
MIN_PANE_M = 0.25
#: ... and a member is no wider than this, or two strips where those are wider (a
#: mullion may straddle two).
MAX_FRAME_M = 0.3
#: ... and the member's run is this many times its panes' (returns scattered over a
#: pane, which it gives near normal incidence, fill strips at random, none much more
#: than its neighbours).
FRAME_CONTRAST = 3.0


def split_at_frames(op: Opening, wall: Wall, proj: Projection, rel: NDArray[np.float64],
                    bright: NDArray[np.bool_], /, *, footprint_m: tuple[float, float],
                    ) -> list[Opening]:
    """The opening split into panes at the mullions (along ``u``) and transoms (along
    ``z``) that run across it; ``[op]`` where there are none.

    ``rel`` (K, 3) are the points, relative to the scanner, of the opening's pixels and
    a little beyond; ``bright`` (K,) whether each is no dim return (all True without
    intensity). Each point's ray is cut with the wall's plane. In strips a pixel's
    ``footprint_m`` wide (at least 3 cm, a slim mullion), the share of the opening's
    height (width) in which a strip holds a bright return near the face (see the
    constants) tells a frame member (most of it) from a pane (little of it). A pane
    that returns brightly all over (none does) would hide its mullions; a mullion
    narrower than the gap between two samples may leave no return at all and stays
    unsplit.
    """
    ok, u, z, depth = _cut_with_wall(wall, rel)
    frame = bright[ok] & (depth >= -FRAME_FRONT_M) & (depth <= FRAME_BACK_M)
    boxes = [op.box]
    for axis in (0, 1):
        out = []
        for box in boxes:
            out.extend(_split_box(box, u, z, frame, axis, footprint_m))
        boxes = out
    if len(boxes) == 1:
        return [op]
    return _parts_in_boxes(op, boxes, wall, proj)


def _parts_in_boxes(op: Opening, boxes: list[tuple[float, float, float, float]],
                    wall: Wall, proj: Projection) -> list[Opening]:
    """``op`` as one opening per box, each with the pixels whose centres fall in it
    (``[op]`` if none does)."""
    rows, cols = np.divmod(op.pixels, proj.width)
    d = proj.direction_of(cols + 0.5, rows + 0.5)
    hit = d * (wall.c / (d @ wall.normal))[:, None]
    pu, pz = hit @ wall.u_axis, hit[:, 2]
    parts = []
    for box in boxes:
        inside = (pu >= box[0]) & (pu <= box[1]) & (pz >= box[2]) & (pz <= box[3])
        if not inside.any():
            continue
        px = op.pixels[inside]
        r, c = rows[inside], cols[inside]
        parts.append(Opening(wall=op.wall, rect=_rect_on_wall(wall, box), box=box, pixels=px,
                             bbox_px=wrapped_bbox(r, c, proj.width),
                             fill=op.fill, score=op.score, kind=op.kind,
                             evidence=dict(op.evidence)))
    return parts or [op]


def _split_box(box: tuple[float, float, float, float], u: NDArray[np.float64],
               z: NDArray[np.float64], frame: NDArray[np.bool_], axis: int,
               footprint_m: tuple[float, float]) -> list[tuple[float, float, float, float]]:
    """``box`` cut at the frame members that run across it along ``axis`` (0: mullions,
    cut in ``u``; 1: transoms, cut in ``z``)."""
    along, other = (u, z) if axis == 0 else (z, u)
    lo, hi = (box[0], box[1]) if axis == 0 else (box[2], box[3])
    o_lo, o_hi = (box[2], box[3]) if axis == 0 else (box[0], box[1])
    if hi - lo < 2 * MIN_PANE_M or o_hi - o_lo <= 0:
        return [box]
    step = max(footprint_m[axis], 0.03)
    o_step = max(footprint_m[1 - axis], 0.03)
    n_s = int(np.ceil((hi - lo) / step))
    n_o = max(int(np.ceil((o_hi - o_lo) / o_step)), 1)
    pad = 0.1 * (o_hi - o_lo)
    sel = frame & (along >= lo) & (along < hi) & (other >= o_lo + pad) & (other <= o_hi - pad)
    if not sel.any():
        return [box]
    s_idx = np.minimum(((along[sel] - lo) / step).astype(np.int64), n_s - 1)
    o_idx = np.clip(((other[sel] - o_lo) / o_step).astype(np.int64), 0, n_o - 1)
    occupied = np.zeros((n_s, n_o), dtype=bool)
    occupied[s_idx, o_idx] = True
    usable = max(round(n_o * 0.8), 1)  # the middle 80 % that ``pad`` leaves
    share = occupied.sum(axis=1) / usable
    # A strip or it and its neighbour together: a mullion may straddle two strips.
    both = occupied | np.vstack([occupied[1:], np.zeros((1, n_o), dtype=bool)])
    pair = np.maximum(share, both.sum(axis=1) / usable)
    member = pair >= FRAME_RUN_SHARE
    cuts: list[tuple[float, float]] = []
    k = 0
    while k < n_s:
        if not member[k]:
            k += 1
            continue
        j = k
        while j + 1 < n_s and member[j + 1]:
            j += 1
        a, b, k0 = lo + k * step, lo + (j + 1) * step, k
        k = j + 1
        # The member's width is that of the strips holding its returns themselves: a
        # strip is a member where it or it and its right-hand neighbour together hold
        # them, so the strip left of a mullion straddling two strips is one too. With
        # the rings of a lidar on combs of their own (per-channel azimuth offsets), a
        # 5 cm mullion's returns spread over two strips of 0.116 m, and the run of
        # three, 0.35 m, read as too wide for a mullion (two panes merged).
        t0, t1 = k0, j
        while t0 < t1 and share[t0] < PANE_RUN_SHARE:
            t0 += 1
        while t1 > t0 and share[t1] < PANE_RUN_SHARE:
            t1 -= 1
        if (t1 - t0 + 1) * step > max(MAX_FRAME_M, 2 * step) + 1e-9 \
                or a - lo < MIN_PANE_M or hi - b < MIN_PANE_M:
            continue  # too wide for a mullion (a wall between two openings), or at an edge
        n_side = max(round(MIN_PANE_M / step), 1)
        left, right = share[max(k0 - n_side, 0):k0], share[j + 1:j + 1 + n_side]
        after = cuts[-1][1] if cuts else lo  # each pane between cuts is a pane's width
        run = float(np.max(pair[k0:j + 1]))
        sides = (max(float(np.median(left)), float(np.median(right)))
                 if len(left) and len(right) else 1.0)
        if sides < PANE_RUN_SHARE and run >= FRAME_CONTRAST * sides \
                and a - after >= MIN_PANE_M:
            cuts.append((a, b))
    if not cuts:
        return [box]
    edges = [lo] + [x for cut in cuts for x in cut] + [hi]
    out = []
    for a, b in zip(edges[0::2], edges[1::2], strict=True):
        out.append((a, b, box[2], box[3]) if axis == 0 else (box[0], box[1], a, b))
    return out
