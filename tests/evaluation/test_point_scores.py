"""Point-level glass and ghost scores against ``truth/points.npz``, the mirrors and
passages reported as glass, and the committed realistic suite."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

from glasscore.errors import GlassError
from glasscore.evaluation.matching import load_detections, score_scene
from glasscore.evaluation.report import (
    GHOST_POINT_KIND,
    GLASS_POINT_KIND,
    as_glass,
    csv_text,
    markdown_table,
    point_kind_scores,
    scores_document,
)
from glasscore.evaluation.simulate import (
    PHYSICS_PRESETS,
    SCAN_PATTERNS,
    ReturnKind,
    build_scene,
)
from glasscore.evaluation.suite import load_suite, regenerate_scenes
from glasscore.evaluation.truth import load_truth
from tests.evaluation import evalkit

SUITES = Path(__file__).parents[2] / "evaluation" / "suites"

# A tiny scene: ten points, their truth kinds, a glass labelling and ghost flags.
KIND = np.array([0, 2, 2, 2, 3, 3, 1, 0, 4, 2], dtype=np.uint8)
GLASS = np.array([0, 1, 1, 0, 0, 0, 1, 0, 0, 1], dtype=bool)  # tp 1,2,9; fp 6; fn 3
GHOST = np.array([0, 0, 0, 0, 1, 0, 0, 1, 0, 0], dtype=bool)  # tp 4; fp 7; fn 5


def test_truth_codes_are_the_simulators():
    assert GLASS_POINT_KIND == ReturnKind.PANE
    assert GHOST_POINT_KIND == ReturnKind.REFLECTED


def test_point_kind_scores_by_hand():
    got = point_kind_scores(KIND, GLASS, GHOST)
    g, h = got["glass_points"], got["ghost_points"]
    assert (g["tp"], g["fp"], g["fn"], g["n_truth"], g["n_predicted"]) == (3, 1, 1, 4, 4)
    assert g["precision"] == pytest.approx(0.75) and g["recall"] == pytest.approx(0.75)
    assert g["f1"] == pytest.approx(0.75)
    assert (h["tp"], h["fp"], h["fn"], h["n_truth"], h["n_predicted"]) == (1, 1, 1, 2, 2)
    assert h["precision"] == h["recall"] == h["f1"] == pytest.approx(0.5)


def test_point_kind_scores_can_fail():
    perfect = point_kind_scores(KIND, KIND == 2, KIND == 3)
    assert perfect["glass_points"]["f1"] == perfect["ghost_points"]["f1"] == 1.0
    # the kinds swapped: not a single point right
    swapped = point_kind_scores(KIND, KIND == 3, KIND == 2)
    for key in ("glass_points", "ghost_points"):
        assert swapped[key]["tp"] == 0 and swapped[key]["f1"] == 0.0
    # labelling everything: recall 1, precision the truth's share
    everything = point_kind_scores(KIND, np.ones(10, bool), np.ones(10, bool))
    assert everything["glass_points"]["recall"] == 1.0
    assert everything["glass_points"]["precision"] == pytest.approx(0.4)
    # nothing found where there is truth: precision and recall 0
    nothing = point_kind_scores(KIND, np.zeros(10, bool), np.zeros(10, bool))
    assert nothing["ghost_points"]["precision"] == 0.0 == nothing["ghost_points"]["recall"]


def test_a_preset_without_ghosts_is_undefined_not_zero():
    h = point_kind_scores(KIND, GLASS, None)["ghost_points"]
    assert h["tp"] is None and h["precision"] is None and h["f1"] is None
    assert h["n_truth"] == 2 and h["n_predicted"] is None
    with pytest.raises(GlassError, match="9 predicted flags for 10"):
        point_kind_scores(KIND, GLASS[:-1], None)


# ------------------------------------------------------------------ in the reports


@pytest.fixture(scope="module")
def two_scenes(tmp_path_factory):
    """The evalkit room twice (``room``, ``room2``), with a glass claim on region 1, one
    on the mirror (3) and one on the opening (9); point kinds: the panes' own points are
    pane returns, the points 1.5 m behind the panes are reflections."""
    base = tmp_path_factory.mktemp("pk")
    _, pts = evalkit.write_scene(base / "room")
    on_pane = evalkit.region_point_masks(pts)
    kind = np.zeros(len(pts), np.uint8)
    kind[on_pane[1] | on_pane[2]] = GLASS_POINT_KIND
    behind = np.zeros(len(pts), bool)
    for rid in (1, 2):
        _, _, c, n, w, h = next(r for r in evalkit.REGIONS if r[0] == rid)
        behind |= evalkit._in_rect(pts, np.asarray(c) + [1.5, 0, 0], n, w, h, slab=0.05)
    kind[behind] = GHOST_POINT_KIND
    labels = np.where(on_pane[1], 1, 0).astype(np.int32)  # window 1 labels its pane only
    oc, on, ow, oh = evalkit.OPENING[2:]
    windows = [evalkit.window_entry(1, evalkit.truth_window(1), score=0.9),
               evalkit.window_entry(2, evalkit.truth_window(3), score=0.6),
               evalkit.window_entry(3, evalkit.rect_corners(oc, on, ow, oh), score=0.5)]
    dets = load_detections(evalkit.write_detections(base / "det", pts, windows, labels=labels),
                           scene_points=pts)
    scores, kinds = [], {}
    for name, ghost in (("room", behind), ("room2", None)):
        truth = load_truth(base / "room" / "truth", pts, scanner=evalkit.SCANNER, scene=name)
        scores.append(score_scene(truth, dets))
        kinds[name] = point_kind_scores(kind, dets.detected_point_mask(len(pts)), ghost)
    return scores, kinds, int(on_pane[1].sum()), int(on_pane[2].sum()), int(behind.sum())


def test_scores_document_has_point_kinds_and_totals(two_scenes):
    scores, kinds, n1, n2, n_behind = two_scenes
    doc = scores_document(scores, point_kinds=kinds)
    g = doc["scenes"]["room"]["glass_points"]
    assert (g["tp"], g["fp"], g["fn"]) == (n1, 0, n2)  # window 2 was not found
    assert doc["scenes"]["room"]["ghost_points"]["f1"] == 1.0
    assert doc["scenes"]["room2"]["ghost_points"]["f1"] is None
    micro, macro = doc["total"]["micro"], doc["total"]["macro"]
    assert (micro["glass_points"]["tp"], micro["glass_points"]["fn"]) == (2 * n1, 2 * n2)
    assert micro["glass_points"]["recall"] == pytest.approx(n1 / (n1 + n2), abs=1e-6)
    # ghosts: only the scene whose preset flags them counts; the truth of both is listed
    assert micro["ghost_points"]["tp"] == n_behind and micro["ghost_points"]["n_scenes"] == 1
    assert micro["ghost_points"]["n_truth"] == 2 * n_behind
    assert macro["glass_points"]["recall"] == pytest.approx(n1 / (n1 + n2), abs=1e-6)
    json.dumps(doc)
    md = markdown_table(doc)
    assert "Point level against truth/points.npz" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| room2 |") and "–" in ln)
    assert row.split("|")[-2].strip() == "–"  # room2's ghost F1
    rows = list(csv.DictReader(io.StringIO(csv_text(doc))))
    assert rows[0]["glass_tp"] == str(n1) and rows[0]["ghost_f1"] == "1.0"


def test_mirrors_and_openings_reported_as_glass(two_scenes):
    scores, kinds, *_ = two_scenes
    assert as_glass(scores[0]) == {"iou": 0.25, "mirrors": [3], "openings": [9]}
    doc = scores_document(scores, point_kinds=kinds)
    ag = doc["total"]["micro"]["as_glass"]
    assert (ag["mirrors"], ag["n_mirrors"], ag["openings"], ag["n_openings"]) == (2, 2, 2, 2)
    assert "mirrors 2 of 2, passages (openings) 2 of 2" in markdown_table(doc)


def test_without_point_truth_the_report_is_as_before(two_scenes):
    scores, *_ = two_scenes
    doc = scores_document(scores)
    for entry in [*doc["scenes"].values(), doc["total"]["micro"], doc["total"]["macro"]]:
        assert "glass_points" not in entry and "ghost_points" not in entry
    assert "Point level" not in markdown_table(doc)
    header = csv_text(doc).splitlines()[0]
    assert header == ("scene,iou,tp,fp,fn,precision,recall,f1,ap,point_precision,"
                      "point_recall,point_f1,kind_accuracy")


# ------------------------------------------------------------------ the suites


def test_realistic_suite_definition():
    name, specs = load_suite(SUITES / "realistic.json")
    assert name == "realistic"
    # The calibrated glass everywhere: the ring lidar's own noise on its frames, a
    # terrestrial scanner's on TLS scans.
    assert all(s.options.get("physics") == ("real-glass-64"
                                            if s.options.get("pattern") == "ring64"
                                            else "real-glass-tls") for s in specs)
    assert all(s.options.get("physics") in PHYSICS_PRESETS
               and s.options.get("pattern", "tls") in SCAN_PATTERNS for s in specs)
    by: dict[str, list] = {}
    for s in specs:
        by.setdefault(s.layout, []).append(s)
    assert set(by) == {"glass_corridor", "storefront", "apartment", "office", "hall",
                       "corridor", "mirror_room"}
    ring = [s for s in by["glass_corridor"] if s.options.get("pattern") == "ring64"]
    tls = [s for s in by["glass_corridor"] if s.options.get("pattern", "tls") == "tls"]
    assert len(ring) >= 3 and len({s.seed for s in ring}) == len(ring)
    assert all(s.step_deg == pytest.approx(0.6) for s in ring) and tls
    for layout in ("storefront", "apartment"):
        assert 2 <= len(by[layout]) <= 3
        assert all(s.step_deg == pytest.approx(0.2) and "pattern" not in s.options
                   for s in by[layout])
    for layout in ("office", "hall", "corridor", "mirror_room"):
        assert 1 <= len(by[layout]) <= 2
    for s in specs:
        build_scene(s.layout, seed=s.seed, origin=s.origin, rotation_deg=s.rotation_deg or 0.0)


def test_default_suite_stays_legacy():
    _, specs = load_suite(SUITES / "default.json")
    assert {s.layout for s in specs} == {"office", "hall", "corridor", "mirror_room"}
    assert all(not s.options for s in specs)  # legacy physics, TLS pattern


def test_cached_scenes_are_reused_only_with_the_same_physics_and_pattern(tmp_path,
                                                                         monkeypatch):
    import glasscore.evaluation.suite as suite

    calls: list[str] = []
    monkeypatch.setattr(suite, "_simulator", evalkit.fake_simulator(calls))

    def run(**options):
        spec = suite.SceneSpec("gc", "glass_corridor", 1, 0.6, options=options)
        regenerate_scenes([spec], tmp_path)

    run(physics="real-glass-64", pattern="ring64")
    run(physics="real-glass-64", pattern="ring64")
    assert calls == ["gc"]
    run(physics="legacy", pattern="ring64")
    run(physics="legacy")
    run(physics="legacy", frames=3)  # an option the cache cannot check
    assert calls == ["gc"] * 4


def test_suite_scores_points_of_a_simulated_scene(tmp_path):
    """End to end: a simulated scene with point truth, both presets; the ghost points
    scored are exactly those ``--clean`` leaves out of ``<stem>_clean.las``."""
    import laspy

    import glasscore
    from glasscore.evaluation.simulate import load_point_truth, write_scene_folder
    from glasscore.evaluation.suite import load_scene, run_suite
    from glasscore.params import get_preset

    folder = tmp_path / "scenes" / "mirror_room"
    write_scene_folder(build_scene("mirror_room", seed=1), folder, step_deg=0.5,
                       physics="real-glass-64")
    kind = load_point_truth(folder)["kind"]
    run_suite([folder], ["physics", "thesis"], tmp_path / "rep", plots=False)
    doc = json.loads((tmp_path / "rep" / "physics" / "scores.json").read_text())
    entry = doc["scenes"]["mirror_room"]
    assert entry["glass_points"]["n_truth"] == int(np.sum(kind == ReturnKind.PANE))
    ghost = entry["ghost_points"]
    assert ghost["n_truth"] == int(np.sum(kind == ReturnKind.REFLECTED)) > 0
    # what --clean removes
    scene = load_scene(folder)
    # as the suite and the command line run it: with the scan's return numbers
    result = glasscore.detect(scene.scan.points, scanner=scene.scanner,
                              params=get_preset("physics"), intensity=scene.scan.intensity,
                              return_number=scene.scan.return_number)
    paths = glasscore.write_outputs(result, scene.scan, tmp_path / "clean", preset="physics",
                                    params=get_preset("physics"), clean=True)
    n_clean = laspy.read(paths["clean"]).header.point_count
    assert ghost["n_predicted"] == len(kind) - n_clean
    windows = json.loads((tmp_path / "rep" / "physics" / "detections" / "mirror_room"
                          / "windows.json").read_text())
    glass_ids = {w["id"] for w in windows["windows"] if w["kind"] == "glass"}
    labels = laspy.read(tmp_path / "rep" / "physics" / "detections" / "mirror_room"
                        / "mirror_room_glass.las")["glass_window_id"]
    assert entry["glass_points"]["n_predicted"] == int(np.isin(labels, list(glass_ids)).sum())
    # the thesis preset finds no ghosts: undefined, in the report and the comparison
    thesis = json.loads((tmp_path / "rep" / "thesis" / "scores.json").read_text())
    assert thesis["scenes"]["mirror_room"]["ghost_points"]["f1"] is None
    comparison = json.loads((tmp_path / "rep" / "comparison.json").read_text())
    assert comparison["runs"]["physics"]["total"]["micro"]["ghost_points"]["n_predicted"] \
        == ghost["n_predicted"]
    md = (tmp_path / "rep" / "comparison.md").read_text()
    assert "ghost pt F1" in md and "mirror→glass" in md
