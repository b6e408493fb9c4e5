"""Write a simulated scene folder: scan, scanner sidecar, scene description, truth.

Layout::

    DIR/<name>.laz            the scan: x, y, z, intensity (and, with the optical
                              model, return_number / number_of_returns)
    DIR/<name>.scanner.txt    "x y z" (world coordinates)
    DIR/scene.json            the scene description used, plus a "simulation" block
                              (step or pattern, seed, physics preset and settings)
    DIR/truth/regions.json    regions (kind, rectangle, cloud file) and openings
    DIR/truth/region_001.las  hand-cut-like cloud of region 1, ...
    DIR/truth/points.npz      per scan point, in the scan's order: ``kind`` (uint8,
                              :class:`~.scan.ReturnKind`: 0 direct, 1 seen through
                              glass, 2 pane return, 3 reflection/ghost, 4 mixed pixel)
                              and ``pane`` (int16, index into regions.json's panes by
                              ``id - 1`` of the pane the ray met first, -1 none):
                              the truth for point-level scores of glass and ghost points
                              (:func:`load_point_truth`)
    DIR/truth/model.ifc       the scene as an IFC4 building model: walls, slabs, a window,
                              door or mirror per region, the open passages, in the
                              scan's world frame through IfcMapConversion
                              (:mod:`.ifc_scene`); written only where IfcOpenShell
                              (``glasscore[ifc]``) can be imported: without it the folder
                              is the same but for this file

Everything is written into a temporary folder beside ``DIR`` and renamed into place at
the end; a non-empty ``DIR`` is only replaced with ``overwrite=True``.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import OutputError
from glasscore.io import atomic_path

from .model import Scene
from .physics import PhysicsParams, preset_name, resolve_physics
from .raycast import RayGrid, ScanPattern
from .scan import (
    LAS_SCALE,
    Progress,
    ReturnKind,
    ScanChunk,
    las_offsets,
    resolve_pattern,
    stream_scan_to_las,
    write_las_points,
)
from .truth import GROW_M, MIN_CUT_POINTS, SLAB_M, pane_regions, regions_document

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SceneFolder:
    """What :func:`write_scene_folder` wrote.

    Attributes
    ----------
    paths : dict of str to Path
        ``scan``, ``scanner``, ``scene``, ``regions``, ``points`` and ``region_001``...
        (final paths).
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


def write_scene_folder(scene: Scene, out_dir: str | os.PathLike[str], /, *,
                       step_deg: float | None = None,
                       physics: PhysicsParams | str | None = None, seed: int | None = None,
                       overwrite: bool = False, progress: Progress | None = None,
                       compress: bool = True, pattern: ScanPattern | str | None = None,
                       ) -> SceneFolder:
    """Simulate ``scene`` and write the scene folder with its ground truth.

    Parameters
    ----------
    scene : Scene
    out_dir : path-like
        The folder to create (parents are created).
    step_deg : float, optional
        Angular step of the TLS grid, degrees (with ``pattern="ring64"``: its azimuth
        step, default 0.6).
    physics : PhysicsParams or str, optional
        A model or a preset name; default ``legacy`` (what the committed suite uses).
    pattern : RayGrid, RingGrid or str, optional
        ``"tls"`` (default, with ``step_deg``), ``"ring64"`` or a grid.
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
        With ``paths["model"]``, ``truth/model.ifc``, where IfcOpenShell is installed
        (without it no model is written and the rest of the folder is the same).
    """
    out = Path(out_dir)
    phys = resolve_physics(physics)
    preset = physics if isinstance(physics, str) else preset_name(phys)
    grid = resolve_pattern(pattern, step_deg, phys)
    with staged_folder(out, overwrite=overwrite) as tmp:
        result = _write_into(scene, tmp, grid=grid, physics=phys, preset=preset, seed=seed,
                             progress=progress, compress=compress)
        result = _with_model(scene, tmp, result)
    return moved(result, tmp, out)


def _with_model(scene: Scene, folder: Path, result: SceneFolder, /) -> SceneFolder:
    """``result`` and ``truth/model.ifc`` (:mod:`.ifc_scene`; the panes too few points
    show are left out, as ``regions.json`` lists them unseen), where IfcOpenShell can be
    imported; else ``result`` as it is."""
    from .ifc_scene import MODEL_FILE, write_scene_ifc

    try:
        import ifcopenshell.api  # noqa: F401
    except ImportError as exc:
        log.info("%s: IfcOpenShell cannot be imported (%s), so no truth/%s is written "
                 "(pip install 'glasscore[ifc]')", scene.name, exc, MODEL_FILE)
        return result
    unseen = [k for k, n in enumerate(result.region_points) if n < MIN_CUT_POINTS]
    path = write_scene_ifc(scene, folder / "truth" / MODEL_FILE, leave_out=unseen)
    return SceneFolder({**result.paths, "model": path}, result.n_points,
                       result.region_points)


