"""How far a wall runs (`walls._extend_run`, `walls._seen_share`): a gap along a wall
where the scan holds no data at all does not end the wall."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from glasscore.physics.walls import EXTEND_GAP_M, _extend_run


def test_a_gap_ends_the_run_only_where_the_scan_saw_it() -> None:
    u = np.concatenate([np.arange(0.0, 4.0, 0.1), np.arange(6.0, 9.0, 0.1)])
    # a 2 m gap the scan saw (rays came back from beyond it): the wall ends at 3.9
    lo, hi = _extend_run((0.0, 1.0), u, gap=EXTEND_GAP_M, seen=lambda a, b: 1.0)
    assert (lo, hi) == (0.0, pytest.approx(3.9))
    # the same gap in lost data: the wall goes on to 8.9
    _, hi = _extend_run((0.0, 1.0), u, gap=EXTEND_GAP_M, seen=lambda a, b: 0.0)
    assert hi == pytest.approx(8.9)
    # a fifth of it seen is 0.4 m of gap: under the 0.5 m allowed
    assert _extend_run((0.0, 1.0), u, gap=EXTEND_GAP_M, seen=lambda a, b: 0.2)[1] == (
        pytest.approx(8.9))
    assert _extend_run((0.0, 1.0), u, gap=EXTEND_GAP_M, seen=lambda a, b: 0.3)[1] == (
        pytest.approx(3.9))
    # without a seen share, as before
    assert _extend_run((0.0, 1.0), u, gap=EXTEND_GAP_M) == (0.0, pytest.approx(3.9))


def test_a_glass_wall_seen_by_a_ring_lidar_that_loses_packets_is_found(tmp_path: Path):
    """The realistic suite's glass corridor (seed 2) as a frame of the 64-ring lidar, with
    15 % of its azimuth columns lost in packets of 16 (the suite's ``packets-15``, its
    stress seed 1). A lost packet left a gap of several degrees along the 12 m glass
    wall, and the wall ended there: 4 of its 10 panes were found; with the lost columns
    not counted as gap, 8 were when this test was written."""
    from glasscore.evaluation.simulate import simulate_scene
    from glasscore.evaluation.simulate.stress import stress_scene
    from glasscore.evaluation.suite import run_suite

    folder = simulate_scene("glass_corridor", out_dir=tmp_path / "gc", seed=2,
                            pattern="ring64", step_deg=0.6, physics="real-glass-64")
    stressed = stress_scene(folder.paths["scan"].parent, tmp_path / "gc-packets",
                            "packets-15", seed=1)
    (score,) = run_suite([stressed], ["physics"], tmp_path / "report",
                         plots=False)["physics"]
    found = score.thresholds[0.5].matches
    assert len(found) >= 7, f"{len(found)} of the glass wall's 10 panes found at IoU 0.5"
