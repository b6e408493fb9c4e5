"""PLY: :func:`read_ply` (binary little/big endian or ascii vertices),
:func:`read_ply_properties` and :func:`write_ply`.

Reading gives ``points`` of shape (N, 3), float64, from the vertex ``x y z``, and
``intensity`` of shape (N,), float32 in 0..1 (:func:`~glasscore.io.scan.unit_intensity`)
from an ``intensity``/``scalar_intensity`` property, or None.
:func:`read_ply_properties` gives every vertex property as an ndarray of shape (N,) in its
own dtype. :func:`write_ply` writes points of shape (N, 3) as double and scalars of shape
(N,) as ``scalar_<name>`` properties (CloudCompare's scalar fields).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import InputFileError
from glasscore.io.atomic import atomic_path
from glasscore.io.scan import Scan, unit_intensity

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_NP_TO_PLY = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
              "u4": "uint", "f4": "float", "f8": "double"}


def read_ply(p: Path) -> Scan:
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
        if fmt == "ascii" and count == 0:  # no vertices: the empty cloud's own message
            cols = {n: np.zeros(0) for n, _ in props}
        elif fmt == "ascii":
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


#: Vertices per chunk when writing a PLY (:func:`write_ply`): bounds the record memory.
PLY_CHUNK = 2_000_000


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
    # The vertices go out in chunks through one reused buffer: a whole-cloud record
    # array (36 bytes a point with the three glass_* labels) and its bytes would be
    # held at once beside the points.
    buf = np.empty(min(PLY_CHUNK, n), dtype=np.dtype(fields))
    fmts = ["%.6f" if dt.kind == "f" else "%d" for _, dt in fields]
    with atomic_path(Path(path)) as tmp, open(tmp, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        for start in range(0, n, PLY_CHUNK):
            stop = min(start + PLY_CHUNK, n)
            arr = buf[:stop - start]
            for (name, _), col in zip(fields, cols, strict=True):
                arr[name] = col[start:stop]
            if binary:
                fh.write(arr.data.cast("B"))
            else:
                np.savetxt(fh, arr, fmt=fmts)


def _part_fields(scalars: Mapping[str, np.dtype[Any]]) -> list[tuple[str, np.dtype[Any]]]:
    fields: list[tuple[str, np.dtype[Any]]] = [("x", np.dtype("<f8")), ("y", np.dtype("<f8")),
                                               ("z", np.dtype("<f8"))]
    return fields + [(f"scalar_{name}", np.dtype(dt).newbyteorder("<"))
                     for name, dt in scalars.items()]


def ply_part_records(pts: NDArray[np.floating[Any]], values: Mapping[str, NDArray[Any]],
                     scalars: Mapping[str, np.dtype[Any]], /) -> NDArray[Any]:
    """One part's binary PLY vertices (a structured array, its raw bytes), for
    :func:`start_ply_from_parts`."""
    arr = np.empty(pts.shape[0], dtype=np.dtype(_part_fields(scalars)))
    arr["x"], arr["y"], arr["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    for name in scalars:
        arr[f"scalar_{name}"] = values[name]
    return arr


def start_ply_from_parts(path: str | os.PathLike[str], /, *, n_points: int,
                         scalars: Mapping[str, np.dtype[Any]]) -> int:
    """Write the header of a binary PLY of ``n_points`` vertices that parts fill in place
    (:func:`ply_part_records`, :func:`glasscore.io.write_at`), and size the file for
    them. Returns the byte offset of the first vertex."""
    fields = _part_fields(scalars)
    header = ["ply", "format binary_little_endian 1.0", "comment written by glasscore",
              f"element vertex {n_points}"]
    header += [f"property {_NP_TO_PLY[dt.str.lstrip('<|')]} {name}" for name, dt in fields]
    header.append("end_header")
    text = ("\n".join(header) + "\n").encode("ascii")
    with open(path, "wb") as fh:
        fh.write(text)
        fh.truncate(len(text) + n_points * np.dtype(fields).itemsize)
    return len(text)


def ply_record_size(scalars: Mapping[str, np.dtype[Any]], /) -> int:
    """Bytes per vertex of :func:`ply_part_records`."""
    return int(np.dtype(_part_fields(scalars)).itemsize)
