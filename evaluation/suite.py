"""Run detection and scoring over many scenes: suites, preset comparisons and sweeps.

A *scene folder* is a folder with ``truth/regions.json`` and one scan (``<scene>.laz``
named by ``regions.json``'s ``scene``, or the folder's only scan file), with the scanner
position given as ``<stem>.scanner.txt`` (or an E57 pose). The simulator writes such
folders; a person can lay out real scans the same way.

A *suite definition* (``evaluation/suites/default.json``)::

    {"format": "glasscore.suite/1", "name": "default",
     "defaults": {"step_deg": 0.2},
     "scenes": [{"name": "office_s1", "layout": "office", "seed": 1, "step_deg": 0.2,
                 "origin": [x, y, z], "rotation_deg": 0.0}, ...]}

An entry may also name ``"physics"`` (a simulator preset, e.g. ``"real-glass-64"``) and
``"pattern"`` (``"tls"``, ``"ring64"`` or ``"ring64-offsets"``), passed to the simulator;
``evaluation/suites/realistic.json`` runs every layout with the calibrated glass model.

:func:`run_suite` writes, under its output folder, ``<preset>/detections/<scene>/`` (the
``glasscore detect`` output) and ``<preset>/`` reports
(:func:`glasscore.evaluation.report.write_report`),
plus ``comparison.{md,csv,json}`` side by side over the presets. Where a scene folder
has the simulator's per-point truth (``truth/points.npz``), the reports add point-level
scores of the glass points (the points of glass windows against the pane returns) and
the ghost points (the points ``--clean`` removes, i.e. the detection result's ghost
flags, against the reflections); every report counts the mirrors and passages reported
as glass (see :mod:`glasscore.evaluation.report`). :func:`run_sweep` writes
``runs/<value>/`` the same way and ``sweep.{md,csv,json,png}``.

Progress goes to an optional callback ``progress(message, fraction)`` (fraction of the
whole run, 0..1); nothing is printed.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
import re
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import GlassError
from glasscore.evaluation.matching import (
    IOU_THRESHOLDS,
    PRIMARY_IOU,
    DetectionSet,
    SceneScore,
    iou_key,
    load_detections,
    score_scene,
)
from glasscore.evaluation.report import (
    POINT_KINDS,
    atomic_write_text,
    plot_sweep,
    point_kind_scores,
    scores_document,
    write_report,
)
from glasscore.evaluation.truth import (
    SceneTruth,
    TruthError,
    load_truth,
    read_json,
    scene_tree,
)
from glasscore.io import SCAN_SUFFIXES

__all__ = [
    "SUITE_FORMAT",
    "LoadedScene",
    "SceneSpec",
    "SuiteError",
    "find_scene_dirs",
    "load_scene",
    "load_suite",
    "regenerate_scenes",
    "run_detection",
    "run_suite",
    "run_sweep",
    "scene_scan_path",
]

log = logging.getLogger(__name__)

SUITE_FORMAT = "glasscore.suite/1"
ProgressFn = Callable[[str, float], None]


class SuiteError(GlassError):
    """A suite definition or scene folder is missing or malformed."""


def _noop(message: str, fraction: float) -> None:
    return None


# --------------------------------------------------------------------------- suite files


@dataclass(frozen=True)
class SceneSpec:
    """One simulated scene of a suite definition."""

    name: str
    layout: str
    seed: int
    step_deg: float
    origin: tuple[float, float, float] | None = None
    rotation_deg: float | None = None
    options: dict[str, Any] = field(default_factory=dict)


def load_suite(path: str | Path, /) -> tuple[str, list[SceneSpec]]:
    """Read a suite definition.

    Returns
    -------
    name : str
    scenes : list of SceneSpec

    Raises
    ------
    SuiteError
        If the file is missing, not a ``glasscore.suite/1`` document, or a scene entry
        lacks ``layout``/``seed``/``step_deg`` or repeats a name.
    """
    p = Path(path)
    if not p.is_file():
        raise SuiteError(f"suite definition {p} does not exist")
    doc = read_json(p, SuiteError)
    if not isinstance(doc, dict) or doc.get("format") != SUITE_FORMAT:
        raise SuiteError(f"{p}: expected a JSON object with \"format\": \"{SUITE_FORMAT}\"")
    defaults = doc.get("defaults", {})
    specs: list[SceneSpec] = []
    for i, raw in enumerate(doc.get("scenes", [])):
        entry = {**defaults, **raw} if isinstance(raw, dict) else None
        if entry is None:
            raise SuiteError(f"{p}: scenes[{i}] must be an object")
        try:
            layout = str(entry.pop("layout"))
            seed = int(entry.pop("seed"))
            if layout == REAL_LAYOUT:  # a real scan: its own pattern, no step
                entry.pop("step_deg", None)
                step = 0.0
                if not isinstance(entry.get("scan"), str):
                    raise SuiteError(f"{p}: scenes[{i}]: a real background needs \"scan\", "
                                     "the scan's path under the real-data folder")
            else:
                step = float(entry.pop("step_deg"))
        except (KeyError, TypeError, ValueError):
            raise SuiteError(f"{p}: scenes[{i}] needs layout, seed and step_deg") from None
        name = str(entry.pop("name", f"{layout}_s{seed}"))
        if not re.fullmatch(r"[A-Za-z0-9_-]+", name):
            raise SuiteError(f"{p}: scenes[{i}]: name {name!r} may hold only letters, digits, "
                             "_ and -")
        origin = entry.pop("origin", None)
        rot = entry.pop("rotation_deg", None)
        specs.append(SceneSpec(
            name=name, layout=layout, seed=seed, step_deg=step,
            origin=None if origin is None else tuple(float(v) for v in origin),  # type: ignore[arg-type]
            rotation_deg=None if rot is None else float(rot), options=entry))
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise SuiteError(f"{p}: scene names repeat: {sorted(names)}")
    if not specs:
        raise SuiteError(f"{p}: the suite lists no scenes")
    return str(doc.get("name", p.stem)), specs


def _simulator() -> Callable[..., Any]:
    """A callable ``simulate(spec, out_dir, progress)`` over the simulator's library API.

    Uses :func:`glasscore.evaluation.simulate.build_scene` plus
    :func:`glasscore.evaluation.simulate.write_scene_folder`.
    """
    import glasscore.evaluation.simulate as sim

    def simulate(spec: SceneSpec, out_dir: Path, progress: ProgressFn) -> None:
        if spec.layout == REAL_LAYOUT:
            _real_background(spec, out_dir)
            return
        scene = sim.build_scene(spec.layout, seed=spec.seed, origin=spec.origin,
                                rotation_deg=spec.rotation_deg or 0.0, name=spec.name)
        options = dict(spec.options)
        if "mobile" in options:  # a mobile run along a path (simulate.building)
            path = options.pop("mobile")
            given = options.pop("input", None)
            if given == "merged":  # the run as a registered export (no times, no path)
                options["detect_input"] = "merged"
            options.pop("pattern", None)  # a mobile run is the 64-ring lidar's
            sim.write_mobile_folder(scene, out_dir, start=_path_point(scene, path["start"]),
                                    end=_path_point(scene, path["end"]),
                                    step_deg=spec.step_deg, seed=spec.seed, overwrite=True,
                                    progress=progress, **options)
            return
        if "stations" in options:  # a survey of several stations (simulate.building)
            sim.write_building_folder(scene, out_dir, step_deg=spec.step_deg, seed=spec.seed,
                                      overwrite=True, progress=progress,
                                      detect_input=str(options.pop("input", "e57")),
                                      **options)
            return
        sim.write_scene_folder(scene, out_dir, step_deg=spec.step_deg, seed=spec.seed,
                               overwrite=True, progress=progress, **options)

    return simulate


#: The layout name of a real scan with simulated glass (:mod:`.simulate.real_background`).
REAL_LAYOUT = "real"
#: Where the real scans of a suite's ``"scan"`` entries are looked up: this environment
#: variable, else the folder ``shared/realdata`` beside the repository.
REAL_DATA_ENV = "GLASSCORE_REALDATA"


def real_data_root() -> Path:
    """The folder the real scans of ``"layout": "real"`` entries are read from."""
    env = os.environ.get(REAL_DATA_ENV)
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "realdata"


def _real_background(spec: SceneSpec, out_dir: Path) -> None:
    from glasscore.evaluation.simulate.physics import resolve_physics
    from glasscore.evaluation.simulate.real_background import write_real_background_folder

    opts = dict(spec.options)
    path = real_data_root() / str(opts["scan"])
    if not path.is_file():
        raise SuiteError(f"real scan {path} of scene {spec.name} not found; set "
                         f"{REAL_DATA_ENV} to the folder that holds it")
    phys = resolve_physics(str(opts.get("physics", "real-glass-64")))
    phys = phys.with_overrides(dict(opts.get("physics_set", {})))
    write_real_background_folder(path, out_dir, name=spec.name, seed=spec.seed,
                                 n_panes=int(opts.get("panes", 2)), physics=phys,
                                 overwrite=True, spec=opts,
                                 labels=(Path(__file__).resolve().parents[1] / str(opts["labels"])
                                         if "labels" in opts else None),
                                 glass_wall=bool(opts.get("glass_wall", False)))


def _path_point(scene: Any, where: Any) -> tuple[float, float, float]:
    """A mobile path's end: ``[x, y, z]`` (local frame), ``"scanner"`` or
    ``"station N"`` (the layout's N-th station, 0 = the scanner)."""
    if isinstance(where, str):
        name, _, num = where.partition(" ")
        stations = scene.all_stations()
        k = 0 if name == "scanner" else int(num) if name == "station" and num.isdigit() else -1
        if not 0 <= k < len(stations):
            raise SuiteError(f"mobile path point {where!r}: expected [x, y, z], 'scanner' "
                             f"or 'station N' with N < {len(stations)}")
        return tuple(float(v) for v in stations[k])  # type: ignore[return-value]
    return (float(where[0]), float(where[1]), float(where[2]))


def regenerate_scenes(specs: Sequence[SceneSpec], scenes_dir: str | Path, /, *,
                      progress: ProgressFn | None = None, force: bool = False) -> list[Path]:
    """Write the suite's scene folders with the simulator (``scenes_dir/<name>/``).

    A folder whose ``scene.json`` records the same layout, seed, step, origin and
    rotation (and the same ``physics`` preset and ``pattern`` where the spec names them),
    and that has ``truth/regions.json``, is reused unless ``force``.

    Returns
    -------
    list of Path
        The scene folders, in suite order.
    """
    root = Path(scenes_dir)
    prog = progress or _noop
    simulate: Callable[..., Any] | None = None
    out: list[Path] = []
    for k, spec in enumerate(specs):
        d = root / spec.name
        if not force and _scene_is_current(d, spec):
            prog(f"scene {spec.name}: cached", (k + 1) / len(specs))
            out.append(d)
            continue
        if simulate is None:
            simulate = _simulator()
        prog(f"scene {spec.name}: simulating {spec.layout} seed {spec.seed} step "
             f"{spec.step_deg:g} deg", k / len(specs))

        def forward(stage: str, frac: float, *, k: int = k, name: str = spec.name) -> None:
            prog(f"scene {name}: {stage}", (k + min(max(frac, 0.0), 1.0)) / len(specs))

        simulate(spec, d, forward)
        out.append(d)
    return out


def _scene_is_current(d: Path, spec: SceneSpec) -> bool:
    sj = d / "scene.json"
    if not sj.is_file() or not (d / "truth" / "regions.json").is_file():
        return False
    try:
        doc = json.loads(sj.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    if not isinstance(doc, dict):
        return False
    sim: dict[str, Any] = doc.get("simulation") or {}
    try:
        step_raw: Any = sim.get("step_deg", doc.get("step_deg"))
        seed_raw: Any = sim.get("seed", doc.get("seed"))
        step, seed = float(step_raw), int(seed_raw)
        origin = np.asarray(doc.get("origin", [0.0, 0.0, 0.0]), dtype=np.float64)
        rotation = float(doc.get("rotation_deg", 0.0))
    except (TypeError, ValueError):
        return False
    want_origin = np.asarray(spec.origin or (0.0, 0.0, 0.0), dtype=np.float64)
    return (doc.get("layout") == spec.layout and doc.get("name") == spec.name
            and seed == spec.seed
            and (spec.layout == REAL_LAYOUT or abs(step - spec.step_deg) < 1e-9)
            and origin.shape == (3,) and bool(np.allclose(origin, want_origin))
            and abs(rotation - (spec.rotation_deg or 0.0)) < 1e-9
            and _options_match(sim, spec.options))


def _options_match(sim: Mapping[str, Any], options: Mapping[str, Any]) -> bool:
    """Whether a cached scene was simulated with a spec's options. Only the names of
    the physics preset and the scan pattern are compared (``scene.json`` records them);
    a spec with any other option is simulated again every time."""
    options = dict(options)
    if "real" in sim or "scan" in options:  # a real background: the spec it was made from
        return sim.get("real") == json.loads(json.dumps(options))
    if "mobile" in options:  # a mobile run: the path is in the name's scene.json
        options.pop("mobile")
        options.pop("input", None)
        options.pop("pattern", None)
        if "mobile" not in sim:
            return False
        options["pattern"] = "ring64"  # a mobile run is always the 64-ring lidar's
    stations = options.pop("stations", None)
    detect_input = options.pop("input", None)
    if stations is not None or "stations" in sim:
        listed = sim.get("stations") or []
        if stations is None or len(listed) != stations or sim.get("detect_input") != (
                detect_input or "e57"):
            return False
    if "thin_m" in options:
        thin = options.pop("thin_m")
        if sim.get("thin_m") != thin:
            return False
    if not options:
        return True
    if set(options) - {"physics", "pattern"} or not all(isinstance(v, str)
                                                         for v in options.values()):
        return False
    pattern = sim.get("pattern")
    name = pattern.get("pattern", "tls") if isinstance(pattern, dict) else "tls"
    return (sim.get("physics_preset") == options.get("physics", "legacy")
            and name == options.get("pattern", "tls"))


# --------------------------------------------------------------------------- scene folders


def find_scene_dirs(scenes_dir: str | Path, /) -> list[Path]:
    """Scene folders: ``scenes_dir`` itself or its subfolders with ``truth/regions.json``.

    Raises
    ------
    SuiteError
        If ``scenes_dir`` is not a folder or holds no scene folder.
    """
    root = Path(scenes_dir)
    if not root.is_dir():
        raise SuiteError(f"scenes folder {root} does not exist")
    if (root / "truth" / "regions.json").is_file():
        return [root]
    found = sorted(d for d in root.iterdir() if (d / "truth" / "regions.json").is_file())
    if not found:
        raise SuiteError(f"{root} holds no scene folder (a folder with truth/regions.json)")
    return found


def scene_scan_path(scene_dir: str | Path, /) -> Path:
    """The scan file of a scene folder.

    Raises
    ------
    SuiteError
        If there is none, or several and ``regions.json`` does not say which.
    """
    d = Path(scene_dir)
    name = None
    try:
        name = json.loads((d / "truth" / "regions.json").read_text(encoding="utf-8")).get("scene")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
        name = None
    scans = sorted(p for p in d.iterdir() if p.is_file() and p.suffix.lower() in SCAN_SUFFIXES
                   and not p.name.endswith(".scanner.txt"))
    if name:
        # a survey's folder holds the registered LAS and the E57 of posed scans: the
        # first suffix of SCAN_SUFFIXES (LAS) is the cloud the truth refers to
        named = sorted((p for p in scans if p.stem == name),
                       key=lambda p: SCAN_SUFFIXES.index(p.suffix.lower()))
        if named:
            return named[0]
    if len(scans) == 1:
        return scans[0]
    raise SuiteError(f"scene folder {d}: expected one scan file (or <scene>.laz), found "
                     f"{[p.name for p in scans] or 'none'}")


@dataclass
class LoadedScene:
    """A scene read once and shared by every run over it.

    ``point_kind`` is the per-point truth of a simulated scene (``truth/points.npz``,
    :class:`~glasscore.evaluation.simulate.ReturnKind` codes, scan order), or None.
    """

    name: str
    folder: Path
    scan: Any  # glasscore.io.Scan
    scanner: NDArray[np.float64]
    truth: SceneTruth
    point_kind: NDArray[np.uint8] | None = None
    #: A survey of several stations: the file detection runs on as a project (its E57,
    #: or its LAS with ``stations``), see :mod:`glasscore.building`; None for one scan.
    project: Path | None = None
    stations: Path | None = None
    trajectory: Path | None = None
    #: A registered export with no position anywhere: run as ``glasscore detect FILE``
    #: runs it (an estimate if sure enough, else the scanner-free method).
    export: bool = False


def _project_of(d: Path, scan_path: Path) -> tuple[Path | None, Path | None]:
    """A survey folder's detection input (``simulation.detect_input``), or Nones."""
    try:
        sim = json.loads((d / "scene.json").read_text(encoding="utf-8")).get("simulation")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
        return None, None
    if not isinstance(sim, dict) or not (sim.get("stations") or sim.get("mobile")):
        return None, None
    stem = scan_path.stem
    given = sim.get("detect_input", "e57")
    if given == "merged":  # a registered export: one file, run as glasscore detect does
        return None, None
    if sim.get("mobile"):
        return scan_path, d / f"{stem}.trajectory.csv"
    if given == "e57":
        return d / f"{stem}.e57", None
    if given == "las-estimated":  # no positions: each station's is estimated
        return scan_path, None
    return scan_path, d / f"{stem}.stations.csv"


def load_scene(scene_dir: str | Path, /, *, tolerance_m: float = 0.001) -> LoadedScene:
    """Read a scene folder's scan, scanner position and truth."""
    import glasscore
    from glasscore.evaluation.simulate.building import read_truth_scanner
    from glasscore.io import read_scan, read_sidecar_scanner

    d = Path(scene_dir)
    scan_path = scene_scan_path(d)
    scan = read_scan(scan_path)
    kept = read_truth_scanner(d)
    if read_sidecar_scanner(scan_path) is None and kept is not None:
        # a registered export: the detection input has no position; scoring uses the
        # one kept with the truth
        scanner = kept
    else:
        scanner = np.asarray(glasscore.resolve_scanner(scan), dtype=np.float64)
    tree = scene_tree(scan.points)
    truth = load_truth(d / "truth", scan.points, scanner=scanner, tolerance_m=tolerance_m,
                       scene=d.name, tree=tree)
    project, side = _project_of(d, scan_path)
    mobile = side is not None and side.name.endswith(".trajectory.csv")
    return LoadedScene(name=d.name, folder=d, scan=scan, scanner=scanner, truth=truth,
                       point_kind=_point_kind(d, len(scan.points)), project=project,
                       stations=None if mobile else side,
                       trajectory=side if mobile else None,
                       export=read_sidecar_scanner(scan_path) is None and kept is not None)


def _point_kind(d: Path, n_points: int) -> NDArray[np.uint8] | None:
    """``kind`` of ``d/truth/points.npz`` (one per scan point), or None without the file."""
    from glasscore.evaluation.simulate.folder import POINT_TRUTH_FILE, load_point_truth

    if not (d / "truth" / POINT_TRUTH_FILE).is_file():
        return None
    try:
        kind = np.asarray(load_point_truth(d)["kind"], dtype=np.uint8)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise SuiteError(f"scene {d.name}: cannot read truth/{POINT_TRUTH_FILE} ({exc})"
                         ) from None
    if kind.shape != (n_points,):
        raise SuiteError(f"scene {d.name}: truth/{POINT_TRUTH_FILE} holds {kind.size} point "
                         f"kinds but the scan {n_points} points: it belongs to another scan")
    return kind


def run_detection(scene: LoadedScene, out_dir: str | Path, /, *, preset: str,
                  overrides: Mapping[str, Any] | None = None,
                  progress: Callable[[str, float], None] | None = None) -> Path:
    """Detect the windows of a loaded scene and write glasscore's output folder."""
    return _detect(scene, out_dir, preset=preset, overrides=overrides, progress=progress)[0]


def _detect(scene: LoadedScene, out_dir: str | Path, /, *, preset: str,
            overrides: Mapping[str, Any] | None = None,
            progress: Callable[[str, float], None] | None = None,
            ) -> tuple[Path, NDArray[np.bool_] | None]:
    """:func:`run_detection`, also returning the result's ghost flags: exactly the
    points ``--clean`` leaves out of ``<stem>_clean.las`` (``write_outputs`` keeps
    ``~result.ghost``); None for a preset that finds no ghosts (``--clean`` refuses it)."""
    import glasscore
    from glasscore.params import get_preset, with_overrides

    params = get_preset(preset)
    if overrides:
        params = with_overrides(params, dict(overrides))
    if scene.project is not None:
        return _detect_project(scene, Path(out_dir), preset=preset, params=params,
                               progress=progress)
    scanner: Any = scene.scanner
    extra: dict[str, Any] | None = None
    if scene.export:  # no position: what glasscore detect FILE does
        from glasscore.params import Method
        from glasscore.station import reference_for

        ref = reference_for(scene.scan.points, given=None, source="none")
        scanner, extra = ref.position, {"scanner_info": ref.info}
        if scanner is None and params.pipeline.method is not Method.FACADE:
            preset = "facade"
            params = with_overrides(get_preset("facade"), dict(overrides or {}))
    result = glasscore.detect(scene.scan.points, scanner=scanner, params=params,
                              intensity=scene.scan.intensity, progress=progress,
                              return_number=scene.scan.return_number)
    out = Path(out_dir)
    glasscore.write_outputs(result, scene.scan, out, preset=preset, params=params,
                            overwrite=True, extra_json=extra)
    ghost = None if result.ghost is None else np.asarray(result.ghost, dtype=bool).copy()
    return out, ghost


def _detect_project(scene: LoadedScene, out: Path, *, preset: str, params: Any,
                    progress: Callable[[str, float], None] | None,
                    ) -> tuple[Path, NDArray[np.bool_] | None]:
    """A survey scene: every station run and fused as ``glasscore detect`` does."""
    from glasscore import building

    assert scene.project is not None
    cache = (out / building.CACHE_DIR).resolve()
    las = scene.project.suffix.lower() != ".e57"
    if scene.trajectory is not None:
        plan = building.plan_trajectory(scene.project, scene.scan, scene.trajectory,
                                        preset=preset, params=params, cache_dir=cache)
    else:
        plan = building.plan_scans(scene.project, preset=preset, params=params,
                                   cache_dir=cache, stations_file=scene.stations,
                                   scan=scene.scan if las else None)
    with building.dask_client(workers=2, scheduler=None) as client:
        results, failures = building.run_scans(plan.jobs, params=params, preset=preset,
                                               cache_dir=cache, client=client,
                                               progress=progress)
        if failures:
            raise SuiteError(f"scene {scene.name}: " + "; ".join(
                f"{f.job.name} failed: {f.message}" for f in failures))
        building.write_project(plan.jobs, results, out, source=scene.project,
                               display_source=str(scene.project), preset=preset,
                               params=params, cache_dir=cache, by=plan.by, overwrite=True,
                               stations=plan.stations, client=client)
    return out, building.ghost_flags(plan, cache, len(scene.scan.points))


def _score_run(scene: LoadedScene, det_dir: Path, tolerance_m: float
               ) -> tuple[SceneScore, DetectionSet]:
    ds = load_detections(det_dir, scene_points=scene.scan.points, tolerance_m=tolerance_m)
    return score_scene(scene.truth, ds), ds


@dataclass
class _Job:
    label: str
    preset: str
    overrides: dict[str, Any]
    out: Path
    scores: list[SceneScore] = field(default_factory=list)
    dets: dict[str, DetectionSet] = field(default_factory=dict)
    point_kinds: dict[str, dict[str, Any]] = field(default_factory=dict)


def _run_jobs(scene_dirs: Sequence[Path], jobs: Sequence[_Job], *, tolerance_m: float,
              progress: ProgressFn | None, plots: bool) -> None:
    prog = progress or _noop
    total = max(1, len(scene_dirs) * len(jobs))
    step = 0
    for d in scene_dirs:
        prog(f"{d.name}: reading scan and truth", step / total)
        try:
            scene = load_scene(d, tolerance_m=tolerance_m)
        except TruthError as exc:
            raise SuiteError(f"scene {d.name}: {exc}") from None
        for job in jobs:
            base = step / total

            def forward(stage: str, frac: float, *, job: _Job = job, base: float = base,
                        scene: LoadedScene = scene) -> None:
                prog(f"{scene.name} [{job.label}]: {stage}", base + min(max(frac, 0), 1) / total)

            prog(f"{scene.name} [{job.label}]: detecting", base)
            det_dir, ghost = _detect(scene, job.out / "detections" / scene.name,
                                     preset=job.preset, overrides=job.overrides,
                                     progress=forward)
            s, ds = _score_run(scene, det_dir, tolerance_m)
            job.scores.append(s)
            job.dets[s.scene] = ds
            if scene.point_kind is not None:
                job.point_kinds[s.scene] = point_kind_scores(
                    scene.point_kind, ds.detected_point_mask(len(scene.point_kind)), ghost)
            t = s.thresholds[PRIMARY_IOU]
            step += 1
            prog(f"{scene.name} [{job.label}]: TP {t.tp} FP {t.fp} FN {t.fn}", step / total)
    for job in jobs:
        write_report(job.scores, job.out, detections=job.dets,
                     meta={"preset": job.preset, "overrides": job.overrides,
                           "matching": {"tolerance_m": tolerance_m}}, plots=plots,
                     point_kinds=job.point_kinds)


def _summary_row(label: str, total: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {"run": label}
    micro, macro = total["micro"], total["macro"]
    for thr in IOU_THRESHOLDS:
        k = iou_key(thr)
        for m in ("tp", "fp", "fn", "precision", "recall", "f1"):
            row[f"{m}@{thr:g}"] = micro[k][m]
        row[f"macro_f1@{thr:g}"] = macro[k]["f1"]
    loc = micro.get("location_iou_0.5")
    if loc is not None:
        row["location_f1@0.5"] = loc["f1"]
    row["ap"] = micro["ap"]
    row["point_precision"] = micro["points"]["precision"]
    row["point_recall"] = micro["points"]["recall"]
    row["kind_accuracy"] = micro["kind_accuracy"]
    as_glass = micro.get("as_glass")
    if as_glass is not None:
        row["mirrors_as_glass"] = as_glass["mirrors"]
        row["openings_as_glass"] = as_glass["openings"]
    for key in POINT_KINDS:  # only where the scenes have truth/points.npz
        if key in micro:
            short = key.split("_")[0]
            for m in ("tp", "fp", "fn", "precision", "recall", "f1"):
                row[f"{short}_pt_{m}"] = micro[key][m]
    return row


_MD_COLUMNS = ("tp@0.5", "fp@0.5", "fn@0.5", "precision@0.5", "recall@0.5", "f1@0.5",
               "f1@0.25", "macro_f1@0.5", "location_f1@0.5", "ap", "point_precision",
               "point_recall",
               "kind_accuracy", "mirrors_as_glass", "openings_as_glass", "glass_pt_precision",
               "glass_pt_recall", "glass_pt_f1", "ghost_pt_precision", "ghost_pt_recall",
               "ghost_pt_f1")
_MD_NAMES = {"tp@0.5": "TP", "fp@0.5": "FP", "fn@0.5": "FN", "precision@0.5": "P@.5",
             "recall@0.5": "R@.5", "f1@0.5": "F1@.5", "f1@0.25": "F1@.25",
             "macro_f1@0.5": "macro F1@.5", "location_f1@0.5": "location F1@.5",
             "ap": "AP", "point_precision": "pt P",
             "point_recall": "pt R", "kind_accuracy": "kind acc",
             "mirrors_as_glass": "mirror→glass", "openings_as_glass": "opening→glass",
             "glass_pt_precision": "glass pt P", "glass_pt_recall": "glass pt R",
             "glass_pt_f1": "glass pt F1", "ghost_pt_precision": "ghost pt P",
             "ghost_pt_recall": "ghost pt R", "ghost_pt_f1": "ghost pt F1"}


def _write_summary(out: Path, stem: str, rows: list[dict[str, Any]], title: str) -> None:
    """``<stem>.md`` (the main columns, micro totals) and ``<stem>.csv`` (all columns).

    The mirror/opening-as-glass counts and the glass/ghost point scores are columns
    when the rows have them (the point scores only for scenes with ``points.npz``)."""
    first = next(iter(rows[0]))
    cols = [first, *(c for c in _MD_COLUMNS if any(c in r for r in rows))]
    md = [f"# {title}", "", "| " + " | ".join(_MD_NAMES.get(c, c) for c in cols) + " |",
          "|" + "|".join(["---"] + ["---:"] * (len(cols) - 1)) + "|"]
    for r in rows:
        md.append("| " + " | ".join("–" if r.get(c) is None else
                                    (f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]))
                                    for c in cols) + " |")
    atomic_write_text(out / f"{stem}.md", "\n".join(md) + "\n")
    buf = io.StringIO()
    fields = list(dict.fromkeys(k for r in rows for k in r))
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(out / f"{stem}.csv", buf.getvalue())


#: A station estimate counts as good within this distance of the scene's own position.
STATION_OK_M = 0.1


def estimate_stations(scene_dirs: Sequence[str | Path], out_dir: str | Path, /, *,
                      progress: ProgressFn | None = None) -> dict[str, Any]:
    """The station estimate (:func:`glasscore.station.estimate_station`) of every
    one-scan scene with a known position (its ``<stem>.scanner.txt``), against that
    position; writes ``stations.md`` and ``stations.json`` into ``out_dir``.

    Returns
    -------
    dict
        ``{"scenes": [{"scene", "n_points", "error_m", "dz_m", "sigma_m", "used"}],
        "within_m": STATION_OK_M, "n", "n_within", "median_error_m"}``; ``used`` is
        whether ``glasscore detect`` would run on the estimate (else the scanner-free
        method); a refused estimate has ``error_m`` null.
    """
    from glasscore.errors import ScannerPositionError
    from glasscore.io import read_scan, read_sidecar_scanner
    from glasscore.station import estimate_station, reference_for

    prog = progress or _noop
    rows: list[dict[str, Any]] = []
    dirs = [Path(d) for d in scene_dirs]
    for k, d in enumerate(dirs):
        prog(f"{d.name}: estimating the station", k / max(len(dirs), 1))
        path = scene_scan_path(d)
        project, _ = _project_of(d, path)
        if project is not None:
            continue  # several stations: the building suite's own figures
        scan = read_scan(path)
        true = read_sidecar_scanner(path)
        if true is None:
            continue
        try:
            est = estimate_station(scan.points)
        except ScannerPositionError:
            rows.append({"scene": d.name, "n_points": len(scan.points), "error_m": None,
                         "dz_m": None, "sigma_m": None, "used": False})
            continue
        ref = reference_for(scan.points, given=None, source="none")
        rows.append({"scene": d.name, "n_points": len(scan.points),
                     "error_m": round(float(np.linalg.norm(est.position - true)), 4),
                     "dz_m": round(float(est.position[2] - true[2]), 4),
                     "sigma_m": round(est.sigma_m, 4), "used": ref.position is not None})
    errors = [r["error_m"] for r in rows if r["error_m"] is not None]
    doc = {"format": "glasscore.stations/1", "within_m": STATION_OK_M, "scenes": rows,
           "n": len(rows), "n_within": sum(e <= STATION_OK_M for e in errors),
           "median_error_m": round(float(np.median(errors)), 4) if errors else None}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "stations.json", json.dumps(doc, indent=2) + "\n")
    md = ["# Station estimates (one-scan scenes with a known position)", "",
          f"{doc['n_within']} of {doc['n']} within {STATION_OK_M} m; median error "
          f"{doc['median_error_m']} m.", "",
          "| scene | points | error (m) | dz (m) | sigma (m) | used by detect |",
          "|---|---:|---:|---:|---:|---|"]
    for r in rows:
        md.append(f"| {r['scene']} | {r['n_points']:,} | "
                  + " | ".join("refused" if r[c] is None else f"{r[c]:.3f}"
                               for c in ("error_m", "dz_m", "sigma_m"))
                  + f" | {'yes' if r['used'] else 'no'} |")
    atomic_write_text(out / "stations.md", "\n".join(md) + "\n")
    prog("stations estimated", 1.0)
    return doc


