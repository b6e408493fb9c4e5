"""Reading and writing point clouds: LAS/LAZ, E57, PLY, PCD and ASC/XYZ text.

Coordinates are returned as float64 in the file's own frame, so national-grid values
(1e5..1e6 m) lose nothing; the pipeline subtracts the scanner position itself.
Intensity is kept where the file has one. pye57 is imported only when an E57 is read.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> write_ply(d / "a.ply", np.zeros((2, 3)), scalars={"glass_window_id": np.array([0, 1])})
>>> read_scan(d / "a.ply").points.shape
(2, 3)
"""

from __future__ import annotations

import logging
import os
import re
import struct
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.checks import finite_bounds
from glasscore.errors import InputFileError

log = logging.getLogger(__name__)

SCAN_SUFFIXES = (".las", ".laz", ".e57", ".ply", ".pcd", ".xyz", ".asc", ".txt", ".pts")


@dataclass
class Scan:
    """A loaded scan.

    Attributes
    ----------
    points : ndarray of shape (N, 3), float64, metres, in the file's coordinates
    intensity : ndarray of shape (N,), float32, or None
    scanner : ndarray of shape (3,) or None
        The scanner position the file itself records (E57 pose); None otherwise.
    source : Path
    scan_count : int
        Number of scans in the file (E57 may hold several; other formats 1).
    """

    points: NDArray[np.float64]
    intensity: NDArray[np.float32] | None
    scanner: NDArray[np.float64] | None
    source: Path
    scan_index: int = 0
    scan_count: int = 1
    las_source: LasSource | None = None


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
    if suffix not in SCAN_SUFFIXES:
        raise InputFileError(
            f"unknown scan format {suffix or '(no extension)'!r} for {p.name!r}; "
            f"expected one of {', '.join(SCAN_SUFFIXES)}"
        )
    if suffix != ".e57" and scan_index != 0:
        raise InputFileError(
            f"--scan-index {scan_index} given, but {p.name!r} holds one scan (index 0); "
            "only E57 files can hold several"
        )
    try:
        if suffix in (".las", ".laz"):
            return _read_las(p)
        if suffix == ".e57":
            return _read_e57(p, scan_index)
        if suffix == ".ply":
            return _read_ply(p)
        if suffix == ".pcd":
            return _read_pcd(p)
        return _read_text(p)
    except InputFileError:
        raise
    except (OSError, ValueError, KeyError, IndexError, struct.error, EOFError) as exc:
        raise InputFileError(
            f"cannot read {p.name!r}: the file is corrupt or truncated ({_first_line(exc)})"
        ) from exc


