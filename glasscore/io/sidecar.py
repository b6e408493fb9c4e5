"""The scanner position sidecar: ``<stem>.scanner.txt`` beside a scan file.

:func:`read_sidecar_scanner` takes the scan's path and returns the position it holds as
an ndarray of shape (3,), float64, in the scan's coordinates, or None without a sidecar.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import InputFileError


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


def _csv_rows(path: str | os.PathLike[str], what: str, form: str,
              ) -> Iterator[tuple[int, str, list[float]]]:
    """``(line number, line, numbers)`` of a small CSV of numbers: ``#`` comments and
    blank lines skipped, commas, semicolons, tabs or spaces separating, a first line of
    words (a header such as ``id,x,y,z``) skipped.

    Raises
    ------
    InputFileError
        If the file is missing or a later line holds something other than numbers.
    """
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"{what} file {str(p)!r} does not exist; check the path")
    for no, raw in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        cells = [c for c in re.split(r"[,;\s]+", line) if c]
        try:
            vals = [float(c) for c in cells]
        except ValueError:
            if no == 1:
                continue
            raise InputFileError(f"{what} file {p.name!r} line {no}: expected {form!r}, "
                                 f"got {raw[:80]!r}") from None
        if not all(np.isfinite(vals)):
            raise InputFileError(f"{what} file {p.name!r} line {no}: expected {form!r}, "
                                 f"got {raw[:80]!r}")
        yield no, raw, vals


def read_stations_file(path: str | os.PathLike[str], /) -> dict[int, NDArray[np.float64]]:
    """The station positions of a CSV file ``id,x,y,z`` (one row per station; a header
    row and ``#`` comments are skipped; commas, semicolons, tabs or spaces separate).

    Raises
    ------
    InputFileError
        If the file is missing, a row is not an integer id and three finite numbers, or
        an id is given twice.
    """
    name = Path(path).name
    out: dict[int, NDArray[np.float64]] = {}
    for no, raw, vals in _csv_rows(path, "stations", "id,x,y,z"):
        if len(vals) != 4 or vals[0] != int(vals[0]):
            raise InputFileError(f"stations file {name!r} line {no}: expected 'id,x,y,z', "
                                 f"got {raw[:80]!r}")
        sid = int(vals[0])
        if sid in out:
            raise InputFileError(f"stations file {name!r} line {no}: station {sid} is "
                                 "given twice")
        out[sid] = np.array(vals[1:], dtype=np.float64)
    if not out:
        raise InputFileError(f"stations file {name!r} holds no station rows 'id,x,y,z'")
    return out


def read_trajectory_file(path: str | os.PathLike[str], /,
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A sensor trajectory, CSV ``time,x,y,z[,qx,qy,qz,qw]`` (the usual SLAM export; the
    orientation columns are read past: the ray physics need the sensor's position only).
    A header row and ``#`` comments are skipped. Returns the times (M,), ascending, and
    the positions (M, 3).

    Raises
    ------
    InputFileError
        If the file is missing, a row does not hold 4 or 8 finite numbers, the times do
        not increase, or fewer than two rows are given.
    """
    name = Path(path).name
    form = "time,x,y,z[,qx,qy,qz,qw]"
    rows: list[list[float]] = []
    for no, raw, vals in _csv_rows(path, "trajectory", form):
        if len(vals) not in (4, 8):
            raise InputFileError(f"trajectory file {name!r} line {no}: expected {form!r}, "
                                 f"got {raw[:80]!r}")
        rows.append(vals[:4])
    if len(rows) < 2:
        raise InputFileError(f"trajectory file {name!r} holds {len(rows)} row(s); a "
                             "trajectory needs at least two 'time,x,y,z' rows")
    arr = np.asarray(rows, dtype=np.float64)
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise InputFileError(f"trajectory file {name!r}: the times must increase "
                             "from row to row")
    return arr[:, 0], arr[:, 1:4]
