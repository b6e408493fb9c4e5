"""E57: :func:`read_e57` reads one scan of an E57 file (pye57, imported only here, when an
E57 is read).

Gives ``points`` of shape (N, 3), float64, in the file's frame (the scan's pose applied;
points flagged invalid dropped), ``intensity`` of shape (N,), float32 scaled to 0..1 by
the file's intensity limits (else by its maximum), or None, and ``scanner`` of shape (3,),
the pose's translation, or None. :func:`e57_scans` lists the scans of a file (index,
name, pose, point count) without reading their points.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import InputFileError
from glasscore.io.scan import Scan, first_line


@dataclass(frozen=True)
class E57ScanInfo:
    """One scan of an E57 file, from its header: ``rotation`` is the pose's unit
    quaternion ``(w, x, y, z)`` (identity without a pose), ``translation`` its
    translation (None without a pose)."""

    index: int
    name: str
    n_points: int
    translation: tuple[float, float, float] | None
    rotation: tuple[float, float, float, float]


def _open(p: Path) -> Any:
    try:
        import pye57
    except ImportError as exc:
        raise InputFileError(
            f"reading {p.name!r} needs pye57: install it with pip install 'glasscore[e57]'"
        ) from exc
    try:
        return pye57.E57(str(p))
    except Exception as exc:  # pye57 raises its own libE57 exception types
        raise InputFileError(f"cannot read {p.name!r} as E57: {first_line(exc)}") from exc


def e57_scans(p: Path) -> list[E57ScanInfo]:
    """The scans of an E57 file, in file order, from their headers only.

    Raises
    ------
    InputFileError
        If the file cannot be read as E57 or holds no scans.
    """
    e57 = _open(p)
    try:
        count = int(e57.scan_count)
        out = []
        for i in range(count):
            header = e57.get_header(i)
            try:
                name = str(header.node["name"].value())
            except Exception:  # optional element
                name = f"scan {i}"
            t = _e57_pose_translation(header)
            q = tuple(float(v) for v in np.asarray(header.rotation, dtype=np.float64))
            out.append(E57ScanInfo(index=i, name=name or f"scan {i}",
                                   n_points=int(header.point_count),
                                   translation=None if t is None else
                                   (float(t[0]), float(t[1]), float(t[2])),
                                   rotation=(q[0], q[1], q[2], q[3])))
    except Exception as exc:  # libE57 errors are not a stable Python type
        raise InputFileError(f"cannot read the scan headers of {p.name!r}: "
                             f"{first_line(exc)}") from exc
    if not out:
        raise InputFileError(f"E57 file {p.name!r} holds no scans")
    return out


def read_e57(p: Path, scan_index: int) -> Scan:
    e57 = _open(p)
    try:
        count = int(e57.scan_count)
        if count == 0:
            raise InputFileError(f"E57 file {p.name!r} holds no scans")
        if not 0 <= scan_index < count:
            raise InputFileError(
                f"--scan-index {scan_index} is out of range: {p.name!r} holds {count} "
                f"scan(s), valid indices 0..{count - 1}"
            )
        header = e57.get_header(scan_index)
        fields = set(header.point_fields)
        # pye57 drops points flagged in cartesian/sphericalInvalidState itself.
        # transform=True: points in the file's frame (the scan's pose applied).
        data = e57.read_scan(scan_index, intensity="intensity" in fields, colors=False,
                             ignore_missing_fields=True, transform=True)
        if "cartesianX" in data:
            pts = np.column_stack([np.asarray(data["cartesianX"], dtype=np.float64),
                                   np.asarray(data["cartesianY"], dtype=np.float64),
                                   np.asarray(data["cartesianZ"], dtype=np.float64)])
        else:
            raise InputFileError(f"E57 scan {scan_index} of {p.name!r} has no coordinates")
        intensity = None
        if "intensity" in data:
            raw = np.asarray(data["intensity"], dtype=np.float64)
            lim = _e57_intensity_limits(header)
            if lim is not None and lim[1] > lim[0]:
                raw = (raw - lim[0]) / (lim[1] - lim[0])
            elif raw.size and raw.max() > 1:
                raw = raw / raw.max()
            intensity = raw.astype(np.float32)
        scanner = _e57_pose_translation(header)
    except InputFileError:
        raise
    except Exception as exc:  # libE57 errors are not a stable Python type
        raise InputFileError(
            f"cannot read scan {scan_index} of {p.name!r}: {first_line(exc)}") from exc
    return Scan(points=pts, intensity=intensity, scanner=scanner, source=p,
                scan_index=scan_index, scan_count=count)


def _e57_intensity_limits(header: Any) -> tuple[float, float] | None:
    try:
        node = header.node["intensityLimits"]
        return float(node["intensityMinimum"].value()), float(node["intensityMaximum"].value())
    except Exception:  # optional element, absent in many files
        return None


def _e57_pose_translation(header: Any) -> NDArray[np.float64] | None:
    """The scan pose's translation, or None when the scan has no pose element."""
    if not header.has_pose():
        return None
    try:
        t = np.asarray(header.translation, dtype=np.float64).reshape(3)
    except Exception:  # pose without translation
        return None
    return t if np.all(np.isfinite(t)) else None
