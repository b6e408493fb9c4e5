"""Matching detections to truth regions, and the metrics of a scene and of a suite.

Matching rules
--------------
Only detections with ``kind == "glass"`` are *glass claims*. A glass claim can match a
glass truth region (kind ``window``, ``door``, ``curtain_wall_pane``, ``glass``) when
all three hold:

* the normals agree within ``max_angle_deg`` (25 degrees), sign-insensitive:
  ``acos(|n_det · n_truth|)``;
* the detection's centre lies within ``max_distance_m`` (0.3 m) of the truth plane;
* the rectangle IoU in the truth plane is at least the IoU threshold (0.5; everything is
  also reported at 0.25). The IoU projects the detection's 4 corners into the truth
  plane's 2D coordinates (:func:`glasscore.evaluation.truth.plane_axes`), orders both
  quadrilaterals counter-clockwise around their centroids, clips the detection by the
  truth quadrilateral (Sutherland–Hodgman) and divides shoelace areas:
  ``area(D ∩ T) / (area(D) + area(T) - area(D ∩ T))``.

Matching is one-to-one and greedy by detection score: claims are taken in order of
decreasing score (ties: lower id first), each takes the still unmatched glass region
with the highest IoU among those that pass the three tests. A claim that matches
nothing is a false positive, listed with a reason: ``mirror`` or ``opening`` when it
passes the tests against a mirror region or a regions.json opening (a detection on a
mirror is a false positive for glass), ``duplicate`` when it passes them only against a
glass region that an earlier (higher-scored) claim already took, else ``no_match``.
Unmatched glass regions are false negatives. A claim that would be ``no_match`` but
passes the tests against an *unseen* glass region (``regions.json``'s ``unseen``: a
window of the scene with too few points to cut) counts neither way, as the "don't care"
regions of other benchmarks do: it is no truth to find, and a window found there is
not false. Such claims are listed as ``unseen`` in ``scores.json`` and left out of the
ranking of the AP.

Kind accuracy: every detection of any kind (glass, mirror, opening) that passes the
three tests at IoU 0.5 against some region (any kind, not one-to-one) is compared with
the best such region: ``window``/``door``/``curtain_wall_pane``/``glass`` expect
``glass``, ``mirror`` expects ``mirror``, ``opening`` expects ``opening``. Detections of
kind mirror/opening are never glass claims; they are reported in ``other_detections``.

Point level: the detected points are those whose ``glass_window_id`` (in
``<stem>_glass.las`` of the detection folder) is the id of a ``glass`` window; the truth
points are the union of the scene points of all glass regions (mirror points excluded,
so detected mirror points are false positives).

Conventions
-----------
* ``precision = tp / (tp + fp)``; with no claims it is 1.0 if there is no truth, else 0.0.
* ``recall = tp / (tp + fn)``; with no truth it is 1.0.
* ``f1 = 2 p r / (p + r)``, 0.0 when ``p + r == 0``.
* AP is all-points average precision over the detection score: claims sorted by
  decreasing score, precision made monotone (the envelope
  ``p_interp(i) = max_{j >= i} p(j)``), ``AP = Σ (r_i - r_{i-1}) p_interp(i)``. With no
  truth, AP is 1.0 without claims and 0.0 with any. Unmatched truth keeps AP below 1.
* Point-level precision/recall/F1 follow the same conventions over points.
* Kind accuracy is ``null`` when no detection overlaps a region.
* Micro totals sum the counts over scenes (and pool all claims for AP); macro totals are
  the means of the per-scene values, ``null`` values left out.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from glasscore.errors import GlassError
from glasscore.evaluation.truth import KIND_CLASS, PlaneRect, SceneTruth, TruthRegion, read_json
from glasscore.result import WINDOWS_FORMAT

__all__ = [
    "IOU_THRESHOLDS",
    "MAX_ANGLE_DEG",
    "MAX_DISTANCE_M",
    "PRIMARY_IOU",
    "Detection",
    "DetectionSet",
    "DetectionsError",
    "FalsePositive",
    "KindCheck",
    "Match",
    "PointScore",
    "SceneScore",
    "ThresholdScore",
    "aggregate_scores",
    "average_precision",
    "clip_polygon",
    "convex_iou",
    "iou_key",
    "load_detections",
    "match_detections",
    "normal_angle_deg",
    "polygon_area",
    "pr_curve",
    "rate",
    "rect_iou",
    "score_scene",
]

log = logging.getLogger(__name__)

IOU_THRESHOLDS = (0.5, 0.25)
PRIMARY_IOU = 0.5
MAX_ANGLE_DEG = 25.0
MAX_DISTANCE_M = 0.3


class DetectionsError(GlassError):
    """A detection folder is missing, malformed, or was made from another scan."""


def iou_key(threshold: float, /) -> str:
    """The JSON key of an IoU threshold: ``iou_key(0.5) == "iou_0.5"``."""
    return f"iou_{threshold:g}"


def rate(num: int, den: int, /, *, empty: float) -> float:
    """``num / den``, or ``empty`` when ``den`` is 0."""
    return float(num) / den if den else float(empty)


def _prf(tp: int, fp: int, fn: int) -> tuple[float, float, float]:
    n_truth = tp + fn
    precision = rate(tp, tp + fp, empty=1.0 if n_truth == 0 else 0.0)
    recall = rate(tp, n_truth, empty=1.0)
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return precision, recall, f1


class _Rates:
    """Precision, recall and F1 from ``tp``, ``fp`` and ``fn`` (conventions of
    :func:`_prf`), shared by the detection- and point-level scores, which provide
    ``tp``, ``fp`` and ``fn`` as fields or properties."""

    def _rates(self) -> tuple[float, float, float]:
        return _prf(self.tp, self.fp, self.fn)  # type: ignore[attr-defined]

    @property
    def precision(self) -> float:
        return self._rates()[0]

    @property
    def recall(self) -> float:
        return self._rates()[1]

    @property
    def f1(self) -> float:
        return self._rates()[2]


def _r(x: float | None) -> float | None:
    return None if x is None else round(float(x), 6)


# --------------------------------------------------------------------------- geometry


def polygon_area(poly: ArrayLike, /) -> float:
    """Area of a simple polygon by the shoelace formula.

    Parameters
    ----------
    poly : array_like of shape (K, 2)

    Returns
    -------
    float
        Unsigned area (0 for fewer than 3 vertices).

    Examples
    --------
    >>> polygon_area([[0, 0], [2, 0], [2, 1], [0, 1]])
    2.0
    """
    p = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
    if len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _order_ccw(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    c = poly.mean(axis=0)
    ang = np.arctan2(poly[:, 1] - c[1], poly[:, 0] - c[0])
    return poly[np.argsort(ang, kind="stable")]


def clip_polygon(subject: ArrayLike, clip: ArrayLike, /) -> NDArray[np.float64]:
    """Sutherland–Hodgman: the part of ``subject`` inside the convex polygon ``clip``.

    Parameters
    ----------
    subject : array_like of shape (K, 2)
    clip : array_like of shape (M, 2)
        Convex, counter-clockwise.

    Returns
    -------
    ndarray of shape (L, 2)
        The clipped polygon (L may be 0).
    """
    out = [tuple(p) for p in np.asarray(subject, dtype=np.float64).reshape(-1, 2)]
    cp = np.asarray(clip, dtype=np.float64).reshape(-1, 2)
    for i in range(len(cp)):
        if not out:
            break
        a, b = cp[i], cp[(i + 1) % len(cp)]
        ex, ey = b[0] - a[0], b[1] - a[1]

        def side(p: tuple[float, float], a: NDArray[np.float64] = a,
                 ex: float = ex, ey: float = ey) -> float:
            return ex * (p[1] - a[1]) - ey * (p[0] - a[0])

        inp, out = out, []
        prev = inp[-1]
        s_prev = side(prev)
        for cur in inp:
            s_cur = side(cur)
            if s_cur >= 0:
                if s_prev < 0:
                    t = s_prev / (s_prev - s_cur)
                    out.append((prev[0] + t * (cur[0] - prev[0]), prev[1] + t * (cur[1] - prev[1])))
                out.append(cur)
            elif s_prev >= 0:
                t = s_prev / (s_prev - s_cur)
                out.append((prev[0] + t * (cur[0] - prev[0]), prev[1] + t * (cur[1] - prev[1])))
            prev, s_prev = cur, s_cur
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def convex_iou(a: ArrayLike, b: ArrayLike, /) -> float:
    """Intersection over union of two convex polygons (any vertex order).

    Examples
    --------
    >>> round(convex_iou([[0, 0], [2, 0], [2, 1], [0, 1]], [[1, 0], [3, 0], [3, 1], [1, 1]]), 6)
    0.333333
    """
    pa = _order_ccw(np.asarray(a, dtype=np.float64).reshape(-1, 2))
    pb = _order_ccw(np.asarray(b, dtype=np.float64).reshape(-1, 2))
    area_a, area_b = polygon_area(pa), polygon_area(pb)
    if area_a <= 0 or area_b <= 0:
        return 0.0
    inter = polygon_area(clip_polygon(pa, pb))
    union = area_a + area_b - inter
    return float(inter / union) if union > 0 else 0.0


def rect_iou(det_corners: ArrayLike, truth: PlaneRect, /) -> float:
    """IoU of a detection's quadrilateral and a truth rectangle, in the truth's plane.

    Parameters
    ----------
    det_corners : array_like of shape (4, 3), metres
    truth : PlaneRect

    Returns
    -------
    float in [0, 1]
    """
    return convex_iou(truth.to_plane(det_corners), truth.to_plane(truth.corners))


def normal_angle_deg(a: ArrayLike, b: ArrayLike, /) -> float:
    """Angle between two normals, sign-insensitive, degrees in [0, 90]."""
    ua = np.asarray(a, dtype=np.float64).reshape(3)
    ub = np.asarray(b, dtype=np.float64).reshape(3)
    c = abs(float(np.dot(ua, ub))) / float(np.linalg.norm(ua) * np.linalg.norm(ub))
    return float(np.degrees(np.arccos(np.clip(c, 0.0, 1.0))))


# --------------------------------------------------------------------------- detections


@dataclass(frozen=True)
class Detection:
    """One window of ``windows.json``."""

    id: int
    kind: str
    score: float
    corners: NDArray[np.float64]
    center: NDArray[np.float64]
    normal: NDArray[np.float64]
    candidate_id: int = 0

    @classmethod
    def from_json(cls, w: dict[str, Any], /) -> Detection:
        """Build from a ``windows.json`` window entry."""
        corners = np.asarray(w["corners"], dtype=np.float64).reshape(4, 3)
        center = np.asarray(w.get("center", corners.mean(axis=0)), dtype=np.float64).reshape(3)
        if w.get("normal") is not None:
            normal = np.asarray(w["normal"], dtype=np.float64).reshape(3)
        else:
            normal = np.cross(corners[2] - corners[0], corners[3] - corners[1])
        normal = normal / np.linalg.norm(normal)
        return cls(id=int(w["id"]), kind=str(w.get("kind", "glass")), score=float(w["score"]),
                   corners=corners, center=center, normal=normal,
                   candidate_id=int(w.get("candidate_id", 0)))


@dataclass(frozen=True)
class DetectionSet:
    """What a detection folder holds that scoring needs.

    Attributes
    ----------
    detections : list of Detection
    point_window_id : ndarray of shape (N,), int32, or None
        ``glass_window_id`` per scene point from ``<stem>_glass.las``; None if absent.
    scanner : ndarray of shape (3,) or None
    deg_per_px : float or None
    deg_per_px_el : float or None
        The image's elevation step where it differs from ``deg_per_px``.
    image_size : (width, height) or None
    az0_deg, el0_deg : float
        Where the image's columns start after azimuth -180 and its rows below +90.
    """

    detections: list[Detection]
    point_window_id: NDArray[np.int32] | None = None
    scanner: NDArray[np.float64] | None = None
    deg_per_px: float | None = None
    image_size: tuple[int, int] | None = None
    folder: Path | None = None
    source: str | None = None
    deg_per_px_el: float | None = None
    preset: str | None = None
    az0_deg: float = 0.0
    el0_deg: float = 0.0

    @property
    def glass_claims(self) -> list[Detection]:
        """Detections of kind ``glass``."""
        return [d for d in self.detections if d.kind == "glass"]

    def detected_point_mask(self, n_points: int, /) -> NDArray[np.bool_] | None:
        """Per scene point: labelled by a ``glass`` window? None without labels."""
        if self.point_window_id is None:
            return None
        ids = np.array([d.id for d in self.glass_claims], dtype=np.int64)
        wid = self.point_window_id
        if len(wid) != n_points:
            raise DetectionsError(f"the detection labels hold {len(wid)} points, the scene "
                                  f"{n_points}")
        return np.isin(wid, ids) & (wid > 0)


def load_detections(det_dir: str | Path, /, *,
                    scene_points: ArrayLike | None = None,
                    tolerance_m: float = 0.001) -> DetectionSet:
    """Read a glasscore output folder (``windows.json`` and ``<stem>_glass.las``).

    Parameters
    ----------
    det_dir : str or Path
        The folder ``glasscore detect --out`` wrote.
    scene_points : array_like of shape (N, 3), optional
        The scene's points; if given, the labelled LAS must hold the same points in the
        same order (checked on a spread sample within ``tolerance_m``).
    tolerance_m : float
        Coordinate tolerance of that check, metres.

    Returns
    -------
    DetectionSet

    Raises
    ------
    DetectionsError
        If ``windows.json`` is missing or malformed, or the labelled LAS does not hold
        the scene's points.
    """
    d = Path(det_dir)
    wj = d / "windows.json"
    if not wj.is_file():
        raise DetectionsError(f"detection folder {d}: no windows.json (expected the folder "
                              "written by `glasscore detect --out`)")
    doc = read_json(wj, DetectionsError)
    if not isinstance(doc, dict) or doc.get("format", WINDOWS_FORMAT) != WINDOWS_FORMAT:
        raise DetectionsError(f"{wj}: expected a {WINDOWS_FORMAT!r} document")
    try:
        dets = [Detection.from_json(w) for w in doc.get("windows", [])]
    except (KeyError, TypeError, ValueError) as exc:
        raise DetectionsError(f"{wj}: malformed window entry ({exc!r})") from None
    image = doc.get("image") or {}
    scanner = doc.get("scanner")
    labels = _read_labels(d, doc, scene_points=scene_points, tolerance_m=tolerance_m)
    return DetectionSet(
        detections=dets, point_window_id=labels,
        scanner=None if scanner is None else np.asarray(scanner, dtype=np.float64).reshape(3),
        deg_per_px=float(image["deg_per_px"]) if "deg_per_px" in image else None,
        image_size=(int(image["width"]), int(image["height"])) if "width" in image else None,
        folder=d, source=doc.get("source"), preset=doc.get("preset"),
        deg_per_px_el=(float(image["deg_per_px_el"]) if "deg_per_px_el" in image
                       and image["deg_per_px_el"] != image.get("deg_per_px") else None),
        az0_deg=float(image.get("az0_deg", 0.0)), el0_deg=float(image.get("el0_deg", 0.0)))


def _read_labels(d: Path, doc: dict[str, Any], *, scene_points: ArrayLike | None,
                 tolerance_m: float) -> NDArray[np.int32] | None:
    las_path: Path | None = None
    if doc.get("source"):
        cand = d / f"{Path(str(doc['source'])).stem}_glass.las"
        las_path = cand if cand.is_file() else None
    if las_path is None:
        found = sorted(d.glob("*_glass.las"))
        las_path = found[0] if len(found) == 1 else None
    if las_path is None:
        log.warning("%s: no <stem>_glass.las; point-level scores are skipped", d)
        return None
    import laspy

    try:
        las = laspy.read(las_path)
    except (OSError, ValueError, laspy.errors.LaspyException) as exc:
        raise DetectionsError(f"{las_path}: cannot read as LAS ({exc})") from None
    if "glass_window_id" not in set(las.point_format.extra_dimension_names):
        raise DetectionsError(f"{las_path}: no glass_window_id dimension")
    wid = np.asarray(las["glass_window_id"], dtype=np.int32)
    if scene_points is not None:
        pts = np.asarray(scene_points, dtype=np.float64).reshape(-1, 3)
        if len(pts) != len(wid):
            raise DetectionsError(f"{las_path} holds {len(wid)} points but the scene has "
                                  f"{len(pts)}: the detections were made from another scan")
        if len(pts):
            idx = np.unique(np.linspace(0, len(pts) - 1, min(len(pts), 1000)).astype(np.int64))
            xyz = np.column_stack([np.asarray(las.x)[idx], np.asarray(las.y)[idx],
                                   np.asarray(las.z)[idx]])
            tol = max(tolerance_m, 2 * float(np.max(las.header.scales)))
            if np.max(np.abs(xyz - pts[idx])) > tol:
                raise DetectionsError(f"{las_path}: its points differ from the scene's: the "
                                      "detections were made from another scan")
    return wid


# --------------------------------------------------------------------------- matching


@dataclass(frozen=True)
class Match:
    """A true positive: a glass claim matched to a glass region."""

    detection_id: int
    region_id: int
    score: float
    iou: float
    angle_deg: float
    distance_m: float

    def to_json(self) -> dict[str, Any]:
        return {"detection_id": self.detection_id, "region_id": self.region_id,
                "score": _r(self.score), "iou": _r(self.iou), "angle_deg": _r(self.angle_deg),
                "distance_m": _r(self.distance_m)}


@dataclass(frozen=True)
class FalsePositive:
    """A glass claim that matched no glass region, and why."""

    detection_id: int
    score: float
    reason: str  # "mirror" | "opening" | "duplicate" | "no_match"
    region_id: int | None
    region_kind: str | None
    iou: float  # IoU with region_id, or the best IoU with any region that passed the gates

    def to_json(self) -> dict[str, Any]:
        return {"detection_id": self.detection_id, "score": _r(self.score),
                "reason": self.reason, "region_id": self.region_id,
                "region_kind": self.region_kind, "iou": _r(self.iou)}


@dataclass(frozen=True)
class _Pair:
    iou: float
    angle_deg: float
    distance_m: float
    gated: bool  # passes the normal and distance tests


def _pair(det: Detection, region: TruthRegion, *, max_angle_deg: float,
          max_distance_m: float) -> _Pair:
    angle = normal_angle_deg(det.normal, region.rect.normal)
    dist = abs(float(np.dot(det.center - region.rect.center, region.rect.normal)))
    gated = angle <= max_angle_deg and dist <= max_distance_m
    iou = rect_iou(det.corners, region.rect) if gated else 0.0
    return _Pair(iou=iou, angle_deg=angle, distance_m=dist, gated=gated)


def _by_score(dets: Iterable[Detection]) -> list[Detection]:
    return sorted(dets, key=lambda d: (-d.score, d.id))


def match_detections(detections: Sequence[Detection], regions: Sequence[TruthRegion], /, *,
                     iou_threshold: float = PRIMARY_IOU,
                     max_angle_deg: float = MAX_ANGLE_DEG,
                     max_distance_m: float = MAX_DISTANCE_M,
                     unseen: Sequence[TruthRegion] = (),
                     ) -> tuple[list[Match], list[FalsePositive], list[int]]:
    """One-to-one greedy matching of the glass claims by score (see module docstring).

    Parameters
    ----------
    detections : sequence of Detection
        All detections; only ``kind == "glass"`` ones are matched.
    regions : sequence of TruthRegion
        All regions; only glass ones can be matched, mirrors and openings explain FPs.
    iou_threshold, max_angle_deg, max_distance_m : float
    unseen : sequence of TruthRegion
        Windows too thinly sampled to cut (:attr:`SceneTruth.unseen`); a claim that
        matches no region but one of the glass ones is neither matched nor false.

    Returns
    -------
    matches : list of Match
    false_positives : list of FalsePositive
    missed : list of int
        Ids of glass regions no claim matched, ascending.
    """
    claims = _by_score(d for d in detections if d.kind == "glass")
    taken: set[int] = set()
    matches: list[Match] = []
    fps: list[FalsePositive] = []
    for det in claims:
        pairs = [(r, _pair(det, r, max_angle_deg=max_angle_deg,
                           max_distance_m=max_distance_m)) for r in regions]
        ok = [(r, p) for r, p in pairs if p.gated and p.iou >= iou_threshold]
        free = [(r, p) for r, p in ok if r.is_glass and r.id not in taken]
        if free:
            r, p = max(free, key=lambda rp: (rp[1].iou, -rp[0].id))
            taken.add(r.id)
            matches.append(Match(det.id, r.id, det.score, p.iou, p.angle_deg, p.distance_m))
            continue
        if ok:
            r, p = max(ok, key=lambda rp: (rp[1].iou, -rp[0].id))
            reason = "duplicate" if r.is_glass else r.kind_class
            fps.append(FalsePositive(det.id, det.score, reason, r.id, r.kind, p.iou))
        elif not any(p.gated and p.iou >= iou_threshold for p in
                     (_pair(det, u, max_angle_deg=max_angle_deg, max_distance_m=max_distance_m)
                      for u in unseen if u.is_glass)):
            best = max((p.iou for _, p in pairs), default=0.0)
            fps.append(FalsePositive(det.id, det.score, "no_match", None, None, best))
    missed = sorted(r.id for r in regions if r.is_glass and r.id not in taken)
    return matches, fps, missed


# --------------------------------------------------------------------------- metrics


def pr_curve(scores: ArrayLike, is_tp: ArrayLike, n_truth: int, /
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Recall and precision after each claim, claims in order of decreasing score.

    Parameters
    ----------
    scores : array_like of shape (K,)
    is_tp : array_like of shape (K,), bool
    n_truth : int
        Number of truth regions (true positives plus false negatives).

    Returns
    -------
    recall, precision : ndarray of shape (K,)
    """
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    t = np.asarray(is_tp, dtype=bool).reshape(-1)
    order = np.argsort(-s, kind="stable")
    ctp = np.cumsum(t[order])
    rank = np.arange(1, len(s) + 1)
    precision = ctp / rank
    recall = ctp / n_truth if n_truth else np.ones(len(s))
    return recall.astype(np.float64), precision.astype(np.float64)


