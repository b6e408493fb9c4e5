"""Glass that returns points, and ring lidars' uneven sampling.

A real glass wall returns nearly every ray from the pane near normal incidence, dimly,
and a second return from behind it (a reflection or the space beyond). Spinning lidars
sample rings further apart than their steps along a ring.
"""

from __future__ import annotations

import numpy as np
import pytest

from glasscore import detect, get_preset
from glasscore.physics.grid import auto_grid
from glasscore.projection import direction_of, pixel_of, project
from tests.glasscore.synthetic import HoleRoom, scan_hole_room

ROOM = HoleRoom()


def _returning_glass(pane_intensity: float, *, seed: int = 0):
    """The hole room with a pane in the hole: 90 % of its rays return from the pane
    (``pane_intensity``), half of them with a second return from the far wall; the
    walls return 0.8."""
    pts, s = scan_hole_room(ROOM, step_deg=0.2, seed=seed)
    rng = np.random.default_rng(seed)
    far = pts[:, 0] > ROOM.x_max + 1.0  # rays that went through the hole
    d = (pts[far] - s) / np.linalg.norm(pts[far] - s, axis=1)[:, None]
    pane = s + d * ((ROOM.x_max - s[0]) / d[:, 0])[:, None]
    returns = rng.random(len(pane)) < 0.9
    second = returns & (rng.random(len(pane)) < 0.5)
    keep_far = ~returns | second
    points = np.concatenate([pts[~far], pane[returns], pts[far][keep_far]])
    intensity = np.concatenate([np.full((~far).sum(), 0.8), np.full(returns.sum(),
                                pane_intensity), np.full(keep_far.sum(), 0.15)])
    return points, s, intensity


def _windows_on_hole(result):
    hole_c = np.array([ROOM.x_max, np.mean(ROOM.hole_y), np.mean(ROOM.hole_z)])
    return [w for w in result.windows if np.linalg.norm(w.center - hole_c) < 0.4]


def test_dim_pane_returns_with_points_behind_are_glass():
    pts, s, inten = _returning_glass(0.05)
    found = _windows_on_hole(detect(pts, scanner=s, params=get_preset("physics"),
                                    intensity=inten))
    assert len(found) == 1 and found[0].kind == "glass"
    w = found[0]
    assert w.width_m == pytest.approx(ROOM.hole_y[1] - ROOM.hole_y[0], rel=0.25)
    assert w.height_m == pytest.approx(ROOM.hole_z[1] - ROOM.hole_z[0], rel=0.25)


def test_bright_returns_on_the_plane_are_a_wall():
    # The same returns, as bright as the wall: a surface, not glass.
    pts, s, inten = _returning_glass(0.8)
    found = _windows_on_hole(detect(pts, scanner=s, params=get_preset("physics"),
                                    intensity=inten))
    assert not [w for w in found if w.kind == "glass"]


# --------------------------------------------------------------------- ring sampling

def _ring_directions(elevations_deg, az_step_deg):
    az = np.radians(np.arange(-180.0, 180.0, az_step_deg))
    el = np.radians(np.asarray(elevations_deg))
    A, E = np.meshgrid(az, el)
    return np.column_stack([(np.cos(E) * np.cos(A)).ravel(), (np.cos(E) * np.sin(A)).ravel(),
                            np.sin(E).ravel()])


def test_auto_grid_keeps_square_bins_for_a_regular_scan():
    d = _ring_directions(np.arange(-40.0, 60.0, 0.2), 0.2)  # a TLS: rows as far as columns
    grid = auto_grid(d * 5.0, np.zeros(3), points_per_px=4.0)
    # On the scanner's raster a bin is 7/4 of its 0.2-degree step (grid.raster_ratio).
    assert grid.deg_az == grid.deg_el == pytest.approx(0.35, rel=0.01)


def test_auto_grid_leaves_no_empty_row_between_rings():
    # 32 rings 1.5-3 degrees apart, uneven, 0.4 degrees along each ring.
    gaps = np.linspace(3.0, 1.5, 16)
    upper = np.cumsum(gaps) - gaps[0] / 2
    rings = np.concatenate([upper, -upper])
    pts = _ring_directions(rings, 0.4) * 6.0
    deg_az, deg_el, az0, el0 = auto_grid(pts, np.zeros(3), points_per_px=4.0)
    assert az0 == el0 == 0.0  # uneven rings: no raster, the ladder's grid
    assert deg_el > deg_az
    proj = project(pts, np.zeros(3), deg_per_px=deg_az, deg_el=deg_el, two_pass=False)
    per_row = proj.count.sum(axis=1)
    used = np.flatnonzero(per_row)
    inner = per_row[used.min():used.max() + 1]
    assert np.count_nonzero(inner == 0) <= 1  # a row may fall short at the outermost ring


