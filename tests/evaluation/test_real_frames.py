"""The real ring-lidar street frames against labels made by inspection
(``tests/data/realdata/lidar``; the frames live in ``../shared/realdata/lidar``, outside
the repo, and the tests skip without them).

The detector is far from good on them yet (docs/results.md, "Real ring-lidar frames"):
these tests hold what must already be true. The labels sit on the facades they name, a
frame whose pulses returned nothing (NaN rows, as an organized PCD keeps them) is
scored like any other, and the ray method runs from the frame's own origin.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import glasscore
from glasscore.cli import main as glasscore_main
from glasscore.evaluation.cli import main as eval_main
from glasscore.evaluation.matching import load_detections, score_scene
from glasscore.evaluation.truth import load_truth

ROOT = Path(__file__).resolve().parents[2]
LIDAR = ROOT.parent / "shared" / "realdata" / "lidar"
LABELS = ROOT / "tests" / "data" / "realdata" / "lidar"
LABELLED = sorted(p.name for p in LABELS.iterdir() if (p / "truth" / "regions.json").is_file())


def _frame(name: str) -> Path:
    path = LIDAR / f"{name}.pcd"
    if not path.is_file():
        pytest.skip(f"shared real data not found at {path}")
    return path


def test_the_six_ouster_frames_are_labelled():
    assert len(LABELLED) >= 6


@pytest.mark.parametrize("name", LABELLED)
def test_each_label_lies_on_its_facade(name: str):
    """Each labelled rectangle has returns on or just behind its plane inside it (glass,
    frames, the inside of a recess), and its wall around it: a label that missed its
    facade (fitted to a tree or an awning) has neither."""
    scan = glasscore.read_scan(_frame(name))
    truth = load_truth(LABELS / name / "truth", scan.points, scanner=scan.scanner, scene=name)
    pts = scan.points[np.all(np.isfinite(scan.points), axis=1)]
    assert len(truth.regions) >= 4
    for region in truth.regions:
        rect = region.rect
        u = rect.corners[1] - rect.corners[0]
        u /= np.linalg.norm(u)
        v = np.cross(rect.normal, u)
        rel = pts - rect.center
        du, dv, dn = rel @ u, rel @ v, rel @ rect.normal
        inside = (np.abs(du) <= rect.width_m / 2) & (np.abs(dv) <= rect.height_m / 2)
        around = ((np.abs(du) <= rect.width_m / 2 + 1.0) & (np.abs(dv) <= rect.height_m / 2 + 1.0)
                  & ~inside & (np.abs(dn) < 0.15))
        assert np.count_nonzero(inside & (dn < 0.3) & (dn > -3.0)) >= 3, region.label
        assert np.count_nonzero(around) >= 10, region.label


@pytest.mark.slow
@pytest.mark.parametrize("name", LABELLED)
def test_a_frame_is_detected_from_its_viewpoint_and_scored(name: str, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]):
    """The whole path a user takes: detect with no settings (the ray method, from the
    VIEWPOINT), then ``glasscore-eval score`` on the frame itself, NaN rows included
    (which once made the scorer's k-d tree fail: an internal error)."""
    frame = _frame(name)
    out = tmp_path / "det"
    assert glasscore_main(["detect", str(frame), "--out", str(out), "--no-progress"]) == 0
    doc = json.loads((out / "windows.json").read_text(encoding="utf-8"))
    assert doc["preset"] == "physics" and doc["scanner_info"]["source"] == "viewpoint"
    code = eval_main(["score", str(frame), "--truth", str(LABELS / name / "truth"),
                      "--detections", str(out), "--out", str(tmp_path / "score"),
                      "--no-plots"])
    assert code == 0, capsys.readouterr().err
    scores = json.loads((tmp_path / "score" / "scores.json").read_text(encoding="utf-8"))
    primary = scores["total"]["micro"]["iou_0.5"]
    n_labels = len(json.loads((LABELS / name / "truth" / "regions.json").read_text())["regions"])
    assert primary["tp"] + primary["fn"] == n_labels
    # the same score in process, from the same files
    scan = glasscore.read_scan(frame)
    truth = load_truth(LABELS / name / "truth", scan.points, scanner=scan.scanner, scene=name)
    score = score_scene(truth, load_detections(out, scene_points=scan.points))
    assert score.thresholds[0.5].tp == primary["tp"]