def run_suite(scene_dirs: Sequence[str | Path], presets: Sequence[str], out_dir: str | Path,
              /, *, overrides: Mapping[str, Any] | None = None, tolerance_m: float = 0.001,
              progress: ProgressFn | None = None, plots: bool = True
              ) -> dict[str, list[SceneScore]]:
    """Detect and score every scene with every preset; write reports and a comparison.

    Parameters
    ----------
    scene_dirs : sequence of path
        Scene folders (see :func:`find_scene_dirs`).
    presets : sequence of str
        glasscore preset names, compared side by side.
    out_dir : path
        Report folder: ``<preset>/...`` and ``comparison.{md,csv,json}``.
    overrides : mapping, optional
        ``--set`` style overrides applied to every preset.
    tolerance_m : float
        Nearest-neighbour tolerance of the truth mapping.
    progress : callable(message, fraction), optional
    plots : bool
        Also write the PR curves and overlays.

    Returns
    -------
    dict of preset to list of SceneScore
    """
    from glasscore.params import get_preset

    if not presets:
        raise SuiteError("give at least one preset")
    if len(set(presets)) != len(presets):
        raise SuiteError(f"presets repeat: {list(presets)}")
    for name in presets:
        get_preset(name)  # unknown names fail before any work
    out = Path(out_dir)
    dirs = [Path(d) for d in scene_dirs]
    jobs = [_Job(label=p, preset=p, overrides=dict(overrides or {}), out=out / p)
            for p in presets]
    _run_jobs(dirs, jobs, tolerance_m=tolerance_m, progress=progress, plots=plots)
    rows, docs = [], {}
    for job in jobs:
        docs[job.label] = scores_document(job.scores, meta={"preset": job.preset},
                                          point_kinds=job.point_kinds)
        total = docs[job.label]["total"]
        rows.append(_summary_row(job.label, total))
    _write_summary(out, "comparison", rows, "Preset comparison (micro totals)")
    comparison = {"format": "glasscore.comparison/1", "presets": list(presets),
                  "scenes": [d.name for d in dirs],
                  "runs": {label: {"scenes": doc["scenes"], "total": doc["total"]}
                           for label, doc in docs.items()}}
    atomic_write_text(out / "comparison.json", json.dumps(comparison, indent=2) + "\n")
    return {job.label: job.scores for job in jobs}


