"""The compiled kernels (numba) against their numpy versions (``glasscore.kernels``)."""

from __future__ import annotations

import numpy as np
import pytest

import glasscore
from glasscore import kernels

needs_numba = pytest.mark.skipif(not kernels.compiled(), reason="numba not installed")


@pytest.fixture(scope="module")
def office():
    from pathlib import Path

    scan = glasscore.read_scan(Path(__file__).parents[2] / "sample_data" / "office" / "office.laz")
    return scan, glasscore.resolve_scanner(scan)


def _lines(rng, n_points, n_lines):
    xy = rng.uniform(-5, 5, (n_points, 2))
    nxy = rng.normal(size=(n_points, 2))
    nxy /= np.linalg.norm(nxy, axis=1)[:, None]
    area = rng.uniform(0.001, 0.01, n_points)
    ang = rng.uniform(0, np.pi, n_lines)
    normals2 = np.c_[np.cos(ang), np.sin(ang)]
    # lines through some of the points, so that many points lie on them
    cs = np.einsum("ij,ij->i", normals2, xy[rng.integers(0, n_points, n_lines)])
    nxy[::3] *= rng.uniform(0, 0.9, (len(nxy[::3]), 1))  # short or zero normals
    nxy[::7] = 0.0
    ev = rng.permutation(n_points)[: n_points * 3 // 4]
    return xy, nxy, area, ev, normals2, cs


@needs_numba
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hypothesis_weights_compiled_equal_numpy(seed):
    rng = np.random.default_rng(seed)
    args = _lines(rng, 9_000 + seed * 1_000, 200 + seed)
    a = kernels.hypothesis_weights(*args, 0.05, 0.85, use_numba=True)
    b = kernels.hypothesis_weights(*args, 0.05, 0.85, use_numba=False)
    assert b.max() > 0 and np.count_nonzero(b) > 0.5 * len(b)
    assert np.allclose(a, b, rtol=1e-12, atol=0.0)
    assert np.array_equal(a > 0, b > 0)


def test_switched_off_runs_numpy(monkeypatch):
    monkeypatch.setenv(kernels.ENV_SWITCH, "0")
    assert not kernels.compiled()
    with pytest.raises(RuntimeError):
        kernels.hypothesis_weights(*_lines(np.random.default_rng(0), 10, 3), 0.05, 0.85,
                                   use_numba=True)


@needs_numba
def test_detection_is_the_same_without_numba(office, monkeypatch):
    """The office sample's windows and labels, compiled and with ``GLASSCORE_NUMBA=0``."""
    scan, s = office
    params = glasscore.get_preset("physics")

    def run():
        return glasscore.detect(scan.points, scanner=s, params=params, intensity=scan.intensity,
                                return_number=scan.return_number)

    fast = run()
    monkeypatch.setenv(kernels.ENV_SWITCH, "0")
    slow = run()
    assert len(fast.windows) == len(slow.windows) >= 3
    for a, b in zip(fast.windows, slow.windows, strict=True):
        assert np.allclose(a.center, b.center, atol=1e-9) and a.kind == b.kind
    assert np.array_equal(fast.window_id, slow.window_id)


@needs_numba
def test_pixel_sums_and_ring_normals_compiled_equal_numpy():
    """On a simulated office room: the per-bin sums, and the normals made from them."""
    from glasscore.evaluation.simulate import build_scene, simulate_scan
    from glasscore.projection import project

    scene = build_scene("office", seed=1)
    pts = simulate_scan(scene, step_deg=0.4).points.copy()
    s = np.asarray(scene.scanner_world, dtype=np.float64)
    pts[::101] = np.nan  # rows without a bin
    proj = project(pts, s, deg_per_px=0.8, two_pass=False)
    h, w = proj.height, proj.width
    rng = np.random.default_rng(0)
    pixels = np.unique(proj.pixel[proj.pixel >= 0])
    pixels = np.concatenate([pixels[rng.permutation(len(pixels))[:5000]],
                             [0, w - 1, (h - 1) * w]])  # first and last rows, wrap
    lut = np.full(h * w + 1, -1, dtype=np.int64)
    lut[: h * w] = np.arange(h * w)
    a = kernels.pixel_sums(pts, proj.pixel, lut, s, h * w, use_numba=True)
    b = kernels.pixel_sums(pts, proj.pixel, lut, s, h * w, use_numba=False)
    assert np.array_equal(a[3], b[3]) and a[3].sum() == np.count_nonzero(proj.pixel >= 0)
    assert np.allclose(a, b, rtol=1e-12, atol=1e-9)
    # the sums of some of the points only (a lidar's first returns)
    keep = np.random.default_rng(1).random(len(pts)) < 0.7
    la = kernels.pixel_sums(pts, proj.pixel, lut, s, h * w, keep=keep, use_numba=True)
    lb = kernels.pixel_sums(pts, proj.pixel, lut, s, h * w, keep=keep, use_numba=False)
    assert np.array_equal(la[3], lb[3]) and np.allclose(la, lb, rtol=1e-12, atol=1e-9)
    assert la[3].sum() == np.count_nonzero(keep & (proj.pixel >= 0))
    na = kernels.ring_normals(a, lut, pixels, h, w, use_numba=True)
    nb = kernels.ring_normals(a, lut, pixels, h, w, use_numba=False)
    has = np.any(nb != 0, axis=1)
    assert 0.3 < has.mean() < 1.0  # surfaces and edges both occur
    assert np.array_equal(np.any(na != 0, axis=1), has)
    assert np.allclose(na, nb, atol=1e-6)
    assert np.allclose(np.linalg.norm(na[has], axis=1), 1.0, atol=1e-6)



@needs_numba
def test_direction_pass_compiled_equal_numpy():
    from glasscore.evaluation.simulate import build_scene, simulate_scan

    scene = build_scene("office", seed=1)
    pts = simulate_scan(scene, step_deg=0.4).points.copy()
    s = np.asarray(scene.scanner_world, dtype=np.float64)
    pts[::97] = np.nan
    pts[5] = s  # range 0
    for stride in (1, 3):
        a = kernels.direction_pass(pts, s, stride, 0.02, use_numba=True)
        b = kernels.direction_pass(pts, s, stride, 0.02, use_numba=False)
        # The simulated grid puts points exactly on whole degrees, where the last bit of
        # atan2 (numpy's SIMD version against libm's) picks the cell: a few cells differ.
        assert a[0] == pytest.approx(b[0], rel=1e-3) and b[0] > 1000
        assert np.count_nonzero(a[1] != b[1]) <= 0.005 * b[1].sum() and b[1].sum() > 100
        assert a[2].shape == b[2].shape and np.allclose(a[2], b[2], atol=1e-9)


@needs_numba
def test_one_pass_projection_compiled_equal_numpy(monkeypatch):
    """The scattered sums add in point order either way: the same bits."""
    from glasscore.evaluation.simulate import build_scene, simulate_scan
    from glasscore.projection import project

    scene = build_scene("office", seed=1)
    scan = simulate_scan(scene, step_deg=0.4)
    pts = scan.points.copy()
    pts[::89] = np.nan
    s = np.asarray(scene.scanner_world, dtype=np.float64)
    a = project(pts, s, deg_per_px=0.8, two_pass=False, intensity=scan.intensity)
    monkeypatch.setenv(kernels.ENV_SWITCH, "0")
    b = project(pts, s, deg_per_px=0.8, two_pass=False, intensity=scan.intensity)
    assert a.count.sum() == np.count_nonzero(np.isfinite(pts).all(axis=1))
    for name in ("pixel", "count", "mean", "variance", "intensity_mean"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@needs_numba
def test_wall_classes_compiled_equal_numpy(office, monkeypatch):
    """The ray classes of the office sample, first for every wall and then redone for
    the survivors of a dropped one, compiled and in numpy."""
    from glasscore.physics import rays
    from glasscore.physics.method import covered_pixels, return_solid_angle
    from glasscore.physics.walls import find_walls, sample_normals
    from glasscore.pipeline import project_for

    scan, s = office
    params = glasscore.get_preset("physics")
    proj = project_for(scan.points, s, params, intensity=scan.intensity)
    rows = np.flatnonzero(proj.pixel >= 0)[::3]
    walls = find_walls(scan.points[rows] - s,
                       sample_normals(scan.points, s, proj, proj.pixel[rows]),
                       params=params.openings,
                       solid_angle=return_solid_angle(proj, proj.pixel[rows]),
                       n_total=int(proj.count.sum()))
    assert len(walls) >= 3
    covered = covered_pixels(proj)
    typical = rays.typical_intensity(scan.intensity)
    # a second echo on every third point: bins near normal incidence count their rays
    echo = np.where(np.arange(len(scan.points)) % 3 == 0, 2, 1).astype(np.uint8)
    first_returns = rays.first_return_count(proj.pixel, echo, proj.height * proj.width)

    def run():
        first = rays.classify(scan.points, s, proj, walls, covered, params=params.openings,
                              intensity=scan.intensity, dim_below=0.45 * typical,
                              first_returns=first_returns)
        kept = list(range(1, len(walls)))
        again = rays.classify(scan.points, s, proj, walls[1:], covered,
                              params=params.openings, previous=first, kept=kept,
                              intensity=scan.intensity, dim_below=0.45 * typical)
        return first, again

    fast = run()
    monkeypatch.setenv(kernels.ENV_SWITCH, "0")
    slow = run()
    for a, b in zip(fast, slow, strict=True):
        assert np.array_equal(a.point_cls, b.point_cls)
        assert np.array_equal(a.dim_on, b.dim_on) and a.dim_on.any()
        assert np.array_equal(a.through, b.through) and a.through.any()
        assert np.array_equal(a.n_behind, b.n_behind) and a.n_behind.dtype == b.n_behind.dtype
        assert np.array_equal(a.front, b.front) and np.array_equal(a.on_px, b.on_px)
        assert np.array_equal(a.near_normal, b.near_normal) and a.near_normal.any()
        assert {0, 1, 2} <= set(np.unique(a.point_cls).tolist())


@pytest.mark.parametrize("use_numba", ["1", "0"])
def test_las_read_gives_laspy_coordinates_bit_for_bit(tmp_path, monkeypatch, use_numba):
    """The compiled scaling (and its numpy fallback) of the LAS reader against laspy's
    own scaled x, y, z, on a file with national-grid offsets."""
    import laspy

    from glasscore.io import read_scan

    monkeypatch.setenv(kernels.ENV_SWITCH, use_numba)
    rng = np.random.default_rng(3)
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([0.001, 0.00025, 0.01])
    header.offsets = np.array([85000.0, 445000.0, -3.0])
    las = laspy.LasData(header)
    n = 50_000
    las.x = 85000.0 + rng.uniform(-50, 50, n)
    las.y = 445000.0 + rng.uniform(-50, 50, n)
    las.z = rng.uniform(-5, 20, n)
    las.intensity = rng.integers(1, 60000, n).astype(np.uint16)
    path = tmp_path / "grid.las"
    las.write(path)
    ref = laspy.read(path)
    got = read_scan(path).points
    assert np.array_equal(got, np.column_stack([ref.x, ref.y, ref.z]))


def test_normals_on_a_fine_grid_are_taken_across_half_a_degree():
    """A wall 3 m away scanned at 0.02 degrees with 2 mm range noise, binned at 0.027
    degrees (a 200 M-point scan's grid): from the next bins, 1.4 mm apart, the normals
    are noise; from neighbours half a degree apart they are the wall's."""
    from glasscore.physics.walls import normal_spacing, sample_normals
    from glasscore.projection import project

    rng = np.random.default_rng(5)
    az, el = np.meshgrid(np.radians(np.arange(-8, 8, 0.02)), np.radians(np.arange(-8, 8, 0.02)))
    d = np.column_stack([np.cos(el.ravel()) * np.cos(az.ravel()),
                         np.cos(el.ravel()) * np.sin(az.ravel()), np.sin(el.ravel())])
    r = 3.0 / d[:, 0] + rng.normal(0.0, 0.002, len(d))
    pts = d * r[:, None]
    s = np.zeros(3)
    proj = project(pts, s, deg_per_px=0.027, two_pass=False)
    assert normal_spacing(proj) == (10, 10)
    centre = np.flatnonzero(np.abs(np.degrees(az.ravel())) < 5)[::50]
    normals = sample_normals(pts, s, proj, proj.pixel[centre])
    ok = np.any(normals != 0, axis=1)
    assert ok.mean() > 0.9
    # (from the next bins: a median tilt of 43 degrees; from half a degree: 5)
    assert np.median(np.abs(normals[ok, 0])) > np.cos(np.radians(10))


def test_normals_of_a_pane_with_returns_behind_it():
    """A multi-return lidar's bins at glass hold the pane's return and, behind it, a
    reflection or the room seen through: the ray's later returns. Each bin's normal is
    its first returns': the pane's, however many returns lie behind."""
    from glasscore.physics.walls import sample_normals, sample_surfaces
    from glasscore.projection import project

    rng = np.random.default_rng(3)
    az, el = np.meshgrid(np.radians(np.arange(-30, 30, 1.2)), np.radians(np.arange(-20, 20, 1.7)))
    d = np.column_stack([np.cos(el.ravel()) * np.cos(az.ravel()),
                         np.cos(el.ravel()) * np.sin(az.ravel()), np.sin(el.ravel())])
    pane = d * (4.0 / d[:, 0] + rng.normal(0.0, 0.02, len(d)))[:, None]
    # behind half the panes' rays: a second return 1-8 m farther along the same ray
    half = rng.random(len(d)) < 0.5
    behind = d[half] * (4.0 / d[half, 0] + rng.uniform(1.0, 8.0, half.sum()))[:, None]
    pts = np.concatenate([pane, behind])
    first = np.arange(len(pts)) < len(pane)
    s = np.zeros(3)
    proj = project(pts, s, deg_per_px=1.2, deg_el=1.7, az0_deg=0.6, el0_deg=0.85,
                   two_pass=False)
    centre = np.flatnonzero((np.abs(np.degrees(az.ravel())) < 25)
                            & (np.abs(np.degrees(el.ravel())) < 15))
    normals = sample_normals(pts, s, proj, proj.pixel[centre], first=first)
    assert np.mean(np.abs(normals[:, 0]) > 0.85) > 0.9
    # without the return numbers the centroids mix the pane and what lies behind it
    mixed = sample_normals(pts, s, proj, proj.pixel[centre])
    assert np.mean(np.abs(mixed[:, 0]) > 0.85) < 0.7
    surf = sample_surfaces(pts, s, proj, proj.pixel[centre], first=first)
    assert np.all(surf.first_count == 1)


@needs_numba
def test_kernels_compile_without_a_writable_cache(monkeypatch):
    """Where numba finds nowhere to write its cache (a read-only install and home), it
    refuses ``cache=True`` with a RuntimeError: the kernels then compile uncached."""
    import numba

    class NoCache:
        @staticmethod
        def njit(*, cache, **kw):
            if cache:
                raise RuntimeError("cannot cache function: no locator available")
            return numba.njit(cache=False, **kw)

    monkeypatch.setattr(kernels, "_import_numba", lambda: NoCache)
    monkeypatch.setattr(kernels, "_compiled", {})
    rng = np.random.default_rng(0)
    args = _lines(rng, 2_000, 50)
    a = kernels.hypothesis_weights(*args, 0.05, 0.85, use_numba=True)
    b = kernels.hypothesis_weights(*args, 0.05, 0.85, use_numba=False)
    assert np.allclose(a, b, rtol=1e-12) and b.max() > 0

