"""One benchmark job in a fresh process, for its peak resident memory.

``python -m benchmarks.job detect SCAN OUT.las --preset NAME`` reads the scan with
:func:`glasscore.io.read_scan`, runs :func:`glasscore.detect` and writes the labelled
points with :func:`glasscore.io.write_labelled_las` (what ``glasscore detect`` does, less
the PLY, OBJ, JSON and images); ``python -m benchmarks.job floor SCAN OUT.las`` runs the floor
(:mod:`benchmarks.floor`); ``python -m benchmarks.job cli SCAN OUTDIR --preset NAME`` runs
``glasscore detect SCAN --out OUTDIR`` itself (every output written, the position check
included). Each prints one JSON line: seconds per step, the peak resident set size
(``VmHWM`` of ``/proc/self/status``, bytes) and result counts.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any


def peak_rss_bytes() -> int:
    """``VmHWM`` of this process in bytes (Linux)."""
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM line in /proc/self/status")


def run_detect(scan_path: Path, out: Path, preset: str) -> dict[str, Any]:
    from glasscore import detect
    from glasscore.io import read_scan, write_labelled_las
    from glasscore.outputs import resolve_scanner
    from glasscore.params import get_preset

    t0 = time.perf_counter()
    scan = read_scan(scan_path)
    t1 = time.perf_counter()
    res = detect(scan.points, scanner=resolve_scanner(scan), params=get_preset(preset),
                 intensity=scan.intensity, return_number=scan.return_number)
    t2 = time.perf_counter()
    write_labelled_las(out, scan, {"glass_window_id": res.window_id, "glass_score": res.score,
                                   "glass_candidate_id": res.candidate_id})
    t3 = time.perf_counter()
    return {"read_s": t1 - t0, "detect_s": t2 - t1, "write_s": t3 - t2, "total_s": t3 - t0,
            "stages_s": res.timings_s, "n_points": int(scan.points.shape[0]),
            "n_labels": int(res.window_id.shape[0]), "n_windows": len(res.windows),
            "xyz_bytes": int(scan.points.nbytes)}


def run_cli(scan_path: Path, out: Path, preset: str) -> dict[str, Any]:
    import contextlib
    import io

    from glasscore.cli import main

    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        status = main(["detect", str(scan_path), "--out", str(out), "--overwrite",
                       "--no-progress", "--preset", preset])
    t1 = time.perf_counter()
    if status != 0:
        raise SystemExit(f"glasscore detect ended with status {status}")
    doc = json.loads((out / "windows.json").read_text(encoding="utf-8"))
    n = int(doc["n_points"])
    return {"total_s": t1 - t0, "stages_s": doc["timings_s"], "n_points": n,
            "n_windows": len(doc["windows"]), "xyz_bytes": 24 * n}


def run_floor(scan_path: Path, out: Path) -> dict[str, Any]:
    from benchmarks import floor
    from glasscore.io import read_sidecar_scanner

    scanner = read_sidecar_scanner(scan_path)
    if scanner is None:
        raise SystemExit(f"no {scan_path.stem}.scanner.txt beside {scan_path}")
    t0 = time.perf_counter()
    las = floor.read(scan_path)
    t1 = time.perf_counter()
    r = floor.ranges(las, scanner)
    t2 = time.perf_counter()
    floor.write(las, out, floor.zero_labels(len(r)))
    t3 = time.perf_counter()
    return {"read_s": t1 - t0, "range_s": t2 - t1, "write_s": t3 - t2, "total_s": t3 - t0,
            "n_points": int(r.shape[0])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.job", description=__doc__)
    ap.add_argument("mode", choices=["detect", "cli", "floor"])
    ap.add_argument("scan", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--preset", default="thesis")
    args = ap.parse_args(argv)
    if args.mode == "detect":
        info = run_detect(args.scan, args.out, args.preset)
    elif args.mode == "cli":
        info = run_cli(args.scan, args.out, args.preset)
    else:
        info = run_floor(args.scan, args.out)
    info["peak_rss_bytes"] = peak_rss_bytes()
    sys.stdout.write(json.dumps(info) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