def run_sweep(scene_dirs: Sequence[str | Path], param: str, values: Sequence[str],
              out_dir: str | Path, /, *, preset: str = "thesis",
              tolerance_m: float = 0.001, progress: ProgressFn | None = None,
              plots: bool = True) -> list[dict[str, Any]]:
    """Score every scene at each value of one parameter (thesis §5.3 studies).

    Parameters
    ----------
    scene_dirs : sequence of path
    param : str
        Dotted setting name, e.g. ``canny.high``, ``clahe.clip_limit``,
        ``contours.angle_margin_deg``, ``closing.size_px``.
    values : sequence of str
        Values as given on the command line (converted by the setting's type).
    out_dir : path
        ``runs/<param>=<value>/`` reports and ``sweep.{md,csv,json,png}``.
    preset : str
        The preset the values override.

    Returns
    -------
    list of dict
        Per value: ``{"value", "total": {"micro", "macro"}, "scenes": {...}}``.
    """
    from glasscore.params import get_preset, with_overrides

    if not values:
        raise SuiteError("--values: give at least one value")
    base = get_preset(preset)
    for v in values:
        with_overrides(base, {param: v})  # unknown names / bad values fail before any work
    out = Path(out_dir)
    jobs = [_Job(label=f"{param}={v}", preset=preset, overrides={param: v},
                 out=out / "runs" / _safe(f"{param}={v}")) for v in values]
    _run_jobs([Path(d) for d in scene_dirs], jobs, tolerance_m=tolerance_m, progress=progress,
              plots=plots)
    results = []
    rows = []
    for v, job in zip(values, jobs, strict=True):
        doc = scores_document(job.scores, point_kinds=job.point_kinds)
        total = doc["total"]
        results.append({"value": v, "total": total, "scenes": doc["scenes"]})
        row = _summary_row(str(v), total)
        row["run"] = v
        rows.append({param: row.pop("run"), **row})
    _write_summary(out, "sweep", rows, f"Sweep of {param} (preset {preset}, micro totals)")
    atomic_write_text(out / "sweep.json", json.dumps(
        {"format": "glasscore.sweep/1", "param": param, "preset": preset,
         "values": list(values), "results": results}, indent=2) + "\n")
    if plots:
        plot_sweep(param, values, [r["total"] for r in results], out / "sweep.png")
    return results


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", text)


