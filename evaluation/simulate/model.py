"""The scene data model of the TLS simulator and its JSON form.

A scene is a set of planar rectangles (walls, floors, box faces), glass or mirror
panes, and open doorways, in a *local* frame (metres, z up, the room floor near
z = 0), plus a scanner position in that frame and a rigid transform (rotation about z,
then translation) to the *world* frame the scan is written in, e.g. a national grid.

Scene JSON schema (``"format": "glasscore.scene/1"``)
-----------------------------------------------------
All coordinates are local metres; vectors are ``[x, y, z]`` lists.

``format``
    ``"glasscore.scene/1"`` (required).
``name``
    File stem of the scan, letters, digits, ``_`` and ``-`` only (required).
``layout``
    Free text: which generator made it (``office``, ``hall``, ...) or ``custom``.
``seed``
    Integer or null: the seed used by the generator (informational).
``scanner``
    Scanner position in local coordinates, about 1.5 m above the floor (required).
``origin``, ``rotation_deg``
    World transform: ``world = Rz(rotation_deg) @ local + origin`` (default
    ``[0, 0, 0]`` and ``0``).
``materials``
    Optional ``{name: reflectivity}`` (0..1) adding to or overriding the built-in
    materials (:data:`glasscore.evaluation.simulate.physics.DEFAULT_REFLECTIVITY`).
``surfaces``
    List of opaque rectangles: ``{"center": [..], "u": [..], "v": [..], "width_m": w,
    "height_m": h, "material": "plaster", "label": "", "holes": [[u0, v0, u1, v1], ...]}``.
    ``u`` (width axis) and ``v`` (height axis) are orthogonal directions (normalised on
    load); the rectangle spans ``center ± u*w/2 ± v*h/2``. ``holes`` are cut-outs in
    the rectangle's own coordinates, metres from its ``-u/-v`` corner (``0 <= u0 < u1
    <= w``, ``0 <= v0 < v1 <= h``): use them for window and door openings in walls.
``boxes``
    List of opaque boxes: ``{"center": [..], "size": [sx, sy, sz], "yaw_deg": 0,
    "material": "wood", "label": "desk"}`` (rotated by ``yaw_deg`` about z).
``panes``
    List of glass panes or mirrors: ``{"kind": "window"|"door"|"curtain_wall_pane"|
    "mirror", "center", "u", "v", "width_m", "height_m", "label"}``. ``mirror`` panes
    reflect every ray, the others follow the glass model. Every pane is a ground-truth
    region.
``openings``
    List of open holes with no glass (``center``, ``u``, ``v``, ``width_m``,
    ``height_m``, ``label``): not geometry, only recorded so that scoring knows them;
    never a ground-truth glass region. The hole itself must be cut in a surface.
``simulation``
    Ignored on load; the scene folder writer records the step (or scan pattern), seed,
    physics preset and physics settings there.

Examples
--------
>>> s = Scene.from_json({"format": "glasscore.scene/1", "name": "box", "scanner": [0, 0, 1.5],
...                      "surfaces": [{"center": [3, 0, 1.5], "u": [0, 1, 0], "v": [0, 0, 1],
...                                    "width_m": 4, "height_m": 3, "material": "plaster"}]})
>>> Scene.from_json(s.to_json()) == s
True
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import InputFileError, ParameterError
from glasscore.io import atomic_path

SCENE_FORMAT = "glasscore.scene/1"
PANE_KINDS = ("window", "door", "curtain_wall_pane", "mirror")
_NAME_RE = re.compile(r"^[A-Za-z0-9_-]+$")

Vec3 = tuple[float, float, float]


def _vec3(value: Any, what: str) -> Vec3:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{what}: expected 3 numbers [x, y, z], got {value!r}") from exc
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"{what}: expected 3 finite numbers [x, y, z], got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _unit(value: Any, what: str) -> Vec3:
    x, y, z = _vec3(value, what)
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        raise ParameterError(f"{what}: expected a non-zero direction, got {value!r}")
    return (x / n, y / n, z / n)


def _positive(value: Any, what: str) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{what}: expected a positive number, got {value!r}") from exc
    if not math.isfinite(f) or f <= 0:
        raise ParameterError(f"{what}: expected a positive number, got {value!r}")
    return f


def _frame(u: Any, v: Any, what: str) -> tuple[Vec3, Vec3]:
    uu = _unit(u, f"{what}.u")
    vv = _unit(v, f"{what}.v")
    dot = sum(a * b for a, b in zip(uu, vv, strict=True))
    if abs(dot) > 1e-6:
        raise ParameterError(f"{what}: u and v must be orthogonal, got u.v = {dot:.3g}")
    return uu, vv


@dataclass(frozen=True)
class Rect:
    """An opaque planar rectangle, optionally with rectangular holes.

    Parameters
    ----------
    center : (x, y, z), metres, local frame
    u, v : (x, y, z)
        Orthogonal in-plane directions of the width and height (normalised here).
    width_m, height_m : float
        Extent along ``u`` and ``v``.
    material : str
        Name of a material with a reflectivity (see :mod:`.physics`).
    label : str
        What it is (``wall``, ``floor``, ``desk``...), kept for diagnostics.
    holes : tuple of (u0, v0, u1, v1)
        Cut-outs in metres from the rectangle's ``-u/-v`` corner.
    """

    center: Vec3
    u: Vec3
    v: Vec3
    width_m: float
    height_m: float
    material: str
    label: str = ""
    holes: tuple[tuple[float, float, float, float], ...] = ()

    def __post_init__(self) -> None:
        what = f"surface {self.label or self.material!r}"
        _check_rect(self, what)
        w, h = self.width_m, self.height_m
        holes = []
        for hole in self.holes:
            try:
                u0, v0, u1, v1 = (float(x) for x in hole)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"{what}: a hole must be [u0, v0, u1, v1], got {hole!r}"
                                     ) from exc
            tol = 1e-9
            if not (-tol <= u0 < u1 <= w + tol and -tol <= v0 < v1 <= h + tol):
                raise ParameterError(
                    f"{what}: hole {hole!r} must satisfy 0 <= u0 < u1 <= {w:g} and "
                    f"0 <= v0 < v1 <= {h:g}")
            holes.append((u0, v0, u1, v1))
        object.__setattr__(self, "holes", tuple(holes))
        if not isinstance(self.material, str) or not self.material:
            raise ParameterError(f"{what}: material must be a non-empty string")

    @property
    def normal(self) -> NDArray[np.float64]:
        """Unit normal ``u x v``, shape (3,)."""
        return np.cross(np.asarray(self.u), np.asarray(self.v))

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {"center": list(self.center), "u": list(self.u), "v": list(self.v),
                             "width_m": self.width_m, "height_m": self.height_m,
                             "material": self.material, "label": self.label}
        if self.holes:
            d["holes"] = [list(h) for h in self.holes]
        return d


@dataclass(frozen=True)
class Box:
    """An opaque box, ``size`` along its own x, y, z, rotated by ``yaw_deg`` about z."""

    center: Vec3
    size: Vec3
    material: str
    yaw_deg: float = 0.0
    label: str = ""

    def __post_init__(self) -> None:
        what = f"box {self.label or self.material!r}"
        object.__setattr__(self, "center", _vec3(self.center, f"{what}.center"))
        size = _vec3(self.size, f"{what}.size")
        for s in size:
            _positive(s, f"{what}.size")
        object.__setattr__(self, "size", size)
        yaw = float(self.yaw_deg)
        if not math.isfinite(yaw):
            raise ParameterError(f"{what}.yaw_deg must be finite, got {self.yaw_deg!r}")
        object.__setattr__(self, "yaw_deg", yaw)

    def faces(self) -> list[Rect]:
        """The six faces as rectangles with outward normals."""
        c = np.asarray(self.center)
        a = math.radians(self.yaw_deg)
        ex = np.array([math.cos(a), math.sin(a), 0.0])
        ey = np.array([-math.sin(a), math.cos(a), 0.0])
        ez = np.array([0.0, 0.0, 1.0])
        sx, sy, sz = self.size
        out = []
        # (normal axis, half size along it, u axis, width, v axis, height); u x v = normal
        for n, hn, u, w, v, h in (
            (ex, sx / 2, ey, sy, ez, sz), (-ex, sx / 2, -ey, sy, ez, sz),
            (ey, sy / 2, -ex, sx, ez, sz), (-ey, sy / 2, ex, sx, ez, sz),
            (ez, sz / 2, ex, sx, ey, sy), (-ez, sz / 2, ex, sx, -ey, sy),
        ):
            out.append(Rect(tuple(c + n * hn), tuple(u), tuple(v), w, h, self.material,
                            self.label))
        return out

    def to_json(self) -> dict[str, Any]:
        return {"center": list(self.center), "size": list(self.size), "yaw_deg": self.yaw_deg,
                "material": self.material, "label": self.label}


def _check_rect(obj: Any, what: str) -> None:
    """Validate and normalise a frozen rectangle's center, u/v frame, width and height."""
    object.__setattr__(obj, "center", _vec3(obj.center, f"{what}.center"))
    u, v = _frame(obj.u, obj.v, what)
    object.__setattr__(obj, "u", u)
    object.__setattr__(obj, "v", v)
    object.__setattr__(obj, "width_m", _positive(obj.width_m, f"{what}.width_m"))
    object.__setattr__(obj, "height_m", _positive(obj.height_m, f"{what}.height_m"))


