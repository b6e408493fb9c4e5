"""Reading an existing IFC model: its units, its georeference and the built geometry of
its elements, for ``glasscore ifc add`` (:mod:`glasscore.io.ifc_add`) and for scoring a
scan against a model (``glasscore-eval score --truth MODEL.ifc``).

Frames. glasscore's coordinates are the scan's (the *input frame*, metres; a national
grid for a surveyed scan). Inside a model, everything here works in the model's *world
frame in metres*: the frame IfcOpenShell's geometry (``ifcopenshell.geom`` with world
coordinates) builds shapes in, whatever the model's length unit.

- With an ``IfcMapConversion`` the input frame is taken to be the map's projected
  coordinate system: ``map = offset + scale * R(theta) * local`` (IFC's Helmert
  transformation, read by IfcOpenShell's
  ``util.geolocation.get_helmert_transformation_parameters``), with the map's unit (the
  ``IfcProjectedCRS``'s ``MapUnit``, else metres, the unit of projected coordinate
  systems) and the model's length unit turned into metres.
- Without one the input's coordinates are taken to be the model's world coordinates, in
  metres.

The context's ``WorldCoordinateSystem`` is taken as the identity (as IfcOpenShell's
geometry does).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from glasscore.errors import InputFileError
from glasscore.io.ifc import require_ifcopenshell

__all__ = ["SUPPORTED_SCHEMAS", "ElementBox", "ModelFrame", "element_boxes", "model_frame",
           "open_model"]

#: The schemas ``ifc add`` writes into (IfcOpenShell's API needs an owner history, which
#: glasscore does not make up, for IFC2X3).
SUPPORTED_SCHEMAS = ("IFC4", "IFC4X3")


def open_model(path: str | os.PathLike[str], /, *, what: str = "model") -> Any:
    """The IFC model in ``path``, an ``ifcopenshell.file``.

    Raises
    ------
    InputFileError
        If the file is missing, is no IFC (STEP physical file) IfcOpenShell can parse, or
        its schema is not one of :data:`SUPPORTED_SCHEMAS`. ``what`` names the argument.
    """
    require_ifcopenshell()
    import ifcopenshell

    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"{what} {p}: no such file (expected an IFC model, .ifc)")
    try:
        f = ifcopenshell.open(str(p))
    except (ifcopenshell.Error, OSError, RuntimeError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{what} {p}: cannot read as IFC ({' '.join(str(exc).split())}); "
                             "expected an IFC model in STEP format (.ifc)") from None
    schema = str(f.schema).upper()
    if not any(schema.startswith(s) for s in SUPPORTED_SCHEMAS):
        raise InputFileError(f"{what} {p}: schema {f.schema} is not supported; expected "
                             f"{' or '.join(SUPPORTED_SCHEMAS)} (upgrade the model first)")
    return f


def _named_unit_m(unit: Any) -> float:
    """Metres per an IfcSIUnit or IfcConversionBasedUnit of length."""
    import ifcopenshell.util.unit

    if unit.is_a("IfcSIUnit"):
        return float(ifcopenshell.util.unit.get_prefix_multiplier(unit.Prefix))
    if unit.is_a("IfcConversionBasedUnit"):
        factor = unit.ConversionFactor
        return float(factor.ValueComponent.wrappedValue) * _named_unit_m(factor.UnitComponent)
    raise InputFileError(f"map unit {unit} is not a length unit")


@dataclass(frozen=True)
class ModelFrame:
    """How the input frame (metres) maps onto a model's world frame (metres).

    Attributes
    ----------
    to_model : ndarray of shape (4, 4)
        Input metres to model world metres (affine; a rotation and scale about z plus a
        shift when the model is georeferenced, else the identity).
    unit_m : float
        Metres per the model's length unit (0.001 for a model in millimetres).
    georeferenced : bool
        Whether an ``IfcMapConversion`` was found (else input = model world).
    """

    to_model: NDArray[np.float64]
    unit_m: float
    georeferenced: bool

    def model_points(self, points: ArrayLike, /) -> NDArray[np.float64]:
        """Input-frame points, shape (K, 3), metres, in the model's world frame, metres."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return p @ self.to_model[:3, :3].T + self.to_model[:3, 3]

    def input_points(self, points: ArrayLike, /) -> NDArray[np.float64]:
        """Model world points, shape (K, 3), metres, in the input frame, metres."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.linalg.solve(self.to_model[:3, :3], (p - self.to_model[:3, 3]).T).T
        return np.asarray(out, dtype=np.float64)

    def model_direction(self, vector: ArrayLike, /) -> NDArray[np.float64]:
        """An input-frame direction, shape (3,), as a unit vector in the model frame."""
        v = self.to_model[:3, :3] @ np.asarray(vector, dtype=np.float64).reshape(3)
        return v / np.linalg.norm(v)

    def input_direction(self, vector: ArrayLike, /) -> NDArray[np.float64]:
        """A model-frame direction, shape (3,), as a unit vector in the input frame."""
        v = np.linalg.solve(self.to_model[:3, :3], np.asarray(vector, float).reshape(3))
        return v / np.linalg.norm(v)


def model_frame(f: Any, /) -> ModelFrame:
    """The :class:`ModelFrame` of model ``f`` (see the module docstring)."""
    import ifcopenshell.util.geolocation
    import ifcopenshell.util.unit

    unit_m = float(ifcopenshell.util.unit.calculate_unit_scale(f, "LENGTHUNIT"))
    params = ifcopenshell.util.geolocation.get_helmert_transformation_parameters(f)
    if params is None:
        return ModelFrame(to_model=np.eye(4), unit_m=unit_m, georeferenced=False)
    e, n, h, xaa, xao, scale, fx, fy, fz = (float(v) for v in params)
    map_unit_m = 1.0  # without a MapUnit, the CRS's own: metres for projected systems
    for op in f.by_type("IfcMapConversion"):
        crs = op.TargetCRS
        if crs is not None and crs.is_a("IfcProjectedCRS") and crs.MapUnit is not None:
            map_unit_m = _named_unit_m(crs.MapUnit)
        break
    theta = math.atan2(xao, xaa)
    rot = np.array([[math.cos(theta), -math.sin(theta), 0.0],
                    [math.sin(theta), math.cos(theta), 0.0], [0.0, 0.0, 1.0]])
    # map (map units) = offset + scale * diag(f) * R * local (project units)
    lin = map_unit_m * scale * np.diag([fx, fy, fz]) @ rot / unit_m  # model m -> input m
    to_input = np.eye(4)
    to_input[:3, :3] = lin
    to_input[:3, 3] = map_unit_m * np.array([e, n, h])
    return ModelFrame(to_model=np.asarray(np.linalg.inv(to_input), dtype=np.float64),
                      unit_m=unit_m, georeferenced=True)


@dataclass(frozen=True)
class ElementBox:
    """An element's built shape as a box in its own frame, model world metres.

    The frame: ``normal`` the direction most of the shape's surface faces
    (area-weighted, sign-free: the dominant face of a wall, the pane of a window),
    ``u`` horizontal in that plane (``z x normal``), ``v = normal x u``. ``size`` is the
    extent of the vertices along (u, v, normal) and ``centre`` the middle of that box.

    Attributes
    ----------
    element : ifcopenshell.entity_instance
    centre : ndarray of shape (3,), metres
    normal, u, v : ndarray of shape (3,)
    size : ndarray of shape (3,), metres
        Width (along u), height (along v), thickness (along normal).
    vertices : ndarray of shape (M, 3), metres
    """

    element: Any
    centre: NDArray[np.float64]
    normal: NDArray[np.float64]
    u: NDArray[np.float64]
    v: NDArray[np.float64]
    size: NDArray[np.float64]
    vertices: NDArray[np.float64]

    def local(self, points: ArrayLike, /) -> NDArray[np.float64]:
        """Points (K, 3) as offsets from the centre along (u, v, normal), metres."""
        d = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.centre
        return np.stack([d @ self.u, d @ self.v, d @ self.normal], axis=1)


def dominant_normal(vertices: NDArray[np.float64], faces: NDArray[np.int64], /
                    ) -> NDArray[np.float64]:
    """The unit direction most of a mesh's area faces, sign-free: the eigenvector of the
    largest eigenvalue of ``sum(area * n n^T)`` over its triangles; its sign is made
    deterministic (first non-zero component positive)."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    ok = area2 > 1e-12
    n = cross[ok] / area2[ok, None]
    w = area2[ok]
    _, vecs = np.linalg.eigh((n * w[:, None]).T @ n)
    out = vecs[:, -1]
    nz = out[np.abs(out) > 1e-9]
    return -out if len(nz) and nz[0] < 0 else out


