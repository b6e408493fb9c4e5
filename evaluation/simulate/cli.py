"""``glasscore-eval simulate``: write a simulated scene folder with ground truth.

::

    glasscore-eval simulate LAYOUT --seed N --step DEG --out DIR
                            [--physics real-glass-64|real-glass-tls|real-glass-os1|legacy]
                            [--pattern tls|ring64|ring64-offsets]
                            [--frames N] [--scene-file FILE.json] [--origin X Y Z]
                            [--rotation-deg A] [--name STEM] [--set physics_key=value ...]
                            [--stations N] [--overwrite]

``LAYOUT`` is ``office``, ``hall``, ``corridor``, ``mirror_room``, ``glass_corridor``,
``storefront`` or ``apartment``;
with ``--scene-file`` give no LAYOUT (or ``file``). ``--physics`` picks the model: the
optical model calibrated to a measured glass wall (``real-glass-64``, the default, with
the spinning lidar's 3 cm range noise; ``real-glass-tls``, the same glass with a
terrestrial scanner's 5 mm and its range; ``real-glass-os1``, the spinning lidar with
a street sensor's range) or the original one (``legacy``, what the library and the
committed suite use when nothing is given); ``--set`` changes single settings of it.
``--pattern`` picks the scan pattern: a TLS grid (``tls``, ``--step`` degrees, default
0.2) or a 64-ring spinning lidar (``ring64``, the Pandar QT64's rings, ``--step`` =
azimuth step, default 0.6, and ``--frames`` revolutions; ``ring64-offsets``, the same
with each channel's own azimuth offset, so the rings do not share one azimuth comb).
Bad input exits with status 2 and one line ``error: ...``. Progress goes to stderr
when stderr is a terminal.
``python -m glasscore.evaluation.simulate ...`` runs the same command stand-alone.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from glasscore.errors import GlassError, ParameterError

from .building import write_building_folder
from .folder import write_scene_folder
from .model import load_scene_json
from .physics import PHYSICS_PRESETS, PhysicsParams, physics_preset
from .raycast import SCAN_PATTERNS, scan_pattern
from .scenes import LAYOUTS, build_scene

#: The physics of ``glasscore-eval simulate`` when ``--physics`` is not given.
DEFAULT_PHYSICS = "real-glass-64"

__all__ = ["add_simulate_parser", "main", "run_simulate"]

_DESCRIPTION = ("Simulate a laser scan of a built-in layout or a scene JSON file and write "
                "DIR/<name>.laz, DIR/<name>.scanner.txt, DIR/scene.json and DIR/truth/ "
                "(regions.json, one hand-cut-like cloud per glass region, points.npz with "
                "each point's return kind, and with IfcOpenShell model.ifc, the scene as an "
                "IFC4 building model).")


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("layout", nargs="?", metavar="LAYOUT",
                   help=f"one of {', '.join(LAYOUTS)} (omit with --scene-file)")
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="layout and noise seed (default 0)")
    p.add_argument("--step", type=float, default=None, metavar="DEG",
                   help="angular step in degrees (tls: default 0.2, 0.036 = Leica RTC360; "
                   "ring64: azimuth step, default 0.6)")
    p.add_argument("--physics", default=DEFAULT_PHYSICS, choices=sorted(PHYSICS_PRESETS),
                   help=f"physics model (default {DEFAULT_PHYSICS}: calibrated to a measured "
                   "glass wall; legacy: the original model of the committed suite)")
    p.add_argument("--pattern", default="tls", choices=SCAN_PATTERNS,
                   help="scan pattern: tls (a terrestrial scanner's grid, default), ring64 "
                   "(a 64-ring spinning lidar) or ring64-offsets (the same with its "
                   "channels' azimuth offsets)")
    p.add_argument("--frames", type=int, default=1, metavar="N",
                   help="ring64: revolutions of the still sensor in one file (default 1)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="scene folder to write (must be empty or new)")
    p.add_argument("--scene-file", type=Path, metavar="FILE.json",
                   help="a scene description (glasscore.scene/1) instead of a LAYOUT")
    p.add_argument("--origin", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="world position of the scene's local origin (e.g. national grid)")
    p.add_argument("--rotation-deg", type=float, metavar="A",
                   help="rotate the scene about z by A degrees")
    p.add_argument("--name", metavar="STEM", help="file stem of the scan (default: layout)")
    p.add_argument("--set", dest="physics_set", action="append", default=[],
                   metavar="KEY=VALUE",
                   help="override a setting of --physics, e.g. returns=strongest or "
                   "duplicate_fraction=0.5 (see glasscore.evaluation.simulate.physics)")
    p.add_argument("--stations", type=int, metavar="N",
                   help="a survey of several stations: scan from the layout's first N "
                   "stations (apartment 3, office 2, others 1) and write DIR/<name>.e57 "
                   "(posed scans), DIR/<name>.las (registered, point_source_id = station) "
                   "and DIR/<name>.stations.csv, with the truth over all stations")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a non-empty --out folder")


def add_simulate_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``simulate`` subcommand on an argparse subparsers object."""
    p = subparsers.add_parser("simulate", help="simulate a TLS scan with exact ground truth",
                              description=_DESCRIPTION)
    _add_arguments(p)
    p.set_defaults(func=run_simulate)
    return p