@dataclass(frozen=True)
class Pane:
    """A glass pane or a mirror: a ground-truth region.

    ``kind`` is one of ``window``, ``door``, ``curtain_wall_pane`` (glass) or
    ``mirror``.
    """

    kind: str
    center: Vec3
    u: Vec3
    v: Vec3
    width_m: float
    height_m: float
    label: str = ""

    def __post_init__(self) -> None:
        if self.kind not in PANE_KINDS:
            raise ParameterError(f"pane kind must be one of {', '.join(PANE_KINDS)}, "
                                 f"got {self.kind!r}")
        _check_rect(self, f"pane {self.label or self.kind!r}")

    @property
    def is_mirror(self) -> bool:
        return self.kind == "mirror"

    @property
    def normal(self) -> NDArray[np.float64]:
        return np.cross(np.asarray(self.u), np.asarray(self.v))

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "center": list(self.center), "u": list(self.u),
                "v": list(self.v), "width_m": self.width_m, "height_m": self.height_m,
                "label": self.label}


@dataclass(frozen=True)
class Opening:
    """An open hole with no glass (a doorway): recorded, never a glass region."""

    center: Vec3
    u: Vec3
    v: Vec3
    width_m: float
    height_m: float
    label: str = ""

    def __post_init__(self) -> None:
        _check_rect(self, f"opening {self.label!r}")

    @property
    def normal(self) -> NDArray[np.float64]:
        return np.cross(np.asarray(self.u), np.asarray(self.v))

    def to_json(self) -> dict[str, Any]:
        return {"kind": "opening", "center": list(self.center), "u": list(self.u),
                "v": list(self.v), "width_m": self.width_m, "height_m": self.height_m,
                "label": self.label}


