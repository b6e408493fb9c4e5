"""A lost packet over a curtain wall's mullion (`openings._split_on_lost_strips`): the two
panes beside it stay two windows, not one of twice a pane's width."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.glasscore.scenes import read_scene


@pytest.fixture(scope="module")
def hall(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from glasscore.evaluation.simulate import build_scene, write_scene_folder

    d = tmp_path_factory.mktemp("mullion") / "hall"
    write_scene_folder(build_scene("hall", seed=1), d, step_deg=0.3,
                       physics="real-glass-tls", seed=1)
    return d


def _pane_pair(regions, scanner):
    """Two curtain-wall panes side by side in the middle row, nearest straight ahead of
    the scanner: the pair and the mullion's centre between them."""
    panes = [r for r in regions if r.kind == "curtain_wall_pane"]
    best = None
    for a in panes:
        for b in panes:
            ca, cb = a.rect.center, b.rect.center
            if a.id >= b.id or abs(ca[2] - cb[2]) > 0.05:
                continue
            gap = np.linalg.norm(ca - cb) - 0.5 * (a.rect.width_m + b.rect.width_m)
            if not 0.0 < gap < 0.2:
                continue
            mid = 0.5 * (ca + cb)
            dist = float(np.linalg.norm(mid - scanner))
            if best is None or dist < best[0]:
                best = (dist, a, b, mid)
    assert best is not None
    return best[1], best[2], best[3]


def test_a_lost_packet_over_a_mullion_leaves_two_panes(hall: Path):
    from glasscore.evaluation.matching import rect_iou
    from glasscore.pipeline import detect

    s = read_scene(hall, "hall")
    pts, scanner = s.points, s.scanner
    a, b, mid = _pane_pair(s.truth.regions, scanner)
    # every ring loses the azimuth columns of one packet (16 columns of 0.3 degrees),
    # centred on the mullion: half a pane's width or more at this range
    rel = pts - scanner
    az = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))
    az_mid = np.degrees(np.arctan2(mid[1] - scanner[1], mid[0] - scanner[0]))
    off = (az - az_mid + 180.0) % 360.0 - 180.0
    keep = np.abs(off) > 8 * 0.3
    band_m = 2 * np.radians(8 * 0.3) * np.linalg.norm((mid - scanner)[:2])
    assert band_m > 0.25 * min(a.rect.width_m, b.rect.width_m)
    result = detect(pts[keep], scanner=scanner, intensity=s.intensity[keep],
                    return_number=s.return_number[keep])
    best = [max((rect_iou(w.corners, r.rect) for w in result.windows), default=0.0)
            for r in (a, b)]
    assert min(best) >= 0.5, f"IoU of the two panes' best windows: {best}"
    # and no window spans both
    for w in result.windows:
        assert not (rect_iou(w.corners, a.rect) > 0.2 and rect_iou(w.corners, b.rect) > 0.2)
