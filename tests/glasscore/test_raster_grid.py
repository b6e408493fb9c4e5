"""The grid fitted to a scanner's own raster (stable results).

A terrestrial scanner's rays lie on a comb in elevation and in azimuth. Bins that are a
whole number of quarter steps across, with their edges kept an eighth of a step clear of
every ray, hold the same rays whatever the scanner position within a few millimetres;
bins from a ladder of round sizes cut through the rays somewhere, and a 1 mm move then
moves rays between bins.
"""

from __future__ import annotations

import numpy as np
import pytest

from glasscore.physics.grid import auto_grid, estimate_step_deg, scanner_raster
from glasscore.projection import project


def _raster(step_az: float, step_el: float, phase_az: float, phase_el: float, *,
            el_lo: float = -50.0, el_hi: float = 70.0, seed: int = 0,
            ) -> np.ndarray:
    """A TLS raster seen from the origin: ray (i, j) at azimuth ``-180 + phase_az + j *
    step_az`` and elevation ``90 - phase_el - i * step_el``, ranges 2-12 m."""
    az = -180.0 + phase_az + np.arange(0.0, 360.0 - phase_az, step_az)
    x_el = phase_el + np.arange(0.0, 180.0, step_el)
    el = 90.0 - x_el
    el = el[(el > el_lo) & (el < el_hi)]
    A, E = np.meshgrid(np.radians(az), np.radians(el))
    d = np.column_stack([(np.cos(E) * np.cos(A)).ravel(), (np.cos(E) * np.sin(A)).ravel(),
                         np.sin(E).ravel()])
    r = np.random.default_rng(seed).uniform(2.0, 12.0, len(d))
    return d * r[:, None]


@pytest.mark.parametrize(("step_az", "step_el", "phase_az", "phase_el", "band"),
                         [(0.25, 0.25, 0.125, 0.125, 60.0), (0.3, 0.2, 0.07, 0.16, 60.0),
                          (0.036, 0.036, 0.011, 0.029, 4.0)])
def test_the_raster_is_measured(step_az, step_el, phase_az, phase_el, band):
    pts = _raster(step_az, step_el, phase_az, phase_el, el_lo=-band, el_hi=band)
    found = scanner_raster(pts, np.zeros(3), guess_deg=estimate_step_deg(pts, np.zeros(3)))
    assert found is not None
    el, az = found
    assert el.step_deg == pytest.approx(step_el, rel=1e-4)
    assert az.step_deg == pytest.approx(step_az, rel=1e-4)
    # every ray on the measured comb, to a small part of a step
    x_az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0])) + 180.0
    x_el = 90.0 - np.degrees(np.arctan2(pts[:, 2], np.hypot(pts[:, 0], pts[:, 1])))
    for comb, x in ((el, x_el), (az, x_az)):
        off = ((x - comb.phase_deg) / comb.step_deg + 0.5) % 1.0 - 0.5
        assert np.abs(off).max() < 0.02
    assert el.coherence > 0.9 and az.coherence > 0.9


def test_bins_keep_their_edges_clear_of_the_rays():
    pts = _raster(0.3, 0.2, 0.07, 0.16)
    grid = auto_grid(pts, np.zeros(3), points_per_px=4.0)
    # 4 points a bin asked for: 1.75 steps across (raster_ratio)
    assert grid.deg_az == pytest.approx(0.525, rel=1e-4)
    assert grid.deg_el == pytest.approx(0.35, rel=1e-4)
    az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))
    el = np.degrees(np.arctan2(pts[:, 2], np.hypot(pts[:, 0], pts[:, 1])))
    # where each ray sits inside its bin, in bins: 7 rays in 4 bins, no ray nearer an
    # edge than an eighth of a step (1/14 of a bin)
    u = ((az + 180.0 - grid.az0_deg) / grid.deg_az) % 1.0
    v = ((90.0 - grid.el0_deg - el) / grid.deg_el) % 1.0
    for f in (u, v):
        assert np.minimum(f, 1.0 - f).min() > 1.0 / 14.0 - 0.005
        # and the rays sit at the 7 positions of a 7-in-4 pattern
        assert len(np.unique(np.round(f * 14.0))) == 7


