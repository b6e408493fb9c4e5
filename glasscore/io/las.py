"""LAS/LAZ: :func:`read_las`, :func:`write_las` and :func:`write_labelled_las` (laspy).

Reading gives ``points`` of shape (N, 3), float64 (the integer records scaled), and
``intensity`` of shape (N,), float32 in 0..1 (uint16 / 65535), or None when the file has
none or it is all zero; the scan remembers its source file (:class:`LasSource`) so
:func:`write_labelled_las` can copy its records. Writing takes points of shape (N, 3),
optional intensity (N,) in 0..1 and extra dimensions of shape (N,); the suffix chooses
LAS or LAZ. Both work in chunks of :data:`LAS_CHUNK` points.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore import kernels
from glasscore.checks import finite_bounds
from glasscore.errors import InputFileError, OutputError
from glasscore.io.atomic import atomic_path
from glasscore.io.scan import LasSource, LasStations, Scan

log = logging.getLogger("glasscore.io")  # the package's name, as its messages always had

#: Points per chunk when reading or writing LAS/LAZ: bounds the temporary record memory.
LAS_CHUNK = 2_000_000


def plausible_returns(return_number: NDArray[np.integer[Any]], /) -> bool:
    """Whether LAS return numbers can be the echoes of pulses: none is 0 (the format
    numbers them from 1), and there are at least as many first returns as later ones
    (each pulse with a second echo has a first). Random or shuffled fields fail both."""
    counts = np.bincount(np.asarray(return_number, dtype=np.intp), minlength=2)
    return bool(counts[0] == 0 and counts[1] >= counts[2:].sum())


def _laz_errors() -> tuple[type[BaseException], ...]:
    """The LAZ backends' own error classes (a truncated or corrupt LAZ raises these, not
    a laspy error)."""
    out: list[type[BaseException]] = []
    try:
        import lazrs

        out.append(lazrs.LazrsError)
    except ImportError:
        pass
    return tuple(out)


_LAZ_ERRORS = _laz_errors()


def read_las(p: Path) -> Scan:
    """Read LAS/LAZ in chunks into preallocated arrays (no full-file point record)."""
    import laspy

    try:
        with laspy.open(p) as reader:
            n = int(reader.header.point_count)
            names = set(reader.header.point_format.dimension_names)
            has_intensity = "intensity" in names
            pts = np.empty((n, 3), dtype=np.float64)
            raw = np.empty(n if has_intensity else 0, dtype=np.uint16)
            echo = np.empty(n if "return_number" in names else 0, dtype=np.uint8)
            psid = np.empty(n, dtype=np.uint16)
            # GPS time as seconds since the first point, float32 (10 ms at a day's range),
            # only to tell stations apart (:func:`stations_of`).
            gps = np.empty(n if "gps_time" in names else 0, dtype=np.float32)
            t0: float | None = None
            start = 0
            scales = np.asarray(reader.header.scales, dtype=np.float64)
            offsets = np.asarray(reader.header.offsets, dtype=np.float64)
            for chunk in reader.chunk_iterator(LAS_CHUNK):
                stop = start + len(chunk)
                if stop > n:
                    raise InputFileError(
                        f"cannot read {p.name!r} as LAS/LAZ: more points than the "
                        f"{n} its header declares")
                kernels.scale_into((chunk.array["X"], chunk.array["Y"], chunk.array["Z"]),
                                   scales, offsets, pts[start:stop])
                if has_intensity:
                    raw[start:stop] = chunk.intensity
                if echo.size:
                    echo[start:stop] = chunk.return_number
                psid[start:stop] = chunk.point_source_id
                if gps.size:
                    t = np.asarray(chunk.gps_time, dtype=np.float64)
                    if t0 is None:
                        t0 = float(t[0]) if t.size else 0.0
                    gps[start:stop] = t - t0
                start = stop
    except laspy.errors.LaspyException as exc:
        raise InputFileError(f"cannot read {p.name!r} as LAS/LAZ: {exc}") from exc
    except _LAZ_ERRORS as exc:
        raise InputFileError(f"cannot read {p.name!r} as LAZ: the file is truncated or "
                             f"corrupt ({exc})") from exc
    if start != n:
        raise InputFileError(f"cannot read {p.name!r} as LAS/LAZ: the file is truncated "
                             f"({start} of the {n} points its header declares)")
    intensity = None
    if raw.size and raw.max() > 0:
        intensity = raw.astype(np.float32)
        intensity /= np.float32(65535.0)  # in place: no second 4-byte-per-point array
    # Only a file with later echoes says anything by its return numbers (many writers
    # leave them 0, or 1 everywhere), and only if they can be echoes of pulses.
    returns = echo if echo.size and int(echo.max()) > 1 else None
    if returns is not None and not plausible_returns(returns):
        log.warning("%s: its return numbers cannot be pulses' echoes (fewer first "
                    "returns than later ones, or returns numbered 0): reading it as "
                    "single echoes", p.name)
        returns = None
    stations = stations_of(psid, gps if gps.size else None)
    del psid, gps
    return Scan(points=pts, intensity=intensity, scanner=None, source=p,
                las_source=LasSource.of(p, n), return_number=returns,
                stations=stations if stations.ids is not None else None)


#: Coordinate resolutions of written LAS files, finest first (the first that fits).
LAS_SCALES = (1e-4, 1e-3, 1e-2, 0.1, 1.0)


def _las_header(points: NDArray[np.float64], extra: Mapping[str, NDArray[Any]]) -> Any:
    bounds = finite_bounds(points)
    return _header_for(bounds, {name: np.asarray(v).dtype for name, v in extra.items()})


def _header_for(bounds: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
                extra: Mapping[str, np.dtype[Any]]) -> Any:
    import laspy

    header = laspy.LasHeader(point_format=1, version="1.4")
    lo = bounds[0] if bounds is not None else np.zeros(3)
    header.offsets = np.floor(lo)
    span = (bounds[1] - header.offsets) if bounds is not None else np.zeros(3)
    # 0.1 mm where the extent allows (LAS stores int32 steps from the offset), else
    # coarser, axis by axis
    scales = []
    for extent in span:
        fits = [s for s in LAS_SCALES if extent / s <= 2**31 - 2]
        if not fits:
            raise OutputError(
                f"the points span {extent:.3g} m along one axis, more than a LAS file can "
                f"hold (2^31 steps of at most {LAS_SCALES[-1]} m); a corrupt coordinate in "
                "the input is the likely cause")
        scales.append(fits[0])
    header.scales = np.array(scales)
    header.add_extra_dims([laspy.ExtraBytesParams(name=name, type=dt)
                           for name, dt in extra.items()])
    return header


def read_gps_time(p: Path, /) -> NDArray[np.float64]:
    """Every point's GPS time of a LAS/LAZ file, in chunks (a mobile run's clock).

    Raises
    ------
    InputFileError
        If the file has no GPS time (point formats 0 and 2) or cannot be read.
    """
    import laspy

    try:
        with laspy.open(p) as reader:
            if "gps_time" not in set(reader.header.point_format.dimension_names):
                raise InputFileError(
                    f"{p.name!r} has no GPS time (point format "
                    f"{reader.header.point_format.id}): a trajectory needs each point's time")
            n = int(reader.header.point_count)
            out = np.empty(n, dtype=np.float64)
            start = 0
            for chunk in reader.chunk_iterator(LAS_CHUNK):
                stop = min(start + len(chunk), n)
                out[start:stop] = chunk.gps_time[:stop - start]
                start = stop
    except laspy.errors.LaspyException as exc:
        raise InputFileError(f"cannot read {p.name!r} as LAS/LAZ: {exc}") from exc
    return out


def las_part_header(bounds: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
                    extra: Mapping[str, np.dtype[Any]], /) -> Any:
    """The header of a file written from parts (:func:`las_part_records`,
    :func:`start_las_from_parts`): LAS 1.4, point format 1, scales and offsets fixed by
    ``bounds`` (as :func:`write_las` chooses them), the extra dimensions ``extra``. The
    same bounds and extra give the same header in every process."""
    return _header_for(bounds, extra)


def las_part_records(header: Any, pts: NDArray[np.float64],
                     intensity: NDArray[np.floating[Any]] | None,
                     values: Mapping[str, NDArray[Any]], source_id: int, /) -> NDArray[Any]:
    """One part's point records for ``header`` (a structured array, its raw bytes): what a
    worker writes so that the client only concatenates."""
    import laspy

    rec = laspy.ScaleAwarePointRecord.zeros(pts.shape[0], header=header)
    rec.x, rec.y, rec.z = pts[:, 0], pts[:, 1], pts[:, 2]
    rec.point_source_id = np.full(pts.shape[0], source_id, dtype=np.uint16)
    if intensity is not None:
        rec.intensity = np.clip(np.asarray(intensity) * 65535.0, 0, 65535).astype(np.uint16)
    for name in header.point_format.extra_dimension_names:
        rec[name] = values[name]
    return np.asarray(rec.array)


def start_las_from_parts(path: str | os.PathLike[str], header: Any, n_points: int,
                         bounds: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
                         /) -> int:
    """Write the header of a LAS file of ``n_points`` records that parts fill in place
    (:func:`las_part_records`, :func:`glasscore.io.write_at`), and size the file for
    them. Returns the byte offset of the first record."""
    header.point_count = n_points
    if bounds is not None:
        header.mins, header.maxs = bounds[0], bounds[1]
    with open(path, "wb") as fh:
        header.write_to(fh)
        offset = fh.tell()
        fh.truncate(offset + n_points * header.point_format.size)
    return offset


#: A gap in GPS time longer than this between two points of one LAS file starts a new
#: station. A terrestrial scanner records its points without pause while it turns (a
#: 1 MHz scanner's points are microseconds apart); carrying the tripod to the next
#: station, levelling it and starting the next scan takes minutes. A pause of a minute
#: therefore never falls inside a scan and always between two.
GPS_GAP_S = 60.0


def stations_of(psid: NDArray[np.uint16], gps: NDArray[np.float32] | None, /, *,
                gap_s: float = GPS_GAP_S) -> LasStations:
    """Which station each point came from: its ``point_source_id`` where the file holds
    more than one value, else runs of GPS time (``gps``: seconds since the file's first
    point) apart by more than ``gap_s`` (:data:`GPS_GAP_S`), else one station."""
    values = np.flatnonzero(np.bincount(psid, minlength=1))  # np.unique, for uint16: O(N)
    n = psid.shape[0]
    if values.size > 1:
        return LasStations("point_source_id", tuple(int(v) for v in values),
                           psid.astype(np.int64))
    if gps is not None and n and np.all(np.isfinite(gps)) and float(np.ptp(gps)) > gap_s:
        # The occupied seconds are few (a scan lasts minutes): find the gaps among them.
        secs = np.unique(np.floor(gps))
        cuts = secs[1:][np.diff(secs) > gap_s]
        if cuts.size:
            ids = np.searchsorted(cuts, gps, side="right").astype(np.int64)
            return LasStations("gps_time", tuple(range(cuts.size + 1)), ids)
    return LasStations("none", (int(values[0]) if values.size else 0,), None)


def write_las(path: str | os.PathLike[str], points: NDArray[np.floating[Any]], /, *,
              intensity: NDArray[np.floating[Any]] | None = None,
              extra: Mapping[str, NDArray[Any]] | None = None,
              keep: NDArray[np.bool_] | None = None,
              return_number: NDArray[np.integer[Any]] | None = None,
              number_of_returns: NDArray[np.integer[Any]] | None = None) -> None:
    """Write points (and extra dimensions) to LAS or LAZ (by suffix), atomically.

    The points are written in chunks, so no full-size point record is held in memory.

    Parameters
    ----------
    points : ndarray of shape (N, 3), metres; stored with 0.1 mm resolution
    intensity : ndarray of shape (N,), 0..1, stored as uint16, optional
    extra : mapping of name to ndarray of shape (N,), int32/float32 extra dimensions
    keep : ndarray of shape (N,), bool, optional
        Write only these points (selected chunk by chunk: the cloud is not copied).
    return_number, number_of_returns : ndarray of shape (N,), 1..7, optional
        Each point's echo and its pulse's echo count (LAS fields of the same names;
        0 where not given).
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
            bad = ~np.all(np.isfinite(block), axis=1)
            if bad.any():
                # LAS has no NaN: a point without coordinates (a PCD's invalid point)
                # keeps its row, at the offset, flagged withheld ("do not use")
                block = np.where(bad[:, None], header.offsets, block)
            rec.x = block[:, 0]
            rec.y = block[:, 1]
            rec.z = block[:, 2]
            if bad.any():
                rec.withheld = bad
            if intensity is not None:
                rec.intensity = np.clip(np.asarray(intensity[start:stop])[sel] * 65535.0,
                                        0, 65535).astype(np.uint16)
            for name, values in (("return_number", return_number),
                                 ("number_of_returns", number_of_returns)):
                if values is not None:
                    rec[name] = np.asarray(values[start:stop])[sel]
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
    n = scan.points.shape[0]
    group = (np.zeros(n, dtype=np.int64) if keep is None
             else np.where(np.asarray(keep, dtype=bool), 0, -1))
    write_labelled_las_groups([path], scan, labels, group=group)


