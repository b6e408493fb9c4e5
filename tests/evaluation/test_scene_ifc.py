"""The simulator's scene model (``truth/model.ifc``,
:mod:`glasscore.evaluation.simulate.ifc_scene`): valid IFC4, one element per pane, opening
and wall, each window on its pane, and scoring against it gives the counts
``truth/regions.json`` gives."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from glasscore.errors import ParameterError
from glasscore.evaluation.cli import main as eval_main
from glasscore.evaluation.simulate import (
    Opening,
    Rect,
    Scene,
    build_scene,
    save_scene_json,
    write_scene_folder,
)
from glasscore.evaluation.simulate.ifc_scene import (
    MODEL_FILE,
    WALLS_SUFFIX,
    main,
    scene_ifc,
    walls_ifc,
    write_folder_model,
)
from glasscore.evaluation.truth import KIND_CLASS
from tests.glasscore.ifc_models import validation_errors, window_entry, write_detections

ifcopenshell = pytest.importorskip("ifcopenshell")
ifc_geom = pytest.importorskip("ifcopenshell.geom")
ifc_validate = pytest.importorskip("ifcopenshell.validate")

GRID = (85000.0, 445000.0, 2.5)
#: (layout, seed, world transform): the grid office as the default suite's seed 3.
SCENES = {
    "office": ("office", 1, {}),
    "corridor": ("corridor", 1, {}),
    "apartment": ("apartment", 1, {}),
    "office-grid": ("office", 3, {"origin": GRID, "rotation_deg": 30.0}),
    "storefront": ("storefront", 1, {}),  # panes too hidden to cut: regions.json's unseen
}
#: The scenes glasscore detect runs on (the storefront's street scan takes longer).
DETECTED = ("office", "corridor", "apartment", "office-grid")


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("scene_ifc")
    out = {}
    for key, (layout, seed, world) in SCENES.items():
        d = root / key
        write_scene_folder(build_scene(layout, seed=seed, **world), d, step_deg=0.5,
                           physics="real-glass-tls", seed=seed)
        out[key] = d
    return out


def _regions(d: Path) -> dict[str, Any]:
    return json.loads((d / "truth" / "regions.json").read_text(encoding="utf-8"))




@pytest.mark.parametrize("key", SCENES)
def test_the_model_is_valid_ifc4_in_metres(folders: dict[str, Path], key: str):
    path = folders[key] / "truth" / MODEL_FILE
    assert validation_errors(path) == []
    f = ifcopenshell.open(str(path))
    assert f.schema == "IFC4"
    (unit,) = [u for u in f.by_type("IfcSIUnit") if u.UnitType == "LENGTHUNIT"]
    assert unit.Name == "METRE" and unit.Prefix is None


@pytest.mark.parametrize("key", SCENES)
def test_one_element_per_pane_opening_and_wall(folders: dict[str, Path], key: str):
    d = folders[key]
    layout, seed, world = SCENES[key]
    scene = build_scene(layout, seed=seed, **world)
    doc = _regions(d)
    f = ifcopenshell.open(str(d / "truth" / MODEL_FILE))
    kinds = [r["kind"] for r in doc["regions"]]
    assert len(f.by_type("IfcWindow")) == sum(k in ("window", "curtain_wall_pane")
                                              for k in kinds)
    assert len(f.by_type("IfcDoor")) == kinds.count("door")
    assert len([c for c in f.by_type("IfcCovering") if c.ObjectType == "MIRROR"]) == \
        kinds.count("mirror")
    passages = [o for o in f.by_type("IfcOpeningElement") if not o.HasFillings]
    assert len(passages) == len(doc["openings"]) == len(scene.openings)
    # the unseen panes are not in the model
    tags = sorted(int(e.Tag) for c in ("IfcWindow", "IfcDoor", "IfcCovering")
                  for e in f.by_type(c))
    assert tags == sorted(r["id"] for r in doc["regions"])
    if key == "storefront":
        assert doc["unseen"]
    walls = sorted(s.label for s in scene.surfaces if ("wall" in s.label or s.label.startswith(
        "facade")) and not s.label.endswith("reveal"))
    assert sorted(w.Name for w in f.by_type("IfcWall")) == walls
    assert sorted(s.Name for s in f.by_type("IfcSlab")) == sorted(
        s.label for s in scene.surfaces if s.label in ("floor", "ceiling", "shop floor",
                                                       "corridor ceiling", "office floor",
                                                       "office ceiling"))
    # every window and glass door fills an opening that voids a wall
    for e in f.by_type("IfcWindow") + f.by_type("IfcDoor"):
        (fills,) = e.FillsVoids
        assert fills.RelatingOpeningElement.VoidsElements[0].RelatingBuildingElement.is_a(
            "IfcWall")


def _map(f: Any) -> tuple[np.ndarray, np.ndarray]:
    """The model's IfcMapConversion as (offset (3,), rotation (3, 3))."""
    (mc,) = f.by_type("IfcMapConversion")
    a = np.arctan2(mc.XAxisOrdinate, mc.XAxisAbscissa)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    return np.array([mc.Eastings, mc.Northings, mc.OrthogonalHeight]), rot


