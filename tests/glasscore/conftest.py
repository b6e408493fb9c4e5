from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from glasscore.io import write_las
from tests.glasscore.synthetic import scan_hole_room

# The test room is sampled every 0.2 degree; 0.4 degree bins give about 4 points per
# bin, the regime of the thesis (0.1 degree bins over a 0.036 degree RTC360 scan).
COARSE = {"projection.deg_per_px": "0.4"}


@pytest.fixture(scope="session")
def hole_room() -> tuple[np.ndarray, np.ndarray]:
    return scan_hole_room(step_deg=0.2, az_range=(-180.0, 180.0), el_range=(-60.0, 90.0))


@pytest.fixture()
def hole_room_file(tmp_path, hole_room):
    pts, s = hole_room
    path = tmp_path / "room.laz"
    write_las(path, pts, intensity=np.full(len(pts), 0.5))
    (tmp_path / "room.scanner.txt").write_text(" ".join(f"{v:.6f}" for v in s))
    return path


@pytest.fixture(scope="session")
def ring_hall(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ring64 suite's hall_ring_s1: a curtain wall of three rows of panes 7 m in
    front of a 64-ring lidar, whose rings lie about 0.25 m apart on it (its lower
    transom is 8 cm high), with the optical glass of the measured wall; what the panes
    mirror and what lies behind them is too far to return, so near normal incidence
    most bins hold the pane's return alone."""
    from glasscore.evaluation.simulate import build_scene, write_scene_folder

    d = tmp_path_factory.mktemp("ring_hall") / "hall"
    write_scene_folder(build_scene("hall", seed=1), d, pattern="ring64", step_deg=0.6,
                       physics="real-glass-64", seed=1)
    return d
