"""The small scans bundled with glasscore (the repository's ``sample_data/``).

They are installed with the package, so examples run from any folder::

    scan = glasscore.read_scan(glasscore.sample_path("office"))
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from glasscore.errors import InputFileError

SAMPLES = ("corridor", "hall", "office")


def sample_path(name: str = "office", /) -> Path:
    """The LAZ file of bundled sample ``name`` (``corridor``, ``hall`` or ``office``); its
    scanner position lies beside it as ``<name>.scanner.txt``.

    Raises
    ------
    InputFileError
        For an unknown name, or an installation without the samples.
    """
    if name not in SAMPLES:
        raise InputFileError(f"no sample scan {name!r}; there are {', '.join(SAMPLES)}")
    path = Path(str(resources.files("glasscore.sample_data") / name / f"{name}.laz"))
    if not path.is_file():
        raise InputFileError(f"the sample scan {name!r} is not installed (looked for {path})")
    return path
