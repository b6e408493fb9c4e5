"""glasscore: find glass windows in terrestrial laser scans.

Read a scan, find where it was seen from, detect, write::

    scan = glasscore.read_scan(glasscore.sample_path("office"))  # or any LAS/E57/PLY/...
    scanner = glasscore.resolve_scanner(scan)                    # E57 pose or sidecar
    params = glasscore.get_preset("physics")
    result = glasscore.detect(scan.points, scanner=scanner, params=params,
                              intensity=scan.intensity)
    glasscore.write_outputs(result, scan, "out", preset="physics", params=params)

Functions
    read_scan, resolve_scanner, detect, write_outputs, fuse_windows (several scans),
    get_preset, preset_names, with_overrides (settings), sample_path (bundled scans).
Data
    Scan (points, intensity, pose), DetectionResult (windows, per-point labels,
    images), Window (rectangle, kind, evidence), Candidate, FusedWindow, Params.
Errors (all derive from GlassError; the command line turns each into one line)
    GlassError, InputFileError (unreadable or corrupt file), EmptyCloudError (no usable
    points), ScannerPositionError (no or implausible position), ParameterError (bad
    setting), OutputError (output folder), Cancelled (a progress callback stopped the
    run). InternalError, outside that tree, is a bug in glasscore found on a Dask
    worker. They are documented in :mod:`glasscore.errors`.

Examples
--------
>>> import glasscore
>>> glasscore.get_preset("thesis").dbscan.eps_m
0.5
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# explicit re-exports ("X as X"): importable from here, documented in glasscore.errors
from glasscore.errors import Cancelled as Cancelled
from glasscore.errors import EmptyCloudError as EmptyCloudError
from glasscore.errors import GlassError as GlassError
from glasscore.errors import InputFileError as InputFileError
from glasscore.errors import InternalError as InternalError
from glasscore.errors import OutputError as OutputError
from glasscore.errors import ParameterError as ParameterError
from glasscore.errors import ScannerPositionError as ScannerPositionError

if TYPE_CHECKING:
    from glasscore.fusion import FusedWindow, fuse_windows
    from glasscore.io import Scan, read_scan
    from glasscore.outputs import resolve_scanner, write_outputs
    from glasscore.params import Params, get_preset, preset_names, with_overrides
    from glasscore.pipeline import detect
    from glasscore.result import Candidate, DetectionResult, Window
    from glasscore.samples import sample_path

#: Where each name of the API lives. They are imported on first use, so that
#: ``import glasscore`` (and the command line's start, which Ctrl-C may interrupt) does
#: not wait for numpy, OpenCV and SciPy.
_LAZY = {
    "FusedWindow": "glasscore.fusion", "fuse_windows": "glasscore.fusion",
    "Scan": "glasscore.io", "read_scan": "glasscore.io",
    "resolve_scanner": "glasscore.outputs", "write_outputs": "glasscore.outputs",
    "Params": "glasscore.params", "get_preset": "glasscore.params",
    "preset_names": "glasscore.params", "with_overrides": "glasscore.params",
    "detect": "glasscore.pipeline",
    "Candidate": "glasscore.result", "DetectionResult": "glasscore.result",
    "Window": "glasscore.result",
    "sample_path": "glasscore.samples",
}

# The error classes are importable from here but left out of __all__: help(glasscore)
# would print each with every method it inherits from Exception (75 lines apiece).
__all__ = [
    "Candidate",
    "DetectionResult",
    "FusedWindow",
    "Params",
    "Scan",
    "Window",
    "detect",
    "fuse_windows",
    "get_preset",
    "preset_names",
    "read_scan",
    "resolve_scanner",
    "sample_path",
    "with_overrides",
    "write_outputs",
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'glasscore' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
