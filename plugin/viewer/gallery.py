"""``glasscore view --gallery DIR``: one close-up picture per window.

Each picture looks at one pane square on, from the side it was seen from, at a distance
that shows it with a margin around it. It shows the pane (in the colour of its kind),
the window's own points, what lies behind it (the points seen through the glass or the
opening: points whose ray from the scanner crossed the pane, within ``BEHIND_M``), the
wall around it in grey, and a caption with the
window's kind, size and the evidence its kind rests on. Points in front of the pane
(furniture, a person) are left out, so nothing hides it.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .data import Cloud, Detection, ViewerError, WindowInfo
from .scene import (
    BACKGROUND,
    BEHIND_COLOUR,
    OTHER_POINTS,
    depth_shaded,
    import_pyvista,
    kind_colour,
    prefer_headless_backend,
)

log = logging.getLogger(__name__)

#: What a close-up holds: this much wall around the pane (at least), and points from
#: ``FRONT_M`` before the pane to ``BEHIND_M`` behind it.
MARGIN_M = 0.6
FRONT_M = 0.3
BEHIND_M = 8.0
#: Points behind the pane's plane by more than this count as seen through it.
THROUGH_M = 0.1
VIEW_ANGLE_DEG = 40.0
#: The pane is fainter than in the room view: what lies behind it is the point here.
CLOSE_UP_OPACITY = 0.2
#: Evidence shown in the caption, in this order, where the window has it.
CAPTION_FEATURES = ("pane_returns", "through_points", "reflection_fraction",
                    "matched_reflections", "dim_reflections", "recessed_returns",
                    "through_intensity_ratio", "fill", "recess_share", "depth_m")


def _frame(w: WindowInfo) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                   NDArray[np.float64]]:
    """The pane's axes: along its bottom edge, up its side, and its normal."""
    u = w.corners[1] - w.corners[0]
    v = w.corners[3] - w.corners[0]
    u /= max(float(np.linalg.norm(u)), 1e-9)
    v /= max(float(np.linalg.norm(v)), 1e-9)
    n = np.asarray(w.normal, dtype=np.float64)
    n /= max(float(np.linalg.norm(n)), 1e-9)
    return u, v, n


def caption(w: WindowInfo, /) -> str:
    """The close-up's caption: id, kind and its confidence, score, size, evidence."""
    sure = f" ({w.kind_confidence:.2f})" if w.kind_confidence is not None else ""
    lines = [f"window {w.id}: {w.kind}{sure}, score {w.score:.2f}, "
             f"{w.width_m:.2f} x {w.height_m:.2f} m, {w.n_points:,} points"]
    shown = [f"{k} {w.features[k]:.3g}" if np.isfinite(w.features[k]) else f"{k} n/a"
             for k in CAPTION_FEATURES if k in w.features]
    for i in range(0, len(shown), 4):
        lines.append("  ".join(shown[i:i + 4]))
    return "\n".join(lines)


def close_up_points(w: WindowInfo, points: NDArray[np.float64], window_id: NDArray[np.int32],
                    /, *, scanner: NDArray[np.float64]) -> tuple[NDArray[np.intp],
                                                                NDArray[np.uint8]]:
    """The points a close-up shows (indices into ``points``) and their colours.

    Shown: the wall around the pane (grey, darker with depth), the window's own points
    in its kind's colour, and what was seen through it (:data:`BEHIND_COLOUR`): the
    points behind its plane whose ray from ``scanner`` crossed the pane's rectangle, up
    to ``BEHIND_M`` behind it. Points in front of the pane by more than ``FRONT_M`` are
    left out, so nothing hides it."""
    u, v, n = _frame(w)
    rel = points - w.center
    du, dv, dn = rel @ u, rel @ v, rel @ n
    half_w, half_h = 0.5 * w.width_m, 0.5 * w.height_m
    margin = max(MARGIN_M, 0.5 * max(w.width_m, w.height_m))
    around = ((np.abs(du) <= half_w + margin) & (np.abs(dv) <= half_h + margin)
              & (dn <= FRONT_M) & (dn >= -THROUGH_M))
    # behind: where the ray from the scanner to the point crossed the pane's plane
    s_rel = np.asarray(scanner, dtype=np.float64) - w.center
    s_n = float(s_rel @ n)
    behind = (dn < -THROUGH_M) & (dn >= -BEHIND_M)
    if abs(s_n) > 1e-6:
        t = s_n / np.where(behind, s_n - dn, 1.0)  # share of the way to the plane
        cu = float(s_rel @ u) + t * (du - float(s_rel @ u))
        cv = float(s_rel @ v) + t * (dv - float(s_rel @ v))
        behind &= (np.abs(cu) <= half_w) & (np.abs(cv) <= half_h)
    idx = np.flatnonzero(around | behind)
    colours = np.empty((len(idx), 3), dtype=np.uint8)
    colours[:] = (depth_shaded(-dn[idx] + FRONT_M)[:, None] if len(idx) > 1
                  else np.round(np.array(OTHER_POINTS) * 255))
    colours[behind[idx]] = np.round(np.array(BEHIND_COLOUR) * 255)
    colours[window_id[idx] == w.id] = np.round(np.array(kind_colour(w.kind)) * 255)
    return idx, colours