@pytest.mark.parametrize("key", ["office", "apartment", "office-grid"])
def test_each_pane_element_lies_on_its_truth_rectangle(folders: dict[str, Path], key: str):
    d = folders[key]
    f = ifcopenshell.open(str(d / "truth" / MODEL_FILE))
    offset, rot = _map(f)
    settings = ifc_geom.settings()
    settings.set(settings.USE_WORLD_COORDS, True)
    truth = {r["id"]: np.asarray(r["corners"]) for r in _regions(d)["regions"]}
    seen = 0
    for e in f.by_type("IfcWindow") + f.by_type("IfcDoor") + f.by_type("IfcCovering"):
        shape = ifc_geom.create_shape(settings, e)
        local = np.asarray(shape.geometry.verts, dtype=np.float64).reshape(-1, 3)
        world = local @ rot.T + offset
        corners = truth[int(e.Tag)]
        dist = np.linalg.norm(world[:, None] - corners[None], axis=2)
        # every corner has a vertex within 1 cm, and every vertex is within 1 cm of one
        # (the solid's faces stand half its 2 cm in front of and behind the pane)
        assert dist.min(axis=0).max() <= 0.01 + 1e-6, e.Name
        assert dist.min(axis=1).max() <= 0.01 + 1e-6, e.Name
        seen += 1
    assert seen == len(truth)
    if key == "office-grid":
        assert offset == pytest.approx(GRID) and np.degrees(np.arctan2(rot[1, 0], rot[0, 0])) \
            == pytest.approx(30.0)


@pytest.mark.parametrize("key", ["office-grid", "apartment"])
def test_model_truth_keeps_full_precision(folders: dict[str, Path], key: str):
    """The regions read back from the model through its map conversion are the truth
    rectangles to well under a millimetre at national-grid coordinates."""
    from glasscore.evaluation.ifc_truth import load_ifc_truth

    d = folders[key]
    truth = load_ifc_truth(d / "truth" / MODEL_FILE)
    assert truth.georeferenced
    want = [np.asarray(r["corners"]) for r in _regions(d)["regions"]]
    got = [r.rect.corners for r in truth.truth.regions if r.kind != "opening"]
    assert len(got) == len(want)
    # the open passages, an IfcOpeningElement each that nothing fills, are openings
    assert sum(r.kind == "opening" for r in truth.truth.regions) == len(
        _regions(d)["openings"])
    for w in want:
        best = min(np.linalg.norm(g[:, None] - w[None], axis=2).min(axis=0).max()
                   for g in got)
        assert best < 1e-5


def _score(out: Path, scan: Path, truth: Path, det: Path) -> dict[str, tuple[int, int, int]]:
    assert eval_main(["score", str(scan), "--truth", str(truth), "--detections", str(det),
                      "--out", str(out), "--no-plots"]) == 0
    doc = json.loads((out / "scores.json").read_text(encoding="utf-8"))
    (entry,) = doc["scenes"].values()
    return {k: (entry[k]["tp"], entry[k]["fp"], entry[k]["fn"]) for k in
            ("iou_0.5", "iou_0.25")}


def _scan(d: Path) -> Path:
    (scan,) = d.glob("*.laz")
    return scan


