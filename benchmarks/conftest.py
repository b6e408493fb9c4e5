"""Options, fixtures and the results table of the benchmark suite.

Run with ``python -m pytest benchmarks --benchmark-enable [--bench-size 1m,10m,40m]``.
The ordinary ``pytest`` run neither collects nor runs these (``testpaths = ["tests"]``,
``--benchmark-skip``).
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pytest

from benchmarks.scans import SIZES, BenchScan, bench_scan

T = TypeVar("T")

PRESETS = ("thesis", "physics")
#: Timed rounds per size; the table reports the fastest round (the least disturbed one
#: on a shared machine).
ROUNDS = {"1m": 3, "10m": 2, "40m": 2, "200m": 1}
#: Sizes run only as jobs in fresh processes (read + detect + write, and the floor): the
#: in-process benchmarks would hold laspy's LasData of the floor and the read scan at
#: once (9 GB at 200 M points) before detect starts.
JOB_ONLY = {"200m"}
RESULTS = pytest.StashKey[dict[tuple[str, str], dict[str, Any]]]()
#: Rows of the project table (benchmarks/test_project.py): one dict per run.
PROJECTS = pytest.StashKey[list[dict[str, Any]]]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("glasscore benchmarks")
    group.addoption("--bench-size", default=None,
                    help="comma-separated scan sizes out of " + ", ".join(SIZES)
                         + " (default: $GLASSCORE_BENCH_SIZE or 1m)")
    group.addoption("--bench-rounds", type=int, default=None,
                    help="timed rounds per benchmark (default: 3 at 1m, 2 above)")
    group.addoption("--bench-table", default=None,
                    help="also write the results table (Markdown) to this file")
    group.addoption("--bench-large-stations", default="",
                    help="size (10m or 40m) of the two stations of the worker-memory run "
                         "(default: not run)")
    group.addoption("--bench-stations", default="10",
                    help="comma-separated station counts of the cost-per-station runs "
                         "(small stations; default 10, the full run 10,50,200)")


def bench_sizes(config: pytest.Config) -> list[str]:
    raw = config.getoption("--bench-size") or os.environ.get("GLASSCORE_BENCH_SIZE") or "1m"
    sizes = [s.strip().lower() for s in raw.split(",") if s.strip()]
    unknown = [s for s in sizes if s not in SIZES]
    if unknown:
        raise pytest.UsageError(f"--bench-size: unknown size(s) {unknown}; "
                                f"expected a comma-separated list of {list(SIZES)}")
    return sizes


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config: pytest.Config) -> None:
    config.stash[RESULTS] = {}
    config.stash[PROJECTS] = []
    config.addinivalue_line("markers", "job: a benchmark run in a fresh process")
    # pyproject's addopts skip benchmarks in the ordinary run; --benchmark-enable here
    # means "run them" (this runs before pytest-benchmark reads its options).
    if config.getoption("benchmark_enable", default=False):
        config.option.benchmark_skip = False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    keep, drop = [], []
    for item in items:
        size = getattr(item, "callspec", None) and item.callspec.params.get("size")
        is_job = item.get_closest_marker("job") is not None
        (drop if size in JOB_ONLY and not is_job else keep).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "size" in metafunc.fixturenames:
        metafunc.parametrize("size", bench_sizes(metafunc.config), scope="session")
    if "preset" in metafunc.fixturenames:
        metafunc.parametrize("preset", PRESETS)
    if "n_stations" in metafunc.fixturenames:
        raw = str(metafunc.config.getoption("--bench-stations"))
        metafunc.parametrize("n_stations", [int(v) for v in raw.split(",") if v.strip()])


@dataclass
class SizeState:
    """What the benchmarks of one size share: the scan, loaded once, and stage outputs."""

    scan: BenchScan
    loaded: Any = None
    cache: dict[str, Any] = field(default_factory=dict)

    def points(self) -> Any:
        if self.loaded is None:
            from glasscore.io import read_scan

            self.loaded = read_scan(self.scan.path)
        return self.loaded


@pytest.fixture(scope="session")
def _states() -> Iterator[dict[str, SizeState]]:
    yield {}


@pytest.fixture()
def state(size: str, _states: dict[str, SizeState]) -> SizeState:
    """The shared state of ``size``; the other sizes' arrays are released."""
    for other in [k for k in _states if k != size]:
        del _states[other]
    if size not in _states:
        _states[size] = SizeState(scan=bench_scan(size))
    return _states[size]


@pytest.fixture()
def rounds(request: pytest.FixtureRequest, size: str) -> int:
    n = request.config.getoption("--bench-rounds")
    return int(n) if n else ROUNDS[size]


@pytest.fixture()
def timed(benchmark: Any, rounds: int, request: pytest.FixtureRequest,
          size: str) -> Callable[..., Any]:
    """``timed(key, fn, row=...)``: benchmark ``fn`` and record its fastest round."""

    def run(key: str, fn: Callable[[], T], *, row: str = "floor") -> T:
        times: list[float] = []

        def once() -> T:
            t0 = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t0)
            return out

        result: T = benchmark.pedantic(once, rounds=rounds, iterations=1, warmup_rounds=0)
        record(request.config, size, row, key, min(times))
        return result

    return run


def record(config: pytest.Config, size: str, row: str, key: str, value: Any) -> None:
    """Put one value into the results table (row = ``floor``, ``io`` or a preset)."""
    config.stash[RESULTS].setdefault((size, row), {})[key] = value


# --------------------------------------------------------------------------- table

def machine() -> str:
    model = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
        with open("/proc/meminfo", encoding="utf-8") as fh:
            mem_kb = int(fh.readline().split()[1])
    except OSError:
        mem_kb = 0
    return (f"{model}, {os.cpu_count()} cores, {mem_kb / 2**20:.1f} GiB RAM, "
            f"Python {platform.python_version()}, numpy {np.__version__}")


