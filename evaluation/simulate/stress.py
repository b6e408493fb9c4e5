"""Real-scan stresses: a simulated scene folder made to fail the way real scans do.

:func:`stress_scene` copies a scene folder (its scan, sidecar, ``scene.json`` and truth)
with one stress applied to the scan, and the truth cut down to the points that remain,
so that the suite (``glasscore-eval suite STRESSED_DIR``) scores it as it scores any
scene. Every stress is a documented setting of :data:`STRESSES`; the figures they use
come from real scans:

- **Dropouts** (``dropout-N``): N % of the returns lost at random. The real hand-held
  64-ring frames of a glass corridor returned 495-556 of 600 azimuth steps per ring:
  8-17 % of the pulses gave nothing (measured for this project, aggregate figures).
- **Lost packets** (``bursts-15``): 15 % of the returns lost in runs of 30-600
  consecutive returns, as whole UDP packets of a spinning lidar are lost (a packet
  carries 16-32 azimuth columns of every ring: 64 rings x 16 columns = 1,024 returns
  on a 64-ring head; Ouster and Hesai packet layouts). The scan order of the file is
  the order of the runs, which for a TLS written row by row or a ring lidar written
  ring by ring makes strips along the rows.
- **Lost packets across the rings** (``packets-15``): 15 % of the scan's azimuth
  columns lost in whole packets of 16 columns of every ring, as a spinning lidar loses
  them: an Ouster OS1 lidar packet holds 16 measurement blocks, each one azimuth column
  of all its channels (``columns_per_buffer = 16`` in the ROS 2 driver's
  ``OS1_packet.hpp``). The columns are the scan's own azimuth steps, measured on the
  cloud from its scanner (:func:`glasscore.physics.grid.scanner_raster`); a TLS scene
  gets the same strips of its own columns.
- **Operator** (``operator``): the person and rig carrying a hand-held or backpack
  sensor: 30 % of the real frames' points lay within 1.5 m of the sensor, all in a
  120 degree sector behind it, from -48 to +43 degrees of elevation. Here the returns
  of that sector nearest its middle (opposite the scene's first window), 20 % of all
  returns, end on the operator, 0.4-1.5 m along their own ray: a body is opaque, so
  what lay beyond them is hidden. A window of which the operator hides at least half
  of the points is out of view of this scan (no scan of it could find it at IoU 0.5)
  and is unseen in the stressed truth (see below); ``scene.json`` lists it under
  ``stress``. On a mobile run (a scene with its ``.trajectory.csv``) the sensor's
  position and the way it walks come from the trajectory at each point's GPS time, and
  the operator walks behind it; no window is out of view there (the run sees each from
  other places too).
- **Thinning** (``thin-2cm``, ``thin-5cm``, ``thin-10cm``): one point per voxel (the
  first in the file's order), as exports and merged clouds are thinned: the real street
  facades measured had about 5 cm spacing.
- **Motion during one turn** (``motion``): a spinning lidar carried at walking pace
  (1 m/s, the issue's figure for a hand-held run; 1.4 m/s is the usual mean walking
  speed) turns once in 0.1 s (10 Hz, the QT64's and OS1's rate), so the sensor moves
  0.1 m during one frame. A frame written without de-skewing holds each return where
  the sensor saw it from, in the frame of the turn's start: a point measured at time
  ``t`` into the turn lies ``v t`` short of where it is. The frame starts and ends
  behind the sensor (Ouster's encoder zero is along its lidar frame's +x axis, toward
  its external connector at the back, "Lidar Coordinate Frame" in Ouster's sensor
  documentation), opposite the scene's first window, and the sensor walks toward that
  window, as the operator stress faces it; azimuth grows with time. The scanner file
  keeps the turn's start, as a frame's timestamp is its first column's. Every point's
  time comes from its azimuth around the scanner, so a TLS scene is skewed as if a
  10 Hz sensor had taken its pattern. A mobile run has its motion in its trajectory
  and is refused. The shift is applied to the returns a still sensor got, so seen from
  the scanner file's position each return also leaves its ring's cone, by up to
  ``v t / r``. A frame not de-skewed would keep its rings' elevations exact (the
  sensor reports its own beam angles); a de-skewed frame, whose points are placed from
  the sensor's pose at each moment, smears them so. The stress stands for both: the
  bent walls of the one, the smeared rings of the other.
- **Per-channel azimuth offsets** (``azimuth-offsets``): the scene simulated again, with
  the same layout, physics and noise seed, by the QT64 with each channel's own
  azimuth offset (pattern ``ring64-offsets``,
  :data:`~.raycast.PANDAR_QT64_AZIMUTH_OFFSETS_DEG` from Hesai's driver): its rings
  do not share one azimuth comb. The truth is the simulator's own. Only frames of
  the QT64 pattern take it; a TLS scene or a mobile run is refused.
- **No intensity** (``no-intensity``): intensity all zero (the reader then reports
  none), as many exports and the real PCD rooms have.
- **No return numbers** (``no-returns``): every point a single echo (LAS
  ``return_number`` and ``number_of_returns`` 1), as single-return sensors and exports
  that drop the field give.
- **Cut-out signs** (``cut-signs``): every point on or in front of a shop sign of the
  scene (its box in ``scene.json``, 0.1 m around) removed, as the real street-side
  exports had their signs cut out: a band with no points at all between storeys, where
  the sign hid the wall.
- **No ground** (``no-ground``): the points of the street, the sidewalks and the curbs
  (the scene's surfaces of those labels, 0.1 m around) removed, as the real facades
  were cut out of their street; what lies behind the facade (a shop floor seen through
  a door) stays.

- **Occlusion** (``occlusion``): parked cars, street trees and poles on the street
  between the stations and the facade (sizes, porosity and spacing with their sources
  in :mod:`.occlusion`, drawn from the stress's seed). Every return whose ray from the
  station that took it meets an obstacle first moves onto the obstacle, at the distance
  the ray enters it (a crown: where the ray meets a leaf), so the facade gets the
  obstacle's shadow and the obstacle is in the cloud; its moved returns are direct
  returns of no region. A window is out of view (no scan could find it), as the
  operator's hidden windows are, when at least half of the area in which the survey
  had its returns (all stations together, in 0.2 m cells of its rectangle) holds none
  after the stress, or at least half of its area is hidden from every station at once;
  ``scene.json``'s ``stress`` lists them, both shares per window and the obstacles. The
  returns are what counts in practice: a door whose lower half only one station saw
  (the others looked into its reveals at a grazing angle) is out of view when a car
  hides it from that one, though the others have a line of sight to it. Their area,
  not their number, is the measure: the station a car blocks may have given a window
  most of its returns and the others the rest of its area. The station of each return
  comes from ``truth/points.npz``'s ``station`` (a survey or mobile run) or the scene's
  one scanner.

The street stresses (``cut-signs``, ``no-ground``, ``occlusion``) need a scene made from
a layout with such surfaces (``storefront``); ``azimuth-offsets`` needs a frame of the
64-ring pattern; the others work on any LAS/LAZ scene. ``operator``, ``packets-15`` and
``motion`` need the scanner's position.

The truth: each region's cut cloud keeps only its points that remain (a region left
with fewer than 3 points keeps its rectangle alone, which the scoring uses anyway);
``points.npz`` keeps the kinds of the points that remain, and an operator's point is a
direct return of no region. A window out of view of the stressed scan (the operator's
and the obstacles' hidden windows above, and under any stress that loses returns, a
window that lost at least half of the area where the scan had its returns, in cells of
``SEEN_CELL_M``) goes to the truth's ``unseen`` list: no scan of it could find it at IoU
0.5, and one that is found all the same is no false positive either, so it counts
neither way (:mod:`glasscore.evaluation.matching`). ``scene.json``'s ``stress`` records
the rule as ``truth`` (:data:`TRUTH_RULE`); a cached copy made under another rule is
made again.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import GlassError

__all__ = ["STRESSES", "Stress", "stress_scene"]


@dataclass(frozen=True)
class Stress:
    """One stress: what it does to a scan (see the module docstring for the source)."""

    name: str
    description: str


STRESSES: dict[str, Stress] = {s.name: s for s in (
    Stress("dropout-5", "5 % of the returns lost at random"),
    Stress("dropout-10", "10 % of the returns lost at random"),
    Stress("dropout-20", "20 % of the returns lost at random"),
    Stress("bursts-15", "15 % of the returns lost in runs of 30-600 (lost packets)"),
    Stress("packets-15", "15 % of the azimuth columns lost in packets of 16 columns of "
                         "every ring"),
    Stress("operator", "an operator and rig within 1.5 m, 20 % of the returns, in a 120 "
                       "degree sector behind the sensor"),
    Stress("thin-2cm", "one point per 2 cm voxel"),
    Stress("thin-5cm", "one point per 5 cm voxel"),
    Stress("thin-10cm", "one point per 10 cm voxel"),
    Stress("motion", "the sensor walking at 1 m/s during its 0.1 s turn (10 Hz), the "
                     "frame not de-skewed"),
    Stress("azimuth-offsets", "the frame simulated again with the 64-ring head's "
                              "per-channel azimuth offsets (ring lidars only)"),
    Stress("no-intensity", "intensity all zero"),
    Stress("no-returns", "every point a single echo"),
    Stress("cut-signs", "shop signs cut out of the cloud (0.1 m around their boxes)"),
    Stress("no-ground", "the street, sidewalks and curbs cut away (0.1 m around)"),
    Stress("occlusion", "the shadows of parked cars, street trees and poles between the "
                        "stations and the facade"),
)}

#: How far around a sign's box or a ground surface points are cut (metres).
CUT_MARGIN_M = 0.1
#: Labels of the scene's ground surfaces (``no-ground``) and sign boxes (``cut-signs``).
GROUND_LABELS = ("street", "sidewalk", "curb")
SIGN_LABELS = ("shop sign",)

#: The operator's sector and reach (the real hand-held frames: within 1.5 m, a 120
#: degree sector behind the sensor, -48 to +43 degrees of elevation), and the share of
#: all returns it takes (10-30 % in the real frames' figures; the middle).
OPERATOR_SECTOR_DEG = 120.0
OPERATOR_ELEVATION_DEG = (-48.0, 43.0)
OPERATOR_RANGE_M = (0.4, 1.5)
OPERATOR_SHARE = 0.20
#: How the stressed truth is made, recorded in ``scene.json``: 2 = the windows out of
#: view of the stressed scan are listed unseen (1: they were left out of the truth, so
#: that a window found all the same was a false positive).
TRUTH_RULE = 2
#: A truth window of which the operator hides this share of the points is out of view.
OPERATOR_HIDES = 0.5
#: Motion during one turn: the sensor's speed (m/s) and its turn's period (s, 10 Hz).
MOTION_SPEED_M_S = 1.0
MOTION_TURN_S = 0.1
#: Lost packets: runs of this many consecutive returns.
BURST_RUN = (30, 600)
#: Lost packets across the rings: azimuth columns per packet (Ouster OS1).
PACKET_COLUMNS = 16


def _keep_random(n: int, lost: float, rng: np.random.Generator) -> NDArray[np.bool_]:
    return rng.random(n) >= lost


def _keep_bursts(n: int, lost: float, rng: np.random.Generator) -> NDArray[np.bool_]:
    keep = np.ones(n, dtype=bool)
    target = int(lost * n)
    dropped = 0
    while dropped < target:
        run = int(rng.integers(BURST_RUN[0], BURST_RUN[1] + 1))
        start = int(rng.integers(0, max(n - run, 1)))
        before = int(np.count_nonzero(keep[start:start + run]))
        keep[start:start + run] = False
        dropped += before
    return keep


def _keep_packets(points: NDArray[np.float64], scanner: NDArray[np.float64], lost: float,
                  rng: np.random.Generator) -> NDArray[np.bool_]:
    """Keep-mask with ``lost`` of the scan's azimuth columns dropped, in whole packets of
    ``PACKET_COLUMNS`` columns (every ring of a column goes with it)."""
    from glasscore.physics.grid import estimate_step_deg, scanner_raster

    rel = points - scanner
    az = (np.degrees(np.arctan2(rel[:, 1], rel[:, 0])) + 180.0) % 360.0
    raster = scanner_raster(points, scanner, guess_deg=estimate_step_deg(points, scanner))
    if raster is not None:
        step, phase = raster[1].step_deg, raster[1].phase_deg
    else:
        # a ring lidar (no one azimuth comb, where its channels are offset): the step
        # within its fullest ring, the points of one elevation
        el = np.degrees(np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1])))
        ring_key = np.round(el / 0.05).astype(np.int64)
        keys, counts = np.unique(ring_key, return_counts=True)
        ring = np.sort(az[ring_key == keys[np.argmax(counts)]])
        gaps = np.diff(ring)
        gaps = gaps[gaps > 1e-6]
        if len(gaps) == 0:
            raise GlassError("the packets stress needs a scan on a raster of azimuth "
                             "steps; none was found from its scanner")
        step, phase = float(np.median(gaps)), 0.0
    column = np.round((az - phase) / step).astype(np.int64)
    n_packets = int(np.ceil(360.0 / step / PACKET_COLUMNS))
    packet = (column // PACKET_COLUMNS) % n_packets
    dropped = rng.choice(n_packets, size=round(lost * n_packets), replace=False)
    return ~np.isin(packet, dropped)


def _keep_voxel(points: NDArray[np.float64], size_m: float) -> NDArray[np.bool_]:
    keys = np.floor((points - points.min(axis=0)) / size_m).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    keep = np.zeros(len(points), dtype=bool)
    keep[first] = True
    return keep


def _in_boxes(points: NDArray[np.float64], boxes: list[dict[str, object]], margin: float
              ) -> NDArray[np.bool_]:
    """Points inside any of ``scene.json``'s boxes (centre, size, yaw), grown by
    ``margin``."""
    out = np.zeros(len(points), dtype=bool)
    for b in boxes:
        cx, cy, cz = (float(v) for v in b["center"])  # type: ignore[attr-defined]
        sx, sy, sz = (float(v) for v in b["size"])  # type: ignore[attr-defined]
        z0 = cz - sz / 2
        yaw = np.radians(float(b.get("yaw_deg", 0.0)))  # type: ignore[attr-defined, arg-type]
        dx, dy = points[:, 0] - cx, points[:, 1] - cy
        a = dx * np.cos(yaw) + dy * np.sin(yaw)
        c = -dx * np.sin(yaw) + dy * np.cos(yaw)
        out |= ((np.abs(a) <= sx / 2 + margin) & (np.abs(c) <= sy / 2 + margin)
                & (points[:, 2] >= z0 - margin) & (points[:, 2] <= z0 + sz + margin))
    return out


def _on_rects(points: NDArray[np.float64], rects: list[dict[str, object]], margin: float
              ) -> NDArray[np.bool_]:
    """Points within ``margin`` of any of ``scene.json``'s rectangles (centre, u, v,
    width, height)."""
    out = np.zeros(len(points), dtype=bool)
    for r in rects:
        c = np.asarray(r["center"], dtype=np.float64)
        u = np.asarray(r["u"], dtype=np.float64)
        v = np.asarray(r["v"], dtype=np.float64)
        n = np.cross(u, v)
        rel = points - c
        out |= ((np.abs(rel @ n) <= margin)
                & (np.abs(rel @ u) <= float(r["width_m"]) / 2 + margin)  # type: ignore[arg-type]
                & (np.abs(rel @ v) <= float(r["height_m"]) / 2 + margin))  # type: ignore[arg-type]
    return out


def _scene_doc(s: Path, stress: str) -> dict[str, object]:
    try:
        doc = json.loads((s / "scene.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GlassError(f"{s.name}: the {stress} stress needs the scene's scene.json "
                         f"({exc})") from None
    if not isinstance(doc, dict):
        raise GlassError(f"{s.name}: scene.json is not a scene description")
    return doc


def _operator(points: NDArray[np.float64], scanner: NDArray[np.float64],
              facing: NDArray[np.float64], rng: np.random.Generator,
              ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The points with the operator's returns in place of some (and which).

    ``scanner`` and ``facing`` are (3,), or (N, 3) per point: the sensor's position and
    the way it faces when the point was measured (a mobile run: its trajectory, facing
    the way it walks)."""
    sensor = np.broadcast_to(np.asarray(scanner, dtype=np.float64), points.shape)
    face = np.broadcast_to(np.asarray(facing, dtype=np.float64), points.shape)
    rel = points - sensor
    r = np.linalg.norm(rel, axis=1)
    az = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))
    el = np.degrees(np.arcsin(np.clip(rel[:, 2] / np.maximum(r, 1e-9), -1, 1)))
    behind = np.degrees(np.arctan2(-face[:, 1], -face[:, 0]))
    off = (az - behind + 180.0) % 360.0 - 180.0
    sector = ((np.abs(off) <= OPERATOR_SECTOR_DEG / 2) & (el >= OPERATOR_ELEVATION_DEG[0])
              & (el <= OPERATOR_ELEVATION_DEG[1]) & (r > OPERATOR_RANGE_M[1]))
    # a body is opaque: the rays nearest the middle of the sector behind the sensor
    # all end on it, as many as make up OPERATOR_SHARE of the returns
    k = min(int(np.count_nonzero(sector)), int(OPERATOR_SHARE * len(points)))
    moved = np.zeros(len(points), dtype=bool)
    if k == 0:
        return points, moved
    idx = np.flatnonzero(sector)
    pick = idx[np.argsort(np.abs(off[idx]), kind="stable")[:k]]
    moved[pick] = True
    out = points.copy()
    new_r = rng.uniform(*OPERATOR_RANGE_M, size=k)
    out[pick] = sensor[pick] + rel[pick] / r[pick, None] * new_r[:, None]
    return out, moved


