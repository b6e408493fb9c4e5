"""Stress rows of a suite (`run_stress_rows`, `glasscore-eval suite --stress`)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from glasscore.evaluation.simulate import build_scene, write_scene_folder
from glasscore.evaluation.suite import load_suite_stresses, run_stress_rows, run_suite


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("suite_stress") / "scenes"
    write_scene_folder(build_scene("office", seed=1), root / "office_s1", step_deg=0.5,
                       physics="real-glass-tls", seed=1)
    return root


def test_every_stress_is_a_row_against_the_same_clean_scenes(scenes: Path, tmp_path: Path):
    dirs = [scenes / "office_s1"]
    clean = run_suite(dirs, ["physics"], tmp_path / "rep", plots=False)
    rows = run_stress_rows(dirs, ["dropout-10", "cut-signs"], ["physics"], tmp_path / "rep",
                           tmp_path / "stressed", clean=clean, plots=False)
    doc = json.loads((tmp_path / "rep" / "stresses.json").read_text(encoding="utf-8"))
    assert doc["rows"] == json.loads(json.dumps(rows))
    drop, signs = rows
    truth = sum(len(s.truth.regions) for s in clean["physics"])
    assert drop["stress"] == "dropout-10" and drop["scenes"] == 1
    assert drop["tp"] + drop["fn"] == truth
    assert drop["delta_f1"] == pytest.approx(drop["f1"] - drop["clean_f1"])
    assert drop["within"] == (drop["delta_f1"] >= -0.05)
    assert (tmp_path / "rep" / "stress" / "dropout-10" / "physics" / "scores.md").is_file()
    # a room has no shop sign to cut out: the row says so instead of failing the suite
    assert signs["scenes"] == 0 and "office_s1" in signs["refused"]
    md = (tmp_path / "rep" / "stresses.md").read_text(encoding="utf-8")
    assert "| physics | dropout-10 | 1 |" in md and "no scene takes it" in md
    # the stressed copy is reused while it is newer than its scene
    made = (tmp_path / "stressed" / "dropout-10" / "office_s1" / "scene.json").stat().st_mtime_ns
    run_stress_rows(dirs, ["dropout-10"], ["physics"], tmp_path / "rep2",
                    tmp_path / "stressed", clean=clean, plots=False)
    again = (tmp_path / "stressed" / "dropout-10" / "office_s1" / "scene.json").stat().st_mtime_ns
    assert again == made


def test_a_suite_file_names_known_stresses_only(tmp_path: Path):
    from glasscore.evaluation.suite import SuiteError

    good = tmp_path / "good.json"
    good.write_text(json.dumps({"format": "glasscore.suite/1", "stresses": ["thin-5cm"],
                                "scenes": []}), encoding="utf-8")
    assert load_suite_stresses(good) == ["thin-5cm"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "glasscore.suite/1", "stresses": ["rain"],
                               "scenes": []}), encoding="utf-8")
    with pytest.raises(SuiteError, match="unknown stresses"):
        load_suite_stresses(bad)


def test_the_shipped_suites_name_their_stress_rows():
    suites = Path(__file__).resolve().parents[2] / "evaluation" / "suites"
    assert "bursts-15" in load_suite_stresses(suites / "realistic.json")
    assert "cut-signs" in load_suite_stresses(suites / "facades.json")


def test_an_unknown_stress_is_refused_before_any_work(scenes: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]):
    from glasscore.evaluation.cli import main

    assert main(["suite", str(scenes), "--preset", "physics", "--stress", "rain",
                 "--out", str(tmp_path / "r")]) == 2
    assert "unknown stress" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_the_ring64_suite_is_single_frames_of_the_ring_lidar():
    """The held-out independent 64-ring simulation's counterpart: the ordinary layouts
    as single frames of the 64-ring pattern with the calibrated glass, not TLS scans."""
    from glasscore.evaluation.suite import load_suite

    suites = Path(__file__).resolve().parents[2] / "evaluation" / "suites"
    name, specs = load_suite(suites / "ring64.json")
    assert name == "ring64" and len(specs) == 11
    assert {s.layout for s in specs} == {"office", "hall", "corridor", "mirror_room",
                                         "apartment"}
    for s in specs:
        assert s.options.get("pattern") == "ring64" and s.step_deg == 0.6
        assert s.options.get("physics") == "real-glass-64"