def average_precision(scores: ArrayLike, is_tp: ArrayLike, n_truth: int, /) -> float:
    """All-points average precision (precision envelope) over a ranking.

    Parameters
    ----------
    scores : array_like of shape (K,)
        Detection scores; higher ranks first (ties keep their given order).
    is_tp : array_like of shape (K,), bool
    n_truth : int
        Truth regions; with 0, AP is 1.0 for no claims and 0.0 otherwise.

    Returns
    -------
    float in [0, 1]

    Examples
    --------
    >>> round(average_precision([0.9, 0.8, 0.7], [True, False, True], 2), 4)
    0.8333
    """
    t = np.asarray(is_tp, dtype=bool).reshape(-1)
    if int(t.sum()) > n_truth:
        raise ValueError(f"{int(t.sum())} true positives but only {n_truth} truth regions")
    if n_truth == 0:
        return 1.0 if len(t) == 0 else 0.0
    if len(t) == 0:
        return 0.0
    recall, precision = pr_curve(scores, t, n_truth)
    envelope = np.maximum.accumulate(precision[::-1])[::-1]
    steps = np.diff(np.concatenate([[0.0], recall]))
    return float(np.sum(steps * envelope))


@dataclass(frozen=True)
class ThresholdScore(_Rates):
    """Counts and rates of one scene at one IoU threshold."""

    iou_threshold: float
    matches: list[Match]
    false_positives: list[FalsePositive]
    missed: list[int]
    ranking: list[tuple[float, bool]]  # (score, is_tp) per glass claim, by decreasing score
    #: Ids of glass claims on unseen windows: neither true nor false positives.
    unseen_claims: list[int] = field(default_factory=list)

    @property
    def tp(self) -> int:
        return len(self.matches)

    @property
    def fp(self) -> int:
        return len(self.false_positives)

    @property
    def fn(self) -> int:
        return len(self.missed)


    @property
    def ap(self) -> float:
        return average_precision([s for s, _ in self.ranking], [t for _, t in self.ranking],
                                 self.tp + self.fn)

    def to_json(self) -> dict[str, Any]:
        return {"tp": self.tp, "fp": self.fp, "fn": self.fn, "precision": _r(self.precision),
                "recall": _r(self.recall), "f1": _r(self.f1), "ap": _r(self.ap),
                "matches": [m.to_json() for m in self.matches],
                "false_positives": [f.to_json() for f in self.false_positives],
                "missed": list(self.missed), "unseen": list(self.unseen_claims)}


