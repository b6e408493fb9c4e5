"""Detect glass windows on every cloud CloudCompare loaded, from the command line.

Run by CloudCompare-PythonRuntime, after the clouds are loaded::

    CloudCompare -SILENT -O scan.e57 \\
        -PYTHON_SCRIPT <installed plugin folder>/batch.py [--preset NAME] \\
        [--scanner X Y Z] [--set section.name=value ...] [--suffix glass] [--overwrite] \\
        [--no-save]

``python -c "import glasscore.cloudcompare as p; print(p.BATCH_SCRIPT)"`` prints the path.
Everything after the script name goes to ``sys.argv[1:]`` (PythonRuntime puts the
CloudCompare executable in ``sys.argv[0]``), so the CloudCompare options must come
before ``-PYTHON_SCRIPT``.

Per loaded cloud (``pycc.GetCmdLineInstance().clouds()[i].pc``) the scanner position is,
as for ``glasscore detect``: ``--scanner`` (global coordinates) > the cloud's TLS/GBL
sensor or ``E57_pose`` metadata > ``<basename>.scanner.txt`` beside the loaded file >
the estimate from the points when it is sure enough. With none of these, the
scanner-free preset ``facade`` runs when no ``--preset`` was named; a named preset that
needs a position fails for that cloud. The loaded file is known only as
``CLCloudDesc.path`` (its folder) and ``.basename`` (``QFileInfo::completeBaseName``:
the name without its last extension), which is enough for the sidecar.

Saving. Each processed cloud is written beside its file as ``<basename>_<suffix>.bin``
(CloudCompare's BIN keeps the scalar fields and the ``Glass windows`` group) with
``pycc.FileIOFilter.SaveToFile``, the call the real build accepts. An existing file is
not replaced unless ``--overwrite`` is given; that is checked before the detection runs.
Only where ``FileIOFilter`` is missing or fails does the script fall back to
``ccCommandLineInterface.exportEntity`` (the current export format), which the
PythonRuntime build we tested rejects for every argument list. A cloud that could not
be saved is one Console error, and the script fails. For another format, pass
``--no-save`` and let CloudCompare save after the script: ``... -PYTHON_SCRIPT batch.py
--no-save -C_EXPORT_FMT LAS -SAVE_CLOUDS``.

Entry-point plugins are not loaded in command-line mode, so this script imports the
adapter itself (falling back to the source tree it lives in when glasscore is not
installed in CloudCompare's Python environment).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

try:
    from glasscore.cloudcompare import adapter
except ModuleNotFoundError:  # run from a source checkout that is not pip-installed
    _here = globals().get("__file__")
    if _here is None:
        raise
    sys.path.insert(0, str(Path(_here).resolve().parents[2]))
    from glasscore.cloudcompare import adapter

from glasscore.errors import GlassError
from glasscore.io import read_sidecar_scanner
from glasscore.params import DEFAULT_PRESET, parse_set_options, preset_names

#: The file filter of CloudCompare's own format (``BinFilter``), for ``SaveToFile``.
BIN_FILTER = "CloudCompare entities (*.bin)"
HOW_TO = ("Give one with --scanner X Y Z, or put a <name>.scanner.txt with 'x y z' beside "
          "the scan file, or load the scan from an E57 file with scan poses.")


def parse_args(argv: Sequence[str], /) -> argparse.Namespace:
    """The script's options (``sys.argv[1:]`` under CloudCompare)."""
    ap = argparse.ArgumentParser(
        prog="CloudCompare -SILENT -O SCAN -PYTHON_SCRIPT batch.py",
        description="Mark glass windows on every loaded cloud and save it.")
    ap.add_argument("--preset", default=None, choices=preset_names(),
                    help=f"glasscore preset (default {DEFAULT_PRESET}, or 'facade' for a "
                         "cloud with no scanner position to be found)")
    ap.add_argument("--scanner", nargs=3, type=float, metavar=("X", "Y", "Z"),
                    help="scanner position in the file's coordinates (wins over the sensor)")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY=VALUE", help="override one setting, e.g. canny.high=30")
    ap.add_argument("--suffix", default="glass", help="suffix of the saved file names")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace an existing <basename>_<suffix>.bin")
    ap.add_argument("--no-save", dest="save", action="store_false",
                    help="do not save the clouds (e.g. when -SAVE_CLOUDS follows elsewhere)")
    return ap.parse_args(list(argv))


