"""The shared real ring-lidar frames (Ouster, Hesai, Velodyne; ``../shared/realdata/lidar``,
outside the repo: skipped where absent) run the ray method from their own origin, and
the check of a given position does not take a ring lidar's returns behind returns
(second echoes, glass, leaves, depth edges) for several merged stations."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from glasscore.cli import main
from glasscore.io import read_scan
from glasscore.station import MAX_HIDDEN, hidden_share

ROOT = Path(__file__).resolve().parents[2]
LIDAR = ROOT.parent / "shared" / "realdata" / "lidar"
FRAMES = sorted(LIDAR.glob("*.pcd")) if LIDAR.is_dir() else []


def _frame(name: str) -> Path:
    path = LIDAR / f"{name}.pcd"
    if not path.is_file():
        pytest.skip(f"shared real data not found at {path}")
    return path


@pytest.mark.skipif(not FRAMES, reason="shared real ring-lidar frames not found")
@pytest.mark.parametrize("path", FRAMES, ids=lambda p: p.stem)
def test_a_real_frame_is_explained_by_its_own_viewpoint(path: Path):
    """With fixed 0.5-degree bins, 5 of the 12 frames had 5-18 % of their points
    'behind others' as seen from their own origin (grazing ground, depth edges in a
    bin, dual returns) and were refused as merged stations."""
    scan = read_scan(path)
    assert scan.scanner is not None and scan.scanner_source == "viewpoint"
    assert hidden_share(scan.points, scan.scanner) < MAX_HIDDEN / 5


@pytest.mark.parametrize("name", ["hesai_xt32_room", "ouster_os1-128_street_glass_shopfront"])
def test_a_real_frame_runs_the_ray_method_from_its_viewpoint(name: str, tmp_path: Path):
    out = tmp_path / "out"
    assert main(["detect", str(_frame(name)), "--out", str(out), "--no-progress"]) == 0
    doc = json.loads((out / "windows.json").read_text(encoding="utf-8"))
    assert doc["preset"] == "physics"
    assert doc["scanner_info"]["source"] == "viewpoint"
    assert "hidden_share" not in doc["scanner_info"]


def _ring_frame(dual: bool) -> tuple[np.ndarray, np.ndarray]:
    """A 32-ring frame (1 degree apart, 0.35 degree azimuth steps) in a 10 x 6 x 3 m room,
    the sensor 1 m above the floor: the floor is met at grazing angles. With ``dual``, the
    rays that meet one long wall record a second echo 4 m further along the same ray,
    as a dual-return head does through glass."""
    el = np.radians(np.arange(-16.0, 16.0, 1.0))
    az = np.radians(np.arange(-180.0, 180.0, 0.35))
    e, a = np.meshgrid(el, az, indexing="ij")
    d = np.column_stack([(np.cos(e) * np.cos(a)).ravel(), (np.cos(e) * np.sin(a)).ravel(),
                         np.sin(e).ravel()])
    lo, hi = np.array([-5.0, -3.0, -1.0]), np.array([5.0, 3.0, 2.0])
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, hi / d, np.where(d < 0, lo / d, np.inf)).min(axis=1)
    pts = d * t[:, None]
    origin = np.zeros(3)
    if dual:
        wall = np.abs(pts[:, 1] - 3.0) < 1e-6
        pts = np.concatenate([pts, pts[wall] + 4.0 * d[wall]])
    return pts, origin


def test_second_echoes_and_a_grazing_floor_are_no_sign_of_merged_stations():
    single, origin = _ring_frame(dual=False)
    dual, _ = _ring_frame(dual=True)
    assert len(dual) > 1.2 * len(single)  # a fifth of the points are second echoes
    assert hidden_share(single, origin) < 0.005
    assert hidden_share(dual, origin) < 0.005