def _made_up_detections(d: Path, out: Path) -> Path:
    """Claims of every kind of outcome: a pane found, one shifted off its pane by 40 %
    of its width (FP and FN at IoU 0.5, TP at 0.25), one claim twice (a duplicate), a
    glass claim on each mirror and passage, one where nothing is."""
    doc = _regions(d)
    sim = json.loads((d / "scene.json").read_text(encoding="utf-8"))["simulation"]
    scanner = np.asarray(sim["scanner_world"])
    entries = []

    def claim(corners: np.ndarray, score: float) -> None:
        c = np.asarray(corners, dtype=np.float64)
        n = np.cross(c[1] - c[0], c[3] - c[0])
        if np.dot(scanner - c.mean(axis=0), n) < 0:
            c = c[[1, 0, 3, 2]]  # anticlockwise seen from the scanner
        entries.append(window_entry(len(entries) + 1, c.tolist(), score=score))

    glass = [np.asarray(r["corners"]) for r in doc["regions"] if KIND_CLASS[r["kind"]] == "glass"]
    for k, c in enumerate(glass):
        if k % 3 == 1:
            c = c + 0.4 * (c[1] - c[0])
        claim(c, 0.9 - 0.01 * k)
        if k == 0:
            claim(c, 0.5)
    for r in doc["regions"] + doc["openings"]:
        if KIND_CLASS[r["kind"]] != "glass":
            claim(np.asarray(r["corners"]), 0.6)
    claim(glass[0] + np.array([0.0, 0.0, 20.0]), 0.4)
    return write_detections(out, entries, scanner=tuple(float(x) for x in scanner))


@pytest.mark.parametrize("key", SCENES)
def test_made_up_claims_score_alike_against_model_and_regions(
        folders: dict[str, Path], key: str, tmp_path: Path):
    d = folders[key]
    det = _made_up_detections(d, tmp_path / "det")
    by_json = _score(tmp_path / "j", _scan(d), d / "truth", det)
    by_model = _score(tmp_path / "m", _scan(d), d / "truth" / MODEL_FILE, det)
    assert by_model == by_json
    tp, fp, fn = by_json["iou_0.5"]
    assert tp > 0 and fp > 0 and (fn > 0 or len(_regions(d)["regions"]) < 2)


@pytest.mark.slow
@pytest.mark.parametrize("key", DETECTED)
def test_detections_score_alike_against_model_and_regions(
        folders: dict[str, Path], key: str, tmp_path: Path):
    from glasscore.cli import main as detect_main

    d = folders[key]
    det = tmp_path / "det"
    assert detect_main(["detect", str(_scan(d)), "--out", str(det)]) == 0
    by_json = _score(tmp_path / "j", _scan(d), d / "truth", det)
    by_model = _score(tmp_path / "m", _scan(d), d / "truth" / MODEL_FILE, det)
    assert by_model == by_json
    assert by_json["iou_0.5"][0] > 0


def test_the_same_scene_gives_the_same_ids():
    scene = build_scene("corridor", seed=2)
    a, b = scene_ifc(scene), scene_ifc(scene)
    ids = [e.GlobalId for e in a.by_type("IfcRoot")]
    assert ids == [e.GlobalId for e in b.by_type("IfcRoot")]
    assert len(set(ids)) == len(ids)


def test_left_out_panes_are_not_written():
    scene = build_scene("office", seed=1)
    f = scene_ifc(scene, leave_out=[0])
    assert sorted(int(w.Tag) for w in f.by_type("IfcWindow")) == list(
        range(2, len(scene.panes) + 1))
    with pytest.raises(ParameterError, match=r"leave_out \[99\] are no pane indices"):
        scene_ifc(scene, leave_out=[99])


