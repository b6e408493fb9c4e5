"""The detector end to end: the shared projection, then one method's stages, then labels.

- thesis method (:mod:`glasscore.thesis`): projection -> candidates -> regions ->
  clusters -> windows;
- physics method (:mod:`glasscore.physics`): projection -> candidates (the 2D images,
  for diagnostics only) -> openings (walls, ray classes, openings, evidence, kinds) ->
  windows;
- facade method (:mod:`glasscore.facade`), for clouds without a scanner position: one
  stage, ``facade`` (walls, their grids, framed recesses and gaps, kinds).

The stage names are the keys of ``timings_s`` in ``windows.json``. :func:`detect` is a
pure function over arrays; reading and writing files is elsewhere (:mod:`glasscore.io`,
:mod:`glasscore.outputs`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.checks import as_points, as_position, check_scanner_near, finite_bounds
from glasscore.errors import EmptyCloudError, ScannerPositionError
from glasscore.frustum import grow_box, region_indices
from glasscore.geometry import (
    in_rectangle_slab,
    pane_layer,
    rectangle_from_points,
    rectangle_from_polygon,
)
from glasscore.images import clahe, edges, to_uint8
from glasscore.params import Method, Params, get_preset
from glasscore.physics import auto_deg_per_px, auto_grid, detect_openings, to_candidate
from glasscore.physics.rays import DIM_RETURN_RATIO, typical_intensity
from glasscore.projection import Projection, project
from glasscore.result import DetectionResult, Window
from glasscore.thesis import best_cluster, find_candidates

log = logging.getLogger(__name__)

ProgressCallback = Callable[[str, float], None]


class _Progress:
    """Reports (stage, fraction) to a callback and times the stages."""

    def __init__(self, callback: ProgressCallback | None) -> None:
        self.callback = callback
        self.timings: dict[str, float] = {}

    def report(self, stage: str, fraction: float) -> None:
        if self.callback is not None:
            self.callback(stage, float(min(max(fraction, 0.0), 1.0)))

    @contextmanager
    def stage(self, name: str) -> Iterator[Callable[[float], None]]:
        self.report(name, 0.0)
        t0 = time.perf_counter()
        yield lambda f: self.report(name, f)
        self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0
        self.report(name, 1.0)


def project_for(points: NDArray[np.float64], scanner: NDArray[np.float64], params: Params, /,
                *, progress: Callable[[float], None] | None = None,
                intensity: NDArray[np.floating] | None = None) -> Projection:
    """The projection stage with the grid the settings ask for: fixed ``deg_per_px``, or
    estimated from the scan's own angular sampling with ``auto_resolution``.

    The thesis method computes the variance in two passes, as the thesis does; the
    openings method needs it only for its diagnostic images and takes it from one pass,
    with the per-bin mean intensity (its reflection test compares ghosts with it)."""
    deg = params.projection.deg_per_px
    deg_el: float | None = None
    az0 = el0 = 0.0
    if params.projection.auto_resolution:
        if (params.pipeline.method is Method.OPENINGS
                and params.projection.separate_row_step):
            deg, deg_el, az0, el0 = auto_grid(
                points, scanner, points_per_px=params.projection.auto_points_per_px)
            if az0 or el0:
                log.info("the scan's rays lie on a raster: bins start %.4f deg after "
                         "azimuth -180 and %.4f deg below elevation 90", az0, el0)
        else:
            deg = auto_deg_per_px(points, scanner,
                                  points_per_px=params.projection.auto_points_per_px)
        if deg_el is None or deg_el == deg:
            log.info("scan sampling gives a grid of %.3f deg/px", deg)
            deg_el = None
        else:
            log.info("scan sampling gives a grid of %.3f deg along azimuth, %.3f deg "
                     "along elevation", deg, deg_el)
    if params.pipeline.method is Method.OPENINGS:
        return project(points, scanner, deg_per_px=deg, progress=progress,
                       intensity=intensity, two_pass=False, deg_el=deg_el,
                       az0_deg=az0, el0_deg=el0)
    return project(points, scanner, deg_per_px=deg, progress=progress)


def detect(points: Any, /, *, scanner: Any, params: Params | None = None,
           intensity: NDArray[np.floating] | None = None,
           progress: ProgressCallback | None = None,
           return_number: NDArray[np.integer] | None = None) -> DetectionResult:
    """Find the glass windows of a scan.

    Parameters
    ----------
    points : array_like of shape (N, 3), metres
        The cloud in any frame (national-grid coordinates are fine: all work is done
        relative to ``scanner`` in float64). Non-finite rows are ignored and labelled 0.
    scanner : array_like of shape (3,), or None
        The reference (scanner) position in the same frame. None only for a preset of the
        scanner-free method (``facade``), which needs none.
    params : Params, optional
        Settings; the default preset when omitted.
    intensity : ndarray of shape (N,), optional
        Per-point intensity in 0..1. The thesis method does not use it.
    progress : callable(stage, fraction), optional
        Called as work proceeds; it may raise :class:`glasscore.errors.Cancelled`.
    return_number : ndarray of shape (N,), optional
        Which echo of its pulse each point is (1 = first; LAS ``return_number``), for a
        sensor that records several. The physics method counts later echoes behind a
        wall's plane as evidence of glass (the first echo came from the pane).

    Returns
    -------
    DetectionResult

    Raises
    ------
    EmptyCloudError, ScannerPositionError
        For an empty or all-NaN cloud, or an implausible scanner position.
    """
    pts = as_points(points)
    bounds = _check_extent(pts)
    p = params if params is not None else get_preset()
    if p.pipeline.method is Method.FACADE:
        return _detect_facade(pts, p, intensity, _Progress(progress))
    if scanner is None:
        raise ScannerPositionError(
            f"the {p.pipeline.method.value} method needs a scanner position; without one "
            "use the facade preset (preset 'facade')")
    s = as_position(scanner)
    check_scanner_near(pts, s, bounds=bounds)
    for name, arr in (("intensity", intensity), ("return_number", return_number)):
        if arr is not None and np.asarray(arr).shape != (pts.shape[0],):
            raise ValueError(f"{name} must have shape ({pts.shape[0]},), "
                             f"got {np.asarray(arr).shape}")
    prog = _Progress(progress)
    n = pts.shape[0]

    with prog.stage("projection") as rep:
        proj = project_for(pts, s, p, progress=rep, intensity=intensity)
    if p.pipeline.method is Method.OPENINGS:
        return _detect_openings(pts, s, proj, p, prog, intensity, return_number)

    with prog.stage("candidates"):
        candidates, imgs = find_candidates(
            proj.variance, image=p.image, clahe_p=p.clahe, canny=p.canny,
            closing=p.closing, contours=p.contours)
    accepted = [c for c in candidates if c.accepted]
    log.info("%d contours, %d accepted as window candidates", len(candidates), len(accepted))

    candidate_id = np.zeros(n, dtype=np.int32)
    with prog.stage("regions"):
        boxes = [grow_box(c.bbox_px, p.region.margin_px, proj.height, proj.width)
                 for c in accepted]
        regions = region_indices(proj.pixel, boxes, height=proj.height, width=proj.width)
        for c, idx in zip(accepted, regions, strict=True):
            candidate_id[idx] = c.id

    windows: list[Window] = []
    window_members: list[NDArray[np.int64]] = []
    with prog.stage("clusters") as rep:
        for k, (cand, idx) in enumerate(zip(accepted, regions, strict=True)):
            rep(k / max(len(accepted), 1))
            found = best_cluster(pts, s, idx, params=p)
            if found is None:
                continue
            members, win_score, feats, centroid, normal = found
            with prog.stage("windows"):
                rect = rectangle_from_polygon(np.asarray(cand.polygon_px), proj.deg_per_px,
                                              plane_point=centroid, plane_normal=normal)
                rel = pts[members] - s
                if rect is None:
                    rect = rectangle_from_points(rel, plane_point=centroid, plane_normal=normal)
                keep = members[in_rectangle_slab(rel, rect, grow_m=p.label.grow_m,
                                                 slab_m=p.label.slab_m)]
            windows.append(Window(
                id=len(windows) + 1, candidate_id=cand.id, score=win_score, kind="glass",
                corners=rect.corners + s, center=rect.center + s, normal=rect.normal,
                width_m=rect.width_m, height_m=rect.height_m, n_points=len(keep),
                features=feats))
            window_members.append(keep)
    prog.timings.setdefault("windows", 0.0)

    window_id, score = _label_points(windows, window_members, n)

    images: dict[str, NDArray[Any]] = {
        "variance": proj.variance.astype(np.float32), "variance8": imgs.variance8,
        "clahe": imgs.clahe, "edges": imgs.edges, "contours": imgs.contours,
    }
    return DetectionResult(
        scanner=s, deg_per_px=proj.deg_per_px, image_shape=(proj.height, proj.width),
        candidates=candidates, windows=windows, window_id=window_id,
        candidate_id=candidate_id, score=score, images=images, timings_s=prog.timings,
        n_points=n)


#: A cloud smaller than this in every direction has no walls to find windows in.
MIN_EXTENT_M = 0.01


def _check_extent(pts: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Refuse a cloud whose finite points all lie at one spot (degenerate geometry);
    return its finite bounds (min, max).

    From the blockwise bounds: a copy of the finite rows took 1 GB at 40 M points."""
    bounds = finite_bounds(pts)
    extent = float(np.max(bounds[1] - bounds[0])) if bounds is not None else 0.0
    if extent < MIN_EXTENT_M:
        n_fin = 0 if bounds is None else int(np.count_nonzero(np.isfinite(pts).all(axis=1)))
        raise EmptyCloudError(
            f"all {n_fin} finite points lie within {extent * 1000:.1f} mm of each other: "
            "there is no geometry to find windows in (a wrong unit or a collapsed export?)")
    assert bounds is not None  # an extent of 0 otherwise
    return bounds


