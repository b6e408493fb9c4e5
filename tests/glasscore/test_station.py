"""The scanner position estimated from a scan's points (glasscore.station)."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from glasscore.errors import ScannerPositionError
from glasscore.station import estimate_station, refine_on_grid

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "realdata"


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


@pytest.mark.slow
def test_simulated_stations_refined_on_their_grid_to_a_few_millimetres(two_scans):
    """The density fit alone is 2-5 cm off in height; the 0.3 degree grid pins it."""
    for points, truth in two_scans:
        est = estimate_station(points)
        assert est.grid_step_deg == pytest.approx(0.3, rel=1e-3)
        assert est.grid_coherence is not None and est.grid_coherence > 0.8
        assert np.linalg.norm(est.position - truth) < 0.003
        assert est.sigma_m < 0.003
        assert {"grid_step_deg", "grid_coherence"} <= set(est.info())


@pytest.mark.parametrize("name", ["room_scan1", "room_scan2"])
def test_real_rooms_estimated_within_a_millimetre_of_their_origin(name):
    """Real scans: the density fit put both 4.5-5.8 cm above the origin; their
    elevations lie on a 0.972 degree grid, and on it the estimate is within 1 mm."""
    from glasscore.io import read_scan

    path = REAL / f"{name}.pcd"
    if not path.is_file():
        pytest.skip(f"shared real data not found at {path}")
    est = estimate_station(read_scan(path).points)
    assert np.linalg.norm(est.position) < 0.001
    assert est.grid_step_deg == pytest.approx(0.9722, abs=0.001)


def _grid_room(step_deg: float, *, seed: int = 0):
    """A box room 8 x 6 x 3 m scanned from (1, 0.5, 1.4) on an exact grid of
    ``step_deg`` (elevations and azimuths at half steps), with 3 mm range noise."""
    rng = np.random.default_rng(seed)
    el = np.radians(np.arange(-60 + step_deg / 2, 90, step_deg))
    az = np.radians(np.arange(-180 + step_deg / 2, 180, step_deg))
    e, a = (g.ravel() for g in np.meshgrid(el, az, indexing="ij"))
    d = np.c_[np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]
    origin = np.array([1.0, 0.5, 1.4])
    lo, hi = np.array([-4.0, -3.0, 0.0]), np.array([4.0, 3.0, 3.0])
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (hi - origin) / d, (lo - origin) / d)
    r = t.min(axis=1) + rng.normal(0, 0.003, len(d))
    return origin + d * r[:, None], origin


def test_a_position_some_centimetres_off_moves_onto_the_grid():
    points, origin = _grid_room(0.4)
    fit = refine_on_grid(points, origin + [0.012, -0.02, 0.05])
    assert fit is not None
    assert np.linalg.norm(fit.position - origin) < 0.002
    assert fit.step_deg == pytest.approx(0.4, rel=1e-3)


def test_a_tilted_frame_has_no_grid_and_keeps_the_density_estimate():
    """Tilted by 0.5 degrees the rows are no longer cones about the vertical: no comb,
    no refinement, and the estimate says it was not refined."""
    points, origin = _grid_room(0.4)
    a = np.radians(0.5)
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    tilted = points @ rot.T
    assert refine_on_grid(tilted, origin @ rot.T + [0.0, 0.0, 0.03]) is None
    est = estimate_station(tilted)
    assert est.grid_step_deg is None and "grid_step_deg" not in est.info()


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


def _thinned_facade(seed: int = 0) -> np.ndarray:
    """The shape of a street facade exported without its scanner: one wall 20 x 12 m
    resampled to an even 5 cm spacing (no density law left), recessed windows 0.15 m
    behind it, a band cut out where a sign was, no ground, at national-grid coordinates."""
    rng = np.random.default_rng(seed)
    x, z = np.meshgrid(np.arange(0, 20, 0.05), np.arange(0, 12, 0.05))
    x, z = x.ravel(), z.ravel()
    y = np.where(((x % 4) > 1) & ((x % 4) < 3) & ((z % 4) > 1) & ((z % 4) < 3), 0.15, 0.0)
    keep = ~((z > 3.6) & (z < 4.4))
    pts = np.column_stack([x, y, z])[keep]
    return pts + rng.normal(0, 0.003, pts.shape) + np.array([85000.0, 445000.0, 10.0])


@pytest.mark.parametrize("distance_m", [5.0, 500.0, 3000.0])
def test_the_grid_refinement_of_a_thinned_facade_finds_no_grid_and_does_not_crash(distance_m):
    """Seen from far off, a facade's elevations span too little for the comb's frequency
    window to hold a single FFT bin: that gave a step of NaN, and the next histogram
    ``np.bincount`` of negative indices (a real facade crashed the command line so)."""
    pts = _thinned_facade()
    centre = pts.mean(axis=0) - np.array([0.0, distance_m, 0.0])
    assert refine_on_grid(pts, centre) is None


def test_a_thinned_facade_has_no_position_and_says_so_without_a_meaningless_figure():
    from glasscore.station import reference_for

    ref = reference_for(_thinned_facade(), given=None, source="none")
    assert ref.position is None and ref.info["source"] == "none"
    assert "do not show where they were scanned from" in ref.why_none
    assert not re.search(r"\d{4,}\.\d+ m", ref.why_none)  # no "171803901.42 m"