def test_a_millimetre_moves_no_ray_to_another_bin():
    """The point of the fitted grid: with the scanner moved by under 1 mm, every point
    2.5 m or more away (also horizontally) stays in its bin: it turns by at most 0.02
    degrees, and an eighth of a step is 0.031. The ladder's grid (0.436 degrees for
    this 0.25 degree raster) moves some."""
    pts = _raster(0.25, 0.25, 0.125, 0.125, seed=2)
    grid = auto_grid(pts, np.zeros(3), points_per_px=4.0)
    moved_by = np.array([0.0006, -0.0005, 0.0004])
    a = project(pts, np.zeros(3), deg_per_px=grid.deg_az, deg_el=grid.deg_el,
                az0_deg=grid.az0_deg, el0_deg=grid.el0_deg, two_pass=False)
    b = project(pts, moved_by, deg_per_px=grid.deg_az, deg_el=grid.deg_el,
                az0_deg=grid.az0_deg, el0_deg=grid.el0_deg, two_pass=False)
    far = np.hypot(pts[:, 0], pts[:, 1]) >= 2.5
    assert far.mean() > 0.5
    assert np.array_equal(a.pixel[far], b.pixel[far])
    ladder_a = project(pts, np.zeros(3), deg_per_px=0.4362030930661031, two_pass=False)
    ladder_b = project(pts, moved_by, deg_per_px=0.4362030930661031, two_pass=False)
    assert not np.array_equal(ladder_a.pixel[far], ladder_b.pixel[far])


def test_pixel_centres_and_bins_agree_with_an_offset():
    pts = _raster(0.3, 0.2, 0.07, 0.16)
    grid = auto_grid(pts, np.zeros(3), points_per_px=4.0)
    proj = project(pts, np.zeros(3), deg_per_px=grid.deg_az, deg_el=grid.deg_el,
                   az0_deg=grid.az0_deg, el0_deg=grid.el0_deg, two_pass=False)
    rows, cols = np.divmod(proj.pixel.astype(np.int64), proj.width)
    centre = proj.direction_of(cols + 0.5, rows + 0.5)
    az, el = np.degrees(np.arctan2(centre[:, 1], centre[:, 0])), np.degrees(np.arcsin(centre[:, 2]))
    back_r, back_c = proj.pixel_of(az, el)
    assert np.array_equal(back_r, rows) and np.array_equal(back_c, cols)
    assert np.allclose(proj.row_elevations_deg()[rows], el)


def test_no_raster_for_uneven_rings_or_scattered_directions():
    rng = np.random.default_rng(4)
    scattered = rng.normal(size=(50_000, 3)) * [5.0, 5.0, 2.0]
    assert scanner_raster(scattered, np.zeros(3),
                          guess_deg=estimate_step_deg(scattered, np.zeros(3))) is None
    # 32 rings 1.5-3 degrees apart, uneven, 0.4 degrees along each ring
    gaps = np.linspace(3.0, 1.5, 16)
    upper = np.cumsum(gaps) - gaps[0] / 2
    rings = np.concatenate([upper, -upper])
    az = np.radians(np.arange(-180.0, 180.0, 0.4))
    A, E = np.meshgrid(az, np.radians(rings))
    ring_pts = 6.0 * np.column_stack([(np.cos(E) * np.cos(A)).ravel(),
                                      (np.cos(E) * np.sin(A)).ravel(), np.sin(E).ravel()])
    assert scanner_raster(ring_pts, np.zeros(3),
                          guess_deg=estimate_step_deg(ring_pts, np.zeros(3))) is None