def read_sidecar_scanner(path: str | os.PathLike[str], /) -> NDArray[np.float64] | None:
    """The position in ``<stem>.scanner.txt`` beside ``path`` (three numbers), or None.

    Raises
    ------
    InputFileError
        If the sidecar exists but does not hold three finite numbers.
    """
    p = Path(path)
    side = p.with_name(p.stem + ".scanner.txt")
    if not side.is_file():
        return None
    text = side.read_text(encoding="utf-8", errors="replace")
    nums = re.findall(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", text)
    try:
        xyz = np.array([float(v) for v in nums[:3]], dtype=np.float64)
    except ValueError:
        xyz = np.zeros(0)
    if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
        raise InputFileError(
            f"scanner sidecar {side.name!r} must hold three numbers 'x y z', got {text[:80]!r}"
        )
    return xyz


# --------------------------------------------------------------------------- LAS / LAZ

#: Points per chunk when reading or writing LAS/LAZ: bounds the temporary record memory.
LAS_CHUNK = 2_000_000


def _read_las(p: Path) -> Scan:
    """Read LAS/LAZ in chunks into preallocated arrays (no full-file point record)."""
    import laspy

    try:
        with laspy.open(p) as reader:
            n = int(reader.header.point_count)
            has_intensity = "intensity" in reader.header.point_format.dimension_names
            pts = np.empty((n, 3), dtype=np.float64)
            raw = np.empty(n if has_intensity else 0, dtype=np.uint16)
            start = 0
            for chunk in reader.chunk_iterator(LAS_CHUNK):
                stop = start + len(chunk)
                if stop > n:
                    raise InputFileError(
                        f"cannot read {p.name!r} as LAS/LAZ: more points than the "
                        f"{n} its header declares")
                pts[start:stop, 0] = chunk.x
                pts[start:stop, 1] = chunk.y
                pts[start:stop, 2] = chunk.z
                if has_intensity:
                    raw[start:stop] = chunk.intensity
                start = stop
    except laspy.errors.LaspyException as exc:
        raise InputFileError(f"cannot read {p.name!r} as LAS/LAZ: {exc}") from exc
    if start != n:
        raise InputFileError(f"cannot read {p.name!r} as LAS/LAZ: the file is truncated "
                             f"({start} of the {n} points its header declares)")
    intensity = None
    if raw.size and raw.max() > 0:
        intensity = raw.astype(np.float32)
        intensity /= np.float32(65535.0)  # in place: no second 4-byte-per-point array
    return Scan(points=pts, intensity=intensity, scanner=None, source=p,
                las_source=LasSource.of(p, n))


def _las_header(points: NDArray[np.float64], extra: Mapping[str, NDArray[Any]]) -> Any:
    import laspy

    header = laspy.LasHeader(point_format=1, version="1.4")
    bounds = finite_bounds(points)
    lo = bounds[0] if bounds is not None else np.zeros(3)
    header.offsets = np.floor(lo)
    header.scales = np.array([1e-4, 1e-4, 1e-4])
    span = (bounds[1] - lo) if bounds is not None else np.zeros(3)
    if np.any(span / 1e-4 > 2**31 - 2):
        header.scales = np.array([1e-3, 1e-3, 1e-3])
    header.add_extra_dims([laspy.ExtraBytesParams(name=name, type=np.asarray(values).dtype)
                           for name, values in extra.items()])
    return header


def write_las(path: str | os.PathLike[str], points: NDArray[np.floating[Any]], /, *,
              intensity: NDArray[np.floating[Any]] | None = None,
              extra: Mapping[str, NDArray[Any]] | None = None,
              keep: NDArray[np.bool_] | None = None) -> None:
    """Write points (and extra dimensions) to LAS or LAZ (by suffix), atomically.

    The points are written in chunks, so no full-size point record is held in memory.

    Parameters
    ----------
    points : ndarray of shape (N, 3), metres; stored with 0.1 mm resolution
    intensity : ndarray of shape (N,), 0..1, stored as uint16, optional
    extra : mapping of name to ndarray of shape (N,), int32/float32 extra dimensions
    keep : ndarray of shape (N,), bool, optional
        Write only these points (selected chunk by chunk: the cloud is not copied).
    """
    import laspy

    pts = np.asarray(points, dtype=np.float64)
    extra = {name: np.asarray(values) for name, values in (extra or {}).items()}
    header = _las_header(pts, extra)
    with atomic_path(Path(path)) as tmp, laspy.open(
            tmp, mode="w", header=header,
            do_compress=Path(path).suffix.lower() == ".laz") as writer:
        for start in range(0, pts.shape[0], LAS_CHUNK):
            stop = min(start + LAS_CHUNK, pts.shape[0])
            sel = slice(None) if keep is None else keep[start:stop]
            block = pts[start:stop][sel]
            rec = laspy.ScaleAwarePointRecord.zeros(len(block), header=header)
            rec.x = block[:, 0]
            rec.y = block[:, 1]
            rec.z = block[:, 2]
            if intensity is not None:
                rec.intensity = np.clip(np.asarray(intensity[start:stop])[sel] * 65535.0,
                                        0, 65535).astype(np.uint16)
            for name, values in extra.items():
                rec[name] = values[start:stop][sel]
            if len(rec):
                writer.write_points(rec)


def write_labelled_las(path: str | os.PathLike[str], scan: Scan, /,
                       labels: Mapping[str, NDArray[Any]], *,
                       keep: NDArray[np.bool_] | None = None) -> None:
    """Write a scan's points with label dimensions (``glass_*``) to LAS/LAZ, atomically.

    A scan read from LAS/LAZ (``scan.las_source``) whose file is unchanged is copied
    record by record, in chunks: every field the file has (colour, classification,
    returns, GPS time, its own extra bytes), the raw integer coordinates with the file's
    scales and offsets, and its VLRs (the coordinate system) are kept, and the labels
    are added as extra dimensions, or replace dimensions of the same name (a file that
    glasscore labelled before). The output is LAS 1.4 (extra bytes are a 1.4 feature).
    Any other scan is written from its arrays by :func:`write_las`.

    Parameters
    ----------
    labels : mapping of name to ndarray of shape (N,)
    keep : ndarray of shape (N,), bool, optional
        Write only these points.
    """
    src = scan.las_source
    n = scan.points.shape[0]
    if src is None or src.point_count != n or not src.unchanged():
        if src is not None:
            log.warning("%s changed since it was read: writing the points from memory "
                        "(x, y, z, intensity and labels only)", src.path.name)
        write_las(path, scan.points, intensity=scan.intensity, extra=labels, keep=keep)
        return
    import laspy

    labels = {name: np.asarray(values) for name, values in labels.items()}
    with laspy.open(src.path) as reader:
        header = reader.header.copy()
        if (header.version.major, header.version.minor) < (1, 4):
            header.set_version_and_point_format(laspy.header.Version(1, 4),
                                                header.point_format)
        present = set(header.point_format.extra_dimension_names)
        new = [laspy.ExtraBytesParams(name=name, type=values.dtype)
               for name, values in labels.items() if name not in present]
        if new:
            header.add_extra_dims(new)
        header.generating_software = "glasscore"
        src_dtype = reader.header.point_format.dtype()
        dst_dtype = header.point_format.dtype()
        # The output's record is the input's with extra bytes appended: the input's bytes
        # go in as one block per point (as one void field), not field by field.
        base = np.dtype({"names": ["base"], "formats": [f"V{src_dtype.itemsize}"],
                         "offsets": [0], "itemsize": dst_dtype.itemsize})
        same_start = all(dst_dtype.fields[name][1] == src_dtype.fields[name][1]
                         for name in src_dtype.names)
        buf = np.zeros(min(LAS_CHUNK, n), dtype=dst_dtype)  # reused for every chunk
        with atomic_path(Path(path)) as tmp, laspy.open(
                tmp, mode="w", header=header,
                do_compress=Path(path).suffix.lower() == ".laz") as writer:
            start = 0
            for chunk in reader.chunk_iterator(LAS_CHUNK):
                stop = start + len(chunk)
                if stop > n:
                    raise InputFileError(f"{src.path.name!r} holds more points than were read")
                arr = buf[:len(chunk)]
                if same_start:
                    arr.view(base)["base"] = chunk.array.view(f"V{src_dtype.itemsize}")
                else:
                    for name in src_dtype.names:
                        arr[name] = chunk.array[name]
                rec = laspy.PackedPointRecord(arr, header.point_format)
                for name, values in labels.items():
                    rec[name] = values[start:stop]
                if keep is not None:
                    rec = rec[keep[start:stop]]
                if len(rec):
                    writer.write_points(rec)
                start = stop


@contextmanager
def atomic_path(final: Path) -> Iterator[Path]:
    """Yield a temporary name beside ``final``; rename it to ``final`` on success."""
    fd, tmp_name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=final.suffix,
                                    dir=final.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()


# --------------------------------------------------------------------------- E57

def _read_e57(p: Path, scan_index: int) -> Scan:
    try:
        import pye57
    except ImportError as exc:
        raise InputFileError(
            f"reading {p.name!r} needs pye57: install it with pip install 'glasscore[e57]'"
        ) from exc
    try:
        e57 = pye57.E57(str(p))
    except Exception as exc:  # pye57 raises its own libE57 exception types
        raise InputFileError(f"cannot read {p.name!r} as E57: {_first_line(exc)}") from exc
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
            f"cannot read scan {scan_index} of {p.name!r}: {_first_line(exc)}") from exc
    return Scan(points=pts, intensity=intensity, scanner=scanner, source=p,
                scan_index=scan_index, scan_count=count)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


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


