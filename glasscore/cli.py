"""The ``glasscore`` command line.

``glasscore detect SCAN --out DIR`` runs the detector and writes the output contract;
``glasscore presets`` lists the presets and every setting. Front-ends outside the core
(the viewer, ``glasscore.viewer``) add subcommands through the entry-point group
``glasscore.commands``; the core never imports them.

Errors a user can cause exit with status 2 and one line ``error: ...``.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import sys
import time
from collections.abc import Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, NoReturn, TextIO

from glasscore.building import count_scans
from glasscore.errors import (
    BUG_STATUS,
    GlassError,
    InternalError,
    ParameterError,
    ScannerPositionError,
    describe_os_error,
    report_bug,
)
from glasscore.io import Scan, read_scan, read_sidecar_scanner
from glasscore.outputs import (
    check_out_dir,
    file_position,
    position_name,
    resolve_scanner,
    write_outputs,
)
from glasscore.params import (
    DEFAULT_PRESET,
    Method,
    Params,
    flat_names,
    get_preset,
    parse_set_options,
    preset_names,
    to_dict,
    with_overrides,
)
from glasscore.pipeline import detect

log = logging.getLogger("glasscore")


class _Parser(argparse.ArgumentParser):
    """argparse with the project's one-line error format."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"error: {message} (see {self.prog} --help)\n")
        raise SystemExit(2)


class ProgressBar:
    """A one-line progress bar on a terminal; silent when the stream is not a TTY."""

    def __init__(self, stream: TextIO, *, enabled: bool) -> None:
        self.stream = stream
        self.enabled = enabled
        self._last = ""

    def __call__(self, stage: str, fraction: float) -> None:
        if not self.enabled:
            return
        width = 30
        filled = round(fraction * width)
        line = f"\r{stage:<12} [{'#' * filled}{'.' * (width - filled)}] {fraction * 100:5.1f}%"
        if line != self._last:
            self.stream.write(line)
            self.stream.flush()
            self._last = line

    def close(self) -> None:
        if self.enabled and self._last:
            self.stream.write("\r" + " " * len(self._last) + "\r")
            self.stream.flush()


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("glasscore")
    except PackageNotFoundError:  # run from a source tree that is not installed
        from glasscore import __version__

        return __version__


DETECT_EPILOG = f"""\
preset:
  {DEFAULT_PRESET} (ray evidence on wall planes) unless --preset names another; see
  'glasscore presets'. Without any scanner position the scanner-free 'facade' preset
  runs, with a warning.

scanner position, looked up in this order:
  1. --scanner X Y Z
  2. the scan's pose in an E57 file, a PCD's VIEWPOINT (its sensor origin), or an
     Ouster recording's lidar origin
  3. <stem>.scanner.txt beside the scan ('x y z'), then a PCD's identity VIEWPOINT
     (0 0 0 1 0 0 0, which PCL writes into every file unasked)
  4. an estimate from the points, used when it is sure (sigma <= 5 cm, at a scanner's
     height above the ground)
  5. none: the 'facade' preset runs; a preset named with --preset stops instead.
  A position that does not explain the cloud (over 5 % of the points hidden behind
  others from it: several stations merged) counts as none.

outputs in --out:
  windows.json          windows (corners, centre, normal, size, kind, evidence), the
                        candidates, the settings and timings (glasscore.windows/1)
  windows.obj           one quad per window
  <stem>_glass.las      the cloud with glass_window_id, glass_score, glass_candidate_id
  <stem>_glass.ply      the same as PLY
  images/*.png          the method's images (variance, clahe, edges, contours)
  <stem>_clean.las      with --clean: the labelled cloud without the ghost points
  windows.ifc           with --ifc: the windows as an IFC4 model (glasscore[ifc])
  An existing non-empty --out is refused unless --overwrite; a failed run leaves none.

exit status:
  0 done; 2 bad input, settings or output folder (one 'error:' line on stderr);
  {BUG_STATUS} a bug in glasscore, not a fault of the input (one 'internal error:' line
  naming the file that holds the traceback); 130 interrupted (Ctrl-C), nothing written.
"""