def test_near_rays_do_not_bend_the_fitted_raster():
    """Half the rays 1-1.5 m away (a corridor's walls), half 15-30 m: a 1 mm move turns
    the near ones by up to 0.06 degrees and the far ones by 0.004. Counted alike, the
    near ones stretched the fitted step by 1.5e-4 of itself, and the bin edges moved by
    up to 0.027 degrees (on the corridor sample, where a wall is seen at 77 degrees 1.3
    m away, 0.028 degrees moved a window 1.2 cm). Rays weigh as their range squared,
    the inverse of the variance a scanner's shift gives their angle."""
    az = -180.0 + 0.07 + np.arange(0.0, 360.0 - 0.07, 0.3)
    el = 90.0 - (0.16 + np.arange(0.0, 180.0, 0.3))
    el = el[(el > -50.0) & (el < 70.0)]
    A, E = np.meshgrid(np.radians(az), np.radians(el))
    d = np.column_stack([(np.cos(E) * np.cos(A)).ravel(), (np.cos(E) * np.sin(A)).ravel(),
                         np.sin(E).ravel()])
    rng = np.random.default_rng(0)
    r = np.where(rng.random(len(d)) < 0.5, rng.uniform(1.0, 1.5, len(d)),
                 rng.uniform(15.0, 30.0, len(d)))
    pts = d * r[:, None]
    a = auto_grid(pts, np.zeros(3), points_per_px=4.0)
    b = auto_grid(pts, np.array([0.001, 0.0, 0.0]), points_per_px=4.0)
    assert abs(b.deg_az / a.deg_az - 1.0) < 3e-5
    k = np.arange(int(360.0 / a.deg_az) + 1)
    shift = np.abs((b.az0_deg + k * b.deg_az) - (a.az0_deg + k * a.deg_az))
    assert shift.max() < 0.3 / 16  # a sixteenth of a step: rays keep their eighth clear


def _stepped_rows_uneven_columns(seed: int = 0) -> np.ndarray:
    """A scanner that steps its elevation evenly (0.972 degrees) and its head unevenly:
    columns 0.78-1.4 degrees apart at random, as in the shared real room scans (no comb
    in azimuth)."""
    rng = np.random.default_rng(seed)
    gaps = rng.choice([1.21, 1.21, 1.21, 0.78, 0.95, 1.05, 1.4], 400)
    az = -179.7 + np.concatenate([[0.0], np.cumsum(gaps)])
    az = az[az < 180.0]
    el = 90.0 - (0.3 + np.arange(0.0, 180.0, 0.972))
    el = el[(el > -60.0) & (el < 80.0)]
    A, E = np.meshgrid(np.radians(az), np.radians(el))
    d = np.column_stack([(np.cos(E) * np.cos(A)).ravel(), (np.cos(E) * np.sin(A)).ravel(),
                         np.sin(E).ravel()])
    return d * rng.uniform(2.0, 12.0, len(d))[:, None]


def test_a_stepped_scanner_with_uneven_columns_gets_bins_of_its_true_step():
    # Rays further apart than the 1 degree cells of the step estimate leave cells empty
    # between them: the count ran 8 % short on the real rooms and tipped them between
    # the ladder's rungs under 1 mm moves. Where the elevations lie on a comb, empty
    # cells inside the covered field are closed.
    from glasscore.physics.grid import snap_to_ladder

    pts = _stepped_rows_uneven_columns()
    solid = 2.0 * np.pi * (np.sin(np.radians(80.0)) - np.sin(np.radians(-60.0)))
    true_step = np.degrees(np.sqrt(solid / len(pts)))
    grid = auto_grid(pts, np.zeros(3), points_per_px=4.0)
    assert grid.deg_az == grid.deg_el == pytest.approx(snap_to_ladder(2.0 * true_step))
    rng = np.random.default_rng(4)
    for _ in range(3):
        d = rng.normal(size=3)
        d *= 0.001 / np.linalg.norm(d)
        assert auto_grid(pts, d, points_per_px=4.0) == grid


def _voxel_thinned(pts: np.ndarray, voxel_m: float) -> np.ndarray:
    """One point per ``voxel_m`` cube, the first in the cloud's order (as a spatial
    subsampling after the scan keeps one of each cell's points)."""
    _, first = np.unique(np.floor(pts / voxel_m).astype(np.int64), axis=0, return_index=True)
    return pts[np.sort(first)]


def _room(pts: np.ndarray) -> np.ndarray:
    """The rays of ``pts`` (from the origin) ended on the walls of a 12 x 8 x 4 m box."""
    d = pts / np.linalg.norm(pts, axis=1)[:, None]
    half = np.array([6.0, 4.0, 2.0])
    with np.errstate(divide="ignore"):
        t = np.min(half / np.abs(d), axis=1)
    return d * t[:, None]