# --------------------------------------------------------------------------- PLY

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_NP_TO_PLY = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
              "u4": "uint", "f4": "float", "f8": "double"}


def _read_ply(p: Path) -> Scan:
    with open(p, "rb") as fh:
        if fh.readline().strip() != b"ply":
            raise InputFileError(f"{p.name!r} is not a PLY file (no 'ply' magic line)")
        fmt = ""
        elements: list[tuple[str, int, list[tuple[str, str]]]] = []
        while True:
            line = fh.readline()
            if not line:
                raise InputFileError(f"{p.name!r}: PLY header has no end_header")
            words = line.decode("ascii", errors="replace").split()
            if not words:
                continue
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                elements.append((words[1], int(words[2]), []))
            elif words[0] == "property":
                if not elements:
                    raise InputFileError(f"{p.name!r}: PLY property before any element")
                if words[1] == "list":
                    elements[-1][2].append((words[-1], "list"))
                else:
                    elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
            elif words[0] == "end_header":
                break
        if not elements or elements[0][0] != "vertex":
            raise InputFileError(f"{p.name!r}: PLY has no vertex element first")
        _, count, props = elements[0]
        if any(t == "list" for _, t in props):
            raise InputFileError(f"{p.name!r}: list properties on vertices are not supported")
        if fmt == "ascii":
            table = np.loadtxt(fh, max_rows=count, ndmin=2, dtype=np.float64)
            if table.shape[0] != count or table.shape[1] < len(props):
                raise InputFileError(f"{p.name!r}: PLY has fewer vertex values than declared")
            cols = {n: table[:, i] for i, (n, _) in enumerate(props)}
        elif fmt in ("binary_little_endian", "binary_big_endian"):
            order = "<" if fmt == "binary_little_endian" else ">"
            dt = np.dtype([(n, order + t) for n, t in props])
            buf = fh.read(dt.itemsize * count)
            if len(buf) < dt.itemsize * count:
                raise InputFileError(f"{p.name!r}: PLY vertex data is truncated")
            arr = np.frombuffer(buf, dtype=dt, count=count)
            cols = {n: arr[n] for n, _ in props}
        else:
            raise InputFileError(f"{p.name!r}: unknown PLY format {fmt!r}")
    if not {"x", "y", "z"} <= set(cols):
        raise InputFileError(f"{p.name!r}: PLY vertices have no x, y, z properties")
    pts = np.column_stack([np.asarray(cols[c], dtype=np.float64) for c in "xyz"])
    intensity = None
    for key in ("intensity", "scalar_intensity", "scalar_Intensity", "Intensity"):
        if key in cols:
            intensity = unit_intensity(np.asarray(cols[key], dtype=np.float64))
            break
    return Scan(points=pts, intensity=intensity, scanner=None, source=p)


