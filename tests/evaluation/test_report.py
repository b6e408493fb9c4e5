"""Reports: scores.json shape, Markdown/CSV tables, PR curve and truth overlays."""

from __future__ import annotations

import csv
import io
import json

import cv2
import numpy as np
import pytest

from glasscore.evaluation.matching import load_detections, score_scene
from glasscore.evaluation.report import (
    csv_text,
    markdown_table,
    overlay_image,
    overlay_scale,
    project_to_image,
    scores_document,
    write_report,
)
from tests.evaluation import evalkit


@pytest.fixture(scope="module")
def scored(tmp_path_factory):
    base = tmp_path_factory.mktemp("rep")
    pts, truth = evalkit.scene_with_truth(base)
    windows = [evalkit.window_entry(1, evalkit.truth_window(1), score=0.9),
               evalkit.window_entry(2, evalkit.truth_window(3), score=0.6)]  # on the mirror
    folder = evalkit.write_detections(base / "det", pts, windows)
    dets = load_detections(folder, scene_points=pts)
    return base, score_scene(truth, dets), dets


def test_project_to_image_follows_the_image_convention():
    s = np.array([10.0, 20.0, 1.0])
    px = project_to_image(s + [[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 1e-9]], s, 0.5)
    np.testing.assert_allclose(px[0], [360, 180])  # az 0, el 0
    np.testing.assert_allclose(px[1], [540, 180])  # az +90
    np.testing.assert_allclose(px[2][1], 0)  # el +90 -> row 0
    assert px[3][0] == pytest.approx(720, abs=1e-6)  # az +180 -> the right edge


def test_scores_document_shape(scored):
    _, s, _ = scored
    doc = scores_document([s])
    entry = doc["scenes"]["room"]
    for key in ("iou_0.5", "iou_0.25"):
        assert {"tp", "fp", "fn", "precision", "recall", "f1"} <= set(entry[key])
    assert {"points", "ap", "kind_accuracy"} <= set(entry)
    assert set(doc["total"]) == {"micro", "macro"}
    assert entry["iou_0.5"]["false_positives"][0]["reason"] == "mirror"
    json.dumps(doc)  # plain JSON


def test_markdown_and_csv(scored):
    _, s, _ = scored
    doc = scores_document([s])
    md = markdown_table(doc)
    lines = md.splitlines()
    assert lines[0].startswith("| scene | truth | det | TP | FP | FN |")
    assert lines[2].startswith("| room | 2 | 2 | 1 | 1 | 1 | 0.500 | 0.500 |")
    assert any("total (micro)" in ln for ln in lines)
    assert "detection 2 lies on mirror region 3" in md
    rows = list(csv.DictReader(io.StringIO(csv_text(doc))))
    assert [(r["scene"], r["iou"]) for r in rows][:2] == [("room", "0.5"), ("room", "0.25")]
    assert rows[0]["tp"] == "1" and rows[0]["fp"] == "1"


def test_overlay_draws_missed_truth_in_red(scored):
    _, s, dets = scored
    w, h = dets.image_size
    img = overlay_image(np.zeros((h, w, 3), np.uint8), s, dets)
    k = overlay_scale(w)
    assert img.shape[1] >= 1600 and img.shape[1:] == (k * w, 3)
    assert k * h < img.shape[0] < k * h + 60  # image + legend strip
    # the midpoint of window 2's (missed) bottom edge is red, window 1's (found) is blue
    for rid, colour in ((2, (0, 0, 255)), (1, (255, 96, 0))):
        c = evalkit.truth_window(rid)
        col, row = np.round(project_to_image(0.5 * (c[0] + c[1]), evalkit.SCANNER,
                                             dets.deg_per_px)[0] * k).astype(int)
        patch = img[row - 2:row + 3, col - 2:col + 3].reshape(-1, 3)
        assert any(tuple(int(x) for x in p) == colour for p in patch), (rid, patch)


def test_overlay_labels_never_overlap():
    from glasscore.evaluation.report import _Labels

    img = np.zeros((200, 400, 3), np.uint8)
    labels = _Labels(img, 0.45, 1)
    for text in ("T1 found", "T2 found", "D1 0.93", "D2 0.88 FP opening"):
        labels.put(text, 50, 60, (255, 255, 255))  # all asked for the same spot
    boxes = labels.boxes
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3])


def test_write_report_files(scored):
    base, s, dets = scored
    out = base / "report"
    paths = write_report([s], out, detections={"room": dets})
    for name in ("scores.json", "scores.csv", "scores.md", "pr_curve.png", "overlays/room.png"):
        assert (out / name).is_file(), name
    assert paths["overlay:room"] == out / "overlays" / "room.png"
    img = cv2.imread(str(out / "overlays" / "room.png"))
    k = overlay_scale(dets.image_size[0])
    assert img.shape[1] == k * dets.image_size[0] and img.shape[0] > k * dets.image_size[1]
    assert not list(out.glob(".*.tmp"))
