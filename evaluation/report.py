"""Reports of scores: ``scores.json``, ``scores.csv``, ``scores.md`` and pictures.

``scores.json``::

    {"format": "glasscore.scores/1", "iou_thresholds": [0.5, 0.25],
     "matching": {"max_angle_deg": 25, "max_distance_m": 0.3, "tolerance_m": 0.001},
     "scenes": {"office_s1": {
         "iou_0.5": {"tp", "fp", "fn", "precision", "recall", "f1", "ap",
                     "matches": [...], "false_positives": [{"detection_id", "score",
                     "reason", "region_id", "region_kind", "iou"}], "missed": [ids]},
         "iou_0.25": {...},
         "points": {"tp", "fp", "fn", "precision", "recall", "f1"},
         "ap": .., "kind_accuracy": .., "kinds": [...], "n_truth", "n_mirrors",
         "n_openings", "n_detections", "other_detections": [...], "regions": [...],
         "as_glass": {"iou", "mirrors": [ids], "openings": [ids]},
         "glass_points": {...}, "ghost_points": {...}}},
     "total": {"micro": {"iou_0.5": {...}, "iou_0.25": {...}, "points": {...}, "ap",
                         "kind_accuracy", "n_scenes", "as_glass": {"iou", "mirrors",
                         "openings", "n_mirrors", "n_openings"},
                         "glass_points": {...}, "ghost_points": {...}},
               "macro": {...same keys, means of the per-scene values...}}}

``as_glass``: the mirror and opening (passage) regions that some glass claim lies on,
i.e. is a false positive for, at IoU 0.25 (the normal and plane-distance gates of the
matching; :data:`AS_GLASS_IOU`); the target is none.

``glass_points`` and ``ghost_points`` (only for scenes whose folder has the simulator's
per-point truth ``truth/points.npz``; totals only when some scene has it), each
``{"tp", "fp", "fn", "precision", "recall", "f1", "n_truth", "n_predicted"}`` with the
point-level conventions of :mod:`glasscore.evaluation.matching`:

* glass points: predicted are the points whose ``glass_window_id`` (``<stem>_glass.las``)
  is the id of a window of kind ``glass``; truth are the points of kind 2 (a return
  from the pane itself, ``ReturnKind.PANE``).
* ghost points: predicted are the points ``--clean`` removes (the detection result's
  ghost flags); truth are the points of kind 3 (a reflection, ``ReturnKind.REFLECTED``).
  A preset that finds no ghosts (``--clean`` refuses it) has ``null`` counts and rates.

Micro totals sum the counts over the scenes that have them, macro totals average the
per-scene rates (``null`` left out).

Pictures: ``pr_curve.png`` (matplotlib, Agg, imported when drawn; the ``[eval]`` extra)
and ``overlays/<scene>.png``: the detection's ``images/contours.png`` (accepted
candidates green, rejected yellow) with the truth rectangles projected into it, their
edges sampled so the spherical warp shows: matched glass blue, missed glass red,
mirrors magenta, openings grey; the glass claims as thin cyan outlines.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from glasscore.errors import GlassError, OutputError
from glasscore.evaluation.matching import (
    IOU_THRESHOLDS,
    MAX_ANGLE_DEG,
    MAX_DISTANCE_M,
    PRIMARY_IOU,
    DetectionSet,
    PointScore,
    SceneScore,
    aggregate_scores,
    iou_key,
    pr_curve,
)
from glasscore.io import atomic_path
from glasscore.projection import image_position

__all__ = [
    "AS_GLASS_IOU",
    "GHOST_POINT_KIND",
    "GLASS_POINT_KIND",
    "POINT_KINDS",
    "SCORES_FORMAT",
    "as_glass",
    "atomic_write_bytes",
    "atomic_write_text",
    "csv_text",
    "markdown_table",
    "overlay_image",
    "plot_pr_curves",
    "plot_sweep",
    "point_kind_scores",
    "project_to_image",
    "scores_document",
    "write_report",
]

log = logging.getLogger(__name__)

SCORES_FORMAT = "glasscore.scores/1"

#: Per-point truth codes of ``truth/points.npz`` scored here (the simulator's
#: ``ReturnKind``: 0 direct, 1 through glass, 2 pane return, 3 reflection, 4 mixed).
GLASS_POINT_KIND = 2
GHOST_POINT_KIND = 3
#: The point-level entries of a scene with per-point truth.
POINT_KINDS = ("glass_points", "ghost_points")
#: A mirror or opening counts as reported as glass when a glass claim lies on it at
#: this IoU (the lenient threshold of the matching).
AS_GLASS_IOU = 0.25

# BGR colours of the overlay
_BLUE, _RED, _MAGENTA, _GREY, _CYAN = (255, 96, 0), (0, 0, 255), (255, 0, 255), (170, 170, 170), \
    (255, 255, 0)


def atomic_write_bytes(path: str | Path, data: bytes, /) -> Path:
    """Write ``data`` to a temporary file beside ``path``, then rename it into place."""
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(p) as tmp:
            tmp.write_bytes(data)
    except OSError as exc:
        raise OutputError(f"cannot write {p}: {exc.strerror or exc}") from None
    return p


def atomic_write_text(path: str | Path, text: str, /) -> Path:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def point_kind_scores(kind: ArrayLike, detected_glass: ArrayLike | None,
                      ghost: ArrayLike | None, /) -> dict[str, dict[str, Any]]:
    """Point-level glass and ghost scores of one scene against its per-point truth.

    Parameters
    ----------
    kind : array_like of shape (N,)
        ``truth/points.npz``'s ``kind`` (scan order).
    detected_glass : array_like of shape (N,), bool, or None
        Points labelled by a ``glass`` window
        (:meth:`~glasscore.evaluation.matching.DetectionSet.detected_point_mask`);
        None without labels.
    ghost : array_like of shape (N,), bool, or None
        The points ``--clean`` removes; None for a preset that finds no ghosts.

    Returns
    -------
    dict
        ``{"glass_points": {...}, "ghost_points": {...}}``, each with ``tp``, ``fp``,
        ``fn``, ``precision``, ``recall``, ``f1`` (``null`` without a prediction),
        ``n_truth`` and ``n_predicted``.
    """
    k = np.asarray(kind).reshape(-1)
    out: dict[str, dict[str, Any]] = {}
    for key, pred, code in (("glass_points", detected_glass, GLASS_POINT_KIND),
                            ("ghost_points", ghost, GHOST_POINT_KIND)):
        truth = k == code
        if pred is None:
            out[key] = {"tp": None, "fp": None, "fn": None, "precision": None,
                        "recall": None, "f1": None, "n_truth": int(truth.sum()),
                        "n_predicted": None}
            continue
        p = np.asarray(pred, dtype=bool).reshape(-1)
        if p.shape != truth.shape:
            raise GlassError(f"{key}: {p.size} predicted flags for {truth.size} truth points")
        out[key] = {**PointScore.from_masks(p, truth).to_json(), "n_truth": int(truth.sum()),
                    "n_predicted": int(p.sum())}
    return out


def _point_kind_totals(entries: Sequence[Mapping[str, Any]], key: str
                       ) -> tuple[dict[str, Any], dict[str, Any]]:
    """Micro and macro totals of one point-level entry over scenes."""
    have = [e[key] for e in entries if e[key]["tp"] is not None]
    n_truth = sum(int(e[key]["n_truth"]) for e in entries)
    if have:
        ps = PointScore(sum(e["tp"] for e in have), sum(e["fp"] for e in have),
                        sum(e["fn"] for e in have))
        micro = {**ps.to_json(), "n_truth": n_truth,
                 "n_predicted": sum(e["n_predicted"] for e in have)}
    else:
        micro = {"tp": None, "fp": None, "fn": None, "precision": None, "recall": None,
                 "f1": None, "n_truth": n_truth, "n_predicted": None}
    macro: dict[str, Any] = {}
    for m in ("precision", "recall", "f1"):
        vals = [float(e[m]) for e in have if e[m] is not None]
        macro[m] = round(sum(vals) / len(vals), 6) if vals else None
    micro["n_scenes"] = macro["n_scenes"] = len(have)
    return micro, macro


def as_glass(score: SceneScore, /) -> dict[str, Any]:
    """The mirror and opening regions a glass claim of ``score`` lies on (see the module
    docstring): ``{"iou", "mirrors": [ids], "openings": [ids]}``."""
    thr = AS_GLASS_IOU if AS_GLASS_IOU in score.thresholds else min(score.thresholds)
    found: dict[str, set[int]] = {"mirror": set(), "opening": set()}
    for fp in score.thresholds[thr].false_positives:
        if fp.reason in found and fp.region_id is not None:
            found[fp.reason].add(int(fp.region_id))
    return {"iou": thr, "mirrors": sorted(found["mirror"]), "openings": sorted(found["opening"])}


def scores_document(scores: Sequence[SceneScore], /, *,
                    meta: Mapping[str, Any] | None = None,
                    point_kinds: Mapping[str, Mapping[str, Any]] | None = None,
                    ) -> dict[str, Any]:
    """The ``scores.json`` document (shape in the module docstring).

    Parameters
    ----------
    scores : sequence of SceneScore
        Scene names must be unique.
    meta : mapping, optional
        Extra top-level keys (preset, tolerance, ...); ``matching`` entries are merged.
    point_kinds : mapping of scene name to :func:`point_kind_scores`, optional
        The glass and ghost point scores of the scenes with per-point truth.
    """
    names = [s.scene for s in scores]
    if len(set(names)) != len(names):
        raise GlassError(f"scene names must be unique, got {names}")
    thresholds = sorted({t for s in scores for t in s.thresholds} or set(IOU_THRESHOLDS),
                        reverse=True)
    doc: dict[str, Any] = {
        "format": SCORES_FORMAT,
        "iou_thresholds": thresholds,
        "matching": {"max_angle_deg": MAX_ANGLE_DEG, "max_distance_m": MAX_DISTANCE_M},
    }
    for key, value in (meta or {}).items():
        if key == "matching" and isinstance(value, Mapping):
            doc["matching"].update(value)
        else:
            doc[key] = value
    kinds = point_kinds or {}
    doc["scenes"] = {}
    for s in scores:
        entry = s.to_json()
        entry["as_glass"] = as_glass(s)
        for key in POINT_KINDS:
            if s.scene in kinds:
                entry[key] = dict(kinds[s.scene][key])
        doc["scenes"][s.scene] = entry
    doc["total"] = aggregate_scores(scores)
    entries = list(doc["scenes"].values())
    doc["total"]["micro"]["as_glass"] = {
        "iou": AS_GLASS_IOU,
        "mirrors": sum(len(e["as_glass"]["mirrors"]) for e in entries),
        "openings": sum(len(e["as_glass"]["openings"]) for e in entries),
        "n_mirrors": sum(int(e["n_mirrors"]) for e in entries),
        "n_openings": sum(int(e["n_openings"]) for e in entries)}
    with_points = [e for e in entries if POINT_KINDS[0] in e]
    if with_points:
        for key in POINT_KINDS:
            micro, macro = _point_kind_totals(with_points, key)
            doc["total"]["micro"][key] = micro
            doc["total"]["macro"][key] = macro
    return doc


def _fmt(x: Any) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.3f}"
    return str(x)


_COLUMNS = [
    ("truth", lambda e: e.get("n_truth")),
    ("det", lambda e: e.get("n_detections")),
    ("TP", lambda e: e[iou_key(0.5)]["tp"]),
    ("FP", lambda e: e[iou_key(0.5)]["fp"]),
    ("FN", lambda e: e[iou_key(0.5)]["fn"]),
    ("P@.5", lambda e: e[iou_key(0.5)]["precision"]),
    ("R@.5", lambda e: e[iou_key(0.5)]["recall"]),
    ("F1@.5", lambda e: e[iou_key(0.5)]["f1"]),
    ("P@.25", lambda e: e[iou_key(0.25)]["precision"]),
    ("R@.25", lambda e: e[iou_key(0.25)]["recall"]),
    ("F1@.25", lambda e: e[iou_key(0.25)]["f1"]),
    ("pt P", lambda e: e["points"]["precision"]),
    ("pt R", lambda e: e["points"]["recall"]),
    ("AP", lambda e: e["ap"]),
    ("kind acc", lambda e: e["kind_accuracy"]),
]


def _rows(doc: Mapping[str, Any]) -> list[tuple[str, list[Any]]]:
    rows: list[tuple[str, list[Any]]] = []
    for name, entry in doc["scenes"].items():
        rows.append((name, [f(entry) for _, f in _COLUMNS]))
    micro, macro = doc["total"]["micro"], doc["total"]["macro"]
    micro_entry = {**micro, "n_truth": sum(e.get("n_truth", 0) for e in doc["scenes"].values()),
                   "n_detections": sum(e.get("n_detections", 0)
                                       for e in doc["scenes"].values())}
    rows.append(("**total (micro)**", [f(micro_entry) for _, f in _COLUMNS]))
    macro_entry = {**macro, "n_truth": None, "n_detections": None}
    for key in (iou_key(0.5), iou_key(0.25)):
        macro_entry[key] = {"tp": None, "fp": None, "fn": None, **macro.get(key, {})}
    rows.append(("**total (macro)**", [f(macro_entry) for _, f in _COLUMNS]))
    return rows


def markdown_table(doc: Mapping[str, Any], /) -> str:
    """A Markdown table of a ``scores.json`` document: one row per scene plus totals.

    TP/FP/FN are at IoU 0.5; P/R/F1 at 0.5 and 0.25; point-level precision/recall;
    AP at 0.5; kind accuracy. ``–`` marks an undefined value.
    """
    header = ["scene", *(c for c, _ in _COLUMNS)]
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join(["---"] + ["---:"] * len(_COLUMNS)) + "|"]
    for name, vals in _rows(doc):
        lines.append("| " + " | ".join([name, *(_fmt(v) for v in vals)]) + " |")
    fps = []
    for name, entry in doc["scenes"].items():
        for fp in entry[iou_key(PRIMARY_IOU)]["false_positives"]:
            if fp["reason"] in ("mirror", "opening"):
                fps.append(f"- {name}: detection {fp['detection_id']} lies on "
                           f"{fp['reason']} region {fp['region_id']} (IoU {_fmt(fp['iou'])})")
    if fps:
        lines += ["", "False positives on mirrors / openings (IoU 0.5):", *fps]
    n_unseen = doc["total"]["micro"].get(iou_key(PRIMARY_IOU), {}).get("unseen")
    if n_unseen:
        lines += ["", "Glass claims on unseen windows (in the scene, with too few points to "
                  "cut or out of view of a stressed scan; counted neither way) at IoU 0.5: "
                  f"{n_unseen}."]
    ag = doc["total"]["micro"].get("as_glass")
    if ag is not None:
        lines += ["", f"Reported as glass (a glass claim on the region at IoU {ag['iou']:g}; "
                  f"target 0): mirrors {ag['mirrors']} of {ag['n_mirrors']}, passages "
                  f"(openings) {ag['openings']} of {ag['n_openings']}."]
    lines += _point_kind_table(doc)
    return "\n".join(lines) + "\n"


def _point_kind_table(doc: Mapping[str, Any]) -> list[str]:
    """The glass and ghost point scores as a second table (none without point truth)."""
    rows = [(name, e) for name, e in doc["scenes"].items() if POINT_KINDS[0] in e]
    if not rows:
        return []
    micro, macro = doc["total"]["micro"], doc["total"]["macro"]
    rows.append(("**total (micro)**", micro))
    rows.append(("**total (macro)**", {k: {"n_truth": None, "n_predicted": None, **macro[k]}
                                       for k in POINT_KINDS}))
    cols = ("n_truth", "n_predicted", "precision", "recall", "f1")
    head = ["scene", *(f"{k.split('_')[0]} {c}" for k in POINT_KINDS
                       for c in ("truth", "pred", "P", "R", "F1"))]
    out = ["", "Point level against truth/points.npz: glass = points of glass windows vs. "
           "pane returns (kind 2); ghost = points --clean removes vs. reflections (kind 3); "
           "– = the preset finds no ghosts.", "",
           "| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * 10) + "|"]
    for name, e in rows:
        vals = [_fmt(e[k].get(c)) for k in POINT_KINDS for c in cols]
        out.append("| " + " | ".join([name, *vals]) + " |")
    return out


def csv_text(doc: Mapping[str, Any], /) -> str:
    """One CSV row per scene and threshold (plus ``total_micro`` / ``total_macro``).

    Columns: scene, iou, tp, fp, fn, precision, recall, f1, ap, point_precision,
    point_recall, point_f1, kind_accuracy; when some scene has per-point truth also
    glass_tp, glass_fp, glass_fn, glass_precision, glass_recall, glass_f1 and the same
    for ghost (empty for the scenes without).
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    extra = [k for k in POINT_KINDS if k in doc["total"]["micro"]]
    counts = ("tp", "fp", "fn", "precision", "recall", "f1")
    w.writerow(["scene", "iou", "tp", "fp", "fn", "precision", "recall", "f1", "ap",
                "point_precision", "point_recall", "point_f1", "kind_accuracy",
                *(f"{k.split('_')[0]}_{c}" for k in extra for c in counts)])
    entries = [*doc["scenes"].items(), ("total_micro", doc["total"]["micro"]),
               ("total_macro", doc["total"]["macro"])]
    for name, entry in entries:
        for thr in doc["iou_thresholds"]:
            t = entry.get(iou_key(thr), {})
            pts = entry.get("points", {})
            w.writerow([name, thr, *(t.get(k) for k in ("tp", "fp", "fn", "precision",
                                                        "recall", "f1", "ap")),
                        pts.get("precision"), pts.get("recall"), pts.get("f1"),
                        entry.get("kind_accuracy"),
                        *(entry.get(k, {}).get(c) for k in extra for c in counts)])
    return buf.getvalue()


