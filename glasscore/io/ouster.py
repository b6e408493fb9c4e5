"""Ouster recordings: :func:`read_ouster` reads one frame of an OSF file, or of a pcap
with its sensor metadata, through ouster-sdk (the extra ``glasscore[ouster]``, imported
only here, when such a recording is read).

- **Which file holds the metadata.** An ``.osf`` carries its own. A ``.pcap`` needs the
  sensor's metadata JSON as ``<stem>.json`` beside it (``drive.pcap`` ->
  ``drive.json``, the name the sensor's own tools give it); without one the recording
  cannot be decoded and the reader says so.
- **Which frame.** A recording is a sequence of frames (one 360° sweep of one sensor
  each; a recording of several sensors holds one frame of each per sweep). The scan
  index counts the frames in recording order, each sensor's in turn within a sweep:
  ``--scan-index I`` reads frame I, 0 (the first) by default. Only that frame is read,
  from its own sensor origin; a warning says so when the recording holds more. A drive
  is not run as a mobile run (the frames' per-column poses are not applied).
- **Coordinates.** ouster-sdk's ``XYZLut`` with the sensor's extrinsics
  (``SensorInfo.sensor_to_body``: the identity unless the recording sets one), then
  ``destagger``: the points are in the sensor's frame (its base), metres, float64.
- **Scanner.** The lidar origin (where the beams start, ``lidar_to_sensor_transform``'s
  translation, 36-38 mm above the base) in that frame: ``scanner_source`` "viewpoint",
  the same position a PCD exported from the frame records as its ``VIEWPOINT``.
- **Both returns.** Every pixel with a range (0 means no return) gives a point, first
  returns first (row by row, rows top beam first, columns in azimuth order), then the
  second returns (``RANGE2``) in the same order where the recording has them.
  ``return_number`` is 1 or 2, ``number_of_returns`` 2 for both points of a pixel with
  a second return, else 1 (as LAS records them); both None for a single-return
  recording.
- **Intensity.** The calibrated ``REFLECTIVITY`` (and ``REFLECTIVITY2``) / 255: it is
  corrected for range, so a dim return means a dim surface wherever it lies, which is
  what the detector compares within a scan (``SIGNAL``, a photon count, falls with the
  square of the range). Without reflectivity fields, ``SIGNAL`` scaled by its maximum;
  without either, None.

Per-point ring and column are not kept: like the other non-LAS readers this one gives
points, intensity and returns (the output contract: x, y, z and intensity from such
inputs).
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import InputFileError
from glasscore.io.scan import Scan, first_line

log = logging.getLogger("glasscore.io")

#: The install hint of the extra, in every message that needs it.
OUSTER_EXTRA = "pip install 'glasscore[ouster]'"


def _sdk(p: Path, /) -> tuple[Any, Any]:
    """``ouster.sdk`` and its ``core``, or an :class:`InputFileError` naming the extra."""
    try:
        import ouster.sdk as sdk
        from ouster.sdk import core
    except ImportError as exc:
        raise InputFileError(
            f"reading {p.name!r} needs ouster-sdk, which cannot be imported ({exc}): install "
            f"it with {OUSTER_EXTRA}") from None
    return sdk, core


def quiet_sdk_console() -> None:
    """Let ouster-sdk's own log print only errors on the console (its warnings about a
    file, such as a discarded incomplete chunk, are lines of their own on stderr).

    For the command line, which owns its console: its messages are one line each. A
    library user keeps the SDK's settings. Does nothing without ouster-sdk.
    """
    try:
        from ouster.sdk import core
    except ImportError:
        return
    core.init_logger("error")


def metadata_path(p: Path, /) -> Path:
    """Where a pcap's sensor metadata is looked for: ``<stem>.json`` beside it."""
    return p.with_suffix(".json")


def _open(p: Path, sdk: Any, /) -> Any:
    kwargs: dict[str, Any] = {}
    if p.suffix.lower() == ".pcap":
        meta = metadata_path(p)
        if not meta.is_file():
            raise InputFileError(
                f"{p.name!r}: an Ouster pcap is decoded with its sensor metadata, expected "
                f"as {meta.name!r} beside it; save the sensor's metadata JSON under that name")
        kwargs["meta"] = [str(meta)]
    try:
        return sdk.open_source(str(p), **kwargs)
    except Exception as exc:  # ouster-sdk wraps its C++ errors in SourceURLException
        inner = exc.get_sub_exception() if hasattr(exc, "get_sub_exception") else exc
        raise InputFileError(f"cannot read {p.name!r} as an Ouster recording: "
                             f"{first_line(inner)}") from exc


def _frames(source: Any, /) -> Iterator[tuple[int, Any]]:
    """Every frame of the recording in order, with its sensor's index (sensor by sensor
    within a sweep; sensors without a frame in a sweep skipped)."""
    for frame_set in source:
        for sensor, frame in enumerate(frame_set):
            if frame is not None:
                yield sensor, frame


def _frame_count(p: Path, sdk: Any, /) -> int:
    """How many frames the recording holds (read through once more)."""
    source = _open(p, sdk)
    try:
        return sum(1 for _ in _frames(source))
    finally:
        source.close()


