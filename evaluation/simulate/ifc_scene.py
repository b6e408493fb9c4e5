"""A simulated scene as an IFC4 building model (``truth/model.ifc`` of a scene folder),
written through IfcOpenShell's API with the helpers of ``windows.ifc``
(:mod:`glasscore.io.ifc`): every simulated scene then has a model to score against
(``glasscore-eval score SCAN --truth DIR/truth/model.ifc``, which gives the same TP, FP
and FN as ``--truth DIR/truth``).

IfcOpenShell is optional (``glasscore[ifc]``): :func:`write_scene_folder
<glasscore.evaluation.simulate.folder.write_scene_folder>` writes the model only where it
can be imported.

What goes in. The spatial tree IfcProject > IfcSite > IfcBuilding > one
IfcBuildingStorey holds every element (the simulator does not tell storeys apart); SI
units (metres). Each element's body is an ``IfcExtrudedAreaSolid`` of an
``IfcRectangleProfileDef`` (:func:`glasscore.io.ifc.add_extruded_rect`).

- Walls: an ``IfcWall`` per vertical surface whose label names a ``wall`` or ``facade``
  or that has holes cut in it; the scene holds only a wall's face, so its solid is
  :data:`WALL_THICKNESS_M` thick, behind the face: on the side of the panes and
  openings set in its holes, else away from the scanner. A room whose wall has two
  faces in the scene (an interior wall seen from both sides) gets two walls.
- Slabs: an ``IfcSlab`` (``FLOOR``) per horizontal surface labelled ``floor`` or
  ``ceiling``, :data:`SLAB_THICKNESS_M` thick, below a floor and above a ceiling (a
  ceiling is the underside of the slab above). A horizontal surface with holes is a
  slab too.
- Panes, one element each, the pane's rectangle centred in a solid
  :data:`glasscore.io.ifc.PANE_THICKNESS_M` thick (so its middle plane is the truth
  rectangle of ``regions.json``): ``window`` an ``IfcWindow`` (``WINDOW``);
  ``curtain_wall_pane`` an ``IfcWindow`` (``USERDEFINED``, ``ObjectType``
  CURTAIN_WALL_PANE); ``door`` (a glass door's pane) an ``IfcDoor`` (``DOOR``) with
  ``Pset_DoorCommon.GlazingAreaFraction`` 1; ``mirror`` an ``IfcCovering``
  (``USERDEFINED``, ``ObjectType`` MIRROR), as ``windows.ifc`` writes mirrors.
- Open passages (the scene's ``openings``): an ``IfcOpeningElement`` (``OPENING``) through
  its wall that nothing fills, the hole itself. ``--truth MODEL.ifc`` reads such an
  opening as a region of kind ``opening`` (:mod:`glasscore.evaluation.ifc_truth`), as
  ``regions.json`` lists the passage under ``openings``.
- Voids: where a window or door sits in a hole of a wall (or slab), an
  ``IfcOpeningElement`` of the hole's size through the wall voids it
  (``IfcRelVoidsElement``) and the pane's element fills it (``IfcRelFillsElement``; the
  panes of one hole, a mullioned window's or a curtain wall's, fill one opening).
  One host per element: the nearest holding it. Holes with nothing of the truth in
  them (a closed door's, a shutter's) are not cut.
- Not written: the reveals (the wall's thickness stands for them), door leaves,
  curtains, blinds and shutters, the boxes (frames, mullions, furniture, columns) and
  the surroundings (ground, street, buildings across it). Panes given in ``leave_out``
  (:func:`write_scene_folder` passes those ``regions.json`` lists as ``unseen``, fewer
  scan points than anyone could cut) are left out, so the model holds the truth the
  scene folder holds. With every pane left out (:func:`walls_ifc`) the model is the
  building before its windows, as an architect's model may be: walls and slabs with no
  holes where the panes were (open passages keep theirs), to add detected windows into
  (``glasscore ifc add``).
- Each pane and opening has the property set ``Glasscore_Simulation``
  (:data:`PSET_NAME`): its ``kind`` and id in ``regions.json``; its ``Tag`` is that id.

Coordinates. The model is in the scene's local frame (metres, small numbers); the world
frame of the scan (``world = Rz(rotation_deg) @ local + origin``, a national grid for
some scenes) is its ``IfcMapConversion`` (Eastings, Northings, OrthogonalHeight = the
origin, the x axis turned by ``rotation_deg``, scale 1), so coordinates keep float64
precision. The conversion needs a named target system; a simulated scene has none, so
its ``IfcProjectedCRS`` is :data:`SIMULATED_CRS`, described as the simulator's world
frame (give ``crs`` to name a real one).

GlobalIds are derived from the scene's name and each entity's place in the file, so the
same scene gives the same model.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import uuid
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import GlassError, ParameterError
from glasscore.io import atomic_path
from glasscore.io.ifc import PANE_THICKNESS_M, add_extruded_rect, georeference, new_model

from .model import Opening, Pane, Rect, Scene, load_scene_json

__all__ = ["MODEL_FILE", "SIMULATED_CRS", "WALLS_SUFFIX", "scene_ifc", "walls_ifc",
           "write_folder_model", "write_scene_ifc", "write_walls_model"]

#: The model's file name in a scene folder's ``truth/``.
MODEL_FILE = "model.ifc"
#: The walls-only model's file name in a scene folder is the scene's name and this.
WALLS_SUFFIX = "_walls.ifc"
#: A wall's thickness, metres: the scene holds only its face.
WALL_THICKNESS_M = 0.2
#: A floor's or ceiling's slab thickness, metres.
SLAB_THICKNESS_M = 0.2
#: How far a void reaches beyond both faces of its wall, metres.
VOID_MARGIN_M = 0.05
#: The furthest a pane or opening lies from the face of the wall it sits in, metres.
HOST_DISTANCE_M = 0.6
#: The name of the target system of the map conversion of a simulated scene.
SIMULATED_CRS = "glasscore:simulated-world"
#: The property set of each pane and opening.
PSET_NAME = "Glasscore_Simulation"

_WALL_WORD = re.compile(r"\b(wall|facade)\b", re.IGNORECASE)
_GUID_NAMESPACE = uuid.UUID("1c9b6d4e-5f1a-4d0e-9a57-6c1f0c3a2b7e")


@dataclass(frozen=True)
class _Host:
    """A wall or slab surface written as an element, with its solid's side."""

    rect: Rect
    into: NDArray[np.float64]  # unit, from the face into the solid
    thickness_m: float
    role: str  # "wall" or "slab"


