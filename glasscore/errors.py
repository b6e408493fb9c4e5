"""Exceptions raised by glasscore.

Every error a user can cause derives from :class:`GlassError`; the command line turns
it into one line ``error: <message>`` and exit status 2. Messages say what was
received, what was expected and which argument or file it concerns.
"""

from __future__ import annotations

__all__ = ["Cancelled", "EmptyCloudError", "GlassError", "InputFileError", "OutputError",
           "ParameterError", "ScannerPositionError"]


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
