"""Panes seen head-on by a ring lidar (`rays.dim_panes`): a bin that holds only the
pane's own dim return, with no echo behind it, is glass where the rays around it went
through; a dark surface on a wall stays wall. The scene is the ``ring_hall`` fixture."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.glasscore.scenes import read_scene


def _incidence_deg(region, scanner) -> float:
    v = region.rect.center - scanner
    return float(np.degrees(np.arccos(abs(v @ region.rect.normal) / np.linalg.norm(v))))


def test_panes_in_front_of_a_ring_lidar_are_found(ring_hall: Path):
    from glasscore.evaluation.matching import rect_iou
    from glasscore.pipeline import detect

    s = read_scene(ring_hall, "hall")
    ahead = [r for r in s.truth.glass_regions if _incidence_deg(r, s.scanner) < 20.0]
    assert len(ahead) >= 3
    result = detect(s.points, scanner=s.scanner, intensity=s.intensity,
                    return_number=s.return_number)
    glass = [w for w in result.windows if w.kind == "glass"]
    best = {r.id: round(max((rect_iou(w.corners, r.rect) for w in glass), default=0.0), 2)
            for r in ahead}
    # before dim panes, every one of them was a wall (IoU 0): its ring of wider-incidence
    # bins went through, its middle returned
    assert min(best.values()) >= 0.5, f"best IoU of each pane within 20 degrees: {best}"


def test_a_dark_surface_on_a_wall_stays_wall(ring_hall: Path):
    from glasscore.pipeline import detect

    s = read_scene(ring_hall, "hall")
    pts, scanner = s.points, s.scanner
    # a 2.4 m x 2 m poster as dim as glass (0.02 of full scale) on the end wall x = 0,
    # seen head-on 13 m away
    poster = (np.abs(pts[:, 0]) < 0.1) & (np.abs(pts[:, 1] - scanner[1]) < 1.2) & (
        np.abs(pts[:, 2] - 1.8) < 1.0)
    assert poster.sum() >= 50
    dark = s.intensity.copy()
    dark[poster] = 0.02
    result = detect(pts, scanner=scanner, intensity=dark, return_number=s.return_number)
    for w in result.windows:
        c = np.asarray(w.corners).mean(axis=0)
        assert not (abs(c[0]) < 0.5 and abs(c[1] - scanner[1]) < 1.5), (
            f"a {w.kind} window on the dark poster at {c.round(2)}")
