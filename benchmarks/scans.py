"""Simulated benchmark scans, generated once and cached outside git.

A size name (``1m``, ``10m``, ``40m``) fixes the angular step of a simulated scan of the
seeded ``office`` layout; the points come from
:func:`glasscore.evaluation.simulate.stream_scan_to_las`.
Files live in ``$GLASSCORE_BENCH_CACHE`` or ``benchmarks/.cache/``, named by layout, seed,
step and a hash of the simulator's source, so a change of the simulator regenerates them.
"""

from __future__ import annotations

import hashlib
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

log = logging.getLogger(__name__)

#: Size name -> angular step (degrees) of the simulated office scan; about 1.35 M,
#: 10.1 M, 41.6 M and 201 M points.
SIZES: dict[str, float] = {"1m": 0.2, "10m": 0.073, "13m": 0.0632, "40m": 0.036,
                           "200m": 0.0164}
LAYOUT = "office"
SEED = 1


@dataclass(frozen=True)
class BenchScan:
    """A cached benchmark scan: the LAS file, its scanner position and point count."""

    size: str
    path: Path
    scanner: NDArray[np.float64]
    n_points: int


def cache_dir() -> Path:
    """``$GLASSCORE_BENCH_CACHE`` or ``benchmarks/.cache`` (ignored by git)."""
    env = os.environ.get("GLASSCORE_BENCH_CACHE")
    return Path(env) if env else Path(__file__).resolve().parent / ".cache"


def simulator_hash() -> str:
    """First 10 hex digits of the SHA-256 of the simulator's source files."""
    import glasscore.evaluation.simulate as sim

    h = hashlib.sha256()
    for f in sorted(Path(sim.__file__).parent.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:10]


def bench_scan(size: str, /) -> BenchScan:
    """The cached scan of ``size``, simulating it first if needed (40 M: about a minute,
    200 M: about 4 GB of LAS and several minutes).

    Raises
    ------
    KeyError
        For an unknown size name.
    """
    import laspy

    from glasscore.evaluation.simulate import build_scene, stream_scan_to_las

    step = SIZES[size]
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{LAYOUT}-seed{SEED}-step{step:g}"
    path = folder / f"{stem}-{simulator_hash()}.las"
    side = path.with_name(path.stem + ".scanner.txt")
    scene = build_scene(LAYOUT, seed=SEED)
    if not (path.is_file() and side.is_file()):
        for old in folder.glob(f"{stem}-*"):  # scans of an older simulator
            old.unlink()
        log.info("simulating %s at %g deg into %s", LAYOUT, step, path)
        stream_scan_to_las(scene, path, step_deg=step, overwrite=True)
        side.write_text(" ".join(f"{v:.9f}" for v in scene.scanner_world) + "\n",
                        encoding="utf-8")
    with laspy.open(path) as reader:
        n = int(reader.header.point_count)
    scanner = np.loadtxt(side, dtype=np.float64).reshape(3)
    return BenchScan(size=size, path=path, scanner=scanner, n_points=n)
