"""The compiled kernels (numba) against their numpy versions (``glasscore.kernels``)."""

from __future__ import annotations

import numpy as np
import pytest

import glasscore
from glasscore import kernels

needs_numba = pytest.mark.skipif(not kernels.compiled(), reason="numba not installed")


@pytest.fixture(scope="module")
def office():
    from pathlib import Path

    scan = glasscore.read_scan(Path(__file__).parents[2] / "sample_data" / "office" / "office.laz")
    return scan, glasscore.resolve_scanner(scan)


def _lines(rng, n_points, n_lines):
    xy = rng.uniform(-5, 5, (n_points, 2))
    nxy = rng.normal(size=(n_points, 2))
    nxy /= np.linalg.norm(nxy, axis=1)[:, None]
    area = rng.uniform(0.001, 0.01, n_points)
    ang = rng.uniform(0, np.pi, n_lines)
    normals2 = np.c_[np.cos(ang), np.sin(ang)]
    # lines through some of the points, so that many points lie on them
    cs = np.einsum("ij,ij->i", normals2, xy[rng.integers(0, n_points, n_lines)])
    return xy, nxy, area, normals2, cs


@needs_numba
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hypothesis_weights_compiled_equal_numpy(seed):
    rng = np.random.default_rng(seed)
    args = _lines(rng, 9_000 + seed * 1_000, 200 + seed)
    a = kernels.hypothesis_weights(*args, 0.05, 0.85, use_numba=True)
    b = kernels.hypothesis_weights(*args, 0.05, 0.85, use_numba=False)
    assert b.max() > 0 and np.count_nonzero(b) > 0.5 * len(b)
    assert np.allclose(a, b, rtol=1e-12, atol=0.0)
    assert np.array_equal(a > 0, b > 0)


def test_switched_off_runs_numpy(monkeypatch):
    monkeypatch.setenv(kernels.ENV_SWITCH, "0")
    assert not kernels.compiled()
    with pytest.raises(RuntimeError):
        kernels.hypothesis_weights(*_lines(np.random.default_rng(0), 10, 3), 0.05, 0.85,
                                   use_numba=True)


@needs_numba
def test_detection_is_the_same_without_numba(office, monkeypatch):
    """The office sample's windows and labels, compiled and with ``GLASSCORE_NUMBA=0``."""
    scan, s = office
    params = glasscore.get_preset("physics")

    def run():
        return glasscore.detect(scan.points, scanner=s, params=params, intensity=scan.intensity,
                                return_number=scan.return_number)

    fast = run()
    monkeypatch.setenv(kernels.ENV_SWITCH, "0")
    slow = run()
    assert len(fast.windows) == len(slow.windows) >= 3
    for a, b in zip(fast.windows, slow.windows, strict=True):
        assert np.allclose(a.center, b.center, atol=1e-9) and a.kind == b.kind
    assert np.array_equal(fast.window_id, slow.window_id)
