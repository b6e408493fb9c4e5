"""A glass wall seen by a ring lidar: its transoms and sills get a normal from their row.

Between panes whose first returns lie behind the plane (reflections, the room seen
through) or that return nothing, a curtain wall's members have no neighbour above or
below on the wall, so they got no normal, and a curtain wall 10 m from a 64-ring lidar
was never found as a wall (:func:`glasscore.physics.walls._row_normals`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from glasscore.physics.walls import sample_normals
from glasscore.projection import project


def _one_ring(ranges_m: np.ndarray, az_deg: np.ndarray) -> np.ndarray:
    """Returns of the ring at elevation 0 whose rays end ``ranges_m`` along x."""
    a = np.radians(az_deg)
    d = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
    return d * (ranges_m / d[:, 0])[:, None]


def _normals(pts: np.ndarray) -> np.ndarray:
    proj = project(pts, np.zeros(3), deg_per_px=1.2, deg_el=1.7, az0_deg=0.6,
                   el0_deg=0.85, two_pass=False)
    inner = np.flatnonzero(np.abs(np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))) < 20)
    return sample_normals(pts, np.zeros(3), proj, proj.pixel[inner])


@pytest.mark.parametrize(("noise_m", "share"), [(0.005, 0.9), (0.03, 0.3)])
def test_a_transom_between_empty_panes_gets_its_walls_normal(noise_m, share):
    """A transom 10 m away, one ring across it, the rings above and below through panes
    that return nothing: no normal from the four neighbours, the wall's from the row.
    With 3 cm of range noise (a 64-ring head's) fewer bins line up (about 45 %)."""
    rng = np.random.default_rng(1)
    az = np.arange(-25.0, 25.0, 0.6)
    pts = _one_ring(10.0 + rng.normal(0.0, noise_m, len(az)), az)
    normals = _normals(pts)
    got = np.any(normals != 0, axis=1)
    assert got.mean() > share
    assert np.all(np.abs(normals[got, 0]) > np.cos(np.radians(10)))
    assert np.all(normals[:, 2] == 0.0)


def test_on_a_square_grid_a_lone_row_stays_without_a_normal():
    """On a square grid (a terrestrial scanner's, the real room scans') the bins above
    and below sample the bin's own surface, and a bin without them is an edge: no normal
    from the row there (on room_scan1 it made a plane come and go with a millimetre's
    move of the scanner)."""
    rng = np.random.default_rng(1)
    az = np.arange(-25.0, 25.0, 0.6)
    pts = _one_ring(10.0 + rng.normal(0.0, 0.005, len(az)), az)
    proj = project(pts, np.zeros(3), deg_per_px=1.2, deg_el=1.2, az0_deg=0.6,
                   el0_deg=0.6, two_pass=False)
    normals = sample_normals(pts, np.zeros(3), proj, proj.pixel)
    assert not np.any(normals != 0)


def test_a_ragged_row_gets_no_normal():
    """The same ring through leaves (depths spread over a metre): its bins do not line
    up, and they stay without a normal rather than lend a wall their area."""
    rng = np.random.default_rng(2)
    az = np.arange(-25.0, 25.0, 0.6)
    pts = _one_ring(10.0 + rng.uniform(-0.5, 0.5, len(az)), az)
    normals = _normals(pts)
    assert np.mean(np.any(normals != 0, axis=1)) < 0.15


def test_a_curtain_wall_seen_by_a_ring_lidar_is_found(tmp_path: Path):
    """The hall of the ring64 suite (seed 2): its curtain wall 9.7 m from the 64-ring
    lidar, panes with the calibrated glass. Without the rows' normals the wall was not
    found and none of its 34 panes either; with them, 19 were when this test was
    written."""
    from glasscore.evaluation.simulate import simulate_scene
    from glasscore.evaluation.suite import run_suite

    folder = simulate_scene("hall", out_dir=tmp_path / "hall", seed=2, pattern="ring64",
                            step_deg=0.6, physics="real-glass-64")
    (score,) = run_suite([folder.paths["scan"].parent], ["physics"], tmp_path / "report",
                         plots=False)["physics"]
    found = score.thresholds[0.5].matches
    assert len(found) >= 12, f"{len(found)} of the hall's panes found at IoU 0.5"


if __name__ == "__main__":
    raise SystemExit(pytest.main([__file__, "-q"]))