def _returns(scan: Scan, /) -> dict[str, NDArray[Any] | None]:
    """The return numbers a scan read from memory carries into LAS: only where the
    reader knows both fields (an Ouster recording of both returns)."""
    if scan.return_number is None or scan.number_of_returns is None:
        return {}
    return {"return_number": scan.return_number,
            "number_of_returns": scan.number_of_returns}


def write_labelled_las_groups(paths: Sequence[str | os.PathLike[str]], scan: Scan, /,
                              labels: Mapping[str, NDArray[Any]], *,
                              group: NDArray[np.integer[Any]]) -> None:
    """:func:`write_labelled_las` into several files in one pass over the input: point
    ``i`` goes into ``paths[group[i]]`` (none where ``group[i]`` is -1), in the input's
    order. Each file is written atomically; all of them or none are there afterwards.

    Parameters
    ----------
    paths : sequence of path-like, one per group
    labels : mapping of name to ndarray of shape (N,)
    group : ndarray of shape (N,), int, in -1 .. len(paths) - 1
    """
    src = scan.las_source
    n = scan.points.shape[0]
    group = np.asarray(group)
    if group.shape != (n,):
        raise ValueError(f"group must have shape ({n},), got {group.shape}")
    if src is None or src.point_count != n or not src.unchanged():
        if src is not None:
            log.warning("%s changed since it was read: writing the points from memory "
                        "(x, y, z, intensity and labels only)", src.path.name)
        for k, path in enumerate(paths):
            write_las(path, scan.points, intensity=scan.intensity, extra=labels,
                      keep=group == k, **_returns(scan))
        return
    import laspy

    labels = {name: np.asarray(values) for name, values in labels.items()}
    finals = [Path(p) for p in paths]
    with laspy.open(src.path) as reader, ExitStack() as stack:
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
        writers = []
        for final in finals:
            tmp = stack.enter_context(atomic_path(final))
            writers.append(stack.enter_context(laspy.open(
                tmp, mode="w", header=header.copy(),
                do_compress=final.suffix.lower() == ".laz")))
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
            g = group[start:stop]
            if len(writers) == 1:
                part = rec if np.all(g == 0) else rec[g == 0]
                if len(part):
                    writers[0].write_points(part)
            else:  # each group's points of the chunk, in the input's order
                order = np.argsort(g, kind="stable")
                cuts = np.searchsorted(g[order], np.arange(-1, len(writers) + 1))
                for k, writer in enumerate(writers):
                    if cuts[k + 2] > cuts[k + 1]:
                        writer.write_points(rec[order[cuts[k + 1]:cuts[k + 2]]])
            start = stop


