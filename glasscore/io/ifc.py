"""``windows.ifc``: the detected windows as an IFC4 model, written through IfcOpenShell's
API (``ifcopenshell.api``; the optional extra ``glasscore[ifc]``, imported only here and
only when a model is made).

What goes in (docs/output-contract.md, ``windows.ifc``):

- The spatial tree IfcProject > IfcSite > IfcBuilding > one IfcBuildingStorey, which
  holds every element: the detection does not tell storeys apart, so it makes no claim
  about them. Units are SI: metres, square metres, cubic metres, radians.
- One element per window, by its ``kind``:

  ``glass``
      An ``IfcWindow`` (``PredefinedType`` NOTDEFINED: the detection finds a pane of
      glass, not whether it sits in a window or a glazed door) with ``OverallWidth`` and
      ``OverallHeight`` and the quantities ``Qto_WindowBaseQuantities`` (Width, Height,
      Area).
  ``opening``
      An ``IfcOpeningElement`` (``OPENING``). IFC4 lets an opening exist only as the
      void of exactly one element (``VoidsElements`` is mandatory), so each opening
      voids an ``IfcWall`` made for it, named as the wall of that opening, placed with
      it and without a shape: the detection found the hole in a wall, but did not
      measure the wall's extent, and draws nothing it did not measure.
  ``mirror``
      An ``IfcCovering`` (``USERDEFINED``, ``ObjectType`` MIRROR). A mirror is found as
      a reflecting surface on a wall's plane: a finish that covers part of that wall,
      which is what IfcCovering stands for. ``IfcFurnishingElement`` would say it is a
      movable object standing in the room, which the detection does not know.
- Each element's shape is its pane: an ``IfcExtrudedAreaSolid`` of an
  ``IfcRectangleProfileDef`` (the window's width and height), :data:`PANE_THICKNESS_M`
  thick. The element's placement has its origin at the rectangle's centre, local x
  along the width edge (``corners[1] - corners[0]``), local z along the height edge and
  local y into the wall (away from the scanner, ``-normal``), as IFC places a window.
  The solid's face towards the scanner is the detected rectangle itself, the solid
  lies behind it, so its four front vertices are ``windows.json``'s corners.
- The property set ``Glasscore_Detection`` (:data:`PSET_NAME`): the window's id in
  ``windows.json``, kind, kind confidence and the evidence it rests on (where the
  method gives them), score, points and the scans it was seen from. The element's
  ``Tag`` is its id too. ``Pset_WindowCommon`` is not written: every one of its
  properties (IsExternal, thermal transmittance, fire rating, ...) is something the
  detection does not know (an interior window is found as well as an outer one), and
  an empty or guessed standard property set would mislead a model checker.

Coordinates (georeferencing). Coordinates of a national grid (hundreds of kilometres)
lose precision in the single-precision geometry of many BIM viewers, so where any
coordinate is larger than :data:`LARGE_COORDINATE_M` the model works relative to a local
origin: the whole metres below the windows' smallest corner on each such axis.

- With a coordinate system (``--crs``, or named in the LAS/LAZ header): the model's
  coordinates are the input's less that origin, and ``IfcMapConversion`` (Eastings,
  Northings, OrthogonalHeight = the origin; no rotation, scale 1) maps them onto an
  ``IfcProjectedCRS`` of that name; with small coordinates the map conversion is
  written with a zero offset.
- Without one: ``IfcMapConversion`` needs a named target system, and a made-up name
  would claim a georeference that is not known, so none is written. The origin goes
  into the ``IfcSite``'s placement instead, every element placed relative to it: the
  model's world coordinates are the input's own, to float64 precision, and the numbers
  in each element's placement are small.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import OutputError, ParameterError
from glasscore.result import Window

if TYPE_CHECKING:
    import ifcopenshell

#: The file name in ``--out``.
IFC_NAME = "windows.ifc"
#: Thickness of a pane's solid, metres, behind the detected rectangle.
PANE_THICKNESS_M = 0.02
#: Beyond this (metres, any axis) the model works relative to a local origin.
LARGE_COORDINATE_M = 1000.0
#: The property set with what the detection says of each element.
PSET_NAME = "Glasscore_Detection"
#: The IFC class of each ``kind``.
CLASS_OF_KIND = {"glass": "IfcWindow", "opening": "IfcOpeningElement",
                 "mirror": "IfcCovering"}
#: The ``ObjectType`` of a mirror's ``IfcCovering`` (what a model reader looks for).
MIRROR_OBJECT_TYPE = "MIRROR"

_CRS_PATTERN = re.compile(r"^([A-Za-z][A-Za-z0-9_-]*):(\d+)$")


def require_ifcopenshell(*, needed_by: str = "--ifc") -> None:
    """Check that IfcOpenShell can be imported (before any work is done).

    Parameters
    ----------
    needed_by : str
        What needs it, for the message (the CLI's ``--ifc``, a viewer key, a
        CloudCompare action).

    Raises
    ------
    OutputError
        If it cannot: the message names the extra to install.
    """
    try:
        import ifcopenshell.api  # noqa: F401
    except ImportError as exc:
        raise OutputError(
            f"{needed_by} needs IfcOpenShell, which cannot be imported ({exc}): install it "
            "with pip install 'glasscore[ifc]'") from None


def parse_crs(text: str, /) -> str:
    """A ``--crs`` value as ``AUTHORITY:CODE`` (``"epsg:28992"`` -> ``"EPSG:28992"``).

    Raises
    ------
    ParameterError
        If ``text`` is not of that form.

    Examples
    --------
    >>> parse_crs(" epsg:28992 ")
    'EPSG:28992'
    """
    m = _CRS_PATTERN.match(text.strip())
    if m is None:
        raise ParameterError(f"--crs {text!r} is not a coordinate system code; expected "
                             "AUTHORITY:CODE such as EPSG:28992")
    return f"{m.group(1).upper()}:{m.group(2)}"


def crs_for(source: str | os.PathLike[str], /, *, explicit: str | None = None) -> str | None:
    """The coordinate system of ``windows.ifc``: ``explicit`` (``--crs``) if given, else
    the one a LAS/LAZ ``source`` names in its header (:func:`glasscore.io.las.las_crs_name`),
    else None (other formats carry none that glasscore reads)."""
    if explicit is not None:
        return parse_crs(explicit)
    p = Path(source)
    if p.suffix.lower() in (".las", ".laz") and p.is_file():
        from glasscore.io.las import las_crs_name

        return las_crs_name(p)
    return None


def local_origin(windows: Sequence[Window], /) -> NDArray[np.float64]:
    """The model's local origin, shape (3,), metres: on each axis where a corner lies
    beyond :data:`LARGE_COORDINATE_M`, the whole metres below the smallest corner; 0
    elsewhere."""
    if not windows:
        return np.zeros(3)
    corners = np.concatenate([np.asarray(w.corners, dtype=np.float64) for w in windows])
    large = np.max(np.abs(corners), axis=0) > LARGE_COORDINATE_M
    return np.where(large, np.floor(corners.min(axis=0)), 0.0)


def pane_frame(window: Window, /) -> tuple[NDArray[np.float64], float, float]:
    """The pane's placement and size: a 4 x 4 matrix whose columns are the local x (along
    the width edge), y (``-normal``, into the wall), z (along the height edge) and the
    origin (the rectangle's centre), in the window's coordinates; and the rectangle's
    width and height (metres) along x and z.

    The axes are made exactly orthonormal (the width edge less its part along the
    normal), so the box spanned by the corners' extents along x and z holds them.
    """
    c = np.asarray(window.corners, dtype=np.float64).reshape(4, 3)
    n = np.asarray(window.normal, dtype=np.float64).reshape(3)
    n = n / np.linalg.norm(n)
    x = c[1] - c[0]
    x = x - np.dot(x, n) * n
    if not (np.all(np.isfinite(x)) and np.linalg.norm(x) > 1e-9):
        raise ValueError(f"window {window.id}: its width edge {c[1] - c[0]} is not "
                         f"across its normal {window.normal}")
    x = x / np.linalg.norm(x)
    z = np.cross(n, x)  # (x, -n, z) right-handed: z = x cross y with y = -n
    centre = c.mean(axis=0)
    u, v = (c - centre) @ x, (c - centre) @ z
    du, dv = 0.5 * (u.max() + u.min()), 0.5 * (v.max() + v.min())
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = x, -n, z
    m[:3, 3] = centre + du * x + dv * z
    return m, float(u.max() - u.min()), float(v.max() - v.min())


def new_model(*, name: str, file_name: str, description: str, storey_description: str,
              placement: NDArray[np.float64] | None = None) -> tuple[Any, Any, Any]:
    """An empty IFC4 model as this module's docstring describes it: the header, an
    ``IfcProject`` with SI units (metres, square and cubic metres, radians), the body
    context, and IfcSite > IfcBuilding > one IfcBuildingStorey (elevation 0), each
    placed at ``placement`` (a 4 x 4 matrix; default the identity).

    Returns
    -------
    (ifcopenshell.file, body context, storey)
    """
    require_ifcopenshell()
    import ifcopenshell.api.aggregate
    import ifcopenshell.api.context
    import ifcopenshell.api.geometry
    import ifcopenshell.api.project
    import ifcopenshell.api.root
    import ifcopenshell.api.unit

    api = ifcopenshell.api
    f = api.project.create_file(version="IFC4")
    f.header.file_name.name = file_name
    f.header.file_name.originating_system = "glasscore"
    f.header.file_name.authorization = ""
    project = api.root.create_entity(f, ifc_class="IfcProject", name=name)
    project.Description = description
    api.unit.assign_unit(f, units=[api.unit.add_si_unit(f, unit_type=t) for t in
                                   ("LENGTHUNIT", "AREAUNIT", "VOLUMEUNIT", "PLANEANGLEUNIT")])
    model = api.context.add_context(f, context_type="Model")
    body = api.context.add_context(f, context_type="Model", context_identifier="Body",
                                   target_view="MODEL_VIEW", parent=model)
    site = api.root.create_entity(f, ifc_class="IfcSite", name="Site")
    building = api.root.create_entity(f, ifc_class="IfcBuilding", name="Building")
    storey = api.root.create_entity(f, ifc_class="IfcBuildingStorey", name="Storey")
    storey.Description = storey_description
    storey.Elevation = 0.0
    api.aggregate.assign_object(f, products=[site], relating_object=project)
    api.aggregate.assign_object(f, products=[building], relating_object=site)
    api.aggregate.assign_object(f, products=[storey], relating_object=building)
    at = np.eye(4) if placement is None else np.asarray(placement, dtype=np.float64)
    for product in (site, building, storey):
        api.geometry.edit_object_placement(f, product=product, matrix=at.copy())
    return f, body, storey


def georeference(f: Any, /, *, crs: str, origin: Sequence[float] | NDArray[np.float64],
                 x_axis: Sequence[float] = (1.0, 0.0), crs_description: str | None = None
                 ) -> None:
    """``IfcMapConversion`` of model ``f`` onto the ``IfcProjectedCRS`` named ``crs`` (map
    unit metres): ``map = origin + R * model``, ``R`` the rotation about z that takes
    the model's x axis to ``x_axis`` (its abscissa and ordinate on the map), scale 1."""
    import ifcopenshell.api.georeference

    api = ifcopenshell.api
    api.georeference.add_georeferencing(f, ifc_class="IfcMapConversion", name=crs)
    projected: dict[str, Any] = {"Name": crs, "MapUnit": _length_unit(f)}
    if crs_description is not None:
        projected["Description"] = crs_description
    api.georeference.edit_georeferencing(
        f, projected_crs=projected,
        coordinate_operation={"Eastings": float(origin[0]), "Northings": float(origin[1]),
                              "OrthogonalHeight": float(origin[2]),
                              "XAxisAbscissa": float(x_axis[0]),
                              "XAxisOrdinate": float(x_axis[1]), "Scale": 1.0})


def add_extruded_rect(f: Any, body: Any, element: Any, /, *, width: float, height: float,
                  depth: float) -> Any:
    """Give ``element`` the body of a rectangle ``width`` x ``height`` (metres) in its
    placement's x/z plane, centred on its origin, swept from there ``depth`` metres along
    its y (into the wall, for a window): an ``IfcExtrudedAreaSolid`` of an
    ``IfcRectangleProfileDef``. Returns the representation."""
    import ifcopenshell.api.geometry
    import ifcopenshell.api.profile

    api = ifcopenshell.api
    profile = api.profile.add_parameterized_profile(f, ifc_class="IfcRectangleProfileDef")
    profile.XDim, profile.YDim = width, height
    shape = api.geometry.add_profile_representation(
        f, context=body, profile=profile, depth=depth, cardinal_point=5,
        placement_zx_axes=((0.0, 1.0, 0.0), (1.0, 0.0, 0.0)))
    api.geometry.assign_representation(f, product=element, representation=shape)
    return shape


def new_mirror(f: Any, /, *, name: str) -> Any:
    """A mirror: an ``IfcCovering`` (``USERDEFINED``, ``ObjectType`` MIRROR), the finish
    on part of a wall (module docstring)."""
    import ifcopenshell.api.root

    element = ifcopenshell.api.root.create_entity(f, ifc_class="IfcCovering", name=name,
                                                  predefined_type="USERDEFINED")
    element.ObjectType = MIRROR_OBJECT_TYPE
    return element


def windows_ifc(windows: Sequence[Window], /, *, seen_from: Mapping[int, Sequence[int]]
                | None = None, crs: str | None = None, name: str = "glasscore") -> Any:
    """The IFC4 model of ``windows`` (see the module docstring), an ``ifcopenshell.file``.

    Parameters
    ----------
    windows : sequence of Window
        In the input's coordinates, metres.
    seen_from : mapping of int to sequence of int, optional
        Per window id, the scan indices it was seen from (``windows.json``'s
        ``seen_from``).
    crs : str, optional
        The name of the projected coordinate system the coordinates are in, e.g.
        ``"EPSG:28992"``: with it, ``IfcMapConversion`` is written.
    name : str
        The project's name (the scan's file name).

    Raises
    ------
    OutputError
        If IfcOpenShell is not installed, or a window's kind has no IFC class.
    """
    require_ifcopenshell()
    import ifcopenshell.api.pset

    api = ifcopenshell.api
    unknown = sorted({w.kind for w in windows} - set(CLASS_OF_KIND))
    if unknown:
        raise OutputError(f"windows of kind {', '.join(map(repr, unknown))} have no IFC "
                          f"class; expected {', '.join(CLASS_OF_KIND)}")
    origin = local_origin(windows)
    # With a coordinate system the model is relative to the origin and the map
    # conversion adds it back; without one the site stands at the origin.
    shift = origin if crs is not None else np.zeros(3)
    site_at = np.eye(4)
    site_at[:3, 3] = origin - shift
    f, body, storey = new_model(
        name=name, file_name=IFC_NAME, description="windows found in a laser scan by glasscore",
        storey_description="every window found; the detection does not tell storeys apart",
        placement=site_at)
    if crs is not None:
        georeference(f, crs=crs, origin=origin)

    for w in windows:
        frame, width, height = pane_frame(w)
        frame[:3, 3] -= shift
        element = _element(f, w, storey, frame, width=width, height=height)
        # the face at y = 0 is the detected rectangle
        add_extruded_rect(f, body, element, width=width, height=height, depth=PANE_THICKNESS_M)
        detection_pset(f, element, w, seen_from=None if seen_from is None
                        else seen_from.get(w.id))
        if w.kind == "glass":
            qto = api.pset.add_qto(f, product=element, name="Qto_WindowBaseQuantities")
            api.pset.edit_qto(f, qto=qto, properties={"Width": width, "Height": height,
                                                      "Area": width * height})
    return f


def _element(f: Any, w: Window, storey: Any, frame: NDArray[np.float64], *, width: float,
             height: float) -> Any:
    """The element of one window, in the storey (an opening through its wall), placed."""
    import ifcopenshell.api.feature
    import ifcopenshell.api.geometry
    import ifcopenshell.api.root
    import ifcopenshell.api.spatial

    api = ifcopenshell.api
    ifc_class = CLASS_OF_KIND[w.kind]
    label = f"{w.kind} {w.id}"
    if w.kind == "glass":
        element = api.root.create_entity(f, ifc_class=ifc_class, name=f"window {w.id}",
                                         predefined_type="NOTDEFINED")
        element.OverallWidth, element.OverallHeight = width, height
    elif w.kind == "mirror":
        element = new_mirror(f, name=label)
    else:
        element = api.root.create_entity(f, ifc_class=ifc_class, name=label,
                                         predefined_type="OPENING")
    element.Tag = str(w.id)
    element.Description = f"glasscore {w.kind}, id {w.id} in windows.json"
    if w.kind == "opening":
        wall = api.root.create_entity(f, ifc_class="IfcWall", name=f"wall of opening {w.id}",
                                      predefined_type="NOTDEFINED")
        wall.Description = ("the wall the opening was found in; its extent was not "
                            "measured, so it has no shape")
        api.spatial.assign_container(f, products=[wall], relating_structure=storey)
        api.geometry.edit_object_placement(f, product=wall, matrix=frame.copy())
        api.feature.add_feature(f, feature=element, element=wall)
    else:
        api.spatial.assign_container(f, products=[element], relating_structure=storey)
    api.geometry.edit_object_placement(f, product=element, matrix=frame.copy())
    return element


def detection_pset(f: Any, element: Any, w: Window, *,
                    seen_from: Sequence[int] | None) -> None:
    """``Glasscore_Detection`` on ``element``: the values ``windows.json`` holds."""
    import ifcopenshell.api.pset

    doc = w.to_json()  # (the same numbers as windows.json, kind_confidence rounded alike)
    props: dict[str, Any] = {
        "Id": f.createIfcInteger(int(doc["id"])),
        "Kind": f.createIfcLabel(doc["kind"]),
        "Score": f.createIfcReal(float(doc["score"])),
        "PointCount": f.createIfcInteger(int(doc["n_points"])),
    }
    if "kind_confidence" in doc:
        props["KindConfidence"] = f.createIfcReal(float(doc["kind_confidence"]))
    if doc.get("kind_basis"):
        props["KindBasis"] = f.create_entity(
            "IfcPropertyListValue", Name="KindBasis",
            ListValues=[f.createIfcLabel(b) for b in doc["kind_basis"]])
    if seen_from:
        props["SeenFrom"] = f.create_entity(
            "IfcPropertyListValue", Name="SeenFrom",
            ListValues=[f.createIfcInteger(int(i)) for i in seen_from])
    pset = ifcopenshell.api.pset.add_pset(f, product=element, name=PSET_NAME)
    ifcopenshell.api.pset.edit_pset(f, pset=pset, properties=props)


def _length_unit(f: Any) -> Any:
    return next(u for u in f.by_type("IfcSIUnit") if u.UnitType == "LENGTHUNIT")


def write_ifc(path: str | os.PathLike[str], windows: Sequence[Window], /, *,
              seen_from: Mapping[int, Sequence[int]] | None = None, crs: str | None = None,
              name: str = "glasscore") -> Path:
    """Write :func:`windows_ifc` to ``path`` (the caller stages it; see
    :func:`glasscore.outputs.write_outputs`). Returns ``path``."""
    p = Path(path)
    model: ifcopenshell.file = windows_ifc(windows, seen_from=seen_from, crs=crs, name=name)
    model.write(str(p))
    return p