def _vec(v: Sequence[float]) -> NDArray[np.float64]:
    return np.asarray(v, dtype=np.float64)


def _frame(centre: NDArray[np.float64], u: Sequence[float], into: NDArray[np.float64]
           ) -> NDArray[np.float64]:
    """A placement: x along ``u``, y along ``into``, z = x cross y, origin ``centre``."""
    m = np.eye(4)
    x = _vec(u)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, into, np.cross(x, into), centre
    return m


def _role(rect: Rect) -> str | None:
    """``wall``, ``slab`` or None (not written): see the module docstring."""
    label = rect.label.strip().lower()
    if label.endswith("reveal"):
        return None
    nz = abs(float(rect.normal[2]))
    if nz > 0.99:
        return "slab" if rect.holes or "floor" in label or "ceiling" in label else None
    if rect.holes or (nz < 0.01 and _WALL_WORD.search(label)):
        return "wall"
    return None


def _hole_centres(rect: Rect) -> list[tuple[NDArray[np.float64], float, float]]:
    """Each hole of ``rect`` as (centre, width, height), local metres."""
    c, u, v = _vec(rect.center), _vec(rect.u), _vec(rect.v)
    out = []
    for u0, v0, u1, v1 in rect.holes:
        at = c + u * (0.5 * (u0 + u1) - 0.5 * rect.width_m) + v * (
            0.5 * (v0 + v1) - 0.5 * rect.height_m)
        out.append((at, u1 - u0, v1 - v0))
    return out


def _hole_of(rect: Rect, item: Pane | Opening) -> tuple[int, float] | None:
    """The hole of ``rect`` that ``item`` sits in, and the item's signed distance from
    the face along ``rect.normal``; None if it sits in none."""
    n = rect.normal
    if abs(float(np.dot(n, item.normal))) < 0.99:
        return None
    d = _vec(item.center) - _vec(rect.center)
    off = float(d @ n)
    if abs(off) > HOST_DISTANCE_M:
        return None
    pu = float(d @ _vec(rect.u)) + 0.5 * rect.width_m
    pv = float(d @ _vec(rect.v)) + 0.5 * rect.height_m
    tol = 0.05
    for k, (u0, v0, u1, v1) in enumerate(rect.holes):
        if u0 - tol <= pu <= u1 + tol and v0 - tol <= pv <= v1 + tol:
            return k, off
    return None


