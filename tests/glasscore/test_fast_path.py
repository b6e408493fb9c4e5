"""The fast paths give the results of straightforward reference implementations.

The references here are the plain versions of each kernel: the projection as two
chunked passes over ``angles_deg``/``pixel_of`` and ``np.bincount`` (the implementation
the fast one replaced; its bins and sums must come out bit for bit), per-bin variance by
sorting and ``np.var`` (the oracle, to rounding), one boolean mask per region box,
``laspy.read``/``LasData.write`` for the I/O, ``points[finite].min(axis=0)`` for bounds.
End to end, ``detect`` with the references patched in finds the same windows (corners
within 1 cm, scores within 1e-6) for both presets.

DBSCAN on voxel centroids (``dbscan.voxel_m > 0``, the default) is a different clustering
from exact DBSCAN, not a faster route to the same one, so it is compared only with itself:
the end-to-end comparison keeps ``voxel_m`` fixed.
"""

from __future__ import annotations

from typing import Any

import laspy
import numpy as np
import pytest

import glasscore.physics.rays as rays
import glasscore.physics.walls as walls_stage
import glasscore.pipeline
import glasscore.projection as projection
from glasscore import detect, get_preset, with_overrides
from glasscore.checks import finite_bounds
from glasscore.frustum import region_indices
from glasscore.io import read_scan, write_las
from glasscore.physics.method import return_solid_angle
from glasscore.projection import Projection, angles_deg, grid_shape, pixel_of
from tests.glasscore.conftest import COARSE
from tests.glasscore.synthetic import scan_hole_room


def reference_project(points: np.ndarray, scanner: np.ndarray, /, *, deg_per_px: float,
                      progress: Any = None, intensity: Any = None,
                      two_pass: bool = True, deg_el: float | None = None,
                      az0_deg: float = 0.0, el0_deg: float = 0.0) -> Projection:
    """The projection before the fast path: two chunked passes, plain numpy.

    It always computes the variance in two passes and keeps no mean intensity (the
    openings method then sums the intensities itself, the plain way)."""
    if deg_el == deg_per_px:
        deg_el = None
    height, width = grid_shape(deg_per_px, deg_el)
    n, npx = points.shape[0], height * width
    pixel = np.empty(n, dtype=np.int32)
    count = np.zeros(npx, dtype=np.int64)
    sum_r = np.zeros(npx, dtype=np.float64)
    for start in range(0, n, projection.CHUNK):
        stop = min(start + projection.CHUNK, n)
        az, el, r = angles_deg(points[start:stop] - scanner)
        ok = np.isfinite(r) & (r > 0)
        row, col = pixel_of(np.where(ok, az, 0.0), np.where(ok, el, 0.0), deg_per_px, deg_el,
                            az0_deg, el0_deg)
        pix = np.where(ok, row * width + col, -1)
        pixel[start:stop] = pix
        count += np.bincount(pix[ok], minlength=npx)
        sum_r += np.bincount(pix[ok], weights=r[ok], minlength=npx)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, sum_r / np.maximum(count, 1), 0.0)
    sum_sq = np.zeros(npx, dtype=np.float64)
    for start in range(0, n, projection.CHUNK):
        stop = min(start + projection.CHUNK, n)
        pix = pixel[start:stop]
        ok = pix >= 0
        rel = points[start:stop][ok] - scanner
        d = np.sqrt(np.einsum("ij,ij->i", rel, rel)) - mean[pix[ok]]
        sum_sq += np.bincount(pix[ok], weights=d * d, minlength=npx)
    variance = np.where(count >= 2, sum_sq / np.maximum(count, 1), 0.0)
    return Projection(deg_per_px=deg_per_px, height=height, width=width, pixel=pixel,
                      count=count.reshape(height, width).astype(np.int32),
                      mean=mean.reshape(height, width),
                      variance=variance.reshape(height, width), deg_el=deg_el,
                      az0_deg=az0_deg, el0_deg=el0_deg)