IFC_ADD_EPILOG = """\
matching:
  a window lies in a wall (IfcWall, IfcWallStandardCase, IfcCurtainWall) when its normal
  is within 25 deg of the wall's dominant face, its centre within the wall's half
  thickness + 0.3 m of the wall's middle and inside the wall's length and height. An
  IfcWindow, IfcDoor, IfcOpeningElement or IfcCovering already there (centre within
  0.3 m in the pane's plane and 0.5 m across it, width and height each within
  max(0.2 m, 25 %)) is the same window: it is not added again.

coordinates:
  windows.json's coordinates are taken as the map coordinates of the model's
  IfcMapConversion, else as the model's world coordinates (metres either way); the
  model's length unit is read from the model.

exit status:
  0 done; 2 bad input (one 'error:' line); 70 a bug in glasscore.
"""


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="glasscore", description="Find glass windows in laser scans.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    parser.add_argument("--version", action="version", version=f"glasscore {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    d = sub.add_parser(
        "detect", help="detect windows in a scan and write the outputs",
        description="Find the glass windows of a scan, mark them in the cloud and write "
                    "them as geometry.",
        epilog=DETECT_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    d.add_argument("scan", type=Path,
                   help="LAS/LAZ/E57/PLY/PCD/XYZ/ASC scan file, or an Ouster recording "
                        "(.osf, or .pcap with its metadata <stem>.json beside it)")
    d.add_argument("--out", type=Path, required=True, help="output folder")
    d.add_argument("--scanner", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="scanner position in the scan's coordinates (overrides the E57 "
                        "pose and the <stem>.scanner.txt sidecar)")
    d.add_argument("--scan-index", type=int, action="append", metavar="I",
                   help="run only this scan of a multi-scan E57 (0-based; repeatable); "
                        "default: every scan, fused into one set of windows. For an Ouster "
                        "recording: the frame to run (0-based, once; default 0)")
    d.add_argument("--stations", type=Path, metavar="FILE",
                   help="CSV 'id,x,y,z' of the station positions of a registered LAS/LAZ "
                        "of several stations (told apart by point_source_id, else by gaps "
                        "in GPS time)")
    d.add_argument("--trajectory", type=Path, metavar="FILE",
                   help="a mobile run: CSV 'time,x,y,z[,qx,qy,qz,qw]' of the sensor's path "
                        "(GPS time of the LAS/LAZ points); the run is cut into --slice-s "
                        "slices, each seen from the path's position at its middle")
    d.add_argument("--slice-s", type=float, default=0.1, metavar="S",
                   help="with --trajectory: seconds per slice (default 0.1, one turn of a "
                        "10 Hz spinning lidar)")
    d.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="worker processes of the local Dask cluster for a file of several "
                        "scans (default: one per core)")
    d.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the scans on the Dask cluster at this scheduler address "
                        "(e.g. tcp://10.0.0.5:8786) instead of a local one; its workers "
                        "must see the scan file and --out at the same paths")
    d.add_argument("--worker-memory", metavar="SIZE",
                   help="memory limit of each local worker, e.g. 6GB (default: the "
                        "machine's memory shared by the workers)")
    d.add_argument("--resume", action="store_true",
                   help="reuse the results of scans already done in --out (same file, "
                        "scan and settings) and replace its outputs")
    d.add_argument("--skip-failed", action="store_true",
                   help="write the outputs without the scans that failed (default: a "
                        "failed scan stops the run before any output is written)")
    d.add_argument("--labels", choices=("merged", "per-scan"), default="merged",
                   help="several scans: one labelled cloud of all scans with "
                        "point_source_id = scan (merged, default), or one per scan in "
                        "scans/ (per-scan)")
    d.add_argument("--preset", default=None,
                   help=f"parameter preset: {', '.join(preset_names())} (default "
                        f"{DEFAULT_PRESET}; without any scanner position, and none that can "
                        "be estimated, the scanner-free 'facade' preset runs instead)")
    d.add_argument("--set", dest="overrides", action="append", metavar="NAME=VALUE",
                   help="override one setting, e.g. --set canny.high=30 (repeatable)")
    d.add_argument("--overwrite", action="store_true",
                   help="replace glasscore outputs in a non-empty --out folder")
    d.add_argument("--clean", action="store_true",
                   help="also write <stem>_clean.las without the ghost points behind glass "
                        "and mirrors (physics preset)")
    d.add_argument("--ifc", action="store_true",
                   help="also write windows.ifc, the windows as an IFC4 model (needs "
                        "IfcOpenShell: pip install 'glasscore[ifc]')")
    d.add_argument("--crs", metavar="EPSG:NNNN",
                   help="with --ifc: the projected coordinate system the scan's coordinates "
                        "are in, for the IFC's georeference (default: the one a LAS/LAZ "
                        "header names; without either, the IFC keeps the coordinates "
                        "without a map conversion)")
    d.add_argument("--no-progress", action="store_true", help="no progress bar")
    d.set_defaults(func=_run_detect)

    ps = sub.add_parser("presets", help="list presets and their settings")
    ps.add_argument("name", nargs="?", help="show the settings of this preset, with their "
                                            "units and meaning")
    ps.add_argument("--all", action="store_true",
                    help="also the settings that the preset's method does not use")
    ps.set_defaults(func=_run_presets)

    ifc = sub.add_parser("ifc", help="work with IFC models (add the windows to a model)",
                         description="Work with IFC building models.")
    ifc_sub = ifc.add_subparsers(dest="ifc_command", required=True, parser_class=_Parser)
    add = ifc_sub.add_parser(
        "add", help="add the detected windows to an existing IFC model",
        description="Add the windows of a 'glasscore detect' output folder to an existing "
                    "IFC4 model: each in the wall that holds it (an IfcOpeningElement "
                    "voiding the wall, an IfcWindow filling it), windows the model already "
                    "has left as they are. The input model is never changed.",
        epilog=IFC_ADD_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    add.add_argument("model", type=Path, metavar="MODEL.ifc", help="the IFC model (IFC4)")
    add.add_argument("detections", type=Path, metavar="OUT_DIR",
                     help="the folder 'glasscore detect --out' wrote (its windows.json)")
    add.add_argument("--out", type=Path, required=True, metavar="FILE.ifc",
                     help="the model with the windows (not the input)")
    add.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    add.set_defaults(func=_run_ifc_add)

    for ep in entry_points(group="glasscore.commands"):
        try:
            register = ep.load()
        except ImportError as exc:  # a front-end whose extra is not installed
            log.debug("glasscore command %s unavailable: %s", ep.name, exc)
            continue
        register(sub)
    return parser


def _run_detect(args: argparse.Namespace) -> int:
    t_all = time.perf_counter()
    if args.crs is not None and not args.ifc:
        raise ParameterError(f"--crs {args.crs} georeferences windows.ifc, which only --ifc "
                             "writes: add --ifc, or leave out --crs")
    if args.ifc:
        from glasscore.io.ifc import parse_crs, require_ifcopenshell

        require_ifcopenshell()  # (before any work: the extra is optional)
        if args.crs is not None:
            args.crs = parse_crs(args.crs)
    chosen = args.preset is not None
    if args.preset is None:
        args.preset = DEFAULT_PRESET
    params = with_overrides(get_preset(args.preset), parse_set_options(args.overrides))
    if args.clean and params.pipeline.method is not Method.OPENINGS:
        raise ParameterError(
            f"--clean needs the ghost points that only the openings method finds; preset "
            f"{args.preset!r} uses {params.pipeline.method.value}: use --preset physics")
    if args.workers < 1:
        raise ParameterError(f"--workers must be at least 1, got {args.workers}")
    check_out_dir(args.out, overwrite=args.overwrite or args.resume)
    bar = ProgressBar(sys.stderr, enabled=sys.stderr.isatty() and not args.no_progress)
    indices = args.scan_index
    scan = None
    t0 = time.perf_counter()
    if args.scan.suffix.lower() == ".e57" and args.scan.is_file():
        n_scans = len(indices) if indices else count_scans(args.scan)
        if n_scans > 1:
            if args.scanner is not None:
                raise ParameterError(
                    f"--scanner gives one position, but {n_scans} scans of "
                    f"{args.scan.name!r} are to be run, each from its pose: pick one with "
                    "--scan-index I")
            return _run_project(args, params, bar, t_all)
    else:
        if indices and len(indices) > 1:
            what = ("is an Ouster recording: one frame runs at a time"
                    if args.scan.suffix.lower() in (".osf", ".pcap")
                    else "is no E57: it holds one scan")
            raise ParameterError(f"--scan-index given {len(indices)} times, but "
                                 f"{args.scan.name!r} {what}")
    if args.trajectory is not None and (args.stations is not None or args.scanner is not None):
        raise ParameterError("--trajectory gives the sensor's positions: leave out "
                             "--stations and --scanner")
    if args.trajectory is not None and args.scan.suffix.lower() not in (".las", ".laz"):
        raise ParameterError(f"--trajectory needs a LAS/LAZ with each point's GPS time, "
                             f"got {args.scan.name!r}")
    bar("load", 0.0)
    if args.scan.suffix.lower() in (".osf", ".pcap"):
        from glasscore.io.ouster import quiet_sdk_console

        quiet_sdk_console()
    scan = read_scan(args.scan, scan_index=indices[0] if indices else 0)
    t_load = time.perf_counter() - t0
    if args.trajectory is not None:
        return _run_project(args, params, bar, t_all, scan=scan)
    if scan.stations is not None:
        n = len(scan.stations.stations)
        if args.stations is not None:
            return _run_project(args, params, bar, t_all, scan=scan)
        if args.scanner is None and read_sidecar_scanner(scan.source) is None:
            return _run_project(args, params, bar, t_all, scan=scan)  # positions estimated
        log.warning("%s holds %d stations (told apart by %s), but one position is given: "
                    "running it as one scan; give --stations FILE to run each station "
                    "from its own position", args.scan.name, n, scan.stations.by)
    t0 = time.perf_counter()
    ref = _reference(scan, args, params, chosen=chosen, bar=bar)
    before = {"load": t_load}
    if params.pipeline.method is not Method.FACADE:
        step = ("position_estimate" if ref.info.get("source") in ("estimated", "none")
                else "position_check")
        before[step] = time.perf_counter() - t0
    hidden = ref.info.get("hidden_share")
    advice = (f"give --scanner X Y Z or {scan.source.stem}.scanner.txt to run "
              f"{args.preset}")
    if hidden is not None and params.pipeline.method is not Method.FACADE:
        named = {"flag": "--scanner", "e57_pose": "E57 pose",
                 "viewpoint": position_name(scan),
                 "sidecar": f"{scan.source.stem}.scanner.txt"}.get(str(ref.info["source"]),
                                                                  "given")
        why = (f"{float(hidden):.0%} of its points lie behind others as seen from the "
               f"{named} position: one position does not explain the cloud (several "
               "stations merged, or a wrong position)")
        if chosen:
            log.warning("%s: %s; running %s from it as asked (--preset facade needs no "
                        "position)", scan.source.name, why, args.preset)
        else:
            from glasscore.station import Reference

            ref = Reference(None, {"source": "none", "given": ref.info["source"],
                                   "hidden_share": hidden}, why_none=why)
            advice = f"pass --preset {args.preset} to run it from that position anyway"
    if ref.position is None and params.pipeline.method is not Method.FACADE:
        log.warning("no usable scanner position for %s (%s): running the scanner-free "
                    "method (preset facade) instead of %s; %s", scan.source.name,
                    ref.why_none, args.preset, advice)
        if args.clean:
            raise ParameterError("--clean needs the ghost points that only the physics "
                                 f"preset finds, and that needs a scanner position "
                                 f"({ref.why_none}): {advice}, or leave out --clean")
        args.preset = "facade"
        params = with_overrides(get_preset("facade"), parse_set_options(args.overrides))
    try:
        result = detect(scan.points, scanner=ref.position, params=params,
                        intensity=scan.intensity, return_number=scan.return_number,
                        progress=bar)
        bar("write", 0.0)
        written_times = dict(before)
        written = write_outputs(result, scan, args.out, preset=args.preset, params=params,
                                overwrite=True, clean=args.clean, ifc=args.ifc,
                                crs=args.crs, extra_json={"scanner_info": ref.info},
                                timings=written_times)
    finally:
        bar.close()
    timings = {**before, **result.timings_s, **written_times}
    _summary(sys.stdout, scan_name=str(args.scan), n_points=result.n_points, result=result,
             timings=timings, out=written["json"].parent, total=time.perf_counter() - t_all,
             preset=args.preset)
    return 0


def _reference(scan: Scan, args: argparse.Namespace, params: Params, *, chosen: bool,
               bar: ProgressBar) -> Any:
    """Where a one-scan input is seen from: the flag, the E57 pose, the sidecar, else the
    estimate when it is sure enough (:func:`glasscore.station.reference_for`). A preset
    named on the command line that needs a position stops with the usual error when none
    can be had; the default preset gives way to ``facade``."""
    from glasscore.station import reference_for

    if params.pipeline.method is Method.FACADE:
        return _no_reference()
    given, source = None, "none"
    if args.scanner is not None:
        given, source = resolve_scanner(scan, explicit=args.scanner), "flag"
    elif (found := file_position(scan)) is not None:
        given, source = found
    if given is None:
        bar("estimate position", 0.0)
    ref = reference_for(scan.points, given=given, source=source)
    if ref.position is None and chosen:
        raise ScannerPositionError(
            f"no scanner position for {scan.source.name!r} ({ref.why_none}): give one with "
            f"--scanner X Y Z or write 'x y z' into {scan.source.stem}.scanner.txt beside "
            "the scan, or run the scanner-free method with --preset facade")
    if ref.position is not None and ref.info.get("source") == "estimated":
        log.warning("no scanner position for %s: estimated at (%.2f, %.2f, %.2f), "
                    "sigma %.3f m", scan.source.name, *ref.position, ref.info["sigma_m"])
    return ref


def _no_reference() -> Any:
    from glasscore.station import Reference

    return Reference(None, {"source": "none"}, why_none="the facade preset uses none")


def _run_project(args: argparse.Namespace, params: Params, bar: ProgressBar, t_all: float,
                 *, scan: Scan | None = None) -> int:
    """Several scans: plan, run them on Dask, fuse, write (:mod:`glasscore.building`)."""
    from glasscore import building

    cache = (args.out / building.CACHE_DIR).resolve()
    # A run that fails before its first scan starts (a bad stations file, no scheduler)
    # leaves no --out behind; once scans ran, their results stay for --resume.
    fresh = not args.out.exists()
    started = False
    try:
        if args.trajectory is not None:
            assert scan is not None
            plan = building.plan_trajectory(args.scan, scan, args.trajectory,
                                            preset=args.preset, params=params,
                                            cache_dir=cache, slice_s=args.slice_s,
                                            progress=bar)
        else:
            plan = building.plan_scans(args.scan, preset=args.preset, params=params,
                                       cache_dir=cache, scan_indices=args.scan_index,
                                       stations_file=args.stations, scan=scan,
                                       progress=bar)
        del scan  # a LAS's stations are in the cache now: each task reads its own
        with building.dask_client(workers=max(1, min(args.workers, len(plan.jobs))),
                                  scheduler=args.scheduler,
                                  memory_limit=args.worker_memory) as client:
            started = True
            results, failures = building.run_scans(
                plan.jobs, params=params, preset=args.preset, cache_dir=cache,
                client=client, resume=args.resume, progress=bar)
            bugs = [f for f in failures if f.bug]
            if bugs and (not args.skip_failed or not results):
                f = bugs[0]
                raise InternalError(
                    f"scan {f.job.index} ({f.job.name!r}) failed: {f.message}"
                    + (f"; the results of the other {len(results)} scans are kept in --out "
                       "for --resume" if results else ""), details=str(f.bug))
            for f in bugs:  # --skip-failed: the outputs without them, the bug reported
                log.warning("scan %d (%s) hit a bug and is left out: %s", f.job.index,
                            f.job.name, report_bug(InternalError(f.message, details=str(f.bug)),
                                                   program="glasscore"))
            if failures and (not args.skip_failed or not results):
                listed = "; ".join(f"scan {f.job.index} ({f.job.name!r}): {f.message}"
                                   for f in failures[:3])
                more = f" and {len(failures) - 3} more" if len(failures) > 3 else ""
                kept = (f"; the results of the other {len(results)} are kept in --out: fix "
                        "the input and run again with --resume, or pass --skip-failed to "
                        "write the outputs without the failed scans") if results else ""
                raise GlassError(f"{len(failures)} of {len(plan.jobs)} scans failed: "
                                 f"{listed}{more}{kept}")
            bar("write", 0.0)
            t0 = time.perf_counter()
            written, doc, fused = building.write_project(
                plan.jobs, results, args.out, source=args.scan,
                display_source=str(args.scan), preset=args.preset, params=params,
                cache_dir=cache, by=plan.by, overwrite=True, clean=args.clean,
                ifc=args.ifc, crs=args.crs,
                per_scan=args.labels == "per-scan", stations=plan.stations,
                failures=failures, client=client, progress=bar)
        t_write = time.perf_counter() - t0
    except BaseException:
        if fresh and not started and args.out.is_dir():
            shutil.rmtree(args.out, ignore_errors=True)
        raise
    finally:
        bar.close()
    _project_summary(sys.stdout, args=args, doc=doc, fused=fused, failures=failures,
                     out=written["json"].parent, t_write=t_write,
                     total=time.perf_counter() - t_all)
    return 0


def _project_summary(stream: TextIO, *, args: argparse.Namespace, doc: dict[str, Any],
                     fused: list[Any], failures: list[Any], out: Path, t_write: float,
                     total: float) -> None:
    kinds: dict[str, int] = {}
    for f in fused:
        kinds[f.window.kind] = kinds.get(f.window.kind, 0) + 1
    kind_text = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "none"
    multi = sum(1 for f in fused if len(f.seen_from) > 1)
    lines = [f"glasscore detect: {args.scan} (preset {args.preset})",
             f"  scans       {len(doc['scans'])} ({doc['scans_by']}), "
             f"{doc['n_points']:,} points"]
    for s in doc["scans"]:
        again = ", from --resume" if s.get("resumed") else ""
        lines.append(f"    scan {s['index']:<3} {s['name'][:28]:<28} {s['n_points']:>11,} points  "
                     f"{s['windows']:>3} windows  {s['seconds']:.1f} s{again}")
    for f in failures:
        lines.append(f"    scan {f.job.index:<3} FAILED: {f.message}")
    lines.append(f"  windows     {len(fused)} ({kind_text}); {multi} seen from more than "
                 "one scan")
    for f in fused:
        w, c = f.window, f.window.center
        sure = f" ({w.kind_confidence:.2f})" if w.kind_confidence is not None else ""
        seen = ",".join(str(i) for i in f.seen_from)
        lines.append(f"    #{w.id:<3} {w.kind}{sure}  {w.width_m:.2f} x {w.height_m:.2f} m  "
                     f"centre ({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f})  seen from {seen}")
    timings = dict(doc.get("timings_s", {}))
    fusion = timings.pop("fusion", None)
    own = {k: timings.pop(k) for k in list(timings) if k.startswith("write")}
    lines.append("  seconds     scans (summed over them) " + _seconds(timings))
    lines.append("              " + (f"fusion {fusion:.2f}, " if fusion is not None else "")
                 + f"write {t_write:.2f}"
                 + (" (" + ", ".join(f"{k.removeprefix('write_').replace('_', ' ')} {v:.2f}"
                                     for k, v in own.items()) + ")" if own else "")
                 + f"; total {total:.2f}")
    lines.append(f"  written to  {out}")
    stream.write("\n".join(lines) + "\n")


def _summary(stream: TextIO, *, scan_name: str, n_points: int, result: Any,
             timings: dict[str, float], out: Path, total: float, preset: str) -> None:
    acc = sum(1 for c in result.candidates if c.accepted)
    rej = len(result.candidates) - acc
    kinds: dict[str, int] = {}
    for w in result.windows:
        kinds[w.kind] = kinds.get(w.kind, 0) + 1
    kind_text = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "none"
    grid = (f"{result.image_shape[1]} x {result.image_shape[0]} px at "
            f"{result.deg_per_px:g} deg/px" if result.cell_m is None else
            f"{result.image_shape[1]} x {result.image_shape[0]} cells of {result.cell_m:.2f} "
            "m on the wall with the most windows (no scanner position: scanner-free method)")
    lines = [
        f"glasscore detect: {scan_name} (preset {preset})",
        f"  points      {n_points:,}",
        f"  image       {grid}",
        f"  candidates  {acc} accepted, {rej} rejected",
        f"  windows     {len(result.windows)} ({kind_text})",
    ]
    for w in result.windows:
        c = w.center
        sure = f" ({w.kind_confidence:.2f})" if w.kind_confidence is not None else ""
        lines.append(f"    #{w.id:<3} {w.kind}{sure}  score {w.score:.3f}  "
                     f"{w.width_m:.2f} x {w.height_m:.2f} m  "
                     f"centre ({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f})  {w.n_points:,} points")
    lines.append("  seconds     " + _seconds(timings) + f"; total {total:.2f}")
    if result.ghost is not None:
        lines.append(f"  ghosts      {result.n_ghosts:,} points (mirror images behind "
                     "glass and mirrors)")
    if "ghost_intensity" in result.tests_not_run:
        lines.append("  not run     ghost brightness test: the file has no intensity, so glass "
                     "rests on geometry alone")
    lines.append(f"  written to  {out}")
    stream.write("\n".join(lines) + "\n")


def _seconds(timings: dict[str, float], /) -> str:
    """The summary's seconds: each stage, the writes summed with their parts after."""
    stages = [f"{k.replace('_', ' ')} {v:.2f}" for k, v in timings.items()
              if not k.startswith("write")]
    writes = {k.removeprefix("write_"): v for k, v in timings.items() if k.startswith("write")}
    if writes:
        parts = ", ".join(f"{k} {v:.2f}" for k, v in writes.items())
        stages.append(f"write {sum(writes.values()):.2f} ({parts})")
    return ", ".join(stages)


def _run_ifc_add(args: argparse.Namespace) -> int:
    from glasscore.io.ifc import require_ifcopenshell

    require_ifcopenshell()
    from glasscore.io.ifc_add import add_to_model

    report = add_to_model(args.model, args.detections, args.out, overwrite=args.overwrite)
    lines = [f"glasscore ifc add: {args.model} + {args.detections / 'windows.json'}"]
    lines.append("  coordinates  " + ("the model's map conversion (IfcMapConversion)"
                                      if report.georeferenced else
                                      "no map conversion: windows.json's are the model's "
                                      "world coordinates"))
    for wid, cls, wall in report.added:
        lines.append(f"    #{wid:<3} added   {cls}" + (f" in {wall}" if wall else
                                                       " (in no wall)"))
    for wid, what in report.existing:
        lines.append(f"    #{wid:<3} already {what}")
    n = len(report.added)
    if n == 0:
        lines.append(f"  nothing added: all {len(report.existing)} windows are in the model "
                     "already" if report.existing else "  nothing added: windows.json "
                     "holds no windows")
    else:
        lines.append(f"  added {n} windows, {len(report.existing)} already in the model")
    lines.append(f"  written to   {args.out}")
    sys.stdout.write("\n".join(lines) + "\n")
    if report.free:
        log.warning("%d of the added windows lie in no wall of the model (ids %s): added "
                    "to the storey on their own", len(report.free),
                    ", ".join(map(str, report.free)))
    return 0


def _run_presets(args: argparse.Namespace) -> int:
    from glasscore.params import PRESET_DOCS, SETTING_DOCS, used_names

    if args.name is None:
        for name in preset_names():
            default = " (default)" if name == DEFAULT_PRESET else ""
            sys.stdout.write(f"{name + default:<30} {PRESET_DOCS.get(name, '')}\n")
        return 0
    p = get_preset(args.name)
    values = to_dict(p)
    names = flat_names(p) if args.all else used_names(p)
    rows = []
    for key in names:
        sec, name = key.split(".")
        unit, meaning = SETTING_DOCS.get(key, ("", ""))
        rows.append((f"{key} = {values[sec][name]}", unit, meaning))
    width = max(len(r[0]) for r in rows)
    uwidth = max(len(r[1]) for r in rows)
    out = [f"{a:<{width}}  {u:<{uwidth}}  {m}".rstrip() for a, u, m in rows]
    hidden = len(flat_names(p)) - len(names)
    if hidden:
        out.append(f"# {hidden} more settings that the {p.pipeline.method.value} method does "
                   f"not use: glasscore presets {args.name} --all")
    sys.stdout.write("\n".join(out) + "\n")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``glasscore`` script; returns the exit status."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                            format="%(levelname)s %(name)s: %(message)s")
        if not args.verbose:
            # laspy logs a corrupt LAZ's error itself before raising it; the one
            # `error:` line below says it
            logging.getLogger("laspy").setLevel(logging.CRITICAL)
        # A library's warning (numpy on a degenerate input, Dask) goes to the log, shown
        # with -v, not into the one line the user gets
        logging.captureWarnings(True)
        logging.getLogger("py.warnings").setLevel(logging.INFO if args.verbose
                                                  else logging.ERROR)
    except KeyboardInterrupt:  # (a Ctrl-C before the work: still one line)
        sys.stderr.write("error: interrupted; no outputs were written\n")
        return 130
    try:
        return int(args.func(args))
    except GlassError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted; no outputs were written\n")
        return 130
    except BrokenPipeError:
        # the reader of our output went away (glasscore presets physics | head): quiet,
        # and no second error when Python flushes stdout at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:
        # the system refused a read or a write the checks before the work could not
        # foresee (the disk full, a folder removed meanwhile): one line, no traceback
        sys.stderr.write(f"error: {describe_os_error(exc)}\n")
        return 2
    except MemoryError:
        sys.stderr.write("error: out of memory; no outputs were written (free memory, or "
                         "run fewer --workers)\n")
        return 2
    except Exception as exc:  # not the input's fault: a bug, said so, with its traceback
        sys.stderr.write(report_bug(exc, program="glasscore",
                                    argv=list(argv) if argv is not None else sys.argv[1:])
                         + "\n")
        return BUG_STATUS
    finally:
        logging.captureWarnings(False)


if __name__ == "__main__":
    raise SystemExit(main())