# --------------------------------------------------------------------------- stress rows

#: A stress row is "within" when its F1 at IoU 0.5 is no more than this below the clean
#: scenes' (on the same scenes): the target the real-scan stresses are held to.
STRESS_TOLERANCE_F1 = 0.05


def load_suite_stresses(path: str | Path, /) -> list[str]:
    """The real-scan stresses a suite definition asks rows for (its ``"stresses"`` list
    of :data:`glasscore.evaluation.simulate.stress.STRESSES` names; none when absent).

    Raises
    ------
    SuiteError
        If the list is not a list of known stress names.
    """
    from glasscore.evaluation.simulate.stress import STRESSES

    p = Path(path)
    doc = read_json(p, SuiteError)
    raw = doc.get("stresses", []) if isinstance(doc, dict) else []
    if not isinstance(raw, list) or not all(isinstance(s, str) for s in raw):
        raise SuiteError(f"{p}: \"stresses\" must be a list of stress names")
    unknown = [s for s in raw if s not in STRESSES]
    if unknown:
        raise SuiteError(f"{p}: unknown stresses {unknown}; expected some of "
                         f"{', '.join(STRESSES)}")
    if len(set(raw)) != len(raw):
        raise SuiteError(f"{p}: stresses repeat: {raw}")
    return list(raw)