#: GeoTIFF key of a projected coordinate system's EPSG code (GeoTIFF 1.0, 6.3.3.1), and
#: the value that means "user-defined" (no code).
_PROJECTED_CS_KEY = 3072
_USER_DEFINED = 32767


def las_crs_name(path: str | os.PathLike[str], /) -> str | None:
    """The projected coordinate system a LAS/LAZ file's header names, as ``"EPSG:NNNN"``
    where it gives a code, else the WKT's own name; None when it names none.

    Read from the OGC WKT (E)VLR first (LAS 1.4; for a compound system its outer code,
    e.g. a projection with a height datum), else from the GeoTIFF keys
    (``ProjectedCSTypeGeoKey``). Only the header is read. The WKT text is parsed here,
    not through pyproj (not a dependency): the code is the last ``AUTHORITY`` (WKT1) or
    ``ID`` (WKT2), which is the outermost one.

    Raises
    ------
    InputFileError
        If the header cannot be read.
    """
    import laspy

    p = Path(path)
    try:
        with laspy.open(p) as reader:
            header = reader.header
            records = list(header.vlrs) + list(header.evlrs or [])
    except (OSError, ValueError, laspy.errors.LaspyException) as exc:
        raise InputFileError(f"cannot read the header of {p.name!r} for its coordinate "
                             f"system: {exc}") from exc
    for vlr in records:
        if isinstance(vlr, laspy.vlrs.known.WktCoordinateSystemVlr):
            name = wkt_crs_name(vlr.string)
            if name is not None:
                return name
    for vlr in records:
        if isinstance(vlr, laspy.vlrs.known.GeoKeyDirectoryVlr):
            for key in vlr.geo_keys:
                if (key.id == _PROJECTED_CS_KEY and key.tiff_tag_location == 0
                        and 0 < key.value_offset < _USER_DEFINED):
                    return f"EPSG:{key.value_offset}"
    return None


def wkt_crs_name(wkt: str, /) -> str | None:
    """``"EPSG:NNNN"`` for an OGC WKT (1 or 2) whose outermost authority is EPSG, else
    the system's own name (its first quoted string), else None.

    Examples
    --------
    >>> wkt_crs_name('PROJCS["Amersfoort / RD New",GEOGCS["Amersfoort",'
    ...              'AUTHORITY["EPSG","4289"]],AUTHORITY["EPSG","28992"]]')
    'EPSG:28992'
    >>> wkt_crs_name('PROJCRS["a local grid",BASEGEOGCRS["x"]]')
    'a local grid'
    """
    import re

    text = wkt.strip().rstrip("\0")
    codes = re.findall(r'(?:AUTHORITY|ID)\[\s*"EPSG"\s*,\s*"?(\d+)"?', text, flags=re.I)
    if codes:
        return f"EPSG:{codes[-1]}"
    name = re.search(r'^\s*\w+\[\s*"([^"]+)"', text)
    return name.group(1).strip() if name and name.group(1).strip() else None