def reference_regions(pixel: np.ndarray, boxes: list[tuple[int, int, int, int]], /, *,
                      height: int, width: int) -> list[np.ndarray]:
    """One full mask over all points per box."""
    rows, cols = np.divmod(pixel.astype(np.int64), width)
    valid = pixel >= 0
    return [np.flatnonzero(valid & (rows >= r0) & (rows <= r1) & (cols >= c0) & (cols <= c1))
            for c0, r0, c1, r1 in boxes]


@pytest.fixture(scope="module")
def room() -> tuple[np.ndarray, np.ndarray]:
    pts, s = scan_hole_room(step_deg=0.2, az_range=(-180.0, 180.0), el_range=(-60.0, 90.0),
                            origin=(85000.0, 445000.0, 10.0), seed=0)
    pts = pts.copy()
    pts[::997] = np.nan         # non-finite rows
    pts[5, 1] = np.inf
    pts[11] = s                 # a point at the scanner (range 0)
    return pts, s


@pytest.fixture(scope="module")
def office() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from glasscore.evaluation.simulate import build_scene, simulate_scan

    scene = build_scene("office", seed=1)
    scan = simulate_scan(scene, step_deg=0.4)
    return scan.points, np.asarray(scene.scanner_world, dtype=np.float64), scan.intensity


@pytest.mark.parametrize("chunk", [4_000_000, 7_919], ids=["one-chunk", "many-chunks"])
@pytest.mark.parametrize("deg", [0.4, 0.13], ids=["0.4deg", "0.13deg"])
def test_projection_matches_reference_bit_for_bit(room, monkeypatch, chunk, deg):
    pts, s = room
    monkeypatch.setattr(projection, "CHUNK", chunk)
    fast = projection.project(pts, s, deg_per_px=deg)
    ref = reference_project(pts, s, deg_per_px=deg)
    for name in ("pixel", "count", "mean", "variance"):
        assert np.array_equal(getattr(fast, name), getattr(ref, name)), name
    assert fast.pixel[11] == -1 and fast.pixel[0] == -1