def _f(v: Any, fmt: str = "{:.2f}") -> str:
    return fmt.format(v) if isinstance(v, int | float) else "—"


def results_table(results: dict[tuple[str, str], dict[str, Any]]) -> str:
    """The Markdown table of one run (see BENCHMARKS.md for the column definitions)."""
    sizes = [s for s in SIZES if any(k[0] == s for k in results)]
    head = ("| size | points | preset | read | projection | candidates | regions | clusters "
            "| openings | detect | write | **total** | floor (read+range+write) "
            "| **total/floor** | job peak RSS | RSS / XYZ |")
    lines = [f"Machine: {machine()}", "", head, "|" + "---|" * 16]
    for s in sizes:
        io = results.get((s, "io"), {})
        fl = results.get((s, "floor"), {})
        floor_total = None
        if all(k in fl for k in ("read", "range", "write")):
            floor_total = fl["read"] + fl["range"] + fl["write"]
        for preset in PRESETS:
            r = results.get((s, preset))
            if not r:
                continue
            total = None
            if "detect" in r and "read" in io and "write" in io:
                total = io["read"] + r["detect"] + io["write"]
                r["total"] = total
            elif s in JOB_ONLY and "job_total" in r:  # the job's own read + detect + write
                total = r["job_total"]
                if floor_total is None and "job_total" in fl:
                    floor_total = fl["job_total"]
            ratio = total / floor_total if total and floor_total else None
            rss, xyz = r.get("peak_rss_bytes"), r.get("xyz_bytes")
            lines.append(
                f"| {s} | {_f(r.get('n_points'), '{:,}')} | {preset} | {_f(io.get('read'))} "
                f"| {_f(r.get('projection'))} | {_f(r.get('candidates'))} "
                f"| {_f(r.get('regions'))} | {_f(r.get('clusters'))} | {_f(r.get('openings'))} "
                f"| {_f(r.get('detect'))} | {_f(io.get('write'))} | **{_f(total)}** "
                f"| {_f(floor_total)} ({_f(fl.get('read'))}+{_f(fl.get('range'))}"
                f"+{_f(fl.get('write'))}) | **{_f(ratio)}** "
                f"| {_f(rss / 2**30 if rss else None, '{:.2f} GiB')} "
                f"| {_f(rss / xyz if rss and xyz else None)} |")
    lines.append("")
    for s in sizes:
        cli, n = results.get((s, "cli"), {}), results.get((s, "physics"), {}).get("n_points")
        if "peak_rss_bytes" in cli:
            per = f" = {cli['peak_rss_bytes'] / (24 * n):.2f} x XYZ" if n else ""
            lines.append(f"glasscore detect at {s} (physics, every output written): peak RSS "
                         f"{cli['peak_rss_bytes'] / 1e6:.0f} MB{per}, "
                         f"{cli.get('job_total', float('nan')):.2f} s.")
    for preset in PRESETS:
        j40, j200 = (results.get((s, preset), {}).get("job_total") for s in ("40m", "200m"))
        n40, n200 = (results.get((s, preset), {}).get("n_points") for s in ("40m", "200m"))
        if j40 and j200:
            lines.append(f"Scaling {preset}: job(200m)/job(40m) = {j200 / j40:.2f}"
                         + (f" for {n200 / n40:.2f}x the points" if n40 and n200 else "")
                         + " (fresh processes: read + detect + write).")
    for preset in PRESETS:
        t10, t40 = (results.get((s, preset), {}).get("total") for s in ("10m", "40m"))
        d10, d40 = (results.get((s, preset), {}).get("detect") for s in ("10m", "40m"))
        n10, n40 = (results.get((s, preset), {}).get("n_points") for s in ("10m", "40m"))
        if t10 and t40 and n10 and n40:
            lines.append(f"Scaling {preset}: total(40m)/total(10m) = {t40 / t10:.2f}, "
                         f"detect(40m)/detect(10m) = {d40 / d10:.2f} "
                         f"for {n40 / n10:.2f}x the points.")
    return "\n".join(lines) + "\n"


def record_project(config: pytest.Config, row: dict[str, Any]) -> None:
    """One row of the project table (a ``glasscore detect`` over a project)."""
    config.stash[PROJECTS].append(row)


def projects_table(rows: list[dict[str, Any]]) -> str:
    """The Markdown table of the project runs (see BENCHMARKS.md)."""
    lines = [f"Machine: {machine()}", "",
             "| run | stations | points per station | workers | seconds | seconds per station "
             "| ratio to 1 worker | worker peak RSS | worker RSS / XYZ |",
             "|" + "---|" * 9]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['stations']} | {r['points_per_station']:,} | {r['workers']} "
            f"| {r['seconds']:.1f} | {r['seconds'] / r['stations']:.2f} "
            f"| {_f(r.get('ratio'))} | {r['worker_peak_rss'] / 2**20:.0f} MiB "
            f"| {r['worker_peak_rss'] / (24 * r['points_per_station']):.1f} |")
    return "\n".join(lines) + "\n"


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int,
                            config: pytest.Config) -> None:
    projects = config.stash.get(PROJECTS, [])
    if projects:
        terminalreporter.section("glasscore project table")
        terminalreporter.write(projects_table(projects))
    results = config.stash.get(RESULTS, {})
    if not results:
        return
    table = results_table(results)
    terminalreporter.section("glasscore benchmark table")
    terminalreporter.write(table)
    out = config.getoption("--bench-table")
    if out:
        Path(out).write_text(table, encoding="utf-8")
