"""Glass right in front of the scanner, where the pane returns from most rays.

Measured on a real glass wall, the pane returns from 96 % of the rays at 0-5 degrees of
incidence and 42 % at 15-20, and the echoes behind it come as the same rays' later
returns. There the physics preset counts a bin's rays by their first returns and joins
a pane's through bins diagonally too (``glasscore.physics.rays.NEAR_NORMAL_DEG``).
Before, station 0 of the simulated apartment (seed 3), standing 2.2 m in front of a
0.7 x 1.25 m pane, found it as a 0.34 m sliver, or as two pieces in the building suite.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

import glasscore
from glasscore.physics.openings import _joined_diagonally, _regular_grid


@pytest.mark.slow
def test_the_pane_in_front_of_the_scanner_is_one_whole_window():
    from glasscore.evaluation.simulate import build_scene, simulate_scan

    scene = build_scene("apartment", seed=3)
    station = dataclasses.replace(scene, scanner=scene.all_stations()[0])
    scan = simulate_scan(station, step_deg=0.2, physics="real-glass-tls", seed=0)
    assert scan.return_number is not None and int(scan.return_number.max()) >= 2
    pane = next(p for p in scene.panes if p.label == "living room window 1 pane 3")
    result = glasscore.detect(scan.points, scanner=np.asarray(station.scanner_world),
                              params=glasscore.get_preset("physics"),
                              intensity=scan.intensity, return_number=scan.return_number)
    cx, cz = float(pane.center[0]), float(pane.center[2])
    p_box = (cx - pane.width_m / 2, cx + pane.width_m / 2,
             cz - pane.height_m / 2, cz + pane.height_m / 2)
    overlapping = []
    for w in result.windows:
        centre = np.mean(np.asarray(w.corners), axis=0)
        if w.kind == "none" or abs(centre[1] - pane.center[1]) > 0.3:
            continue
        box = (centre[0] - w.width_m / 2, centre[0] + w.width_m / 2,
               centre[2] - w.height_m / 2, centre[2] + w.height_m / 2)
        du = min(box[1], p_box[1]) - max(box[0], p_box[0])
        dz = min(box[3], p_box[3]) - max(box[2], p_box[2])
        if du > 0 and dz > 0:
            inter = du * dz
            union = (box[1] - box[0]) * (box[3] - box[2]) + pane.width_m * pane.height_m - inter
            overlapping.append((w.kind, inter / union))
    assert len(overlapping) == 1, f"the pane is reported as {overlapping}"
    kind, iou = overlapping[0]
    assert kind == "glass" and iou >= 0.8


def test_a_half_through_pane_is_one_piece_with_diagonal_neighbours():
    """Half the bins through at random: four-connected specks, one eight-connected pane."""
    rng = np.random.default_rng(1)
    through = (rng.random((60, 40)) < 0.5).astype(np.uint8)
    n4, lab4 = cv2.connectedComponents(through, connectivity=4)
    assert n4 > 20
    joined = _joined_diagonally(lab4, n4, through)
    big = np.bincount(joined[through.astype(bool)]).max()
    assert big >= 0.95 * through.sum()


def test_away_from_normal_incidence_a_thin_diagonal_member_still_parts_two_panes():
    """A one-bin frame member that steps diagonally (a transom, curved in the image)
    keeps two panes apart when the bins are not near normal incidence."""
    through = np.ones((20, 20), dtype=np.uint8)
    for c in range(20):
        through[8 + c // 5, c] = 0  # the member, stepping down one row every 5 columns
    n4, lab4 = cv2.connectedComponents(through, connectivity=4)
    assert n4 - 1 == 2
    apart = _joined_diagonally(lab4, n4, np.zeros_like(through))
    assert len(np.unique(apart[through.astype(bool)])) == 2
    joined = _joined_diagonally(lab4, n4, through)  # all near normal: crossed
    assert len(np.unique(joined[through.astype(bool)])) == 1


def test_the_mullion_pitch_holds_with_stray_separators():
    """Separators on a 1.95 m grid (each seen between several pairs of pieces), with
    two strays near the scanner: the pitch is 1.95 m, and the grid runs through them."""
    on_grid = np.repeat(-4.5 + 1.95 * np.array([0, 1, 3, 4, 6]), 4)
    seps = np.r_[on_grid, -0.02, 0.37]
    grid = _regular_grid(seps)
    assert grid is not None
    x0, step = grid
    assert step == pytest.approx(1.95, abs=0.01)
    assert (x0 - (-4.5)) / step == pytest.approx(round((x0 + 4.5) / step), abs=0.02)
    assert _regular_grid(np.array([0.0, 1.0])) is None


def test_no_grid_where_the_separators_have_no_common_pitch():
    assert _regular_grid(np.array([0.0, 0.61, 1.93, 2.41, 3.97, 5.3])) is None


def test_lines_on_one_tooth_give_no_grid_and_no_crash():
    """Lines 0.18 m apart fall on one tooth of a long pitch: where the comb that holds
    most of the separators has only that tooth, there is no pitch to fit, and the least
    squares over one tooth was singular (numpy's SVD failed: an internal error on a scan
    that lost 15 % of its returns in bursts). Here the next pitch with two teeth is the
    one found: -0.548 and -0.1 are 0.448 m apart."""
    grid = _regular_grid(np.array([-0.731, -0.548, -0.548, -0.1]))
    assert grid is not None
    x0, step = grid
    assert step == pytest.approx(0.448, abs=1e-6) and x0 == pytest.approx(-0.548, abs=1e-6)
