"""Matching rules and metrics, on hand-built truth and hand-written detections."""

from __future__ import annotations

import numpy as np
import pytest

from glasscore.evaluation.matching import (
    Detection,
    DetectionsError,
    DetectionSet,
    aggregate_scores,
    average_precision,
    clip_polygon,
    convex_iou,
    load_detections,
    normal_angle_deg,
    polygon_area,
    rect_iou,
    score_scene,
)
from glasscore.evaluation.truth import PlaneRect
from tests.evaluation import evalkit


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    base = tmp_path_factory.mktemp("room")
    pts, truth = evalkit.scene_with_truth(base)
    return base, pts, truth


def _score(room, windows, labels=None, name="det"):
    base, pts, truth = room
    folder = evalkit.write_detections(base / name, pts, windows, labels=labels)
    return score_scene(truth, load_detections(folder, scene_points=pts))


def _rotated_about_vertical(corners, deg):
    c = corners.mean(axis=0)
    a = np.radians(deg)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    return (corners - c) @ rot.T + c


# --------------------------------------------------------------------------- geometry


def test_shoelace_and_clip():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert polygon_area(square) == pytest.approx(1.0)
    tri = clip_polygon(square, [[0.5, -1], [3, -1], [0.5, 3]])  # half-plane x >= 0.5, ccw
    assert polygon_area(tri) == pytest.approx(0.5)
    assert convex_iou(square, square + 5) == 0.0
    assert convex_iou(square, square[::-1]) == pytest.approx(1.0)  # vertex order is free


def test_half_width_shift_gives_one_third():
    truth = PlaneRect.from_extent([4.0, 0.0, 1.5], [-1.0, 0.0, 0.0], width_m=1.2, height_m=1.5)
    u = np.array([0.0, -1.0, 0.0])  # the truth's horizontal in-plane axis
    shifted = truth.corners + 0.6 * u
    # overlap 0.6 x 1.5 = 0.9; union 1.8 + 1.8 - 0.9 = 2.7; IoU = 1/3
    assert rect_iou(shifted, truth) == pytest.approx(1 / 3, abs=1e-9)
    assert rect_iou(truth.corners, truth) == pytest.approx(1.0)
    # an offset along the normal does not change the in-plane IoU
    assert rect_iou(shifted + [0.2, 0, 0], truth) == pytest.approx(1 / 3, abs=1e-9)


def test_normal_angle_is_sign_insensitive():
    assert normal_angle_deg([1, 0, 0], [-1, 0, 0]) == pytest.approx(0.0)
    assert normal_angle_deg([1, 0, 0], [0, 1, 0]) == pytest.approx(90.0)


# --------------------------------------------------------------------------- matching


def test_truth_as_detections_scores_one_everywhere(room):
    windows, labels = evalkit.perfect_windows_and_labels(room[1])
    windows.append(evalkit.window_entry(3, evalkit.truth_window(3), score=0.5, kind="mirror"))
    s = _score(room, windows, labels, "perfect")
    doc = s.to_json()
    for key in ("iou_0.5", "iou_0.25"):
        assert (doc[key]["tp"], doc[key]["fp"], doc[key]["fn"]) == (2, 0, 0)
        assert doc[key]["precision"] == doc[key]["recall"] == doc[key]["f1"] == 1.0
        assert doc[key]["ap"] == 1.0
    assert doc["points"]["precision"] == doc["points"]["recall"] == 1.0
    assert doc["ap"] == 1.0
    assert doc["kind_accuracy"] == 1.0  # the mirror detection is of kind mirror: correct
    assert doc["other_detections"][0]["region_id"] == 3
    total = aggregate_scores([s])
    assert total["micro"]["iou_0.5"]["f1"] == total["macro"]["iou_0.5"]["f1"] == 1.0


def test_half_shifted_detection_matches_only_at_quarter_iou(room):
    u = np.array([0.0, -1.0, 0.0])
    shifted = evalkit.truth_window(1) + 0.6 * u
    s = _score(room, [evalkit.window_entry(1, shifted, score=0.8)], name="shift")
    t5, t25 = s.thresholds[0.5], s.thresholds[0.25]
    assert (t5.tp, t5.fp, t5.fn) == (0, 1, 2)
    assert (t25.tp, t25.fp, t25.fn) == (1, 0, 1)
    assert t25.matches[0].iou == pytest.approx(1 / 3, abs=1e-6)
    assert t5.false_positives[0].reason == "no_match"