@contextmanager
def staged_folder(out: Path, /, *, overwrite: bool) -> Iterator[Path]:
    """A temporary folder beside ``out`` (refused like ``out`` itself, see
    :func:`check_output_dir`) that replaces ``out`` when the block succeeds and is
    removed when it fails."""
    check_output_dir(out, overwrite=overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    ok = False
    try:
        yield tmp
        _swap_into_place(tmp, out)
        ok = True
    finally:
        if not ok:
            shutil.rmtree(tmp, ignore_errors=True)


def moved(result: SceneFolder, tmp: Path, out: Path, /) -> SceneFolder:
    """``result``, written into ``tmp``, with its paths in ``out``."""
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


def _write_into(scene: Scene, folder: Path, *, grid: ScanPattern, physics: PhysicsParams,
                preset: str, seed: int | None, progress: Progress | None, compress: bool,
                keep_small: bool = False) -> SceneFolder:
    """The folder's files; with ``keep_small`` also the region clouds below
    ``MIN_CUT_POINTS`` (a survey joins its stations' clouds before it decides)."""
    regions = pane_regions(scene)
    offsets = las_offsets(scene)
    truth_ints: list[list[NDArray[np.int32]]] = [[] for _ in regions]
    truth_int: list[list[NDArray[np.uint16]]] = [[] for _ in regions]
    truth_ret: list[list[NDArray[np.int8]]] = [[] for _ in regions]
    point_kind: list[NDArray[np.uint8]] = []
    point_pane: list[NDArray[np.int16]] = []
    returns = physics.multi_return

    def collect(ints: NDArray[np.int32], xyz: NDArray[np.float64], iu: NDArray[np.uint16],
                chunk: ScanChunk) -> None:
        point_kind.append(chunk.kind.astype(np.uint8))
        point_pane.append(chunk.pane.astype(np.int16))
        for k, reg in enumerate(regions):
            m = reg.mask(xyz, grow_m=GROW_M, slab_m=SLAB_M)
            if m.any():
                truth_ints[k].append(ints[m])
                truth_int[k].append(iu[m])
                truth_ret[k].append(np.stack([chunk.return_number[m],
                                              chunk.number_of_returns[m]]))

    scan_path = folder / f"{scene.name}{'.laz' if compress else '.las'}"
    n_points = stream_scan_to_las(scene, scan_path, pattern=grid, physics=physics,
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
        if keep_small and ints.shape[0] > 0:
            pass
        elif ints.shape[0] < MIN_CUT_POINTS:
            log.warning("region %d (%s) of %s has %d scan points: listed as unseen", k + 1,
                        regions[k].label, scene.name, ints.shape[0])
            continue
        ret = None
        if returns:
            rn = np.concatenate(truth_ret[k], axis=1)
            ret = (rn[0], rn[1])
        paths[f"region_{k + 1:03d}"] = write_las_points(truth_dir / name, ints, iu, offsets,
                                                        ret)
    points_path = truth_dir / POINT_TRUTH_FILE
    with atomic_path(points_path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(
                fh, kind=np.concatenate(point_kind) if point_kind else np.zeros(0, np.uint8),
                pane=np.concatenate(point_pane) if point_pane else np.zeros(0, np.int16))
    paths["points"] = points_path
    regions_path = truth_dir / "regions.json"
    _write_text(regions_path, json.dumps(regions_document(scene, files, counts), indent=1) + "\n")
    paths["regions"] = regions_path
    doc = scene.to_json()
    sim: dict[str, object] = {}
    if isinstance(grid, RayGrid):
        sim["step_deg"] = float(grid.step_deg)
    else:  # the suite cache reads step_deg: a ring pattern's azimuth step
        sim["step_deg"] = float(grid.azimuth_step_deg)
    sim["pattern"] = grid.describe()
    doc["simulation"] = {
        **sim,
        "seed": int(seed if seed is not None else (scene.seed or 0)),
        "n_points": int(n_points),
        "las_scale": LAS_SCALE,
        "las_offsets": [float(x) for x in offsets],
        "scanner_world": [float(x) for x in scene.scanner_world],
        "physics_preset": preset,
        "physics": physics.to_dict(),
        "truth": {"grow_m": GROW_M, "slab_m": SLAB_M,
                  "points": {"file": f"truth/{POINT_TRUTH_FILE}",
                             "kinds": {str(int(k)): k.name.lower() for k in ReturnKind}}},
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


def simulate_scene(layout: str, /, *, step_deg: float | None = None,
                   out_dir: str | os.PathLike[str],
                   seed: int = 0, name: str | None = None,
                   origin: tuple[float, float, float] | None = None,
                   rotation_deg: float | None = None, overwrite: bool = False,
                   physics: PhysicsParams | str | None = None,
                   progress: Progress | None = None,
                   pattern: ScanPattern | str | None = None) -> SceneFolder:
    """Generate a built-in layout and write its scene folder (one call for suites).

    Parameters
    ----------
    layout : str
        ``office``, ``hall``, ``corridor``, ``mirror_room`` or ``glass_corridor``.
    step_deg : float, optional
        Angular step, degrees (see :func:`write_scene_folder`).
    out_dir : path-like
    seed : int
        Layout and noise seed.
    name : str, optional
        File stem of the scan (default: the layout name).
    origin, rotation_deg : optional
        World transform of the local frame.
    overwrite, physics, progress, pattern
        As for :func:`write_scene_folder`.
    """
    from .scenes import build_scene

    scene = build_scene(layout, seed=seed, origin=origin, rotation_deg=rotation_deg or 0.0,
                        name=name)
    return write_scene_folder(scene, out_dir, step_deg=step_deg, physics=physics, seed=seed,
                              overwrite=overwrite, progress=progress, pattern=pattern)


POINT_TRUTH_FILE = "points.npz"


def load_point_truth(folder: str | os.PathLike[str], /) -> dict[str, NDArray[np.generic]]:
    """The per-point truth of a scene folder (``truth/points.npz``): ``kind`` and
    ``pane``, one entry per scan point in the scan file's order.

    Point-level glass and ghost labels are ``kind == ReturnKind.PANE`` and
    ``kind == ReturnKind.REFLECTED``.
    """
    path = Path(folder) / "truth" / POINT_TRUTH_FILE
    if not path.is_file():
        raise OutputError(f"{path} does not exist (a scene folder of an older simulator?)")
    with np.load(path) as z:
        return {k: z[k] for k in z.files}
