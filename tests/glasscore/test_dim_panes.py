"""Panes seen head-on by a ring lidar (`rays.dim_panes`): a bin that holds only the
pane's own dim return, with no echo behind it, is glass where the rays around it went
through; a dark surface on a wall stays wall."""

from __future__ import annotations

from pathlib import Path

import laspy
import numpy as np
import pytest


@pytest.fixture(scope="module")
def hall(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A hall's curtain wall 7 m in front of a 64-ring lidar (the ring64 suite's
    hall_ring_s1): what the panes mirror and what lies behind them is too far to return,
    so near normal incidence most bins hold the pane's return alone."""
    from glasscore.evaluation.simulate import build_scene, write_scene_folder

    d = tmp_path_factory.mktemp("dim_panes") / "hall"
    write_scene_folder(build_scene("hall", seed=1), d, pattern="ring64", step_deg=0.6,
                       physics="real-glass-64", seed=1)
    return d


def _scan(d: Path):
    from glasscore.io import read_sidecar_scanner

    scan = next(d.glob("*.la[sz]"))
    las = laspy.read(scan)
    pts = np.column_stack([las.x, las.y, las.z]).astype(np.float64)
    return (pts, read_sidecar_scanner(scan), np.asarray(las.intensity, np.float64) / 65535.0,
            np.asarray(las.return_number))


def _incidence_deg(region, scanner) -> float:
    v = region.rect.center - scanner
    return float(np.degrees(np.arccos(abs(v @ region.rect.normal) / np.linalg.norm(v))))


def test_panes_in_front_of_a_ring_lidar_are_found(hall: Path):
    from glasscore.evaluation.matching import rect_iou
    from glasscore.evaluation.truth import load_truth, scene_tree
    from glasscore.pipeline import detect

    pts, scanner, intensity, rn = _scan(hall)
    truth = load_truth(hall / "truth", pts, scanner=scanner, scene="hall",
                       tree=scene_tree(pts))
    ahead = [r for r in truth.glass_regions if _incidence_deg(r, scanner) < 20.0]
    assert len(ahead) >= 3
    result = detect(pts, scanner=scanner, intensity=intensity, return_number=rn)
    glass = [w for w in result.windows if w.kind == "glass"]
    best = {r.id: round(max((rect_iou(w.corners, r.rect) for w in glass), default=0.0), 2)
            for r in ahead}
    # before dim panes, every one of them was a wall (IoU 0): its ring of wider-incidence
    # bins went through, its middle returned
    assert min(best.values()) >= 0.5, f"best IoU of each pane within 20 degrees: {best}"


def test_a_dark_surface_on_a_wall_stays_wall(hall: Path):
    from glasscore.pipeline import detect

    pts, scanner, intensity, rn = _scan(hall)
    # a 2.4 m x 2 m poster as dim as glass (0.02 of full scale) on the end wall x = 0,
    # seen head-on 13 m away
    poster = (np.abs(pts[:, 0]) < 0.1) & (np.abs(pts[:, 1] - scanner[1]) < 1.2) & (
        np.abs(pts[:, 2] - 1.8) < 1.0)
    assert poster.sum() >= 50
    dark = intensity.copy()
    dark[poster] = 0.02
    result = detect(pts, scanner=scanner, intensity=dark, return_number=rn)
    for w in result.windows:
        c = np.asarray(w.corners).mean(axis=0)
        assert not (abs(c[0]) < 0.5 and abs(c[1] - scanner[1]) < 1.5), (
            f"a {w.kind} window on the dark poster at {c.round(2)}")