def _facing(regions: Sequence[Any], scanner: NDArray[np.float64]) -> NDArray[np.float64]:
    """The way a one-station sensor faces: toward the scene's first window (+x where
    it has none), as the operator and motion stresses place it."""
    first = regions[0].rect.center if regions else scanner + np.array([1.0, 0.0, 0.0])
    return np.asarray(first, dtype=np.float64) - scanner


def _skewed(points: NDArray[np.float64], scanner: NDArray[np.float64],
            facing: NDArray[np.float64]) -> NDArray[np.float64]:
    """The points as a sensor at ``scanner`` at the start of its turn, walking along
    ``facing`` (horizontal) during it, writes them without de-skewing."""
    rel = points - scanner
    behind = np.arctan2(-facing[1], -facing[0])
    az = np.arctan2(rel[:, 1], rel[:, 0])
    t = np.mod(az - behind, 2 * np.pi) / (2 * np.pi) * MOTION_TURN_S
    way = np.array([facing[0], facing[1], 0.0], dtype=np.float64)
    norm = float(np.linalg.norm(way))
    way = way / norm if norm > 1e-12 else np.array([1.0, 0.0, 0.0])
    return points - (MOTION_SPEED_M_S * t)[:, None] * way[None, :]


def _resimulated(s: Path, d: Path, stress: str, seed: int) -> Path:
    """``azimuth-offsets``: the scene folder ``s`` simulated again into ``d`` by the QT64
    with its channels' azimuth offsets (same layout, physics and noise seed)."""
    from dataclasses import fields

    from .folder import write_scene_folder
    from .model import load_scene_json
    from .physics import PhysicsParams, physics_preset
    from .raycast import PANDAR_QT64_ELEVATIONS_DEG, RingGrid

    doc = _scene_doc(s, stress)
    sim = doc.get("simulation")
    pattern = sim.get("pattern") if isinstance(sim, dict) else None
    if (not isinstance(sim, dict) or not isinstance(pattern, dict)
            or pattern.get("pattern") != "ring64"):
        raise GlassError(f"{s.name}: the {stress} stress is for frames of the 64-ring "
                         "lidar (pattern ring64); a TLS has one beam")
    if "mobile" in sim or "stations" in sim or any(s.glob("*.trajectory.csv")):
        raise GlassError(f"{s.name}: the {stress} stress is for one still frame, not a "
                         "mobile run or a survey")
    elevations = pattern.get("elevations_deg")
    if not isinstance(elevations, list) or sorted(float(e) for e in elevations) != sorted(
            PANDAR_QT64_ELEVATIONS_DEG):
        raise GlassError(f"{s.name}: the {stress} stress needs the QT64's rings")
    grid = RingGrid.pandar_qt64(frames=int(pattern.get("frames", 1)),
                                azimuth_step_deg=float(pattern["azimuth_step_deg"]),
                                azimuth_offsets=True)
    recorded = sim.get("physics")
    if isinstance(recorded, dict):
        known = {f.name for f in fields(PhysicsParams)}
        physics = PhysicsParams(**{k: v for k, v in recorded.items() if k in known})
    else:
        physics = physics_preset(str(sim.get("physics_preset", "legacy")))
    scene = load_scene_json(s / "scene.json")
    from glasscore.evaluation.suite import scene_scan_path

    compress = scene_scan_path(s).suffix.lower() == ".laz"
    noise = sim.get("seed")
    write_scene_folder(scene, d, physics=physics, pattern=grid, overwrite=True,
                       seed=None if noise is None else int(noise), compress=compress)
    out = json.loads((d / "scene.json").read_text(encoding="utf-8"))
    out["stress"] = {"name": stress, "description": STRESSES[stress].description,
                     "seed": seed, "points_kept": int(out["simulation"]["n_points"]),
                     "operator_points": 0, "hidden_regions": [], "truth": TRUTH_RULE}
    (d / "scene.json").write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    return d


