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
        pts, intensity = _read_points(e57, header, p, scan_index)
        scanner = _e57_pose_translation(header)
    except InputFileError:
        raise
    except Exception as exc:  # libE57 errors are not a stable Python type
        raise InputFileError(
            f"cannot read scan {scan_index} of {p.name!r}: {first_line(exc)}") from exc
    return Scan(points=pts, intensity=intensity, scanner=scanner, source=p,
                scan_index=scan_index, scan_count=count)


#: Points per block when reading a scan: its buffers take about 40 bytes a point.
E57_CHUNK = 1 << 20


def _read_points(e57: Any, header: Any, p: Path, scan_index: int,
                 ) -> tuple[NDArray[np.float64], NDArray[np.float32] | None]:
    """A scan's points in the file's frame and its intensities, block by block.

    What pye57's ``read_scan(transform=True)`` gives (points flagged in the
    cartesian or spherical invalid state dropped, spherical coordinates converted, the
    pose applied with the same formulas), but written block by block into one (N, 3)
    array: pye57 holds every field of the whole scan, then a transposed copy, then the
    transformed one (about 80 bytes a point: 3.3 GB for a 41.6 M-point station).
    """
    from pye57.e57 import COORDINATE_SYSTEMS  # pye57 is importable: _open succeeded
    from pye57.utils import convert_spherical_to_cartesian

    fields_in = set(header.point_fields)
    spherical = (header.get_coordinate_system(COORDINATE_SYSTEMS)
                 is COORDINATE_SYSTEMS.SPHERICAL)
    coords = (["sphericalRange", "sphericalAzimuth", "sphericalElevation"] if spherical
              else ["cartesianX", "cartesianY", "cartesianZ"])
    if not set(coords) <= fields_in:
        raise InputFileError(f"E57 scan {scan_index} of {p.name!r} has no coordinates")
    state = "sphericalInvalidState" if spherical else "cartesianInvalidState"
    fields = coords + [f for f in ("intensity", state) if f in fields_in]
    n = int(header.point_count)
    pts = np.empty((n, 3), dtype=np.float64)
    inten = np.empty(n if "intensity" in fields else 0, dtype=np.float64)
    rotation = translation = None
    if header.has_pose():
        from pyquaternion import Quaternion  # pye57's own dependency, as its to_global

        rotation = Quaternion(header.rotation).rotation_matrix
        translation = np.asarray(header.translation, dtype=np.float64).reshape(3, 1)
    data, buffers = e57.make_buffers(fields, min(E57_CHUNK, max(n, 1)))
    reader = header.points.reader(buffers)
    m = 0
    try:
        while True:
            got = int(reader.read())
            if got == 0:
                break
            block = {f: v[:got] for f, v in data.items()}
            if state in block:
                valid = ~block[state].astype("?")
                block = {f: v[valid] for f, v in block.items()}
            k = len(block[coords[0]])
            xyz = np.array([block[c] for c in coords]).T
            if spherical:
                xyz = convert_spherical_to_cartesian(xyz)
            if rotation is not None and translation is not None:
                xyz = (np.dot(rotation, xyz.T) + translation).T
            if m + k > n:
                raise InputFileError(f"scan {scan_index} of {p.name!r} holds more points "
                                     f"than the {n} its header declares")
            pts[m:m + k] = xyz
            if inten.size:
                inten[m:m + k] = block["intensity"]
            m += k
    finally:
        reader.close()
    pts = pts[:m] if m < n else pts
    intensity = None
    if inten.size:
        raw = inten[:m]
        lim = _e57_intensity_limits(header)
        if lim is not None and lim[1] > lim[0]:
            raw = (raw - lim[0]) / (lim[1] - lim[0])
        elif raw.size and raw.max() > 1:
            raw = raw / raw.max()
        intensity = raw.astype(np.float32)
    return pts, intensity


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