def _hosts(scene: Scene, items: Sequence[Pane | Opening]) -> list[_Host]:
    scanner = _vec(scene.scanner)
    hosts = []
    for rect in scene.surfaces:
        role = _role(rect)
        if role is None:
            continue
        n = rect.normal
        offs = [h[1] for it in items if (h := _hole_of(rect, it)) is not None]
        if role == "slab" and not offs:
            label = rect.label.lower()
            side = 1.0 if "ceiling" in label and "floor" not in label else -1.0
            into = np.array([0.0, 0.0, side])
        else:
            side = (float(np.mean(offs)) if offs and abs(float(np.mean(offs))) > 1e-3
                    else -float(np.dot(scanner - _vec(rect.center), n)))
            into = n * math.copysign(1.0, side)
        thick = WALL_THICKNESS_M if role == "wall" else SLAB_THICKNESS_M
        hosts.append(_Host(rect=rect, into=into / np.linalg.norm(into), thickness_m=thick,
                           role=role))
    return hosts


def _host_of(hosts: Sequence[_Host], item: Pane | Opening) -> tuple[int, int] | None:
    """(host index, hole index) of the nearest host ``item`` sits in a hole of."""
    best: tuple[float, int, int] | None = None
    for i, h in enumerate(hosts):
        found = _hole_of(h.rect, item)
        if found is not None and (best is None or abs(found[1]) < best[0]):
            best = (abs(found[1]), i, found[0])
    return None if best is None else (best[1], best[2])


def scene_ifc(scene: Scene, /, *, leave_out: Collection[int] = (), crs: str | None = None
              ) -> Any:
    """The IFC4 model of ``scene`` (module docstring), an ``ifcopenshell.file``.

    Parameters
    ----------
    scene : Scene
    leave_out : collection of int
        Indices into ``scene.panes`` of panes not to write (``regions.json``'s unseen).
    crs : str, optional
        The name of the coordinate system the scene's world frame is in; default
        :data:`SIMULATED_CRS`.

    Raises
    ------
    OutputError
        If IfcOpenShell cannot be imported.
    ParameterError
        If an opening sits in no hole of a wall or slab of the scene (its hole must be
        cut in a surface), or ``leave_out`` names no pane.
    """
    from glasscore.io.ifc import require_ifcopenshell

    require_ifcopenshell()
    import ifcopenshell.api.feature
    import ifcopenshell.api.geometry
    import ifcopenshell.api.root
    import ifcopenshell.api.spatial

    bad = sorted(set(leave_out) - set(range(len(scene.panes))))
    if bad:
        raise ParameterError(f"leave_out {bad} are no pane indices of scene {scene.name!r} "
                             f"(it has {len(scene.panes)} panes)")
    f, body, storey = new_model(
        name=scene.name, file_name=MODEL_FILE,
        description=f"the simulated scene {scene.name!r} ({scene.layout}) as a building model",
        storey_description="every element of the scene; the simulator does not tell "
        "storeys apart")
    a = math.radians(scene.rotation_deg)
    georeference(f, crs=crs or SIMULATED_CRS, origin=scene.origin,
                 x_axis=(math.cos(a), math.sin(a)),
                 crs_description=None if crs else "the glasscore simulator's world frame "
                 "(scene.json: world = Rz(rotation_deg) local + origin, metres); no "
                 "surveyed coordinate system")
    api = ifcopenshell.api
    skip = set(leave_out)
    panes = [(k, p) for k, p in enumerate(scene.panes) if k not in skip]
    items: list[Pane | Opening] = [p for _, p in panes] + list(scene.openings)
    hosts = _hosts(scene, items)
    host_elements = []
    for h in hosts:
        r = h.rect
        if h.role == "wall":
            e = api.root.create_entity(f, ifc_class="IfcWall", name=r.label or "wall",
                                       predefined_type="NOTDEFINED")
        else:
            e = api.root.create_entity(f, ifc_class="IfcSlab", name=r.label or "slab",
                                       predefined_type="FLOOR")
        e.Description = f"{r.material}; {h.thickness_m:g} m thick behind the scene's face"
        api.spatial.assign_container(f, products=[e], relating_structure=storey)
        api.geometry.edit_object_placement(f, product=e,
                                           matrix=_frame(_vec(r.center), r.u, h.into))
        add_extruded_rect(f, body, e, width=r.width_m, height=r.height_m,
                          depth=h.thickness_m)
        host_elements.append(e)

    voids: dict[tuple[int, int], Any] = {}

    def void(item: Pane | Opening, what: str, *, size: tuple[float, float] | None) -> Any:
        """An IfcOpeningElement through the host ``item`` sits in, or None where it sits
        in none: of the hole's size, one per hole (the panes of one hole fill the same
        opening); or of ``size``, the item's own (an open passage)."""
        found = _host_of(hosts, item)
        if found is None:
            return None
        if size is None and found in voids:
            return voids[found]
        h = hosts[found[0]]
        at, w, ht = _hole_centres(h.rect)[found[1]]
        if size is not None:  # the item's own rectangle, on the host's face
            w, ht = size
            at = _vec(item.center) - h.into * float((_vec(item.center) - _vec(h.rect.center))
                                                    @ h.into)
        o = api.root.create_entity(f, ifc_class="IfcOpeningElement", name=what,
                                   predefined_type="OPENING")
        api.geometry.edit_object_placement(
            f, product=o, matrix=_frame(at - VOID_MARGIN_M * h.into, h.rect.u, h.into))
        add_extruded_rect(f, body, o, width=w, height=ht,
                          depth=h.thickness_m + 2 * VOID_MARGIN_M)
        api.feature.add_feature(f, feature=o, element=host_elements[found[0]])
        if size is None:
            voids[found] = o
        return o

    for k, p in panes:
        rid = k + 1  # regions.json's id
        e = _pane_element(f, p, rid)
        found = _host_of(hosts, p)
        into = (hosts[found[0]].into if found is not None
                else -p.normal * math.copysign(1.0, float(
                    np.dot(_vec(scene.scanner) - _vec(p.center), p.normal))))
        api.spatial.assign_container(f, products=[e], relating_structure=storey)
        api.geometry.edit_object_placement(
            f, product=e, matrix=_frame(_vec(p.center) - 0.5 * PANE_THICKNESS_M * into,
                                        p.u, into))
        add_extruded_rect(f, body, e, width=p.width_m, height=p.height_m,
                          depth=PANE_THICKNESS_M)
        _simulation_pset(f, e, kind=p.kind, rid=rid)
        if p.kind != "mirror":
            o = void(p, f"opening of {e.Name}", size=None)  # (named by its first pane)
            if o is not None:
                api.feature.add_filling(f, opening=o, element=e)
    for j, op in enumerate(scene.openings, start=1):
        name = op.label or f"opening {j}"
        o = void(op, name, size=(op.width_m, op.height_m))
        if o is None:
            raise ParameterError(f"scene {scene.name!r}: opening {name!r} sits in no hole of "
                                 "a wall or slab; cut its hole in the surface it passes "
                                 "through")
        o.Tag = f"opening {j}"
        o.Description = "an open passage with no glass (regions.json's openings)"
        _simulation_pset(f, o, kind="opening", rid=j)
    _stable_ids(f, scene.name)
    return f


