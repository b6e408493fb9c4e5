"""The two real PCL room scans against labels made by inspection (tests/data/realdata).

Each scan holds one window (the same one, seen from two stations) and open passages
into other spaces. The default preset must find both windows as glass at IoU >= 0.5 and
report no passage as glass. The scans live outside the repo (``../shared/realdata``, as
in CI); without them the test is skipped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import glasscore
from glasscore.evaluation.matching import load_detections, score_scene
from glasscore.evaluation.truth import load_truth

ROOT = Path(__file__).resolve().parents[2]
REAL = ROOT.parent / "shared" / "realdata"
LABELS = ROOT / "tests" / "data" / "realdata"


def _score(name: str, out: Path):
    path = REAL / f"{name}.pcd"
    if not path.is_file():
        pytest.skip(f"shared real data not found at {path}")
    scan = glasscore.read_scan(path)
    params = glasscore.get_preset("physics")
    result = glasscore.detect(scan.points, scanner=np.zeros(3), params=params,
                              intensity=scan.intensity)
    glasscore.write_outputs(result, scan, out, preset="physics", params=params,
                            overwrite=True)
    truth = load_truth(LABELS / name / "truth", scan.points, scanner=np.zeros(3), scene=name)
    return result, score_scene(truth, load_detections(out, scene_points=scan.points))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["room_scan1", "room_scan2"])
def test_window_found_and_no_passage_called_glass(name, tmp_path):
    result, score = _score(name, tmp_path / name)
    primary = score.thresholds[0.5]
    assert primary.tp == 1, f"{name}: the window was not found at IoU 0.5: {primary.missed}"
    on_passages = [fp for fp in primary.false_positives if fp.reason == "opening"]
    assert not on_passages, f"{name}: passages reported as glass: {on_passages}"
    assert primary.fp == 0, f"{name}: glass reported where there is none: {primary.false_positives}"
    # The file has no intensity: windows.json and the result say which test did not run.
    assert "ghost_intensity" in result.tests_not_run
    glass = [w for w in result.windows if w.kind == "glass"]
    assert glass and all(w.kind_confidence is not None and w.kind_confidence <= 0.75
                         for w in glass)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["room_scan1", "room_scan2"])
def test_from_the_estimated_position_the_same_window_and_no_passage(name, tmp_path):
    """Without the origin: the position estimated from the points (density fit, then the
    elevation grid) must give what the origin gives. With the density fit alone, 4.5 and
    5.8 cm too high, room_scan1 lost its window and a passage was called glass."""
    from glasscore.station import reference_for

    path = REAL / f"{name}.pcd"
    if not path.is_file():
        pytest.skip(f"shared real data not found at {path}")
    scan = glasscore.read_scan(path)
    ref = reference_for(scan.points, given=None, source="none")
    assert ref.position is not None and ref.info["source"] == "estimated"
    params = glasscore.get_preset("physics")
    result = glasscore.detect(scan.points, scanner=ref.position, params=params,
                              intensity=scan.intensity)
    out = tmp_path / name
    glasscore.write_outputs(result, scan, out, preset="physics", params=params,
                            overwrite=True)
    truth = load_truth(LABELS / name / "truth", scan.points, scanner=np.zeros(3), scene=name)
    primary = score_scene(truth, load_detections(out, scene_points=scan.points)).thresholds[0.5]
    assert primary.tp == 1 and primary.fp == 0, (primary.missed, primary.false_positives)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["room_scan1", "room_scan2"])
@pytest.mark.parametrize("deg", [1.532, 1.600, 1.671])
def test_the_window_is_found_on_either_rung_next_to_the_rooms_bin_size(name, deg, tmp_path):
    """The rooms' bin size (1.53 and 1.60 degrees from the given position; a 1 mm move
    can tip it onto the next rung of the ladder) must not decide whether the window is
    found. room_scan2's 0.46 m window left a single through column on 1.53 and 1.67
    degree bins, short of the 0.25 m an opening must be before its edges were found."""
    import dataclasses

    from glasscore.physics.grid import snap_to_ladder

    path = REAL / f"{name}.pcd"
    if not path.is_file():
        pytest.skip(f"shared real data not found at {path}")
    scan = glasscore.read_scan(path)
    params = glasscore.get_preset("physics")
    params = dataclasses.replace(params, projection=dataclasses.replace(
        params.projection, auto_resolution=False, deg_per_px=snap_to_ladder(deg)))
    result = glasscore.detect(scan.points, scanner=np.zeros(3), params=params)
    out = tmp_path / name
    glasscore.write_outputs(result, scan, out, preset="physics", params=params)
    truth = load_truth(LABELS / name / "truth", scan.points, scanner=np.zeros(3), scene=name)
    primary = score_scene(truth, load_detections(out, scene_points=scan.points)).thresholds[0.5]
    assert primary.tp == 1 and primary.fp == 0, (primary.missed, primary.false_positives)