def _stress_is_current(src: Path, dst: Path, stress: str, seed: int) -> bool:
    """``dst`` holds ``src`` under ``stress`` with ``seed``, made after ``src``'s scan
    under the current rule of the stressed truth (``stress.TRUTH_RULE``)."""
    try:
        doc = json.loads((dst / "scene.json").read_text(encoding="utf-8"))
        made = scene_scan_path(dst).stat().st_mtime
        source = scene_scan_path(src).stat().st_mtime
    except (OSError, ValueError, SuiteError):
        return False
    info = doc.get("stress") if isinstance(doc, dict) else None
    from glasscore.evaluation.simulate.stress import TRUTH_RULE

    return (isinstance(info, dict) and info.get("name") == stress
            and info.get("seed") == seed and info.get("truth", 1) == TRUTH_RULE
            and made >= source)


def stressed_scenes(scene_dirs: Sequence[Path], stress: str, root: str | Path, /, *,
                    seed: int = 0, progress: ProgressFn | None = None,
                    ) -> tuple[list[Path], dict[str, str]]:
    """Every scene of ``scene_dirs`` under ``stress`` in ``root/<stress>/<scene>``, each
    with seed ``seed + k`` as ``glasscore-eval stress`` gives them; copies made after
    their scene are reused.

    Returns the stressed scene folders and, per scene that cannot take the stress (a
    street stress on a room, the operator without a scanner position), why."""
    from glasscore.evaluation.simulate.stress import stress_scene

    report = progress or _noop
    out: list[Path] = []
    refused: dict[str, str] = {}
    for k, d in enumerate(scene_dirs):
        dst = Path(root) / stress / d.name
        report(f"{d.name}: {stress}", k / max(len(scene_dirs), 1))
        if not _stress_is_current(d, dst, stress, seed + k):
            try:
                stress_scene(d, dst, stress, seed=seed + k)
            except GlassError as exc:
                refused[d.name] = str(exc)
                continue
        out.append(dst)
    return out, refused