def _walking(trajectory: Path, gps_time: NDArray[np.float64], /,
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per point, the sensor's position on a mobile run's ``trajectory`` at its GPS time
    (linearly interpolated, as the detector reads it) and the way it walks there."""
    from glasscore.io import read_trajectory_file

    t, xyz = read_trajectory_file(trajectory)
    pos = np.column_stack([np.interp(gps_time, t, xyz[:, i]) for i in range(3)])
    step = np.gradient(xyz, t, axis=0)
    step[:, 2] = 0.0
    heading = np.column_stack([np.interp(gps_time, t, step[:, i]) for i in range(3)])
    still = np.linalg.norm(heading, axis=1) < 1e-9
    heading[still] = (1.0, 0.0, 0.0)  # standing still: any way
    return pos, heading


def _station_of(s: Path, doc: dict[str, object], n: int,
                scanner: NDArray[np.float64] | None,
                ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The stations of a scene (K, 3, world) and which took each of its ``n`` returns:
    ``truth/points.npz``'s ``station`` over ``scene.json``'s stations (a mobile run:
    its revolutions, evenly along the run), or the scene's one scanner."""
    sim = doc.get("simulation")
    sim = sim if isinstance(sim, dict) else {}
    if "stations" in sim or "mobile" in sim:
        if "mobile" in sim:
            run = sim["mobile"]
            a, b = (np.asarray(run[k], dtype=np.float64) for k in ("start", "end"))
            f = np.arange(int(run["frames"])) / max(int(run["frames"]) - 1, 1)
            where = a + f[:, None] * (b - a)
        else:
            where = np.asarray([st["world"] for st in sim["stations"]], dtype=np.float64)
        pt = s / "truth" / "points.npz"
        taken: NDArray[np.int64] | None = None
        if pt.is_file():
            with np.load(pt) as z:
                if "station" in z.files:
                    taken = z["station"].astype(np.int64)
        if taken is None or taken.shape != (n,) or taken.max(initial=0) >= len(where):
            raise GlassError(f"{s.name}: the occlusion stress needs each return's station "
                             "(truth/points.npz 'station'); simulate the scene again")
        return where, taken
    if scanner is None:
        raise GlassError(f"{s.name}: the occlusion stress needs the scene's stations or "
                         "its scanner")
    return np.asarray(scanner, dtype=np.float64)[None, :], np.zeros(n, dtype=np.int64)


#: Cells of a window's rectangle (metres) over which :func:`_seen_area_lost` counts where
#: it had returns: about the scanner-free method's grid on a 5 cm export.
SEEN_CELL_M = 0.2
#: A window that lost this share of that area is out of view of the stressed scan (the
#: obstacles' rule, ``occlusion.HIDDEN_SHARE``, for every stress that loses returns).
OUT_OF_VIEW_SHARE = 0.5


def _seen_area_lost(points: NDArray[np.float64], index: NDArray[np.int64],
                    moved: NDArray[np.bool_], corners: NDArray[np.float64]) -> float:
    """The share of a window's area that held its returns (``points[index]``) in cells
    of ``SEEN_CELL_M`` over its rectangle and holds none once the ``moved`` ones are
    gone: the part of it the survey no longer shows (0 for a window with no returns)."""
    if len(index) == 0:
        return 0.0
    c = np.asarray(corners, dtype=np.float64)
    eu, ev = c[1] - c[0], c[3] - c[0]
    rel = points[index] - c[0]
    a = np.floor(rel @ eu / np.linalg.norm(eu) / SEEN_CELL_M).astype(np.int64)
    b = np.floor(rel @ ev / np.linalg.norm(ev) / SEEN_CELL_M).astype(np.int64)
    cells = a * 1_000_003 + b
    before = np.unique(cells)
    after = np.unique(cells[~moved[index]])
    return float(1.0 - len(after) / len(before))


def _occlusion(s: Path, las: object, pts: NDArray[np.float64], scanner: NDArray[np.float64]
               | None, regions: list[object], rng: np.random.Generator,
               ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_],
                          list[int], dict[str, object]]:
    """The ``occlusion`` stress on a street scene (:mod:`.occlusion`): the returns with
    the blocked ones on their obstacles, which moved, which a thinned export drops, the
    windows out of view and what ``scene.json`` records of it. Sets the moved returns'
    intensity and return numbers on ``las``."""
    import re

    from glasscore.evaluation.simulate.model import rotation_z

    from .occlusion import HIDDEN_SHARE, OWN_LABELS, hidden_share, occlude, place_obstacles

    doc = _scene_doc(s, "occlusion")
    listed: Any = doc.get("surfaces")
    surfaces = [r for r in listed if isinstance(r, dict)] if isinstance(listed, list) else []
    facades = [r for r in surfaces if re.fullmatch(r"facade \d+", str(r.get("label")))]
    curbs = [r for r in surfaces if r.get("label") == "curb"]
    walks = [r for r in surfaces if r.get("label") == "sidewalk"]
    street = [r for r in surfaces if r.get("label") == "street"]
    if not (facades and curbs and walks and street):
        raise GlassError(f"{s.name}: the occlusion stress needs a scene with a street "
                         "(the storefront layout)")
    n = len(pts)
    origin = np.asarray(doc.get("origin", (0.0, 0.0, 0.0)), dtype=np.float64)
    rot = rotation_z(float(doc.get("rotation_deg", 0.0)))  # type: ignore[arg-type]
    local = (pts - origin) @ rot
    where, taken = _station_of(s, doc, n, scanner)
    where_local = (where - origin) @ rot
    # the facade side of the street: the curb and sidewalk nearest the facade (y = 0)
    curb_y = max(float(r["center"][1]) for r in curbs)
    walk = max(walks, key=lambda r: float(r["center"][1]))
    x_lo = min(float(r["center"][0]) - float(r["width_m"]) / 2 for r in facades)
    x_hi = max(float(r["center"][0]) + float(r["width_m"]) / 2 for r in facades)
    listed = doc.get("boxes")
    boxes = [b for b in listed if isinstance(b, dict)] if isinstance(listed, list) else []

    def spans(labels: tuple[str, ...]) -> list[tuple[float, float]]:
        return [(float(b["center"][0]) - float(b["size"][0]) / 2,
                 float(b["center"][0]) + float(b["size"][0]) / 2)
                for b in boxes if b.get("label") in labels]

    obstacles = place_obstacles(
        x_range=(x_lo, x_hi), curb_y=curb_y, road_z=float(street[0]["center"][2]),
        sidewalk_z=float(walk["center"][2]), stations=where_local,
        taken_sidewalk=spans(("lamp post", "tree trunk")), taken_lane=spans(("parked car",)),
        rng=rng)
    moved_local, by = occlude(local, where_local[taken], obstacles, rng)
    moved = by >= 0
    # the scanner's range noise along the ray (the scene's own physics settings)
    sim = doc.get("simulation")
    phys = sim.get("physics", {}) if isinstance(sim, dict) else {}
    base = float(phys.get("range_noise_base_m", 0.0))
    per_m = float(phys.get("range_noise_per_m", 0.0))
    if moved.any() and (base > 0 or per_m > 0):
        ray = moved_local[moved] - where_local[taken[moved]]
        r = np.linalg.norm(ray, axis=1)
        noise = rng.normal(0.0, base + per_m * r)
        moved_local[moved] += ray / r[:, None] * noise[:, None]
    out = moved_local @ rot.T + origin
    # the coordinates as the LAS file will hold them (its scale and offsets)
    scales = np.asarray(las.header.scales)  # type: ignore[attr-defined]
    offsets = np.asarray(las.header.offsets)  # type: ignore[attr-defined]
    out[moved] = np.round((out[moved] - offsets) / scales) * scales + offsets
    # intensity: the scene's own obstacles of that kind, else the scene's median
    intensity = np.asarray(las.intensity)  # type: ignore[attr-defined]
    kinds = np.array([ob.kind for ob in obstacles])
    new_i = intensity.copy()
    for kind, labels in OWN_LABELS.items():
        pick = moved & (kinds[np.maximum(by, 0)] == kind)
        if not pick.any():
            continue
        own = [b for b in boxes if b.get("label") in labels]
        on = _in_boxes(local, own, 0.03) & ~moved if own else np.zeros(n, dtype=bool)
        level = np.median(intensity[on] if on.any() else intensity)
        new_i[pick] = np.round(level).astype(intensity.dtype)
    las.intensity = new_i  # type: ignore[attr-defined]
    for dim in ("return_number", "number_of_returns"):
        values = np.asarray(getattr(las, dim)).copy()
        values[moved] = 1
        setattr(las, dim, values)
    # a thinned export thins the obstacle's returns too: one per voxel, after the
    # returns that did not move
    dropped = np.zeros(n, dtype=bool)
    thin = sim.get("thin_m") if isinstance(sim, dict) else None
    if thin and moved.any():
        keys = np.floor(out / float(thin)).astype(np.int64)
        order = np.concatenate([np.flatnonzero(~moved), np.flatnonzero(moved)])
        _, first = np.unique(keys[order], axis=0, return_index=True)
        first_of = np.zeros(n, dtype=bool)
        first_of[order[first]] = True
        dropped = moved & ~first_of
    # windows out of view: half of the area where the survey had returns of them left
    # without any, or half of their area hidden from every station at once
    sensors = where_local if len(where_local) <= 60 else where_local[
        np.linspace(0, len(where_local) - 1, 60).round().astype(int)]
    area, lost = {}, {}
    for region in regions:
        rid = int(region.id)  # type: ignore[attr-defined]
        corners = np.asarray(region.rect.corners)  # type: ignore[attr-defined]
        area[rid] = hidden_share((corners - origin) @ rot, sensors, obstacles)
        lost[rid] = _seen_area_lost(pts, region.point_index, moved, corners)  # type: ignore[attr-defined]
    hidden = sorted(i for i in area if max(area[i], lost[i]) >= HIDDEN_SHARE)
    info: dict[str, object] = {
        "obstacles": [ob.as_dict() for ob in obstacles],
        "occluded_points": int(moved.sum()), "thinned_obstacle_points": int(dropped.sum()),
        "hidden_share": {str(i): round(v, 4) for i, v in area.items()},
        "seen_area_lost": {str(i): round(v, 4) for i, v in lost.items()}}
    return out, moved, dropped, hidden, info


