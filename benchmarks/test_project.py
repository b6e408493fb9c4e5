"""Benchmarks of projects of many stations: two workers against one on twelve
stations of 1.35 M points, and the cost per station at 10, 50 and 200 stations.

Each run is ``glasscore detect`` on an E57 of posed scans in a fresh process
(:mod:`benchmarks.building`); both runs of a comparison are made in one session.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from benchmarks.building import project_e57, run_project
from benchmarks.conftest import record_project

#: The target: 2 workers take at most this share of 1 worker's wall time.
MAX_TWO_WORKER_SHARE = 0.65


def test_two_workers_against_one(benchmark: Any, tmp_path: Path,
                                 request: pytest.FixtureRequest) -> None:
    e57 = project_e57(12, "1m")
    one = run_project(e57, tmp_path / "one", workers=1)
    two = benchmark.pedantic(lambda: run_project(e57, tmp_path / "two", workers=2),
                             rounds=1, iterations=1, warmup_rounds=0)
    per_station = 1_348_153
    for workers, r in ((1, one), (2, two)):
        record_project(request.config, {
            "run": "12 x 1m", "stations": r.scans, "points_per_station": per_station,
            "workers": workers, "seconds": r.seconds,
            "ratio": r.seconds / one.seconds, "worker_peak_rss": r.worker_peak_rss})
    assert one.scans == two.scans == 12
    assert one.windows == two.windows == 48  # the office's 4 panes at every station
    assert two.seconds <= MAX_TWO_WORKER_SHARE * one.seconds


def test_cost_per_station(n_stations: int, benchmark: Any, tmp_path: Path,
                          request: pytest.FixtureRequest) -> None:
    import laspy

    from benchmarks.building import _small_scan

    e57 = project_e57(n_stations, "small")
    r = benchmark.pedantic(lambda: run_project(e57, tmp_path / "out", workers=2),
                           rounds=1, iterations=1, warmup_rounds=0)
    with laspy.open(_small_scan()) as f:
        per_station = int(f.header.point_count)
    record_project(request.config, {
        "run": f"{n_stations} x small", "stations": r.scans,
        "points_per_station": per_station, "workers": 2, "seconds": r.seconds,
        "worker_peak_rss": r.worker_peak_rss})
    assert r.scans == n_stations
    assert r.windows == 4 * n_stations


def test_worker_memory_on_large_stations(benchmark: Any, tmp_path: Path,
                                         request: pytest.FixtureRequest) -> None:
    """The per-worker memory target (at most 3 x the XYZ array of the largest
    scan) on stations of the size real TLS stations have: two stations of the 10 M or
    40 M benchmark scan (``--bench-large-stations``; skipped unless given)."""
    size = request.config.getoption("--bench-large-stations")
    if not size:
        pytest.skip("--bench-large-stations not given")
    from benchmarks.scans import bench_scan

    per_station = bench_scan(size).n_points
    e57 = project_e57(2, size)
    r = benchmark.pedantic(lambda: run_project(e57, tmp_path / "out", workers=2),
                           rounds=1, iterations=1, warmup_rounds=0)
    record_project(request.config, {
        "run": f"2 x {size}", "stations": r.scans, "points_per_station": per_station,
        "workers": 2, "seconds": r.seconds, "worker_peak_rss": r.worker_peak_rss})
    assert r.scans == 2 and r.windows >= 4
