"""Transoms between a ring lidar's rings (`openings._split_at_transoms`): two panes
stacked in a curtain wall's column stay two windows where the wall shows the transom
between them in other columns."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.glasscore.scenes import read_scene


def test_stacked_panes_stay_two_windows(ring_hall: Path):
    """The ``ring_hall`` fixture's lower transom, 8 cm high, falls between two rings in
    most columns."""
    from glasscore.evaluation.matching import rect_iou
    from glasscore.pipeline import detect

    s = read_scene(ring_hall, "hall")
    result = detect(s.points, scanner=s.scanner, intensity=s.intensity,
                    return_number=s.return_number)
    panes = [r for r in s.truth.glass_regions if r.kind == "curtain_wall_pane"]
    # pairs of panes one above the other in the same column
    stacked = [(a, b) for a in panes for b in panes
               if a.rect.center[2] < b.rect.center[2]
               and np.linalg.norm((a.rect.center - b.rect.center)[:2]) < 0.1
               and b.rect.center[2] - a.rect.center[2] < 1.2 * a.rect.height_m]
    assert len(stacked) >= 20
    spanning = [(a.id, b.id, w.id) for a, b in stacked for w in result.windows
                if rect_iou(w.corners, a.rect) > 0.25 and rect_iou(w.corners, b.rect) > 0.25]
    # before the cut at transoms, four windows each covered two stacked panes
    assert spanning == [], f"windows spanning two stacked panes (lower, upper, window): {spanning}"


def test_an_opening_unlike_the_stacked_pairs_is_not_cut():
    from glasscore.physics.openings import Opening, _split_at_transoms

    op = Opening(wall=0, rect=None, box=(0.0, 1.0, 0.0, 4.0),  # type: ignore[arg-type]
                 pixels=np.zeros(0, dtype=np.int64), bbox_px=(0, 0, 0, 0), fill=1.0,
                 score=1.0, kind="glass", evidence={})
    # the pair parted at z = 2 reached from 0 to 3: the opening's top is 1 m higher
    assert _split_at_transoms(op, [(2.0, [(0.0, 3.0)])], None, None) == [op]  # type: ignore[arg-type]
    # a line within two MIN_PANE_M of the opening's bottom is no transom across it
    assert _split_at_transoms(op, [(0.3, [(0.0, 4.0)])], None, None) == [op]  # type: ignore[arg-type]


def test_a_sliver_of_a_pane_marks_no_transom():
    """A ring's gap or an occluder's shadow across one pane parts a sliver from it: that
    pair of pieces is no two panes, and its line cuts nothing."""
    from glasscore.physics.openings import Opening, _transom_lines

    def piece(u0: float, z0: float, z1: float) -> Opening:
        return Opening(wall=0, rect=None, box=(u0, u0 + 1.0, z0, z1),  # type: ignore[arg-type]
                       pixels=np.zeros(0, dtype=np.int64), bbox_px=(0, 0, 0, 0), fill=1.0,
                       score=1.0, kind="glass", evidence={})

    # two columns, each a 2.5 m pane and a 0.4 m sliver above a 0.1 m gap
    ops = [piece(0.0, 0.0, 2.5), piece(0.0, 2.6, 3.0), piece(2.0, 0.0, 2.5),
           piece(2.0, 2.6, 3.0)]
    assert _transom_lines(ops, None, None, None) == []  # type: ignore[arg-type]
