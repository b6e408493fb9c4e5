"""The 3D scene: cloud, panes, labels, scanner, candidate frustums and truth in PyVista.

PyVista is imported when a scene is built, never at module import. Everything is drawn
relative to the scanner (``origin``) so national-grid coordinates keep their precision
in VTK's float32 buffers; :class:`Scene.to_local` converts input coordinates.
"""

from __future__ import annotations

import ctypes.util
import logging
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .data import Cloud, Detection, TruthRegion, ViewerError, pixel_to_direction, sample_polygon
from .export import IFC_KEY, IFC_KEY_TEXT, write_windows_ifc
from .framing import (
    Framing,
    RoomView,
    StreetView,
    classify_frame,
    room_view,
    scanner_view_targets,
    street_view,
)

log = logging.getLogger(__name__)

#: Window colours (RGB 0..1), cycled by window id; saturated so they stand out from grey.
WINDOW_COLOURS: tuple[tuple[float, float, float], ...] = (
    (0.12, 0.47, 0.71), (1.00, 0.50, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16),
    (0.09, 0.75, 0.81), (0.74, 0.74, 0.13), (0.58, 0.40, 0.74), (0.55, 0.34, 0.29),
)
#: Colours by kind (RGB 0..1): panes and their points; the legend lists those drawn.
KIND_COLOURS: dict[str, tuple[float, float, float]] = {
    "glass": (0.10, 0.62, 1.00), "mirror": (0.60, 0.40, 1.00), "opening": (1.00, 0.85, 0.10),
}
OTHER_KIND = (1.0, 1.0, 1.0)
#: The gallery's points behind a pane (what was seen through it).
BEHIND_COLOUR = (0.95, 0.80, 0.30)
BACKGROUND = (0.12, 0.13, 0.15)
OTHER_POINTS = (0.62, 0.62, 0.62)
TRUTH_COLOUR = (1.0, 0.0, 1.0)
OPENING_COLOUR = (1.0, 0.75, 0.8)
SCANNER_COLOUR = (1.0, 0.84, 0.0)
#: A multi-station run's stations, and a mobile run's path.
STATION_COLOUR = (1.0, 0.45, 0.10)
PATH_COLOUR = (0.30, 1.00, 0.45)
FRUSTUM_COLOUR = (1.0, 1.0, 0.6)
PANE_OPACITY = 0.45

#: Layer name -> (toggle key, description).
LAYER_KEYS: dict[str, tuple[str, str]] = {
    "cloud": ("c", "cloud"),
    "panes": ("g", "glass panes"),
    "labels": ("i", "ids / scores"),
    "scanner": ("o", "scanner"),
    "frustums": ("x", "candidate frustums"),
    "truth": ("h", "truth rectangles"),
    "stations": ("m", "stations / path"),
    "legend": ("k", "legend"),
}
#: ``auto`` is ``room`` or ``street``, as :func:`~.framing.classify_frame` finds the scan.
CAMERAS = ("auto", "room", "street", "iso", "top", "scanner")
DEFAULT_CAMERA = "auto"
#: The scanner's sphere at most this big: the room camera stands just behind it.
SCANNER_RADIUS_M = 0.03


def kind_colour(kind: str, /) -> tuple[float, float, float]:
    """Colour of a window of ``kind`` (glass, mirror, opening), RGB in 0..1."""
    return KIND_COLOURS.get(kind, OTHER_KIND)


def window_colour(window_id: int, /) -> tuple[float, float, float]:
    """Colour of window ``window_id`` (>= 1), RGB in 0..1."""
    return WINDOW_COLOURS[(int(window_id) - 1) % len(WINDOW_COLOURS)]


def import_pyvista() -> Any:
    """Import PyVista or raise :class:`ViewerError` naming the extra to install."""
    try:
        import pyvista
    except ImportError as exc:
        raise ViewerError(f"the viewer needs PyVista ({exc}); install it with "
                          "'pip install glasscore[viewer]'") from None
    return pyvista


