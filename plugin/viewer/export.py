"""Key ``I`` (shift+i) of the viewer: write ``windows.ifc`` into the folder being viewed.

The file is the one ``glasscore detect --ifc`` writes (:func:`glasscore.io.ifc.write_ifc`)
from the folder's ``windows.json``: the same windows, the scans they were seen from, and
the coordinate system a LAS/LAZ ``source`` names in its header. An existing
``windows.ifc`` is never replaced. This is the one thing the viewer ever writes into the
folder, and only on that key. IfcOpenShell is imported only when the file is written.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

from glasscore.errors import GlassError

log = logging.getLogger(__name__)

#: The key, and what the on-screen keys line says of it.
IFC_KEY = "I"  # ("b" is PyVista's own; "i" toggles the labels)
IFC_KEY_TEXT = "write windows.ifc"


@dataclass(frozen=True)
class IfcOutcome:
    """What the key did: ``written`` (``path`` is new), ``exists`` (``path`` was already
    there, untouched) or ``error`` (nothing written); ``message`` is shown on screen."""

    status: str
    message: str
    path: Path


def write_windows_ifc(out_dir: str | Path, /) -> IfcOutcome:
    """Write ``out_dir/windows.ifc`` from ``out_dir/windows.json`` unless it exists.

    Never raises for what a user can cause (no IfcOpenShell, an unreadable
    ``windows.json``, a folder that cannot be written): the outcome says so.
    """
    from glasscore.io import atomic_path
    from glasscore.io.ifc import IFC_NAME, crs_for, require_ifcopenshell, write_ifc
    from glasscore.io.ifc_add import read_windows

    out = Path(out_dir)
    target = out / IFC_NAME
    if target.exists():
        return IfcOutcome("exists", f"{target} already exists: not written again", target)
    try:
        require_ifcopenshell(needed_by=f"key {IFC_KEY} ({IFC_KEY_TEXT})")
        windows = read_windows(out)
        doc = json.loads((out / "windows.json").read_text(encoding="utf-8"))
        seen_from = {int(w["id"]): [int(i) for i in w["seen_from"]]
                     for w in doc.get("windows", []) if w.get("seen_from")}
        source = Path(str(doc.get("source", "")))
        crs = crs_for(source) if source.name else None
        with atomic_path(target) as tmp:
            write_ifc(tmp, windows, seen_from=seen_from, crs=crs,
                      name=source.name or out.name)
    except (GlassError, OSError, ValueError, KeyError, TypeError) as exc:
        return IfcOutcome("error", f"windows.ifc not written: {exc}", target)
    georef = f"georeferenced in {crs}" if crs else "no coordinate system known"
    return IfcOutcome("written", f"wrote {target} ({len(windows)} window(s), {georef})",
                      target)
