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

from .data import Detection, pixel_to_direction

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