def test_a_thinned_raster_gets_bins_that_hold_its_rays_still_clear_of_them():
    """A room's walls thinned to 5 cm keep one in a few of the raster's rays at 4 m
    and fewer nearer: on bins of 1.75 steps most bins are empty. The bins grow to hold
    as many kept rays as the whole raster's bins hold rays, and their edges stay clear
    of the rays."""
    whole = _room(_raster(0.25, 0.25, 0.125, 0.125, el_lo=-30.0, el_hi=30.0, seed=3))
    pts = _voxel_thinned(whole, 0.05)
    assert len(pts) < 0.4 * len(whole)
    grid = auto_grid(pts, np.zeros(3), points_per_px=4.0)
    native = auto_grid(whole, np.zeros(3), points_per_px=4.0)
    assert native.deg_az == pytest.approx(0.4375, rel=1e-4)
    assert grid.deg_az > 1.5 * native.deg_az and grid.deg_el == grid.deg_az
    proj = project(pts, np.zeros(3), deg_per_px=grid.deg_az, deg_el=grid.deg_el,
                   az0_deg=grid.az0_deg, el0_deg=grid.el0_deg, two_pass=False)
    occupied = proj.count[proj.count > 0]
    assert np.mean(occupied) >= 2.0
    # a whole number of quarter steps, edges an eighth of a step clear of every ray
    assert (grid.deg_az / 0.25 * 4) == pytest.approx(round(grid.deg_az / 0.25 * 4), abs=1e-3)
    az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))
    u = ((az + 180.0 - grid.az0_deg) / grid.deg_az) % 1.0
    clear = 0.125 * 0.25 / grid.deg_az
    assert np.minimum(u, 1.0 - u).min() > clear - 1e-3


def test_random_dropouts_leave_the_raster_bins_as_they_are():
    """A scan that lost 20 % of its pulses at random is no thinned cloud: its bins stay
    1.75 steps across."""
    whole = _room(_raster(0.25, 0.25, 0.125, 0.125, el_lo=-30.0, el_hi=30.0, seed=3))
    keep = np.random.default_rng(5).random(len(whole)) >= 0.2
    lost = auto_grid(whole[keep], np.zeros(3), points_per_px=4.0)
    assert lost.deg_az == pytest.approx(0.4375, rel=1e-4)
    assert lost.deg_el == pytest.approx(0.4375, rel=1e-4)


def test_even_rings_wider_than_a_bin_get_a_row_each_despite_near_clutter():
    """A 32-ring head at 1 degree (0.18 degree steps along a ring) among clutter within
    a metre: the beams leave the head a few centimetres off the cloud's origin, so
    near returns take elevations between the rings. One ring a row, edges half-way
    between rings: no row is empty, none holds two rings. (Counted rows, the shared
    XT32 room with glass cut in got square 0.835 degree bins: 6 rows of 39 held no
    ring and read as rays that went through.)"""
    rng = np.random.default_rng(3)
    ring_el = -16.1 + np.arange(32) * 1.0
    az = np.arange(-180.0, 180.0, 0.18)
    A, E = np.meshgrid(np.radians(az), np.radians(ring_el))
    d = np.column_stack([(np.cos(E) * np.cos(A)).ravel(), (np.cos(E) * np.sin(A)).ravel(),
                         np.sin(E).ravel()])
    r = rng.uniform(4.0, 8.0, len(d))
    near = rng.random(len(d)) < 0.15
    r[near] = rng.uniform(0.3, 0.9, np.count_nonzero(near))
    # the beams leave the head 3 cm above the cloud's origin
    pts = d * r[:, None] + np.array([0.0, 0.0, 0.03])
    g = auto_grid(pts, np.zeros(3), points_per_px=4.0)
    assert g.deg_el == pytest.approx(1.0, rel=0.01)
    # the far rings (the walls) each fill one row, half a ring step from its edges
    far = ~near
    rel = pts[far]
    el = np.degrees(np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1])))
    pos = ((90.0 - g.el0_deg) - el) / g.deg_el
    frac = pos - np.floor(pos)
    assert np.all((frac > 0.2) & (frac < 0.8))
    rows = np.unique(np.floor(pos).astype(int))
    assert len(rows) == 32