def _pane_element(f: Any, p: Pane, rid: int) -> Any:
    """The element of one pane (module docstring), named, tagged with its region id."""
    import ifcopenshell.api.pset
    import ifcopenshell.api.root

    from glasscore.io.ifc import new_mirror

    api = ifcopenshell.api
    name = p.label or f"{p.kind} {rid}"
    if p.kind == "mirror":
        e = new_mirror(f, name=name)
    elif p.kind == "door":
        e = api.root.create_entity(f, ifc_class="IfcDoor", name=name, predefined_type="DOOR")
        pset = api.pset.add_pset(f, product=e, name="Pset_DoorCommon")
        api.pset.edit_pset(f, pset=pset, properties={"GlazingAreaFraction": 1.0})
    elif p.kind == "curtain_wall_pane":
        e = api.root.create_entity(f, ifc_class="IfcWindow", name=name,
                                   predefined_type="USERDEFINED")
        e.ObjectType = "CURTAIN_WALL_PANE"
    else:
        e = api.root.create_entity(f, ifc_class="IfcWindow", name=name,
                                   predefined_type="WINDOW")
    if p.kind != "mirror":
        e.OverallWidth, e.OverallHeight = p.width_m, p.height_m
    e.Tag = str(rid)
    e.Description = f"simulated {p.kind}, region {rid} in regions.json"
    return e


def _simulation_pset(f: Any, element: Any, *, kind: str, rid: int) -> None:
    import ifcopenshell.api.pset

    pset = ifcopenshell.api.pset.add_pset(f, product=element, name=PSET_NAME)
    ifcopenshell.api.pset.edit_pset(f, pset=pset, properties={
        "Kind": f.createIfcLabel(kind), "RegionId": f.createIfcInteger(rid)})


