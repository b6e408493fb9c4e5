"""Benchmarks: the floor, reading and writing, each stage, the whole detect, and one job
(read + detect + write) in a fresh process for its peak memory.

Every benchmark also checks its result, so a fast wrong answer fails.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from benchmarks import floor
from benchmarks.conftest import SizeState, record
from glasscore import detect
from glasscore.frustum import grow_box, region_indices
from glasscore.io import read_scan, write_labelled_las
from glasscore.params import Params, get_preset
from glasscore.physics import detect_openings
from glasscore.pipeline import project_for
from glasscore.projection import Projection
from glasscore.thesis import best_cluster, find_candidates

ROOT = Path(__file__).resolve().parents[1]


def _labels(n: int) -> dict[str, Any]:
    rng = np.random.default_rng(7)
    return {"glass_window_id": rng.integers(0, 5, n).astype(np.int32),
            "glass_score": rng.random(n).astype(np.float32),
            "glass_candidate_id": rng.integers(0, 9, n).astype(np.int32)}


# --------------------------------------------------------------------------- floor

def test_floor_read(state: SizeState, timed: Any) -> None:
    las = timed("read", lambda: floor.read(state.scan.path))
    assert len(las.points) == state.scan.n_points
    state.cache["las"] = las


def test_floor_range(state: SizeState, timed: Any) -> None:
    las = state.cache.get("las") or floor.read(state.scan.path)
    r = timed("range", lambda: floor.ranges(las, state.scan.scanner))
    assert r.shape == (state.scan.n_points,)
    assert np.isfinite(r).all() and float(r.min()) > 0


def test_floor_write(state: SizeState, timed: Any, tmp_path: Path) -> None:
    las = state.cache.pop("las", None) or floor.read(state.scan.path)
    labels = _labels(len(las.points))
    out = tmp_path / "floor.las"
    timed("write", lambda: floor.write(las, out, labels))
    import laspy

    with laspy.open(out) as reader:
        assert reader.header.point_count == state.scan.n_points


# --------------------------------------------------------------------------- io

def test_read_scan(state: SizeState, timed: Any) -> None:
    scan = timed("read", lambda: read_scan(state.scan.path), row="io")
    assert scan.points.shape == (state.scan.n_points, 3)
    assert scan.points.dtype == np.float64
    state.loaded = scan


def test_write_las(state: SizeState, timed: Any, tmp_path: Path) -> None:
    """The labelled LAS as ``glasscore detect`` writes it (the input's records copied,
    the three ``glass_*`` dimensions added)."""
    scan = state.points()
    labels = _labels(len(scan.points))
    out = tmp_path / "labels.las"
    timed("write", lambda: write_labelled_las(out, scan, labels), row="io")
    import laspy

    las = laspy.read(out)
    assert las.header.point_count == state.scan.n_points
    assert np.array_equal(las.glass_window_id, labels["glass_window_id"])
    assert np.abs(np.asarray(las.x[:1000]) - scan.points[:1000, 0]).max() < 1e-3


# --------------------------------------------------------------------------- stages

def test_stage_projection(state: SizeState, preset: str, timed: Any) -> None:
    pts, s, p = state.points().points, state.scan.scanner, get_preset(preset)
    proj = timed("projection", lambda: project_for(pts, s, p), row=preset)
    assert proj.pixel.shape == (len(pts),)
    assert int(proj.count.sum()) == int(np.count_nonzero(proj.pixel >= 0)) == len(pts)
    assert float(proj.variance.max()) > 0
    state.cache[f"proj-{preset}"] = proj


def test_stage_candidates(state: SizeState, preset: str, timed: Any) -> None:
    pts, s, p = state.points().points, state.scan.scanner, get_preset(preset)
    proj = state.cache.get(f"proj-{preset}") or project_for(pts, s, p)
    cands, imgs = timed("candidates", lambda: find_candidates(
        proj.variance, image=p.image, clahe_p=p.clahe, canny=p.canny, closing=p.closing,
        contours=p.contours), row=preset)
    assert imgs.edges.shape == (proj.height, proj.width)
    assert all(c.id == k for k, c in enumerate(cands, start=1))
    state.cache[f"cands-{preset}"] = cands


def _thesis_inputs(state: SizeState) -> tuple[np.ndarray, np.ndarray, Params, Projection,
                                              list[Any]]:
    pts, s, p = state.points().points, state.scan.scanner, get_preset("thesis")
    proj = state.cache.get("proj-thesis") or project_for(pts, s, p)
    cands = state.cache.get("cands-thesis")
    if cands is None:
        cands, _ = find_candidates(proj.variance, image=p.image, clahe_p=p.clahe,
                                   canny=p.canny, closing=p.closing, contours=p.contours)
    return pts, s, p, proj, [c for c in cands if c.accepted]


def test_stage_regions(state: SizeState, timed: Any) -> None:
    _, _, p, proj, accepted = _thesis_inputs(state)
    boxes = [grow_box(c.bbox_px, p.region.margin_px, proj.height, proj.width)
             for c in accepted]
    regions = timed("regions", lambda: region_indices(
        proj.pixel, boxes, height=proj.height, width=proj.width), row="thesis")
    assert len(regions) == len(accepted)
    for idx, (c0, r0, c1, r1) in zip(regions, boxes, strict=True):
        rows, cols = np.divmod(proj.pixel[idx], proj.width)
        assert ((rows >= r0) & (rows <= r1) & (cols >= c0) & (cols <= c1)).all()
    state.cache["regions"] = regions


def test_stage_clusters(state: SizeState, timed: Any) -> None:
    pts, s, p, proj, accepted = _thesis_inputs(state)
    regions = state.cache.get("regions")
    if regions is None:
        boxes = [grow_box(c.bbox_px, p.region.margin_px, proj.height, proj.width)
                 for c in accepted]
        regions = region_indices(proj.pixel, boxes, height=proj.height, width=proj.width)
    found = timed("clusters", lambda: [best_cluster(pts, s, idx, params=p) for idx in regions],
                  row="thesis")
    record_sizes = [len(idx) for idx in regions]
    for f, n in zip(found, record_sizes, strict=True):
        if f is not None:
            assert 0 < len(f[0]) <= n and 0.0 <= f[1] <= 1.0


def test_stage_openings(state: SizeState, timed: Any) -> None:
    scan = state.points()
    pts, s, p = scan.points, state.scan.scanner, get_preset("physics")
    proj = state.cache.get("proj-physics") or project_for(pts, s, p)
    openings, walls, _, _ = timed("openings", lambda: detect_openings(
        pts, s, proj, params=p.openings, intensity=scan.intensity,
        return_number=scan.return_number), row="physics")
    assert len(walls) >= 1
    assert len(openings) >= 1


# --------------------------------------------------------------------------- detect

def test_detect(state: SizeState, preset: str, timed: Any, request: pytest.FixtureRequest,
                size: str) -> None:
    scan = state.points()
    n = len(scan.points)
    state.cache.pop(f"proj-{preset}", None)  # free the stage outputs first
    res = timed("detect", lambda: detect(scan.points, scanner=state.scan.scanner,
                                         params=get_preset(preset),
                                         intensity=scan.intensity,
                                         return_number=scan.return_number), row=preset)
    assert res.n_points == n
    for arr, dt in ((res.window_id, np.int32), (res.candidate_id, np.int32),
                    (res.score, np.float32)):
        assert arr.shape == (n,) and arr.dtype == dt
    if preset == "physics" or state.scan.size != "1m":
        # The thesis's fixed 0.1 degree grid is too fine for the 0.2 degree 1m scan.
        assert len(res.windows) >= 1
    for w in res.windows:
        assert np.count_nonzero(res.window_id == w.id) > 0
        assert 0.0 <= w.score <= 1.0
    record(request.config, size, preset, "n_points", n)
    record(request.config, size, preset, "n_windows", len(res.windows))


# --------------------------------------------------------------------------- jobs

def _job(args: list[str]) -> dict[str, Any]:
    done = subprocess.run([sys.executable, "-m", "benchmarks.job", *args], cwd=ROOT,
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


@pytest.mark.job
def test_job_peak_rss(state: SizeState, preset: str, tmp_path: Path,
                      request: pytest.FixtureRequest, size: str, benchmark: Any) -> None:
    """read + detect + write in a fresh process: its peak resident memory."""
    state.cache.clear()
    out = tmp_path / "job.las"
    info = benchmark.pedantic(
        lambda: _job(["detect", str(state.scan.path), str(out), "--preset", preset]),
        rounds=1, iterations=1)
    assert info["n_points"] == info["n_labels"] == state.scan.n_points
    assert preset == "thesis" or info["n_windows"] >= 1
    benchmark.extra_info.update(info)
    for key in ("peak_rss_bytes", "xyz_bytes", "total_s"):
        record(request.config, size, preset, key if key != "total_s" else "job_total",
               info[key])
    record(request.config, size, preset, "n_points", info["n_points"])


#: Peak resident memory of a whole ``glasscore detect`` (every output written) may be at
#: most this many times the XYZ array, plus :data:`CLI_RSS_BASE_BYTES` (the interpreter,
#: numpy, OpenCV, SciPy, numba and laspy loaded: about 300 MB).
CLI_RSS_PER_XYZ = 3.0
CLI_RSS_BASE_BYTES = 300 * 10**6


@pytest.mark.job
def test_cli_peak_rss(state: SizeState, tmp_path: Path, request: pytest.FixtureRequest,
                      size: str, benchmark: Any) -> None:
    """``glasscore detect`` itself in a fresh process, default preset, all outputs (LAS,
    PLY, OBJ, JSON, images): its peak resident memory within 3 x XYZ + 300 MB."""
    out = tmp_path / "cli"
    info = benchmark.pedantic(
        lambda: _job(["cli", str(state.scan.path), str(out), "--preset", "physics"]),
        rounds=1, iterations=1)
    assert info["n_points"] == state.scan.n_points and info["n_windows"] >= 1
    benchmark.extra_info.update(info)
    record(request.config, size, "cli", "peak_rss_bytes", info["peak_rss_bytes"])
    record(request.config, size, "cli", "job_total", info["total_s"])
    limit = CLI_RSS_PER_XYZ * info["xyz_bytes"] + CLI_RSS_BASE_BYTES
    assert info["peak_rss_bytes"] <= limit, (
        f"peak {info['peak_rss_bytes'] / 1e6:.0f} MB > {limit / 1e6:.0f} MB")


@pytest.mark.job
def test_floor_job(state: SizeState, tmp_path: Path, request: pytest.FixtureRequest,
                   size: str, benchmark: Any) -> None:
    """The floor in a fresh process, for its peak resident memory."""
    out = tmp_path / "floor.las"
    info = benchmark.pedantic(lambda: _job(["floor", str(state.scan.path), str(out)]),
                              rounds=1, iterations=1)
    assert info["n_points"] == state.scan.n_points
    benchmark.extra_info.update(info)
    record(request.config, size, "floor", "peak_rss_bytes", info["peak_rss_bytes"])
    record(request.config, size, "floor", "job_total", info["total_s"])
