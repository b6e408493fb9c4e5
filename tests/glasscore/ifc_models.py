"""A small IFC4 model built through IfcOpenShell's API, and hand-written detections of it,
shared by the ``ifc add`` and the scan-versus-model tests.

The model: project > site > building > storey; wall A along +x from (0, 0, 0), 6 m long,
0.2 m thick (y 0 to 0.2), 3 m high; wall B along +y from (8, 0, 0), the same size (x 8 to
8.2); one existing window in wall A (an opening voiding it, the window filling it), a
1.2 x 1.5 m box 0.06 m deep at x 1 to 2.2, y 0.07 to 0.13, z 0.9 to 2.4, in the wall's
middle. The room is on the side of y < 0 and x < 8, where the scanner stood.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

#: The existing window's pane as a scan sees it (on wall A's room face, y = 0).
EXISTING = [[1.0, 0.0, 0.9], [2.2, 0.0, 0.9], [2.2, 0.0, 2.4], [1.0, 0.0, 2.4]]
#: A window the model does not have, on wall B's room face (x = 8), seen from x < 8.
NEW = [[8.0, 3.0, 1.0], [8.0, 2.0, 1.0], [8.0, 2.0, 2.2], [8.0, 3.0, 2.2]]
#: A second existing window, in wall B, that the detections do not have.
UNSEEN = [[8.0, 5.5, 0.9], [8.0, 4.5, 0.9], [8.0, 4.5, 2.1], [8.0, 5.5, 2.1]]


def build_model(path: Path, *, millimetres: bool = False, offset: tuple[float, float, float]
                | None = None, unseen: bool = False, walls: bool = True) -> Path:
    """Write the model (module docstring) to ``path``; ``millimetres``: its length unit;
    ``offset``: an ``IfcMapConversion`` whose map origin is there (map = local +
    offset); ``unseen``: also the :data:`UNSEEN` window; ``walls``: False for none."""
    import ifcopenshell.api.aggregate
    import ifcopenshell.api.context
    import ifcopenshell.api.feature
    import ifcopenshell.api.geometry
    import ifcopenshell.api.georeference
    import ifcopenshell.api.project
    import ifcopenshell.api.root
    import ifcopenshell.api.spatial
    import ifcopenshell.api.unit

    api = ifcopenshell.api
    f = api.project.create_file(version="IFC4")
    project = api.root.create_entity(f, ifc_class="IfcProject", name="test building")
    length = api.unit.add_si_unit(f, unit_type="LENGTHUNIT",
                                  prefix="MILLI" if millimetres else None)
    api.unit.assign_unit(f, units=[length, api.unit.add_si_unit(f, unit_type="AREAUNIT"),
                                   api.unit.add_si_unit(f, unit_type="VOLUMEUNIT"),
                                   api.unit.add_si_unit(f, unit_type="PLANEANGLEUNIT")])
    model = api.context.add_context(f, context_type="Model")
    body = api.context.add_context(f, context_type="Model", context_identifier="Body",
                                   target_view="MODEL_VIEW", parent=model)
    site = api.root.create_entity(f, ifc_class="IfcSite", name="Site")
    building = api.root.create_entity(f, ifc_class="IfcBuilding", name="Building")
    storey = api.root.create_entity(f, ifc_class="IfcBuildingStorey", name="Ground floor")
    api.aggregate.assign_object(f, products=[site], relating_object=project)
    api.aggregate.assign_object(f, products=[building], relating_object=site)
    api.aggregate.assign_object(f, products=[storey], relating_object=building)
    for p in (site, building, storey):
        api.geometry.edit_object_placement(f, product=p, matrix=np.eye(4))
    if offset is not None:
        api.georeference.add_georeferencing(f, ifc_class="IfcMapConversion", name="EPSG:28992")
        api.georeference.edit_georeferencing(
            f, projected_crs={"Name": "EPSG:28992"},
            coordinate_operation={"Eastings": offset[0], "Northings": offset[1],
                                  "OrthogonalHeight": offset[2], "XAxisAbscissa": 1.0,
                                  "XAxisOrdinate": 0.0,
                                  "Scale": 0.001 if millimetres else 1.0})
    wall_b = None
    if walls:
        wall_a = _wall(f, body, storey, "Wall A", origin=(0.0, 0.0, 0.0), along_deg=0.0)
        wall_b = _wall(f, body, storey, "Wall B", origin=(8.2, 0.0, 0.0), along_deg=90.0)
        _window(f, body, storey, wall_a, "Window A1", EXISTING, depth_m=0.06)
    if unseen and wall_b is not None:
        _window(f, body, storey, wall_b, "Window B2", UNSEEN, depth_m=0.06)
    f.write(str(path))
    return path


def _wall(f: Any, body: Any, storey: Any, name: str, *, origin: tuple[float, float, float],
          along_deg: float) -> Any:
    """A 6 x 0.2 x 3 m wall, from ``origin`` along ``along_deg`` (its thickness to the
    left of that direction)."""
    import ifcopenshell.api.geometry
    import ifcopenshell.api.root
    import ifcopenshell.api.spatial

    api = ifcopenshell.api
    wall = api.root.create_entity(f, ifc_class="IfcWall", name=name, predefined_type="SOLIDWALL")
    api.spatial.assign_container(f, products=[wall], relating_structure=storey)
    a = np.radians(along_deg)
    m = np.eye(4)
    m[:3, 0] = [np.cos(a), np.sin(a), 0.0]
    m[:3, 1] = [-np.sin(a), np.cos(a), 0.0]
    m[:3, 3] = origin
    api.geometry.edit_object_placement(f, product=wall, matrix=m)
    shape = api.geometry.add_wall_representation(f, context=body, length=6.0, height=3.0,
                                                 thickness=0.2)
    api.geometry.assign_representation(f, product=wall, representation=shape)
    return wall


def _window(f: Any, body: Any, storey: Any, wall: Any, name: str, pane: list[list[float]],
            *, depth_m: float) -> Any:
    """An opening through ``wall`` at ``pane`` (4 corners, the wall's room face) and a
    window box of ``depth_m`` filling it in the wall's middle (each swept along the
    frame's y, into the wall, from its origin)."""
    import ifcopenshell.api.feature
    import ifcopenshell.api.geometry
    import ifcopenshell.api.profile
    import ifcopenshell.api.root
    import ifcopenshell.api.spatial
    import ifcopenshell.util.unit

    api = ifcopenshell.api
    c = np.asarray(pane, dtype=np.float64)
    x = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
    z = (c[3] - c[0]) / np.linalg.norm(c[3] - c[0])
    y = np.cross(z, x)  # into the wall
    width, height = float(np.linalg.norm(c[1] - c[0])), float(np.linalg.norm(c[3] - c[0]))
    face = c.mean(axis=0)

    def at(depth_into_wall: float) -> Any:
        """The element's frame, its origin that far behind the room face."""
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, face + depth_into_wall * y
        return m
    scale = 1.0 / float(ifcopenshell.util.unit.calculate_unit_scale(f))

    def box(depth: float) -> Any:
        profile = api.profile.add_parameterized_profile(f, ifc_class="IfcRectangleProfileDef")
        profile.XDim, profile.YDim = width * scale, height * scale
        return api.geometry.add_profile_representation(
            f, context=body, profile=profile, depth=depth, cardinal_point=5,
            placement_zx_axes=((0.0, 1.0, 0.0), (1.0, 0.0, 0.0)))

    opening = api.root.create_entity(f, ifc_class="IfcOpeningElement", name=f"opening {name}")
    api.geometry.edit_object_placement(f, product=opening, matrix=at(-0.1))
    api.geometry.assign_representation(f, product=opening, representation=box(0.4))
    api.feature.add_feature(f, feature=opening, element=wall)
    window = api.root.create_entity(f, ifc_class="IfcWindow", name=name)
    window.OverallWidth, window.OverallHeight = width * scale, height * scale
    api.spatial.assign_container(f, products=[window], relating_structure=storey)
    api.geometry.edit_object_placement(f, product=window, matrix=at(0.1 - 0.5 * depth_m))
    api.geometry.assign_representation(f, product=window, representation=box(depth_m))
    api.feature.add_filling(f, opening=opening, element=window)
    return window


def window_entry(wid: int, corners: list[list[float]], *, kind: str = "glass",
                 score: float = 0.9, shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
                 ) -> dict[str, Any]:
    """A ``windows[]`` entry of ``windows.json`` (docs/output-contract.md) for a pane
    whose normal faces the room (the side ``corners`` run anticlockwise around)."""
    c = np.asarray(corners, dtype=np.float64) + np.asarray(shift)
    x = c[1] - c[0]
    z = c[3] - c[0]
    n = np.cross(x, z)
    n /= np.linalg.norm(n)
    return {"id": wid, "candidate_id": wid, "score": score, "kind": kind,
            "corners": c.tolist(), "center": c.mean(axis=0).tolist(), "normal": n.tolist(),
            "width_m": float(np.linalg.norm(x)), "height_m": float(np.linalg.norm(z)),
            "n_points": 500, "features": {}}


def write_detections(out_dir: Path, windows: list[dict[str, Any]], *,
                     scanner: tuple[float, float, float] = (4.0, -3.0, 1.5)) -> Path:
    """A minimal ``glasscore detect`` output folder: ``windows.json`` only."""
    out_dir.mkdir(parents=True, exist_ok=True)
    doc = {"format": "glasscore.windows/1", "source": "scan.xyz", "scanner": list(scanner),
           "preset": "physics", "params": {}, "timings_s": {},
           "image": {"width": 3600, "height": 1800, "deg_per_px": 0.1},
           "candidates": [], "windows": windows}
    (out_dir / "windows.json").write_text(json.dumps(doc, indent=1), encoding="utf-8")
    return out_dir


def validation_errors(path: Path) -> list[dict[str, Any]]:
    """What IfcOpenShell's validator finds wrong in the model in ``path``: the schema
    (types, cardinalities, inverses) and the EXPRESS rules (WHERE rules, functions)."""
    import warnings

    import ifcopenshell.validate

    logger = ifcopenshell.validate.json_logger()
    with warnings.catch_warnings():
        # its rule runner reads each compiled rule file with open(fn).read(), unclosed
        warnings.simplefilter("ignore", ResourceWarning)
        ifcopenshell.validate.validate(str(path), logger, express_rules=True)
    return [s for s in logger.statements if s["level"] == "error"]
