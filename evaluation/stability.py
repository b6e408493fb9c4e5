"""How much a detection moves when its input barely changes.

``python -m glasscore.evaluation.stability SCAN [SCAN ...] [--scanner X Y Z] [--moves N]``
runs the default preset on each scan as given, with the scanner position rounded to
float32 (what CloudCompare's sensor stores), with the points rounded to float32 after a
Global Shift (what CloudCompare holds), and with the scanner moved ``N`` times by a
random 0.2-1 mm. Per run it prints how many windows came out, how far the farthest
window centre moved, and the share of points whose label (window or not) stayed.
The target of the stability tests is the same windows, centres within 1 cm, and 99.9 %
of the labels.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

import glasscore
from glasscore.errors import GlassError


def _compare(base: glasscore.DetectionResult, other: glasscore.DetectionResult
             ) -> tuple[int, float, float]:
    """Windows of ``other``, the farthest any base window's centre moved (m; inf when the
    counts differ and a window has no counterpart), and the share of unchanged labels."""
    same = float(np.mean((base.window_id > 0) == (other.window_id > 0)))
    a = np.array([w.center for w in base.windows]).reshape(-1, 3)
    b = np.array([w.center for w in other.windows]).reshape(-1, 3)
    if len(a) == 0 or len(b) == 0:
        moved = 0.0 if len(a) == len(b) else float("inf")
    else:
        d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
        moved = float(max(d.min(axis=1).max(), d.min(axis=0).max()))
    return len(other.windows), moved, same


def probe(path: Path, scanner: NDArray[np.float64] | None, *, moves: int, seed: int,
          ) -> list[tuple[str, int, float, float]]:
    """The rows ``(run, windows, centre moved m, labels unchanged)`` of one scan."""
    scan = glasscore.read_scan(path)
    s = glasscore.resolve_scanner(scan, explicit=scanner)
    params = glasscore.get_preset()

    def run(points: NDArray[np.float64], at: NDArray[np.float64]) -> glasscore.DetectionResult:
        return glasscore.detect(points, scanner=at, params=params, intensity=scan.intensity,
                                return_number=scan.return_number)

    base = run(scan.points, s)
    rows = [("as given", len(base.windows), 0.0, 1.0)]
    # CloudCompare holds both in float32 relative to the cloud's Global Shift
    shift = np.floor(np.nanmin(scan.points, axis=0))
    rows.append(("sensor as float32", *_compare(base, run(
        scan.points, (s - shift).astype(np.float32).astype(np.float64) + shift))))
    rounded = (scan.points - shift).astype(np.float32).astype(np.float64) + shift
    rows.append(("points as float32", *_compare(base, run(rounded, s))))
    rng = np.random.default_rng(seed)
    for _ in range(moves):
        d = rng.normal(size=3)
        d *= 0.001 * rng.uniform(0.2, 1.0) / np.linalg.norm(d)
        label = f"moved {np.linalg.norm(d) * 1000:.2f} mm"
        rows.append((label, *_compare(base, run(scan.points, s + d))))
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m glasscore.evaluation.stability",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("scans", nargs="+", type=Path, metavar="SCAN")
    ap.add_argument("--scanner", type=float, nargs=3, metavar=("X", "Y", "Z"),
                    help="scanner position of every scan (else its pose or sidecar)")
    ap.add_argument("--moves", type=int, default=4, help="random moves of 0.2-1 mm (4)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    try:
        for path in args.scans:
            given = None if args.scanner is None else np.asarray(args.scanner, dtype=float)
            for name, n, moved, same in probe(path, given, moves=args.moves, seed=args.seed):
                print(f"{path.name:24s} {name:20s} {n:4d} windows  centres moved "
                      f"{moved * 100:6.1f} cm  labels unchanged {same * 100:8.3f} %")
    except GlassError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
