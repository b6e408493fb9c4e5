"""Stable results: a scanner moved by up to 1 mm, or the points rounded to float32, give
the same windows.

A float32 position is what CloudCompare's sensor stores (about 5e-8 m off), and float32
points are what it holds in memory, relative to the cloud's Global Shift. Neither should
change what a user gets: the same windows, centres within 1 cm, and the same window
label on at least 99.9 % of the points.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import glasscore
from glasscore.io import read_sidecar_scanner
from glasscore.physics.grid import snap_to_ladder
from glasscore.physics.walls import _PairPool, _settled_plane

SAMPLES = Path(__file__).parents[2] / "sample_data"
CENTRE_TOL_M = 0.01
MIN_SAME_LABEL = 0.999


@pytest.fixture(scope="module", params=["office", "corridor", "hall"])
def office(request) -> tuple[glasscore.Scan, np.ndarray, glasscore.DetectionResult]:
    """A bundled sample, its scanner and its detection. The corridor's windows moved by
    up to 1.5 cm under a 1 mm move of the scanner before the grid was fitted to the
    scanner's raster (physics/grid.py); the hall's by up to 2.8 cm before the snap of an
    edge to its mullion grid faded out at a pixel (physics/openings.py)."""
    sample = SAMPLES / request.param / f"{request.param}.laz"
    scan = glasscore.read_scan(sample)
    scanner = np.asarray(read_sidecar_scanner(sample), dtype=np.float64)
    base = glasscore.detect(scan.points, scanner=scanner, intensity=scan.intensity)
    assert len(base.windows) >= 3  # the sample's windows, or the test proves nothing
    return scan, scanner, base


def _assert_same(base: glasscore.DetectionResult, other: glasscore.DetectionResult) -> None:
    assert len(other.windows) == len(base.windows)
    centres = np.array([w.center for w in other.windows])
    for w in base.windows:
        d = np.linalg.norm(centres - w.center, axis=1)
        j = int(np.argmin(d))
        assert d[j] <= CENTRE_TOL_M, f"window {w.id} moved {d[j] * 100:.1f} cm"
        assert other.windows[j].kind == w.kind
    same = np.mean((base.window_id > 0) == (other.window_id > 0))
    assert same >= MIN_SAME_LABEL


_shift = st.tuples(*(st.floats(-1.0, 1.0) for _ in range(3))).map(np.array).filter(
    lambda v: 0 < np.linalg.norm(v) <= 1.0)


@settings(max_examples=3, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(shift_mm=_shift)
def test_scanner_moved_by_up_to_a_millimetre_gives_the_same_windows(office, shift_mm):
    scan, scanner, base = office
    moved = glasscore.detect(scan.points, scanner=scanner + shift_mm / 1000.0,
                             intensity=scan.intensity)
    _assert_same(base, moved)


@pytest.fixture(scope="module", params=["room_scan2", "room_scan1"])
def real_room(request) -> tuple[glasscore.Scan, glasscore.DetectionResult]:
    """A real PCL scan of a room (coarse, without intensity) and its detection.
    room_scan2's windows moved by 0.8-2.1 cm under 1 mm moves, and its window was lost
    under one, before the wall planes settled and the rooms' bin size stopped tipping
    between the ladder's rungs (physics/walls.py, physics/grid.py). room_scan1's
    passages then still moved by 1.3-3.3 cm under 7 of 24 moves, before the edge
    refinement's walk stopped depending on which sparse edge pixels the pixel box kept
    and on which side of a strip's boundary a column of rays fell
    (physics/openings.py, refine_box)."""
    path = REAL_ROOM.with_name(f"{request.param}.pcd")
    if not path.is_file():
        pytest.skip(f"shared real data not found at {path}")
    scan = glasscore.read_scan(path)
    base = glasscore.detect(scan.points, scanner=np.zeros(3))
    assert len(base.windows) >= 3
    return scan, base


@settings(max_examples=3, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(shift_mm=_shift)
# the move (0.82 mm) that tipped room_scan2's bins onto the next rung and lost its window
@example(shift_mm=np.array([0.7476377650221952, 0.16706831156621806, 0.2937108231698492]))
# room_scan1: the move that took a pixel from its passage's sparse bottom row (3.3 cm),
# and one that took a column of rays over a strip's boundary at the other's side (1.3 cm)
@example(shift_mm=np.array([0.34860232469229985, 0.8287936815703107, 0.33332292265399877]))
@example(shift_mm=np.array([-0.31511050821301534, 0.2441619890827398, 0.6411910574323595]))
def test_a_real_room_scanner_moved_by_up_to_a_millimetre_gives_the_same_windows(
        real_room, shift_mm):
    scan, base = real_room
    _assert_same(base, glasscore.detect(scan.points, scanner=shift_mm / 1000.0))


def test_a_real_rooms_points_rounded_a_kilometre_out_give_the_same_windows(real_room):
    # The file's points are float32 already; held as float32 1 km from their origin
    # (a shift CloudCompare would not suggest, so a rounding of up to 3e-5 m) they are not.
    scan, base = real_room
    rounded = (scan.points + 1000.0).astype(np.float32).astype(np.float64) - 1000.0
    assert not np.array_equal(rounded, scan.points)
    _assert_same(base, glasscore.detect(rounded, scanner=np.zeros(3)))


def test_float32_sensor_position_gives_the_same_windows(office):
    scan, scanner, base = office
    # relative to the cloud's Global Shift, as CloudCompare holds it: national-grid
    # coordinates in float32 would be a move of several millimetres, not a rounding
    shift = np.floor(scan.points.min(axis=0))
    as_sensor = (scanner - shift).astype(np.float32).astype(np.float64) + shift
    assert not np.array_equal(as_sensor, scanner)
    _assert_same(base, glasscore.detect(scan.points, scanner=as_sensor,
                                        intensity=scan.intensity))


def test_float32_points_give_the_same_windows(office):
    scan, scanner, base = office
    shift = np.floor(scan.points.min(axis=0))  # as CloudCompare's Global Shift
    rounded = (scan.points - shift).astype(np.float32).astype(np.float64) + shift
    assert not np.array_equal(rounded, scan.points)
    _assert_same(base, glasscore.detect(rounded, scanner=scanner, intensity=scan.intensity))


def test_auto_grid_snaps_to_a_ladder():
    assert snap_to_ladder(0.1) == pytest.approx(0.1)
    # 0.3 % apart, as a 1 mm move of the scanner changes the estimate on a coarse room
    assert snap_to_ladder(1.5735) == snap_to_ladder(1.5683)
    rungs = {snap_to_ladder(v) for v in np.geomspace(0.05, 2.0, 400)}
    ratios = np.diff(np.log2(sorted(rungs)))
    assert np.allclose(ratios, 1 / 16)


def test_ransac_pairs_change_only_where_a_point_changed():
    rng = np.random.default_rng(0)
    alive = np.ones(5000, dtype=bool)
    pool = _PairPool(np.arange(5000), np.random.default_rng(3))
    a0, b0 = pool.alive_pairs(alive, 400)
    alive[rng.choice(5000, 50, replace=False)] = False
    a1, b1 = _PairPool(np.arange(5000), np.random.default_rng(3)).alive_pairs(alive, 400)
    kept = alive[a0] & alive[b0]
    # the pairs that survive are the same pairs, in the same order; only the few that
    # lost a point are replaced
    assert kept.sum() < 400
    assert np.array_equal(a1[:kept.sum()], a0[kept])
    assert np.array_equal(b1[:kept.sum()], b0[kept])
    assert np.all(alive[a1] & alive[b1])
    assert len(a1) == 400


def test_a_wall_plane_does_not_depend_on_the_hypothesis_it_was_found_from():
    # a wall, and a frame standing 3.3 cm out of it along one end: hypotheses a little
    # apart take the frame in or leave it out, and one refit of their inliers differs
    rng = np.random.default_rng(0)
    u = np.r_[rng.uniform(-3.0, 3.0, 2000), rng.uniform(1.0, 3.0, 300)]
    y = np.r_[rng.normal(-2.0, 0.005, 2000), rng.normal(-2.0 + 0.033, 0.003, 300)]
    xy = np.column_stack([u, y])
    facing = np.tile([0.0, 1.0], (len(xy), 1))
    planes = []
    for deg in (0.0, 0.6, -0.6, 1.0):
        a = np.radians(deg)
        planes.append(_settled_plane(xy, facing, np.array([-np.sin(a), np.cos(a)]), -2.0, 0.04))
    for n2, c in planes[1:]:
        assert np.array_equal(n2, planes[0][0]) and c == planes[0][1]
    # and it is the fit of the wall with its frame, not the start it was given
    assert planes[0][1] == pytest.approx(-1.9963, abs=5e-4)


REAL_ROOM = Path(__file__).parents[2].parent / "shared" / "realdata" / "room_scan2.pcd"


def _walls(points: np.ndarray, scanner: np.ndarray) -> list:
    """The physics method's wall planes, found as :func:`detect_openings` finds them."""
    from glasscore.params import get_preset
    from glasscore.physics.method import scan_walls
    from glasscore.pipeline import project_for

    p = get_preset("physics")
    proj = project_for(points, scanner, p)
    rows = np.arange(len(points))[proj.pixel >= 0]
    return scan_walls(points, scanner, proj, rows, params=p.openings)


