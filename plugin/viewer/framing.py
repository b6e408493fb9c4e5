"""The cameras that frame a scan: ``room`` indoors, ``street`` outdoors, and the rule
that tells the two apart from the data (:func:`classify_frame`).

Pure numpy over scene coordinates (input coordinates less the scanner's position, so the
scanner is the origin): nothing here imports PyVista, and everything can be tested
without rendering.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .data import Detection, WindowInfo, pixel_to_direction

#: The room camera: windows within this angle of its view share it, and it stands this
#: share of their distance behind the scanner (at most ``ROOM_PULL_MAX_M``).
ROOM_CONE_DEG = 50.0
ROOM_PULL = 0.35
ROOM_PULL_MAX_M = 2.5
#: ... and leaves out what lies above the windows' tops by more than this (the ceiling).
CEILING_CLEARANCE_M = 0.4
CAMERA_RISE_M = 0.4


@dataclass(frozen=True)
class RoomView:
    """The room camera (scene coordinates) and which points it leaves out.

    It stands behind the scanner, faces the wall with the most windows and looks at
    them; what lies behind the plane through the scanner across the view (the near
    walls, the furniture at the camera's back) and above the windows (the ceiling) is
    cut away, so nothing stands between the camera and the windows.
    """

    position: NDArray[np.float64]
    focal_point: NDArray[np.float64]
    view_angle: float
    #: Unit view direction (horizontal) and the cut-off height above which points go.
    direction: NDArray[np.float64]
    ceiling: float

    def keep(self, local: NDArray[np.float64], /) -> NDArray[np.bool_]:
        """Points (scene coordinates) the view keeps."""
        ahead = local[:, :2] @ self.direction[:2] >= -0.05
        return ahead & (local[:, 2] <= self.ceiling)


def room_view(detection: Detection, /, *, origin: NDArray[np.float64]) -> RoomView:
    """The :class:`RoomView` for a detection whose scanner is at the scene's origin."""
    centres = (np.array([w.center - origin for w in detection.windows])
               if detection.windows else scanner_view_targets(detection, origin=origin))
    dist = np.linalg.norm(centres[:, :2], axis=1)
    ok = dist > 1e-6
    if not ok.any():  # everything straight above or below the scanner: look along +x
        centres = np.vstack([centres, [[1.0, 0.0, 0.0]]])
        dist, ok = np.r_[dist, 1.0], np.r_[ok, True]
    unit = centres[ok, :2] / dist[ok, None]
    # the glass, where there is any: the view is for it; else every window
    any_glass = any(w.kind == "glass" for w in detection.windows)
    areas = np.array([max(w.width_m * w.height_m, 0.1)
                      * (1.0 if w.kind == "glass" or not any_glass else 0.0)
                      for w in detection.windows] + [1.0] * (len(ok) - len(detection.windows)))
    areas = areas[ok]
    # the direction that has the most window area within the cone
    cos_cone = np.cos(np.radians(ROOM_CONE_DEG))
    support = (unit @ unit.T >= cos_cone) @ areas
    best = int(np.argmax(support))
    inside = (unit @ unit[best] >= cos_cone) & (areas > 0)
    mean = (unit[inside] * areas[inside, None]).sum(axis=0)
    direction = np.array([*(mean / max(np.linalg.norm(mean), 1e-12)), 0.0])
    chosen = centres[ok][inside]
    reach = float(np.median(dist[ok][inside]))
    pull = min(ROOM_PULL * reach, ROOM_PULL_MAX_M)
    height = float(np.mean(chosen[:, 2]))
    # a little above the windows' middle: the scanner's marker shows below them
    position = -pull * direction + np.array([0.0, 0.0, max(height, 0.0) + CAMERA_RISE_M])
    focal = np.array([*(reach * direction[:2]), height])
    # frame the chosen windows' corners from the camera
    idx = [i for i in np.flatnonzero(ok)[inside] if i < len(detection.windows)]
    corners = (np.concatenate([detection.windows[i].corners - origin for i in idx])
               if idx else chosen)
    rays = corners - position
    view = (focal - position) / np.linalg.norm(focal - position)
    cosines = rays @ view / np.maximum(np.linalg.norm(rays, axis=1), 1e-12)
    half = float(np.degrees(np.arccos(np.clip(cosines, -1.0, 1.0))).max())
    ceiling = float(corners[:, 2].max()) + CEILING_CLEARANCE_M
    return RoomView(position=position, focal_point=focal,
                    view_angle=float(np.clip(2.3 * half + 8.0, 45.0, 110.0)),
                    direction=direction, ceiling=ceiling)


def scanner_view_targets(detection: Detection, *,
                         origin: NDArray[np.float64]) -> NDArray[np.float64]:
    """Scene points the scanner camera should frame: the windows' corners, else the
    accepted (else all) candidates' bbox corners at 10 m, else a point ahead on +x."""
    if detection.windows:
        return np.concatenate([w.corners - origin for w in detection.windows])
    cands = [c for c in detection.candidates if c.accepted] or detection.candidates
    if cands:
        box = np.array([[c0, r0, c1, r1] for c0, r0, c1, r1 in (c.bbox_px for c in cands)],
                       dtype=np.float64)
        cols = np.concatenate([box[:, 0], box[:, 2], box[:, 2], box[:, 0]])
        rows = np.concatenate([box[:, 1], box[:, 1], box[:, 3], box[:, 3]])
        return detection.scanner - origin + 10.0 * pixel_to_direction(
            cols, rows, deg_per_px=detection.deg_per_px,
            deg_el=detection.deg_per_px_el, az0_deg=detection.az0_deg,
            el0_deg=detection.el0_deg)
    return np.array([[10.0, 0.0, 0.0]])



# --- room or street ----------------------------------------------------------------------

#: The rule between a room and a street works on the floor plan: the points' horizontal
#: positions in cells of this size around the scanner.
PLAN_CELL_M = 1.0
#: A cell is covered when a point in it lies this far above the scanner (a ceiling, a
#: canopy); the cover is measured over the cells within ``COVER_RADIUS_M``.
COVER_HEIGHT_M = 0.5
COVER_RADIUS_M = 10.0
#: The footprint is the area of the cells within ``FOOTPRINT_RADIUS_M`` that hold points.
FOOTPRINT_RADIUS_M = 20.0
#: A room: at least ``ROOM_COVER`` covered, or ``ROOM_COVER_SMALL`` covered with a
#: footprint under ``ROOM_FOOTPRINT_M2``. Measured on the shared real frames and the
#: simulator's scenes: rooms, offices and halls 0.55-1.00 covered (the 0.55-0.65 ones with
#: footprints of 116-269 m2), streets 0.02-0.43 covered, or (wide-angle ring lidars under
#: awnings and trees) 0.64 covered over 774 m2.
ROOM_COVER = 0.8
ROOM_COVER_SMALL = 0.5
ROOM_FOOTPRINT_M2 = 450.0


@dataclass(frozen=True)
class Framing:
    """Whether a scan is a room or a street (:func:`classify_frame`), and why."""

    kind: str
    #: Share of the floor plan within ``COVER_RADIUS_M`` under a point above the scanner.
    cover: float
    #: Area holding points within ``FOOTPRINT_RADIUS_M``, m2.
    footprint_m2: float

    def describe(self) -> str:
        """One line for the scene's overlay."""
        return (f"{self.kind} frame: {self.cover:.0%} of the floor plan within "
                f"{COVER_RADIUS_M:g} m covered, {self.footprint_m2:,.0f} m2 within "
                f"{FOOTPRINT_RADIUS_M:g} m")


def classify_frame(local: NDArray[np.float64], /) -> Framing:
    """Tell a room from a street (or any open outdoor frame) by what surrounds the scanner.

    A room has a ceiling over the scanner and ends a few metres away; a street is open
    to the sky, and its points spread along it. On the floor plan (1 m cells, the
    points' horizontal positions around the scanner):

    - ``cover``: the share of the cells within 10 m that hold a point at least 0.5 m
      above the scanner (the ceiling is over every cell of a room; outdoors only the
      facades, trees and awnings are);
    - ``footprint_m2``: the area of the cells within 20 m that hold points.

    The scan is a ``room`` when ``cover >= 0.8``, or ``cover >= 0.5`` and the footprint
    is under 450 m2 (a room seen by a narrow ring lidar that misses part of its
    ceiling); otherwise a ``street``. No point within 10 m: a ``street``.

    Parameters
    ----------
    local : ndarray of shape (N, 3), metres
        The points less the scanner's position (z up).

    Returns
    -------
    Framing

    Examples
    --------
    >>> x, y = np.meshgrid(np.arange(-4.0, 4.1, 0.5), np.arange(-3.0, 3.1, 0.5))
    >>> floor = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, -1.5)])
    >>> classify_frame(np.vstack([floor, floor + [0.0, 0.0, 2.8]])).kind
    'room'
    >>> classify_frame(floor).kind
    'street'
    """
    pts = np.asarray(local, dtype=np.float64).reshape(-1, 3)
    radius = np.hypot(pts[:, 0], pts[:, 1])
    near = pts[radius <= FOOTPRINT_RADIUS_M]
    side = 2 * int(np.ceil(FOOTPRINT_RADIUS_M / PLAN_CELL_M)) + 2
    ij = np.floor(near[:, :2] / PLAN_CELL_M).astype(np.int64) + side // 2
    cells = ij[:, 0] * side + ij[:, 1]  # one number per cell
    footprint = float(len(np.unique(cells))) * PLAN_CELL_M ** 2
    close = np.hypot(near[:, 0], near[:, 1]) <= COVER_RADIUS_M
    plan = np.unique(cells[close])
    if not len(plan):
        return Framing("street", 0.0, footprint)
    covered = np.unique(cells[close & (near[:, 2] >= COVER_HEIGHT_M)])
    cover = len(covered) / len(plan)
    is_room = cover >= ROOM_COVER or (cover >= ROOM_COVER_SMALL
                                      and footprint < ROOM_FOOTPRINT_M2)
    return Framing("room" if is_room else "street", float(cover), footprint)


# --- the street camera -------------------------------------------------------------------

#: Windows are on one facade when their normals are within this angle (horizontally)
#: and their centres within this distance of one plane.
FACADE_ANGLE_DEG = 20.0
FACADE_OFFSET_M = 1.0
#: The street camera, at the scanner, looks at the part of its facade with the most
#: windows within this angle of its view (a long facade seen from the street spans
#: more than any camera's view).
STREET_CONE_DEG = 40.0
#: Returns farther (horizontally) from the scanner than the facade's farthest corner
#: times ``STREET_FAR_FACTOR``, or plus ``STREET_FAR_MARGIN_M`` where that is more, are
#: left out: the rest of the street, the ground far away.
STREET_FAR_FACTOR = 2.0
STREET_FAR_MARGIN_M = 10.0


@dataclass(frozen=True)
class StreetView:
    """The street camera (scene coordinates) and which points it leaves out.

    It stands at the scanner, faces the facade with the most windows and looks at the
    middle of the part of it with the most windows within ``STREET_CONE_DEG`` of its
    view. What lies behind the plane through the scanner across the view and the far
    returns (farther than ``keep_m`` horizontally from every scan position) are left
    out; nothing above is cut, so the facade's upper storeys stay.
    """

    position: NDArray[np.float64]
    focal_point: NDArray[np.float64]
    view_angle: float
    #: Unit view direction (horizontal).
    direction: NDArray[np.float64]
    #: Ids of the windows of the facade it faces.
    window_ids: tuple[int, ...]
    #: Horizontal distance from the nearest scan position beyond which points go, metres.
    keep_m: float
    #: Scan positions (scene coordinates) the distance is measured from, shape (K, 3).
    stations: NDArray[np.float64]

    def keep(self, local: NDArray[np.float64], /) -> NDArray[np.bool_]:
        """Points (scene coordinates) the view keeps."""
        ahead = local[:, :2] @ self.direction[:2] >= -0.05
        return ahead & (_plan_distance(local, self.stations) <= self.keep_m)


def _plan_distance(local: NDArray[np.float64],
                   stations: NDArray[np.float64]) -> NDArray[np.float64]:
    """Horizontal distance of each point to the nearest of ``stations``."""
    if len(stations) == 1:
        return np.asarray(np.hypot(*(local[:, :2] - stations[0, :2]).T))
    from scipy.spatial import cKDTree  # a core dependency of glasscore

    dist, _ = cKDTree(stations[:, :2]).query(local[:, :2])
    return np.asarray(dist, dtype=np.float64)


def facades(windows: list[WindowInfo], /, *,
            origin: NDArray[np.float64]) -> list[list[int]]:
    """Group windows by the facade (vertical plane) they lie in.

    Each normal is turned towards the scanner; windows join the facade, taken from the
    largest window down, whose mean normal is within ``FACADE_ANGLE_DEG`` of theirs and
    whose plane their centre is within ``FACADE_OFFSET_M`` of. Windows facing up or down
    (a horizontal normal shorter than 0.5) belong to none.

    Returns
    -------
    list of list of int
        Indices into ``windows``, one list per facade.
    """
    groups: list[list[int]] = []
    normals: list[NDArray[np.float64]] = []
    anchors: list[NDArray[np.float64]] = []
    cos_max = np.cos(np.radians(FACADE_ANGLE_DEG))
    order = sorted(range(len(windows)),
                   key=lambda i: -windows[i].width_m * windows[i].height_m)
    for i in order:
        w = windows[i]
        centre = w.center - origin
        n = np.array([w.normal[0], w.normal[1], 0.0])
        length = float(np.linalg.norm(n))
        if length < 0.5 * max(float(np.linalg.norm(w.normal)), 1e-12):
            continue
        n /= length
        if n @ -centre < 0:  # towards the scanner
            n = -n
        for k, (nf, anchor) in enumerate(zip(normals, anchors, strict=True)):
            unit = nf / np.linalg.norm(nf)
            if n @ unit >= cos_max and abs(unit @ (centre - anchor)) <= FACADE_OFFSET_M:
                groups[k].append(i)
                normals[k] = nf + n
                break
        else:
            groups.append([i])
            normals.append(n.copy())
            anchors.append(centre)
    return groups


def street_view(detection: Detection, /, *, origin: NDArray[np.float64]) -> StreetView:
    """The :class:`StreetView` for a detection whose scanner is at the scene's origin.

    The facade faced (:func:`facades`) is the one with the most glass windows (without
    glass: the most windows), ties going to the larger window area; the camera looks at
    the middle of that facade's windows within ``STREET_CONE_DEG`` of the direction
    that holds the most of them, and its view angle frames their corners. Without
    windows on a vertical plane it faces the candidates (:func:`scanner_view_targets`).
    """
    windows = detection.windows
    any_glass = any(w.kind == "glass" for w in windows)
    groups = facades(windows, origin=origin)
    if groups:
        def weight(group: list[int]) -> tuple[int, int, float]:
            glass = sum(windows[i].kind == "glass" for i in group)
            area = sum(windows[i].width_m * windows[i].height_m for i in group)
            return (glass if any_glass else len(group), len(group), area)

        chosen = _in_cone(max(groups, key=weight), windows, origin=origin)
        corners = np.concatenate([windows[i].corners - origin for i in chosen])
        centres = np.array([windows[i].center - origin for i in chosen])
        ids = tuple(sorted(windows[i].id for i in chosen))
    else:  # no window on a vertical plane: what the scanner camera would frame
        corners = scanner_view_targets(detection, origin=origin)
        centres, ids = corners, ()
    focal = centres.mean(axis=0)
    direction = np.array([focal[0], focal[1], 0.0])
    if np.linalg.norm(direction) < 1e-6:
        direction = np.array([1.0, 0.0, 0.0])
    direction /= np.linalg.norm(direction)
    position = np.zeros(3)
    half = _half_angle(corners, position, focal)
    reach = float(np.hypot(corners[:, 0], corners[:, 1]).max())
    stations = (np.array([s.scanner - origin for s in detection.scans])
                if detection.scans else np.zeros((1, 3)))
    keep_m = max(STREET_FAR_FACTOR * reach, reach + STREET_FAR_MARGIN_M)
    return StreetView(position=position, focal_point=focal,
                      view_angle=float(np.clip(2.2 * half + 8.0, 30.0, 100.0)),
                      direction=direction, window_ids=ids, keep_m=keep_m,
                      stations=stations.reshape(-1, 3))


def _in_cone(group: list[int], windows: list[WindowInfo], /, *,
             origin: NDArray[np.float64]) -> list[int]:
    """The windows of ``group`` within ``STREET_CONE_DEG`` of the direction (from the
    scanner, horizontally) that has the most of them, ties to the larger area."""
    centres = np.array([windows[i].center - origin for i in group])
    flat = centres[:, :2] / np.maximum(np.hypot(centres[:, 0], centres[:, 1]), 1e-9)[:, None]
    inside = flat @ flat.T >= np.cos(np.radians(STREET_CONE_DEG))
    area = np.array([max(windows[i].width_m * windows[i].height_m, 0.1) for i in group])
    best = max(range(len(group)), key=lambda k: (int(inside[k].sum()), float(area @ inside[k])))
    return [i for i, ok in zip(group, inside[best], strict=True) if ok]


def _half_angle(corners: NDArray[np.float64], position: NDArray[np.float64],
                focal: NDArray[np.float64]) -> float:
    """Largest angle, degrees, between the view from ``position`` to ``focal`` and the
    rays to ``corners``."""
    view = focal - position
    view = view / max(float(np.linalg.norm(view)), 1e-12)
    rays = corners - position
    cosines = rays @ view / np.maximum(np.linalg.norm(rays, axis=1), 1e-12)
    return float(np.degrees(np.arccos(np.clip(cosines, -1.0, 1.0))).max())