def _physics(items: Sequence[str], preset: str = DEFAULT_PHYSICS) -> PhysicsParams:
    overrides: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError(f"--set expects KEY=VALUE, got {item!r}")
        overrides[key.strip()] = value.strip()
    return physics_preset(preset).with_overrides(overrides)


def _progress_printer(label: str) -> tuple[Callable[[str, float], None], Callable[[], None]]:
    state = {"last": -1}

    def show(stage: str, fraction: float) -> None:
        pct = int(100 * fraction)
        if pct != state["last"]:
            state["last"] = pct
            sys.stderr.write(f"\rsimulate {label}: {stage} {pct:3d}%")
            sys.stderr.flush()

    def done() -> None:
        if state["last"] >= 0:
            sys.stderr.write("\n")
            sys.stderr.flush()

    return show, done


def run_simulate(args: argparse.Namespace) -> int:
    """Run the ``simulate`` subcommand; returns 0, or 2 after one ``error:`` line."""
    done: Callable[[], None] | None = None
    try:
        physics = _physics(args.physics_set, args.physics)
        step = args.step
        if args.pattern == "tls" and step is None:
            step = 0.2
        pattern = scan_pattern(args.pattern, step_deg=step, frames=args.frames,
                               min_elevation_deg=physics.min_elevation_deg)
        if args.scene_file is not None:
            if args.layout not in (None, "file"):
                raise ParameterError(f"give either LAYOUT ({args.layout!r}) or --scene-file, "
                                     "not both")
            scene = load_scene_json(args.scene_file)
            if args.name:
                from dataclasses import replace

                scene = replace(scene, name=args.name)
        else:
            if args.layout is None:
                raise ParameterError(f"give a LAYOUT ({', '.join(LAYOUTS)}) or --scene-file")
            scene = build_scene(args.layout, seed=args.seed, name=args.name)
        if args.origin is not None or args.rotation_deg is not None:
            scene = scene.with_transform(origin=args.origin, rotation_deg=args.rotation_deg)
        progress = None
        if sys.stderr.isatty():
            progress, done = _progress_printer(scene.name)
        name = args.physics if not args.physics_set else "custom"
        if args.stations is not None:
            result = write_building_folder(scene, args.out, stations=args.stations,
                                           pattern=pattern,
                                           physics=name if name != "custom" else physics,
                                           seed=args.seed, overwrite=args.overwrite,
                                           progress=progress)
        else:
            result = write_scene_folder(scene, args.out, pattern=pattern,
                                        physics=name if name != "custom" else physics,
                                        seed=args.seed, overwrite=args.overwrite,
                                        progress=progress)
    except GlassError as exc:
        if done is not None:
            done()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if done is not None:
        done()
    kinds: dict[str, int] = {}
    for p in scene.panes:
        kinds[p.kind] = kinds.get(p.kind, 0) + 1
    kinds_txt = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "no panes"
    print(f"wrote {args.out}: {result.n_points} points ({result.paths['scan'].name}; "
          f"{args.physics} physics, {args.pattern} pattern), "
          f"{len(scene.panes)} regions ({kinds_txt}), {len(scene.openings)} openings")
    return 0


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {self.prog}: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point (``python -m glasscore.evaluation.simulate``)."""
    parser = _Parser(prog="glasscore-eval simulate", description=_DESCRIPTION)
    _add_arguments(parser)
    return run_simulate(parser.parse_args(argv))