def test_duplicates_count_one_tp_rest_fp(room):
    w = evalkit.truth_window(1)
    windows = [evalkit.window_entry(i, w + [0, 0.01 * i, 0], score=0.9 - 0.1 * i)
               for i in (1, 2, 3)]
    s = _score(room, windows, name="dups")
    t = s.thresholds[0.5]
    assert (t.tp, t.fp, t.fn) == (1, 2, 1)
    assert t.matches[0].detection_id == 1  # the highest score wins
    assert {f.reason for f in t.false_positives} == {"duplicate"}
    assert t.precision == pytest.approx(1 / 3)
    assert t.recall == pytest.approx(1 / 2)


def test_detection_on_mirror_is_a_listed_false_positive(room):
    windows = [evalkit.window_entry(1, evalkit.truth_window(1), score=0.9),
               evalkit.window_entry(2, evalkit.truth_window(3), score=0.7)]
    s = _score(room, windows, name="mirror")
    t = s.thresholds[0.5]
    assert (t.tp, t.fp, t.fn) == (1, 1, 1)
    (fp,) = t.false_positives
    assert (fp.detection_id, fp.reason, fp.region_id, fp.region_kind) == (2, "mirror", 3, "mirror")
    assert fp.iou == pytest.approx(1.0)
    assert s.to_json()["iou_0.5"]["false_positives"][0]["reason"] == "mirror"
    assert s.kind_accuracy == pytest.approx(0.5)  # glass claimed on the mirror is wrong


def test_detection_on_opening_is_a_false_positive(room):
    oid, _, c, n, w, h = evalkit.OPENING
    s = _score(room, [evalkit.window_entry(1, evalkit.rect_corners(c, n, w, h), score=0.6)],
               name="opening")
    (fp,) = s.thresholds[0.5].false_positives
    assert (fp.reason, fp.region_id) == ("opening", oid)


def test_normal_off_by_40_degrees_does_not_match(room):
    w = evalkit.truth_window(1)
    off40 = _rotated_about_vertical(w, 40.0)
    off20 = _rotated_about_vertical(w, 20.0)
    # projected into the truth plane the 40-degree quad still overlaps by cos(40) = 0.77:
    assert rect_iou(off40, room[2].regions[0].rect) > 0.7
    s40 = _score(room, [evalkit.window_entry(1, off40, score=0.9)], name="off40")
    s20 = _score(room, [evalkit.window_entry(1, off20, score=0.9)], name="off20")
    assert s40.thresholds[0.25].tp == 0
    assert s40.thresholds[0.25].false_positives[0].reason == "no_match"
    assert s20.thresholds[0.5].tp == 1


def test_centre_too_far_from_plane_does_not_match(room):
    w = evalkit.truth_window(1) + [0.5, 0, 0]  # 0.5 m behind the pane
    s = _score(room, [evalkit.window_entry(1, w, score=0.9)], name="far")
    assert s.thresholds[0.25].tp == 0


def test_non_glass_kinds_are_not_claims(room):
    windows = [evalkit.window_entry(1, evalkit.truth_window(1), score=0.9, kind="opening")]
    s = _score(room, windows, name="kinds")
    t = s.thresholds[0.5]
    assert (t.tp, t.fp, t.fn) == (0, 0, 2)
    assert t.precision == 0.0  # no claims, but truth exists
    assert s.kind_accuracy == 0.0  # an opening reported on a window
    assert s.to_json()["other_detections"][0]["kind"] == "opening"


def test_point_level_precision_recall(room):
    _, pts, _ = room
    cut = evalkit.region_masks(pts)
    labels = np.zeros(len(pts), np.int32)
    labels[cut[1]] = 1  # window 1 fully
    labels[cut[3]] = 1  # ... and the mirror's points
    windows = [evalkit.window_entry(1, evalkit.truth_window(1), score=0.9),
               evalkit.window_entry(2, evalkit.truth_window(2), score=0.8, kind="mirror")]
    labels[cut[2]] = 2  # a non-glass window's points do not count
    s = _score(room, windows, labels, name="points")
    n1, n2, n3 = cut[1].sum(), cut[2].sum(), cut[3].sum()
    assert (s.points.tp, s.points.fp, s.points.fn) == (n1, n3, n2)
    assert s.points.precision == pytest.approx(n1 / (n1 + n3))
    assert s.points.recall == pytest.approx(n1 / (n1 + n2))