def test_separate_elevation_step_bins_as_the_formula_says():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(5000, 3)) * [4.0, 4.0, 1.5]
    proj = project(pts, np.zeros(3), deg_per_px=0.7, deg_el=1.9, two_pass=False)
    r = np.linalg.norm(pts, axis=1)
    az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))
    el = np.degrees(np.arcsin(pts[:, 2] / r))
    row = np.floor((90.0 - el) / 1.9).astype(int)
    col = np.floor((az + 180.0) / 0.7).astype(int) % proj.width
    assert (proj.height, proj.width) == (round(180 / 1.9), round(360 / 0.7))
    assert np.array_equal(proj.pixel, row * proj.width + col)
    assert proj.deg_per_row == 1.9
    # pixel_of and direction_of are each other's inverse at pixel centres.
    rows, cols = np.array([3, 40, 80]), np.array([10, 200, 500])
    dirs = direction_of(cols + 0.5, rows + 0.5, 0.7, 1.9)
    az_c = np.degrees(np.arctan2(dirs[:, 1], dirs[:, 0]))
    el_c = np.degrees(np.arcsin(dirs[:, 2]))
    got_r, got_c = pixel_of(az_c, el_c, 0.7, 1.9)
    assert np.array_equal(got_r, rows) and np.array_equal(got_c, cols)


def test_later_echoes_behind_the_plane_are_pane_evidence():
    pts, s, inten = _returning_glass(0.05)
    far = pts[:, 0] > ROOM.x_max + 1.0
    echoes = np.ones(len(pts), dtype=np.uint8)
    # Behind the pane: the second echoes of pulses whose first echo was the pane (the
    # helper keeps those last in the array), and pulses that returned only from behind.
    n_pane = int(np.count_nonzero(np.isclose(inten, 0.05)))
    echoes[far] = 2
    echoes[far & (np.arange(len(pts)) < len(pts) - n_pane)] = 1
    with_echo = _windows_on_hole(detect(pts, scanner=s, params=get_preset("physics"),
                                        intensity=inten, return_number=echoes))
    without = _windows_on_hole(detect(pts, scanner=s, params=get_preset("physics"),
                                      intensity=inten))
    assert "later_echoes" in with_echo[0].kind_basis
    assert with_echo[0].features["later_echoes_behind"] > 0
    assert "later_echoes" not in without[0].kind_basis
    assert without[0].features["later_echoes_behind"] == -1


def test_return_numbers_are_read_from_las(tmp_path):
    import laspy

    from glasscore.io import read_scan

    header = laspy.LasHeader(point_format=1, version="1.4")
    las = laspy.LasData(header)
    las.x, las.y, las.z = np.arange(4.0), np.zeros(4), np.zeros(4)
    las.return_number = np.array([1, 2, 1, 1], dtype=np.uint8)
    las.number_of_returns = np.array([2, 2, 1, 1], dtype=np.uint8)
    las.write(tmp_path / "a.las")
    assert read_scan(tmp_path / "a.las").return_number.tolist() == [1, 2, 1, 1]
    las.return_number = np.ones(4, dtype=np.uint8)
    las.write(tmp_path / "b.las")
    assert read_scan(tmp_path / "b.las").return_number is None  # one echo a pulse: nothing


def test_wall_extent_grows_over_close_points_on_its_plane_only():
    from glasscore.physics.walls import _extend_run

    # Facing points cover 0..1 m; pane returns continue it closely to -0.4 and 1.9 m;
    # clutter 1.1 m further on does not.
    on_plane = np.array([-2.0, -0.4, -0.1, 1.2, 1.5, 1.9, 3.0])
    assert _extend_run((0.0, 1.0), on_plane, gap=0.5) == (-0.4, 1.9)
    assert _extend_run((0.0, 1.0), np.array([1.6, -0.6]), gap=0.5) == (0.0, 1.0)
    assert _extend_run((0.0, 1.0), np.zeros(0), gap=0.5) == (0.0, 1.0)
