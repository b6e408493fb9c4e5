"""The 2D stages of the method that ran, in one matplotlib figure.

``thesis``: the four stages (variance, CLAHE, edges, contours). ``physics``: the wall
class of every bin with the openings by kind, and the evidence per window.

matplotlib is imported when a figure is made (Agg canvas, no pyplot, no global state).
Truth rectangles are projected with the grid's pixel formula (docs/output-contract.md),
sampled along their edges so the spherical warp shows.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .data import (
    IMAGE_STAGES,
    Detection,
    TruthRegion,
    ViewerError,
    find_images,
    points_to_pixel,
    sample_polygon,
)

log = logging.getLogger(__name__)

#: Rejected candidates (and truth regions) labelled one by one at most; more rejected
#: ones are counted by reason, more truth regions drawn unlabelled.
MAX_REJECTION_LABELS = 12

TITLES = {
    "variance": "range variance (log-scaled)",
    "clahe": "CLAHE",
    "edges": "Canny edges + closing",
    "contours": "contours: candidates",
}


def _read_image(path: Path) -> NDArray[Any]:
    import cv2  # a core dependency of glasscore

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ViewerError(f"cannot read image {path}")
    if img.ndim == 3:
        code = cv2.COLOR_BGRA2RGBA if img.shape[2] == 4 else cv2.COLOR_BGR2RGB
        img = cv2.cvtColor(img, code)
    return img


def _split_wrap(px: NDArray[np.float64], width: int) -> NDArray[np.float64]:
    """Insert NaN rows where a projected polyline jumps across the ±180° seam."""
    jump = np.abs(np.diff(px[:, 0])) > 0.5 * width
    if not jump.any():
        return px
    parts = np.split(px, np.flatnonzero(jump) + 1)
    gap = np.full((1, 2), np.nan)
    return np.concatenate([np.concatenate([p, gap]) for p in parts])[:-1]


def truth_pixel_outlines(truth: list[TruthRegion], detection: Detection, /, *,
                         per_edge: int = 32) -> list[NDArray[np.float64]]:
    """Projected outlines ``(col, row)`` of truth rectangles, NaN-split at the seam."""
    width = detection.image_size[0]
    return [
        _split_wrap(points_to_pixel(sample_polygon(r.corners, per_edge=per_edge),
                                    scanner=detection.scanner,
                                    deg_per_px=detection.deg_per_px,
                                    deg_el=detection.deg_per_px_el,
                                    az0_deg=detection.az0_deg,
                                    el0_deg=detection.el0_deg), width)
        for r in truth
    ]


def pipeline_figure(out_dir: Path, detection: Detection, /, *,
                    truth: list[TruthRegion] | None = None, crop: bool = False) -> Any:
    """The figure of the method that ran: :func:`openings_figure` for ``physics`` (where
    ``images/classes.png`` is there), else :func:`contours_figure`."""
    if detection.method == "openings" and (Path(out_dir) / "images" / "classes.png").is_file():
        return openings_figure(out_dir, detection, truth=truth, crop=crop)
    return contours_figure(out_dir, detection, truth=truth, crop=crop)


#: The wall classes of ``images/classes.png`` (RGB, as ``glasscore.outputs`` writes them
#: in BGR), in the order of their codes 1..4.
CLASS_LEGEND = (("on the wall", (90, 90, 90)), ("behind the wall: rays went through",
                                                  (255, 160, 0)),
                ("no return", (0, 140, 140)), ("in front of the wall", (40, 40, 120)))
#: Evidence columns of the figure's table, where a window has them.
EVIDENCE_COLUMNS = (("pane_returns", "pane returns"), ("through_points", "through"),
                    ("reflection_fraction", "reflections"), ("dim_reflections", "dim refl."),
                    ("recessed_returns", "recessed"), ("fill", "fill"))


def openings_figure(out_dir: Path, detection: Detection, /, *,
                    truth: list[TruthRegion] | None = None, crop: bool = False) -> Any:
    """The ``physics`` method's own stages: the wall class of every bin (on, behind,
    no return, in front) with a legend, the openings outlined in the colour of their
    kind and labelled, and a table of the evidence each kind rests on.

    The thesis's variance, CLAHE and Canny stages are not shown: nothing the physics
    method finds depends on them."""
    Figure, FigureCanvasAgg = _matplotlib()
    from .scene import KIND_COLOURS, kind_colour

    classes = _read_image(Path(out_dir) / "images" / "classes.png")
    height, width = classes.shape[:2]
    outlines = truth_pixel_outlines(truth or [], detection)
    aspect = height / max(width, 1)
    n_rows = len(detection.windows)
    table_h = 0.9 + 0.28 * min(n_rows, 40)
    fig = Figure(figsize=(16.0, 16.0 * aspect + table_h + 1.2), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    ax, tab = fig.subplots(2, 1, height_ratios=[16.0 * aspect, table_h])
    ax.imshow(classes, interpolation="nearest")
    handles: dict[str, Any] = {}
    from matplotlib.patches import Patch

    for text, rgb in CLASS_LEGEND:
        handles[text] = Patch(facecolor=np.array(rgb) / 255.0, edgecolor="none")
    cands = {c.id: c for c in detection.candidates}
    for w in detection.windows:
        cand = cands.get(w.candidate_id)
        if cand is None:
            continue
        c0, r0, c1, r1 = cand.bbox_px
        cols = [c0, c1 + 1] if c0 <= c1 else [c0, width]  # across the seam: two pieces
        colour = kind_colour(w.kind)
        for a, b in ([cols] if c0 <= c1 else [cols, [0, c1 + 1]]):
            ax.add_patch(_rect(a - 0.5, r0 - 0.5, b - a, r1 - r0 + 1, colour))
        ax.annotate(f"W{w.id} {w.kind}", (c0 - 0.5, r0 - 0.5), color=colour, fontsize=7,
                    xytext=(0, 2), textcoords="offset points")
        handles.setdefault(w.kind, Patch(facecolor="none", edgecolor=colour, linewidth=2))
    _plot_truth(ax, truth or [], outlines, handles, labels=False)
    ax.legend(list(handles.values()), [f"{k}" if k not in KIND_COLOURS else f"{k} (outline)"
                                       for k in handles], loc="upper right", fontsize=8,
              framealpha=0.8)
    ax.set_xlabel("col (azimuth)", fontsize=8)
    ax.set_ylabel("row (elevation)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title("wall classes of the bins, and the openings by kind", fontsize=10)
    _limits([ax], detection, outlines, width, height, crop=crop)

    tab.axis("off")
    if detection.windows:
        header = ["window", "kind (sure)", "size m", "score"] + [t for _, t in EVIDENCE_COLUMNS]
        rows = []
        for w in detection.windows[:40]:
            sure = f" ({w.kind_confidence:.2f})" if w.kind_confidence is not None else ""
            rows.append([f"W{w.id}", f"{w.kind}{sure}", f"{w.width_m:.2f} x {w.height_m:.2f}",
                         f"{w.score:.2f}"] + [_fmt(w.features.get(k)) for k, _ in
                                               EVIDENCE_COLUMNS])
        table = tab.table(cellText=rows, colLabels=header, loc="upper center",
                          cellLoc="center")
        table.auto_set_font_size(False)
        table.set_fontsize(8)
        for (r, c), cell in table.get_celld().items():
            if r > 0 and c == 1:
                cell.get_text().set_color(kind_colour(detection.windows[r - 1].kind))
        if n_rows > 40:
            tab.set_title(f"evidence (first 40 of {n_rows} windows)", fontsize=10)
        else:
            tab.set_title("evidence per window", fontsize=10)
    else:
        tab.text(0.5, 0.5, "no windows", ha="center", va="center")
    src = Path(detection.source).name if detection.source else Path(out_dir).name
    el = detection.deg_per_px_el or detection.deg_per_px
    fig.suptitle(f"glasscore physics: {src}  ({width} x {height} bins of "
                 f"{detection.deg_per_px:.3g} x {el:.3g} deg, {len(detection.windows)} "
                 "windows)", fontsize=11)
    return fig


def _plot_truth(ax: Any, truth: list[TruthRegion], outlines: list[NDArray[np.float64]],
                handles: dict[str, Any], *, labels: bool) -> None:
    """The truth outlines (glass magenta dashed, openings pink dotted) into ``ax``, each
    kind once in ``handles``; with ``labels``, each outline's id and kind beside it."""
    for region, outline in zip(truth, outlines, strict=True):
        opening = region.kind == "opening"
        colour = "pink" if opening else "magenta"
        (line,) = ax.plot(outline[:, 0], outline[:, 1], color=colour, lw=1.2,
                          ls=":" if opening else "--")
        handles.setdefault("truth opening (not glass)" if opening else "truth rectangle", line)
        if labels:
            finite = outline[np.isfinite(outline[:, 0])]
            ax.annotate(f"T{region.id} {region.kind}", tuple(finite[:, :2].max(axis=0)),
                        color=colour, fontsize=6)