def test_empty_conventions():
    truth_scene = DetectionSet(detections=[])
    from glasscore.evaluation.truth import SceneTruth

    empty_truth = SceneTruth(scene="empty", regions=[], n_scene_points=0)
    s = score_scene(empty_truth, truth_scene)
    t = s.thresholds[0.5]
    assert (t.precision, t.recall, t.f1, t.ap) == (1.0, 1.0, 1.0, 1.0)
    assert s.kind_accuracy is None and s.points is None
    det = Detection(id=1, kind="glass", score=0.5, corners=evalkit.truth_window(1),
                    center=evalkit.truth_window(1).mean(0), normal=np.array([-1.0, 0, 0]))
    s2 = score_scene(empty_truth, DetectionSet(detections=[det]))
    assert (s2.thresholds[0.5].precision, s2.thresholds[0.5].recall, s2.ap) == (0.0, 1.0, 0.0)


def test_labels_from_another_scan_are_refused(room):
    base, pts, _ = room
    folder = evalkit.write_detections(base / "wrong", pts[:-10], [])
    with pytest.raises(DetectionsError, match="another scan"):
        load_detections(folder, scene_points=pts)
    with pytest.raises(DetectionsError, match=r"no windows\.json"):
        load_detections(base / "room", scene_points=pts)


# --------------------------------------------------------------------------- AP


def test_average_precision_hand_computed():
    # ranking TP, FP, TP, FP, TP with 4 truth regions:
    # precision 1, 1/2, 2/3, 1/2, 3/5; recall 1/4, 1/4, 1/2, 1/2, 3/4
    # envelope 1, 2/3, 2/3, 3/5, 3/5 -> AP = 1/4 * 1 + 1/4 * 2/3 + 1/4 * 3/5 = 0.5667
    ranked = [0.9, 0.8, 0.7, 0.6, 0.5]
    assert average_precision(ranked, [True, False, True, False, True], 4) == pytest.approx(
        0.25 * 1 + 0.25 * 2 / 3 + 0.25 * 3 / 5)
    # given unsorted: by score the ranking is T, T, F, T, F (precision 1, 1, 2/3, 3/4,
    # 3/5; recall 1/4, 1/2, 1/2, 3/4, 3/4) -> AP = 1/4 + 1/4 + 1/4 * 3/4 = 0.6875
    scores = [0.5, 0.9, 0.3, 0.7, 0.8]
    is_tp = [True, True, False, False, True]
    assert average_precision(scores, is_tp, 4) == pytest.approx(0.6875)
    # where the envelope matters: T, F, F, T, T with 3 truth regions has precision
    # 1, 1/2, 1/3, 1/2, 3/5; at the 2nd hit the envelope lifts 1/2 to 3/5:
    # AP = 1/3 * (1 + 3/5 + 3/5) = 0.7333 (without the envelope it would be 0.7)
    assert average_precision(ranked, [True, False, False, True, True], 3) == pytest.approx(
        (1 + 0.6 + 0.6) / 3)
    assert average_precision([], [], 3) == 0.0
    assert average_precision([], [], 0) == 1.0
    assert average_precision([0.3], [False], 0) == 0.0


def test_micro_and_macro_totals(room):
    perfect = _score(room, evalkit.perfect_windows_and_labels(room[1])[0], name="p2")
    half = _score(room, [evalkit.window_entry(1, evalkit.truth_window(1), score=0.9),
                         evalkit.window_entry(2, evalkit.truth_window(3), score=0.8)],
                  name="h2")
    object.__setattr__(half, "scene", "other")
    total = aggregate_scores([perfect, half])
    micro = total["micro"]["iou_0.5"]
    assert (micro["tp"], micro["fp"], micro["fn"]) == (3, 1, 1)
    assert micro["precision"] == pytest.approx(0.75)
    assert total["macro"]["iou_0.5"]["precision"] == pytest.approx((1.0 + 0.5) / 2)
    assert total["macro"]["iou_0.5"]["recall"] == pytest.approx((1.0 + 0.5) / 2)


