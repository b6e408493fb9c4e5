"""Synthetic laser scans with exact ground truth.

Build a scene (:func:`build_scene` for the seeded ``office``, ``hall``, ``corridor``,
``mirror_room`` and ``glass_corridor`` layouts, or :meth:`Scene.from_json` for your own),
then simulate it (:func:`simulate_scan` in memory, :func:`stream_scan_to_las` for large
scans) or write a complete scene folder with hand-cut-like truth
(:func:`write_scene_folder`, with the scene as an IFC4 model where IfcOpenShell is
installed: :mod:`.ifc_scene`), or a survey of several stations
(:func:`write_building_folder`: an E57 of posed scans and the registered LAS). A scan
has a pattern (a TLS :class:`RayGrid` or a spinning-lidar :class:`RingGrid`,
``pattern="ring64"``) and a physics model
(:class:`PhysicsParams`: ``"legacy"``, the default of the library and of the committed
suite, or the optical model ``"real-glass-64"`` calibrated to a measured glass wall,
the default of ``glasscore-eval simulate``)::

    scene = build_scene("glass_corridor")
    scan = simulate_scan(scene, pattern="ring64", physics="real-glass-64")
    write_scene_folder(scene, "out/gc", pattern="ring64", physics="real-glass-64")

The physics models and their constants are documented in :mod:`.physics`, the measured
table and its simulated counterpart in :mod:`.calibration`, the scene JSON schema in
:mod:`.model`, the ray casting and scan patterns in :mod:`.raycast`.
"""

from .building import write_building_folder, write_mobile_folder
from .folder import SceneFolder, load_point_truth, simulate_scene, write_scene_folder
from .model import Box, Opening, Pane, Rect, Scene, load_scene_json, save_scene_json
from .physics import DEFAULT_REFLECTIVITY, PHYSICS_PRESETS, PhysicsParams, physics_preset
from .raycast import SCAN_PATTERNS, RayGrid, RingGrid, compile_scene, intersect, scan_pattern
from .scan import ReturnKind, ScanChunk, iter_scan_chunks, simulate_scan, stream_scan_to_las
from .scenes import LAYOUTS, build_scene
from .truth import RegionRect, opening_regions, pane_regions

__all__ = [
    "DEFAULT_REFLECTIVITY",
    "LAYOUTS",
    "PHYSICS_PRESETS",
    "SCAN_PATTERNS",
    "Box",
    "Opening",
    "Pane",
    "PhysicsParams",
    "RayGrid",
    "Rect",
    "RegionRect",
    "ReturnKind",
    "RingGrid",
    "ScanChunk",
    "Scene",
    "SceneFolder",
    "build_scene",
    "compile_scene",
    "intersect",
    "iter_scan_chunks",
    "load_point_truth",
    "load_scene_json",
    "opening_regions",
    "pane_regions",
    "physics_preset",
    "save_scene_json",
    "scan_pattern",
    "simulate_scan",
    "simulate_scene",
    "stream_scan_to_las",
    "write_building_folder",
    "write_mobile_folder",
    "write_scene_folder",
]