def prefer_headless_backend() -> None:
    """Pick VTK's EGL window for off-screen rendering when there is no X display.

    VTK wheels (>= 9.4) try X, then EGL, then OSMesa, and warn on stderr when X fails.
    Without ``DISPLAY`` and with ``libEGL`` present, select EGL up front. A value the
    user set in ``VTK_DEFAULT_OPENGL_WINDOW`` is kept.
    """
    if (sys.platform.startswith("linux") and not os.environ.get("DISPLAY")
            and "VTK_DEFAULT_OPENGL_WINDOW" not in os.environ
            and ctypes.util.find_library("EGL")):
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"


@dataclass
class Scene:
    """A built plotter and its actors, grouped by layer.

    Attributes
    ----------
    plotter : pyvista.Plotter
    origin : ndarray of shape (3,), metres
        Input coordinates of the scene's local origin (the scanner).
    layers : dict of str to list of actors
        Keys of :data:`LAYER_KEYS`.
    """

    plotter: Any
    origin: NDArray[np.float64]
    detection: Detection
    layers: dict[str, list[Any]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    #: The camera the scene was built for (``auto`` resolved to ``room`` or ``street``).
    camera: str = DEFAULT_CAMERA
    room: RoomView | None = None
    street: StreetView | None = None
    #: Room or street, and the measures that decided it.
    framing: Framing | None = None
    #: (layer, text, colour) of everything that may be listed in the legend; only the
    #: entries whose layer is shown are.
    legend_items: list[tuple[str, str, tuple[float, float, float]]] = field(
        default_factory=list)
    #: The text actor of the last message (:meth:`show_status`), or None.
    status: Any = None
    #: The messages shown so far, oldest first.
    messages: list[str] = field(default_factory=list)

    def legend_entries(self) -> list[tuple[str, tuple[float, float, float]]]:
        """The legend as it stands: the entries of the layers that are shown."""
        return [(text, colour) for layer, text, colour in self.legend_items
                if self.is_visible(layer)]

    def refresh_legend(self) -> None:
        """Redraw the legend with :meth:`legend_entries` (none: no legend)."""
        shown = not self.layers["legend"] or self.is_visible("legend")
        for actor in self.layers["legend"]:
            self.plotter.remove_actor(actor)
        self.layers["legend"] = []
        entries = self.legend_entries()
        if not entries:
            return
        box = (0.30, min(0.035 * len(entries), 0.6))
        actor = self.plotter.add_legend([list(e) for e in entries], bcolor=(0.05, 0.05, 0.05),
                                        size=box, loc="upper right", face="rectangle",
                                        background_opacity=0.7)
        # placed here: pyvista 0.49's loc="upper right" offsets x by the box *height*
        actor.SetPosition(1.0 - box[0] - 0.01, 1.0 - box[1] - 0.05)
        actor.SetPosition2(*box)
        actor.SetVisibility(shown)
        self.layers["legend"].append(actor)

    def to_local(self, points: NDArray[np.float64], /) -> NDArray[np.float64]:
        """Input coordinates -> scene coordinates (shape kept)."""
        return np.asarray(points, dtype=np.float64) - self.origin

    def is_visible(self, layer: str, /) -> bool:
        """True when every actor of ``layer`` is shown (False for an empty layer)."""
        actors = self.layers.get(layer, [])
        return bool(actors) and all(bool(a.GetVisibility()) for a in actors)

    def set_visible(self, layer: str, visible: bool, /) -> None:
        """Show or hide every actor of ``layer``."""
        for actor in self.layers.get(layer, []):
            actor.SetVisibility(bool(visible))

    def show_status(self, text: str, /) -> None:
        """Show ``text`` in the lower right corner (replacing the last one) and re-render."""
        self.messages.append(text)
        if self.status is not None:
            self.plotter.remove_actor(self.status)
        self.status = self.plotter.add_text(text, position="lower_right", font_size=9,
                                            color="white", shadow=True)
        self.plotter.render()

    def toggle(self, layer: str, /) -> None:
        """Flip ``layer``'s visibility, update the legend and re-render."""
        self.set_visible(layer, not self.is_visible(layer))
        if layer != "legend":
            self.refresh_legend()
        self.plotter.render()


def _frustum_lines(detection: Detection, *, lengths: dict[int, float],
                   origin: NDArray[np.float64]) -> dict[int, NDArray[np.float64]]:
    """Per accepted candidate: line segments (2K, 3) in scene coordinates."""
    out: dict[int, NDArray[np.float64]] = {}
    scanner = detection.scanner - origin
    for cand in detection.candidates:
        if not cand.accepted:
            continue
        c0, r0, c1, r1 = cand.bbox_px
        box = np.array([[c0, r0], [c1, r0], [c1, r1], [c0, r1]], dtype=np.float64)
        ring = sample_polygon(box, per_edge=12)
        length = lengths.get(cand.id, lengths.get(0, 10.0))
        far = scanner + length * pixel_to_direction(ring[:, 0], ring[:, 1],
                                                    deg_per_px=detection.deg_per_px,
            deg_el=detection.deg_per_px_el, az0_deg=detection.az0_deg,
            el0_deg=detection.el0_deg)
        corners = scanner + length * pixel_to_direction(box[:, 0], box[:, 1],
                                                        deg_per_px=detection.deg_per_px,
            deg_el=detection.deg_per_px_el, az0_deg=detection.az0_deg,
            el0_deg=detection.el0_deg)
        rays = np.stack([np.broadcast_to(scanner, corners.shape), corners], axis=1)
        rim = np.stack([far[:-1], far[1:]], axis=1)
        out[cand.id] = np.concatenate([rays, rim]).reshape(-1, 3)
    return out


def build_scene(detection: Detection, cloud: Cloud, /, *,
                truth: list[TruthRegion] | None = None, off_screen: bool = False,
                size: tuple[int, int] = (1600, 1000), point_size: float = 3.0,
                show: dict[str, bool] | None = None, camera: str = DEFAULT_CAMERA,
                depth_cue: bool = True) -> Scene:
    """Build the plotter with every layer; ``show`` sets initial visibility per layer.

    Parameters
    ----------
    detection : Detection
        ``windows.json`` contents.
    cloud : Cloud
        Points with window ids, input coordinates.
    truth : list of TruthRegion, optional
        Truth rectangles, drawn as wireframes.
    off_screen : bool
        Render without a window (screenshots).
    size : (int, int)
        Window size in pixels, ``(width, height)``.
    show : dict of str to bool, optional
        Initial visibility by layer name; defaults show all but ``frustums``.
    camera : str
        The camera the scene is meant for (:data:`CAMERAS`). ``auto`` (the default) is
        ``room`` or ``street`` as :func:`~.framing.classify_frame` finds the scan.
        ``room`` also cuts away what stands between it and the windows
        (:class:`~.framing.RoomView`), ``street`` what lies behind the scanner and the
        far returns (:class:`~.framing.StreetView`); the legend lists only what that
        camera shows.
    depth_cue : bool
        Other points lighter near the camera and darker far from it
        (:func:`depth_shaded`), so the room's depth reads in a still picture.

    Returns
    -------
    Scene
    """
    pv = import_pyvista()
    if off_screen:
        prefer_headless_backend()
    if camera not in CAMERAS:
        raise ViewerError(f"unknown camera {camera!r}; expected one of {', '.join(CAMERAS)}")
    visible = {name: name != "frustums" for name in LAYER_KEYS}
    visible.update(show or {})
    origin = detection.scanner.copy()
    plotter = pv.Plotter(off_screen=off_screen, window_size=[int(size[0]), int(size[1])])
    plotter.set_background(BACKGROUND)
    local = np.asarray(cloud.points, dtype=np.float64) - origin
    window_id = cloud.window_id
    framing = classify_frame(local)
    if camera == "auto":
        camera = framing.kind
    scene = Scene(plotter=plotter, origin=origin, detection=detection,
                  layers={name: [] for name in LAYER_KEYS}, notes=list(cloud.notes),
                  camera=camera, framing=framing)
    scene.notes.append(framing.describe())
    view: RoomView | StreetView | None = None
    if camera == "room":
        view = scene.room = room_view(detection, origin=origin)
        cut = "behind the camera or above the windows"
    elif camera == "street":
        view = scene.street = street_view(detection, origin=origin)
        cut = f"behind the scanner or farther than {view.keep_m:.0f} m"
    if view is not None:
        keep = view.keep(local)
        if keep.any() and not keep.all():
            local, window_id = local[keep], window_id[keep]
            scene.notes.append(f"{camera} view: {int((~keep).sum()):,} points {cut} "
                               "left out")
    extent = float(np.linalg.norm(np.ptp(local, axis=0))) if len(local) > 1 else 1.0
    extent = max(extent, 1.0)

    # cloud: grey for other points (darker with distance, a depth cue), each window's
    # points in the colour of its kind
    kinds = {w.id: w.kind for w in detection.windows}
    colours = np.empty((len(local), 3), dtype=np.uint8)
    colours[:] = np.round(np.array(OTHER_POINTS) * 255).astype(np.uint8)
    if depth_cue and len(local) > 1:
        eye = view.position if view is not None else np.zeros(3)
        colours[:] = depth_shaded(np.linalg.norm(local - eye, axis=1))[:, None]
    for wid, kind in kinds.items():
        colours[window_id == wid] = np.round(np.array(kind_colour(kind)) * 255)
    poly = pv.PolyData(local.astype(np.float32))
    poly.point_data["rgb"] = colours
    scene.layers["cloud"].append(plotter.add_mesh(
        poly, scalars="rgb", rgb=True, point_size=point_size, style="points",
        lighting=False, render_points_as_spheres=False, reset_camera=False))
    scene.legend_items.append(("cloud", "other points", OTHER_POINTS))

    # panes and their labels, coloured by kind
    ranges: dict[int, float] = {}
    label_pos, label_text = [], []
    counts: dict[str, int] = {}
    for w in detection.windows:
        corners = scene.to_local(w.corners)
        pane = pv.PolyData(corners, faces=np.array([4, 0, 1, 2, 3]))
        colour = kind_colour(w.kind)
        counts[w.kind] = counts.get(w.kind, 0) + 1
        scene.layers["panes"].append(plotter.add_mesh(
            pane, color=colour, opacity=PANE_OPACITY, lighting=False, show_edges=True,
            edge_color=colour, line_width=2, reset_camera=False))
        top = 0.5 * (corners[2] + corners[3])
        up = top - 0.5 * (corners[0] + corners[1])
        label_pos.append(top + 0.15 * up)
        label_text.append(f"W{w.id} {w.kind} {w.score:.2f}")
        ranges[w.candidate_id] = 1.15 * float(np.linalg.norm(scene.to_local(w.center)))
    for kind in ("glass", "mirror", "opening", *sorted(set(counts) - set(KIND_COLOURS))):
        if counts.get(kind):
            scene.legend_items.append(("panes", f"{kind} ({counts[kind]}): pane and its points",
                                       kind_colour(kind)))
    if label_pos:
        scene.layers["labels"].append(plotter.add_point_labels(
            np.array(label_pos), label_text, font_size=14, text_color="white",
            shape_color=(0.0, 0.0, 0.0), shape_opacity=0.55, show_points=False,
            always_visible=True, reset_camera=False))

    # scanner (none for the scanner-free method: its origin is only a viewpoint)
    radius = min(0.008 * extent, SCANNER_RADIUS_M)
    if not detection.scanner_free:
        scene.layers["scanner"].append(plotter.add_mesh(
            pv.Sphere(radius=radius, center=(0.0, 0.0, 0.0)), color=SCANNER_COLOUR,
            culling="back", reset_camera=False))  # culled: invisible from the scanner camera
        if camera != "scanner":
            scene.legend_items.append(("scanner", "scanner", SCANNER_COLOUR))

    # candidate frustums
    dists = np.linalg.norm(local, axis=1) if len(local) else np.array([10.0])
    ranges.setdefault(0, float(np.median(dists)))
    for cand_id, segs in _frustum_lines(detection, lengths=ranges, origin=origin).items():
        wid = next((w.id for w in detection.windows if w.candidate_id == cand_id), 0)
        colour = window_colour(wid) if wid else FRUSTUM_COLOUR
        scene.layers["frustums"].append(plotter.add_lines(segs, color=colour, width=1))
    if scene.layers["frustums"]:
        scene.legend_items.append(("frustums", "candidate frustums", FRUSTUM_COLOUR))

    # truth rectangles
    for region in truth or []:
        ring = scene.to_local(np.vstack([region.corners, region.corners[:1]]))
        colour = OPENING_COLOUR if region.kind == "opening" else TRUTH_COLOUR
        scene.layers["truth"].append(plotter.add_lines(ring, color=colour, width=3,
                                                       connected=True))
    if truth:
        scene.legend_items.append(("truth", "truth rectangles", TRUTH_COLOUR))
        if any(r.kind == "opening" for r in truth):
            scene.legend_items.append(("truth", "truth openings (not glass)", OPENING_COLOUR))

    # a mobile run's path; a multi-station run's stations
    _add_stations(scene, detection, radius_px=max(3.0 * point_size, 12.0))

    keys = "  ".join([*(f"{key}: {text}" for key, text in LAYER_KEYS.values()),
                      f"{IFC_KEY}: {IFC_KEY_TEXT}"])
    title = f"{len(detection.windows)} window(s), {len(cloud.points):,} points"
    plotter.add_text("\n".join([title, *scene.notes]), position="upper_left", font_size=10,
                     color="white", shadow=True)
    plotter.add_text(f"keys  {keys}", position="lower_left", font_size=9, color="white",
                     shadow=True)
    for layer, (key, _) in LAYER_KEYS.items():
        scene.set_visible(layer, visible.get(layer, True))
        plotter.add_key_event(key, _toggler(scene, layer))
    plotter.add_key_event(IFC_KEY, _ifc_writer(scene))
    scene.refresh_legend()
    scene.set_visible("legend", visible.get("legend", True))
    return scene


def _add_stations(scene: Scene, detection: Detection, *, radius_px: float) -> None:
    """Layer ``stations``: a mobile run's path (a polyline through its slices' positions
    in time order, its start marked), or a marker and label per station of a
    multi-station run. A one-scan run has neither."""
    pv = import_pyvista()
    plotter = scene.plotter
    layer = scene.layers["stations"]
    if detection.mobile:
        path = scene.to_local(detection.trajectory())
        polyline = pv.PolyData(path, lines=np.r_[len(path), np.arange(len(path))])
        layer.append(plotter.add_mesh(polyline, color=PATH_COLOUR,
                                      line_width=4, lighting=False, reset_camera=False))
        layer.append(plotter.add_point_labels(
            path[:1], ["start"], font_size=12, text_color="white", point_color=PATH_COLOUR,
            point_size=radius_px, render_points_as_spheres=True, shape_opacity=0.4,
            always_visible=True, reset_camera=False))
        scene.legend_items.append(("stations", f"sensor path ({len(path)} slices)",
                                   PATH_COLOUR))
        return
    stations = detection.stations()
    if not stations:
        return
    where = scene.to_local(np.array([s.scanner for s in stations]))
    layer.append(plotter.add_points(where, color=STATION_COLOUR, point_size=radius_px,
                                    render_points_as_spheres=True, lighting=False,
                                    reset_camera=False))
    layer.append(plotter.add_point_labels(
        where + np.array([0.0, 0.0, 0.3]), [s.name for s in stations], font_size=12,
        text_color="white", shape_color=(0.0, 0.0, 0.0), shape_opacity=0.55,
        show_points=False, always_visible=True, reset_camera=False))
    scene.legend_items.append(("stations", f"stations ({len(stations)})", STATION_COLOUR))


#: Depth cue: the grey of the nearest points, and of the farthest (0..255). Eye-dome
#: lighting was tried and dropped: on a coarse real scan (0.7 degree between rays) it
#: shades each isolated point as an edge, and the walls turn almost black.
NEAR_GREY, FAR_GREY = 215, 70


def depth_shaded(distance: NDArray[np.float64], /) -> NDArray[np.uint8]:
    """A grey level per point, lighter near the camera and darker far from it, spread
    over the 5th to 95th percentile of the distances."""
    lo, hi = np.percentile(distance, [5, 95])
    t = np.clip((distance - lo) / max(float(hi - lo), 1e-9), 0.0, 1.0)
    return np.round(NEAR_GREY + (FAR_GREY - NEAR_GREY) * np.sqrt(t)).astype(np.uint8)


def _ifc_writer(scene: Scene) -> Callable[[], None]:
    """Key :data:`~.export.IFC_KEY`: write the viewed folder's ``windows.ifc`` (never
    over an existing one) and say on screen, and in the log, what happened."""
    def write() -> None:
        outcome = write_windows_ifc(scene.detection.path.parent)
        (log.warning if outcome.status == "error" else log.info)("%s", outcome.message)
        scene.show_status(outcome.message)
    return write


def _toggler(scene: Scene, layer: str) -> Callable[[], None]:
    def toggle() -> None:
        scene.toggle(layer)
    return toggle


def set_camera(scene: Scene, /, *, camera: str = DEFAULT_CAMERA,
               position: NDArray[np.float64] | None = None,
               focal_point: NDArray[np.float64] | None = None,
               up: NDArray[np.float64] | None = None) -> None:
    """Place the camera.

    Parameters
    ----------
    camera : {"auto", "room", "street", "iso", "top", "scanner"}
        ``auto``: ``room`` or ``street``, the one the scene was built for (else as
        :func:`~.framing.classify_frame` finds the scan); ``room``: from just behind
        the scanner towards the wall with the most windows, with what stands in between
        cut away (:class:`~.framing.RoomView`); ``street``: from the scanner towards the
        facade with the most windows (:class:`~.framing.StreetView`); ``iso``: isometric
        over the whole scene; ``top``: looking down; ``scanner``: from the scanner
        towards the windows (or the cloud's centre when there are none).
    position, focal_point, up : ndarray of shape (3,), optional
        Explicit camera in input coordinates; overrides ``camera`` when ``position`` and
        ``focal_point`` are given. ``up`` defaults to +z.
    """
    pl = scene.plotter
    up_v = np.asarray(up if up is not None else (0.0, 0.0, 1.0), dtype=np.float64)
    if position is not None and focal_point is not None:
        pl.camera_position = [tuple(scene.to_local(position)),
                              tuple(scene.to_local(focal_point)), tuple(up_v)]
        pl.reset_camera_clipping_range()
        return
    if camera == "auto":
        camera = scene.camera if scene.camera in ("room", "street") else (
            scene.framing.kind if scene.framing is not None else "room")
    if camera in ("room", "street"):
        framed: RoomView | StreetView = (
            scene.room or room_view(scene.detection, origin=scene.origin) if camera == "room"
            else scene.street or street_view(scene.detection, origin=scene.origin))
        pl.camera_position = [tuple(framed.position), tuple(framed.focal_point),
                              tuple(up_v)]
        pl.camera.view_angle = framed.view_angle
    elif camera == "iso":
        pl.view_isometric()
    elif camera == "top":
        pl.view_xy()
    elif camera == "scanner":
        pts = scanner_view_targets(scene.detection, origin=scene.origin)
        focus = pts.mean(axis=0)
        if np.linalg.norm(focus) < 1e-9:
            focus = np.array([1.0, 0.0, 0.0])
        view = focus / np.linalg.norm(focus)
        dirs = pts / np.maximum(np.linalg.norm(pts, axis=1, keepdims=True), 1e-12)
        half = float(np.degrees(np.arccos(np.clip(dirs @ view, -1.0, 1.0))).max())
        if abs(view @ up_v) > 0.99:
            up_v = np.array([0.0, 1.0, 0.0])
        pl.camera_position = [(0.0, 0.0, 0.0), tuple(focus), tuple(up_v)]
        pl.camera.view_angle = float(np.clip(2.6 * half + 10.0, 30.0, 120.0))
    else:
        raise ViewerError(f"unknown camera {camera!r}; expected one of {', '.join(CAMERAS)}")
    pl.reset_camera_clipping_range()


def world_to_pixel(scene: Scene, points: NDArray[np.float64], /) -> NDArray[np.float64]:
    """Image ``(col, row)`` (row 0 at the top) of input-coordinate points after a render.

    Returns
    -------
    ndarray of shape (N, 2), pixels
    """
    from vtkmodules.vtkRenderingCore import vtkCoordinate

    renderer = scene.plotter.renderer
    height = scene.plotter.window_size[1]
    coord = vtkCoordinate()
    coord.SetCoordinateSystemToWorld()
    out = []
    for p in np.atleast_2d(scene.to_local(points)):
        coord.SetValue(*map(float, p))
        x, y = coord.GetComputedDoubleDisplayValue(renderer)
        out.append((x, height - 1 - y))
    return np.array(out, dtype=np.float64)


def screenshot(scene: Scene, /) -> NDArray[np.uint8]:
    """Render and return the image, shape (H, W, 3) uint8, row 0 at the top."""
    return np.asarray(scene.plotter.screenshot(None, return_img=True))[..., :3]