def test_a_real_rooms_walls_do_not_depend_on_a_millimetre():
    """The wall search on a real room scan (coarse, half its points duplicates) found 3
    to 6 walls as the scanner moved by under 1 mm, before its hypotheses stopped
    depending on how many points were still unexplained, and before small walls got
    hypotheses of their own (single points with their normals). Their planes turned by
    up to 0.37 degrees and moved by up to 16 mm before each was refitted to a fixed point
    (walls._settled_plane); now by under 0.1 degrees and 3 mm."""
    if not REAL_ROOM.is_file():
        pytest.skip(f"shared real data not found at {REAL_ROOM}")
    scan = glasscore.read_scan(REAL_ROOM)
    base = _walls(scan.points, np.zeros(3))
    assert len(base) >= 4
    rng = np.random.default_rng(5)
    for _ in range(3):
        d = rng.normal(size=3)
        d *= 0.001 * rng.uniform(0.3, 1.0) / np.linalg.norm(d)
        moved = _walls(scan.points, d)
        assert len(moved) == len(base)
        for w in base:
            match = [m for m in moved
                     if float(m.normal @ w.normal) > np.cos(np.radians(0.15))
                     and abs((m.c - m.normal @ d) - w.c) < 0.005]
            assert match, f"wall c={w.c:.2f} n={np.round(w.normal, 3)} lost"