def read_ouster(p: Path, scan_index: int) -> Scan:
    """Read frame ``scan_index`` (0-based) of an Ouster OSF or pcap recording.

    Parameters
    ----------
    p : Path
        An ``.osf`` file, or a ``.pcap`` with ``<stem>.json`` beside it.
    scan_index : int
        Which frame, counted over the recording's sensors in turn (see the module).

    Returns
    -------
    Scan
        ``points`` of shape (N, 3), float64, metres; ``intensity`` (N,) float32 in 0..1
        or None; ``scanner`` the lidar origin (``scanner_source`` "viewpoint");
        ``return_number`` and ``number_of_returns`` (N,) uint8, or None.

    Raises
    ------
    InputFileError
        ouster-sdk not installed, a pcap without its metadata, a file the SDK cannot
        read, a frame without ranges, or ``scan_index`` past the last frame.
    """
    sdk, core = _sdk(p)
    if scan_index < 0:
        raise InputFileError(f"--scan-index {scan_index} is negative; frames count from 0")
    source = _open(p, sdk)
    try:
        frames = _frames(source)
        picked = next(itertools.islice(frames, scan_index, None), None)
        if picked is None:
            n = _frame_count(p, sdk)
            if n == 0:
                raise InputFileError(f"{p.name!r} holds no complete frame: the recording "
                                     "is empty or truncated")
            raise InputFileError(
                f"--scan-index {scan_index} is out of range: {p.name!r} holds {n} frame(s), "
                f"valid indices 0..{n - 1}")
        sensor, frame = picked
        more = next(frames, None) is not None or scan_index > 0
        info = frame.sensor_info
        scan = _frame_scan(p, core, info, frame)
    except InputFileError:
        raise
    except (AssertionError, AttributeError, IndexError, KeyError, NameError, TypeError):
        raise  # a bug of ours (or a wrong call into the SDK), not a bad recording
    except Exception as exc:  # ouster-sdk's decoding errors are not one stable type
        raise InputFileError(f"cannot read frame {scan_index} of {p.name!r}: "
                             f"{first_line(exc)}") from exc
    finally:
        source.close()
    if more:
        log.warning("%s holds more than one frame: read frame %d (sensor %d, frame id %d) "
                    "alone, from its own sensor origin; --scan-index I reads frame I",
                    p.name, scan_index, sensor, int(frame.frame_id))
    scan.scan_index = scan_index
    return scan


def _frame_scan(p: Path, core: Any, info: Any, frame: Any, /) -> Scan:
    """One decoded frame as a :class:`Scan` (see the module for each choice)."""
    fields = set(frame.fields)
    if "RANGE" not in fields:
        raise InputFileError(f"{p.name!r}: the frame holds no RANGE field "
                             f"(fields: {', '.join(sorted(fields))})")
    lut = core.XYZLut(info, use_extrinsics=True)

    def image(name: str) -> NDArray[Any]:
        return np.asarray(core.destagger(info, frame.field(name)))

    rng = [image("RANGE")]
    xyz = [np.asarray(core.destagger(info, lut(frame.field("RANGE"))))]
    dual = "RANGE2" in fields
    if dual:
        rng.append(image("RANGE2"))
        xyz.append(np.asarray(core.destagger(info, lut(frame.field("RANGE2")))))
    hit = [r > 0 for r in rng]
    points = np.concatenate([x[h] for x, h in zip(xyz, hit, strict=True)]).astype(np.float64)
    n_per = [int(np.count_nonzero(h)) for h in hit]
    return_number = number_of_returns = None
    if dual:
        second = hit[1]
        return_number = np.repeat(np.array([1, 2], dtype=np.uint8), n_per)
        number_of_returns = np.concatenate(
            [np.where(second[hit[0]], 2, 1), np.full(n_per[1], 2)]).astype(np.uint8)
    intensity = _intensity(fields, image, hit, dual)
    scanner = _lidar_origin(info)
    return Scan(points=points, intensity=intensity, scanner=scanner, source=p,
                return_number=return_number, number_of_returns=number_of_returns,
                scanner_source="viewpoint")


def _intensity(fields: set[str], image: Any, hit: list[NDArray[np.bool_]], dual: bool,
               ) -> NDArray[np.float32] | None:
    """Reflectivity / 255 (else signal / its maximum) of the kept pixels, both returns."""
    for name in ("REFLECTIVITY", "SIGNAL"):
        names = [name, name + "2"] if dual else [name]
        if not set(names) <= fields:
            continue
        values = np.concatenate([image(f)[h].astype(np.float64)
                                 for f, h in zip(names, hit, strict=True)])
        top = float(values.max()) if values.size else 0.0
        scale = 255.0 if name == "REFLECTIVITY" and top <= 255 else top
        if scale <= 0:
            return np.zeros(values.shape, dtype=np.float32)
        return (values / scale).astype(np.float32)
    return None


def _lidar_origin(info: Any, /) -> NDArray[np.float64]:
    """The lidar origin in the cloud's frame: ``lidar_to_sensor_transform``'s
    translation (millimetres), through ``sensor_to_body`` (the extrinsics XYZLut
    applies)."""
    l2s = np.asarray(info.lidar_to_sensor_transform, dtype=np.float64)
    s2b = np.asarray(info.sensor_to_body, dtype=np.float64)
    origin = s2b @ np.append(l2s[:3, 3] / 1000.0, 1.0)
    return np.asarray(origin[:3], dtype=np.float64)
