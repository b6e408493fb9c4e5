"""Vectorised numpy ray casting against planar rectangles.

Why numpy and not a ray engine (Embree, Open3D's RaycastingScene): the scenes are a few
hundred rectangles, every primary ray starts at the scanner, and the rays lie on a
regular azimuth/elevation grid. That structure makes a plain numpy kernel fast enough
without a new dependency:

* the ray grid is cut into angular tiles (about 4 x 4 degrees, or 32 x 32 rays at
  coarse steps); every rectangle is split, for culling only, into pieces whose bounding
  cones (seen from the scanner) are tested against each tile's azimuth/elevation box, so
  a tile tests only the few rectangles that can be hit there;
* a tile's rays are tested against its candidate rectangles with three small matrix
  products (``D @ N``, ``D @ U``, ``D @ V``) and elementwise work on a (rays x
  candidates) array, then the nearest hit per ray is taken (``argmin``);
* secondary rays (specular reflections off glass and mirrors) start anywhere; they are
  few and are tested against all rectangles in chunks bounded to ~4 M ray-rectangle
  pairs.

A 42 M-ray scan (0.036 degree, the hall: 39.9 M points) then holds one band of rows at a
time (peak resident memory about 0.9 GiB) and took 87 s including LAZ writing and truth
extraction on two cores; the 0.5-degree scans of the tests take well under a second.

All coordinates here are local and *relative to the scanner* (the scanner is the
origin), which keeps float64 precision independent of national-grid offsets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import ParameterError

from .model import Rect, Scene
from .physics import GLASS, MIRROR, OPAQUE, reflectivity_table

_EDGE_TOL = 1e-7  # metres: inclusive rectangle bounds, closes seams between rectangles
_MAX_PAIRS = 4_000_000


@dataclass(frozen=True)
class Geometry:
    """A scene compiled to rectangle arrays, scanner-relative local coordinates.

    Attributes
    ----------
    center, u, v, normal : ndarray of shape (M, 3)
        Rectangle centres (metres, relative to the scanner) and unit axes.
    half_w, half_h : ndarray of shape (M,)
        Half extents along ``u`` and ``v``, metres.
    reflectivity : ndarray of shape (M,)
    optic : ndarray of shape (M,), int8
        :data:`~.physics.OPAQUE`, :data:`~.physics.GLASS` or :data:`~.physics.MIRROR`.
    pane : ndarray of shape (M,), int32
        Index into ``scene.panes`` for glass/mirror rectangles, -1 otherwise.
    labels : list of str
        What each rectangle is, for diagnostics.
    """

    center: NDArray[np.float64]
    u: NDArray[np.float64]
    v: NDArray[np.float64]
    normal: NDArray[np.float64]
    half_w: NDArray[np.float64]
    half_h: NDArray[np.float64]
    reflectivity: NDArray[np.float64]
    optic: NDArray[np.int8]
    pane: NDArray[np.int32]
    labels: tuple[str, ...]

    @property
    def size(self) -> int:
        return int(self.center.shape[0])


def split_holes(rect: Rect, /) -> list[Rect]:
    """Split a rectangle with holes into hole-free rectangles covering the same area.

    Uses the grid of all hole edges, keeps the cells outside every hole and merges
    runs of kept cells along ``u``.
    """
    if not rect.holes:
        return [rect]
    us = sorted({0.0, rect.width_m, *(h[0] for h in rect.holes), *(h[2] for h in rect.holes)})
    vs = sorted({0.0, rect.height_m, *(h[1] for h in rect.holes), *(h[3] for h in rect.holes)})
    c = np.asarray(rect.center)
    u = np.asarray(rect.u)
    v = np.asarray(rect.v)
    corner = c - u * rect.width_m / 2 - v * rect.height_m / 2
    out: list[Rect] = []
    for j in range(len(vs) - 1):
        v0, v1 = vs[j], vs[j + 1]
        if v1 - v0 < 1e-9:
            continue
        vm = (v0 + v1) / 2
        run_start: float | None = None
        for i in range(len(us)):
            keep = False
            if i < len(us) - 1:
                um = (us[i] + us[i + 1]) / 2
                keep = us[i + 1] - us[i] > 1e-9 and not any(
                    h[0] < um < h[2] and h[1] < vm < h[3] for h in rect.holes)
            if keep and run_start is None:
                run_start = us[i]
            elif not keep and run_start is not None:
                u0, u1 = run_start, us[i]
                center = corner + u * (u0 + u1) / 2 + v * (v0 + v1) / 2
                out.append(Rect(tuple(center), rect.u, rect.v, u1 - u0, v1 - v0,
                                rect.material, rect.label))
                run_start = None
    return out


def compile_scene(scene: Scene, /) -> Geometry:
    """Flatten a scene into rectangle arrays relative to its scanner (local frame)."""
    refl_table = reflectivity_table(scene.materials)
    rects: list[tuple[Rect, int, int, float]] = []  # rect, optic, pane index, reflectivity

    def add_opaque(rect: Rect) -> None:
        if rect.material not in refl_table:
            raise ParameterError(
                f"unknown material {rect.material!r} on {rect.label or 'a surface'}; "
                f"known: {', '.join(sorted(refl_table))} (add it to the scene's 'materials')")
        for piece in split_holes(rect):
            rects.append((piece, OPAQUE, -1, refl_table[rect.material]))

    for rect in scene.surfaces:
        add_opaque(rect)
    for box in scene.boxes:
        for face in box.faces():
            add_opaque(face)
    for k, pane in enumerate(scene.panes):
        rect = Rect(pane.center, pane.u, pane.v, pane.width_m, pane.height_m,
                    "mirror" if pane.is_mirror else "glass", pane.label or pane.kind)
        rects.append((rect, MIRROR if pane.is_mirror else GLASS, k, 0.0))
    s = np.asarray(scene.scanner)
    center = np.array([r.center for r, *_ in rects]) - s
    u = np.array([r.u for r, *_ in rects])
    v = np.array([r.v for r, *_ in rects])
    return Geometry(
        center=center, u=u, v=v, normal=np.cross(u, v),
        half_w=np.array([r.width_m / 2 for r, *_ in rects]),
        half_h=np.array([r.height_m / 2 for r, *_ in rects]),
        reflectivity=np.array([x[3] for x in rects]),
        optic=np.array([x[1] for x in rects], dtype=np.int8),
        pane=np.array([x[2] for x in rects], dtype=np.int32),
        labels=tuple(r.label or r.material for r, *_ in rects),
    )


def intersect(geom: Geometry, dirs: NDArray[np.float64], /, *,
              origins: NDArray[np.float64] | None = None,
              candidates: NDArray[np.intp] | None = None,
              t_min: NDArray[np.float64] | float = 1e-9,
              exclude: NDArray[np.intp] | None = None,
              ) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Nearest rectangle hit of each ray.

    Parameters
    ----------
    geom : Geometry
    dirs : ndarray of shape (K, 3)
        Unit ray directions.
    origins : ndarray of shape (K, 3), optional
        Ray origins, metres relative to the scanner; None = all at the scanner.
    candidates : ndarray of int, optional
        Rectangle indices to test (default all).
    t_min : float or ndarray of shape (K,)
        Hits at ``t <= t_min`` are ignored.
    exclude : ndarray of shape (K,), optional
        Per ray, one rectangle index to ignore (-1 = none).

    Returns
    -------
    t : ndarray of shape (K,)
        Distance along the ray to the nearest hit, ``inf`` if none.
    index : ndarray of shape (K,)
        Rectangle index of the hit, -1 if none.
    """
    k = dirs.shape[0]
    cand = np.arange(geom.size) if candidates is None else np.asarray(candidates, dtype=np.intp)
    if k == 0 or cand.size == 0:
        return np.full(k, np.inf), np.full(k, -1, dtype=np.intp)
    c = geom.center[cand]
    n = geom.normal[cand]
    u = geom.u[cand]
    v = geom.v[cand]
    cn = np.einsum("ij,ij->i", c, n)
    cu = np.einsum("ij,ij->i", c, u)
    cv = np.einsum("ij,ij->i", c, v)
    dn = dirs @ n.T
    du = dirs @ u.T
    dv = dirs @ v.T
    if origins is None:
        num = np.broadcast_to(cn, dn.shape)
        a0 = -cu
        b0 = -cv
    else:
        num = cn[None, :] - origins @ n.T
        a0 = origins @ u.T - cu[None, :]
        b0 = origins @ v.T - cv[None, :]
    tmin = np.asarray(t_min, dtype=np.float64)
    tmin = tmin[:, None] if tmin.ndim == 1 else tmin
    # rays parallel to a plane give inf/nan here; they fail the tests below
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / dn
        a = a0 + t * du
        b = b0 + t * dv
        ok = np.abs(a) <= geom.half_w[cand] + _EDGE_TOL
        ok &= np.abs(b) <= geom.half_h[cand] + _EDGE_TOL
        ok &= t > tmin
    ok &= np.isfinite(t)
    if exclude is not None:
        ok &= cand[None, :] != np.asarray(exclude)[:, None]
    t = np.where(ok, t, np.inf)
    j = np.argmin(t, axis=1)
    tbest = t[np.arange(k), j]
    idx = np.where(np.isfinite(tbest), cand[j], -1)
    return tbest, idx