def test_a_real_rooms_passage_keeps_its_far_end_on_fixed_bins():
    """room_scan1's 4 m passage ends where its wall does, seen 72-78 degrees off its
    normal, and the wall runs past it on returns 3.7-4.3 cm from its plane. On the
    1.532 degree bins of the given position, a 0.96 mm move took them out of the band of
    the wall's first refit, the wall ended short and the passage's centre moved by
    20.7 cm; the wall's extent now takes the points near its settled plane too. (The
    automatic grid then tipped the bins onto the next rung under the same moves, until
    the step estimate closed the scanner's empty cells: physics/grid.py.)"""
    import dataclasses

    path = REAL_ROOM.with_name("room_scan1.pcd")
    if not path.is_file():
        pytest.skip(f"shared real data not found at {path}")
    scan = glasscore.read_scan(path)
    p = glasscore.get_preset("physics")
    p = dataclasses.replace(p, projection=dataclasses.replace(
        p.projection, auto_resolution=False, deg_per_px=snap_to_ladder(1.532)))
    base = glasscore.detect(scan.points, scanner=np.zeros(3), params=p)
    assert len(base.windows) >= 3
    rng = np.random.default_rng(1)
    for _ in range(3):
        d = rng.normal(size=3)
        d *= 0.001 * rng.uniform(0.2, 1.0) / np.linalg.norm(d)
        _assert_same(base, glasscore.detect(scan.points, scanner=d, params=p))
