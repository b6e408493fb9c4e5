"""The ``physics`` method's stages in order, from the points to classified openings.

Inputs: the points (N, 3) in the scan's frame, the scanner (3,), the projection (bins
per point (N,), per-bin counts and statistics (H, W)) and optional intensity (N,) in
0..1. Outputs: the openings (each with a wall rectangle, kind, score, evidence and ghost
point indices), the walls, and a diagnostic image (H, W, 3) uint8 BGR of the on,
occluded and through pixels with the openings' boxes coloured by kind.

Stages: :mod:`~glasscore.physics.walls` (from a seeded subsample) ->
:mod:`~glasscore.physics.rays` (classes per pixel and per point; planes found to be no
walls are dropped and the classes redone) -> :mod:`~glasscore.physics.openings` ->
:func:`~glasscore.physics.rays.first_surface` -> :mod:`~glasscore.physics.evidence` ->
:mod:`~glasscore.physics.kinds`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import cv2
import numpy as np
from numpy.typing import NDArray

from glasscore.frustum import grow_box, pixel_set_indices, region_indices
from glasscore.params import OpeningsParams
from glasscore.physics.evidence import features, measure
from glasscore.physics.kinds import decide_kind, ghost_points, opening_score
from glasscore.physics.openings import (
    Opening,
    large_enough,
    pixel_extent,
    pixel_size,
    refine_box,
    split_at_frames,
    wall_openings,
)
from glasscore.physics.rays import (
    BEHIND,
    DIM_RETURN_RATIO,
    Classes,
    classify,
    covered_pixels,
    first_return_count,
    first_surface,
    typical_intensity,
)
from glasscore.physics.walls import Wall, find_walls, sample_surfaces
from glasscore.projection import CHUNK, Projection
from glasscore.result import Candidate

log = logging.getLogger(__name__)


def return_solid_angle(proj: Projection, flat_pixels: NDArray[np.integer], /, *,
                       counts: NDArray[np.integer] | None = None) -> NDArray[np.float64]:
    """The solid angle (sr) each return at ``flat_pixels`` stands for, measured on the
    scan itself: its bin's solid angle (azimuth step x elevation step x cos elevation)
    shared among the returns the bin holds. So a return's footprint ``r^2 x that``
    follows the scan's own sampling: four rays per bin of a terrestrial scan, one ray
    per bin row of a ring lidar (whose rows span the gap between its rings), or the few
    points a thinned cloud keeps, without assuming any of them.

    ``counts`` (one per pixel given) are the returns to share among instead of all the
    bin's: its first returns, for a first return
    (:class:`~glasscore.physics.walls.SampleSurfaces`). At glass, a bin of a
    dual-return lidar holds the pane's returns and as many again behind it (the
    measured glass wall: a reflection on a third to a half of the rays, a return from
    behind on a sixth to a quarter); shared among all of them the pane's area came out
    1.5-2 times too small."""
    pix = np.asarray(flat_pixels, dtype=np.int64)
    row = pix // proj.width
    el = np.radians(proj.row_elevations_deg()[row])
    omega = (np.radians(proj.deg_per_px) * np.radians(proj.deg_per_row)
             * np.maximum(np.cos(el), 1e-3))
    n = proj.count.ravel()[pix] if counts is None else np.asarray(counts)
    return np.asarray(omega / np.maximum(n, 1), dtype=np.float64)


def scan_walls(points: NDArray[np.float64], scanner: NDArray[np.float64], proj: Projection,
               rows: NDArray[np.integer], /, *, params: OpeningsParams,
               return_number: NDArray[np.integer] | None = None) -> list[Wall]:
    """The walls stage on the sample ``rows`` of the points (each in a bin): their
    normals (:func:`~glasscore.physics.walls.sample_surfaces`, from the bins' first
    returns where ``return_number`` tells them), their areas (:func:`return_solid_angle`,
    a first return sharing its bin with the bin's first returns only) and the search
    (:func:`~glasscore.physics.walls.find_walls`)."""
    rel = points[rows] - scanner
    pix = proj.pixel[rows]
    first = None if return_number is None else np.asarray(return_number) <= 1
    surf = sample_surfaces(points, scanner, proj, pix, first=first)
    # a later return shares its bin with all the bin's returns
    counts = (surf.first_count if first is None
              else np.where(first[rows], surf.first_count, proj.count.ravel()[pix]))
    return find_walls(rel, surf.normals, params=params,
                      solid_angle=return_solid_angle(proj, pix, counts=counts),
                      n_total=int(proj.count.sum()), proj=proj)


def detect_openings(points: NDArray[np.float64], scanner: NDArray[np.float64],
                    proj: Projection, /, *, params: OpeningsParams,
                    intensity: NDArray[np.floating] | None = None,
                    report: Callable[[float], None] | None = None,
                    typical: float | None = None,
                    return_number: NDArray[np.integer] | None = None,
                    ) -> tuple[list[Opening], list[Wall], NDArray[np.uint8], NDArray[np.uint8]]:
    """Find openings on walls and classify them; see the module docstring.

    ``typical`` is the scan's typical surface intensity
    (:func:`~glasscore.physics.rays.typical_intensity`), computed here when not given.

    Returns the openings, the walls, a diagnostic image (BGR uint8, same grid as
    ``proj``: on, occluded and through pixels, the openings' boxes coloured by kind) and
    the wall class of every bin (:data:`CLASS_CODES`).
    The projection's statistics images are
    released once used (:meth:`Projection.release_statistics`; its counts and bins stay),
    so they do not add to the memory peak of the reflection tests.
    """
    rng = np.random.default_rng(params.seed)
    n = len(points)
    rows = (np.sort(rng.choice(n, size=params.sample_points, replace=False))
            if n > params.sample_points else np.arange(n))
    rows = rows[proj.pixel[rows] >= 0]
    walls = scan_walls(points, scanner, proj, rows, params=params,
                       return_number=return_number)
    if report:
        report(0.3)
    h, w = proj.height, proj.width
    npx = h * w
    covered = covered_pixels(proj)
    if typical is None and intensity is not None:
        typical = typical_intensity(intensity)
    dim_below = (DIM_RETURN_RATIO * typical
                 if typical is not None and params.dim_returns else None)

    # The rays of each bin, where several returns of one ray are told apart.
    first_returns = (None if return_number is None
                     else first_return_count(proj.pixel, return_number, npx))
    # Classify, collect openings; drop planes that turn out to be no walls and redo.
    cl: Classes | None = None
    kept: list[int] | None = None
    for _ in range(4):
        previous, cl = cl, None  # let the old classes go as soon as the new ones exist
        cl = classify(points, scanner, proj, walls, covered, params=params, previous=previous,
                      kept=kept, intensity=intensity, dim_below=dim_below,
                      first_returns=first_returns)
        del previous
        cls_img = cl.image()
        openings: list[Opening] = []
        not_walls = []
        for k, wall in enumerate(walls):
            ops, not_wall = wall_openings(k, wall, proj, cl, cls_img, params=params)
            openings.extend(ops)
            if not_wall:
                not_walls.append(k)
        if not not_walls:
            break
        log.info("dropping %d planes that are not walls", len(not_walls))
        kept = [k for k in range(len(walls)) if k not in not_walls]
        walls = [walls[k] for k in kept]
    assert cl is not None
    del first_returns
    if params.refine_edges or params.split_frames:
        glass_below = (None if intensity is None or typical is None
                       else DIM_RETURN_RATIO * typical)
        openings = _refined(openings, walls, points, scanner, proj, refine=params.refine_edges,
                            split=params.split_frames, min_size_m=params.min_size_m,
                            intensity=intensity,
                            dim_below=glass_below)
    if report:
        report(0.6)

    # First-surface range and intensity per pixel (points not behind a wall), for the
    # reflection test: the projection's per-bin sums less those of the behind-points.
    first_range, first_intensity = first_surface(points, scanner, proj, cl,
                                                  intensity=intensity, release=True)
    # Floor and ceiling heights from every 16th point are as good as from all of them,
    # leaving out what lies behind a wall: a survey scanner sees the ground outside an
    # upper floor's windows, and with it the apartment's floor came out 1.1 m too low,
    # so that its passages, reaching the floor, stood a passage's height above it.
    step = points[::16]
    keep = (proj.pixel[::16] >= 0) & (cl.point_cls[::16] != BEHIND)
    if np.count_nonzero(keep) < 100:
        keep = proj.pixel[::16] >= 0
    z_rel = step[keep, 2] - scanner[2]
    z_floor, z_ceil = np.percentile(z_rel, [0.5, 99.5])

    groups = pixel_set_indices(proj.pixel, [op.pixels for op in openings], n_pixels=npx,
                               chunk=CHUNK)
    for op, members in zip(openings, groups, strict=True):
        ev = measure(op, points, scanner, members, cl.point_cls, proj, walls, first_range,
                     first_intensity, (float(z_floor), float(z_ceil)), params=params,
                     intensity=intensity, cls_img=cls_img, typical=typical,
                     return_number=return_number)
        decision = decide_kind(ev, params=params)
        op.kind, op.kind_confidence, op.kind_basis = (decision.kind, decision.confidence,
                                                      decision.basis)
        op.ghosts = ghost_points(op.kind, ev)
        op.score = opening_score(op.fill, ev)
        op.evidence = features(op, ev)
    if report:
        report(1.0)
    # the wall classes, coded (CLASS_CODES), for images/classes.png and the figure
    classes = np.zeros(h * w, dtype=np.uint8)
    classes[cl.on_px] = CLASS_CODES["on the wall"]
    classes[cl.through] = CLASS_CODES["behind the wall (rays went through)"]
    classes[cl.through & (cl.n_all == 0)] = CLASS_CODES["no return"]
    classes[cl.front] = CLASS_CODES["in front of the wall"]
    vis = np.zeros((h, w, 3), dtype=np.uint8)
    vis[cl.on_px.reshape(h, w)] = (90, 90, 90)
    vis[cl.front.reshape(h, w)] = (120, 40, 40)
    vis[cl.through.reshape(h, w)] = (0, 160, 255)
    colours = {"glass": (0, 200, 0), "mirror": (255, 0, 255), "opening": (0, 220, 255)}
    for op in openings:
        c0, r0, c1, r1 = op.bbox_px
        colour = colours.get(op.kind, (255, 255, 255))
        cv2.rectangle(vis, (c0, r0), (min(c1, w - 1), r1), colour, 1)
        if c1 >= w:  # across the azimuth seam: the rest from column 0
            cv2.rectangle(vis, (0, r0), (c1 - w, r1), colour, 1)
    return openings, walls, vis, classes.reshape(h, w)


#: Codes of ``images/classes.png`` (the wall class of each bin; 0: no wall there).
CLASS_CODES = {"on the wall": 1, "behind the wall (rays went through)": 2, "no return": 3,
               "in front of the wall": 4}


def _refined(openings: list[Opening], walls: list[Wall], points: NDArray[np.float64],
             scanner: NDArray[np.float64], proj: Projection, *, refine: bool, split: bool,
             min_size_m: float,
             intensity: NDArray[np.floating] | None, dim_below: float | None,
             ) -> list[Opening]:
    """Each opening with its edges refined from the points around it
    (:func:`~glasscore.physics.openings.refine_box`; dropped if it is then still under
    ``min_size_m`` across), then split into panes at the frame
    members that run across it (:func:`~glasscore.physics.openings.split_at_frames`)."""
    if not openings:
        return openings
    boxes = [grow_box(op.bbox_px, 2, proj.height, proj.width) for op in openings]
    around = region_indices(proj.pixel, boxes, height=proj.height, width=proj.width)
    out: list[Opening] = []
    for op, idx in zip(openings, around, strict=True):
        footprint = (pixel_size(op, 0), pixel_size(op, 1))
        rel = points[idx] - scanner
        if refine:
            op = refine_box(op, walls[op.wall], rel, footprint_m=footprint,
                            extent=pixel_extent(proj, walls[op.wall], op.pixels))
            if not large_enough(op, min_size_m):
                continue  # kept for its edges to be found, and they were not
        if not split:
            out.append(op)
            continue
        if intensity is not None and dim_below is not None:
            # Dim for its incidence, as in the ray classes: a glass return.
            cos_inc = np.abs(rel[:, :2] @ walls[op.wall].normal[:2]) / np.maximum(
                np.linalg.norm(rel, axis=1), 1e-9)
            bright = np.asarray(intensity[idx]) >= dim_below * cos_inc
        else:
            bright = np.ones(len(idx), dtype=bool)
        out.extend(split_at_frames(op, walls[op.wall], proj, rel, bright,
                                   footprint_m=footprint))
    return out


def to_candidate(op: Opening, cid: int, /, *, width: int) -> Candidate:
    """The opening's pixel box as a candidate for ``windows.json``. A box across the
    azimuth seam (internally ``col1 >= width``) is written with ``col1`` back in the
    image, so ``col0 > col1`` says it runs on from the last column to column ``col1``."""
    c0, r0, c1, r1 = op.bbox_px
    if c1 >= width:
        c1 -= width
    return Candidate(id=cid, accepted=True, polygon_px=[[c0, r0], [c1, r0], [c1, r1], [c0, r1]],
                     bbox_px=(c0, r0, c1, r1), corner_angles_deg=[90.0, 90.0, 90.0, 90.0],
                     reason="")
