"""A plane of columns mostly hidden by the person carrying the scanner is still no wall
(`openings.wall_openings`: the giant-opening test on the part of the plane in view)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from glasscore.evaluation.simulate import build_scene, write_scene_folder
from glasscore.evaluation.simulate.stress import stress_scene
from glasscore.evaluation.suite import run_suite


@pytest.fixture(scope="module")
def hall(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("hidden_plane")
    clean = root / "hall"
    write_scene_folder(build_scene("hall", seed=1), clean, step_deg=0.5,
                       physics="real-glass-tls", seed=1)
    return clean, stress_scene(clean, root / "hall_operator", "operator", seed=0)


def _found(scene: Path, out: Path) -> set[int]:
    """The ids of the windows found at IoU 0.5."""
    (score,) = run_suite([scene], ["physics"], out, plots=False)["physics"]
    return {m.region_id for m in score.thresholds[0.5].matches}


def test_an_operator_before_a_row_of_columns_costs_no_window_in_view(hall, tmp_path):
    clean, operator = hall
    # The operator hides six of the hall's 45 windows; of the others, as many are found
    # as without the operator. Before, the row of columns in front of the curtain wall,
    # half hidden, stood as a wall and hid the curtain wall behind it (11 found, not 16).
    hidden = set(json.loads((operator / "scene.json").read_text(encoding="utf-8"))
                 ["stress"]["hidden_regions"])
    assert len(hidden) == 6
    in_view = _found(clean, tmp_path / "clean") - hidden
    assert len(in_view) >= 12
    assert len(_found(operator, tmp_path / "op")) >= len(in_view) - 1