def _detect_facade(pts: NDArray[np.float64], p: Params,
                   intensity: NDArray[np.floating] | None, prog: _Progress) -> DetectionResult:
    """The scanner-free method: see :mod:`glasscore.facade`."""
    from glasscore.facade import detect_without_scanner

    if intensity is not None and np.asarray(intensity).shape != (pts.shape[0],):
        raise ValueError(f"intensity must have shape ({pts.shape[0]},), "
                         f"got {np.asarray(intensity).shape}")
    with prog.stage("facade") as rep:
        result = detect_without_scanner(pts, params=p.facade, intensity=intensity,
                                        report=rep)
    result.timings_s = prog.timings
    return result


def _label_points(windows: list[Window], members: list[NDArray[np.int64]], n: int, /,
                  ) -> tuple[NDArray[np.int32], NDArray[np.float32]]:
    """Per-point window id and score. Lower scores are written first, so that where
    windows overlap the best one keeps the points."""
    window_id = np.zeros(n, dtype=np.int32)
    score = np.zeros(n, dtype=np.float32)
    for w, idx in sorted(zip(windows, members, strict=True), key=lambda t: t[0].score):
        window_id[idx] = w.id
        score[idx] = np.float32(w.score)
    return window_id, score


def _detect_openings(pts: NDArray[np.float64], s: NDArray[np.float64], proj: Any, p: Params,
                     prog: _Progress, intensity: NDArray[np.floating] | None,
                     return_number: NDArray[np.integer] | None = None) -> DetectionResult:
    """The ``physics`` method's stages: see :mod:`glasscore.physics`."""
    n = pts.shape[0]
    with prog.stage("candidates"):
        # The thesis's 2D stages for the diagnostic images only (no contour search: the
        # openings method finds its candidates itself).
        variance8 = to_uint8(proj.variance, params=p.image)
        clahe8 = clahe(variance8, params=p.clahe)
        edges8 = edges(clahe8, canny=p.canny, closing=p.closing)
    variance32 = proj.variance.astype(np.float32)
    # The openings method needs counts, bins and the means (for first-surface ranges).
    proj.release_statistics("variance")
    with prog.stage("openings") as rep:
        typical = typical_intensity(intensity) if intensity is not None else None
        openings, walls, openings_img, classes = detect_openings(
            pts, s, proj, params=p.openings, intensity=intensity, report=rep,
            typical=typical, return_number=return_number)
    candidates = [to_candidate(op, i, width=proj.width) for i, op in enumerate(openings, start=1)]
    candidate_id = np.zeros(n, dtype=np.int32)
    windows: list[Window] = []
    with prog.stage("windows"):
        boxes = [grow_box(op.bbox_px, p.region.margin_px, proj.height, proj.width)
                 for op in openings]
        regions = region_indices(proj.pixel, boxes, height=proj.height, width=proj.width)
        labelled = []
        for cand, op, idx in zip(candidates, openings, regions, strict=True):
            keep = idx[in_rectangle_slab(pts[idx] - s, op.rect, grow_m=p.label.grow_m,
                                         slab_m=p.label.slab_m)]
            if op.kind == "glass":
                # Glass is the pane's own layer of returns, not all the slab holds.
                keep = keep[pane_layer(pts[keep] - s, op.rect, tol=p.openings.plane_tol_m,
                                       slab_m=p.label.slab_m)]
            if (op.kind == "glass" and typical is not None and intensity is not None
                    and p.openings.dim_returns):
                # Glass returns dim: what comes back bright for its incidence there is
                # the frame, a mullion or the wall around it, not glass.
                rel = pts[keep] - s
                cos_inc = np.abs(rel @ op.rect.normal) / np.maximum(
                    np.linalg.norm(rel, axis=1), 1e-9)
                keep = keep[np.asarray(intensity)[keep] < DIM_RETURN_RATIO * typical * cos_inc]
            candidate_id[idx] = cand.id
            w = Window(id=len(windows) + 1, candidate_id=cand.id, score=op.score, kind=op.kind,
                       corners=op.rect.corners + s, center=op.rect.center + s,
                       normal=op.rect.normal, width_m=op.rect.width_m,
                       height_m=op.rect.height_m, n_points=len(keep),
                       features={**op.evidence, "wall": float(op.wall)},
                       kind_confidence=op.kind_confidence, kind_basis=op.kind_basis)
            windows.append(w)
            labelled.append(keep)
        window_id, score = _label_points(windows, labelled, n)
    log.info("%d walls, %d openings (%s)", len(walls), len(openings),
             ", ".join(op.kind for op in openings))
    images: dict[str, NDArray[Any]] = {
        "variance": variance32, "variance8": variance8, "clahe": clahe8, "edges": edges8,
        "contours": openings_img, "classes": classes,
    }
    ghost = np.zeros(n, dtype=bool)
    for op in openings:
        ghost[op.ghosts] = True
    return DetectionResult(
        scanner=s, deg_per_px=proj.deg_per_px, image_shape=(proj.height, proj.width),
        candidates=candidates, windows=windows, window_id=window_id,
        candidate_id=candidate_id, score=score, images=images, timings_s=prog.timings,
        n_points=n, ghost=ghost, deg_el=proj.deg_el, az0_deg=proj.az0_deg,
        el0_deg=proj.el0_deg,
        tests_not_run=() if intensity is not None else ("ghost_intensity",))
