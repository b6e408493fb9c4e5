"""``glasscore view``: the command-line front-end of the viewer.

Registered through the ``glasscore.commands`` entry point (``register_command``); also
runnable as ``python -m glasscore.viewer``. Heavy imports (PyVista, matplotlib) happen only
inside :func:`run_view`.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from glasscore.errors import GlassError

from .data import (
    DEFAULT_MAX_POINTS,
    ViewerError,
    find_cloud_file,
    find_images,
    load_cloud,
    read_detection,
    read_truth,
)

if TYPE_CHECKING:
    from .scene import Scene

log = logging.getLogger(__name__)

_LAYERS = ("cloud", "panes", "labels", "scanner", "frustums", "truth", "stations", "legend")
_CAMERAS = ("auto", "room", "street", "iso", "top", "scanner")

DESCRIPTION = """\
Show what 'glasscore detect' found, and why: the cloud (window points in the colour of
their kind, the rest grey, shaded by depth), each window as a translucent pane with its
id, kind and score, the scanner, optionally the candidates' frustums and the truth
rectangles, and the stations of a multi-station run or the path of a mobile one. Keys
toggle layers: c cloud, g panes, i labels, o scanner, x frustums, h truth, m stations or
path, k legend; I (shift+i) writes OUT_DIR/windows.ifc (the IFC4 model 'glasscore
detect --ifc' writes; needs glasscore[ifc]) if it has none, never over one. --screenshot
renders off screen to a PNG; --gallery writes a close-up of each window; --pipeline draws
the method's 2D stages. Apart from key I, the output folder is only read."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``view`` options to ``parser``."""
    parser.add_argument("out_dir", type=Path, metavar="OUT_DIR",
                        help="folder written by 'glasscore detect --out'")
    parser.add_argument("--scan", type=Path, metavar="SCAN",
                        help="cloud to show instead of OUT_DIR/<stem>_glass.las|.ply")
    parser.add_argument("--truth", type=Path, metavar="TRUTH_DIR",
                        help="folder with regions.json (or its parent scene folder)")
    parser.add_argument("--screenshot", type=Path, metavar="FILE",
                        help="render off screen to this PNG instead of opening a window")
    parser.add_argument("--pipeline", type=Path, metavar="FILE",
                        help="write the four 2D stages to this PNG")
    parser.add_argument("--crop", action="store_true",
                        help="zoom the pipeline panels to the candidates and truth")
    parser.add_argument("--camera", choices=_CAMERAS, default="auto",
                        help="camera preset (default: auto, room or street as the scan is "
                             "found to be; room: from behind the scanner towards the wall "
                             "with the most windows, the ceiling and what stands behind the "
                             "scanner cut away; street: from the scanner towards the facade "
                             "with the most windows, what lies behind it and the far returns "
                             "left out)")
    parser.add_argument("--gallery", type=Path, metavar="DIR",
                        help="write one close-up per window into DIR (window_<id>.png): "
                             "the pane, its points, what lies behind it, its evidence")
    parser.add_argument("--camera-position", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="explicit camera position, input coordinates")
    parser.add_argument("--focal-point", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="explicit focal point, input coordinates")
    parser.add_argument("--view-up", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="camera up vector (default: 0 0 1)")
    parser.add_argument("--size", type=_positive_int, nargs=2, metavar=("W", "H"),
                        default=[1600, 1000], help="window / screenshot size (default 1600 1000)")
    parser.add_argument("--max-points", type=_positive_int, default=DEFAULT_MAX_POINTS,
                        metavar="N", help="draw a uniform seeded subsample above N points "
                        f"(default {DEFAULT_MAX_POINTS:,})")
    parser.add_argument("--seed", type=int, default=0, help="subsample seed (default 0)")
    parser.add_argument("--point-size", type=float, default=4.0,
                        help="point size, pixels (default 4)")
    parser.add_argument("--frustums", action="store_true",
                        help="show the candidate frustums at start (key x toggles)")
    parser.add_argument("--hide", action="append", choices=_LAYERS, default=[],
                        metavar="LAYER", help=f"hide a layer at start ({', '.join(_LAYERS)})")


def register_command(subparsers: argparse._SubParsersAction, /) -> None:
    """Add the ``view`` subcommand to the ``glasscore`` CLI (entry point hook)."""
    parser = subparsers.add_parser("view", help="look at a detection in 3D (PyVista)",
                                   description=DESCRIPTION,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    parser.set_defaults(func=run_view)


def _has_display() -> bool:
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _check_writable(path: Path, what: str) -> None:
    if not path.parent.is_dir():
        raise ViewerError(f"cannot write {what} {path}: folder {path.parent} does not exist")


def _view(args: argparse.Namespace) -> None:
    out_dir: Path = args.out_dir
    detection = read_detection(out_dir)
    truth = read_truth(args.truth) if args.truth is not None else None
    if (args.camera_position is None) != (args.focal_point is None):
        raise ViewerError("--camera-position and --focal-point go together; give both")
    if args.pipeline is not None:
        _check_writable(args.pipeline, "pipeline figure")
        find_images(out_dir)
    want_3d = args.screenshot is not None or (args.pipeline is None and args.gallery is None)
    if args.gallery is not None and args.gallery.exists() and not args.gallery.is_dir():
        raise ViewerError(f"--gallery {args.gallery} exists and is not a folder")
    if args.screenshot is not None:
        _check_writable(args.screenshot, "screenshot")
    elif want_3d and not _has_display():
        raise ViewerError("no display for an interactive window (DISPLAY is not set); use "
                          "--screenshot FILE, or run under 'xvfb-run'")

    if args.pipeline is not None:
        from .pipeline import pipeline_figure, save_figure

        fig = pipeline_figure(out_dir, detection, truth=truth, crop=args.crop)
        save_figure(fig, args.pipeline)
        log.info("wrote %s", args.pipeline)
    if not want_3d and args.gallery is None:
        return

    from .scene import build_scene, import_pyvista, set_camera

    import_pyvista()  # fail on a missing extra before reading a large cloud
    cloud_path = args.scan if args.scan is not None else find_cloud_file(
        out_dir, source=detection.source)
    cloud = load_cloud(cloud_path, detection=detection, max_points=args.max_points,
                       seed=args.seed)
    if args.gallery is not None:
        from .gallery import write_gallery

        written = write_gallery(detection, cloud, args.gallery, size=(1200, 900),
                                point_size=args.point_size)
        log.info("wrote %d close-ups into %s", len(written), args.gallery)
    if not want_3d:
        return
    show = {layer: False for layer in args.hide}
    if args.frustums and "frustums" not in args.hide:
        show["frustums"] = True
    off_screen = args.screenshot is not None
    scene = build_scene(detection, cloud, truth=truth, off_screen=off_screen,
                        size=(args.size[0], args.size[1]), point_size=args.point_size,
                        show=show, camera=args.camera)
    try:
        set_camera(scene, camera=args.camera,
                   position=None if args.camera_position is None
                   else np.asarray(args.camera_position),
                   focal_point=None if args.focal_point is None
                   else np.asarray(args.focal_point),
                   up=None if args.view_up is None else np.asarray(args.view_up))
        if off_screen:
            _write_screenshot(scene, args.screenshot)
            log.info("wrote %s", args.screenshot)
        else:
            scene.plotter.show(title=f"glasscore view - {out_dir}")
    finally:
        scene.plotter.close()


def _write_screenshot(scene: Scene, path: Path) -> None:
    import cv2

    from glasscore.io import atomic_path

    from .scene import screenshot

    img = screenshot(scene)
    with atomic_path(path) as tmp:  # removed again if imwrite fails
        if not cv2.imwrite(str(tmp), np.ascontiguousarray(img[..., ::-1])):
            raise ViewerError(f"cannot write screenshot {path}")


def run_view(args: argparse.Namespace, /) -> int:
    """Run ``glasscore view``; returns the exit status (0 ok, 2 user error)."""
    try:
        _view(args)
    except (GlassError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m glasscore.viewer OUT_DIR ...``: the same as ``glasscore view``."""
    parser = argparse.ArgumentParser(prog="glasscore view", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, format="glasscore view: %(message)s")
    return run_view(parser.parse_args(argv))