def _box(element: Any, vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> ElementBox:
    n = dominant_normal(vertices, faces)
    u = np.cross([0.0, 0.0, 1.0], n)
    if np.linalg.norm(u) < 1e-6:  # a horizontal element: u along x
        u = np.array([1.0, 0.0, 0.0]) - n * n[0]
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    axes = np.stack([u, v, n])
    s = vertices @ axes.T
    lo, hi = s.min(axis=0), s.max(axis=0)
    centre = axes.T @ (0.5 * (lo + hi))
    return ElementBox(element=element, centre=centre, normal=n, u=u, v=v, size=hi - lo,
                      vertices=vertices)


def element_boxes(f: Any, elements: list[Any], /) -> list[ElementBox]:
    """The :class:`ElementBox` of each of ``elements`` that has a body IfcOpenShell can
    build (in world coordinates, metres); elements without one are left out. An element
    without a shape of its own (a curtain wall made of its plates and members) is the
    union of its parts' shapes."""
    if not elements:
        return []
    import ifcopenshell.geom
    import ifcopenshell.util.element

    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    meshes: dict[int, tuple[NDArray[np.float64], NDArray[np.int64]]] = {}
    parts_of: dict[int, list[Any]] = {}
    wanted: list[Any] = []
    for e in elements:
        if e.Representation is None:
            parts = [p for p in ifcopenshell.util.element.get_decomposition(e)
                     if getattr(p, "Representation", None) is not None]
            parts_of[e.id()] = parts
            wanted.extend(parts)
        else:
            wanted.append(e)
    if wanted:
        it = ifcopenshell.geom.iterator(settings, f, max(1, min(8, os.cpu_count() or 1)),
                                        include=wanted)
        if it.initialize():
            while True:
                shape = it.get()
                g = shape.geometry
                verts = np.asarray(g.verts, dtype=np.float64).reshape(-1, 3)
                faces = np.asarray(g.faces, dtype=np.int64).reshape(-1, 3)
                if len(faces):
                    meshes[int(shape.id)] = (verts, faces)
                if not it.next():
                    break
    out = []
    for e in elements:
        pieces = ([meshes[p.id()] for p in parts_of[e.id()] if p.id() in meshes]
                  if e.id() in parts_of else [meshes[e.id()]] if e.id() in meshes else [])
        if not pieces:
            continue
        verts_l, faces_l, base = [], [], 0
        for verts, faces in pieces:
            verts_l.append(verts)
            faces_l.append(faces + base)
            base += len(verts)
        out.append(_box(e, np.concatenate(verts_l), np.concatenate(faces_l)))
    return out