def test_projection_variance_matches_np_var_per_bin(room):
    pts, s = room
    proj = projection.project(pts, s, deg_per_px=0.4)
    ok = proj.pixel >= 0
    pix = proj.pixel[ok]
    r = np.linalg.norm(pts[ok] - s, axis=1)
    order = np.argsort(pix, kind="stable")
    bins, starts = np.unique(pix[order], return_index=True)
    groups = np.split(r[order], starts[1:])
    var = np.array([np.var(g) if len(g) >= 2 else 0.0 for g in groups])
    mean = np.array([np.mean(g) for g in groups])
    np.testing.assert_allclose(proj.variance.reshape(-1)[bins], var, rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose(proj.mean.reshape(-1)[bins], mean, rtol=1e-12)
    assert int(proj.count.sum()) == int(ok.sum())


@pytest.mark.parametrize("chunk", [4_000_000, 7_919], ids=["one-chunk", "many-chunks"])
def test_one_pass_projection_matches_reference(room, monkeypatch, chunk):
    """The openings method's one-pass projection: same bins and counts, means to
    rounding, variances to 1e-10 m² (E[r²] - E[r]²), intensity means as np.mean."""
    pts, s = room
    monkeypatch.setattr(projection, "CHUNK", chunk)
    inten = np.random.default_rng(3).random(len(pts)).astype(np.float32)
    fast = projection.project(pts, s, deg_per_px=0.4, intensity=inten, two_pass=False)
    ref = reference_project(pts, s, deg_per_px=0.4)
    assert np.array_equal(fast.pixel, ref.pixel)
    assert np.array_equal(fast.count, ref.count) and fast.count.dtype == np.int32
    np.testing.assert_allclose(fast.mean, ref.mean, rtol=1e-12, atol=0)
    np.testing.assert_allclose(fast.variance, ref.variance, rtol=0, atol=1e-10)
    assert np.all(fast.variance >= 0) and np.all(fast.variance[ref.count < 2] == 0)
    ok = ref.pixel >= 0
    want = np.bincount(ref.pixel[ok], weights=inten[ok].astype(np.float64),
                       minlength=ref.count.size) / np.maximum(ref.count.reshape(-1), 1)
    assert fast.intensity_mean is not None
    np.testing.assert_allclose(fast.intensity_mean.reshape(-1), want, rtol=1e-12, atol=1e-15)


def _reference_pixel_walls(proj: Projection, walls: list[Any]) -> np.ndarray:
    """First wall along each pixel's centre ray, one 3-D ray per pixel (the plain way)."""
    rows, cols = np.divmod(np.arange(proj.height * proj.width), proj.width)
    dirs = proj.direction_of(cols + 0.5, rows + 0.5)
    best_t = np.full(len(dirs), np.inf)
    best_k = np.full(len(dirs), -1)
    for k, w in enumerate(walls):
        denom = dirs @ w.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = w.c / denom
            hit = dirs * t[:, None]
        ok = (denom < -1e-9) & (t > 0)
        u = hit @ w.u_axis
        ok &= (u >= w.u_range[0]) & (u <= w.u_range[1])
        ok &= (hit[:, 2] >= w.z_range[0]) & (hit[:, 2] <= w.z_range[1])
        better = ok & (t < best_t)
        best_t[better], best_k[better] = t[better], k
    return best_k


def test_pixel_walls_match_per_pixel_rays(office):
    """Tracing walls over separable rows and columns finds each pixel's first wall as
    per-pixel 3-D rays do (a pixel ray may graze a wall's edge within rounding)."""
    pts, s, inten = office
    params = get_preset("physics")
    proj = glasscore.pipeline.project_for(pts, s, params, intensity=inten)
    rows = proj.pixel >= 0
    normals = walls_stage.sample_normals(pts, s, proj, proj.pixel[rows])
    walls = walls_stage.find_walls(pts[rows] - s, normals, params=params.openings,
                                   solid_angle=return_solid_angle(proj, proj.pixel[rows]),
                                   n_total=int(rows.sum()))
    assert len(walls) >= 4
    fast = rays.pixel_walls(proj, walls)
    ref = _reference_pixel_walls(proj, walls)
    assert fast.dtype == np.int16 and (fast >= 0).mean() > 0.2
    assert np.count_nonzero(fast != ref) <= 5


def test_first_surface_matches_masked_means(office):
    """First-surface range and intensity (projection sums less the behind-points') equal
    the plain mean over each pixel's points that are not behind a wall."""
    pts, s, inten = office
    params = get_preset("physics")
    proj = glasscore.pipeline.project_for(pts, s, params, intensity=inten)
    rng = np.random.default_rng(5)
    cls = rng.integers(0, 3, len(pts)).astype(np.int8)
    cls[proj.pixel < 0] = -1
    npx = proj.height * proj.width
    n_behind = np.bincount(proj.pixel[cls == rays.BEHIND],
                           minlength=npx).astype(np.int32)
    cl = rays.Classes(
        pix_wall=np.zeros(npx, np.int16), point_cls=cls, n_all=proj.count.reshape(-1),
        through=np.zeros(npx, bool), front=np.zeros(npx, bool), on_px=np.zeros(npx, bool),
        n_behind=n_behind)
    keep = (proj.pixel >= 0) & (cls != rays.BEHIND)
    r = np.linalg.norm(pts - s, axis=1)
    n = np.bincount(proj.pixel[keep], minlength=npx)
    with np.errstate(invalid="ignore", divide="ignore"):
        want_r = np.bincount(proj.pixel[keep], weights=r[keep], minlength=npx) / n
        want_i = np.bincount(proj.pixel[keep], weights=inten[keep], minlength=npx) / n
    for p in (proj, reference_project(pts, s, deg_per_px=proj.deg_per_px, deg_el=proj.deg_el,
                                      az0_deg=proj.az0_deg, el0_deg=proj.el0_deg)):
        got_r, got_i = rays.first_surface(pts, s, p, cl, intensity=inten)
        assert got_i is not None
        assert np.array_equal(np.isnan(got_r), n == 0)
        np.testing.assert_allclose(got_r, want_r, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(got_i, want_i, rtol=1e-5, atol=1e-5)


def test_regions_match_masks(room):
    pts, s = room
    proj = projection.project(pts, s, deg_per_px=0.4)
    boxes = [(0, 0, 10, 10), (100, 120, 180, 200), (150, 150, 160, 400), (899, 0, 899, 449)]
    fast = region_indices(proj.pixel, boxes, height=proj.height, width=proj.width)
    ref = reference_regions(proj.pixel, boxes, height=proj.height, width=proj.width)
    for f, r in zip(fast, ref, strict=True):
        assert np.array_equal(f, r)


@pytest.mark.parametrize("use_numba", ["1", "0"], ids=["compiled", "numpy"])
def test_finite_bounds_match_masked_min_max(room, monkeypatch, use_numba):
    monkeypatch.setenv("GLASSCORE_NUMBA", use_numba)
    pts, _ = room
    lo, hi = finite_bounds(pts)
    finite = np.isfinite(pts).all(axis=1)
    assert np.array_equal(lo, pts[finite].min(axis=0))
    assert np.array_equal(hi, pts[finite].max(axis=0))
    assert finite_bounds(np.full((4, 3), np.nan)) is None
    one = np.full((5, 3), np.inf)
    one[3] = (1.0, -2.0, 3.0)
    lo, hi = finite_bounds(one)
    assert lo.tolist() == hi.tolist() == [1.0, -2.0, 3.0]


def _windows_equal(a: Any, b: Any) -> None:
    assert len(a.windows) == len(b.windows) >= 1
    for wa, wb in zip(a.windows, b.windows, strict=True):
        assert np.abs(wa.corners - wb.corners).max() < 0.01
        assert wa.score == pytest.approx(wb.score, abs=1e-6)
        assert wa.kind == wb.kind and wa.n_points == wb.n_points
    assert np.array_equal(a.window_id, b.window_id)
    assert np.array_equal(a.candidate_id, b.candidate_id)


def _with_references(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(glasscore.pipeline, "project", reference_project)
    monkeypatch.setattr(glasscore.pipeline, "region_indices", reference_regions)


def test_detect_thesis_matches_reference_pipeline(room, monkeypatch):
    pts, s = room
    params = with_overrides(get_preset("thesis"), COARSE)
    fast = detect(pts, scanner=s, params=params)
    _with_references(monkeypatch)
    ref = detect(pts, scanner=s, params=params)
    _windows_equal(fast, ref)


def test_detect_physics_matches_reference_pipeline(office, monkeypatch):
    pts, s, inten = office
    params = get_preset("physics")
    fast = detect(pts, scanner=s, params=params, intensity=inten)
    _with_references(monkeypatch)
    ref = detect(pts, scanner=s, params=params, intensity=inten)
    _windows_equal(fast, ref)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_chunked_read_matches_laspy_read(tmp_path, room, monkeypatch, suffix):
    import glasscore.io.las as gio

    pts, _ = room
    finite = pts[np.isfinite(pts).all(axis=1)]
    rng = np.random.default_rng(0)
    path = tmp_path / f"a{suffix}"
    write_las(path, finite, intensity=rng.random(len(finite)))
    monkeypatch.setattr(gio, "LAS_CHUNK", 10_007)
    scan = read_scan(path)
    las = laspy.read(path)
    ref = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])
    assert np.array_equal(scan.points, ref)
    assert scan.intensity is not None
    assert np.array_equal(scan.intensity,
                          np.asarray(las.intensity).astype(np.float32) / np.float32(65535.0))


def test_chunked_write_matches_one_piece_laspy_write(tmp_path, room, monkeypatch):
    import glasscore.io.las as gio

    pts, _ = room
    finite = pts[np.isfinite(pts).all(axis=1)]
    n = len(finite)
    rng = np.random.default_rng(1)
    inten = rng.random(n)
    extra = {"glass_window_id": rng.integers(0, 4, n).astype(np.int32),
             "glass_score": rng.random(n).astype(np.float32),
             "glass_candidate_id": rng.integers(0, 4, n).astype(np.int32)}
    monkeypatch.setattr(gio, "LAS_CHUNK", 9_973)
    fast = tmp_path / "fast.las"
    write_las(fast, finite, intensity=inten, extra=extra)
    # Reference: one LasData holding every point, written by laspy in one piece.
    header = gio._las_header(finite, extra)
    las = laspy.LasData(header)
    las.x, las.y, las.z = finite[:, 0], finite[:, 1], finite[:, 2]
    las.intensity = np.clip(inten * 65535.0, 0, 65535).astype(np.uint16)
    for name, values in extra.items():
        las[name] = values
    ref = tmp_path / "ref.las"
    las.write(ref)
    a, b = laspy.read(fast), laspy.read(ref)
    assert a.points.array.tobytes() == b.points.array.tobytes()
    for attr in ("point_count", "scales", "offsets", "mins", "maxs"):
        assert np.array_equal(getattr(a.header, attr), getattr(b.header, attr)), attr
    assert list(a.point_format.extra_dimension_names) == list(extra)
    # (Only the extra-bytes VLR's optional min/max statistics may differ: laspy grows
    # them per written chunk.)


def _reference_hypothesis_weights(xy, nxy, area, ev, normals2, cs, tol):
    """The weighing before points facing no hypothesis were left out first."""
    xy, nxy, area = xy[ev], nxy[ev], area[ev]
    weight = np.zeros(len(cs))
    for start in range(0, len(xy), 4096):
        sl = slice(start, start + 4096)
        on = (np.abs(xy[sl] @ normals2.T - cs) < tol) & (np.abs(nxy[sl] @ normals2.T) > 0.85)
        weight += area[sl] @ on
    return weight


def test_hypothesis_weights_match_reference_and_find_the_same_walls(office, monkeypatch):
    """Leaving out the points that face no hypothesis changes no weight beyond rounding,
    and the wall search finds the same walls as with every point weighed."""
    pts, s, inten = office
    rng = np.random.default_rng(2)
    xy = rng.uniform(-5, 5, (20_000, 2))
    nxy = rng.normal(size=(20_000, 2))
    nxy /= np.linalg.norm(nxy, axis=1)[:, None]
    nxy[::3] *= rng.uniform(0, 0.9, (len(nxy[::3]), 1))  # short or zero normals
    nxy[::7] = 0.0
    area = rng.uniform(0.001, 0.01, 20_000)
    ang = rng.uniform(0, np.pi, 300)
    normals2 = np.c_[np.cos(ang), np.sin(ang)]
    cs = rng.uniform(-5, 5, 300)
    ev = rng.permutation(20_000)[:15_000]
    fast = walls_stage._hypothesis_weights(xy, nxy, area, ev, normals2, cs, 0.05)
    ref = _reference_hypothesis_weights(xy, nxy, area, ev, normals2, cs, 0.05)
    assert np.allclose(fast, ref, rtol=1e-12, atol=1e-15) and ref.max() > 0

    params = get_preset("physics")
    proj = glasscore.pipeline.project_for(pts, s, params, intensity=inten)
    rows = proj.pixel >= 0
    normals = walls_stage.sample_normals(pts, s, proj, proj.pixel[rows])

    def search():
        return walls_stage.find_walls(pts[rows] - s, normals, params=params.openings,
                                      solid_angle=return_solid_angle(proj, proj.pixel[rows]),
                                      n_total=int(rows.sum()))

    got = search()
    monkeypatch.setattr(walls_stage, "_hypothesis_weights", _reference_hypothesis_weights)
    want = search()
    assert len(got) == len(want) >= 4
    for a, b in zip(got, want, strict=True):
        assert np.allclose(a.normal, b.normal) and a.c == pytest.approx(b.c)
        assert a.u_range == pytest.approx(b.u_range) and a.z_range == pytest.approx(b.z_range)
