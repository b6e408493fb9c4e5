"""glasscore: find glass windows in terrestrial laser scans.

The public API is small: read a scan, resolve its scanner position, detect, write.

Examples
--------
>>> import glasscore
>>> glasscore.get_preset("thesis").dbscan.eps_m
0.5
"""

from glasscore.errors import Cancelled, GlassError
from glasscore.fusion import FusedWindow, fuse_windows
from glasscore.io import Scan, read_scan
from glasscore.outputs import resolve_scanner, write_outputs
from glasscore.params import Params, get_preset, preset_names, with_overrides
from glasscore.pipeline import detect
from glasscore.result import Candidate, DetectionResult, Window

__all__ = [
    "Cancelled",
    "Candidate",
    "DetectionResult",
    "FusedWindow",
    "GlassError",
    "Params",
    "Scan",
    "Window",
    "detect",
    "fuse_windows",
    "get_preset",
    "preset_names",
    "read_scan",
    "resolve_scanner",
    "with_overrides",
    "write_outputs",
]
__version__ = "0.1.0"
