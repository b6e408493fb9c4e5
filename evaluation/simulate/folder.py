"""Write a simulated scene folder: scan, scanner sidecar, scene description, truth.

Layout::

    DIR/<name>.laz            the scan: x, y, z, intensity only
    DIR/<name>.scanner.txt    "x y z" (world coordinates)
    DIR/scene.json            the scene description used, plus a "simulation" block
    DIR/truth/regions.json    regions (kind, rectangle, cloud file) and openings
    DIR/truth/region_001.las  hand-cut-like cloud of region 1, ...

Everything is written into a temporary folder beside ``DIR`` and renamed into place at
the end; a non-empty ``DIR`` is only replaced with ``overwrite=True``.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import OutputError
from glasscore.io import atomic_path

from .model import Scene
from .physics import PhysicsParams
from .scan import LAS_SCALE, Progress, ScanChunk, las_offsets, stream_scan_to_las, write_las_points
from .truth import GROW_M, MIN_CUT_POINTS, SLAB_M, pane_regions, regions_document

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SceneFolder:
    """What :func:`write_scene_folder` wrote.

    Attributes
    ----------
    paths : dict of str to Path
        ``scan``, ``scanner``, ``scene``, ``regions`` and ``region_001``... (final paths).
    n_points : int
        Points in the scan.
    region_points : list of int
        Points in each region's truth cloud.
    """

    paths: dict[str, Path]
    n_points: int
    region_points: list[int]


def check_output_dir(out_dir: Path, /, *, overwrite: bool) -> None:
    """Refuse a file, or a non-empty folder unless ``overwrite``."""
    if out_dir.exists():
        if not out_dir.is_dir():
            raise OutputError(f"--out {out_dir} exists and is not a folder")
        if any(out_dir.iterdir()) and not overwrite:
            raise OutputError(f"output folder {out_dir} is not empty; choose another folder "
                              "or pass --overwrite (overwrite=True)")


def _write_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_scene_folder(scene: Scene, out_dir: str | os.PathLike[str], /, *, step_deg: float,
                       physics: PhysicsParams | None = None, seed: int | None = None,
                       overwrite: bool = False, progress: Progress | None = None,
                       compress: bool = True) -> SceneFolder:
    """Simulate ``scene`` and write the scene folder with its ground truth.

    Parameters
    ----------
    scene : Scene
    out_dir : path-like
        The folder to create (parents are created).
    step_deg : float
        Angular step, degrees.
    physics : PhysicsParams, optional
    seed : int, optional
        Noise seed; defaults to ``scene.seed`` (or 0).
    overwrite : bool
        Replace a non-empty ``out_dir``.
    progress : callable(stage, fraction), optional
        Stages ``trace`` (per band) and ``write``.
    compress : bool
        Write the scan as ``.laz`` (default) or ``.las``.

    Returns
    -------
    SceneFolder
    """
    out = Path(out_dir)
    check_output_dir(out, overwrite=overwrite)
    phys = physics or PhysicsParams()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    ok = False
    try:
        result = _write_into(scene, tmp, step_deg=step_deg, physics=phys, seed=seed,
                             progress=progress, compress=compress)
        _swap_into_place(tmp, out)
        ok = True
    finally:
        if not ok:
            shutil.rmtree(tmp, ignore_errors=True)
    paths = {k: out / p.relative_to(tmp) for k, p in result.paths.items()}
    return SceneFolder(paths, result.n_points, result.region_points)


def _swap_into_place(tmp: Path, out: Path) -> None:
    if out.exists():
        trash = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
        os.replace(out, trash)
        os.replace(tmp, out)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.replace(tmp, out)


def _write_into(scene: Scene, folder: Path, *, step_deg: float, physics: PhysicsParams,
                seed: int | None, progress: Progress | None, compress: bool) -> SceneFolder:
    regions = pane_regions(scene)
    offsets = las_offsets(scene)
    truth_ints: list[list[NDArray[np.int32]]] = [[] for _ in regions]
    truth_int: list[list[NDArray[np.uint16]]] = [[] for _ in regions]

    def collect(ints: NDArray[np.int32], xyz: NDArray[np.float64], iu: NDArray[np.uint16],
                chunk: ScanChunk) -> None:
        for k, reg in enumerate(regions):
            m = reg.mask(xyz, grow_m=GROW_M, slab_m=SLAB_M)
            if m.any():
                truth_ints[k].append(ints[m])
                truth_int[k].append(iu[m])

    scan_path = folder / f"{scene.name}{'.laz' if compress else '.las'}"
    n_points = stream_scan_to_las(scene, scan_path, step_deg=step_deg, physics=physics,
                                  seed=seed, progress=progress, on_chunk=collect)
    truth_dir = folder / "truth"
    truth_dir.mkdir()
    paths: dict[str, Path] = {"scan": scan_path}
    files, counts = [], []
    for k in range(len(regions)):
        name = f"region_{k + 1:03d}.las"
        ints = (np.concatenate(truth_ints[k]) if truth_ints[k]
                else np.zeros((0, 3), dtype=np.int32))
        iu = np.concatenate(truth_int[k]) if truth_int[k] else np.zeros(0, dtype=np.uint16)
        files.append(name)
        counts.append(int(ints.shape[0]))
        if ints.shape[0] < MIN_CUT_POINTS:
            log.warning("region %d (%s) of %s has %d scan points: listed as unseen", k + 1,
                        regions[k].label, scene.name, ints.shape[0])
            continue
        paths[f"region_{k + 1:03d}"] = write_las_points(truth_dir / name, ints, iu, offsets)
    regions_path = truth_dir / "regions.json"
    _write_text(regions_path, json.dumps(regions_document(scene, files, counts), indent=1) + "\n")
    paths["regions"] = regions_path
    doc = scene.to_json()
    doc["simulation"] = {
        "step_deg": float(step_deg),
        "seed": int(seed if seed is not None else (scene.seed or 0)),
        "n_points": int(n_points),
        "las_scale": LAS_SCALE,
        "las_offsets": [float(x) for x in offsets],
        "scanner_world": [float(x) for x in scene.scanner_world],
        "physics": physics.to_dict(),
        "truth": {"grow_m": GROW_M, "slab_m": SLAB_M},
    }
    scene_path = folder / "scene.json"
    _write_text(scene_path, json.dumps(doc, indent=1) + "\n")
    paths["scene"] = scene_path
    sx, sy, sz = scene.scanner_world
    scanner_path = folder / f"{scene.name}.scanner.txt"
    _write_text(scanner_path, f"{sx:.6f} {sy:.6f} {sz:.6f}\n")
    paths["scanner"] = scanner_path
    if progress is not None:
        progress("write", 1.0)
    return SceneFolder(paths, n_points, counts)


def simulate_scene(layout: str, /, *, step_deg: float, out_dir: str | os.PathLike[str],
                   seed: int = 0, name: str | None = None,
                   origin: tuple[float, float, float] | None = None,
                   rotation_deg: float | None = None, overwrite: bool = False,
                   physics: PhysicsParams | None = None, progress: Progress | None = None,
                   ) -> SceneFolder:
    """Generate a built-in layout and write its scene folder (one call for suites).

    Parameters
    ----------
    layout : str
        ``office``, ``hall``, ``corridor`` or ``mirror_room``.
    step_deg : float
        Angular step, degrees.
    out_dir : path-like
    seed : int
        Layout and noise seed.
    name : str, optional
        File stem of the scan (default: the layout name).
    origin, rotation_deg : optional
        World transform of the local frame.
    overwrite, physics, progress
        As for :func:`write_scene_folder`.
    """
    from .scenes import build_scene

    scene = build_scene(layout, seed=seed, origin=origin, rotation_deg=rotation_deg or 0.0,
                        name=name)
    return write_scene_folder(scene, out_dir, step_deg=step_deg, physics=physics, seed=seed,
                              overwrite=overwrite, progress=progress)
