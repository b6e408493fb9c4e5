"""Atomic writes: :func:`atomic_path` yields a temporary name in the target's folder and
renames it to the target only when the ``with`` block succeeds, so a reader never sees a
half-written file. The file gets the permissions the umask gives a new file.
:func:`write_at` fills a part of a file sized beforehand (several writers, one file).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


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


def write_at(path: Path, offset: int, data: Any, /) -> None:
    """Write ``data`` (an array's raw bytes) into the existing file ``path`` at byte
    ``offset``, leaving the rest of the file as it is."""
    with open(path, "r+b") as fh:
        fh.seek(offset)
        data.tofile(fh)