def _fmt(value: float | None) -> str:
    if value is None:
        return "-"
    if not np.isfinite(value):
        return "n/a"
    return f"{value:.3g}"


def _rect(x: float, y: float, w: float, h: float, colour: Any) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, fill=False, edgecolor=colour, linewidth=1.6)


def _matplotlib() -> tuple[Any, Any]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ViewerError(f"the pipeline figure needs matplotlib ({exc}); install it with "
                          "'pip install glasscore[viewer]'") from None
    return Figure, FigureCanvasAgg


def _limits(axes: Any, detection: Detection, outlines: list[NDArray[np.float64]], width: int,
            height: int, *, crop: bool) -> None:
    if crop:
        boxes = [np.asarray(c.bbox_px, dtype=np.float64).reshape(2, 2)
                 for c in detection.candidates]
        boxes += [o[np.isfinite(o[:, 0])] for o in outlines]
        if boxes:
            pts = np.concatenate(boxes)
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            margin = 0.15 * float((hi - lo).max()) + 10
            for a in axes:
                a.set_xlim(max(lo[0] - margin, -0.5), min(hi[0] + margin, width - 0.5))
                a.set_ylim(min(hi[1] + margin, height - 0.5), max(lo[1] - margin, -0.5))
            return
    for a in axes:
        a.set_xlim(-0.5, width - 0.5)
        a.set_ylim(height - 0.5, -0.5)