@dataclass(frozen=True)
class PointScore(_Rates):
    """Point-level counts: detected glass points against truth glass points."""

    tp: int
    fp: int
    fn: int


    @classmethod
    def from_masks(cls, detected: NDArray[np.bool_], truth: NDArray[np.bool_], /) -> PointScore:
        return cls(tp=int(np.count_nonzero(detected & truth)),
                   fp=int(np.count_nonzero(detected & ~truth)),
                   fn=int(np.count_nonzero(~detected & truth)))

    def to_json(self) -> dict[str, Any]:
        return {"tp": self.tp, "fp": self.fp, "fn": self.fn, "precision": _r(self.precision),
                "recall": _r(self.recall), "f1": _r(self.f1)}


_NO_POINTS = {"tp": None, "fp": None, "fn": None, "precision": None, "recall": None, "f1": None}


@dataclass(frozen=True)
class KindCheck:
    """A detection (any kind) compared with the region it overlaps best."""

    detection_id: int
    kind: str
    region_id: int
    region_kind: str
    iou: float

    @property
    def correct(self) -> bool:
        return KIND_CLASS[self.region_kind] == self.kind

    def to_json(self) -> dict[str, Any]:
        return {"detection_id": self.detection_id, "kind": self.kind,
                "region_id": self.region_id, "region_kind": self.region_kind,
                "expected": KIND_CLASS[self.region_kind], "correct": self.correct,
                "iou": _r(self.iou)}


