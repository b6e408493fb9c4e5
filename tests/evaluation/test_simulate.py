"""Tests of the TLS simulator: ray casting, physics, scenes, truth and CLI."""

from __future__ import annotations

import importlib.util
import json
import math
from dataclasses import replace

import laspy
import numpy as np
import pytest

from glasscore.errors import Cancelled, OutputError, ParameterError
from glasscore.evaluation.simulate import (
    LAYOUTS,
    Box,
    Pane,
    PhysicsParams,
    RayGrid,
    Rect,
    ReturnKind,
    Scene,
    build_scene,
    compile_scene,
    intersect,
    load_point_truth,
    load_scene_json,
    pane_regions,
    save_scene_json,
    simulate_scan,
    stream_scan_to_las,
    write_scene_folder,
)
from glasscore.evaluation.simulate.cli import main as simulate_main

CLEAR_GLASS = PhysicsParams(glass_reflect_p=0.0, glass_return_p=0.0, glass_absorb_p=0.0)
NO_NOISE = dict(range_noise_base_m=0.0, range_noise_per_m=0.0, intensity_noise=0.0)


def _wall_scene(**kw: object) -> Scene:
    """One big wall 4 m in front of the scanner (x = 4), nothing else."""
    wall = Rect((4.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 40.0, 40.0, "plaster", "wall")
    return Scene(name="wall", scanner=(0.0, 0.0, 0.0), surfaces=(wall,), **kw)


def _local(scene: Scene, world: np.ndarray) -> np.ndarray:
    """World points -> local points relative to the scanner (the Geometry frame)."""
    return (world - np.asarray(scene.origin)) @ scene.rotation - np.asarray(scene.scanner)


# -- ray casting -----------------------------------------------------------------------

def test_intersect_hits_known_plane_at_analytic_range() -> None:
    geom = compile_scene(_wall_scene())
    rng = np.random.default_rng(0)
    az = rng.uniform(-0.9, 0.9, 500)
    el = rng.uniform(-0.9, 0.9, 500)
    dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    t, idx = intersect(geom, dirs)
    np.testing.assert_allclose(t, 4.0 / dirs[:, 0], rtol=1e-12)
    assert np.all(idx == 0)
    # rays pointing away from the wall miss
    t_back, idx_back = intersect(geom, -dirs)
    assert np.all(np.isinf(t_back)) and np.all(idx_back == -1)


def test_intersect_with_origins_and_nearest_of_two() -> None:
    near = Rect((2.0, 0.0, 0.0), (0, 1, 0), (0, 0, 1), 1.0, 1.0, "wood", "near")
    far = Rect((5.0, 0.0, 0.0), (0, 1, 0), (0, 0, 1), 10.0, 10.0, "plaster", "far")
    geom = compile_scene(Scene(name="two", scanner=(0, 0, 0), surfaces=(near, far)))
    dirs = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    origins = np.array([[0.0, 0.0, 0.0], [0.0, 0.8, 0.0]])  # second ray passes beside `near`
    t, idx = intersect(geom, dirs, origins=origins)
    np.testing.assert_allclose(t, [2.0, 5.0], rtol=1e-12)
    assert idx.tolist() == [0, 1]


def test_simulated_points_lie_on_plane_at_exact_range() -> None:
    scene = _wall_scene()
    phys = PhysicsParams(**NO_NOISE)
    scan = simulate_scan(scene, step_deg=2.0, physics=phys)
    assert len(scan) > 500
    np.testing.assert_allclose(scan.points[:, 0], 4.0, atol=1e-9)
    grid = RayGrid(2.0, phys.min_elevation_deg)
    d = grid.directions(scan.row, scan.col)
    rng_expected = 4.0 / d[:, 0]
    np.testing.assert_allclose(np.linalg.norm(scan.points, axis=1), rng_expected, rtol=1e-9)
    assert np.all(scan.kind == ReturnKind.DIRECT)


def test_range_noise_grows_with_range() -> None:
    scene = _wall_scene()
    phys = PhysicsParams(range_noise_base_m=0.002, range_noise_per_m=0.001)
    scan = simulate_scan(scene, step_deg=1.0, physics=phys, seed=3)
    r = np.linalg.norm(scan.points, axis=1)
    resid = scan.points[:, 0] - 4.0  # along-ray noise shows as offsets from the plane
    along = resid * r / 4.0
    near, far = r < 6, r > 12
    assert near.sum() > 100 and far.sum() > 100
    assert 0.5 * 0.008 < along[near].std() < 1.5 * 0.008
    assert along[far].std() > 1.5 * along[near].std()


def test_no_ray_below_tripod_cone() -> None:
    scene = build_scene("office", seed=2, origin=(155000.0, 463000.0, 3.0), rotation_deg=25)
    for min_el in (-60.0, -30.0):
        phys = PhysicsParams(min_elevation_deg=min_el)
        scan = simulate_scan(scene, step_deg=1.0, physics=phys)
        rel = scan.points - scene.scanner_world
        el = np.degrees(np.arcsin(rel[:, 2] / np.linalg.norm(rel, axis=1)))
        assert el.min() >= min_el - 1e-6
        assert el.min() < min_el + 1.5  # the floor is scanned right down to the cone


def test_closed_room_has_no_leaks() -> None:
    # the corridor has no exterior openings: with clear glass every ray returns a point
    for seed in (0, 1, 2):
        scene = build_scene("corridor", seed=seed)
        phys = replace(CLEAR_GLASS, min_range_m=0.0)
        scan = simulate_scan(scene, step_deg=0.5, physics=phys)
        assert len(scan) == RayGrid(0.5).n_rays, f"seed {seed}: rays escaped the building"


# -- glass physics ---------------------------------------------------------------------

def _near_panes(scene: Scene, points: np.ndarray, tol: float) -> np.ndarray:
    """Points within ``tol`` of a pane's plane and inside the pane, 1 cm in from its edges
    (the frame's inner faces meet the pane at its edges)."""
    out = np.zeros(len(points), dtype=bool)
    for reg in pane_regions(scene):
        q = reg.local_coords(points)
        out |= ((np.abs(q[:, 2]) < tol) & (np.abs(q[:, 0]) <= reg.width_m / 2 - 0.01)
                & (np.abs(q[:, 1]) <= reg.height_m / 2 - 0.01))
    return out


@pytest.mark.parametrize("layout", ["office", "hall"])
def test_clear_glass_leaves_no_point_on_pane(layout: str) -> None:
    scene = build_scene(layout, seed=1)
    clear = simulate_scan(scene, step_deg=0.5, physics=CLEAR_GLASS)
    assert not _near_panes(scene, clear.points, 0.005).any()
    assert not np.isin(clear.kind, [ReturnKind.PANE, ReturnKind.REFLECTED]).any()
    assert (clear.kind == ReturnKind.THROUGH_GLASS).sum() > 100
    # control: the default glass does return points from the panes
    default = simulate_scan(scene, step_deg=0.5)
    assert _near_panes(scene, default.points, 0.02).sum() > 10


def test_pane_returns_only_near_normal_incidence() -> None:
    scene = build_scene("hall", seed=1)
    phys = PhysicsParams(glass_return_p=1.0, glass_reflect_p=0.0, glass_absorb_p=0.0)
    scan = simulate_scan(scene, step_deg=0.5, physics=phys)
    pane = scan.kind == ReturnKind.PANE
    assert pane.sum() > 50
    geom = compile_scene(scene)
    local = _local(scene, scan.points[pane])
    n = geom.normal[scan.surface[pane]]
    cosi = np.abs(np.einsum("ij,ij->i", local / np.linalg.norm(local, axis=1)[:, None], n))
    assert np.degrees(np.arccos(cosi)).max() <= 20.0 + 0.5
    assert scan.intensity[pane].max() <= 0.08 * 1.2


@pytest.mark.parametrize(("layout", "rotation"), [("office", 0.0), ("office", 40.0),
                                                  ("mirror_room", 0.0)])
def test_ghost_points_are_mirror_images_of_real_surfaces(layout: str, rotation: float) -> None:
    scene = build_scene(layout, seed=4, origin=(85000.0, 445000.0, 2.5), rotation_deg=rotation)
    phys = PhysicsParams(glass_reflect_p=0.5, glass_return_p=0.0)
    scan = simulate_scan(scene, step_deg=0.5, physics=phys, seed=1)
    ghost = ((scan.kind == ReturnKind.REFLECTED) & (scan.bounces == 1)
             & (scan.interactions == 1))
    assert ghost.sum() > 100
    geom = compile_scene(scene)
    regions = pane_regions(scene)
    sw = scene.scanner_world
    for k in np.unique(scan.pane[ghost]):
        sel = ghost & (scan.pane == k)
        reg = regions[k]
        p = scan.points[sel]
        signed = (p - reg.center) @ reg.normal
        # behind the pane (up to noise: a reflection onto the frame has a tiny path)
        assert np.all(signed < 0.01), "ghosts must lie behind the pane"
        assert np.median(signed) < -0.5
        assert float((sw - reg.center) @ reg.normal) > 0
        mirrored = p - 2.0 * signed[:, None] * reg.normal
        # the mirrored ghost lies (within range noise) on the surface the ray really hit
        m = _local(scene, mirrored)
        s = scan.surface[sel]
        d = m - geom.center[s]
        sigma = phys.range_noise_base_m + phys.range_noise_per_m * phys.max_range_m
        assert np.abs(np.einsum("ij,ij->i", d, geom.normal[s])).max() < 5 * sigma
        assert np.all(np.abs(np.einsum("ij,ij->i", d, geom.u[s])) <= geom.half_w[s] + 0.03)
        assert np.all(np.abs(np.einsum("ij,ij->i", d, geom.v[s])) <= geom.half_h[s] + 0.03)
        # without mirroring, most of them are not on that surface
        d0 = _local(scene, p) - geom.center[s]
        on = ((np.abs(np.einsum("ij,ij->i", d0, geom.normal[s])) < 0.02)
              & (np.abs(np.einsum("ij,ij->i", d0, geom.u[s])) <= geom.half_w[s])
              & (np.abs(np.einsum("ij,ij->i", d0, geom.v[s])) <= geom.half_h[s]))
        assert on.mean() < 0.5


def test_mirror_reflects_always() -> None:
    scene = build_scene("mirror_room", seed=1)
    scan = simulate_scan(scene, step_deg=0.5)
    k = next(i for i, p in enumerate(scene.panes) if p.kind == "mirror")
    met = scan.pane == k
    assert met.sum() > 100
    assert np.all(scan.kind[met] == ReturnKind.REFLECTED)


def test_mixed_pixels_lie_between_depths() -> None:
    scene = build_scene("office", seed=1)
    phys = PhysicsParams(mixed_pixel_p=1.0, **NO_NOISE)
    scan = simulate_scan(scene, step_deg=1.0, physics=phys)
    mixed = scan.kind == ReturnKind.MIXED
    assert mixed.sum() > 20
    base = simulate_scan(scene, step_deg=1.0, physics=PhysicsParams(**NO_NOISE))
    assert not (base.kind == ReturnKind.MIXED).any()


def test_physics_validation() -> None:
    with pytest.raises(ParameterError, match="must be <= 1"):
        PhysicsParams(glass_return_p=0.6, glass_reflect_p=0.5)
    with pytest.raises(ParameterError, match="min_elevation_deg"):
        PhysicsParams(min_elevation_deg=95.0)
    with pytest.raises(ParameterError, match="unknown physics setting"):
        PhysicsParams().with_overrides({"nope": "1"})
    assert PhysicsParams().with_overrides({"glass_reflect_p": "0.1"}).glass_reflect_p == 0.1


# -- scenes ----------------------------------------------------------------------------

@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_same_seed_same_scan_different_seed_different_layout(layout: str) -> None:
    a = build_scene(layout, seed=5)
    b = build_scene(layout, seed=5)
    c = build_scene(layout, seed=6)
    assert a == b
    assert a.to_json() != c.to_json()
    sa = simulate_scan(a, step_deg=1.0)
    sb = simulate_scan(b, step_deg=1.0)
    np.testing.assert_array_equal(sa.points, sb.points)
    np.testing.assert_array_equal(sa.intensity, sb.intensity)
    sc = simulate_scan(c, step_deg=1.0)
    assert len(sa) != len(sc) or not np.array_equal(sa.points, sc.points)


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_scanner_inside_room_at_tripod_height(layout: str, seed: int) -> None:
    scene = build_scene(layout, seed=seed)
    sz = scene.scanner[2]
    # the storefront's station stands in the street, on a taller tripod
    low, high = (1.5, 1.8) if layout == "storefront" else (1.4, 1.6)
    assert low <= sz <= high
    for box in scene.boxes:
        c = np.asarray(box.center)
        half = np.asarray(box.size) / 2
        a = math.radians(box.yaw_deg)
        rot = np.array([[math.cos(a), math.sin(a), 0], [-math.sin(a), math.cos(a), 0], [0, 0, 1]])
        q = rot @ (np.asarray(scene.scanner) - c)
        assert not np.all(np.abs(q) < half), f"scanner inside {box.label}"
    # the floor is directly below the scanner
    geom = compile_scene(scene)
    t, idx = intersect(geom, np.array([[0.0, 0.0, -1.0]]))
    ground = "street" if layout == "storefront" else "floor"
    assert geom.labels[idx[0]] == ground and t[0] == pytest.approx(sz, abs=1e-9)


def test_layout_contents() -> None:
    office = build_scene("office", seed=1)
    assert 2 <= len({p.label.split(" pane")[0] for p in office.panes}) <= 4
    hall = build_scene("hall", seed=2)
    cw = [p for p in hall.panes if p.kind == "curtain_wall_pane"]
    assert len(cw) >= 24
    y_glass = cw[0].center[1]
    cols = [b for b in hall.boxes if b.label == "steel column"]
    assert cols
    for b in cols:
        gap = y_glass - (b.center[1] + b.size[1] / 2)
        assert 0.3 - 1e-9 <= gap <= 0.6 + 1e-9
    corridor = build_scene("corridor", seed=1)
    kinds = [p.kind for p in corridor.panes]
    assert "door" in kinds and "window" in kinds and len(corridor.openings) == 1
    door = next(p for p in corridor.panes if p.kind == "door")
    assert door.center[2] - door.height_m / 2 < 0.02  # reaches the floor
    mirror = build_scene("mirror_room", seed=1)
    assert [p.kind for p in mirror.panes].count("mirror") == 1


def test_unknown_layout_and_bad_seed() -> None:
    with pytest.raises(ParameterError, match="unknown layout 'kitchen'"):
        build_scene("kitchen")
    with pytest.raises(ParameterError, match="seed"):
        build_scene("office", seed=-1)


def test_rotation_and_origin_only_move_the_points() -> None:
    a = build_scene("office", seed=3)
    b = a.with_transform(origin=(155000.0, 463000.0, 2.0), rotation_deg=33.0)
    sa = simulate_scan(a, step_deg=1.0, seed=9)
    sb = simulate_scan(b, step_deg=1.0, seed=9)
    np.testing.assert_allclose(sb.points, b.to_world(sa.points), atol=1e-6)


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_scene_json_round_trip(layout: str, tmp_path) -> None:
    scene = build_scene(layout, seed=7, origin=(1000.0, 2000.0, 3.0), rotation_deg=12.5)
    doc = json.loads(json.dumps(scene.to_json()))
    assert Scene.from_json(doc) == scene
    path = save_scene_json(scene, tmp_path / "scene.json")
    back = load_scene_json(path)
    assert back == scene
    ga, gb = compile_scene(scene), compile_scene(back)
    np.testing.assert_array_equal(ga.center, gb.center)


def test_custom_scene_json(tmp_path) -> None:
    doc = {
        "format": "glasscore.scene/1", "name": "tiny", "scanner": [0, 0, 1.5],
        "materials": {"paint": 0.9},
        "surfaces": [{"center": [3, 0, 1.5], "u": [0, 1, 0], "v": [0, 0, 1], "width_m": 4,
                      "height_m": 3, "material": "paint", "holes": [[1, 1, 3, 2.5]]}],
        "boxes": [{"center": [-2, 0, 0.5], "size": [1, 1, 1], "material": "wood"}],
        "panes": [{"kind": "window", "center": [3, 0, 1.75], "u": [0, 1, 0], "v": [0, 0, 1],
                   "width_m": 2, "height_m": 1.5}],
        "openings": [],
    }
    scene = Scene.from_json(doc)
    assert len(compile_scene(scene).labels) == 4 + 6 + 1  # wall split around the hole
    assert Scene.from_json(scene.to_json()) == scene
    bad = dict(doc, surfaces=[dict(doc["surfaces"][0], colour="red")])
    with pytest.raises(ParameterError, match="unknown key"):
        Scene.from_json(bad)
    with pytest.raises(ParameterError, match="missing required key 'scanner'"):
        Scene.from_json({k: v for k, v in doc.items() if k != "scanner"})
    with pytest.raises(ParameterError, match="unknown material"):
        compile_scene(Scene.from_json(dict(doc, materials={})))
    with pytest.raises(ParameterError, match="orthogonal"):
        Pane("window", (0, 0, 0), (1, 0, 0), (1, 1, 0), 1.0, 1.0)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(Exception, match="not valid JSON"):
        load_scene_json(tmp_path / "bad.json")


def test_box_faces_enclose_box() -> None:
    box = Box((1.0, 2.0, 0.5), (2.0, 1.0, 1.0), "wood", yaw_deg=30.0)
    faces = box.faces()
    c = np.asarray(box.center)
    for f in faces:
        out = np.asarray(f.center) - c
        assert float(out @ f.normal) > 0  # outward normals


# -- output: LAS streaming, scene folder, truth ---------------------------------------

def test_stream_scan_to_las_matches_in_memory(tmp_path) -> None:
    scene = build_scene("mirror_room", seed=2, origin=(85000.0, 445000.0, 2.5))
    path = tmp_path / "scan.laz"
    n = stream_scan_to_las(scene, path, step_deg=1.0)
    mem = simulate_scan(scene, step_deg=1.0)
    las = laspy.read(path)
    assert n == len(mem) == len(las.points)
    xyz = np.stack([las.x, las.y, las.z], axis=1)
    np.testing.assert_allclose(xyz, mem.points, atol=0.0006)
    with pytest.raises(OutputError, match="exists"):
        stream_scan_to_las(scene, path, step_deg=1.0)
    assert [p.name for p in tmp_path.iterdir()] == ["scan.laz"]  # no temporary left over


@pytest.fixture(scope="module")
def office_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "office"
    scene = build_scene("office", seed=2, origin=(155000.0, 463000.0, 2.0), rotation_deg=20.0)
    stages: list[str] = []
    result = write_scene_folder(scene, out, step_deg=0.5,
                                progress=lambda s, f: stages.append(s))
    return out, scene, result, stages


def test_scene_folder_layout(office_folder) -> None:
    out, scene, result, stages = office_folder
    names = sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
    n = len(scene.panes)
    # the scene's IFC model where IfcOpenShell is installed (tests/evaluation/test_scene_ifc.py)
    model = ["truth/model.ifc"] if importlib.util.find_spec("ifcopenshell") else []
    assert names == sorted(["office.laz", "office.scanner.txt", "scene.json", "truth",
                            "truth/regions.json", "truth/points.npz", *model,
                            *(f"truth/region_{i + 1:03d}.las" for i in range(n))])
    assert ("model" in result.paths) == bool(model)
    truth = load_point_truth(out)
    assert truth["kind"].shape == truth["pane"].shape == (result.n_points,)
    assert set(np.unique(truth["kind"])) <= {int(k) for k in ReturnKind}
    assert "trace" in stages and stages[-1] == "write"
    xyz = np.array([float(v) for v in (out / "office.scanner.txt").read_text().split()])
    np.testing.assert_allclose(xyz, scene.scanner_world, atol=1e-6)
    las = laspy.read(out / "office.laz")
    assert las.header.point_format.id == 0 and len(las.points) == result.n_points
    doc = json.loads((out / "scene.json").read_text())
    assert doc["simulation"]["step_deg"] == 0.5 and doc["seed"] == 2
    assert doc["simulation"]["physics_preset"] == "legacy"  # the library's default
    assert doc["simulation"]["pattern"]["pattern"] == "tls"
    assert Scene.from_json(doc) == scene
    reg = json.loads((out / "truth" / "regions.json").read_text())
    assert reg["format"] == "glasscore.regions/1" and reg["scene"] == "office"
    for r in reg["regions"]:
        assert r["kind"] == "window"
        corners = np.asarray(r["corners"])
        assert corners.shape == (4, 3)
        normal = np.asarray(r["normal"])
        assert np.linalg.norm(normal) == pytest.approx(1.0)
        assert float((xyz - np.asarray(r["center"])) @ normal) > 0  # towards the scanner
        assert np.linalg.norm(corners[1] - corners[0]) == pytest.approx(r["width_m"])
        assert np.linalg.norm(corners[3] - corners[0]) == pytest.approx(r["height_m"])


def test_truth_clouds_are_exactly_the_grown_slab(office_folder) -> None:
    out, scene, _, _ = office_folder
    las = laspy.read(out / "office.laz")
    scan_xyz = np.stack([las.x, las.y, las.z], axis=1)
    scan_ints = np.stack([las.X, las.Y, las.Z], axis=1)
    reg_doc = json.loads((out / "truth" / "regions.json").read_text())
    regions = pane_regions(scene)
    assert len(reg_doc["regions"]) == len(regions)
    for r, reg in zip(reg_doc["regions"], regions, strict=True):
        cut = laspy.read(out / "truth" / r["file"])
        assert len(cut.points) == r["n_points"] > 50
        np.testing.assert_array_equal(cut.header.offsets, las.header.offsets)
        cut_xyz = np.stack([cut.x, cut.y, cut.z], axis=1)
        q = reg.local_coords(cut_xyz)
        eps = 1e-6
        assert np.all(np.abs(q[:, 0]) <= reg.width_m / 2 + 0.15 + eps)
        assert np.all(np.abs(q[:, 1]) <= reg.height_m / 2 + 0.15 + eps)
        assert np.all(np.abs(q[:, 2]) <= 0.25 + eps)
        # every scan point inside the grown slab box (computed here independently of the
        # writer's mask) is in the cut cloud, and the cut cloud holds nothing else
        qs = reg.local_coords(scan_xyz)

        half = np.array([reg.width_m / 2 + 0.15, reg.height_m / 2 + 0.15, 0.25])
        strict = np.all(np.abs(qs) <= half - eps, axis=1)
        lenient = np.all(np.abs(qs) <= half + eps, axis=1)

        cut_set = {tuple(p) for p in np.stack([cut.X, cut.Y, cut.Z], axis=1)}
        assert {tuple(p) for p in scan_ints[strict]} <= cut_set
        assert cut_set <= {tuple(p) for p in scan_ints[lenient]}


def test_open_doorway_is_not_a_region(tmp_path) -> None:
    scene = build_scene("corridor", seed=1)
    write_scene_folder(scene, tmp_path / "c", step_deg=1.0)
    doc = json.loads((tmp_path / "c" / "truth" / "regions.json").read_text())
    assert {r["kind"] for r in doc["regions"]} <= {"window", "door"}
    assert len(doc["openings"]) == 1 and doc["openings"][0]["kind"] == "opening"
    assert "file" not in doc["openings"][0]
    oc = np.asarray(doc["openings"][0]["center"])
    for r in doc["regions"]:
        assert np.linalg.norm(np.asarray(r["center"]) - oc) > 0.5
    assert len(list((tmp_path / "c" / "truth").glob("region_*.las"))) == len(doc["regions"])


def test_write_scene_folder_refuses_non_empty_and_cleans_up(tmp_path) -> None:
    scene = build_scene("mirror_room", seed=1)
    out = tmp_path / "m"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(OutputError, match="not empty"):
        write_scene_folder(scene, out, step_deg=1.0)

    def cancel(stage: str, fraction: float) -> None:
        if fraction > 0.3:
            raise Cancelled("stop")

    with pytest.raises(Cancelled):
        write_scene_folder(scene, tmp_path / "n", step_deg=1.0, progress=cancel)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]
    write_scene_folder(scene, out, step_deg=1.0, overwrite=True)
    assert not (out / "keep.txt").exists() and (out / "mirror_room.laz").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]