def stress_scene(src: str | Path, dst: str | Path, stress: str, /, *, seed: int = 0,
                 progress: Callable[[str], None] | None = None) -> Path:
    """Copy the scene folder ``src`` to ``dst`` with ``stress`` (a key of
    :data:`STRESSES`) applied to its scan and the truth cut down to match.

    Raises
    ------
    GlassError
        An unknown stress, or a folder that is no one-scan LAS/LAZ scene.
    """
    import laspy

    from glasscore.evaluation.suite import scene_scan_path
    from glasscore.evaluation.truth import load_truth, scene_tree
    from glasscore.io import read_sidecar_scanner, write_las

    if stress not in STRESSES:
        raise GlassError(f"unknown stress {stress!r}; expected one of {', '.join(STRESSES)}")
    s, d = Path(src), Path(dst)
    scan_path = scene_scan_path(s)
    if stress == "azimuth-offsets":
        return _resimulated(s, d, stress, seed)
    if scan_path.suffix.lower() not in (".las", ".laz"):
        raise GlassError(f"{scan_path.name}: a stress needs a LAS/LAZ scene")
    from glasscore.evaluation.simulate.building import TRUTH_SCANNER_FILE, read_truth_scanner

    scanner = read_sidecar_scanner(scan_path)
    sidecar = scan_path.with_name(f"{scan_path.stem}.scanner.txt")
    trajectory = scan_path.with_name(f"{scan_path.stem}.trajectory.csv")
    kept = s / "truth" / TRUTH_SCANNER_FILE  # a registered export keeps it with the truth
    truth_scanner = scanner if scanner is not None else read_truth_scanner(s)
    if scanner is None and stress in ("operator", "packets-15", "motion"):
        raise GlassError(f"{s.name}: the {stress} stress needs a one-scan scene with its "
                         "scanner file")
    rng = np.random.default_rng(seed)
    las = laspy.read(scan_path)
    pts = np.column_stack([las.x, las.y, las.z]).astype(np.float64)
    n = len(pts)
    keep = np.ones(n, dtype=bool)
    moved = np.zeros(n, dtype=bool)
    if stress.startswith("dropout-"):
        keep = _keep_random(n, int(stress.split("-")[1]) / 100.0, rng)
    elif stress == "bursts-15":
        keep = _keep_bursts(n, 0.15, rng)
    elif stress == "packets-15":
        assert scanner is not None  # refused above
        keep = _keep_packets(pts, scanner, 0.15, rng)
    elif stress.startswith("thin-"):
        keep = _keep_voxel(pts, float(stress.removeprefix("thin-").removesuffix("cm")) / 100)
    elif stress in ("cut-signs", "no-ground"):
        doc = _scene_doc(s, stress)
        if stress == "cut-signs":
            items = [b for b in doc.get("boxes", []) if b.get("label") in SIGN_LABELS]
        else:
            items = [r for r in doc.get("surfaces", []) if r.get("label") in GROUND_LABELS]
        if not items:
            raise GlassError(f"{s.name}: the {stress} stress needs a scene with "
                             f"{'shop signs' if stress == 'cut-signs' else 'a street'} "
                             "(the storefront layout)")
        # scene.json holds the layout's local geometry: the points go back to it
        from glasscore.evaluation.simulate.model import rotation_z

        origin = np.asarray(doc.get("origin", (0.0, 0.0, 0.0)), dtype=np.float64)
        local = (pts - origin) @ rotation_z(float(doc.get("rotation_deg", 0.0)))
        cut = (_in_boxes(local, items, CUT_MARGIN_M) if stress == "cut-signs"
               else _on_rects(local, items, CUT_MARGIN_M))
        keep = ~cut
    truth = load_truth(s / "truth", pts, scanner=truth_scanner, scene=s.name,
                       tree=scene_tree(pts))
    hidden: list[int] | None = None
    extra: dict[str, object] = {}
    if stress == "occlusion":
        pts, moved, dropped, hidden, extra = _occlusion(s, las, pts, scanner,
                                                        list(truth.regions), rng)
        keep &= ~dropped
        las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    if stress == "motion" and scanner is not None:
        if trajectory.is_file():
            raise GlassError(f"{s.name}: a mobile run has its motion in its trajectory; "
                             "the motion stress is for one frame")
        pts = _skewed(pts, scanner, _facing(truth.regions, scanner))
        las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    if stress == "operator" and scanner is not None:
        if trajectory.is_file():  # a mobile run: the sensor walks, the operator behind it
            sensor, facing = _walking(trajectory, np.asarray(las.gps_time, dtype=np.float64))
            pts, moved = _operator(pts, sensor, facing, rng)
        else:
            pts, moved = _operator(pts, scanner, _facing(truth.regions, scanner), rng)
        las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    if stress == "no-intensity":
        las.intensity = np.zeros(n, dtype=np.uint16)
    if stress == "no-returns":
        las.return_number = np.ones(n, dtype=np.uint8)
        las.number_of_returns = np.ones(n, dtype=np.uint8)
    if d.exists():
        shutil.rmtree(d)
    (d / "truth").mkdir(parents=True)
    out = laspy.LasData(las.header)
    out.points = las.points[keep]
    out.write(d / scan_path.name)
    for side in (sidecar, trajectory):  # a mobile run's trajectory goes with it
        if side.is_file():
            shutil.copy2(side, d / side.name)
    if kept.is_file():
        shutil.copy2(kept, d / "truth" / kept.name)
    # one station's hidden windows; a mobile run sees each from other places as well
    if hidden is None and stress == "operator":
        hidden = [] if trajectory.is_file() else sorted(
            r.id for r in truth.regions
            if len(r.point_index) and np.mean(moved[r.point_index]) >= OPERATOR_HIDES)
    if hidden is None:
        # returns lost: the windows that lost half of the area where the scan had returns
        hidden = sorted(r.id for r in truth.regions if r.is_glass and not keep.all()
                        and _seen_area_lost(pts, r.point_index, ~keep,
                                            np.asarray(r.rect.corners)) >= OUT_OF_VIEW_SHARE)
    if (s / "scene.json").is_file():
        doc = json.loads((s / "scene.json").read_text(encoding="utf-8"))
        doc["stress"] = {"name": stress, "description": STRESSES[stress].description,
                         "seed": seed, "points_kept": int(keep.sum()),
                         "operator_points": int(moved.sum()) if stress == "operator" else 0,
                         "hidden_regions": [int(i) for i in hidden],
                         "truth": TRUTH_RULE, **extra}
        (d / "scene.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    # the truth, on the points that remain
    regions = json.loads((s / "truth" / "regions.json").read_text(encoding="utf-8"))
    by_id = {r.id: r for r in truth.regions}
    if hidden:
        out_of_view = [e for e in regions.get("regions", []) if int(e["id"]) in set(hidden)]
        regions["regions"] = [e for e in regions.get("regions", []) if e not in out_of_view]
        # an unseen window is its rectangle (a hand-cut region may have had its points
        # only: it keeps the rectangle they gave it)
        regions["unseen"] = [*regions.get("unseen", []), *(
            {"corners": np.asarray(by_id[int(e["id"])].rect.corners).tolist(),
             "normal": np.asarray(by_id[int(e["id"])].rect.normal).tolist(),
             **{k: v for k, v in e.items() if k != "file"}} for e in out_of_view)]
    for entry in regions.get("regions", []):
        region = by_id.get(int(entry["id"]))
        if region is None or not entry.get("file"):
            continue
        idx = region.point_index[keep[region.point_index] & ~moved[region.point_index]]
        if len(idx) >= 3:
            write_las(d / "truth" / str(entry["file"]), pts[idx])
        else:
            del entry["file"]
    (d / "truth" / "regions.json").write_text(json.dumps(regions, indent=1) + "\n",
                                              encoding="utf-8")
    pt = s / "truth" / "points.npz"
    if pt.is_file():
        with np.load(pt) as z:
            arrays = {k: z[k] for k in z.files}
        if "kind" in arrays:
            arrays["kind"] = np.where(moved, 0, arrays["kind"]).astype(arrays["kind"].dtype)
        if "pane" in arrays:
            arrays["pane"] = np.where(moved, 0, arrays["pane"]).astype(arrays["pane"].dtype)
        np.savez_compressed(d / "truth" / "points.npz",
                            **{k: v[keep] if v.shape[:1] == (n,) else v
                               for k, v in arrays.items()})
    if progress is not None:
        progress(f"{s.name}: {stress}, {int(keep.sum()):,} of {n:,} points kept")
    return d