@dataclass(frozen=True)
class SceneScore:
    """Everything scored for one scene."""

    scene: str
    thresholds: dict[float, ThresholdScore]
    points: PointScore | None
    kinds: list[KindCheck]
    detections: list[Detection] = field(repr=False)
    truth: SceneTruth = field(repr=False)
    #: Where windows and doors are, whatever kind each detection claims: every detection
    #: counts as a claim, at IoU 0.5 (the location score of scans without a position).
    location: ThresholdScore | None = None

    @property
    def ap(self) -> float:
        """AP at the primary IoU threshold (0.5)."""
        return self.thresholds[PRIMARY_IOU].ap

    @property
    def kind_accuracy(self) -> float | None:
        if not self.kinds:
            return None
        return sum(k.correct for k in self.kinds) / len(self.kinds)

    def to_json(self) -> dict[str, Any]:
        """The per-scene entry of ``scores.json``."""
        doc: dict[str, Any] = {iou_key(t): s.to_json() for t, s in self.thresholds.items()}
        doc["points"] = self.points.to_json() if self.points else dict(_NO_POINTS)
        if self.location is not None:
            doc["location_iou_0.5"] = self.location.to_json()
        doc["ap"] = _r(self.ap)
        doc["kind_accuracy"] = _r(self.kind_accuracy)
        doc["kinds"] = [k.to_json() for k in self.kinds]
        t = self.truth
        doc["n_truth"] = len(t.glass_regions)
        doc["n_mirrors"] = sum(r.kind == "mirror" for r in t.regions)
        doc["n_openings"] = sum(r.kind == "opening" for r in t.regions)
        doc["n_detections"] = sum(d.kind == "glass" for d in self.detections)
        best = {k.detection_id: k for k in self.kinds}
        doc["other_detections"] = [
            {"detection_id": d.id, "kind": d.kind, "score": _r(d.score),
             "region_id": best[d.id].region_id if d.id in best else None,
             "region_kind": best[d.id].region_kind if d.id in best else None}
            for d in _by_score(d for d in self.detections if d.kind != "glass")]
        doc["regions"] = [{"id": r.id, "kind": r.kind, "n_points": len(r.point_index),
                           "rect_derived": r.rect_derived, "width_m": _r(r.rect.width_m),
                           "height_m": _r(r.rect.height_m)} for r in t.regions]
        return doc


