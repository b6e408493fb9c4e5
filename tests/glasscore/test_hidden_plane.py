"""A plane of columns mostly hidden by the person carrying the scanner is still no wall
(`openings.wall_openings`: the giant-opening test on the part of the plane in view)."""

from __future__ import annotations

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


def _tp(scene: Path, out: Path) -> int:
    (score,) = run_suite([scene], ["physics"], out, plots=False)["physics"]
    return score.thresholds[0.5].tp


def test_an_operator_before_a_row_of_columns_costs_no_window_in_view(hall, tmp_path):
    clean, operator = hall
    # The operator hides six of the hall's 45 windows; of the others, as many are found
    # as without the operator. Before, the row of columns in front of the curtain wall,
    # half hidden, stood as a wall and hid the curtain wall behind it (11 found, not 16).
    assert _tp(operator, tmp_path / "op") >= _tp(clean, tmp_path / "clean") - 1