# --------------------------------------------------------------------------- unseen windows

#: A window of the scene that the truth lists as unseen (too few points to cut), on the
#: wall at x = 4 beside the two truth windows; and an unseen mirror on the wall y = 3.
UNSEEN_WINDOW = ([4.0, -2.2, 1.5], [-1.0, 0.0, 0.0], 0.8, 1.2)
UNSEEN_MIRROR = ([-0.5, 3.0, 1.5], [0.0, -1.0, 0.0], 0.8, 0.8)


@pytest.fixture(scope="module")
def room_with_unseen(tmp_path_factory):
    import json

    from glasscore.evaluation.truth import load_truth

    base = tmp_path_factory.mktemp("room_unseen")
    _, pts = evalkit.write_scene(base / "room")
    rj = base / "room" / "truth" / "regions.json"
    doc = json.loads(rj.read_text(encoding="utf-8"))
    doc["unseen"] = [
        {"id": 10 + i, "kind": kind, "corners": evalkit.rect_corners(c, n, w, h).tolist(),
         "normal": n, "n_points": 3}
        for i, (kind, (c, n, w, h)) in enumerate((("window", UNSEEN_WINDOW),
                                                 ("mirror", UNSEEN_MIRROR)))]
    rj.write_text(json.dumps(doc), encoding="utf-8")
    return base, pts, load_truth(base / "room" / "truth", pts, scanner=evalkit.SCANNER)


def test_a_claim_on_an_unseen_window_counts_neither_way(room_with_unseen):
    _, _, truth = room_with_unseen
    assert [(u.id, u.kind) for u in truth.unseen] == [(10, "window"), (11, "mirror")]
    assert len(truth.glass_regions) == 2  # unseen windows are no truth to find
    c, n, w, h = UNSEEN_WINDOW
    windows = [evalkit.window_entry(1, evalkit.truth_window(1), score=0.9),
               evalkit.window_entry(2, evalkit.rect_corners(c, n, w, h), score=0.95),
               # half of it off the unseen window: IoU 1/3, a false positive at 0.5 only
               evalkit.window_entry(3, evalkit.rect_corners(np.add(c, [0, 0, 1.2 / 2]), n, w,
                                                            h), score=0.8)]
    s = _score(room_with_unseen, windows, name="unseen")
    t = s.thresholds[0.5]
    assert (t.tp, t.fp, t.fn) == (1, 1, 1)
    assert t.unseen_claims == [2]
    assert [f.detection_id for f in t.false_positives] == [3]
    assert [tp for _, tp in t.ranking] == [True, False]  # claim 2 is left out of the AP
    assert t.ap == pytest.approx(0.5)
    q = s.thresholds[0.25]
    assert (q.tp, q.fp, q.unseen_claims) == (1, 0, [2, 3])
    assert s.to_json()["iou_0.5"]["unseen"] == [2]
    total = aggregate_scores([s])["micro"]["iou_0.5"]
    assert (total["fp"], total["unseen"]) == (1, 1)


def test_a_claim_on_an_unseen_mirror_is_still_false(room_with_unseen):
    c, n, w, h = UNSEEN_MIRROR
    s = _score(room_with_unseen, [evalkit.window_entry(1, evalkit.rect_corners(c, n, w, h),
                                                       score=0.9)], name="unseen_mirror")
    t = s.thresholds[0.5]
    assert (t.tp, t.fp, t.unseen_claims) == (0, 1, [])
    assert t.false_positives[0].reason == "no_match"


def test_an_unseen_entry_without_corners_is_refused(tmp_path):
    import json

    from glasscore.evaluation.truth import TruthError, load_truth

    _, pts = evalkit.write_scene(tmp_path / "room")
    rj = tmp_path / "room" / "truth" / "regions.json"
    doc = json.loads(rj.read_text(encoding="utf-8"))
    doc["unseen"] = [{"id": 10, "kind": "window"}]
    rj.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(TruthError, match="unseen region must be a JSON object with 'corners'"):
        load_truth(tmp_path / "room" / "truth", pts)
