"""Tests of the optical physics model, the ring scan pattern, the legacy switch and the
glass_corridor layout (the table itself: test_realistic_glass.py)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace

import laspy
import numpy as np
import pytest

from glasscore.errors import ParameterError
from glasscore.evaluation.simulate import (
    PHYSICS_PRESETS,
    Pane,
    PhysicsParams,
    RayGrid,
    Rect,
    ReturnKind,
    RingGrid,
    Scene,
    build_scene,
    load_point_truth,
    pane_regions,
    physics_preset,
    scan_pattern,
    simulate_scan,
    stream_scan_to_las,
    write_scene_folder,
)
from glasscore.evaluation.simulate.calibration import glass_rectangle
from glasscore.evaluation.simulate.cli import main as simulate_main
from glasscore.evaluation.simulate.physics import fresnel_pane, pane_glint_probability
from glasscore.evaluation.simulate.raycast import PANDAR_QT64_ELEVATIONS_DEG
from glasscore.evaluation.simulate.scan import intensity_u16, las_offsets, quantize

OPTICAL = PhysicsParams.calibrated_glass_wall()
QUIET = dict(echo_fluctuation=0.0, pane_return_fluctuation=0.0, range_noise_base_m=0.0,
             range_noise_per_m=0.0, beam_divergence_mrad=0.0)


# -- legacy stays what it was ---------------------------------------------------------

@pytest.mark.parametrize(("layout", "n", "digest"), [
    ("office", 53925, "f9e7ee5b73e4b014"),
    ("mirror_room", 53761, "d07b2b033b535042"),
])
def test_legacy_physics_is_bit_for_bit_the_original(layout: str, n: int, digest: str) -> None:
    """Fingerprints of scans made before the optical model existed: if this fails, the
    committed suite (evaluation/suites/default.json) no longer regenerates its scans."""
    scene = build_scene(layout, seed=1)
    for physics in (None, "legacy", PhysicsParams.legacy()):
        s = simulate_scan(scene, step_deg=1.0, physics=physics)
        ints, _ = quantize(s.points, las_offsets(scene))
        h = hashlib.sha256(ints.tobytes() + intensity_u16(s.intensity).tobytes()
                           + s.kind.tobytes()).hexdigest()
        assert (len(s), h[:16]) == (n, digest)
        assert np.all(s.return_number == 1) and np.all(s.number_of_returns == 1)


def test_legacy_las_keeps_return_fields_zero_optical_writes_them(tmp_path) -> None:
    scene = build_scene("glass_corridor")
    stream_scan_to_las(scene, tmp_path / "legacy.las", step_deg=2.0)
    las = laspy.read(tmp_path / "legacy.las")
    assert las.header.point_format.id == 0
    assert not np.any(las.return_number) and not np.any(las.number_of_returns)
    n = stream_scan_to_las(scene, tmp_path / "ring.laz", pattern="ring64",
                           physics="real-glass-64")
    mem = simulate_scan(scene, pattern="ring64", physics="real-glass-64")
    las = laspy.read(tmp_path / "ring.laz")
    assert n == len(mem) == len(las.points)
    np.testing.assert_array_equal(np.asarray(las.return_number), mem.return_number)
    np.testing.assert_array_equal(np.asarray(las.number_of_returns), mem.number_of_returns)
    assert np.asarray(las.number_of_returns).max() == 2
    assert np.all(np.asarray(las.return_number) <= np.asarray(las.number_of_returns))


def test_presets_and_overrides() -> None:
    assert set(PHYSICS_PRESETS) == {"legacy", "real-glass-64", "real-glass-tls", "real-glass-os1"}
    assert physics_preset("legacy") == PhysicsParams() == PhysicsParams.legacy()
    assert physics_preset("real-glass-64") == PhysicsParams.calibrated_glass_wall()
    assert physics_preset("real-glass-tls") == PhysicsParams.calibrated_glass_wall_tls()
    with pytest.raises(ParameterError, match="unknown physics"):
        physics_preset("sunny")
    p = OPTICAL.with_overrides({"returns": "strongest", "pane_return": "false",
                                "max_returns": "3", "duplicate_fraction": "0.5"})
    assert (p.returns, p.pane_return, p.max_returns, p.duplicate_fraction) == (
        "strongest", False, 3, 0.5)
    with pytest.raises(ParameterError, match="returns must be"):
        OPTICAL.with_overrides({"returns": "third"})
    with pytest.raises(ParameterError, match="model must be"):
        PhysicsParams(model="magic")
    with pytest.raises(ParameterError, match="pane_return"):
        OPTICAL.with_overrides({"pane_return": "maybe"})


# -- optics -----------------------------------------------------------------------------

def test_fresnel_pane_matches_the_textbook_values() -> None:
    cos = np.cos(np.radians([0.0, 30.0, 60.0, 80.0, 89.9]))
    R, T = fresnel_pane(cos, 1.5, 1.0)
    # 4 % per surface, 2R/(1+R) for two surfaces, lossless: R + T = 1
    assert R[0] == pytest.approx(2 * 0.04 / 1.04, abs=1e-4)
    np.testing.assert_allclose(R + T, 1.0, atol=1e-12)
    assert np.all(np.diff(R) > 0) and R[-1] > 0.95  # steep rise towards grazing
    Ra, Ta = fresnel_pane(cos, 1.5, 0.5)
    assert np.all(Ta < T) and np.all(Ra < R) and np.all(Ra + Ta < 1)
    Rf, _ = fresnel_pane(cos, 1.5, 1.0, angular=False)
    np.testing.assert_allclose(Rf, R[0])


def test_pane_glint_falls_with_incidence() -> None:
    deg = np.array([0.0, 10.0, 16.5, 30.0, 60.0])
    p = pane_glint_probability(OPTICAL, np.cos(np.radians(deg)))
    assert p[0] == pytest.approx(1.0) and p[2] == pytest.approx(0.5)
    assert np.all(np.diff(p) < 0) and p[-1] < 0.03


def _pane_scene() -> Scene:
    """A pane 3 m in front of the scanner (x = 3), a wall 2 m behind the scanner."""
    wall = Rect((-2.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), 40.0, 40.0, "plaster",
                "wall")
    far = Rect((12.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 40.0, 40.0, "plaster",
               "far wall")
    pane = Pane("window", (3.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 6.0, 6.0)
    return Scene(name="pane", scanner=(0.0, 0.0, 0.0), surfaces=(wall, far), panes=(pane,))


def test_reflection_is_the_imaged_surface_times_the_reflectance() -> None:
    scene = _pane_scene()
    phys = replace(OPTICAL, **QUIET, pane_return=False, returns="all", max_returns=4,
                   intensity_gain=1.0)
    scan = simulate_scan(scene, pattern=RayGrid(2.0), physics=phys)
    ghost = (scan.kind == ReturnKind.REFLECTED) & (scan.bounces == 1)
    through = scan.kind == ReturnKind.THROUGH_GLASS
    assert ghost.sum() > 50 and through.sum() > 50
    d = scan.points / np.linalg.norm(scan.points, axis=1)[:, None]
    cos_i = np.abs(d[:, 0])  # the pane's normal is x; both walls are parallel to it
    rng = np.linalg.norm(scan.points, axis=1)
    R, T = fresnel_pane(cos_i, phys.glass_refractive_index, phys.glass_transmittance)
    # received power = reflectivity * cos * (R or T) / range^2 (intensity_gain 1)
    np.testing.assert_allclose(scan.intensity[ghost],
                               0.75 * cos_i[ghost] * R[ghost] / rng[ghost] ** 2, rtol=1e-5)
    np.testing.assert_allclose(scan.intensity[through],
                               0.75 * cos_i[through] * T[through] / rng[through] ** 2,
                               rtol=1e-5)
    # the ghost lies behind the pane at the reflected path length: 3 + 5 along x
    np.testing.assert_allclose(scan.points[ghost, 0], 8.0, atol=1e-6)


def test_dual_returns_pane_first_then_behind() -> None:
    scan = simulate_scan(build_scene("glass_corridor"), pattern="ring64",
                         physics="real-glass-64", seed=2)
    two = scan.number_of_returns == 2
    assert two.sum() > 500
    first = two & (scan.return_number == 1)
    second = two & (scan.return_number == 2)
    # a ray's returns are consecutive, nearest first
    np.testing.assert_array_equal(np.flatnonzero(first) + 1, np.flatnonzero(second))
    r = np.linalg.norm(scan.points - np.asarray(build_scene("glass_corridor").scanner_world),
                       axis=1)
    assert np.all(r[second] > r[first])
    pair = scan.kind[first] == ReturnKind.PANE
    assert pair.mean() > 0.5
    behind = scan.kind[second][pair]
    assert set(np.unique(behind)) <= {ReturnKind.REFLECTED, ReturnKind.THROUGH_GLASS,
                                      ReturnKind.DIRECT, ReturnKind.MIXED}
    assert (behind == ReturnKind.REFLECTED).mean() > 0.3


@pytest.mark.parametrize("mode", ["first", "last", "strongest", "dual", "all"])
def test_return_modes(mode: str) -> None:
    scene = build_scene("glass_corridor")
    scan = simulate_scan(scene, pattern="ring64", physics=replace(OPTICAL, returns=mode,
                                                                  max_returns=3), seed=1)
    ray = scan.row.astype(np.int64) * 600 + scan.col
    per_ray = np.bincount(ray)
    limit = {"first": 1, "last": 1, "strongest": 1, "dual": 2, "all": 3}[mode]
    assert per_ray.max() == limit
    assert np.all(scan.return_number <= scan.number_of_returns)
    assert np.all(scan.number_of_returns == per_ray[ray])


def test_optical_range_noise_grows_with_range() -> None:
    wall = Rect((4.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 40.0, 40.0, "plaster", "w")
    scene = Scene(name="wall", scanner=(0.0, 0.0, 0.0), surfaces=(wall,))
    scan = simulate_scan(scene, pattern=RayGrid(1.0), physics=replace(
        OPTICAL, beam_divergence_mrad=0.0), seed=3)
    r = np.linalg.norm(scan.points, axis=1)
    along = (scan.points[:, 0] - 4.0) * r / 4.0
    near, far = r < 5, (r > 14) & (r < 30)
    assert near.sum() > 100 and far.sum() > 100
    assert 0.8 * 0.03 < along[near].std() < 1.3 * 0.03
    assert along[far].std() > 1.3 * along[near].std()


def test_mixed_pixels_at_depth_edges_only_with_divergence() -> None:
    scene = build_scene("glass_corridor")
    with_div = simulate_scan(scene, pattern="ring64", physics=OPTICAL, seed=1)
    without = simulate_scan(scene, pattern="ring64",
                            physics=replace(OPTICAL, beam_divergence_mrad=0.0), seed=1)
    assert (with_div.kind == ReturnKind.MIXED).sum() > 50
    assert not (without.kind == ReturnKind.MIXED).any()


def test_duplicates_and_no_intensity_exports() -> None:
    scene = build_scene("glass_corridor")
    base = simulate_scan(scene, pattern="ring64", physics=OPTICAL, seed=1)
    dup = simulate_scan(scene, pattern="ring64",
                        physics=replace(OPTICAL, duplicate_fraction=0.5), seed=1)
    assert 1.4 * len(base) < len(dup) < 1.6 * len(base)
    same = np.all(dup.points[1:] == dup.points[:-1], axis=1)
    assert same.sum() == len(dup) - len(np.unique(dup.points, axis=0))
    legacy_dup = simulate_scan(build_scene("office", seed=1), step_deg=2.0,
                               physics=PhysicsParams(duplicate_fraction=0.5))
    assert len(np.unique(legacy_dup.points, axis=0)) < 0.75 * len(legacy_dup)
    bare = simulate_scan(scene, pattern="ring64",
                         physics=replace(OPTICAL, export_intensity=False), seed=1)
    assert len(bare) == len(base) and not bare.intensity.any()


def test_clear_optical_glass_scene_is_watertight() -> None:
    """Beams split at every pane but no ray is lost in a closed corridor (no
    threshold: every echo is detected)."""
    scene = build_scene("corridor", seed=1)
    phys = replace(OPTICAL, **QUIET, detection_reflectivity=1e-12, min_range_m=0.0,
                   pane_return=False, returns="first")
    scan = simulate_scan(scene, step_deg=1.0, physics=phys)
    assert len(scan) == RayGrid(1.0).n_rays


# -- the ring pattern -----------------------------------------------------------------

def test_ring_grid_is_the_pandar_qt64() -> None:
    g = RingGrid.pandar_qt64()
    assert (g.n_rows, g.n_cols, g.n_rays) == (64, 600, 38400)
    el = g.elevation_deg(np.arange(64))
    assert np.all(np.diff(el) < 0)  # top ring first
    assert el[0] - el[-1] == pytest.approx(104.254, abs=1e-3)
    gaps = -np.diff(el)
    assert gaps[31] == pytest.approx(1.45, abs=0.01)  # densest at the horizon
    assert gaps[0] == pytest.approx(2.348, abs=0.01) and gaps.max() < 2.4
    assert sorted(PANDAR_QT64_ELEVATIONS_DEG, reverse=True) == list(g.elevations_deg)
    d = g.directions(np.array([31, 32]), np.array([0, 299]))
    np.testing.assert_allclose(np.degrees(np.arcsin(d[:, 2])), [0.725, -0.725])
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    f3 = RingGrid.pandar_qt64(frames=3)
    assert f3.n_cols == 1800 and f3.step_deg == pytest.approx(0.2)
    np.testing.assert_array_equal(f3.frame_of(np.arange(6)), [0, 1, 2, 0, 1, 2])
    assert scan_pattern("ring64", frames=3) == f3
    assert scan_pattern("tls", step_deg=0.5) == RayGrid(0.5)
    with pytest.raises(ParameterError, match="unknown scan pattern"):
        scan_pattern("spiral")
    with pytest.raises(ParameterError, match="frames"):
        RingGrid.pandar_qt64(frames=0)


def test_ring_scan_covers_the_sensor_all_around() -> None:
    scene = build_scene("glass_corridor")
    scan = simulate_scan(scene, pattern="ring64", physics="legacy")
    rel = scan.points - scene.scanner_world
    el = np.degrees(np.arcsin(rel[:, 2] / np.linalg.norm(rel, axis=1)))
    az = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))
    assert el.min() > -52.2 and el.max() < 52.2 and el.max() > 50
    assert np.histogram(az, bins=12, range=(-180, 180))[0].min() > 500
    rings = np.unique(scan.row)
    assert rings.size == 64


# -- the glass_corridor layout and its folder ------------------------------------------

def test_glass_corridor_is_the_measured_wall() -> None:
    scene = build_scene("glass_corridor")
    wall = [p for p in scene.panes if p.kind == "curtain_wall_pane"]
    assert len(wall) == 10
    center, _uv, normal, half = glass_rectangle(scene)
    assert 2 * half[0] == pytest.approx(11.0) and 2 * half[1] == pytest.approx(2.8)
    assert abs(float((center - np.asarray(scene.scanner)) @ normal)) == pytest.approx(5.0)
    assert scene.scanner[2] == pytest.approx(1.45)
    assert [p.kind for p in scene.panes].count("window") == 5  # the office facade
    assert build_scene("glass_corridor", seed=3) != scene
    assert glass_rectangle(build_scene("glass_corridor", seed=3))[3].tolist() == half.tolist()


def test_scene_folder_with_ring_pattern_and_point_truth(tmp_path) -> None:
    scene = build_scene("glass_corridor", origin=(85000.0, 445000.0, 2.0), rotation_deg=30)
    out = tmp_path / "gc"
    result = write_scene_folder(scene, out, pattern="ring64", physics="real-glass-64",
                                seed=4)
    las = laspy.read(result.paths["scan"])
    truth = load_point_truth(out)
    assert len(las.points) == result.n_points == truth["kind"].size
    kinds = np.bincount(truth["kind"], minlength=5)
    assert kinds[ReturnKind.PANE] > 500 and kinds[ReturnKind.REFLECTED] > 500
    doc = json.loads((out / "scene.json").read_text())
    sim = doc["simulation"]
    assert sim["physics_preset"] == "real-glass-64" and sim["physics"]["model"] == "optical"
    assert sim["pattern"]["pattern"] == "ring64" and sim["step_deg"] == 0.6
    assert sim["truth"]["points"]["kinds"]["3"] == "reflected"
    # the pane points of the truth are on the glass-wall panes
    xyz = np.stack([las.x, las.y, las.z], axis=1)
    regions = pane_regions(scene)
    pane = truth["kind"] == ReturnKind.PANE
    k = truth["pane"][pane]
    dist = np.array([abs(float((p - regions[i].center) @ regions[i].normal))
                     for p, i in zip(xyz[pane], k, strict=True)])
    assert np.median(dist) < 0.05
    # region clouds carry the return numbers too
    cut = laspy.read(out / "truth" / "region_001.las")
    assert np.asarray(cut.number_of_returns).max() >= 1


def test_cli_default_is_optical_and_legacy_on_request(tmp_path, capsys) -> None:
    rc = simulate_main(["glass_corridor", "--pattern", "ring64", "--out",
                        str(tmp_path / "a")])
    assert rc == 0 and "real-glass-64 physics, ring64 pattern" in capsys.readouterr().out
    doc = json.loads((tmp_path / "a" / "scene.json").read_text())
    assert doc["simulation"]["physics_preset"] == "real-glass-64"
    rc = simulate_main(["mirror_room", "--seed", "2", "--step", "1.0", "--physics", "legacy",
                        "--out", str(tmp_path / "b")])
    assert rc == 0
    las = laspy.read(tmp_path / "b" / "mirror_room.laz")
    mem = simulate_scan(build_scene("mirror_room", seed=2), step_deg=1.0, seed=2)
    ints, _ = quantize(mem.points, las_offsets(build_scene("mirror_room", seed=2)))
    np.testing.assert_array_equal(np.stack([las.X, las.Y, las.Z], axis=1), ints)
    rc = simulate_main(["office", "--step", "2", "--set", "returns=strongest", "--out",
                        str(tmp_path / "c")])
    assert rc == 0
    doc = json.loads((tmp_path / "c" / "scene.json").read_text())
    assert doc["simulation"]["physics_preset"] == "custom"
    assert doc["simulation"]["physics"]["returns"] == "strongest"
    assert simulate_main(["office", "--frames", "3", "--out", str(tmp_path / "d")]) == 2
    assert "frames" in capsys.readouterr().err


def test_committed_suite_stays_legacy() -> None:
    """The committed suite names no physics: its scenes are simulated with legacy."""
    from pathlib import Path

    from glasscore.evaluation.suite import load_suite

    path = Path(__file__).resolve().parents[2] / "evaluation" / "suites" / "default.json"
    _, specs = load_suite(path)
    assert specs and all("physics" not in s.options and "pattern" not in s.options
                         for s in specs)


def test_open_sky_over_the_scanner_simulates():
    """Bands of rays that meet nothing at all (open sky) leave no echoes to merge."""
    from glasscore.evaluation.simulate import Scene, simulate_scan

    scene = Scene.from_json({
        "format": "glasscore.scene/1", "name": "yard", "layout": "custom", "seed": None,
        "scanner": [0.0, 0.0, 1.6], "origin": [0.0, 0.0, 0.0], "rotation_deg": 0.0,
        "surfaces": [{"label": "ground", "center": [0.0, 0.0, 0.0], "u": [1, 0, 0],
                      "v": [0, 1, 0], "width_m": 30.0, "height_m": 30.0,
                      "material": "asphalt"}]})
    scan = simulate_scan(scene, step_deg=1.0, physics="real-glass-64", seed=1)
    assert len(scan.points) > 0
    assert np.all(scan.points[:, 2] < 0.5)  # the ground only: the sky returns nothing


def test_tls_presets_are_the_same_glass_with_a_scanners_noise_and_range():
    from dataclasses import replace

    from glasscore.evaluation.simulate.physics import physics_preset

    ring, tls = physics_preset("real-glass-64"), physics_preset("real-glass-tls")
    street = physics_preset("real-glass-os1")
    assert tls.range_noise_base_m == 0.005 < ring.range_noise_base_m
    assert tls.detection_range_m > street.detection_range_m > ring.detection_range_m
    assert replace(tls, range_noise_base_m=ring.range_noise_base_m,
                   detection_range_m=ring.detection_range_m) == ring
    assert replace(street, detection_range_m=ring.detection_range_m) == ring


@pytest.mark.parametrize(("preset", "pane_returns"), [
    ("real-glass-64", False), ("real-glass-os1", True), ("real-glass-tls", True)])
def test_a_pane_across_the_street_glints_back_to_a_street_or_survey_scanner(preset, pane_returns):
    # a window 11 m away (a facade across the street), seen near its normal: the faint
    # glint (1.3 % apparent reflectivity) is below the short-range lidar's threshold
    # (10 % at 24.5 m) and above a street lidar's (40 m) and a survey scanner's (198 m)
    pane = Pane("window", (11.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 3.0, 3.0)
    scene = Scene(name="street", scanner=(0.0, 0.0, 0.0), surfaces=(), panes=(pane,))
    phys = replace(physics_preset(preset), **QUIET)
    scan = simulate_scan(scene, pattern=RayGrid(0.5), physics=phys, seed=0)
    n_pane = int(np.count_nonzero(scan.kind == ReturnKind.PANE))
    assert (n_pane > 10) == pane_returns, n_pane