def score_scene(truth: SceneTruth, detections: DetectionSet, /, *,
                iou_thresholds: Sequence[float] = IOU_THRESHOLDS,
                max_angle_deg: float = MAX_ANGLE_DEG,
                max_distance_m: float = MAX_DISTANCE_M) -> SceneScore:
    """Score one scene's detections against its truth.

    Parameters
    ----------
    truth : SceneTruth
    detections : DetectionSet
    iou_thresholds : sequence of float
        Must contain 0.5 (the primary threshold, used for AP and kind accuracy).
    max_angle_deg, max_distance_m : float
        The normal and plane-distance tests of the matching.

    Returns
    -------
    SceneScore
    """
    if PRIMARY_IOU not in iou_thresholds:
        raise ValueError(f"iou_thresholds must contain {PRIMARY_IOU}, got {iou_thresholds}")
    dets = detections.detections
    per: dict[float, ThresholdScore] = {}
    for thr in iou_thresholds:
        matches, fps, missed = match_detections(dets, truth.regions, iou_threshold=thr,
                                                max_angle_deg=max_angle_deg,
                                                max_distance_m=max_distance_m,
                                                unseen=truth.unseen)
        per[float(thr)] = _threshold_score(float(thr), dets, matches, fps, missed)
    kinds: list[KindCheck] = []
    for det in _by_score(dets):
        best: tuple[TruthRegion, _Pair] | None = None
        for r in truth.regions:
            p = _pair(det, r, max_angle_deg=max_angle_deg, max_distance_m=max_distance_m)
            if p.gated and p.iou >= PRIMARY_IOU and (best is None or p.iou > best[1].iou):
                best = (r, p)
        if best is not None:
            kinds.append(KindCheck(det.id, det.kind, best[0].id, best[0].kind, best[1].iou))
    detected = detections.detected_point_mask(truth.n_scene_points)
    points = None if detected is None else PointScore.from_masks(detected,
                                                                 truth.glass_point_mask())
    # location: every detection a claim, whatever its kind
    anykind = [d if d.kind == "glass" else replace(d, kind="glass") for d in dets]
    lm, lf, lmiss = match_detections(anykind, truth.regions, iou_threshold=PRIMARY_IOU,
                                     max_angle_deg=max_angle_deg,
                                     max_distance_m=max_distance_m, unseen=truth.unseen)
    location = _threshold_score(PRIMARY_IOU, anykind, lm, lf, lmiss)
    return SceneScore(scene=truth.scene, thresholds=per, points=points, kinds=kinds,
                      detections=list(dets), truth=truth, location=location)