def contours_figure(out_dir: Path, detection: Detection, /, *,
                    truth: list[TruthRegion] | None = None, crop: bool = False) -> Any:
    """Figure with the thesis method's four stages in a 2x2 grid.

    Parameters
    ----------
    out_dir : Path
        Output folder holding ``images/{variance,clahe,edges,contours}.png``.
    detection : Detection
        Its candidates are outlined on the contours panel (accepted green, rejected
        yellow, with the rejection reason).
    truth : list of TruthRegion, optional
        Drawn (magenta, dashed) on the contours panel.
    crop : bool
        Zoom every panel to the candidates and truth (with a margin) instead of the
        full panorama.

    Returns
    -------
    matplotlib.figure.Figure
        Four axes, one per stage, with an Agg canvas attached.
    """
    Figure, FigureCanvasAgg = _matplotlib()
    paths = find_images(out_dir)
    images = {stage: _read_image(paths[stage]) for stage in IMAGE_STAGES}
    height, width = images["variance"].shape[:2]
    if (width, height) != tuple(detection.image_size):
        log.warning("images are %dx%d but windows.json says %dx%d", width, height,
                    *detection.image_size)
    outlines = truth_pixel_outlines(truth or [], detection)

    aspect = height / max(width, 1)
    fig = Figure(figsize=(16.0, 16.0 * aspect + 1.6), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2).ravel()
    for ax, stage in zip(axes, IMAGE_STAGES, strict=True):
        img = images[stage]
        if img.ndim == 2:
            ax.imshow(img, cmap="magma" if stage == "variance" else "gray",
                      interpolation="antialiased")
        else:
            ax.imshow(img, interpolation="antialiased")
        ax.set_title(TITLES[stage], fontsize=10)
        ax.set_xlabel("col (azimuth)", fontsize=8)
        ax.set_ylabel("row (elevation)", fontsize=8)
        ax.tick_params(labelsize=7)

    ax = axes[3]
    handles: dict[str, Any] = {}
    rejected = [c for c in detection.candidates if not c.accepted]
    # each rejection's reason beside it while they fit; past that, counted in the legend
    # (64 reasons written over one curtain wall were one grey smear)
    label_each = len(rejected) <= MAX_REJECTION_LABELS
    for cand in detection.candidates:
        poly = cand.polygon_px
        if len(poly) == 0:
            c0, r0, c1, r1 = cand.bbox_px
            poly = np.array([[c0, r0], [c1, r0], [c1, r1], [c0, r1]], dtype=np.float64)
        ring = np.vstack([poly, poly[:1]])
        colour = "lime" if cand.accepted else "yellow"
        label = "accepted candidate" if cand.accepted else "rejected candidate"
        (line,) = ax.plot(ring[:, 0], ring[:, 1], color=colour, lw=1.2)
        handles.setdefault(label, line)
        if cand.accepted or label_each:
            text = f"C{cand.id}" if cand.accepted else f"C{cand.id}: {cand.reason}"
            ax.annotate(text, (float(poly[:, 0].min()), float(poly[:, 1].min())),
                        color=colour, fontsize=6, xytext=(0, 3), textcoords="offset points")
    if rejected and not label_each:
        reasons: dict[str, int] = {}
        for c in rejected:
            key = re.sub(r"\d+(\.\d+)?", "N", c.reason) or "no reason given"
            reasons[key] = reasons.get(key, 0) + 1
        lines = [f"{n} x {r}" for r, n in sorted(reasons.items(), key=lambda kv: -kv[1])[:6]]
        ax.text(0.01, 0.99, f"{len(rejected)} rejected:\n" + "\n".join(lines),
                transform=ax.transAxes, va="top", ha="left", fontsize=7, color="yellow",
                bbox={"facecolor": "black", "alpha": 0.7, "edgecolor": "none"})
    # a curtain wall's 45 truth regions: outlines only
    _plot_truth(ax, truth or [], outlines, handles,
                labels=len(truth or []) <= MAX_REJECTION_LABELS)
    if handles:
        ax.legend(handles.values(), handles.keys(), loc="lower right", fontsize=7)

    _limits(axes, detection, outlines, width, height, crop=crop)
    src = Path(detection.source).name if detection.source else Path(out_dir).name
    fig.suptitle(f"glasscore pipeline: {src}  ({detection.deg_per_px:g} deg/px, "
                 f"{sum(c.accepted for c in detection.candidates)} accepted of "
                 f"{len(detection.candidates)} candidates, {len(detection.windows)} windows)",
                 fontsize=11)
    return fig


def save_figure(fig: Any, path: Path, /) -> Path:
    """Write ``fig`` as PNG to ``path`` (through a temporary name, then rename)."""
    path = Path(path)
    if not path.parent.is_dir():
        raise ViewerError(f"cannot write {path}: folder {path.parent} does not exist")
    from glasscore.io import atomic_path

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    except OSError as exc:
        raise ViewerError(f"cannot write {path}: {exc}") from None
    return path