def run_stress_rows(scene_dirs: Sequence[Path], stresses: Sequence[str],
                    presets: Sequence[str], out_dir: str | Path, stress_root: str | Path, /,
                    *, clean: Mapping[str, Sequence[SceneScore]],
                    overrides: Mapping[str, Any] | None = None, tolerance_m: float = 0.001,
                    progress: ProgressFn | None = None, plots: bool = True,
                    ) -> list[dict[str, Any]]:
    """One row per preset and stress: the suite run again on its scenes under the
    stress (reports in ``out_dir/stress/<stress>/``), against the ``clean`` scores of the
    same scenes (:func:`run_suite`'s result). Writes ``out_dir/stresses.{md,json}``.

    A scene that cannot take a stress is left out of that stress's row and of its clean
    figure, and the row says how many scenes it holds."""
    out = Path(out_dir)
    rows: list[dict[str, Any]] = []
    for stress in stresses:
        dirs, refused = stressed_scenes(scene_dirs, stress, stress_root, progress=progress)
        if not dirs:
            for preset in presets:
                rows.append({"preset": preset, "stress": stress, "scenes": 0,
                             "refused": refused})
            continue
        results = run_suite(dirs, presets, out / "stress" / stress, overrides=overrides,
                            tolerance_m=tolerance_m, progress=progress, plots=plots)
        names = {d.name for d in dirs}
        for preset in presets:
            base = [s for s in clean[preset] if s.scene in names]
            stressed = scores_document(results[preset])["total"]["micro"]
            before = scores_document(base)["total"]["micro"]
            k = iou_key(0.5)
            f1, f1_clean = stressed[k]["f1"], before[k]["f1"]
            row: dict[str, Any] = {
                "preset": preset, "stress": stress, "scenes": len(dirs),
                "tp": stressed[k]["tp"], "fp": stressed[k]["fp"], "fn": stressed[k]["fn"],
                "f1": f1, "clean_f1": f1_clean, "delta_f1": f1 - f1_clean,
                "within": bool(f1 >= f1_clean - STRESS_TOLERANCE_F1), "refused": refused}
            loc, loc_clean = stressed.get("location_iou_0.5"), before.get("location_iou_0.5")
            if loc is not None and loc_clean is not None:
                row["location_f1"], row["clean_location_f1"] = loc["f1"], loc_clean["f1"]
            rows.append(row)
    md = ["# Real-scan stresses (micro totals at IoU 0.5, against the clean scenes)", "",
          f"Within: F1 no more than {STRESS_TOLERANCE_F1:g} below the clean scenes' F1 on "
          "the same scenes.", "",
          "| preset | stress | scenes | TP | FP | FN | F1 | clean F1 | F1 − clean | within |",
          "|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        if not r["scenes"]:
            md.append(f"| {r['preset']} | {r['stress']} | 0 | – | – | – | – | – | – | "
                      "no scene takes it |")
            continue
        md.append(f"| {r['preset']} | {r['stress']} | {r['scenes']} | {r['tp']} | {r['fp']} "
                  f"| {r['fn']} | {r['f1']:.3f} | {r['clean_f1']:.3f} | "
                  f"{r['delta_f1']:+.3f} | {'yes' if r['within'] else '**no**'} |")
    refusals = sorted({f"{name}: {why}" for r in rows for name, why in r["refused"].items()})
    if refusals:
        md += ["", "Scenes left out of a stress:", "", *(f"- {x}" for x in refusals)]
    atomic_write_text(out / "stresses.md", "\n".join(md) + "\n")
    atomic_write_text(out / "stresses.json", json.dumps(
        {"format": "glasscore.stresses/1", "tolerance_f1": STRESS_TOLERANCE_F1,
         "rows": rows}, indent=2) + "\n")
    return rows
