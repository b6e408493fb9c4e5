"""PCD (PCL's format): :func:`read_pcd` reads ``ascii``, ``binary`` and
``binary_compressed`` (LZF, :func:`lzf_decompress`) data.

Gives ``points`` of shape (N, 3), float64, from the ``x y z`` fields (F, I or U of any
size; a field with COUNT > 1 contributes its first value), and ``intensity`` of shape
(N,), float32 in 0..1 (:func:`~glasscore.io.scan.unit_intensity`), or None. The header's
VIEWPOINT translation is the scan's ``scanner`` (``scanner_source`` "viewpoint"; the
identity that PCL writes unasked is marked ``scanner_is_default``). ``COUNT`` may be
missing (1 each); keys and the DATA mode may be in any case.
"""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import InputFileError
from glasscore.io.scan import Scan, unit_intensity

log = logging.getLogger("glasscore.io")  # the package's name, as its messages always had


def read_pcd(p: Path) -> Scan:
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
    with np.errstate(invalid="ignore"):  # signalling NaNs (invalid points) stay NaN
        pts = np.column_stack([np.asarray(cols[c], dtype=np.float64) for c in "xyz"])
    intensity = None
    if "intensity" in cols:
        with np.errstate(invalid="ignore"):
            intensity = unit_intensity(np.asarray(cols["intensity"], dtype=np.float64))
    scanner, default = _viewpoint(meta.get("VIEWPOINT"), p)
    return Scan(points=pts, intensity=intensity, scanner=scanner, source=p,
                scanner_source="viewpoint", scanner_is_default=default)


def _viewpoint(words: list[str] | None, p: Path, /) -> tuple[NDArray[np.float64] | None, bool]:
    """The sensor's position from the header's ``VIEWPOINT tx ty tz qw qx qy qz`` (PCL:
    the acquisition viewpoint of the points, in their own coordinates), and whether it
    is the identity that PCL writes into every file unasked. None without a usable one.
    """
    if not words:
        return None, False
    try:
        values = [float(w) for w in words]
    except ValueError:
        values = []
    if len(values) < 3 or not all(np.isfinite(values[:3])):
        # (the points are still good: the position is looked up elsewhere)
        log.warning("%s: PCD VIEWPOINT %r is no position (tx ty tz qw qx qy qz); ignored",
                    p.name, " ".join(words))
        return None, False
    return np.asarray(values[:3], dtype=np.float64), values == [0, 0, 0, 1, 0, 0, 0]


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
