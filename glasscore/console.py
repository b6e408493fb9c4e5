"""The console scripts' entry points: as little as possible runs before Ctrl-C is caught.

``glasscore`` and ``glasscore-eval`` start here. Importing the command lines pulls in
numpy, OpenCV, SciPy and laspy, which takes a second or more; a Ctrl-C in that second
ends in ``error: interrupted`` and exit status 130 like one during the work, not in a
traceback.
"""

from __future__ import annotations

import sys

INTERRUPTED = "error: interrupted; no outputs were written\n"


def main() -> int:
    """``glasscore``: :func:`glasscore.cli.main`."""
    try:
        from glasscore.cli import main as run
    except KeyboardInterrupt:
        sys.stderr.write(INTERRUPTED)
        return 130
    return run()


def eval_main() -> int:
    """``glasscore-eval``: :func:`glasscore.evaluation.cli.main`."""
    try:
        from glasscore.evaluation.cli import main as run
    except KeyboardInterrupt:
        sys.stderr.write(INTERRUPTED)
        return 130
    return int(run() or 0)