def read_ply_properties(path: str | os.PathLike[str], /) -> dict[str, NDArray[Any]]:
    """All vertex properties of a binary or ascii PLY, by name (for round-trip checks)."""
    p = Path(path)
    with open(p, "rb") as fh:
        header: list[str] = []
        while True:
            line = fh.readline()
            if not line:
                raise InputFileError(f"{p.name!r}: PLY header has no end_header")
            header.append(line.decode("ascii").strip())
            if header[-1] == "end_header":
                break
        fmt = next(h.split()[1] for h in header if h.startswith("format"))
        props: list[tuple[str, str]] = []
        count = 0
        in_vertex = False
        for h in header:
            w = h.split()
            if w[0] == "element":
                in_vertex = w[1] == "vertex"
                if in_vertex:
                    count = int(w[2])
            elif w[0] == "property" and in_vertex:
                props.append((w[2], _PLY_TYPES[w[1]]))
        if fmt == "ascii":
            table = np.loadtxt(fh, max_rows=count, ndmin=2)
            return {n: table[:, i].astype(t) for i, (n, t) in enumerate(props)}
        order = "<" if fmt == "binary_little_endian" else ">"
        dt = np.dtype([(n, order + t) for n, t in props])
        arr = np.frombuffer(fh.read(dt.itemsize * count), dtype=dt, count=count)
        return {n: np.array(arr[n]) for n, _ in props}