# --------------------------------------------------------------------------- plots


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError:
        raise GlassError("plots need matplotlib: pip install 'glasscore[eval]'") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save_figure(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return atomic_write_bytes(path, buf.getvalue())


def plot_pr_curves(scores: Sequence[SceneScore], path: str | Path, /) -> Path:
    """Precision-recall curves: all scenes pooled at each IoU threshold (thick) and
    each scene at IoU 0.5 (thin)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 5))
    try:
        totals = aggregate_scores(scores)["micro"]
        thresholds = sorted({t for s in scores for t in s.thresholds}, reverse=True)
        for thr in thresholds:
            ranking = [sr for s in scores for sr in s.thresholds[thr].ranking]
            n_truth = sum(s.thresholds[thr].tp + s.thresholds[thr].fn for s in scores)
            if ranking and n_truth:
                rec, prec = pr_curve([r[0] for r in ranking], [r[1] for r in ranking], n_truth)
                ax.step(np.concatenate([[0.0], rec]), np.concatenate([[1.0], prec]),
                        where="post", lw=2,
                        label=f"all, IoU {thr:g} (AP {totals[iou_key(thr)]['ap']:.3f})")
        for s in scores:
            t = s.thresholds[PRIMARY_IOU]
            if t.ranking and t.tp + t.fn:
                rec, prec = pr_curve([r[0] for r in t.ranking], [r[1] for r in t.ranking],
                                     t.tp + t.fn)
                ax.step(np.concatenate([[0.0], rec]), np.concatenate([[1.0], prec]),
                        where="post", lw=0.8, alpha=0.6, label=f"{s.scene} (AP {t.ap:.2f})")
        ax.set(xlim=(0, 1.02), ylim=(0, 1.05), xlabel="recall", ylabel="precision",
               title="precision-recall over detection score")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="lower left")
        fig.tight_layout()
        return _save_figure(fig, Path(path))
    finally:
        plt.close(fig)


def plot_sweep(param: str, values: Sequence[Any], totals: Sequence[Mapping[str, Any]],
               path: str | Path, /) -> Path:
    """F1, precision and recall (micro, IoU 0.5 solid, 0.25 dashed) against a parameter."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    try:
        try:
            xs: list[Any] = [float(v) for v in values]
        except (TypeError, ValueError):
            xs = list(range(len(values)))
            ax.set_xticks(xs, [str(v) for v in values])
        for thr, style in ((0.5, "-"), (0.25, "--")):
            key = iou_key(thr)
            for metric, colour in (("f1", "C0"), ("precision", "C1"), ("recall", "C2")):
                ys = [np.nan if t["micro"][key][metric] is None else t["micro"][key][metric]
                      for t in totals]
                ax.plot(xs, ys, style, color=colour, marker="o", ms=3,
                        label=f"{metric} @ IoU {thr:g}")
        ax.set(xlabel=param, ylabel="score", ylim=(-0.03, 1.05), title=f"sweep of {param}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        return _save_figure(fig, Path(path))
    finally:
        plt.close(fig)


# --------------------------------------------------------------------------- overlays


def project_to_image(points: ArrayLike, scanner: ArrayLike, deg_per_px: float,
                     deg_el: float | None = None, az0_deg: float = 0.0,
                     el0_deg: float = 0.0, /) -> NDArray[np.float64]:
    """Image coordinates ``(col, row)`` of points, as glasscore's spherical image.

    ``azimuth = atan2(dy, dx)``, ``elevation = asin(dz / r)`` relative to the scanner;
    ``col = (azimuth + 180 - az0_deg) / deg_per_px``,
    ``row = (90 - el0_deg - elevation) / deg_el``.

    Parameters
    ----------
    points : array_like of shape (K, 3), metres
    scanner : array_like of shape (3,)
    deg_per_px : float
    deg_el : float, optional
        A row's elevation step where it differs from ``deg_per_px``.

    Returns
    -------
    ndarray of shape (K, 2), float pixels
    """
    d = np.asarray(points, dtype=np.float64).reshape(-1, 3) - np.asarray(scanner, float)
    return image_position(d, deg_per_px, deg_el, az0_deg, el0_deg)


def _draw_quad(img: NDArray[np.uint8], corners: NDArray[np.float64], scanner: ArrayLike,
               deg_per_px: float | tuple[float, ...], colour: tuple[int, int, int],
               thickness: int) -> None:
    import cv2

    width = img.shape[1]
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        seg = a + np.linspace(0.0, 1.0, 48)[:, None] * (b - a)
        steps = deg_per_px if isinstance(deg_per_px, tuple) else (deg_per_px,)
        px = project_to_image(seg, scanner, *steps)
        # split where the edge wraps around azimuth +-180
        breaks = np.nonzero(np.abs(np.diff(px[:, 0])) > width / 2)[0] + 1
        for part in np.split(px, breaks):
            if len(part) >= 2:
                cv2.polylines(img, [np.round(part).astype(np.int32).reshape(-1, 1, 2)],
                              isClosed=False, color=colour, thickness=thickness,
                              lineType=cv2.LINE_AA)


#: Overlays are drawn at least this wide: the detector's grid is often a few hundred
#: bins across (a coarse real scan: 230), where labels one bin apart would collide.
OVERLAY_MIN_WIDTH = 1600


def overlay_scale(width: int, /) -> int:
    """The whole factor an overlay of a ``width``-bin image is enlarged by."""
    return max(1, int(np.ceil(OVERLAY_MIN_WIDTH / max(width, 1))))


class _Labels:
    """Text placed so that no two labels overlap: each goes where asked, or as little
    below it as it takes to clear the labels placed before it."""

    def __init__(self, img: NDArray[np.uint8], scale: float, thickness: int) -> None:
        self.img, self.scale, self.thickness = img, scale, thickness
        self.boxes: list[tuple[int, int, int, int]] = []

    def put(self, text: str, x: int, y: int, colour: tuple[int, int, int]) -> None:
        import cv2

        (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, self.scale,
                                         self.thickness)
        h = th + base + 2
        x = int(np.clip(x, 0, max(self.img.shape[1] - tw - 1, 0)))
        y = max(int(y), th + 1)
        for _ in range(40):
            box = (x, y - th - 1, x + tw, y + base + 1)
            if not any(box[0] < o[2] and o[0] < box[2] and box[1] < o[3] and o[1] < box[3]
                       for o in self.boxes):
                break
            y += h
        self.boxes.append((x, y - th - 1, x + tw, y + base + 1))
        cv2.rectangle(self.img, (x - 1, y - th - 2), (x + tw + 1, y + base), (0, 0, 0), -1)
        cv2.putText(self.img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, self.scale, colour,
                    self.thickness, cv2.LINE_AA)


def overlay_image(base: NDArray[np.uint8] | None, score: SceneScore, detections: DetectionSet,
                  /) -> NDArray[np.uint8]:
    """The contour image with the truth rectangles (and glass claims) drawn into it.

    Parameters
    ----------
    base : ndarray of shape (H, W, 3) or (H, W), uint8, or None
        ``images/contours.png``; None draws on black of the detection's image size.
    score : SceneScore
    detections : DetectionSet
        Supplies the scanner position and ``deg_per_px``.

    Returns
    -------
    ndarray of shape (k H + L, k W, 3), uint8, BGR
        Rows ``0..kH-1`` are the image enlarged ``k = overlay_scale(W)`` times (pixel
        ``(c, r)`` of ``contours.png`` covers ``k x k`` pixels here), so the labels can
        be read and do not overlap; the last ``L`` rows are a colour legend.
    """
    import cv2

    if detections.scanner is None or detections.deg_per_px is None:
        raise GlassError("the detection folder's windows.json has no scanner or image "
                         "resolution; cannot project the truth into the image")
    if base is None:
        if detections.image_size is None:
            raise GlassError("no contour image and no image size to draw the overlay on")
        w, h = detections.image_size
        img: NDArray[np.uint8] = np.zeros((h, w, 3), dtype=np.uint8)
    else:
        img = np.asarray(base.copy() if base.ndim == 3 else
                         cv2.cvtColor(base, cv2.COLOR_GRAY2BGR), dtype=np.uint8)
    k = overlay_scale(img.shape[1])
    if k > 1:
        img = np.ascontiguousarray(np.repeat(np.repeat(img, k, axis=0), k, axis=1))
    scanner = detections.scanner
    # bin c spans columns [c, c + 1) of the grid, [k c, k c + k) here
    dpp = (detections.deg_per_px / k, (detections.deg_per_px_el or detections.deg_per_px) / k,
           detections.az0_deg, detections.el0_deg)

    def project(pts: NDArray[np.float64]) -> NDArray[np.float64]:
        return project_to_image(pts, scanner, *dpp)

    thick = max(1, round(min(img.shape[:2]) / 600))
    labels = _Labels(img, 0.45, 1)
    primary = score.thresholds[PRIMARY_IOU]
    fp_reason = {f.detection_id: f.reason for f in primary.false_positives}
    for det in detections.glass_claims:
        _draw_quad(img, det.corners, scanner, dpp, _CYAN, thick)
        c, row = project(det.corners).max(axis=0)
        text = f"D{det.id} {det.score:.2f}" + (f" FP {fp_reason[det.id]}"
                                              if det.id in fp_reason else "")
        labels.put(text, int(c) + 3, int(row), _CYAN)
    matched = {m.region_id for m in primary.matches}
    for r in score.truth.regions:
        if r.kind == "mirror":
            colour, label = _MAGENTA, f"T{r.id} mirror"
        elif r.kind == "opening":
            colour, label = _GREY, f"T{r.id} opening"
        elif r.id in matched:
            colour, label = _BLUE, f"T{r.id} found"
        else:
            colour, label = _RED, f"T{r.id} MISSED"
        _draw_quad(img, r.rect.corners, scanner, dpp, colour, thick + 1)
        c, row = project(r.rect.corners).min(axis=0)
        labels.put(label, int(c), int(row) - 4, colour)
    legend = [("truth found", _BLUE), ("truth missed", _RED), ("mirror", _MAGENTA),
              ("opening", _GREY), ("glass claim", _CYAN),
              ("accepted candidate", (0, 255, 0)), ("rejected candidate", (0, 255, 255))]
    strip = np.zeros((22 * thick, img.shape[1], 3), dtype=np.uint8)
    x = 8
    for text, colour in legend:
        cv2.putText(strip, text, (x, 16 * thick), cv2.FONT_HERSHEY_SIMPLEX, 0.45 * thick,
                    colour, thick, cv2.LINE_AA)
        x += (len(text) * 9 + 24) * thick
    img = np.concatenate([img, strip], axis=0)
    return img


def write_overlay(score: SceneScore, detections: DetectionSet, path: str | Path, /) -> Path:
    """Write :func:`overlay_image` over the folder's ``images/contours.png`` as PNG."""
    import cv2

    base: NDArray[np.uint8] | None = None
    if detections.folder is not None:
        png = detections.folder / "images" / "contours.png"
        read = cv2.imread(str(png), cv2.IMREAD_COLOR) if png.is_file() else None
        base = None if read is None else np.asarray(read, dtype=np.uint8)
    img = overlay_image(base, score, detections)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise OutputError(f"cannot encode the overlay image for {path}")
    return atomic_write_bytes(path, buf.tobytes())


def write_report(scores: Sequence[SceneScore], out_dir: str | Path, /, *,
                 detections: Mapping[str, DetectionSet] | None = None,
                 meta: Mapping[str, Any] | None = None,
                 plots: bool = True,
                 point_kinds: Mapping[str, Mapping[str, Any]] | None = None,
                 ) -> dict[str, Path]:
    """Write ``scores.json``, ``scores.csv``, ``scores.md``, ``pr_curve.png`` and
    ``overlays/<scene>.png`` (for scenes in ``detections``) into ``out_dir``;
    ``point_kinds`` as for :func:`scores_document`.

    Returns
    -------
    dict of str to Path
        ``json``, ``csv``, ``markdown``, ``pr_curve``, ``overlay:<scene>``.
    """
    out = Path(out_dir)
    doc = scores_document(scores, meta=meta, point_kinds=point_kinds)
    paths = {
        "json": atomic_write_text(out / "scores.json", json.dumps(doc, indent=2) + "\n"),
        "csv": atomic_write_text(out / "scores.csv", csv_text(doc)),
        "markdown": atomic_write_text(out / "scores.md", markdown_table(doc)),
    }
    if plots:
        paths["pr_curve"] = plot_pr_curves(scores, out / "pr_curve.png")
        for s in scores:
            ds = (detections or {}).get(s.scene)
            if ds is None:
                continue
            if ds.scanner is None or ds.deg_per_px is None:
                log.warning("%s: no scanner/deg_per_px in windows.json; overlay skipped",
                            s.scene)
                continue
            paths[f"overlay:{s.scene}"] = write_overlay(s, ds, out / "overlays" / f"{s.scene}.png")
    return paths