def _stable_ids(f: Any, name: str) -> None:
    """GlobalIds from the scene's name and each rooted entity's place in the file."""
    import ifcopenshell.guid

    for k, e in enumerate(f.by_type("IfcRoot")):
        e.GlobalId = ifcopenshell.guid.compress(uuid.uuid5(_GUID_NAMESPACE, f"{name}/{k}").hex)


def walls_ifc(scene: Scene, /, *, crs: str | None = None) -> Any:
    """The IFC4 model of ``scene`` without its panes: :func:`scene_ifc` with every pane
    left out, so walls and slabs (and open passages) only, with no IfcWindow, IfcDoor or
    mirror and no hole where a pane was. Its file name is ``<scene>_walls.ifc``
    (:data:`WALLS_SUFFIX`). Its walls and slabs are the full model's, placed and shaped
    alike; their GlobalIds are its own (derived like :func:`scene_ifc`'s).

    Raises
    ------
    OutputError
        If IfcOpenShell cannot be imported.
    """
    f = scene_ifc(scene, leave_out=range(len(scene.panes)), crs=crs)
    f.header.file_name.name = scene.name + WALLS_SUFFIX
    project = f.by_type("IfcProject")[0]
    project.Description = (f"the simulated scene {scene.name!r} ({scene.layout}) as a "
                           "building model without its windows: walls and slabs only")
    return f


def write_scene_ifc(scene: Scene, path: str | os.PathLike[str], /, *,
                    leave_out: Collection[int] = (), crs: str | None = None) -> Path:
    """Write :func:`scene_ifc` to ``path`` (a temporary name, then renamed). Returns
    ``path``."""
    from glasscore.io.ifc import require_ifcopenshell

    require_ifcopenshell()
    return _write(scene_ifc(scene, leave_out=leave_out, crs=crs), Path(path))


def _write(model: Any, path: Path) -> Path:
    with atomic_path(path) as tmp:
        model.write(str(tmp))
    return path


def write_folder_model(folder: str | os.PathLike[str], /) -> Path:
    """Write ``truth/model.ifc`` of an existing scene folder from its ``scene.json``,
    leaving out the panes its ``truth/regions.json`` lists as unseen. Returns the path.

    Raises
    ------
    InputFileError, ParameterError
        If ``scene.json`` or ``truth/regions.json`` is missing or malformed.
    OutputError
        If IfcOpenShell cannot be imported.
    """
    from glasscore.errors import InputFileError

    d = Path(folder)
    scene = load_scene_json(d / "scene.json")
    regions = d / "truth" / "regions.json"
    try:
        doc = json.loads(regions.read_text(encoding="utf-8"))
        unseen = [int(e["id"]) - 1 for e in doc.get("unseen", [])]
    except FileNotFoundError:
        raise InputFileError(f"{regions} does not exist; expected a scene folder "
                             "(glasscore-eval simulate --out DIR)") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputFileError(f"{regions}: cannot read its unseen regions ({exc})") from None
    return write_scene_ifc(scene, d / "truth" / MODEL_FILE, leave_out=unseen)


def write_walls_model(folder: str | os.PathLike[str], /) -> Path:
    """Write ``<scene>_walls.ifc`` (:func:`walls_ifc`) into an existing scene folder,
    from its ``scene.json``. Returns the path.

    Raises
    ------
    InputFileError, ParameterError
        If ``scene.json`` is missing or malformed.
    OutputError
        If IfcOpenShell cannot be imported.
    """
    d = Path(folder)
    scene = load_scene_json(d / "scene.json")
    return _write(walls_ifc(scene), d / (scene.name + WALLS_SUFFIX))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m glasscore.evaluation.simulate.ifc_scene DIR ...``: write the model of
    existing scene folders; 0, or 2 after one ``error:`` line."""
    parser = argparse.ArgumentParser(
        prog="python -m glasscore.evaluation.simulate.ifc_scene",
        description=f"Write DIR/truth/{MODEL_FILE}, the scene folder's IFC4 model, from "
        "its scene.json and truth/regions.json.")
    parser.add_argument("folders", nargs="+", type=Path, metavar="DIR")
    parser.add_argument("--walls-only", action="store_true",
                        help=f"write DIR/<scene>{WALLS_SUFFIX} instead: the model without "
                        "its panes (walls and slabs only, no holes where the panes were)")
    args = parser.parse_args(argv)
    write = write_walls_model if args.walls_only else write_folder_model
    try:
        for d in args.folders:
            print(f"wrote {write(d)}")
    except GlassError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