def _threshold_score(threshold: float, dets: Sequence[Detection], matches: list[Match],
                     fps: list[FalsePositive], missed: list[int]) -> ThresholdScore:
    """The score at one threshold; claims neither matched nor false (on unseen windows)
    are left out of the AP's ranking."""
    tp_ids = {m.detection_id for m in matches}
    fp_ids = {f.detection_id for f in fps}
    claims = _by_score(d for d in dets if d.kind == "glass")
    ranking = [(d.score, d.id in tp_ids) for d in claims if d.id in tp_ids | fp_ids]
    unseen = [d.id for d in claims if d.id not in tp_ids | fp_ids]
    return ThresholdScore(threshold, matches, fps, missed, ranking, unseen)


def _mean(values: Iterable[float | None]) -> float | None:
    vals = [float(v) for v in values if v is not None]
    return sum(vals) / len(vals) if vals else None


def aggregate_scores(scores: Sequence[SceneScore], /) -> dict[str, Any]:
    """Micro and macro totals over scenes (the ``total`` entry of ``scores.json``).

    Returns
    -------
    dict
        ``{"micro": {"iou_0.5": {tp, fp, fn, precision, recall, f1, ap, unseen}, "iou_0.25": ...,
        "points": {...}, "ap", "kind_accuracy", "n_scenes"}, "macro": {"iou_0.5":
        {precision, recall, f1, ap}, ..., "points": {precision, recall, f1}, "ap",
        "kind_accuracy", "n_scenes"}}``.
    """
    thresholds = sorted({t for s in scores for t in s.thresholds}, reverse=True)
    micro: dict[str, Any] = {}
    macro: dict[str, Any] = {}
    for thr in thresholds:
        per = [s.thresholds[thr] for s in scores if thr in s.thresholds]
        tp, fp, fn = (sum(x.tp for x in per), sum(x.fp for x in per), sum(x.fn for x in per))
        p, r, f1 = _prf(tp, fp, fn)
        ranking = [sr for x in per for sr in x.ranking]
        ap = average_precision([s for s, _ in ranking], [t for _, t in ranking], tp + fn)
        micro[iou_key(thr)] = {"tp": tp, "fp": fp, "fn": fn, "precision": _r(p),
                               "recall": _r(r), "f1": _r(f1), "ap": _r(ap),
                               "unseen": sum(len(x.unseen_claims) for x in per)}
        macro[iou_key(thr)] = {k: _r(_mean(getattr(x, k) for x in per))
                               for k in ("precision", "recall", "f1", "ap")}
    pts = [s.points for s in scores if s.points is not None]
    if pts:
        ps = PointScore(sum(x.tp for x in pts), sum(x.fp for x in pts), sum(x.fn for x in pts))
        micro["points"] = ps.to_json()
    else:
        micro["points"] = dict(_NO_POINTS)
    macro["points"] = {k: _r(_mean(getattr(x, k) for x in pts))
                       for k in ("precision", "recall", "f1")}
    loc = [s.location for s in scores if s.location is not None]
    if loc:
        tp, fp, fn = (sum(x.tp for x in loc), sum(x.fp for x in loc), sum(x.fn for x in loc))
        p, r, f1 = _prf(tp, fp, fn)
        micro["location_iou_0.5"] = {"tp": tp, "fp": fp, "fn": fn, "precision": _r(p),
                                     "recall": _r(r), "f1": _r(f1)}
    micro["ap"] = micro.get(iou_key(PRIMARY_IOU), {}).get("ap")
    checks = [k for s in scores for k in s.kinds]
    micro["kind_accuracy"] = _r(sum(k.correct for k in checks) / len(checks)) if checks else None
    macro["ap"] = macro.get(iou_key(PRIMARY_IOU), {}).get("ap")
    macro["kind_accuracy"] = _r(_mean(s.kind_accuracy for s in scores))
    micro["n_scenes"] = macro["n_scenes"] = len(scores)
    return {"micro": micro, "macro": macro}
