"""A building, not a scan: every scan of a project as a Dask task, fused into one set of
windows.

Data flow:

1. :func:`plan_scans` turns a file into :class:`ScanJob` s: one per scan of an E57 (each
   with its pose), or one per station of a registered LAS/LAZ
   (:func:`~glasscore.io.stations_of`: ``point_source_id``, else gaps in GPS time), whose
   positions come from a stations file. A LAS station's points are written to the cache
   first, so its task reads only them.
2. :func:`run_scans` runs :func:`detect_scan` once per job on Dask ``distributed``: a
   ``LocalCluster`` of ``workers`` single-threaded processes by default, or the
   scheduler at ``scheduler``. A task reads its scan itself (nothing large travels
   through the scheduler), detects, and stores its result in the cache folder
   ``DIR/.glasscore-cache/<key>/`` (``result.json``, ``labels.npz``, ``images/``), the
   key being a digest of the file's content, the scan and the settings. With
   ``resume`` a job whose result is there is not run again. A failed job is reported by
   its scan's name; the others' results stay in the cache.
3. :func:`write_project` fuses the windows of all scans
   (:func:`glasscore.fusion.fuse_windows`), numbers them once for the project, and
   writes the output contract (docs/output-contract.md, "A whole building") scan by
   scan, so only one scan's points are held at a time.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.checks import finite_bounds
from glasscore.errors import (
    GlassError,
    InputFileError,
    InternalError,
    OutputError,
    ScannerPositionError,
)
from glasscore.fusion import FusedWindow, drop_transient, fuse_windows
from glasscore.geometry import Rectangle, in_rectangle_slab
from glasscore.io import (
    LasStations,
    Scan,
    e57_scans,
    read_scan,
    read_stations_file,
    write_labelled_las,
    write_ply,
)
from glasscore.io.atomic import write_at
from glasscore.io.ifc import IFC_NAME, crs_for, write_ifc
from glasscore.io.las import (
    las_part_header,
    las_part_records,
    start_las_from_parts,
    write_labelled_las_groups,
)
from glasscore.io.ply import ply_part_records, ply_record_size, start_ply_from_parts
from glasscore.io.scan import first_line
from glasscore.outputs import move_into, remove_stale, staging, windows_obj, write_images
from glasscore.params import Params, to_dict
from glasscore.pipeline import detect
from glasscore.result import Window

log = logging.getLogger(__name__)

#: The folder inside ``--out`` that holds each scan's result, for ``--resume``.
CACHE_DIR = ".glasscore-cache"
#: Label dimensions of the output clouds and their types (the output contract).
LABELS = {"glass_window_id": np.dtype(np.int32), "glass_score": np.dtype(np.float32),
          "glass_candidate_id": np.dtype(np.int32)}

Progress = Callable[[str, float], None]


@dataclass(frozen=True)
class ScanJob:
    """One scan of a project: an E57 scan (``kind="e57"``, ``index`` its index in the
    file) or a station of a LAS/LAZ (``kind="station"``, ``index`` its station id).

    ``scanner`` is the position the detector uses (the E57 pose's translation or the
    stations file's row), or None where the file gives none: the task then estimates it
    from the scan's points (:func:`glasscore.station.estimate_station`). ``pose`` is
    what the file says of the scan's pose, for ``windows.json``; ``key`` the cache key.
    """

    index: int
    name: str
    source: Path
    kind: str
    scanner: tuple[float, float, float] | None
    n_points: int
    key: str
    pose: dict[str, list[float]] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    """What :func:`plan_scans` found: the jobs, and how the scans were told apart
    (``"e57"``, ``"point_source_id"`` or ``"gps_time"``)."""

    jobs: list[ScanJob]
    by: str
    stations: LasStations | None = None


@dataclass(frozen=True)
class Failure:
    """A job that raised: the job and the first line of its error."""

    job: ScanJob
    message: str
    #: The traceback, where the failure is a bug in glasscore (not the scan's fault).
    bug: str | None = None


def file_digest(path: Path, /) -> str:
    """SHA-256 of a file's content (read in 8 MiB blocks)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(8 << 20):
            h.update(block)
    return h.hexdigest()


def _key(digest: str, kind: str, index: int, scanner: Sequence[float] | None, preset: str,
         params: Params) -> str:
    from glasscore import __version__

    where = "estimated" if scanner is None else [round(float(v), 9) for v in scanner]
    text = json.dumps({"file": digest, "kind": kind, "index": index,
                       "scanner": where, "preset": preset,
                       "params": to_dict(params), "version": __version__}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def count_scans(path: Path, /) -> int:
    """How many scans an E57 holds (1 for every other format)."""
    if path.suffix.lower() == ".e57":
        return len(e57_scans(path))
    return 1


def plan_scans(path: Path, /, *, preset: str, params: Params, cache_dir: Path,
               scan_indices: Sequence[int] | None = None,
               stations_file: Path | None = None, scan: Scan | None = None,
               progress: Progress | None = None) -> Plan:
    """The jobs of a multi-scan file; see the module docstring. ``scan`` is the LAS/LAZ
    already read, whose :attr:`Scan.stations` says which station each point is of.

    Raises
    ------
    InputFileError, ScannerPositionError
        An index out of range, a scan without a pose, a station without a position.
    """
    if path.suffix.lower() == ".e57":
        return _plan_e57(path, preset=preset, params=params, scan_indices=scan_indices)
    if scan is None or scan.stations is None or scan.stations.ids is None:
        raise InputFileError(f"{path.name!r} holds one station")
    return _plan_las(path, scan, preset=preset, params=params, cache_dir=cache_dir,
                     stations_file=stations_file, progress=progress)


def _plan_e57(path: Path, *, preset: str, params: Params,
              scan_indices: Sequence[int] | None) -> Plan:
    infos = e57_scans(path)
    chosen = list(range(len(infos))) if not scan_indices else list(scan_indices)
    for i in chosen:
        if not 0 <= i < len(infos):
            raise InputFileError(f"--scan-index {i} is out of range: {path.name!r} holds "
                                 f"{len(infos)} scan(s), valid indices 0..{len(infos) - 1}")
    if len(set(chosen)) != len(chosen):
        raise InputFileError("--scan-index names a scan twice")
    digest = file_digest(path)
    jobs = []
    for i in chosen:
        info = infos[i]
        t = info.translation  # None without a pose: the task estimates the position
        pose: dict[str, list[float]] = {"rotation": list(info.rotation)}
        if t is not None:
            pose["translation"] = list(t)
        jobs.append(ScanJob(index=i, name=info.name, source=path.resolve(), kind="e57",
                            scanner=t, n_points=info.n_points,
                            key=_key(digest, "e57", i, t, preset, params), pose=pose))
    return Plan(jobs, "e57")


def _plan_las(path: Path, scan: Scan, *, preset: str, params: Params,
              cache_dir: Path, stations_file: Path | None,
              progress: Progress | None, stations: LasStations | None = None,
              positions: dict[int, NDArray[np.float64]] | None = None) -> Plan:
    stations = stations if stations is not None else scan.stations
    assert stations is not None and stations.ids is not None
    how = {"point_source_id": "point_source_id",
           "gps_time": "gaps in GPS time (numbered 0.. in the order of time)",
           "trajectory": "time slices of a mobile run"}[stations.by]
    listed = ", ".join(str(s) for s in stations.stations[:8])
    if len(stations.stations) > 8:
        listed += ", ..."
    if positions is None and stations_file is not None:
        positions = read_stations_file(stations_file)
        missing = [s for s in stations.stations if s not in positions]
        if missing:
            raise ScannerPositionError(
                f"{stations_file.name!r} gives no position for station(s) "
                f"{', '.join(str(s) for s in missing[:8])} of {path.name!r} (told apart "
                f"by {how}: {listed})")
    if not positions:
        positions = {}
        log.info("%s holds %d stations (%s) and no stations file: each position is "
                 "estimated from its points", path.name, len(stations.stations), how)
    digest = file_digest(path)
    order = np.argsort(stations.ids, kind="stable")
    counts = np.bincount(np.searchsorted(np.asarray(stations.stations), stations.ids),
                         minlength=len(stations.stations))
    bounds = np.concatenate([[0], np.cumsum(counts)])
    jobs = []
    for k, sid in enumerate(stations.stations):
        pos: tuple[float, float, float] | None = None
        if sid in positions:
            v = positions[sid]
            pos = (float(v[0]), float(v[1]), float(v[2]))
        key = _key(digest, "station", sid, pos, preset, params)
        rows = order[bounds[k]:bounds[k + 1]]
        _write_station(cache_dir / "stations" / key, scan, rows)
        label = "slice" if stations.by == "trajectory" else "station"
        jobs.append(ScanJob(index=sid, name=f"{label} {sid}", source=path.resolve(),
                            kind="station", scanner=pos, n_points=int(rows.size), key=key,
                            pose={} if pos is None else {"translation": list(pos)}))
        if progress is not None:
            progress("split", (k + 1) / len(stations.stations))
    return Plan(jobs, stations.by, stations)


#: A mobile run's slice: the points of this many seconds are one "station", seen from the
#: trajectory's position at the slice's middle. One revolution of a 10 Hz spinning lidar
#: (the usual rate): a full turn of directions, during which a walking operator (1-1.5
#: m/s) moves 0.10-0.15 m, the error this takes for the rays' origin.
SLICE_S = 0.1
#: A slice with fewer points joins its neighbour in time: too few for walls of its own.
MIN_SLICE_POINTS = 2000


def plan_trajectory(path: Path, scan: Scan, trajectory_file: Path, /, *, preset: str,
                    params: Params, cache_dir: Path, slice_s: float = SLICE_S,
                    progress: Progress | None = None) -> Plan:
    """The jobs of a mobile run: the points cut into slices of ``slice_s`` seconds of GPS
    time, each seen from the trajectory's position (linearly interpolated) at the
    slice's middle time. See :data:`SLICE_S` for what that costs in accuracy.

    Raises
    ------
    InputFileError
        No GPS time, a bad trajectory file, or points outside the trajectory's time span.
    """
    from glasscore.io import read_trajectory_file
    from glasscore.io.las import read_gps_time

    if not slice_s > 0:
        raise InputFileError(f"--slice-s must be positive, got {slice_s}")
    t, xyz = read_trajectory_file(trajectory_file)
    gps = read_gps_time(path)
    if gps.shape[0] != scan.points.shape[0]:
        raise InputFileError(f"{path.name!r} changed while it was read")
    lo, hi = float(gps.min()), float(gps.max())
    if lo < t[0] - slice_s or hi > t[-1] + slice_s:
        raise InputFileError(
            f"the points of {path.name!r} span GPS time {lo:.3f}..{hi:.3f} s, the "
            f"trajectory {trajectory_file.name!r} only {t[0]:.3f}..{t[-1]:.3f} s: is it "
            "the run's trajectory, in the same time base?")
    ids = np.floor((gps - lo) / slice_s).astype(np.int64)
    del gps
    counts = np.bincount(ids)
    kept_arr = np.flatnonzero(counts >= MIN_SLICE_POINTS)
    if not kept_arr.size:
        raise InputFileError(f"no {slice_s:g} s slice of {path.name!r} holds "
                             f"{MIN_SLICE_POINTS} points")
    if np.any((counts > 0) & (counts < MIN_SLICE_POINTS)):
        # A slice too thin for walls joins the kept slice nearest in time.
        k = np.clip(np.searchsorted(kept_arr, ids), 1, len(kept_arr) - 1) \
            if len(kept_arr) > 1 else np.zeros(len(ids), dtype=np.int64)
        if len(kept_arr) > 1:
            left, right = kept_arr[k - 1], kept_arr[k]
            ids = np.where(ids - left <= right - ids, left, right)
        else:
            ids = np.full(len(ids), kept_arr[0])
    kept = [int(v) for v in kept_arr]
    mid = lo + (np.asarray(kept, dtype=np.float64) + 0.5) * slice_s
    pos = np.column_stack([np.interp(mid, t, xyz[:, k]) for k in range(3)])
    stations = LasStations("trajectory", tuple(kept), ids)
    return _plan_las(path, scan, preset=preset, params=params, cache_dir=cache_dir,
                     stations_file=None, progress=progress, stations=stations,
                     positions={sid: pos[k] for k, sid in enumerate(kept)})


def _write_station(folder: Path, scan: Scan, rows: NDArray[np.intp]) -> None:
    # (kept from an earlier run of the same file and settings: the key says so)
    """A station's points (and their rows in the file) as ``.npy`` files its task maps."""
    if (folder / "rows.npy").is_file():
        return
    tmp = folder.with_name(f".{folder.name}.partial-{uuid.uuid4().hex[:8]}")
    tmp.mkdir(parents=True)
    np.save(tmp / "xyz.npy", scan.points[rows])
    if scan.intensity is not None:
        np.save(tmp / "intensity.npy", scan.intensity[rows])
    if scan.return_number is not None:
        np.save(tmp / "return_number.npy", scan.return_number[rows])
    np.save(tmp / "rows.npy", rows.astype(np.int64))  # last: marks the folder complete
    if folder.exists():
        shutil.rmtree(folder)
    os.replace(tmp, folder)


def load_job_scan(job: ScanJob, cache_dir: Path, /) -> Scan:
    """The points of one job: its E57 scan read from the file, or its station's points
    from the cache."""
    if job.kind == "e57":
        return read_scan(job.source, scan_index=job.index)
    folder = cache_dir / "stations" / job.key
    if not (folder / "rows.npy").is_file():
        raise InputFileError(f"the points of {job.name} of {job.source.name!r} are missing "
                             f"from {str(folder)!r}; run again without --resume")

    def opt(name: str) -> Any:
        f = folder / name
        return np.load(f) if f.is_file() else None

    return Scan(points=np.load(folder / "xyz.npy"), intensity=opt("intensity.npy"),
                scanner=None if job.scanner is None else np.asarray(job.scanner),
                source=job.source,
                return_number=opt("return_number.npy"))


def detect_scan(job: ScanJob, params: Params, preset: str, cache_dir: str) -> dict[str, Any]:
    """One job, as a Dask task: read the scan, detect, store the result in the cache.

    Returns the scan's ``windows.json`` document with a ``scan`` entry (what
    ``windows.json``'s ``scans[]`` lists); the labels and images are in the cache. A
    scan that cannot be done returns ``{"error": message}`` instead (one line; the
    worker logs nothing), so one bad scan never takes the others down.
    """
    try:
        return _detect_scan(job, params, preset, cache_dir)
    except (GlassError, OSError, MemoryError) as exc:
        return {"error": first_line(exc)}
    except Exception as exc:  # a bug: name it, keep the other scans going
        return _bug(exc)


def _detect_scan(job: ScanJob, params: Params, preset: str, cache_dir: str) -> dict[str, Any]:
    t0 = time.perf_counter()
    cache = Path(cache_dir)
    scan = load_job_scan(job, cache)
    t_read = time.perf_counter() - t0
    before = {"load": t_read}
    if job.scanner is not None:
        scanner = np.asarray(job.scanner, dtype=np.float64)
        info: dict[str, Any] = {"source": "e57_pose" if job.kind == "e57" else "stations_file"}
    else:
        from glasscore.station import estimate_station

        t1 = time.perf_counter()
        est = estimate_station(scan.points)
        before["position_estimate"] = time.perf_counter() - t1
        scanner = est.position
        info = est.info()
    result = detect(scan.points, scanner=scanner, params=params,
                    intensity=scan.intensity, return_number=scan.return_number)
    doc = result.to_json(source=str(job.source), preset=preset, params=to_dict(params))
    doc["timings_s"] = {**{k: round(v, 4) for k, v in before.items()}, **doc["timings_s"]}
    bounds = finite_bounds(scan.points)
    lo, hi = bounds if bounds is not None else (np.zeros(3), np.zeros(3))
    folder = cache / job.key
    tmp = cache / f".{job.key}.partial-{uuid.uuid4().hex[:8]}"
    (tmp / "images").mkdir(parents=True)
    try:
        np.savez(tmp / "labels.npz", window_id=result.window_id,
                 candidate_id=result.candidate_id, score=result.score,
                 ghost=(result.ghost if result.ghost is not None
                        else np.zeros(0, dtype=bool)))
        write_images(result, tmp / "images")
        doc["scan"] = {"index": job.index, "name": job.name, "pose": job.pose,
                       "scanner": [float(v) for v in scanner], "scanner_info": info,
                       "n_points": int(result.n_points), "windows": len(result.windows),
                       "seconds": round(time.perf_counter() - t0, 3),
                       "read_seconds": round(t_read, 3),
                       "bounds": [[float(v) for v in lo], [float(v) for v in hi]],
                       "has_intensity": scan.intensity is not None}
        (tmp / "result.json").write_text(json.dumps(doc) + "\n", encoding="utf-8")
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return doc


def cached_result(cache_dir: Path, job: ScanJob, /) -> dict[str, Any] | None:
    """A job's stored result, or None when it is not complete in the cache."""
    folder = cache_dir / job.key
    try:
        doc: dict[str, Any] = json.loads((folder / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not (folder / "labels.npz").is_file():
        return None
    return doc


@contextmanager
def dask_client(*, workers: int, scheduler: str | None,
                memory_limit: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: to the scheduler at ``scheduler``, or to a new
    ``LocalCluster`` of ``workers`` single-threaded worker processes, each bounded to
    ``memory_limit`` (Dask's ``"auto"``, the machine's memory shared by the workers,
    when None). Dask's own log lines are kept to errors."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # a broken install: distributed is a dependency
        raise GlassError("a project of several scans needs dask.distributed: "
                         "pip install 'distributed>=2024.1'") from exc
    if scheduler:
        try:
            client = Client(scheduler, timeout="15s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise GlassError(f"cannot reach the Dask scheduler at {scheduler!r}: "
                             f"{first_line(exc)}") from exc
        with client:
            yield client
        return
    quiet = not logging.getLogger("glasscore").isEnabledFor(logging.INFO)
    if quiet:  # Dask logs every start and stop at INFO; the progress bar says enough
        logging.getLogger("distributed").setLevel(logging.ERROR)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0", scheduler_kwargs={"dashboard": False},
                      silence_logs=logging.CRITICAL if quiet else logging.INFO,
                      memory_limit=memory_limit or "auto") as cluster, Client(cluster) as client:
        yield client


def run_scans(jobs: Sequence[ScanJob], /, *, params: Params, preset: str, cache_dir: Path,
              client: Any, resume: bool = False,
              progress: Progress | None = None) -> tuple[dict[int, dict[str, Any]],
                                                          list[Failure]]:
    """Run :func:`detect_scan` for every job on the Dask ``client`` (see the module
    docstring and :func:`dask_client`).

    Returns
    -------
    results : dict of scan index to its document (with ``scan``)
    failures : list of Failure
    """
    cache_dir.mkdir(parents=True, exist_ok=True)
    results: dict[int, dict[str, Any]] = {}
    todo = []
    for job in jobs:
        doc = cached_result(cache_dir, job) if resume else None
        if doc is not None:
            doc["scan"]["resumed"] = True
            results[job.index] = doc
        else:
            todo.append(job)
    if resume and results:
        log.info("--resume: %d of %d scans are in the cache", len(results), len(jobs))
    failures: list[Failure] = []
    total = len(jobs)

    def report() -> None:
        if progress is not None:
            done = len(results) + len(failures)
            progress(f"scans {done}/{total}", done / max(total, 1))

    report()
    if not todo:
        return results, failures
    futures = {client.submit(detect_scan, job, params, preset, str(cache_dir),
                             key=f"glasscore-scan-{job.key}", pure=False): job
               for job in todo}
    for job, doc, error in _completed(futures):
        if error is not None:
            failures.append(Failure(job, error, bug=doc.get("bug")))
            log.info("scan %d (%s) failed: %s", job.index, job.name, error)
        else:
            results[job.index] = doc
        report()
    return results, failures


def _completed(futures: dict[Any, ScanJob]) -> Iterator[tuple[ScanJob, dict[str, Any],
                                                              str | None]]:
    """``(job, result, error)`` as the tasks finish; ``error`` is None for a result
    without ``"error"``."""
    from distributed import as_completed

    for fut in as_completed(futures):
        job = futures[fut]
        if fut.status == "finished":
            doc = fut.result()
            yield job, doc, (str(doc["error"]) if "error" in doc else None)
            continue
        exc = fut.exception()
        text = first_line(exc) if exc is not None else "cancelled"
        doc = {}
        if type(exc).__name__ == "KilledWorker":
            text = ("its worker died (out of memory? raise --worker-memory or use "
                    "fewer --workers)")
        elif exc is not None and not isinstance(exc, (OSError, MemoryError)):
            # the task catches every error of its own: what escapes it (a result that
            # cannot be sent back, say) is a bug too
            doc = _bug(exc)
            text = doc["error"]
        yield job, doc, text


def write_project(jobs: Sequence[ScanJob], results: dict[int, dict[str, Any]], out: Path,
                  /, *, source: Path, display_source: str, preset: str, params: Params,
                  cache_dir: Path, by: str, overwrite: bool, clean: bool = False,
                  ifc: bool = False, crs: str | None = None,
                  per_scan: bool = False, stations: LasStations | None = None,
                  failures: Sequence[Failure] = (), client: Any,
                  progress: Progress | None = None,
                  ) -> tuple[dict[str, Path], dict[str, Any], list[FusedWindow]]:
    """Fuse the scans' windows and write the output contract for the project; the
    ``failures`` (``--skip-failed``) are listed in ``scans_failed``. Each scan's
    labelled part is made by :func:`write_scan_part` on the Dask ``client``. With
    ``ifc``, the fused windows also go into ``windows.ifc`` (with the scans each was
    seen from), georeferenced in ``crs`` (None: the one a LAS/LAZ ``source`` names).

    Returns the paths written by role, the ``windows.json`` document and the fused
    windows.
    """
    all_jobs = list(jobs)
    jobs = [j for j in jobs if j.index in results]
    t0 = time.perf_counter()
    per = [(j.index, [Window.from_json(w) for w in results[j.index]["windows"]]) for j in jobs]
    fused = fuse_windows(per)
    if by == "trajectory":  # many slices of one run: drop what few of them saw
        fused = drop_transient(fused, {j.index: np.asarray(results[j.index]["scan"]["scanner"])
                                       for j in jobs})
    t_fusion = time.perf_counter() - t0
    # Each scan's window ids -> the project's; its candidate ids -> unique ones.
    wid_lut: dict[int, NDArray[np.int32]] = {}
    for j in jobs:
        n = 1 + max((int(w["id"]) for w in results[j.index]["windows"]), default=0)
        wid_lut[j.index] = np.zeros(n, dtype=np.int32)
    for fw in fused:
        for scan, wid in fw.views:
            wid_lut[scan][wid] = fw.window.id
    score_lut = np.zeros(len(fused) + 1, dtype=np.float32)
    for fw in fused:
        score_lut[fw.window.id] = fw.window.score
    offset: dict[int, int] = {}
    candidates: list[dict[str, Any]] = []
    for j in jobs:
        offset[j.index] = len(candidates)
        for c in results[j.index]["candidates"]:
            candidates.append({**c, "id": int(c["id"]) + offset[j.index], "scan": j.index})
    windows = []
    for fw in fused:
        scan0, wid0 = fw.views[0]
        view = next(w for w in results[scan0]["windows"] if int(w["id"]) == wid0)
        doc_w = fw.window.to_json()
        doc_w["candidate_id"] = int(view["candidate_id"]) + offset[scan0]
        doc_w["seen_from"] = list(fw.seen_from)
        windows.append(doc_w)
    first = results[jobs[0].index]
    # Each scan's stages, summed over the scans (they ran on the workers, side by side),
    # then the project's own: the fusion and the writing of each output.
    timings: dict[str, float] = {}
    for j in jobs:
        for k, v in results[j.index]["timings_s"].items():
            timings[k] = round(timings.get(k, 0.0) + float(v), 4)
    timings["fusion"] = round(t_fusion, 4)
    doc: dict[str, Any] = {
        "format": first["format"], "source": display_source, "scanner": first["scanner"],
        "preset": preset, "params": to_dict(params), "timings_s": timings,
        "n_points": int(sum(results[j.index]["n_points"] for j in jobs)),
        "image": first["image"], "candidates": candidates, "windows": windows,
    }
    ghosts = [results[j.index].get("ghost_points") for j in jobs]
    if any(g is not None for g in ghosts):
        doc["ghost_points"] = int(sum(g or 0 for g in ghosts))
    not_run = sorted({t for j in jobs for t in results[j.index].get("tests_not_run", [])})
    if not_run:
        doc["tests_not_run"] = not_run
    doc["scans_by"] = by
    doc["scans"] = [_scan_entry(results[j.index]["scan"], per_scan=per_scan,
                                stem=source.stem) for j in jobs]
    if failures:
        doc["scans_failed"] = [{"index": f.job.index, "name": f.job.name, "error": f.message}
                               for f in failures]

    lo = np.min([results[j.index]["scan"]["bounds"][0] for j in jobs], axis=0)
    hi = np.max([results[j.index]["scan"]["bounds"][1] for j in jobs], axis=0)
    bounds = (np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))
    stem = source.stem
    names: dict[str, str] = {"json": "windows.json", "obj": "windows.obj", "images": "images"}
    if per_scan:
        names["scans"] = "scans"
    else:
        names["las"] = f"{stem}_glass.las"
        names["ply"] = f"{stem}_glass.ply"
    if clean:
        if "ghost_points" not in doc:
            raise OutputError(f"--clean needs ghost points, which only the physics preset "
                              f"finds; preset {preset!r} does not")
        names["clean"] = f"{stem}_clean.las"
    if ifc:
        names["ifc"] = IFC_NAME
        crs = crs_for(source, explicit=crs)
    with staging(out) as stage:
        t0 = time.perf_counter()
        fused_windows = [fw.window for fw in fused]
        (stage / names["obj"]).write_text(windows_obj(fused_windows), encoding="utf-8")
        img = stage / "images"
        img.mkdir()
        for f in (cache_dir / jobs[0].key / "images").iterdir():
            shutil.copy2(f, img / f.name)
        if len(jobs) > 1:
            for j in jobs:
                shutil.copytree(cache_dir / j.key / "images", img / f"scan_{j.index}")
        timings["write_obj_images"] = round(time.perf_counter() - t0, 4)
        if ifc:
            t0 = time.perf_counter()
            write_ifc(stage / names["ifc"], fused_windows, crs=crs, name=source.name,
                      seen_from={fw.window.id: fw.seen_from for fw in fused})
            timings["write_ifc"] = round(time.perf_counter() - t0, 4)
        t0 = time.perf_counter()
        # Each scan's labelled part is made on a worker (read, label, encode) and written
        # in place into files whose headers are written here: nothing is copied twice.
        parts_dir = stage / ".parts"
        (parts_dir / "scans").mkdir(parents=True)
        header = las_part_header(bounds, LABELS)
        n_all = [int(results[j.index]["n_points"]) for j in jobs]
        n_clean = [n - int(results[j.index].get("ghost_points", 0)) for j, n in
                   zip(jobs, n_all, strict=True)]
        targets: dict[str, tuple[str, int, int]] = {}  # role -> (path, offset, record size)
        if not per_scan and stations is None:
            off = start_las_from_parts(stage / names["las"], header, sum(n_all), bounds)
            targets["las"] = (str(stage / names["las"]), off, header.point_format.size)
            off = start_ply_from_parts(stage / names["ply"], n_points=sum(n_all),
                                       scalars=LABELS)
            targets["ply"] = (str(stage / names["ply"]), off, ply_record_size(LABELS))
        if clean and stations is None:
            # (a LAS input's clean cloud is its own records less the ghosts, written
            # below in its order with its header, as its labelled copy is)
            off = start_las_from_parts(stage / names["clean"], las_part_header(bounds, LABELS),
                                       sum(n_clean), bounds)
            targets["clean"] = (str(stage / names["clean"]), off, header.point_format.size)
        spec = PartSpec(bounds=bounds, grow_m=params.label.grow_m, slab_m=params.label.slab_m,
                        per_scan=per_scan, stem=stem, targets=targets,
                        labels_only=stations is not None and not per_scan,
                        input_order=stations is not None)
        starts = np.concatenate([[0], np.cumsum(n_all)]).astype(int)
        clean_starts = np.concatenate([[0], np.cumsum(n_clean)]).astype(int)
        futures = {client.submit(write_scan_part, j, str(cache_dir), str(parts_dir),
                                 ScanLabels(wid_lut[j.index], score_lut, offset[j.index],
                                            [fw.window for fw in fused
                                             if j.index not in fw.seen_from],
                                            start=int(starts[k]),
                                            clean_start=int(clean_starts[k])),
                                 spec, key=f"glasscore-part-{j.key}", pure=False): j
                   for k, j in enumerate(jobs)}
        done = 0
        for job, part, error in _completed(futures):
            if error is not None and part.get("bug"):
                raise InternalError(f"writing the labels of {job.name} of {source.name!r} "
                                    f"failed: {error}", details=str(part["bug"]))
            if error is not None:
                raise OutputError(f"cannot write the labels of {job.name} of "
                                  f"{source.name!r}: {error}")
            done += 1
            if progress is not None:
                progress(f"write {done}/{len(jobs)}", done / len(jobs))
        timings["write_parts"] = round(time.perf_counter() - t0, 4)
        if stations is not None:
            t0 = time.perf_counter()
            _write_las_stations(stage, source, all_jobs, stations, cache_dir, parts_dir,
                                done={j.index for j in jobs}, stem=stem,
                                per_scan=per_scan, clean=clean)
            timings["write_las_copies"] = round(time.perf_counter() - t0, 4)
        if per_scan:
            os.replace(parts_dir / "scans", stage / "scans")
        shutil.rmtree(parts_dir)
        # (last, so that it holds the other outputs' times)
        (stage / names["json"]).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        move_into(stage, out, names.values())
        remove_stale(out, stem=stem, clean=clean, ifc=ifc)
    return {role: out / name for role, name in names.items()}, doc, fused


def label_unseen(wid: NDArray[np.int32], pts: NDArray[np.float64],
                 windows: Sequence[Window], /, *, grow_m: float, slab_m: float) -> None:
    """Give a scan's points on the panes it did not find itself (other stations did)
    the fused window's id, in place: the points within ``grow_m`` of the fused rectangle
    and ``slab_m`` of its plane (the ``label`` settings), where they have no window yet.
    So every scan's points of a pane are labelled, whichever station found it."""
    bounds = finite_bounds(pts) if windows else None
    if bounds is None:
        return
    lo_all, hi_all = bounds
    reach = grow_m + slab_m
    for w in windows:
        lo, hi = w.corners.min(axis=0) - reach, w.corners.max(axis=0) + reach
        if np.any(lo > hi_all) or np.any(hi < lo_all):
            continue
        near = np.flatnonzero(np.all((pts >= lo) & (pts <= hi), axis=1))
        if near.size == 0:
            continue
        u = w.corners[1] - w.corners[0]
        u /= max(float(np.linalg.norm(u)), 1e-12)
        v = np.cross(w.normal, u)
        rect = Rectangle(corners=w.corners, center=w.center, normal=w.normal, u=u, v=v,
                         width_m=w.width_m, height_m=w.height_m)
        on = near[in_rectangle_slab(np.asarray(pts[near], dtype=np.float64), rect,
                                    grow_m=grow_m, slab_m=slab_m)]
        on = on[wid[on] == 0]
        wid[on] = w.id


def ghost_flags(plan: Plan, cache_dir: Path, n_points: int, /) -> NDArray[np.bool_] | None:
    """The ghost flag of every point of the project, in the order of the merged cloud
    (scan after scan; a LAS's own order), or None for a method that finds no ghosts."""
    out = np.zeros(n_points, dtype=bool)
    start = 0
    for j in plan.jobs:
        with np.load(cache_dir / j.key / "labels.npz") as z:
            ghost, n = z["ghost"], z["window_id"].shape[0]
        if ghost.size == 0:
            return None
        if j.kind == "station":
            out[np.load(cache_dir / "stations" / j.key / "rows.npy")] = ghost
        else:
            out[start:start + n] = ghost
        start += n
    return out


def _scan_entry(scan: dict[str, Any], *, per_scan: bool, stem: str) -> dict[str, Any]:
    keys = ("index", "name", "pose", "scanner", "scanner_info", "n_points", "windows",
            "seconds")
    entry: dict[str, Any] = {k: scan[k] for k in keys if k in scan}
    if scan.get("resumed"):
        entry["resumed"] = True
    if per_scan:
        entry["labels"] = f"scans/{stem}_scan{scan['index']}_glass.las"
    return entry


def _write_las_stations(stage: Path, source: Path, jobs: Sequence[ScanJob],
                        stations: LasStations, cache_dir: Path, parts_dir: Path, *,
                        done: set[int], stem: str, per_scan: bool, clean: bool) -> None:
    """The labelled copies of a multi-station LAS (a registered survey or a mobile run's
    slices), made from the input's own records in its order (every field, the raw
    coordinates, the header's scales, offsets and point format kept:
    :func:`write_labelled_las_groups`), each point with its station's labels:

    - merged: ``<stem>_glass.las`` and the PLY of the same points in the same order;
    - ``per_scan``: each station's ``scans/<stem>_scan<index>_glass.las`` (its PLY the
      station's part wrote);
    - ``clean``: ``<stem>_clean.las``, the input less the ghost points.

    ``jobs`` are all the plan's stations; those not in ``done`` failed (``--skip-failed``):
    their points stay in the merged copies, unlabelled, so every input point is in every
    merged output, at its own place.
    """
    from glasscore.io import LasSource

    assert stations.ids is not None
    n = stations.ids.shape[0]
    full = {name: np.zeros(n, dtype=dt) for name, dt in LABELS.items()}
    xyz = np.zeros((n, 3), dtype=np.float64)
    ghost = np.zeros(n, dtype=bool)
    station = np.full(n, -1, dtype=np.int64)  # each point's file among ``ran``'s
    ran = [j for j in jobs if j.index in done]
    slot = {j.index: k for k, j in enumerate(ran)}
    for j in jobs:
        rows = np.load(cache_dir / "stations" / j.key / "rows.npy")
        xyz[rows] = np.load(cache_dir / "stations" / j.key / "xyz.npy", mmap_mode="r")
        if j.index not in done:
            continue
        with np.load(parts_dir / f"{j.index}.labels.npz") as z:
            for name in LABELS:
                full[name][rows] = z[name]
        with np.load(cache_dir / j.key / "labels.npz") as z:
            if z["ghost"].size:
                ghost[rows] = z["ghost"]
        station[rows] = slot[j.index]
    scan = Scan(points=xyz, intensity=None, scanner=None, source=source,
                las_source=LasSource.of(source, n))
    if clean:
        # A point belongs to one file of a pass: the clean copy gets a pass of its own.
        write_labelled_las(stage / f"{stem}_clean.las", scan, full, keep=~ghost)
    if not per_scan:
        write_labelled_las(stage / f"{stem}_glass.las", scan, full)
        write_ply(stage / f"{stem}_glass.ply", xyz, scalars=full)
    elif ran:
        write_labelled_las_groups(
            [parts_dir / "scans" / f"{stem}_scan{j.index}_glass.las" for j in ran], scan,
            full, group=station)


@dataclass(frozen=True)
class PartSpec:
    """What every scan's part is written for (:func:`write_scan_part`): the project's
    bounds (fixing the LAS scales and offsets), the ``label`` settings, and the outputs
    asked for (``labels_only``: a LAS input's stations, whose labels the client scatters
    into the input's order)."""

    bounds: tuple[NDArray[np.float64], NDArray[np.float64]]
    grow_m: float
    slab_m: float
    per_scan: bool
    stem: str
    labels_only: bool
    #: The files parts are written into: role (``las``, ``ply``, ``clean``) -> (path,
    #: offset of the first record, record size).
    targets: dict[str, tuple[str, int, int]]
    #: The input is a LAS of stations: each part saves its labels, and the client writes
    #: the LAS copies from the input's records (each station's own, with ``per_scan``).
    input_order: bool = False


@dataclass(frozen=True)
class ScanLabels:
    """How one scan's own labels become the project's: its window ids -> fused ids
    (``wid_lut``), each fused window's score, the offset of its candidate ids, and the
    fused windows it did not find itself (:func:`label_unseen`)."""

    wid_lut: NDArray[np.int32]
    score_lut: NDArray[np.float32]
    cand_offset: int
    unseen: list[Window]
    #: The scan's first record in the project's files (all points; without ghosts).
    start: int = 0
    clean_start: int = 0


def write_scan_part(job: ScanJob, cache_dir: str, parts_dir: str, labels: ScanLabels,
                    spec: PartSpec) -> dict[str, Any]:
    """One scan's labelled part, as a Dask task: its records written in place into the
    project's files (``spec.targets``, at the scan's first record); with ``per_scan`` the
    scan's own ``scans/<stem>_scan<index>_glass.las`` and ``.ply``; with ``labels_only``
    ``<index>.labels.npz`` (for a LAS input's order). Returns ``{"n": points}``, or
    ``{"error": message}``."""
    try:
        return _write_scan_part(job, Path(cache_dir), Path(parts_dir), labels, spec)
    except (GlassError, OSError, MemoryError) as exc:
        return {"error": first_line(exc)}
    except Exception as exc:  # a bug: name it
        return _bug(exc)


def _bug(exc: BaseException, /) -> dict[str, Any]:
    """A task's result for a bug in glasscore's code: its one line and its traceback
    (``"bug"``), which the client writes to the bug report."""
    import traceback

    return {"error": f"internal error {type(exc).__name__}: {first_line(exc)}",
            "bug": "".join(traceback.format_exception(exc))}


def _write_scan_part(job: ScanJob, cache: Path, parts: Path, labels: ScanLabels,
                     spec: PartSpec) -> dict[str, Any]:
    scan = load_job_scan(job, cache)
    pts = scan.points
    with np.load(cache / job.key / "labels.npz") as z:
        local, cand, ghost = z["window_id"], z["candidate_id"], z["ghost"]
    if local.shape[0] != pts.shape[0]:
        raise OutputError(f"{job.name} of {job.source.name!r} changed since it was "
                          "detected: run again without --resume")
    wid = labels.wid_lut[local]
    label_unseen(wid, pts, labels.unseen, grow_m=spec.grow_m, slab_m=spec.slab_m)
    lab = {"glass_window_id": wid, "glass_score": labels.score_lut[wid],
           "glass_candidate_id": np.where(cand > 0, cand + labels.cand_offset,
                                          0).astype(np.int32)}
    if spec.input_order:
        np.savez(parts / f"{job.index}.labels.npz", **lab)
    if spec.labels_only:
        return {"n": int(pts.shape[0])}
    header = las_part_header(spec.bounds, LABELS)
    if spec.per_scan:
        base = parts / "scans" / f"{spec.stem}_scan{job.index}_glass"
        if not spec.input_order:  # (else made from the input's records by the client)
            off = start_las_from_parts(base.with_suffix(".las"), header, pts.shape[0],
                                       spec.bounds)
            write_at(base.with_suffix(".las"), off,
                     las_part_records(header, pts, scan.intensity, lab, job.index))
        write_ply(base.with_suffix(".ply"), pts, scalars=lab)
    n = pts.shape[0]
    inten = scan.intensity
    for role, (path, off, size) in spec.targets.items():
        if role == "clean":
            keep = ~ghost if ghost.size else np.ones(n, dtype=bool)
            at = off + labels.clean_start * size
            for sl in _blocks(n):
                k = keep[sl]
                rec = las_part_records(header, pts[sl][k], None if inten is None
                                       else inten[sl][k],
                                       {name: v[sl][k] for name, v in lab.items()}, job.index)
                write_at(Path(path), at, rec)
                at += len(rec) * size
            continue
        for sl in _blocks(n):
            part = {name: v[sl] for name, v in lab.items()}
            rec = (las_part_records(header, pts[sl], None if inten is None else inten[sl],
                                    part, job.index) if role == "las"
                   else ply_part_records(pts[sl], part, LABELS))
            write_at(Path(path), off + (labels.start + sl.start) * size, rec)
    return {"n": int(n)}


#: Points per block of a scan's labelled records: a block's LAS records take 76 MB,
#: where a 41.6 M-point station's took 1.6 GB at once, beside its points.
#: ``GLASSCORE_PART_BLOCK`` sets another (the tests write in tiny blocks with it).
PART_BLOCK = int(os.environ.get("GLASSCORE_PART_BLOCK", "") or 1 << 21)


def _blocks(n: int, /) -> list[slice]:
    return [slice(s, min(s + PART_BLOCK, n)) for s in range(0, n, PART_BLOCK)]