def write_ply(path: str | os.PathLike[str], points: NDArray[np.floating[Any]], /, *,
              scalars: Mapping[str, NDArray[Any]] | None = None, binary: bool = True) -> None:
    """Write vertices with ``scalar_<name>`` properties, which CloudCompare loads as
    scalar fields. Coordinates are written as double; written atomically.

    Parameters
    ----------
    points : ndarray of shape (N, 3), metres
    scalars : mapping of name to ndarray of shape (N,); dtype kept (int32, float32, ...)
    binary : bool
        binary_little_endian (default) or ascii.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = pts.shape[0]
    fields: list[tuple[str, np.dtype[Any]]] = [("x", np.dtype("<f8")), ("y", np.dtype("<f8")),
                                               ("z", np.dtype("<f8"))]
    cols: list[NDArray[Any]] = [pts[:, 0], pts[:, 1], pts[:, 2]]
    for name, values in (scalars or {}).items():
        v = np.asarray(values)
        key = v.dtype.newbyteorder("<").str.lstrip("<|")
        if key not in _NP_TO_PLY:
            v = v.astype(np.float32)
            key = "f4"
        fields.append((f"scalar_{name}", np.dtype("<" + key)))
        cols.append(v)
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
              "comment written by glasscore", f"element vertex {n}"]
    header += [f"property {_NP_TO_PLY[dt.str.lstrip('<|')]} {name}" for name, dt in fields]
    header.append("end_header")
    arr = np.empty(n, dtype=np.dtype(fields))
    for (name, _), col in zip(fields, cols, strict=True):
        arr[name] = col
    with atomic_path(Path(path)) as tmp, open(tmp, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            fh.write(arr.tobytes())
        else:
            fmts = ["%.6f" if dt.kind == "f" else "%d" for _, dt in fields]
            np.savetxt(fh, arr, fmt=fmts)


# --------------------------------------------------------------------------- PCD

def _read_pcd(p: Path) -> Scan:
    with open(p, "rb") as fh:
        meta: dict[str, list[str]] = {}
        while True:
            line = fh.readline()
            if not line:
                raise InputFileError(f"{p.name!r}: PCD header has no DATA line")
            text = line.decode("ascii", errors="replace").strip()
            if not text or text.startswith("#"):
                continue
            key, *vals = text.split()
            meta[key.upper()] = vals
            if key.upper() == "DATA":
                break
        body = fh.read()
    try:
        names = meta["FIELDS"]
        sizes = [int(s) for s in meta["SIZE"]]
        types = meta["TYPE"]
        counts = [int(c) for c in meta.get("COUNT", ["1"] * len(names))]
        npts = int(meta["POINTS"][0])
        mode = meta["DATA"][0].lower()
    except (KeyError, IndexError, ValueError) as exc:
        raise InputFileError(f"{p.name!r}: PCD header is incomplete ({exc})") from exc
    dtypes = []
    for n, s, t, c in zip(names, sizes, types, counts, strict=True):
        base = {"F": "f", "I": "i", "U": "u"}[t.upper()] + str(s)
        dtypes.append((n, "<" + base, (c,)) if c > 1 else (n, "<" + base))
    dt = np.dtype(dtypes)
    if mode == "ascii":
        table = np.loadtxt(body.decode("ascii").splitlines(), ndmin=2, dtype=np.float64)
        if table.shape[0] < npts:
            raise InputFileError(f"{p.name!r}: PCD has {table.shape[0]} rows, header says {npts}")
        flat_names = [n for n, c in zip(names, counts, strict=True) for _ in range(c)]
        cols = {n: table[:, flat_names.index(n)] for n in names}
    elif mode == "binary":
        if len(body) < dt.itemsize * npts:
            raise InputFileError(f"{p.name!r}: PCD binary data is truncated")
        arr = np.frombuffer(body, dtype=dt, count=npts)
        cols = {n: arr[n] for n in names}
    elif mode == "binary_compressed":
        if len(body) < 8:
            raise InputFileError(f"{p.name!r}: PCD compressed data is truncated")
        csize, usize = struct.unpack("<II", body[:8])
        if csize > len(body) - 8 or usize != dt.itemsize * npts:
            raise InputFileError(f"{p.name!r}: PCD compressed block sizes do not match header")
        raw = lzf_decompress(body[8:8 + csize], usize)
        # binary_compressed stores fields one after another (structure of arrays).
        cols = {}
        off = 0
        for n, s, t, c in zip(names, sizes, types, counts, strict=True):
            col_dt = np.dtype("<" + {"F": "f", "I": "i", "U": "u"}[t.upper()] + str(s))
            nbytes = s * c * npts
            col = np.frombuffer(raw[off:off + nbytes], dtype=col_dt)
            cols[n] = col.reshape(npts, c)[:, 0] if c > 1 else col
            off += nbytes
    else:
        raise InputFileError(f"{p.name!r}: unknown PCD DATA mode {mode!r}")
    if not {"x", "y", "z"} <= set(cols):
        raise InputFileError(f"{p.name!r}: PCD has no x, y, z fields")
    pts = np.column_stack([np.asarray(cols[c], dtype=np.float64) for c in "xyz"])
    intensity = None
    if "intensity" in cols:
        intensity = unit_intensity(np.asarray(cols["intensity"], dtype=np.float64))
    scanner = None
    vp = meta.get("VIEWPOINT")
    if vp and len(vp) >= 3:
        # The PCD viewpoint is the acquisition origin; we report it only through the
        # sidecar/explicit rules, so it is logged, not used silently.
        log.debug("PCD viewpoint of %s: %s", p.name, vp[:3])
    return Scan(points=pts, intensity=intensity, scanner=scanner, source=p)


def lzf_decompress(data: bytes, out_size: int, /) -> bytes:
    """Decompress an LZF block (the codec of PCD ``binary_compressed``).

    Uses the ``lzf`` C extension when installed, else this pure-Python decoder.
    """
    try:
        import lzf

        out = lzf.decompress(data, out_size)
        if out is not None and len(out) == out_size:
            return bytes(out)
    except ImportError:
        pass
    src = memoryview(data)
    dst = bytearray(out_size)
    i = o = 0
    n = len(src)
    while i < n:
        ctrl = src[i]
        i += 1
        if ctrl < 32:  # literal run of ctrl + 1 bytes
            length = ctrl + 1
            if i + length > n or o + length > out_size:
                raise InputFileError("LZF data is corrupt (literal run past the end)")
            dst[o:o + length] = src[i:i + length]
            i += length
            o += length
        else:  # back reference
            length = ctrl >> 5
            ref = o - ((ctrl & 0x1F) << 8) - 1
            if length == 7:
                if i >= n:
                    raise InputFileError("LZF data is corrupt (truncated length)")
                length += src[i]
                i += 1
            if i >= n:
                raise InputFileError("LZF data is corrupt (truncated reference)")
            ref -= src[i]
            i += 1
            length += 2
            if ref < 0 or o + length > out_size:
                raise InputFileError("LZF data is corrupt (reference out of range)")
            if ref + length <= o:
                dst[o:o + length] = dst[ref:ref + length]
            else:  # overlapping copy: byte by byte
                for k in range(length):
                    dst[o + k] = dst[ref + k]
            o += length
    if o != out_size:
        raise InputFileError(f"LZF data is corrupt: {o} bytes decoded, {out_size} expected")
    return bytes(dst)


# --------------------------------------------------------------------------- text

def _read_text(p: Path) -> Scan:
    """ASC/XYZ/TXT/PTS: whitespace, comma or semicolon separated x y z [intensity ...].

    Leading non-numeric lines (CloudCompare's ``//X,Y,Z`` header, column names) and a PTS
    point-count line are skipped; a non-numeric line after the data starts is an error.
    """
    skip = 0
    first = ""
    with open(p, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            s = line.strip()
            if s and s[0] not in "#/" and _is_numeric_row(s):
                parts = re.split(r"[,;\s]+", s)
                if len(parts) >= 3:
                    first = s
                    break
            skip += 1
    if not first:
        return Scan(points=np.zeros((0, 3)), intensity=None, scanner=None, source=p)
    delimiter = "," if "," in first else (";" if ";" in first else None)
    try:
        table = np.loadtxt(p, skiprows=skip, delimiter=delimiter, ndmin=2, dtype=np.float64,
                           comments=("#", "//"))
    except ValueError as exc:
        raise InputFileError(f"{p.name!r}: text point data is not numeric ({exc})") from exc
    pts = table[:, :3]
    intensity = unit_intensity(table[:, 3]) if table.shape[1] >= 4 else None
    return Scan(points=pts, intensity=intensity, scanner=None, source=p)


def _is_numeric_row(s: str) -> bool:
    try:
        [float(v) for v in re.split(r"[,;\s]+", s)]
    except ValueError:
        return False
    return True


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