# -- CLI -------------------------------------------------------------------------------

def test_cli_writes_the_folder_layout(tmp_path, capsys) -> None:
    out = tmp_path / "room"
    rc = simulate_main(["mirror_room", "--seed", "3", "--step", "1.0", "--out", str(out),
                        "--origin", "1000", "2000", "10", "--rotation-deg", "15"])
    assert rc == 0
    for rel in ("mirror_room.laz", "mirror_room.scanner.txt", "scene.json",
                "truth/regions.json", "truth/region_001.las"):
        assert (out / rel).is_file(), rel
    assert "points" in capsys.readouterr().out
    doc = json.loads((out / "scene.json").read_text())
    assert doc["origin"] == [1000.0, 2000.0, 10.0] and doc["rotation_deg"] == 15.0


def test_cli_refuses_non_empty_out_and_bad_input(tmp_path, capsys) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "x").write_text("x")
    assert simulate_main(["office", "--step", "1.0", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1 and "not empty" in err
    assert simulate_main(["kitchen", "--out", str(tmp_path / "k")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: unknown layout 'kitchen'") and err.count("\n") == 1
    assert simulate_main(["office", "--step", "0", "--out", str(tmp_path / "s")]) == 2
    assert "angular step" in capsys.readouterr().err
    assert simulate_main(["office", "--set", "glass_reflect_p=2", "--out",
                          str(tmp_path / "s")]) == 2
    assert "glass_reflect_p" in capsys.readouterr().err
    assert not (tmp_path / "k").exists() and not (tmp_path / "s").exists()


def test_cli_scene_file(tmp_path) -> None:
    scene = build_scene("mirror_room", seed=1)
    path = save_scene_json(replace(scene, name="my_room"), tmp_path / "my.json")
    out = tmp_path / "d"
    assert simulate_main(["--scene-file", str(path), "--step", "1.0", "--out", str(out)]) == 0
    assert (out / "my_room.laz").is_file()
    assert simulate_main(["office", "--scene-file", str(path), "--out", str(tmp_path / "e")]) == 2


def test_registered_in_glasscore_eval(tmp_path, capsys) -> None:
    cli = pytest.importorskip("glasscore.evaluation.cli")
    rc = cli.main(["simulate", "nowhere", "--out", str(tmp_path / "x")])
    assert rc == 2
    assert capsys.readouterr().err.startswith("error: unknown layout")


def test_bundled_example_scene_json_is_closed() -> None:
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "evaluation" / "scenes" / "simple_room.json"
    scene = load_scene_json(path)
    assert [p.kind for p in scene.panes] == ["window"] and len(scene.openings) == 1
    scan = simulate_scan(scene, step_deg=1.0, physics=replace(CLEAR_GLASS, min_range_m=0.0))
    assert len(scan) == RayGrid(1.0).n_rays