def rotation_z(angle_deg: float) -> NDArray[np.float64]:
    """Rotation matrix about z, shape (3, 3)."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Scene:
    """A complete scene: geometry, panes, openings, scanner and world transform.

    See the module docstring for the JSON schema.
    """

    name: str
    scanner: Vec3
    surfaces: tuple[Rect, ...] = ()
    boxes: tuple[Box, ...] = ()
    panes: tuple[Pane, ...] = ()
    openings: tuple[Opening, ...] = ()
    layout: str = "custom"
    seed: int | None = None
    origin: Vec3 = (0.0, 0.0, 0.0)
    rotation_deg: float = 0.0
    materials: tuple[tuple[str, float], ...] = field(default=())
    #: Further stations a survey of the layout sets up (local frame), after ``scanner``:
    #: the simulator's multi-station scenes (``write_building_folder``) scan from them.
    stations: tuple[Vec3, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            raise ParameterError(f"scene name must be letters, digits, '_' or '-', "
                                 f"got {self.name!r}")
        object.__setattr__(self, "scanner", _vec3(self.scanner, "scene.scanner"))
        object.__setattr__(self, "origin", _vec3(self.origin, "scene.origin"))
        object.__setattr__(self, "stations", tuple(_vec3(v, "scene.stations[]")
                                                   for v in self.stations))
        rot = float(self.rotation_deg)
        if not math.isfinite(rot):
            raise ParameterError(f"scene.rotation_deg must be finite, got {self.rotation_deg!r}")
        object.__setattr__(self, "rotation_deg", rot)
        for attr, typ in (("surfaces", Rect), ("boxes", Box), ("panes", Pane),
                          ("openings", Opening)):
            items = tuple(getattr(self, attr))
            for it in items:
                if not isinstance(it, typ):
                    raise ParameterError(f"scene.{attr}: expected {typ.__name__}, got {it!r}")
            object.__setattr__(self, attr, items)
        mats = []
        for name, refl in self.materials:
            r = float(refl)
            if not (0.0 <= r <= 1.0):
                raise ParameterError(f"material {name!r}: reflectivity must be in 0..1, "
                                     f"got {refl!r}")
            mats.append((str(name), r))
        object.__setattr__(self, "materials", tuple(sorted(mats)))
        for rect in self.surfaces:
            if rect.material in ("glass", "mirror"):
                raise ParameterError(f"surface {rect.label!r}: glass and mirrors must be given "
                                     "as panes (they are ground-truth regions), not surfaces")
        if not self.surfaces and not self.boxes and not self.panes:
            raise ParameterError(f"scene {self.name!r} has no geometry")

    # -- transform -----------------------------------------------------------------
    @property
    def rotation(self) -> NDArray[np.float64]:
        """Local -> world rotation, shape (3, 3)."""
        return rotation_z(self.rotation_deg)

    def to_world(self, points: NDArray[np.float64], /) -> NDArray[np.float64]:
        """Local points (N, 3) -> world points (N, 3), metres."""
        return np.asarray(points, dtype=np.float64) @ self.rotation.T + np.asarray(self.origin)

    def vector_to_world(self, vectors: NDArray[np.float64], /) -> NDArray[np.float64]:
        """Local directions (N, 3) -> world directions (rotation only)."""
        return np.asarray(vectors, dtype=np.float64) @ self.rotation.T

    def all_stations(self) -> list[Vec3]:
        """``scanner`` and then ``stations``: every station of the layout (local frame)."""
        return [self.scanner, *self.stations]

    @property
    def scanner_world(self) -> NDArray[np.float64]:
        """Scanner position in world coordinates, shape (3,)."""
        return self.to_world(np.asarray(self.scanner)[None, :])[0]

    def with_transform(self, *, origin: Sequence[float] | None = None,
                       rotation_deg: float | None = None) -> Scene:
        """A copy with another world transform (the local geometry is unchanged)."""
        return replace(self,
                       origin=self.origin if origin is None else _vec3(origin, "origin"),
                       rotation_deg=self.rotation_deg if rotation_deg is None
                       else float(rotation_deg))

    # -- JSON ------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        """The scene as a JSON-ready dict (schema in the module docstring)."""
        return {
            "format": SCENE_FORMAT,
            "name": self.name,
            "layout": self.layout,
            "seed": self.seed,
            "scanner": list(self.scanner),
            "origin": list(self.origin),
            "rotation_deg": self.rotation_deg,
            "materials": dict(self.materials),
            "surfaces": [r.to_json() for r in self.surfaces],
            "boxes": [b.to_json() for b in self.boxes],
            "panes": [p.to_json() for p in self.panes],
            "openings": [o.to_json() for o in self.openings],
            **({"stations": [list(v) for v in self.stations]} if self.stations else {}),
        }

    @classmethod
    def from_json(cls, doc: Mapping[str, Any], /) -> Scene:
        """Build a scene from its JSON dict; raises ParameterError on bad content."""
        if not isinstance(doc, Mapping):
            raise ParameterError(f"scene JSON must be an object, got {type(doc).__name__}")
        fmt = doc.get("format")
        if fmt != SCENE_FORMAT:
            raise ParameterError(f"scene JSON 'format' must be {SCENE_FORMAT!r}, got {fmt!r}")
        known = {"format", "name", "layout", "seed", "scanner", "origin", "rotation_deg",
                 "materials", "surfaces", "boxes", "panes", "openings", "simulation",
                 "stations"}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise ParameterError(f"scene JSON: unknown key(s) {', '.join(unknown)}; "
                                 f"expected some of {', '.join(sorted(known))}")
        for key in ("name", "scanner"):
            if key not in doc:
                raise ParameterError(f"scene JSON: missing required key {key!r}")

        def items(key: str) -> list[Mapping[str, Any]]:
            val = doc.get(key, [])
            if not isinstance(val, list) or not all(isinstance(x, Mapping) for x in val):
                raise ParameterError(f"scene JSON: {key!r} must be a list of objects")
            return val

        def build(typ: type, d: Mapping[str, Any], where: str, allowed: set[str]) -> Any:
            extra = sorted(set(d) - allowed)
            if extra:
                raise ParameterError(f"scene JSON {where}: unknown key(s) {', '.join(extra)}")
            try:
                return typ(**d)
            except TypeError as exc:
                raise ParameterError(f"scene JSON {where}: {exc}") from exc

        rect_keys = {"center", "u", "v", "width_m", "height_m", "material", "label", "holes"}
        surfaces = []
        for i, d in enumerate(items("surfaces")):
            d = dict(d)
            d["holes"] = tuple(tuple(h) for h in d.get("holes", ()))
            surfaces.append(build(Rect, d, f"surfaces[{i}]", rect_keys))
        boxes = [build(Box, d, f"boxes[{i}]", {"center", "size", "yaw_deg", "material", "label"})
                 for i, d in enumerate(items("boxes"))]
        pane_keys = {"kind", "center", "u", "v", "width_m", "height_m", "label"}
        panes = [build(Pane, d, f"panes[{i}]", pane_keys) for i, d in enumerate(items("panes"))]
        openings = []
        for i, d in enumerate(items("openings")):
            d = dict(d)
            if d.pop("kind", "opening") != "opening":
                raise ParameterError(f"scene JSON openings[{i}]: kind must be 'opening'")
            openings.append(build(Opening, d, f"openings[{i}]", pane_keys - {"kind"}))
        mats = doc.get("materials", {}) or {}
        if not isinstance(mats, Mapping):
            raise ParameterError("scene JSON: 'materials' must be an object {name: reflectivity}")
        seed = doc.get("seed")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
            raise ParameterError(f"scene JSON: 'seed' must be an integer or null, got {seed!r}")
        return cls(
            name=doc["name"], scanner=doc["scanner"], surfaces=tuple(surfaces),
            boxes=tuple(boxes), panes=tuple(panes), openings=tuple(openings),
            layout=str(doc.get("layout", "custom")), seed=seed,
            origin=doc.get("origin", (0.0, 0.0, 0.0)),
            rotation_deg=doc.get("rotation_deg", 0.0),
            materials=tuple((str(k), v) for k, v in mats.items()),
            stations=tuple(tuple(v) for v in doc.get("stations", ()) or ()),
        )


def load_scene_json(path: str | os.PathLike[str], /) -> Scene:
    """Read a scene JSON file (schema in the module docstring)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise InputFileError(f"scene file {p} does not exist") from exc
    except OSError as exc:
        raise InputFileError(f"cannot read scene file {p}: {exc.strerror}") from exc
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputFileError(f"scene file {p} is not valid JSON: {exc.msg} at line "
                             f"{exc.lineno}") from exc
    try:
        return Scene.from_json(doc)
    except ParameterError as exc:
        raise ParameterError(f"scene file {p}: {exc}") from exc


def save_scene_json(scene: Scene, path: str | os.PathLike[str], /) -> Path:
    """Write a scene JSON file (atomically: temporary name, then rename)."""
    p = Path(path)
    with atomic_path(p) as tmp:
        tmp.write_text(json.dumps(scene.to_json(), indent=1) + "\n", encoding="utf-8")
    return p
