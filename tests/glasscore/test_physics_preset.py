"""The default ``physics`` preset on the bundled sample scenes and the shared real scans."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from glasscore import detect, get_preset, read_scan, resolve_scanner
from glasscore.params import DEFAULT_PRESET

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_data"
REAL = ROOT.parent / "shared" / "realdata"


def _truth(scene: str) -> dict:
    return json.loads((SAMPLES / scene / "truth" / "regions.json").read_text())


@pytest.fixture(scope="module")
def office():
    scan = read_scan(SAMPLES / "office" / "office.laz")
    return scan, resolve_scanner(scan)


@pytest.fixture(scope="module")
def office_result(office):
    scan, s = office
    return detect(scan.points, scanner=s, params=get_preset("physics"), intensity=scan.intensity)


def test_physics_is_the_default():
    assert DEFAULT_PRESET == "physics"


def test_office_windows_found_as_glass(office_result):
    truth = _truth("office")["regions"]
    glass = [w for w in office_result.windows if w.kind == "glass"]
    assert len(glass) == len(truth)
    for reg in truth:
        c, n = np.asarray(reg["center"]), np.asarray(reg["normal"])
        best = min(glass, key=lambda w: np.linalg.norm(w.center - c))
        d = best.center - c
        # The pane sits back in its reveal: the detection lies on the wall's plane, within
        # the scorer's 0.3 m of the pane's plane, and over the pane within 0.15 m.
        assert abs(float(d @ n)) < 0.3
        assert np.linalg.norm(d - (d @ n) * n) < 0.15
        assert abs(float(best.normal @ n)) > np.cos(np.radians(10))
        assert best.width_m == pytest.approx(reg["width_m"], rel=0.2)
        assert best.height_m == pytest.approx(reg["height_m"], rel=0.2)
        assert best.features["through_points"] > 0


def _rotate_about(points, pivot, deg):
    a = np.radians(deg)
    r = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    return (points - pivot) @ r.T + pivot, r


def test_offset_and_rotation_change_no_result(office, office_result):
    scan, s = office
    off = np.array([85000.0, 445000.0, 0.0])
    moved, rot = _rotate_about(scan.points, s, 30.0)
    res = detect(moved + off, scanner=s + off, params=get_preset("physics"),
                 intensity=scan.intensity)
    a = sorted(office_result.windows, key=lambda w: tuple(np.round(w.center, 1)))
    back = [(w, (w.center - off - s) @ rot + s) for w in res.windows]
    assert len(res.windows) == len(a)
    for w in a:
        other, centre = min(back, key=lambda t: np.linalg.norm(t[1] - w.center))
        assert np.linalg.norm(centre - w.center) < 0.05
        assert other.kind == w.kind
        assert other.width_m == pytest.approx(w.width_m, abs=0.05)
        assert other.height_m == pytest.approx(w.height_m, abs=0.05)
        assert np.allclose(other.normal, rot @ w.normal, atol=0.02)


def test_corridor_doorway_is_never_glass():
    scan = read_scan(SAMPLES / "corridor" / "corridor.laz")
    res = detect(scan.points, scanner=resolve_scanner(scan), params=get_preset("physics"),
                 intensity=scan.intensity)
    (door,) = _truth("corridor")["openings"]
    c = np.asarray(door["center"])
    near = [w for w in res.windows if np.linalg.norm(w.center - c) < 0.5]
    assert all(w.kind != "glass" for w in near)
    # At the sample's coarse 0.3 degree step only some panes show enough dim ghosts to be
    # called glass (the suite at 0.2 degree is where recall is measured).
    assert any(w.kind == "glass" for w in res.windows)


def test_mirror_is_a_mirror(tmp_path):
    from glasscore.evaluation.simulate import simulate_scene

    folder = simulate_scene("mirror_room", step_deg=0.3, out_dir=tmp_path / "m", seed=2)
    scan = read_scan(folder.paths["scan"])
    res = detect(scan.points, scanner=resolve_scanner(scan), params=get_preset("physics"),
                 intensity=scan.intensity)
    regions = json.loads(folder.paths["regions"].read_text())["regions"]
    (mirror,) = [r for r in regions if r["kind"] == "mirror"]
    c = np.asarray(mirror["center"])
    near = [w for w in res.windows if np.linalg.norm(w.center - c) < 0.5]
    assert near, "the mirror must be reported"
    assert all(w.kind == "mirror" for w in near)


@pytest.mark.parametrize("name", ["room_scan1.pcd", "room_scan2.pcd"])
def test_real_room_scans_run_without_settings(name):
    path = REAL / name
    if not path.exists():
        pytest.skip(f"shared real data not found at {path}")
    scan = read_scan(path)
    res = detect(scan.points, scanner=[0.0, 0.0, 0.0])
    assert 0.5 < res.deg_per_px < 3.0, "the grid must follow the scan's ~0.7 degree sampling"
    assert res.window_id.shape == (len(scan.points),)
    for w in res.windows:
        assert w.kind in ("glass", "mirror", "opening")
        assert abs(w.normal[2]) < 0.1


def test_ghosts_flagged_are_reflections(tmp_path):
    """``--clean`` removes points that really are ghosts (the simulator knows which)."""
    from glasscore.evaluation.simulate import ReturnKind, build_scene, simulate_scan

    scene = build_scene("office", seed=1)
    chunk = simulate_scan(scene, step_deg=0.25, seed=1)
    res = detect(chunk.points, scanner=np.asarray(scene.scanner_world),
                 params=get_preset("physics"), intensity=chunk.intensity)
    assert res.ghost is not None and res.ghost.sum() > 50
    reflected = chunk.kind == ReturnKind.REFLECTED
    precision = float(np.mean(reflected[res.ghost]))
    assert precision > 0.8, f"only {precision:.0%} of the flagged ghosts are reflections"


def test_clean_cli_writes_cloud_without_ghosts(tmp_path, capsys):
    import laspy

    from glasscore.cli import main

    out = tmp_path / "o"
    assert main(["detect", str(SAMPLES / "office" / "office.laz"), "--out", str(out),
                 "--clean", "--no-progress"]) == 0
    doc = json.loads((out / "windows.json").read_text())
    full = laspy.read(out / "office_glass.las")
    clean = laspy.read(out / "office_clean.las")
    assert doc["ghost_points"] > 0
    assert len(clean.points) == len(full.points) - doc["ghost_points"]
    assert main(["detect", str(SAMPLES / "office" / "office.laz"), "--out",
                 str(tmp_path / "t"), "--clean", "--preset", "thesis"]) == 2
    assert "--clean needs" in capsys.readouterr().err
    # Run again over it without --clean: the old clean cloud would no longer match.
    (out / "notes.txt").write_text("mine")
    assert main(["detect", str(SAMPLES / "office" / "office.laz"), "--out", str(out),
                 "--overwrite", "--no-progress", "--preset", "thesis"]) == 0
    assert not (out / "office_clean.las").exists()
    assert (out / "notes.txt").read_text() == "mine"


def test_windows_json_carries_kind_confidence_and_basis(office, office_result):
    scan, _ = office
    doc = office_result.to_json(source="office.laz", preset="physics", params={})
    assert "tests_not_run" not in doc  # the office sample has intensity
    for w in doc["windows"]:
        assert 0.5 <= w["kind_confidence"] <= 1.0
        assert w["kind_basis"] and all(isinstance(b, str) for b in w["kind_basis"])
        assert {"reflection_chance_fraction", "reflection_margin"} <= set(w["features"])
    bare = detect(scan.points, scanner=office_result.scanner, params=get_preset("physics"))
    doc = bare.to_json(source="office.laz", preset="physics", params={})
    assert doc["tests_not_run"] == ["ghost_intensity"]
    assert all(w["kind_confidence"] <= 0.75 and "no_intensity" in w["kind_basis"]
               for w in doc["windows"])


def test_a_hall_thinned_to_10_cm_keeps_its_glass():
    """The sample hall thinned to one point per 10 cm voxel, as a spatially subsampled
    export is: its rays stay on the scanner's raster, but its near walls keep one ray in
    several. On the raster's own bins most of a near wall's bins were empty and read as
    rays that went through, and none of its 45 panes was found as glass at IoU 0.5; on
    bins grown to hold the rays kept (:func:`glasscore.physics.grid.raster_fill`), 35
    were when this test was written."""
    scan = read_scan(SAMPLES / "hall" / "hall.laz")
    _, first = np.unique(np.floor(scan.points / 0.1).astype(np.int64), axis=0,
                         return_index=True)
    keep = np.sort(first)
    assert len(keep) < 0.3 * len(scan.points)
    res = detect(scan.points[keep], scanner=resolve_scanner(scan), params=get_preset("physics"),
                 intensity=None if scan.intensity is None else scan.intensity[keep])
    from glasscore.evaluation.matching import (
        MAX_ANGLE_DEG,
        MAX_DISTANCE_M,
        normal_angle_deg,
        rect_iou,
    )
    from glasscore.evaluation.truth import PlaneRect

    truth = [PlaneRect.from_corners(reg["corners"]) for reg in _truth("hall")["regions"]]

    def matches(w, rect) -> bool:
        """The scorer's tests: normals within 25 degrees, centre within 0.3 m of the
        truth's plane, IoU 0.5 in it."""
        return (normal_angle_deg(w.normal, rect.normal) <= MAX_ANGLE_DEG
                and abs(float((w.center - rect.center) @ rect.normal)) <= MAX_DISTANCE_M
                and rect_iou(w.corners, rect) >= 0.5)

    glass = [w for w in res.windows if w.kind == "glass"]
    found = sum(any(matches(w, rect) for w in glass) for rect in truth)
    assert found >= 30, f"{found} of {len(truth)} panes found as glass at IoU 0.5"
