"""Exceptions raised by glasscore.

Every error a user can cause derives from :class:`GlassError`; the command line turns
it into one line ``error: <message>`` and exit status 2. Messages say what was
received, what was expected and which argument or file it concerns.

Anything else that escapes is a bug in glasscore, not a fault of the input: the command
lines report it with :func:`report_bug`, one line that says so, the traceback in a file
that line names, and exit status :data:`BUG_STATUS`.
"""

from __future__ import annotations

import os
import tempfile
import time
import traceback
from pathlib import Path

# (the error classes; BUG_STATUS and report_bug are the command lines')
__all__ = ["Cancelled", "EmptyCloudError", "GlassError", "InputFileError", "InternalError",
           "OutputError", "ParameterError", "ScannerPositionError"]

#: The exit status of a bug in glasscore (``EX_SOFTWARE`` of BSD's sysexits.h, "an
#: internal software error"): distinct from 2, which means the input or a setting is bad.
BUG_STATUS = 70


class GlassError(Exception):
    """Root of all glasscore errors caused by input, settings or files."""


class InputFileError(GlassError):
    """A scan file is missing, unreadable, corrupt or of an unknown format."""


class EmptyCloudError(GlassError):
    """The cloud holds no usable (finite) points."""


class ScannerPositionError(GlassError):
    """No reference (scanner) position is known, or it is implausible for the data."""


class ParameterError(GlassError):
    """A setting has an unknown name or a value of the wrong type or range."""


class OutputError(GlassError):
    """The output folder cannot be written as asked (exists, not empty, ...)."""


class Cancelled(GlassError):
    """Raised by a progress callback to stop a running detection cleanly."""


def describe_os_error(exc: OSError, /) -> str:
    """The ``error:`` line's message for an OSError the system raised: the file it
    concerns, if any, and what the system said."""
    where = f"{exc.filename}: " if exc.filename else ""
    return f"{where}{exc.strerror or exc}"


class InternalError(Exception):
    """A bug found where it cannot be raised as itself: a scan's task on a Dask worker
    failed in glasscore's code. ``details`` is the worker's traceback."""

    def __init__(self, message: str, /, *, details: str = "") -> None:
        super().__init__(message)
        self.details = details


def report_bug(exc: BaseException, /, *, program: str = "glasscore",
               argv: list[str] | None = None) -> str:
    """Write ``exc``'s traceback (and a worker's, for an :class:`InternalError`) to a new
    file in the system's temporary folder, and return the one line that tells the user:
    a bug, not their input, and where the traceback is. The file is the only thing
    written; it never goes into the output folder."""
    what = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
    if isinstance(exc, InternalError):
        what = " ".join(str(exc).split())
    text = "".join(traceback.format_exception(exc))
    if isinstance(exc, InternalError) and exc.details:
        text += "\nOn the worker:\n" + exc.details
    header = f"{program} {time.strftime('%Y-%m-%d %H:%M:%S')}\ncommand: {argv!r}\n\n"
    where = "no file could be written"
    try:
        fd, name = tempfile.mkstemp(prefix=f"{program}-bug-{time.strftime('%Y%m%d-%H%M%S')}-",
                                    suffix=".txt")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(header + text)
        where = f"the traceback is in {Path(name)}"
    except OSError:
        pass
    return (f"internal error: {what} (a bug in {program}, not a fault of the input; "
            f"{where}; please report it)")
