"""``glasscore ifc add``: the detected windows added to an existing IFC model, each in the
wall that holds it.

For each window of ``windows.json``, in the model's world frame (metres; see
:mod:`glasscore.io.ifc_model` for the map conversion and units):

1. **Already in the model?** An ``IfcWindow``, ``IfcDoor``, ``IfcOpeningElement`` or
   ``IfcCovering`` whose built shape, seen in the detection's own frame (along its width
   edge, its height edge and its normal), has its centre within
   :data:`SAME_IN_PLANE_M` of the detection's centre in the pane's plane and within
   :data:`SAME_DEPTH_M` across it (a model's window may sit anywhere in the wall's depth,
   the scan sees the glass), and a width and height each within
   ``max(SAME_SIZE_M, SAME_SIZE_SHARE * detection's)`` of the detection's (a model's
   window includes its frame, the scan measures the pane) is the same window: nothing is
   added. So adding the same detections twice adds them once.
2. **In a wall?** Each ``IfcWall`` (``IfcWallStandardCase`` included) and
   ``IfcCurtainWall`` is a box in its own frame (:class:`glasscore.io.ifc_model.ElementBox`:
   the normal of its dominant face, horizontal along it, up). A window lies in a wall
   when its normal is within :data:`WALL_ANGLE_DEG` of the wall's (either side), its
   centre within the wall's half thickness plus :data:`WALL_MARGIN_M` of the wall's
   middle plane (a pane sits in the wall or up to a reveal's depth in front of either
   face) and inside the wall's length and height. Of several, the nearest wall holds it.
3. **What is added:**

   ``glass`` in a wall
       An ``IfcOpeningElement`` (``OPENING``) of the pane's width and height right
       through the wall (its thickness plus 5 cm on each side), voiding that wall
       (``IfcRelVoidsElement``), and an ``IfcWindow`` filling it
       (``IfcRelFillsElement``) in the wall's storey: the same element as
       ``windows.ifc`` writes (pane solid, ``Glasscore_Detection``,
       ``Qto_WindowBaseQuantities``).
   ``opening`` in a wall
       Only the opening element voiding the wall.
   ``mirror`` in a wall
       An ``IfcCovering`` (``USERDEFINED``, ``MIRROR``) in the wall's storey, covering
       that wall (``IfcRelCoversBldgElements``).
   not in any wall
       The element as ``windows.ifc`` writes it, in the storey whose elevation is the
       highest at or below the window's bottom (else the lowest): an ``IfcWindow`` or
       ``IfcCovering`` on its own, an opening voiding a shapeless wall of its own (IFC4
       has no opening without the element it voids).

The model's other entities are left as they are; the input file is never changed.
"""

from __future__ import annotations

import logging
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import InputFileError, OutputError
from glasscore.io.ifc import PANE_THICKNESS_M, detection_pset, pane_frame
from glasscore.io.ifc_model import ElementBox, ModelFrame, element_boxes, model_frame, open_model
from glasscore.result import WINDOWS_FORMAT, Window

__all__ = ["EXISTING_CLASSES", "OPENING_MARGIN_M", "SAME_DEPTH_M", "SAME_IN_PLANE_M",
           "SAME_SIZE_M", "SAME_SIZE_SHARE", "WALL_ANGLE_DEG", "WALL_CLASSES",
           "WALL_MARGIN_M", "AddReport", "add_to_model", "add_windows", "read_windows"]

log = logging.getLogger(__name__)

#: The classes a window can lie in.
WALL_CLASSES = ("IfcWall", "IfcCurtainWall")
#: The classes that may already stand where a window is detected.
EXISTING_CLASSES = ("IfcWindow", "IfcDoor", "IfcOpeningElement", "IfcCovering")
#: How far in front of (or behind) a wall's face a pane still lies in it, metres.
WALL_MARGIN_M = 0.3
#: Largest angle between a window's normal and its wall's, degrees (either side).
WALL_ANGLE_DEG = 25.0
#: Inside a wall's length and height, with this tolerance, metres.
WALL_EDGE_M = 0.05
#: An existing element is the same window: centres this close in the pane's plane, m,
SAME_IN_PLANE_M = 0.3
#: and this close across it, m,
SAME_DEPTH_M = 0.5
#: and width and height each within the larger of this, m,
SAME_SIZE_M = 0.2
#: and this share of the detection's.
SAME_SIZE_SHARE = 0.25
#: How far an opening reaches beyond each face of its wall, metres.
OPENING_MARGIN_M = 0.05