def _render(pv: Any, w: WindowInfo, cloud: Cloud, *, scanner: NDArray[np.float64],
            size: tuple[int, int], point_size: float) -> NDArray[np.uint8]:
    _, v, n = _frame(w)
    idx, colours = close_up_points(w, cloud.points, cloud.window_id, scanner=scanner)
    origin = w.center
    plotter = pv.Plotter(off_screen=True, window_size=[int(size[0]), int(size[1])])
    try:
        plotter.set_background(BACKGROUND)
        if len(idx):
            poly = pv.PolyData((cloud.points[idx] - origin).astype(np.float32))
            poly.point_data["rgb"] = colours
            plotter.add_mesh(poly, scalars="rgb", rgb=True, point_size=point_size,
                             style="points", lighting=False, reset_camera=False)
        colour = kind_colour(w.kind)
        pane = pv.PolyData(w.corners - origin, faces=np.array([4, 0, 1, 2, 3]))
        plotter.add_mesh(pane, color=colour, opacity=CLOSE_UP_OPACITY, lighting=False,
                         show_edges=True, edge_color=colour, line_width=3, reset_camera=False)
        reach = 0.5 * max(w.width_m, w.height_m) + max(MARGIN_M, 0.5 * max(w.width_m,
                                                                             w.height_m))
        dist = reach / np.tan(np.radians(0.5 * VIEW_ANGLE_DEG))
        plotter.camera_position = [tuple(dist * n), (0.0, 0.0, 0.0), tuple(v)]
        plotter.camera.view_angle = VIEW_ANGLE_DEG
        plotter.reset_camera_clipping_range()
        box = (0.36, 0.12)
        legend = plotter.add_legend([[f"{w.kind}: pane and its points", colour],
                                     ["seen through it (behind the pane)", BEHIND_COLOUR],
                                     ["the wall around it", OTHER_POINTS]],
                                    bcolor=(0.05, 0.05, 0.05), size=box, loc="lower right",
                                    face="rectangle", background_opacity=0.7)
        legend.SetPosition(1.0 - box[0] - 0.01, 0.02)  # pyvista 0.49 misplaces loc
        legend.SetPosition2(*box)
        plotter.add_text(caption(w), position="upper_left", font_size=11, color="white",
                         shadow=True)
        return np.asarray(plotter.screenshot(None, return_img=True))[..., :3]
    finally:
        plotter.close()


def write_gallery(detection: Detection, cloud: Cloud, folder: Path, /, *,
                  size: tuple[int, int] = (1200, 900), point_size: float = 4.0) -> list[Path]:
    """Write ``folder/window_<id>.png`` for every window; returns the files written.

    The folder is made if needed; files of the same names are replaced, nothing else
    in it is touched.
    """
    import cv2

    from glasscore.io import atomic_path

    pv = import_pyvista()
    prefer_headless_backend()
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ViewerError(f"cannot make --gallery folder {folder}: {exc}") from None
    written = []
    for w in detection.windows:
        img = _render(pv, w, cloud, scanner=detection.scanner, size=size,
                      point_size=point_size)
        path = folder / f"window_{w.id:03d}.png"
        with atomic_path(path) as tmp:
            if not cv2.imwrite(str(tmp), np.ascontiguousarray(img[..., ::-1])):
                raise ViewerError(f"cannot write {path}")
        written.append(path)
    return written
