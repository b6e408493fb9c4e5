"""The scanner position estimated from a scan's points (glasscore.station)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from glasscore.errors import ScannerPositionError
from glasscore.station import estimate_station


@pytest.fixture(scope="module")
def two_scans():
    from glasscore.evaluation.simulate import build_scene, simulate_scan

    scene = build_scene("office", seed=2)
    out = []
    for k, st in enumerate(scene.all_stations()):
        s = dataclasses.replace(scene, scanner=st)
        scan = simulate_scan(s, step_deg=0.3, physics="real-glass-tls", seed=k)
        out.append((scan.points, np.asarray(s.scanner_world)))
    return out


@pytest.mark.slow
def test_each_station_within_a_decimetre(two_scans):
    for points, truth in two_scans:
        est = estimate_station(points)
        assert np.linalg.norm(est.position - truth) < 0.1
        assert 0 < est.sigma_m < 0.25


def test_too_few_points():
    with pytest.raises(ScannerPositionError, match="too few"):
        estimate_station(np.random.default_rng(0).random((50, 3)))


def test_points_on_no_surface_are_a_clear_error_not_a_solver_crash():
    """Scattered points have no planar neighbourhoods; the fit once started from the mean
    of none (NaN) and scipy raised 'Initial guess is outside of provided bounds'."""
    from glasscore.errors import ScannerPositionError
    from glasscore.station import estimate_station, reference_for

    pts = np.random.default_rng(3).uniform(-5, 5, (5000, 3))
    with pytest.raises(ScannerPositionError, match="surfaces"):
        estimate_station(pts)
    ref = reference_for(pts, given=None, source="none")
    assert ref.position is None and "surfaces" in ref.why_none