def _unit_directions(el_deg: NDArray[np.float64], az_deg: NDArray[np.float64],
                     ) -> NDArray[np.float64]:
    """Unit vectors (K, 3) for elevations and azimuths (K,), degrees."""
    el, az = np.radians(el_deg), np.radians(az_deg)
    ce = np.cos(el)
    return np.stack([ce * np.cos(az), ce * np.sin(az), np.sin(el)], axis=1)


@dataclass(frozen=True)
class RayGrid:
    """The scanner's spherical ray grid.

    Row ``i`` has elevation ``90 - (i + 0.5) * step_deg`` (rows stop at
    ``min_elevation_deg``); column ``j`` has azimuth ``-180 + (j + 0.5) * step_deg``
    (local frame, ``azimuth = atan2(dy, dx)``).
    """

    step_deg: float
    min_elevation_deg: float = -60.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.step_deg) and 0.005 <= self.step_deg <= 10.0):
            raise ParameterError(f"angular step must be in 0.005..10 degrees, got {self.step_deg}")

    @property
    def n_cols(self) -> int:
        return math.floor(360.0 / self.step_deg + 1e-9)

    @property
    def n_rows(self) -> int:
        return math.floor((90.0 - self.min_elevation_deg) / self.step_deg - 0.5 + 1e-9) + 1

    @property
    def n_rays(self) -> int:
        return self.n_rows * self.n_cols

    def elevation_deg(self, rows: NDArray[np.intp] | int) -> NDArray[np.float64]:
        return 90.0 - (np.asarray(rows, dtype=np.float64) + 0.5) * self.step_deg

    def azimuth_deg(self, cols: NDArray[np.intp] | int) -> NDArray[np.float64]:
        return -180.0 + (np.asarray(cols, dtype=np.float64) + 0.5) * self.step_deg

    def directions(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> NDArray[np.float64]:
        """Unit directions (K, 3) for ray grid indices ``rows``, ``cols`` (K,)."""
        return _unit_directions(self.elevation_deg(rows), self.azimuth_deg(cols))

    @property
    def tile_size(self) -> int:
        """Rays per tile side: about 4 degrees, at least 32 rays."""
        return max(32, round(4.0 / self.step_deg))

    @property
    def tile_shape(self) -> tuple[int, int]:
        """Rows and columns of a culling tile (a band of the scan is one tile row)."""
        ts = self.tile_size
        return ts, ts

    @property
    def pad_deg(self) -> float:
        """Angular margin of a tile's culling box, degrees."""
        return self.step_deg

    @property
    def azimuth_step_deg(self) -> float:
        """Angle between neighbouring columns, degrees."""
        return self.step_deg

    def describe(self) -> dict[str, object]:
        """The pattern as recorded in ``scene.json``."""
        return {"pattern": "tls", "step_deg": self.step_deg,
                "min_elevation_deg": self.min_elevation_deg}


#: Elevations (degrees) of the 64 channels of a Hesai Pandar QT64, as shipped in Hesai's
#: own driver (HesaiTechnology/HesaiLidar_General_SDK, src/PandarGeneralRaw/include/
#: pandarGeneral/pandarQT.h, ``pandarQT_elev_angle_map``): -52.1..+52.1 degrees (104.3
#: degrees), 1.45 degrees apart at the horizon and 2.34 degrees at the edges.
PANDAR_QT64_ELEVATIONS_DEG: tuple[float, ...] = (
    -52.121, -49.785, -47.577, -45.477, -43.465, -41.528, -39.653, -37.831,
    -36.055, -34.320, -32.619, -30.950, -29.308, -27.690, -26.094, -24.517,
    -22.964, -21.420, -19.889, -18.372, -16.865, -15.368, -13.880, -12.399,
    -10.925, -9.457, -7.994, -6.535, -5.079, -3.626, -2.175, -0.725,
    0.725, 2.175, 3.626, 5.079, 6.534, 7.993, 9.456, 10.923,
    12.397, 13.877, 15.365, 16.861, 18.368, 19.885, 21.415, 22.959,
    24.524, 26.101, 27.697, 29.315, 30.957, 32.627, 34.328, 36.064,
    37.840, 39.662, 41.537, 43.475, 45.487, 47.587, 49.795, 52.133)

#: Horizontal step of the Pandar QT64 at 10 Hz, degrees (0.6 degrees, the step of the
#: measured table in ``real-glass-returns.md``).
PANDAR_QT64_AZIMUTH_STEP_DEG = 0.6

#: Azimuth offsets (degrees) of the same 64 channels, in the order of
#: :data:`PANDAR_QT64_ELEVATIONS_DEG`: each channel fires this far from the encoder's
#: azimuth (the same driver header, ``pandarQT_horizatal_azimuth_offset_map``): four
#: banks of 16, at +6.0..+8.7, -4.9..-5.3, +5.5..+5.9 and -5.3..-7.9 degrees.
PANDAR_QT64_AZIMUTH_OFFSETS_DEG: tuple[float, ...] = (
    8.736, 8.314, 7.964, 7.669, 7.417, 7.198, 7.007, 6.838,
    6.688, 6.554, 6.434, 6.326, 6.228, 6.140, 6.059, 5.987,
    -5.270, -5.216, -5.167, -5.123, -5.083, -5.047, -5.016, -4.988,
    -4.963, -4.942, -4.924, -4.910, -4.898, -4.889, -4.884, -4.881,
    5.493, 5.496, 5.502, 5.512, 5.525, 5.541, 5.561, 5.584,
    5.611, 5.642, 5.676, 5.716, 5.759, 5.808, 5.862, 5.921,
    -5.330, -5.396, -5.469, -5.550, -5.640, -5.740, -5.850, -5.974,
    -6.113, -6.269, -6.447, -6.651, -6.887, -7.163, -7.493, -7.892)


@dataclass(frozen=True)
class RingGrid:
    """A multi-ring spinning lidar: fixed ring elevations, a constant azimuth step, 360°.

    The same interface as :class:`RayGrid`, so the scan code takes either. Row ``i`` is
    the ``i``-th ring from the top (elevations are sorted downwards); column ``j`` has
    azimuth ``-180 + (j + 0.5) * azimuth_step_deg / frames`` (local frame,
    ``azimuth = atan2(dy, dx)``). ``frames`` > 1 stacks that many revolutions of a
    still sensor, each turned by ``1 / frames`` of a step (a spinning lidar's firing
    azimuths are not locked to the frame): column ``j`` belongs to frame
    ``j % frames``.

    ``azimuth_offsets_deg`` (one per ring, in the order of ``elevations_deg``; empty for
    none) are the channels' own azimuth offsets: ring ``i`` fires that far from the
    encoder's azimuth, so the rings do not share one azimuth comb. A still sensor's
    turn covers the full circle on every ring, so only each offset modulo the step
    changes where the rays go: column ``j`` of ring ``i`` points at the column's
    azimuth plus that remainder.

    Examples
    --------
    >>> g = RingGrid.pandar_qt64()
    >>> g.n_rows, g.n_cols, round(float(g.elevation_deg(0) - g.elevation_deg(63)), 1)
    (64, 600, 104.3)
    """

    elevations_deg: tuple[float, ...]
    azimuth_step: float = PANDAR_QT64_AZIMUTH_STEP_DEG
    frames: int = 1
    name: str = "ring"
    azimuth_offsets_deg: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        raw = [float(e) for e in self.elevations_deg]
        offsets = [float(o) for o in self.azimuth_offsets_deg]
        if offsets and len(offsets) != len(raw):
            raise ParameterError(f"{len(offsets)} azimuth offsets for {len(raw)} rings")
        if not all(math.isfinite(o) and abs(o) <= 180.0 for o in offsets):
            raise ParameterError("azimuth offsets must be finite, within 180 degrees")
        order = sorted(range(len(raw)), key=lambda i: raw[i], reverse=True)
        el = tuple(raw[i] for i in order)
        if not el or not all(math.isfinite(e) and -90.0 < e < 90.0 for e in el):
            raise ParameterError("ring elevations must be finite, in (-90, 90) degrees")
        if len(set(el)) != len(el):
            raise ParameterError("ring elevations must differ")
        object.__setattr__(self, "elevations_deg", el)
        object.__setattr__(self, "azimuth_offsets_deg",
                           tuple(offsets[i] for i in order) if offsets else ())
        if not (math.isfinite(self.azimuth_step) and 0.005 <= self.azimuth_step <= 10.0):
            raise ParameterError(f"azimuth step must be in 0.005..10 degrees, got "
                                 f"{self.azimuth_step}")
        if isinstance(self.frames, bool) or not isinstance(self.frames, int) or not (
                1 <= self.frames <= 1000):
            raise ParameterError(f"frames must be an integer 1..1000, got {self.frames!r}")

    @classmethod
    def pandar_qt64(cls, *, frames: int = 1,
                    azimuth_step_deg: float = PANDAR_QT64_AZIMUTH_STEP_DEG,
                    azimuth_offsets: bool = False) -> RingGrid:
        """The 64 rings of a Hesai Pandar QT64 (:data:`PANDAR_QT64_ELEVATIONS_DEG`), with
        ``azimuth_offsets`` its channels' own azimuth offsets as well
        (:data:`PANDAR_QT64_AZIMUTH_OFFSETS_DEG`, pattern ``ring64-offsets``)."""
        if azimuth_offsets:
            return cls(PANDAR_QT64_ELEVATIONS_DEG, azimuth_step_deg, frames,
                       "ring64-offsets", PANDAR_QT64_AZIMUTH_OFFSETS_DEG)
        return cls(PANDAR_QT64_ELEVATIONS_DEG, azimuth_step_deg, frames, "ring64")

    @property
    def step_deg(self) -> float:
        """Angle between neighbouring columns (all frames together), degrees."""
        return self.azimuth_step / self.frames

    @property
    def azimuth_step_deg(self) -> float:
        """The sensor's own azimuth step (one frame), degrees."""
        return self.azimuth_step

    @property
    def n_cols(self) -> int:
        return math.floor(360.0 / self.azimuth_step + 1e-9) * self.frames

    @property
    def n_rows(self) -> int:
        return len(self.elevations_deg)

    @property
    def n_rays(self) -> int:
        return self.n_rows * self.n_cols

    def elevation_deg(self, rows: NDArray[np.intp] | int) -> NDArray[np.float64]:
        return np.asarray(self.elevations_deg, dtype=np.float64)[np.asarray(rows)]

    def azimuth_deg(self, cols: NDArray[np.intp] | int) -> NDArray[np.float64]:
        return -180.0 + (np.asarray(cols, dtype=np.float64) + 0.5) * self.step_deg

    def frame_of(self, cols: NDArray[np.intp]) -> NDArray[np.intp]:
        """The revolution each column belongs to."""
        return np.asarray(cols) % self.frames

    def ring_phase_deg(self, rows: NDArray[np.intp] | int) -> NDArray[np.float64]:
        """How far each ring's rays lie past their column's azimuth: its azimuth offset
        modulo the step (0 without offsets), degrees in ``[0, step)``."""
        if not self.azimuth_offsets_deg:
            return np.zeros(np.shape(rows), dtype=np.float64)
        off = np.asarray(self.azimuth_offsets_deg, dtype=np.float64)[np.asarray(rows)]
        return np.mod(off, self.step_deg)

    def directions(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> NDArray[np.float64]:
        """Unit directions (K, 3) for ray grid indices ``rows``, ``cols`` (K,)."""
        return _unit_directions(self.elevation_deg(rows),
                                self.azimuth_deg(cols) + self.ring_phase_deg(rows))

    @property
    def tile_shape(self) -> tuple[int, int]:
        """8 rings by about 4 degrees of azimuth."""
        return 8, max(8, round(4.0 / self.step_deg))

    @property
    def tile_size(self) -> int:
        return self.tile_shape[0]

    @property
    def pad_deg(self) -> float:
        # a ring's phase is under one step (ring_phase_deg): one step more covers it
        return self.azimuth_step * (2.0 if self.azimuth_offsets_deg else 1.0)

    def describe(self) -> dict[str, object]:
        """The pattern as recorded in ``scene.json``."""
        out: dict[str, object] = {
            "pattern": self.name, "azimuth_step_deg": self.azimuth_step,
            "frames": self.frames, "elevations_deg": list(self.elevations_deg)}
        if self.azimuth_offsets_deg:
            out["azimuth_offsets_deg"] = list(self.azimuth_offsets_deg)
        return out


ScanPattern = RayGrid | RingGrid

#: Scan pattern names (``--pattern``): ``tls`` (a :class:`RayGrid` with ``step_deg``),
#: ``ring64`` (:meth:`RingGrid.pandar_qt64`; ``step_deg``, if given, is its azimuth step)
#: and ``ring64-offsets`` (the same with its channels' azimuth offsets).
SCAN_PATTERNS = ("tls", "ring64", "ring64-offsets")


def scan_pattern(name: str, /, *, step_deg: float | None = None, frames: int = 1,
                 min_elevation_deg: float = -60.0) -> ScanPattern:
    """Build a named scan pattern (:data:`SCAN_PATTERNS`)."""
    if name == "tls":
        if step_deg is None:
            raise ParameterError("the tls pattern needs an angular step (step_deg)")
        if frames != 1:
            raise ParameterError("frames applies to ring patterns only")
        return RayGrid(float(step_deg), min_elevation_deg)
    if name in ("ring64", "ring64-offsets"):
        return RingGrid.pandar_qt64(
            frames=frames,
            azimuth_step_deg=PANDAR_QT64_AZIMUTH_STEP_DEG if step_deg is None
            else float(step_deg), azimuth_offsets=name == "ring64-offsets")
    raise ParameterError(f"unknown scan pattern {name!r}; expected one of "
                         f"{', '.join(SCAN_PATTERNS)}")


class Tracer:
    """Nearest-hit queries against a compiled scene, with angular culling for rays
    from the scanner on a :class:`RayGrid`.
    """

    def __init__(self, geom: Geometry, grid: RayGrid | RingGrid) -> None:
        self.geom = geom
        self.grid = grid
        self._pieces = _culling_pieces(geom)
        self._tile_cache: dict[tuple[int, int], NDArray[np.intp]] = {}

    def tile_of(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> NDArray[np.intp]:
        tr, tc = self.grid.tile_shape
        n_tc = -(-self.grid.n_cols // tc)
        return (np.asarray(rows) // tr) * n_tc + np.asarray(cols) // tc

    def tile_candidates(self, tr: int, tc: int) -> NDArray[np.intp]:
        """Rectangles that a ray of tile (row block ``tr``, column block ``tc``) may hit."""
        key = (tr, tc)
        hit = self._tile_cache.get(key)
        if hit is not None:
            return hit
        g = self.grid
        ts_r, ts_c = g.tile_shape
        r0, r1 = tr * ts_r, min(g.n_rows, (tr + 1) * ts_r) - 1
        c0, c1 = tc * ts_c, min(g.n_cols, (tc + 1) * ts_c) - 1
        pad = math.radians(g.pad_deg)
        el_hi = math.radians(float(g.elevation_deg(r0))) + pad
        el_lo = math.radians(float(g.elevation_deg(r1))) - pad
        az_a = math.radians(float(g.azimuth_deg(c0)))
        az_b = math.radians(float(g.azimuth_deg(c1)))
        az_mid = (az_a + az_b) / 2
        az_half = (az_b - az_a) / 2 + pad
        p_el, p_az, p_alpha, p_daz, parent = self._pieces
        ok = (p_el - p_alpha <= el_hi) & (p_el + p_alpha >= el_lo)
        daz = np.abs(np.mod(p_az - az_mid + math.pi, 2 * math.pi) - math.pi)
        ok &= daz <= p_daz + az_half
        cand = np.unique(parent[ok])
        if len(self._tile_cache) < 200_000:
            self._tile_cache[key] = cand
        return cand

    def trace_from_scanner(self, rows: NDArray[np.intp], cols: NDArray[np.intp],
                           dirs: NDArray[np.float64], /, *,
                           t_min: NDArray[np.float64] | None = None,
                           exclude: NDArray[np.intp] | None = None,
                           ) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """Nearest hits of grid rays from the scanner; rays are grouped by tile."""
        k = dirs.shape[0]
        t_out = np.full(k, np.inf)
        i_out = np.full(k, -1, dtype=np.intp)
        if k == 0:
            return t_out, i_out
        n_tc = -(-self.grid.n_cols // self.grid.tile_shape[1])
        tile = self.tile_of(rows, cols)
        order = np.argsort(tile, kind="stable")
        tiles_sorted = tile[order]
        starts = np.flatnonzero(np.r_[True, tiles_sorted[1:] != tiles_sorted[:-1]])
        ends = np.r_[starts[1:], k]
        tmin_all = np.full(k, 1e-9) if t_min is None else t_min
        for s, e in zip(starts, ends, strict=True):
            sel = order[s:e]
            tid = int(tiles_sorted[s])
            cand = self.tile_candidates(tid // n_tc, tid % n_tc)
            t, idx = intersect(self.geom, dirs[sel], candidates=cand, t_min=tmin_all[sel],
                               exclude=None if exclude is None else exclude[sel])
            t_out[sel] = t
            i_out[sel] = idx
        return t_out, i_out

    def trace_general(self, origins: NDArray[np.float64], dirs: NDArray[np.float64], /, *,
                      exclude: NDArray[np.intp] | None = None,
                      ) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """Nearest hits of rays with arbitrary origins, against all rectangles."""
        k = dirs.shape[0]
        t_out = np.full(k, np.inf)
        i_out = np.full(k, -1, dtype=np.intp)
        chunk = max(256, _MAX_PAIRS // max(1, self.geom.size))
        for s in range(0, k, chunk):
            sl = slice(s, min(k, s + chunk))
            t, idx = intersect(self.geom, dirs[sl], origins=origins[sl], t_min=1e-7,
                               exclude=None if exclude is None else exclude[sl])
            t_out[sl] = t
            i_out[sl] = idx
        return t_out, i_out


def _culling_pieces(geom: Geometry) -> tuple[NDArray[np.float64], ...]:
    """Split rectangles into pieces and return each piece's bounding cone from the
    scanner: elevation, azimuth, angular radius, azimuth half-width (radians), parent.
    """
    centers: list[NDArray[np.float64]] = []
    radii: list[NDArray[np.float64]] = []
    parents: list[NDArray[np.intp]] = []
    for m in range(geom.size):
        c, u, v = geom.center[m], geom.u[m], geom.v[m]
        hw, hh = geom.half_w[m], geom.half_h[m]
        # closest point of the rectangle to the scanner (origin)
        a = np.clip(-c @ u, -hw, hw)
        b = np.clip(-c @ v, -hh, hh)
        dmin = float(np.linalg.norm(c + a * u + b * v))
        size = max(0.2, 0.3 * dmin)
        nu = int(min(64, max(1, math.ceil(2 * hw / size))))
        nv = int(min(64, max(1, math.ceil(2 * hh / size))))
        au = (np.arange(nu) + 0.5) / nu * 2 * hw - hw
        bv = (np.arange(nv) + 0.5) / nv * 2 * hh - hh
        aa, bb = np.meshgrid(au, bv, indexing="ij")
        pc = c + aa.reshape(-1, 1) * u + bb.reshape(-1, 1) * v
        centers.append(pc)
        radii.append(np.full(pc.shape[0], math.hypot(hw / nu, hh / nv) * (1 + 1e-6) + 1e-6))
        parents.append(np.full(pc.shape[0], m, dtype=np.intp))
    pc = np.concatenate(centers)
    rad = np.concatenate(radii)
    dist = np.linalg.norm(pc, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.where(dist > rad, np.arcsin(np.clip(rad / np.maximum(dist, 1e-12), 0, 1)),
                         math.pi)
        el = np.arcsin(np.clip(pc[:, 2] / np.maximum(dist, 1e-12), -1, 1))
    az = np.arctan2(pc[:, 1], pc[:, 0])
    full = np.abs(el) + alpha >= math.pi / 2 - 1e-9
    with np.errstate(invalid="ignore"):
        daz = np.where(full, 4 * math.pi,
                       np.arcsin(np.clip(np.sin(np.minimum(alpha, math.pi / 2))
                                         / np.maximum(np.cos(el), 1e-12), 0, 1)))
    return el, az, alpha, daz, np.concatenate(parents)


def reflect(dirs: NDArray[np.float64], normals: NDArray[np.float64]) -> NDArray[np.float64]:
    """Specular reflection of unit directions (K, 3) about planes with normals (K, 3)."""
    return dirs - 2.0 * np.einsum("ij,ij->i", dirs, normals)[:, None] * normals

