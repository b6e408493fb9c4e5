"""The loaded scan (:class:`Scan`) and :func:`read_scan`, which reads any registered format.

:func:`read_scan` takes a path and returns a :class:`Scan`: ``points`` of shape (N, 3),
float64, in the file's own coordinates; ``intensity`` of shape (N,), float32 in 0..1, or
None. It checks the path, finds the reader for the file's suffix in
:mod:`glasscore.io.registry`, and turns every failure into one
:class:`~glasscore.errors.InputFileError` with a one-line message.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import InputFileError
from glasscore.io import registry


@dataclass
class Scan:
    """A loaded scan.

    Attributes
    ----------
    points : ndarray of shape (N, 3), float64, metres, in the file's coordinates
    intensity : ndarray of shape (N,), float32, or None
    scanner : ndarray of shape (3,) or None
        The scanner position the file itself records (an E57 scan's pose, a PCD's
        ``VIEWPOINT``); None otherwise.
    scanner_source : str
        Where ``scanner`` comes from: ``"e57_pose"`` or ``"viewpoint"`` (the sensor
        origin the file records: a PCD's ``VIEWPOINT``, an Ouster recording's lidar
        origin); the ``scanner_info.source`` of ``windows.json``.
    scanner_is_default : bool
        ``scanner`` is the value a writer puts there unasked (PCL writes the identity
        ``VIEWPOINT 0 0 0 1 0 0 0`` into every PCD): a sidecar beside the file wins.
    source : Path
    scan_count : int
        Number of scans in the file (E57 may hold several; other formats 1).
    return_number : ndarray of shape (N,), uint8, or None
        Which echo of its pulse each point is (1 = first), where the file records more
        than one echo per pulse (LAS ``return_number``); None otherwise.
    number_of_returns : ndarray of shape (N,), uint8, or None
        How many echoes the point's pulse gave (LAS ``number_of_returns``), where the
        reader knows it (an Ouster recording of both returns); None otherwise.
    stations : LasStations or None
        Which station each point came from, for a registered LAS/LAZ of several
        stations (by ``point_source_id`` or gaps in GPS time); None for one station.
    """

    points: NDArray[np.float64]
    intensity: NDArray[np.float32] | None
    scanner: NDArray[np.float64] | None
    source: Path
    scan_index: int = 0
    scan_count: int = 1
    las_source: LasSource | None = None
    return_number: NDArray[np.uint8] | None = None
    number_of_returns: NDArray[np.uint8] | None = None
    #: The stations of a registered LAS/LAZ of several (None: one station).
    stations: LasStations | None = None
    scanner_source: str = "e57_pose"
    scanner_is_default: bool = False


@dataclass(frozen=True)
class LasStations:
    """The stations of a registered LAS/LAZ file (:func:`stations_of`).

    ``by`` is ``"point_source_id"``, ``"gps_time"`` or ``"none"`` (one station);
    ``ids`` holds the station of every point (None with one station), ``stations`` the
    ids in ascending order: the point_source_id values, or 0.. in the order of time.
    """

    by: str
    stations: tuple[int, ...]
    ids: NDArray[np.int64] | None


@dataclass(frozen=True)
class LasSource:
    """The LAS/LAZ file a scan was read from, as it was then: :func:`write_labelled_las`
    copies its point records (every field, the raw integer coordinates, the VLRs) while
    the file is unchanged."""

    path: Path
    point_count: int
    size: int
    mtime_ns: int

    @classmethod
    def of(cls, path: Path, point_count: int) -> LasSource:
        st = path.stat()
        return cls(path=path, point_count=point_count, size=st.st_size, mtime_ns=st.st_mtime_ns)

    def unchanged(self) -> bool:
        """Whether the file still is what was read (same size and modification time)."""
        try:
            st = self.path.stat()
        except OSError:
            return False
        return st.st_size == self.size and st.st_mtime_ns == self.mtime_ns


def read_scan(path: str | os.PathLike[str], /, *, scan_index: int = 0) -> Scan:
    """Read a point cloud file.

    Parameters
    ----------
    path : path-like
        A ``.las``, ``.laz``, ``.e57``, ``.ply``, ``.pcd``, ``.xyz``, ``.asc``, ``.txt``
        or ``.pts`` file.
    scan_index : int
        Which scan of a multi-scan E57 to read (0-based). Other formats hold one scan.

    Raises
    ------
    InputFileError
        Missing file, unknown extension, corrupt content, or ``scan_index`` out of range.
    """
    p = Path(path)
    if not p.exists():
        raise InputFileError(f"scan file {str(p)!r} does not exist; check the path")
    if not p.is_file():
        raise InputFileError(f"scan path {str(p)!r} is not a file")
    suffix = p.suffix.lower()
    reader = registry.reader_for(suffix)
    if reader is None:
        raise InputFileError(
            f"unknown scan format {suffix or '(no extension)'!r} for {p.name!r}; "
            f"expected one of {', '.join(registry.scan_suffixes())}"
        )
    if not reader.multi_scan and scan_index != 0:
        raise InputFileError(
            f"--scan-index {scan_index} given, but {p.name!r} holds one scan (index 0); "
            "only E57 files can hold several"
        )
    try:
        return reader.read(p, scan_index) if reader.multi_scan else reader.read(p)
    except InputFileError:
        raise
    except (OSError, ValueError, KeyError, IndexError, struct.error, EOFError) as exc:
        raise InputFileError(
            f"cannot read {p.name!r}: the file is corrupt or truncated ({first_line(exc)})"
        ) from exc


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type name if it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def unit_intensity(v: NDArray[np.float64], /) -> NDArray[np.float32] | None:
    """Intensity scaled to 0..1: kept if already there, else min-max scaled; None if no
    value is finite."""
    finite = v[np.isfinite(v)]
    if finite.size == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    if lo >= 0 and hi <= 1:
        return v.astype(np.float32)
    if hi > lo:
        return ((v - lo) / (hi - lo)).astype(np.float32)
    return np.zeros_like(v, dtype=np.float32)
