"""Simulated scene folders read back for the detector tests: the scan's points, its
sidecar position, its intensity (0-1) and return numbers, and the folder's truth."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import laspy
import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class SceneScan:
    points: NDArray[np.float64]
    scanner: NDArray[np.float64]
    intensity: NDArray[np.float64]  # 0-1
    return_number: NDArray[np.integer]
    truth: Any  # glasscore.evaluation.truth.SceneTruth


def read_scene(d: Path, scene: str) -> SceneScan:
    """The scene folder ``d`` (as ``write_scene_folder`` writes it) and its truth."""
    from glasscore.evaluation.truth import load_truth, scene_tree
    from glasscore.io import read_sidecar_scanner

    scan = next(d.glob("*.la[sz]"))
    scanner = read_sidecar_scanner(scan)
    las = laspy.read(scan)
    pts = np.column_stack([las.x, las.y, las.z]).astype(np.float64)
    truth = load_truth(d / "truth", pts, scanner=scanner, scene=scene, tree=scene_tree(pts))
    return SceneScan(pts, scanner, np.asarray(las.intensity, dtype=np.float64) / 65535.0,
                     np.asarray(las.return_number), truth)
