"""Compiled inner loops, with numba where it is installed and numpy where it is not.

A few loops of the detector touch every (point, hypothesis) pair or every point several
times over; numpy then makes an array per step of the arithmetic, and the time goes into
memory traffic. Each such loop is written here once as plain Python over scalars, which
numba compiles (``njit``, cached on disk beside this module, so only the first run on a
machine pays the 0.5 s of compiling), and once as the numpy code it replaces. The
numpy version runs where numba cannot be imported (an embedded Python such as
CloudCompare's may lack it) or where ``GLASSCORE_NUMBA=0`` is set; the tests compare the
two on the same inputs.

Both give the same result up to the order of a floating-point sum (a relative 1e-14 on
the office sample's hypothesis weights).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Set to ``0`` to run the numpy versions (for comparison, or where numba misbehaves).
ENV_SWITCH = "GLASSCORE_NUMBA"


def _numba() -> Any:
    """The numba module, or None when it is switched off or cannot be imported."""
    if os.environ.get(ENV_SWITCH, "1").strip() == "0":
        return None
    return _import_numba()


@cache
def _import_numba() -> Any:
    try:
        import numba  # 0.3 s to import: only when a kernel first runs
    except Exception:  # an embedded Python without numba, or a broken install
        return None
    return numba


def compiled() -> bool:
    """Whether the kernels run compiled (numba importable and not switched off)."""
    return _numba() is not None


def _hypothesis_weights_py(x: Any, y: Any, nx: Any, ny: Any, area: Any, n0: Any, n1: Any,
                           cs: Any, tol: float, cos_min: float, out: Any) -> None:
    for i in range(len(x)):
        xi, yi, nxi, nyi, ai = x[i], y[i], nx[i], ny[i], area[i]
        for h in range(len(cs)):
            d = xi * n0[h] + yi * n1[h] - cs[h]
            f = nxi * n0[h] + nyi * n1[h]
            if abs(d) < tol and abs(f) > cos_min:
                out[h] += ai


_compiled: dict[str, Callable[..., None]] = {}


def _kernel(fn: Callable[..., None], use_numba: bool | None, /) -> Callable[..., None] | None:
    """``fn`` compiled, or None for the numpy version (``use_numba`` None: compiled where
    numba is available; True: compiled or an error)."""
    numba = _numba() if use_numba is not False else None
    if numba is None:
        if use_numba:
            raise RuntimeError("numba is not available")
        return None
    if fn.__name__ not in _compiled:
        _compiled[fn.__name__] = numba.njit(cache=True, nogil=True)(fn)
    return _compiled[fn.__name__]


#: Points per block of the numpy version: its (points x hypotheses) masks take a few MB
#: a block, where those of all 60,000 evaluation points took ~0.5 GB.
HYPOTHESIS_BLOCK = 4096


def hypothesis_weights(xy: NDArray[np.float64], nxy: NDArray[np.float64],
                       area: NDArray[np.float64], normals2: NDArray[np.float64],
                       cs: NDArray[np.float64], tol: float, cos_min: float, /, *,
                       use_numba: bool | None = None) -> NDArray[np.float64]:
    """For each line ``normals2[h] . p = cs[h]``: the summed ``area`` of the points ``xy``
    within ``tol`` of it whose normals ``nxy`` face it (``|nxy . normals2[h]| >
    cos_min``). ``use_numba`` None: compiled where available."""
    kern = _kernel(_hypothesis_weights_py, use_numba)
    if kern is not None:
        out = np.zeros(len(cs))
        col = np.ascontiguousarray
        kern(col(xy[:, 0]), col(xy[:, 1]), col(nxy[:, 0]), col(nxy[:, 1]),
             col(area, dtype=np.float64), col(normals2[:, 0]), col(normals2[:, 1]),
             col(cs, dtype=np.float64), float(tol), float(cos_min), out)
        return out
    weight = np.zeros(len(cs))
    for start in range(0, len(xy), HYPOTHESIS_BLOCK):
        sl = slice(start, start + HYPOTHESIS_BLOCK)
        on = ((np.abs(xy[sl] @ normals2.T - cs) < tol)
              & (np.abs(nxy[sl] @ normals2.T) > cos_min))
        weight += area[sl] @ on
    return weight
