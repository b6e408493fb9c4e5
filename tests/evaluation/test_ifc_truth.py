"""``glasscore-eval score --truth MODEL.ifc``: a model's windows scored as truth give the
counts an equivalent regions.json gives, and the report lists what the scan and the model
each lack."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from glasscore.evaluation.cli import main
from glasscore.evaluation.ifc_truth import load_ifc_truth
from tests.glasscore.ifc_models import (
    EXISTING,
    NEW,
    UNSEEN,
    build_model,
    window_entry,
    write_detections,
)

pytest.importorskip("ifcopenshell")

GRID = (85000.0, 445000.0, 2.0)


def _scan(path: Path, *, shift: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Path:
    """A few points on the two walls' room faces (the score command needs the scan)."""
    rng = np.random.default_rng(0)
    a = np.column_stack([rng.uniform(0, 6, 200), np.zeros(200), rng.uniform(0, 3, 200)])
    b = np.column_stack([np.full(200, 8.0), rng.uniform(0, 6, 200), rng.uniform(0, 3, 200)])
    np.savetxt(path, np.vstack([a, b]) + np.asarray(shift), fmt="%.4f")
    return path


def _regions_json(truth_dir: Path) -> Path:
    """The model's two windows as hand-given rectangles: each its pane in the wall's
    middle (0.1 m behind the room face), the size of the model's window."""
    truth_dir.mkdir()
    regions = []
    for rid, (pane, depth) in enumerate([(EXISTING, [0.0, 0.1, 0.0]),
                                         (UNSEEN, [0.1, 0.0, 0.0])], start=1):
        regions.append({"id": rid, "kind": "window",
                        "corners": (np.asarray(pane) + depth).tolist()})
    (truth_dir / "regions.json").write_text(json.dumps(
        {"format": "glasscore.regions/1", "scene": "scan", "regions": regions}),
        encoding="utf-8")
    return truth_dir


def _score(tmp_path: Path, name: str, *args: str) -> dict[str, Any]:
    out = tmp_path / name
    assert main(["score", *args, "--out", str(out), "--no-plots"]) == 0
    return json.loads((out / "scores.json").read_text(encoding="utf-8"))


def _counts(doc: dict[str, Any]) -> tuple[int, int, int]:
    (entry,) = doc["scenes"].values()
    s = entry["iou_0.5"]
    return s["tp"], s["fp"], s["fn"]


@pytest.fixture
def scene(tmp_path: Path) -> tuple[Path, Path, Path]:
    model = build_model(tmp_path / "model.ifc", unseen=True)
    det = write_detections(tmp_path / "out", [window_entry(1, EXISTING, score=0.9),
                                              window_entry(2, NEW, score=0.8)])
    return _scan(tmp_path / "scan.xyz"), model, det


def test_model_truth_scores_as_regions_json(scene, tmp_path: Path):
    scan, model, det = scene
    by_model = _score(tmp_path, "m", str(scan), "--truth", str(model), "--detections",
                      str(det))
    by_json = _score(tmp_path, "j", str(scan), "--truth", str(_regions_json(tmp_path / "t")),
                     "--detections", str(det))
    assert _counts(by_model) == _counts(by_json) == (1, 1, 1)


def test_the_report_lists_what_each_side_lacks(scene, tmp_path: Path, capsys):
    scan, model, det = scene
    assert main(["score", str(scan), "--truth", str(model), "--detections", str(det),
                 "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    text = capsys.readouterr().out
    scan_only = text.split("In the scan, not in the model")[1].split("In the model")[0]
    model_only = text.split("In the model, not in the scan")[1]
    assert "detection 2 " in scan_only and "detection 1 " not in scan_only
    assert "'Window B2'" in model_only and "'Window A1'" not in model_only
    # the distance to the nearest model window: detection 2's centre (8, 2.5, 1.6) to
    # Window B2's (8.1, 5, 1.5)
    d = np.linalg.norm(np.array([8.0, 2.5, 1.6]) - [8.1, 5.0, 1.5])
    assert f"at {d:.2f} m" in scan_only
    assert "## Scan versus model" in (tmp_path / "r" / "scores.md").read_text(encoding="utf-8")


def test_regions_come_back_to_grid_coordinates(tmp_path: Path):
    model = build_model(tmp_path / "model.ifc", offset=GRID, unseen=True, millimetres=True)
    truth = load_ifc_truth(model, scanner=np.asarray([4.0, -3.0, 1.5]) + GRID)
    by_name = {r.id: r for r in truth.truth.regions}
    a1 = next(r for r in by_name.values() if "Window A1" in truth.elements[r.id])
    want = np.asarray(EXISTING) + [0.0, 0.1, 0.0] + GRID
    d = np.linalg.norm(a1.rect.corners[:, None] - want[None], axis=2)
    assert d.min(axis=0).max() < 1e-6
    assert a1.rect.normal == pytest.approx([0.0, -1.0, 0.0])  # towards the scanner
    assert a1.kind == "window" and truth.georeferenced


def test_grid_detections_score_against_a_georeferenced_model(tmp_path: Path):
    model = build_model(tmp_path / "model.ifc", offset=GRID, unseen=True)
    det = write_detections(tmp_path / "out", [window_entry(1, EXISTING, shift=GRID),
                                              window_entry(2, NEW, shift=GRID)],
                           scanner=tuple(np.asarray([4.0, -3.0, 1.5]) + GRID))
    scan = _scan(tmp_path / "scan.xyz", shift=GRID)
    doc = _score(tmp_path, "m", str(scan), "--truth", str(model), "--detections", str(det))
    assert _counts(doc) == (1, 1, 1)


def test_a_model_that_is_no_ifc_is_one_error_line(scene, tmp_path: Path, capsys):
    scan, _, det = scene
    bad = tmp_path / "bad.ifc"
    bad.write_text("not a model\n", encoding="utf-8")
    assert main(["score", str(scan), "--truth", str(bad), "--detections", str(det),
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "cannot read as IFC" in err[0]
    assert not (tmp_path / "r").exists()
