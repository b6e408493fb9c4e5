"""The CloudCompare action "Export glass windows as IFC": a cloud's windows as IFC4.

The file is the one ``glasscore detect --ifc`` writes as ``windows.ifc``
(:func:`glasscore.io.ifc.write_ifc`), here named ``<stem>_windows.ifc`` and put beside the
file the cloud was opened from (:func:`~glasscore.cloudcompare.adapter.loaded_file`). The
documented ``pycc`` API has no file dialog and CloudCompare bundles no Qt binding, so no
dialog asks where: the path is fixed, and an existing file there is never replaced (the
export stops with a Console error that names it; move or rename it and run again).

The windows are those of the cloud's last detection, kept on its *Glass windows* group
(:data:`~glasscore.cloudcompare.adapter.WINDOWS_KEY`, in the file's global coordinates);
a cloud without one is detected first, as **Detect glass windows** does. The coordinate
system is the one a LAS/LAZ file's header names (:func:`glasscore.io.ifc.crs_for`).

Like :mod:`~glasscore.cloudcompare.adapter`, this module never imports ``pycc`` at import
time, and IfcOpenShell only when a model is written.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from glasscore.cloudcompare.adapter import (
    GROUP_NAME,
    WINDOWS_KEY,
    DetectFn,
    DialogProgress,
    ProgressCallback,
    _children,
    _import_pycc,
    loaded_file,
    point_clouds,
    run_on_cloud,
)
from glasscore.errors import GlassError, OutputError
from glasscore.io import atomic_path
from glasscore.result import Window

#: What a cloud's IFC file is called, after the stem of the file it was opened from.
IFC_SUFFIX = "_windows.ifc"
#: The action's name, for messages.
ACTION_NAME = "Export glass windows as IFC"
#: Where to install the extra: CloudCompare runs its own Python.
INSTALL_WHERE = ("into the Python environment CloudCompare's Python plugin uses (see the "
                 "plugin's README, Install), then restart CloudCompare")


@dataclass(frozen=True)
class ExportSummary:
    """What one export did for one cloud.

    ``status`` is ``"ok"`` (``path`` written), ``"empty"`` (no windows, nothing
    written), ``"cancelled"`` or ``"error"`` (nothing written; ``message`` says why).
    """

    cloud_name: str
    status: str
    message: str = ""
    path: Path | None = None
    n_windows: int = 0


def ifc_path_for(cloud: Any, /) -> Path | None:
    """``<stem>_windows.ifc`` beside the file ``cloud`` was opened from, or None when
    CloudCompare does not tell which file that was."""
    source = loaded_file(cloud)
    return None if source is None else source.with_name(source.stem + IFC_SUFFIX)


def last_windows(cloud: Any, /) -> list[Window] | None:
    """The windows of the cloud's last detection (its *Glass windows* group), or None
    when it has no such group or the group holds no windows (e.g. made by hand)."""
    for child in _children(cloud):
        if child.getName() == GROUP_NAME and child.hasMetaData(WINDOWS_KEY):
            try:
                doc = json.loads(str(child.getMetaData(WINDOWS_KEY)))
                return [Window.from_json(w) for w in doc]
            except (TypeError, ValueError, KeyError):
                return None
    return None


def check_ifcopenshell(pycc: ModuleType, /) -> bool:
    """True when IfcOpenShell can be imported; else one Console error naming the extra."""
    try:
        from glasscore.io.ifc import require_ifcopenshell

        require_ifcopenshell(needed_by=ACTION_NAME)
    except OutputError as exc:
        pycc.ccLog.Error(f"[glasscore] {exc} {INSTALL_WHERE}")
        return False
    return True


def export_ifc(cloud: Any, /, *, path: str | Path | None = None, preset: str,
               overrides: Mapping[str, Any] | None = None,
               progress: ProgressCallback | None = None,
               pycc_module: ModuleType | None = None, detect: DetectFn | None = None,
               facade_fallback: bool = True) -> ExportSummary:
    """Write the windows of ``cloud``'s last detection as an IFC4 file.

    Parameters
    ----------
    cloud : pycc.ccPointCloud
    path : path, optional
        Where to write; default :func:`ifc_path_for`. An existing file is not replaced.
    preset, overrides, progress, detect, facade_fallback
        For :func:`~glasscore.cloudcompare.adapter.run_on_cloud`, when the cloud has no
        detection yet.
    pycc_module : module, optional
        The ``pycc`` module (tests pass a stand-in); imported when omitted.

    Returns
    -------
    ExportSummary
        Every outcome but ``"ok"`` has been logged with ``ccLog`` (an error, or a warning
        for ``"empty"`` and ``"cancelled"``).
    """
    pycc = _import_pycc(pycc_module)
    name = str(cloud.getName())
    tag = f"[glasscore] '{name}':"

    def fail(message: str, *, status: str = "error") -> ExportSummary:
        (pycc.ccLog.Error if status == "error" else pycc.ccLog.Warning)(f"{tag} {message}")
        return ExportSummary(name, status, message)

    source = loaded_file(cloud)
    target = Path(path) if path is not None else ifc_path_for(cloud)
    if target is None:
        return fail("CloudCompare does not tell which file this cloud was opened from (it "
                    "was made in CloudCompare, or moved out of its file's group), so there "
                    "is no folder to write the IFC file into; save the cloud to a file, "
                    "open that file and export again")
    if target.exists():
        return fail(f"{target} already exists and was not replaced; move or rename it and "
                    "export again")
    if not check_ifcopenshell(pycc):
        return ExportSummary(name, "error", "IfcOpenShell is not installed")

    windows = last_windows(cloud)
    if windows is None:
        summary = run_on_cloud(cloud, preset=preset, overrides=overrides, progress=progress,
                               pycc_module=pycc, detect=detect,
                               facade_fallback=facade_fallback)
        if summary.status != "ok":  # (logged by run_on_cloud)
            return ExportSummary(name, summary.status, summary.message)
        windows = last_windows(cloud) or []
    if not windows:
        return fail(f"the detection found no windows, so no IFC file was written ({target})",
                    status="empty")

    from glasscore.io.ifc import crs_for, write_ifc

    try:
        crs = None if source is None else crs_for(source)
        if target.exists():  # (made while the detection ran)
            return fail(f"{target} already exists and was not replaced; move or rename it "
                        "and export again")
        with atomic_path(target) as tmp:
            write_ifc(tmp, windows, crs=crs, name=source.name if source is not None else name)
    except (GlassError, OSError) as exc:
        return fail(f"cannot write {target}: {exc}")
    georef = f"georeferenced in {crs}" if crs else "no coordinate system known"
    pycc.ccLog.Print(f"{tag} wrote {len(windows)} window(s) to {target} (IFC4, {georef})")
    return ExportSummary(name, "ok", path=target, n_windows=len(windows))


def export_selection(*, preset: str, overrides: Mapping[str, Any] | None = None,
                     pycc_module: ModuleType | None = None, detect: DetectFn | None = None,
                     facade_fallback: bool = True) -> list[ExportSummary]:
    """The GUI action: :func:`export_ifc` for every selected point cloud (a progress
    dialog for those that are detected first). Without IfcOpenShell, one Console error
    and nothing else."""
    pycc = _import_pycc(pycc_module)
    clouds = point_clouds(pycc.GetInstance().getSelectedEntities(), pycc_module=pycc)
    if not clouds:
        pycc.ccLog.Error("[glasscore] select one or more point clouds in the DB tree first")
        return []
    if not check_ifcopenshell(pycc):
        return []
    summaries = []
    for cloud in clouds:
        if last_windows(cloud) is None:
            with DialogProgress(pycc, title=f"Glass windows: {cloud.getName()}") as progress:
                summary = export_ifc(cloud, preset=preset, overrides=overrides,
                                     progress=progress, pycc_module=pycc, detect=detect,
                                     facade_fallback=facade_fallback)
        else:
            summary = export_ifc(cloud, preset=preset, overrides=overrides, pycc_module=pycc,
                                 detect=detect, facade_fallback=facade_fallback)
        summaries.append(summary)
        if summary.status == "cancelled":
            break
    return summaries
