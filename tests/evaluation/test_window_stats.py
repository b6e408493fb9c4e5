"""``glasscore-eval window-stats``: a window's returns against the wall around it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from glasscore.evaluation.cli import main as eval_main
from glasscore.evaluation.truth import load_truth
from glasscore.evaluation.window_stats import window_stats
from glasscore.io import write_las

WINDOW = (-0.8, 0.8, 0.2, 1.8)  # y and z extent of the window in the wall x = 5


def _scan(pane_share: float, *, hole: bool = False, seed: int = 0
          ) -> tuple[np.ndarray, np.ndarray]:
    """Rays from the origin on a 0.2-degree grid onto a wall at x = 5 (bright); inside
    the window, a dim pane 0.1 m behind the wall on ``pane_share`` of the rays and the
    room 3 m behind on the rest, or nothing (``hole``)."""
    rng = np.random.default_rng(seed)
    az, el = np.meshgrid(np.radians(np.arange(-25, 25, 0.2)), np.radians(np.arange(-20, 30, 0.2)))
    d = np.column_stack([np.cos(el.ravel()) * np.cos(az.ravel()),
                         np.cos(el.ravel()) * np.sin(az.ravel()), np.sin(el.ravel())])
    hit = d * (5.0 / d[:, 0])[:, None]
    y, z = hit[:, 1], hit[:, 2]
    inside = (y > WINDOW[0]) & (y < WINDOW[1]) & (z > WINDOW[2]) & (z < WINDOW[3])
    depth = np.zeros(len(d))
    inten = np.full(len(d), 40000.0)
    pane = inside & (rng.random(len(d)) < pane_share)
    depth[pane], inten[pane] = 0.1, 8000.0
    room = inside & ~pane
    depth[room], inten[room] = 3.0, 5000.0
    keep = ~inside if hole else np.ones(len(d), dtype=bool)
    pts = d * ((5.0 + depth) / d[:, 0])[:, None]
    return pts[keep], inten[keep]


def _truth_dir(tmp_path: Path) -> Path:
    y0, y1, z0, z1 = WINDOW
    corners = [[5.0, y1, z0], [5.0, y0, z0], [5.0, y0, z1], [5.0, y1, z1]]
    doc = {"format": "glasscore.regions/1", "scene": "wall", "regions": [
        {"id": 1, "kind": "window", "corners": corners, "normal": [-1.0, 0.0, 0.0],
         "center": np.mean(corners, axis=0).tolist(), "width_m": y1 - y0,
         "height_m": z1 - z0}]}
    d = tmp_path / "truth"
    d.mkdir()
    (d / "regions.json").write_text(json.dumps(doc), encoding="utf-8")
    return d


def test_a_window_full_of_returns_reads_like_the_real_street_windows(tmp_path: Path):
    pts, inten = _scan(0.4)
    truth = load_truth(_truth_dir(tmp_path), pts, scanner=np.zeros(3))
    (s,) = window_stats(pts, inten, np.zeros(3), truth)
    assert s.returns_per_area == pytest.approx(1.0, abs=0.1)
    assert s.near == pytest.approx(0.4, abs=0.05)
    assert s.behind == pytest.approx(0.6, abs=0.05) and s.in_front == 0.0
    assert s.intensity_ratio == pytest.approx(0.2, abs=0.01)
    assert s.depth_m == pytest.approx(0.1, abs=0.01)
    assert s.range_m == pytest.approx(np.hypot(5.0, 1.0), abs=0.01)


def test_a_hole_has_no_returns_and_no_shares(tmp_path: Path):
    pts, inten = _scan(0.4, hole=True)
    truth = load_truth(_truth_dir(tmp_path), pts, scanner=np.zeros(3))
    (s,) = window_stats(pts, inten, np.zeros(3), truth)
    assert s.n_returns == 0 and np.isnan(s.returns_per_area) and np.isnan(s.near)


def test_the_command_prints_a_table_from_the_files_own_position(tmp_path: Path, capsys):
    pts, inten = _scan(1.0)
    scan = tmp_path / "wall.las"
    write_las(scan, pts, intensity=inten.astype(np.uint16))
    truth = _truth_dir(tmp_path)
    assert eval_main(["window-stats", str(scan), "--truth", str(truth),
                      "--scanner", "0", "0", "0"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("| 1 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert float(cells[5]) == pytest.approx(1.0, abs=0.02)  # all at the pane
    # without any position there is nothing to follow the rays from
    assert eval_main(["window-stats", str(scan), "--truth", str(truth)]) == 2
    assert capsys.readouterr().err.startswith("error:")