@dataclass
class AddReport:
    """What :func:`add_windows` did, by window id.

    Attributes
    ----------
    added : list of (int, str, str or None)
        Window id, the new element's class and the wall it lies in (its name, else
        GlobalId), None when in no wall.
    existing : list of (int, str)
        Window id and the existing element it is (class, name or GlobalId).
    georeferenced : bool
        Whether the model's map conversion placed the windows.
    """

    added: list[tuple[int, str, str | None]] = field(default_factory=list)
    existing: list[tuple[int, str]] = field(default_factory=list)
    georeferenced: bool = False

    @property
    def free(self) -> list[int]:
        """Ids of the added windows that lie in no wall."""
        return [wid for wid, _, wall in self.added if wall is None]


def _label(e: Any) -> str:
    return f"{e.is_a()} {e.Name!r}" if e.Name else f"{e.is_a()} {e.GlobalId}"


def read_windows(out_dir: str | os.PathLike[str], /) -> list[Window]:
    """The windows of ``out_dir/windows.json`` (a ``glasscore detect`` output folder).

    Raises
    ------
    InputFileError
        If the folder or its ``windows.json`` is missing, or it is not a
        ``glasscore.windows/1`` document.
    """
    import json

    d = Path(out_dir)
    wj = d / "windows.json" if d.is_dir() else d
    if not wj.is_file():
        raise InputFileError(f"{d}: no windows.json (expected a folder written by "
                             "'glasscore detect --out')")
    try:
        doc = json.loads(wj.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(f"{wj}: cannot read as JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != WINDOWS_FORMAT:
        raise InputFileError(f"{wj}: expected a {WINDOWS_FORMAT!r} document")
    try:
        return [Window.from_json(w) for w in doc.get("windows", [])]
    except (KeyError, TypeError, ValueError) as exc:
        raise InputFileError(f"{wj}: malformed window entry ({exc!r})") from None


@dataclass(frozen=True)
class _Pane:
    """A window in the model's world frame, metres."""

    window: Window
    frame: NDArray[np.float64]  # 4 x 4: x width edge, y into the wall, z height edge
    width: float
    height: float

    @property
    def centre(self) -> NDArray[np.float64]:
        return self.frame[:3, 3]

    @property
    def normal(self) -> NDArray[np.float64]:
        return -self.frame[:3, 1]


def _pane(w: Window, mf: ModelFrame) -> _Pane:
    moved = Window(id=w.id, candidate_id=w.candidate_id, score=w.score, kind=w.kind,
                   corners=mf.model_points(w.corners), center=mf.model_points(w.center)[0],
                   normal=mf.model_direction(w.normal), width_m=w.width_m,
                   height_m=w.height_m, n_points=w.n_points)
    frame, width, height = pane_frame(moved)
    return _Pane(w, frame, width, height)


def _same(p: _Pane, box: ElementBox) -> bool:
    axes = p.frame[:3, :3]  # columns x (width), y (depth), z (height)
    s = (box.vertices - p.centre) @ axes
    lo, hi = s.min(axis=0), s.max(axis=0)
    mid, size = 0.5 * (lo + hi), hi - lo
    if np.hypot(mid[0], mid[2]) > SAME_IN_PLANE_M or abs(mid[1]) > SAME_DEPTH_M:
        return False
    return all(abs(size[k] - want) <= max(SAME_SIZE_M, SAME_SIZE_SHARE * want)
               for k, want in ((0, p.width), (2, p.height)))


def _wall_of(p: _Pane, walls: Sequence[ElementBox]) -> ElementBox | None:
    best: tuple[float, ElementBox] | None = None
    cos_max = np.cos(np.radians(WALL_ANGLE_DEG))
    for wall in walls:
        if abs(float(np.dot(p.normal, wall.normal))) < cos_max:
            continue
        du, dv, dn = wall.local(p.centre)[0]
        half = 0.5 * wall.size
        if abs(du) > half[0] + WALL_EDGE_M or abs(dv) > half[1] + WALL_EDGE_M:
            continue
        gap = abs(dn) - half[2]  # < 0: inside the wall
        if gap > WALL_MARGIN_M:
            continue
        if best is None or gap < best[0]:
            best = (gap, wall)
    return None if best is None else best[1]


def add_windows(f: Any, windows: Sequence[Window], /) -> AddReport:
    """Add ``windows`` (input frame, metres) to the model ``f`` in place (module
    docstring); returns what was done.

    Raises
    ------
    InputFileError
        If the model has no wall (``IfcWall``, ``IfcCurtainWall``) with a shape, or no
        spatial structure (storey, building or site) to hold new elements.
    """
    import ifcopenshell.util.element

    mf = model_frame(f)
    wall_elements = [e for c in WALL_CLASSES for e in f.by_type(c)]
    walls = element_boxes(f, wall_elements)
    if not walls:
        raise InputFileError("the model has no walls with a shape (IfcWall, "
                             "IfcWallStandardCase, IfcCurtainWall): there is nothing to put "
                             "the windows in")
    existing = element_boxes(f, [e for c in EXISTING_CLASSES for e in f.by_type(c)])
    body = _body_context(f)
    report = AddReport(georeferenced=mf.georeferenced)
    for w in windows:
        if w.kind not in ("glass", "opening", "mirror"):
            raise InputFileError(f"window {w.id}: kind {w.kind!r} is not glass, opening or "
                                 "mirror")
        p = _pane(w, mf)
        same = next((b for b in existing if _same(p, b)), None)
        if same is not None:
            report.existing.append((w.id, _label(same.element)))
            continue
        wall = _wall_of(p, walls)
        container = (ifcopenshell.util.element.get_container(wall.element)
                     if wall is not None else None) or _storey_for(f, p, mf)
        new = _add_one(f, p, mf, body, wall, container)
        report.added.append((w.id, new.is_a(), None if wall is None else _label(wall.element)))
        # a second detection of the same window in this run is not added twice
        existing.extend(element_boxes(f, [new]))
    return report


def _storey_for(f: Any, p: _Pane, mf: ModelFrame) -> Any:
    """The storey a free window goes into: the highest at or below its bottom, else the
    lowest; without storeys the building, else the site."""
    import ifcopenshell.util.placement

    storeys = f.by_type("IfcBuildingStorey")
    if storeys:
        levels = [(float(ifcopenshell.util.placement.get_storey_elevation(s)) * mf.unit_m, s)
                  for s in storeys]
        bottom = float(p.centre[2]) - 0.5 * p.height
        below = [t for t in levels if t[0] <= bottom + 0.01]
        return max(below, key=lambda t: t[0])[1] if below else min(levels,
                                                                    key=lambda t: t[0])[1]
    for cls in ("IfcBuilding", "IfcSite"):
        found = f.by_type(cls)
        if found:
            return found[0]
    raise InputFileError("the model has no storey, building or site to hold the windows")


def _body_context(f: Any) -> Any:
    import ifcopenshell.api.context
    import ifcopenshell.util.representation

    ctx = ifcopenshell.util.representation.get_context(f, "Model", "Body", "MODEL_VIEW")
    if ctx is not None:
        return ctx
    model = ifcopenshell.util.representation.get_context(f, "Model")
    if model is None:
        model = ifcopenshell.api.context.add_context(f, context_type="Model")
    return ifcopenshell.api.context.add_context(f, context_type="Model",
                                                context_identifier="Body",
                                                target_view="MODEL_VIEW", parent=model)


def _box_shape(f: Any, body: Any, *, width: float, height: float, y0: float,
               depth: float) -> Any:
    """A rectangle of ``width`` x ``height`` in the element's x/z plane, centred on its
    origin, swept along its y from ``y0`` by ``depth`` (all in the model's units)."""
    profile = f.createIfcRectangleProfileDef(
        "AREA", None, f.createIfcAxis2Placement2D(f.createIfcCartesianPoint((0.0, 0.0))),
        float(width), float(height))
    position = f.createIfcAxis2Placement3D(f.createIfcCartesianPoint((0.0, float(y0), 0.0)),
                                           f.createIfcDirection((0.0, 1.0, 0.0)),
                                           f.createIfcDirection((1.0, 0.0, 0.0)))
    solid = f.createIfcExtrudedAreaSolid(profile, position,
                                         f.createIfcDirection((0.0, 0.0, 1.0)), float(depth))
    return f.createIfcShapeRepresentation(body, "Body", "SweptSolid", [solid])


def _add_one(f: Any, p: _Pane, mf: ModelFrame, body: Any, wall: ElementBox | None,
             container: Any) -> Any:
    """The new element of one pane (module docstring), returned."""
    import ifcopenshell.api.feature
    import ifcopenshell.api.geometry
    import ifcopenshell.api.pset
    import ifcopenshell.api.root
    import ifcopenshell.api.spatial
    import ifcopenshell.guid

    api = ifcopenshell.api
    w, k = p.window, 1.0 / mf.unit_m
    label = f"{w.kind} {w.id}"
    element: Any = None
    if w.kind in ("opening", "glass") and (wall is not None or w.kind == "opening"):
        if wall is not None:
            host = wall.element
            # through the wall: the wall's faces as seen along the pane's y axis
            y = p.frame[:3, 1]
            cos = max(abs(float(np.dot(y, wall.normal))), 0.5)
            mid = float(np.dot(wall.centre - p.centre, y))
            half = 0.5 * float(wall.size[2]) / cos + OPENING_MARGIN_M
            y0, depth = mid - half, 2 * half
        else:
            y0, depth = -OPENING_MARGIN_M, 2 * OPENING_MARGIN_M + PANE_THICKNESS_M
            host = api.root.create_entity(f, ifc_class="IfcWall",
                                          name=f"wall of opening {w.id}",
                                          predefined_type="NOTDEFINED")
            host.Description = ("the wall the opening was found in; its extent was not "
                                "measured, so it has no shape")
            api.spatial.assign_container(f, products=[host], relating_structure=container)
            api.geometry.edit_object_placement(f, product=host, matrix=p.frame.copy())
        opening = api.root.create_entity(f, ifc_class="IfcOpeningElement",
                                         name=f"opening of {label}" if w.kind == "glass"
                                         else label, predefined_type="OPENING")
        opening.Tag = str(w.id)
        api.geometry.edit_object_placement(f, product=opening, matrix=p.frame.copy())
        api.geometry.assign_representation(
            f, product=opening, representation=_box_shape(
                f, body, width=p.width * k, height=p.height * k, y0=y0 * k, depth=depth * k))
        api.feature.add_feature(f, feature=opening, element=host)
        if w.kind == "opening":
            opening.Description = f"glasscore opening, id {w.id} in windows.json"
            detection_pset(f, opening, w, seen_from=None)
            return opening
        element = api.root.create_entity(f, ifc_class="IfcWindow", name=f"window {w.id}",
                                         predefined_type="NOTDEFINED")
        api.feature.add_filling(f, opening=opening, element=element)
    elif w.kind == "glass":
        element = api.root.create_entity(f, ifc_class="IfcWindow", name=f"window {w.id}",
                                         predefined_type="NOTDEFINED")
    else:
        element = api.root.create_entity(f, ifc_class="IfcCovering", name=label,
                                         predefined_type="USERDEFINED")
        element.ObjectType = "MIRROR"
        if wall is not None:
            f.createIfcRelCoversBldgElements(ifcopenshell.guid.new(), None, None, None,
                                             wall.element, [element])
    if element.is_a("IfcWindow"):
        element.OverallWidth, element.OverallHeight = p.width * k, p.height * k
    element.Tag = str(w.id)
    element.Description = f"glasscore {w.kind}, id {w.id} in windows.json"
    api.spatial.assign_container(f, products=[element], relating_structure=container)
    api.geometry.edit_object_placement(f, product=element, matrix=p.frame.copy())
    api.geometry.assign_representation(
        f, product=element, representation=_box_shape(
            f, body, width=p.width * k, height=p.height * k, y0=0.0,
            depth=PANE_THICKNESS_M * k))
    detection_pset(f, element, w, seen_from=None)
    if element.is_a("IfcWindow"):
        qto = api.pset.add_qto(f, product=element, name="Qto_WindowBaseQuantities")
        api.pset.edit_qto(f, qto=qto, properties={"Width": p.width * k,
                                                  "Height": p.height * k,
                                                  "Area": p.width * p.height * k * k})
    return element


def add_to_model(model_path: str | os.PathLike[str], out_dir: str | os.PathLike[str],
                 out: str | os.PathLike[str], /, *, overwrite: bool = False) -> AddReport:
    """Read ``model_path``, add the windows of ``out_dir``'s ``windows.json`` and write
    the result to ``out`` (a temporary file beside it, renamed when complete: an error
    leaves nothing). The input model is only read.

    Raises
    ------
    OutputError
        If ``out`` is the input, exists without ``overwrite``, or its folder is missing.
    InputFileError
        For a model or a detection folder that cannot be used (:func:`read_windows`,
        :func:`glasscore.io.ifc_model.open_model`, :func:`add_windows`).
    """
    src, dst = Path(model_path), Path(out)
    same = (os.path.samefile(src, dst) if dst.exists() and src.exists()
            else dst.resolve() == src.resolve())
    if same:
        raise OutputError(f"--out {dst} is the input model: the input is never changed; "
                          "give another file name")
    if dst.exists() and not overwrite:
        raise OutputError(f"--out {dst} exists; pass --overwrite to replace it")
    if dst.is_dir():
        raise OutputError(f"--out {dst} is a folder; expected a file name (.ifc)")
    if not dst.parent.is_dir():
        raise OutputError(f"--out {dst}: folder {dst.parent} does not exist")
    windows = read_windows(out_dir)
    f = open_model(src, what="MODEL")
    report = add_windows(f, windows)
    fd, tmp = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=".tmp.ifc",
                               dir=dst.parent)
    os.close(fd)
    try:
        f.write(tmp)
        os.replace(tmp, dst)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return report
