"""The CloudCompare-PythonRuntime plugin class (entry point group ``cloudcompare.plugins``).

CloudCompare imports this module when its main window starts and instantiates
:class:`GlassCorePlugin` off the GUI thread, so ``__init__`` builds no widgets and does
no work; the actions call :func:`glasscore.cloudcompare.adapter.run_on_selection` and
:func:`glasscore.cloudcompare.ifc_export.export_selection`.
"""

from __future__ import annotations

from typing import Any

import pycc

from glasscore.cloudcompare import ICON_PATH
from glasscore.cloudcompare.adapter import CloudSummary, run_on_selection
from glasscore.cloudcompare.ifc_export import ACTION_NAME as ACTION_IFC
from glasscore.cloudcompare.ifc_export import ExportSummary, export_selection
from glasscore.params import DEFAULT_PRESET

ACTION_DEFAULT = "Detect glass windows"
ACTION_THESIS = "Detect glass windows (thesis preset)"
THESIS_PRESET = "thesis"


class GlassCorePlugin(pycc.PythonPluginInterface):
    """Marks the glass windows of the selected scans (scalar fields, quads, a log line)
    and exports them as IFC4."""

    def __init__(self) -> None:
        pycc.PythonPluginInterface.__init__(self)

    def getIcon(self) -> str:
        """Path of the plugin icon (a 64 x 64 PNG)."""
        return str(ICON_PATH)

    def getActions(self) -> list[Any]:
        """The plugin's menu/toolbar actions."""
        icon = self.getIcon()
        return [
            pycc.Action(name=ACTION_DEFAULT, target=self.detect_default, icon=icon),
            pycc.Action(name=ACTION_THESIS, target=self.detect_thesis, icon=icon),
            pycc.Action(name=ACTION_IFC, target=self.export_ifc, icon=icon),
        ]

    def detect_default(self) -> list[CloudSummary]:
        """Run the default preset on every selected point cloud; on a cloud with no
        scanner position to be found, the scanner-free preset ``facade``."""
        return run_on_selection(preset=DEFAULT_PRESET, pycc_module=pycc, facade_fallback=True)

    def detect_thesis(self) -> list[CloudSummary]:
        """Run the ``thesis`` preset (§5.3 values) on every selected point cloud."""
        return run_on_selection(preset=THESIS_PRESET, pycc_module=pycc)

    def export_ifc(self) -> list[ExportSummary]:
        """Write the windows of each selected cloud's last detection (run with the default
        preset first where there is none) to ``<stem>_windows.ifc`` beside its file."""
        return export_selection(preset=DEFAULT_PRESET, pycc_module=pycc, facade_fallback=True)