def test_an_opening_in_no_hole_is_one_clear_error():
    wall = Rect((3.0, 0.0, 1.5), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 4.0, 3.0, "plaster",
                "east wall")
    scene = Scene(name="box", scanner=(0.0, 0.0, 1.5), surfaces=(wall,), openings=(
        Opening((3.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 0.9, 2.0, "door"),))
    with pytest.raises(ParameterError, match="opening 'door' sits in no hole"):
        scene_ifc(scene)


def test_without_ifcopenshell_the_folder_is_written(tmp_path: Path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ifcopenshell.api", None)  # import raises ImportError
    scene = Scene.from_json(json.loads((Path(__file__).resolve().parents[2] / "evaluation"
                                        / "scenes" / "simple_room.json").read_text()))
    made = write_scene_folder(scene, tmp_path / "room", step_deg=2.0)
    assert "model" not in made.paths
    assert (tmp_path / "room" / "truth" / "regions.json").is_file()
    assert not (tmp_path / "room" / "truth" / MODEL_FILE).exists()


def test_an_existing_folder_gets_its_model(folders: dict[str, Path], tmp_path: Path,
                                           capsys):
    import shutil

    d = tmp_path / "store"
    shutil.copytree(folders["storefront"], d)
    (d / "truth" / MODEL_FILE).unlink()
    assert main([str(d)]) == 0
    again = ifcopenshell.open(str(d / "truth" / MODEL_FILE))
    first = ifcopenshell.open(str(folders["storefront"] / "truth" / MODEL_FILE))
    assert [e.GlobalId for e in again.by_type("IfcRoot")] == [
        e.GlobalId for e in first.by_type("IfcRoot")]
    capsys.readouterr()
    assert main([str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "scene file" in err[0]
    assert write_folder_model(d) == d / "truth" / MODEL_FILE


def test_the_sample_office_model_is_the_simulators():
    """``sample_data/office/truth/model.ifc`` (``sample_data/regenerate.sh``) is small,
    valid and what the simulator writes for the office's scene.json today."""
    from glasscore.evaluation.simulate import load_scene_json

    d = Path(__file__).resolve().parents[2] / "sample_data" / "office"
    path = d / "truth" / MODEL_FILE
    assert path.stat().st_size < 200_000
    assert validation_errors(path) == []
    bundled = ifcopenshell.open(str(path))
    made = scene_ifc(load_scene_json(d / "scene.json"))
    assert [(e.is_a(), e.GlobalId, e.Name) for e in bundled.by_type("IfcRoot")] == [
        (e.is_a(), e.GlobalId, e.Name) for e in made.by_type("IfcRoot")]


def test_the_walls_model_is_the_full_model_without_its_panes(tmp_path: Path, capsys):
    """``walls_ifc``: the same walls and slabs, no window, door or filled opening;
    ``--walls-only`` writes it as ``<scene>_walls.ifc`` into the folder."""
    import ifcopenshell.util.placement

    def placed(f: Any, cls: str) -> list[tuple[str, list[float]]]:
        return [(e.Name, np.round(ifcopenshell.util.placement.get_local_placement(
            e.ObjectPlacement), 9).ravel().tolist()) for e in f.by_type(cls)]

    scene = build_scene("corridor", seed=1)  # panes, a glass door and an open passage
    full, walls = scene_ifc(scene), walls_ifc(scene)
    for cls in ("IfcWall", "IfcSlab"):
        assert placed(walls, cls) == placed(full, cls) != []
    assert full.by_type("IfcWindow") and full.by_type("IfcDoor")
    assert not walls.by_type("IfcWindow") and not walls.by_type("IfcDoor")
    assert not walls.by_type("IfcRelFillsElement")
    # the open passage stays: a hole with nothing in it
    assert [o.Tag for o in walls.by_type("IfcOpeningElement")] == ["opening 1"]
    d = tmp_path / "corridor"
    d.mkdir()
    save_scene_json(scene, d / "scene.json")
    assert main(["--walls-only", str(d)]) == 0
    path = d / ("corridor" + WALLS_SUFFIX)
    assert capsys.readouterr().out.strip() == f"wrote {path}"
    assert validation_errors(path) == []
    assert not (d / "truth" / MODEL_FILE).exists()


def test_the_sample_office_walls_model_is_the_simulators():
    """``sample_data/office/office_walls.ifc`` (``sample_data/regenerate.sh``): small,
    valid, the office's four walls and two slabs and no window."""
    from glasscore.evaluation.simulate import load_scene_json

    d = Path(__file__).resolve().parents[2] / "sample_data" / "office"
    path = d / ("office" + WALLS_SUFFIX)
    assert path.stat().st_size < 50_000
    assert validation_errors(path) == []
    bundled = ifcopenshell.open(str(path))
    assert (len(bundled.by_type("IfcWall")), len(bundled.by_type("IfcSlab"))) == (4, 2)
    assert not bundled.by_type("IfcWindow") and not bundled.by_type("IfcOpeningElement")
    made = walls_ifc(load_scene_json(d / "scene.json"))
    assert [(e.is_a(), e.GlobalId, e.Name) for e in bundled.by_type("IfcRoot")] == [
        (e.is_a(), e.GlobalId, e.Name) for e in made.by_type("IfcRoot")]
