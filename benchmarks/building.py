"""Benchmark projects of many stations: an E57 of posed scans built from one
cached benchmark scan, and a timed ``glasscore detect`` run over it whose worker
processes' peak memory is sampled.

Station ``k`` is the scan turned by a yaw of its own and placed ``SPACING_M`` further
along x, so the stations' windows never overlap and every station costs the same: the
time per station measures the engine, not the scene.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks.scans import SIZES, bench_scan, cache_dir, simulator_hash

#: Distance between two stations' copies of the scan, metres (beyond the office's size).
SPACING_M = 100.0
#: A smaller scan for the many-station runs: the office at 0.5 degrees (about 216 k points).
SMALL_STEP = 0.5


@dataclass(frozen=True)
class RunResult:
    """One timed ``glasscore detect`` over a project."""

    seconds: float
    worker_peak_rss: int
    worker_idle_rss: int
    windows: int
    scans: int


def project_e57(n_stations: int, size: str = "1m", /) -> Path:
    """An E57 of ``n_stations`` posed copies of the benchmark scan ``size`` (or ``small``),
    written once into the benchmark cache."""
    import laspy
    import pye57

    if size == "small":
        path_1 = _small_scan()
    else:
        path_1 = bench_scan(size).path
    out = cache_dir() / f"project-{size}-{n_stations}st-{simulator_hash()}.e57"
    if out.is_file():
        return out
    las = laspy.read(path_1)
    scanner = np.loadtxt(path_1.with_name(path_1.stem + ".scanner.txt"))
    local = np.column_stack([las.x, las.y, las.z]) - scanner
    inten = np.asarray(las.intensity, dtype=np.float64) / 65535.0
    tmp = out.with_name(out.name + ".partial")
    e57 = pye57.E57(str(tmp), mode="w")
    try:
        for k in range(n_stations):
            yaw = np.radians((137.5 * k) % 360.0)
            c, s = np.cos(yaw), np.sin(yaw)
            rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            own = local @ rot  # the scanner's frame; the pose turns it back
            e57.write_scan_raw({"cartesianX": own[:, 0], "cartesianY": own[:, 1],
                                "cartesianZ": own[:, 2], "intensity": inten},
                               name=f"station {k}",
                               rotation=np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]),
                               translation=scanner + np.array([k * SPACING_M, 0.0, 0.0]))
    finally:
        e57.close()
    tmp.replace(out)
    return out


def _small_scan() -> Path:
    from glasscore.evaluation.simulate import build_scene, stream_scan_to_las

    path = cache_dir() / f"office-small-step{SMALL_STEP:g}-{simulator_hash()}.las"
    if not path.is_file():
        scene = build_scene("office", seed=1)
        stream_scan_to_las(scene, path, step_deg=SMALL_STEP, overwrite=True)
        sx, sy, sz = scene.scanner_world
        path.with_name(path.stem + ".scanner.txt").write_text(f"{sx} {sy} {sz}\n")
    return path


def run_project(e57: Path, out: Path, *, workers: int) -> RunResult:
    """``glasscore detect E57 --out OUT --workers N`` in a fresh process, timed; the
    resident memory of its Dask worker processes is sampled every 50 ms."""
    import psutil

    t0 = time.perf_counter()
    # Output to files, not pipes: a long summary would fill a pipe while we poll.
    log_out = tempfile.TemporaryFile(mode="w+")
    log_err = tempfile.TemporaryFile(mode="w+")
    proc = psutil.Popen([sys.executable, "-m", "glasscore.cli", "detect", str(e57), "--out",
                         str(out), "--workers", str(workers), "--overwrite", "--no-progress"],
                        stdout=log_out, stderr=log_err, text=True)
    peak, idle = 0, 0
    while proc.poll() is None:
        try:
            kids = proc.children(recursive=True)
            workers_rss = [k.memory_info().rss for k in kids
                           if "multiprocessing" in " ".join(k.cmdline())
                           and "resource_tracker" not in " ".join(k.cmdline())]
        except psutil.Error:
            workers_rss = []
        if workers_rss:
            peak = max(peak, max(workers_rss))
            idle = min(workers_rss) if idle == 0 else min(idle, min(workers_rss))
        time.sleep(0.05)
    seconds = time.perf_counter() - t0
    log_err.seek(0)
    stderr = log_err.read()
    log_out.close()
    log_err.close()
    if proc.returncode != 0:
        raise RuntimeError(f"glasscore detect failed: {stderr.strip()}")
    doc = json.loads((out / "windows.json").read_text(encoding="utf-8"))
    return RunResult(seconds=seconds, worker_peak_rss=peak, worker_idle_rss=idle,
                     windows=len(doc["windows"]), scans=len(doc["scans"]))


__all__ = ["SIZES", "RunResult", "project_e57", "run_project"]
