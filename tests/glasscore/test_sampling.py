"""The area a return stands for is measured on the scan, not assumed from a pattern.

The wall search weighs each return by the surface it covers: range squared times the
solid angle of its bin shared among the bin's returns
(:func:`glasscore.physics.method.return_solid_angle`). The same wall, sampled by a
terrestrial scanner at 0.1 and 0.2 degrees, by a 64-ring head with unevenly spaced
rings, and thinned to 5 cm, gives the same area.
"""

from __future__ import annotations

import numpy as np
import pytest

from glasscore import get_preset
from glasscore.physics.method import return_solid_angle
from glasscore.pipeline import project_for

#: The wall: 6 m wide, 2 m high, 5 m in front of the sensor, within every pattern's
#: field of view (so each sees all of it).
WALL_M2 = 12.0


def _wall_hits(az_deg: np.ndarray, el_deg: np.ndarray) -> np.ndarray:
    a, e = np.radians(az_deg), np.radians(el_deg)
    d = np.column_stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    d = d[d[:, 1] > 1e-6]
    p = d * (5.0 / d[:, 1])[:, None]
    return p[(np.abs(p[:, 0]) <= 3.0) & (np.abs(p[:, 2]) <= 1.0)]


def _raster(step: float) -> tuple[np.ndarray, np.ndarray]:
    az, el = np.meshgrid(np.arange(-180, 180, step), np.arange(-60, 60, step))
    return az.ravel(), el.ravel()


def _ring64() -> tuple[np.ndarray, np.ndarray]:
    """64 rings spaced as a real 64-ring head's are, unevenly: 0.9 degrees below, 0.45
    around the horizon, 0.7 above (Hesai Pandar64-like), 0.6-degree azimuth steps."""
    el = np.concatenate([np.linspace(-25, -8, 20), np.linspace(-7.5, 7.5, 34),
                         np.linspace(8.5, 15, 10)])
    az, e = np.meshgrid(np.arange(-180, 180, 0.6), el)
    return az.ravel(), e.ravel()


def _thinned(pts: np.ndarray, voxel_m: float) -> np.ndarray:
    _, first = np.unique(np.floor(pts / voxel_m).astype(np.int64), axis=0, return_index=True)
    return pts[np.sort(first)]


def _area(pts: np.ndarray) -> float:
    proj = project_for(pts, np.zeros(3), get_preset("physics"))
    ok = proj.pixel >= 0
    p = pts[ok]
    r = np.linalg.norm(p, axis=1)
    return float(np.sum(r ** 2 * return_solid_angle(proj, proj.pixel[ok]) / (p[:, 1] / r)))


@pytest.mark.parametrize("pattern", ["tls-0.1", "tls-0.2", "ring64", "tls-0.1-thinned-5cm"])
def test_the_same_wall_has_the_same_area_whatever_samples_it(pattern: str):
    if pattern == "ring64":
        pts = _wall_hits(*_ring64())
    else:
        pts = _wall_hits(*_raster(0.1 if pattern.startswith("tls-0.1") else 0.2))
        if pattern.endswith("thinned-5cm"):
            pts = _thinned(pts, 0.05)
    assert _area(pts) == pytest.approx(WALL_M2, rel=0.10)


def test_a_pane_with_returns_behind_it_keeps_its_area():
    """A dual-return ring lidar at glass: every ray returns from the pane and half the
    rays again from behind it (a reflection, the room seen through; the measured glass
    wall has a reflection on a third to a half of its rays). Shared among the bins'
    first returns, the pane's area stays the wall's; shared among all of a bin's
    returns, it came out a third too small."""
    from glasscore.physics.walls import sample_surfaces

    rng = np.random.default_rng(2)
    pane = _wall_hits(*_ring64())
    half = rng.random(len(pane)) < 0.5
    behind = pane[half] * (1.0 + rng.uniform(0.3, 2.0, half.sum()))[:, None]
    pts = np.concatenate([pane, behind])
    first = np.arange(len(pts)) < len(pane)
    proj = project_for(pts, np.zeros(3), get_preset("physics"))
    rows = np.flatnonzero(proj.pixel[:len(pane)] >= 0)
    p = pts[rows]
    r = np.linalg.norm(p, axis=1)
    surf = sample_surfaces(pts, np.zeros(3), proj, proj.pixel[rows], first=first)
    area = np.sum(r ** 2 * return_solid_angle(proj, proj.pixel[rows],
                                              counts=surf.first_count) / (p[:, 1] / r))
    every = np.sum(r ** 2 * return_solid_angle(proj, proj.pixel[rows]) / (p[:, 1] / r))
    assert area == pytest.approx(WALL_M2, rel=0.10)
    assert every < 0.8 * WALL_M2