def sidecar_scanner(desc: Any, /) -> Any:
    """``<path>/<basename>.scanner.txt`` of a loaded cloud, or None."""
    # read_sidecar_scanner takes the scan's path and looks beside it for <stem>.scanner.txt;
    # the extension is unknown here (CLEntityDesc keeps only the base name), and unused.
    return read_sidecar_scanner(Path(str(desc.path)) / f"{desc.basename}.scan")


def main(argv: Sequence[str] | None = None, /, *, pycc_module: ModuleType | None = None,
         detect: Any = None) -> int:
    """Process every loaded cloud; 0 when all succeeded, 1 otherwise, 2 for bad usage."""
    pycc = pycc_module or importlib.import_module("pycc")
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        overrides = parse_set_options(args.overrides)
    except GlassError as exc:
        pycc.ccLog.Error(f"[glasscore] {exc}")
        return 2
    cmd = pycc.GetCmdLineInstance()
    descs = list(cmd.clouds())
    if not descs:
        pycc.ccLog.Error("[glasscore] no cloud loaded: put -O <scan file> before -PYTHON_SCRIPT")
        return 2

    failures = 0
    for desc in descs:
        cloud = desc.pc
        tag = f"[glasscore] '{cloud.getName()}':"
        target = output_path(desc, args.suffix)
        if args.save:
            problem = _unwritable(target, overwrite=args.overwrite)
            if problem:
                pycc.ccLog.Error(f"{tag} {problem}; nothing was run")
                failures += 1
                continue
        scanner = args.scanner
        if scanner is None and adapter.sensor_position(cloud, pycc_module=pycc)[0] is None:
            try:
                scanner = sidecar_scanner(desc)
            except GlassError as exc:
                pycc.ccLog.Error(f"{tag} {exc}")
                failures += 1
                continue
        summary = adapter.run_on_cloud(
            cloud, preset=args.preset or DEFAULT_PRESET, overrides=overrides, scanner=scanner,
            progress=adapter.LogProgress(pycc, prefix=tag), pycc_module=pycc, detect=detect,
            facade_fallback=args.preset is None, how_to=HOW_TO)
        if summary.status != "ok":
            failures += 1
            continue
        if args.save:
            error = save_cloud(pycc, cmd, desc, target, suffix=args.suffix)
            if error:
                pycc.ccLog.Error(f"{tag} could not be saved: {error}")
                failures += 1
            else:
                pycc.ccLog.Print(f"{tag} saved as {target}")
    return 1 if failures else 0


def output_path(desc: Any, suffix: str, /) -> Path:
    """Where a loaded cloud is saved: ``<its folder>/<basename>_<suffix>.bin``."""
    return Path(str(desc.path)) / f"{desc.basename}_{suffix}.bin"


def _unwritable(target: Path, /, *, overwrite: bool) -> str:
    """Why ``target`` cannot be written (empty: it can)."""
    if target.exists() and not overwrite:
        return f"{target} exists; pass --overwrite to replace it"
    folder = target.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        return f"cannot write into {folder}"
    return ""


def save_cloud(pycc: Any, cmd: Any, desc: Any, target: Path, /, *, suffix: str) -> str:
    """Save the cloud of ``desc`` with its scalar fields and children; the error text,
    empty on success.

    ``FileIOFilter.SaveToFile`` returns nothing in the Python binding, so success is the
    file being there afterwards. Where that call is missing or fails, the command-line
    interface's ``exportEntity`` is tried (it returns an error text, empty on success)."""
    errors = []
    io = getattr(pycc, "FileIOFilter", None)
    if io is not None:
        existed = target.exists()
        try:
            io.SaveToFile(desc.pc, str(target), io.SaveParameters(), BIN_FILTER)
        except (TypeError, RuntimeError) as exc:
            errors.append(f"FileIOFilter.SaveToFile: {_first_line(exc)}")
        else:
            if target.is_file() and target.stat().st_size > 0:
                return ""
            errors.append(f"FileIOFilter.SaveToFile wrote no {target.name}")
        if not existed and target.exists():
            target.unlink()  # a part-written file of ours: no partial output
    try:
        error = str(cmd.exportEntity(desc, suffix) or "")
    except TypeError as exc:
        errors.append(f"exportEntity: {_first_line(exc)}")
    else:
        if not error:
            return ""
        errors.append(f"exportEntity: {error}")
    return "; ".join(errors)


def _first_line(exc: BaseException, /) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


if __name__ == "__main__":
    status = main()
    if status:
        raise SystemExit(status)  # makes the -PYTHON_SCRIPT command, and CloudCompare, fail
