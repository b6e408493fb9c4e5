"""The range a mirror image is matched against (`evidence._range_at`): the surface's
range in the image's own direction, not its bin's mean."""

from __future__ import annotations

import numpy as np

from glasscore.physics.evidence import _range_at
from glasscore.projection import project


def _wall_seen_at_a_slant() -> np.ndarray:
    """A ring lidar's rays (0.6 degree steps, rings 1.6 degrees apart) on a wall 1 m
    behind it, y = -1, out to 8 m along it: 60-83 degrees of incidence."""
    az = np.radians(np.arange(-172.0, -97.0, 0.6))
    el = np.radians(np.arange(-20.0, 20.0, 1.6))
    A, E = np.meshgrid(az, el)
    d = np.column_stack([(np.cos(E) * np.cos(A)).ravel(), (np.cos(E) * np.sin(A)).ravel(),
                         np.sin(E).ravel()])
    t = -1.0 / d[:, 1]  # to y = -1
    return d * t[:, None]


def test_the_range_in_the_images_direction_is_interpolated_on_a_slanted_wall():
    pts = _wall_seen_at_a_slant()
    proj = project(pts, np.zeros(3), deg_per_px=1.2, deg_el=1.85, two_pass=False)
    first = np.where(proj.count.reshape(-1) > 0, proj.mean.reshape(-1), np.nan
                     ).astype(np.float32)
    rng = np.random.default_rng(1)
    # points on the same wall in directions between the rays, 2-6 m along it
    x = rng.uniform(-6.0, -2.0, 400)
    z = rng.uniform(-0.3, 0.3, 400)
    probe = np.column_stack([x, np.full(400, -1.0), z])
    exact = np.linalg.norm(probe, axis=1)
    at, _ = _range_at(probe, proj, first)
    ok = np.isfinite(at)
    assert ok.mean() > 0.8
    own = first[proj.pixel_of(np.degrees(np.arctan2(probe[:, 1], probe[:, 0])),
                              np.degrees(np.arcsin(probe[:, 2] / exact)))[0] * proj.width
                + proj.pixel_of(np.degrees(np.arctan2(probe[:, 1], probe[:, 0])),
                                np.degrees(np.arcsin(probe[:, 2] / exact)))[1]]
    # the bin's own mean is off by more than the matching tolerance (0.1 m + 1 %) for
    # many of them; the interpolated range for almost none
    tol = 0.1 + 0.01 * exact
    assert np.mean(np.abs(own - exact) > tol) > 0.15
    assert np.mean(np.abs(at[ok] - exact[ok]) > tol[ok]) < 0.05


def test_no_range_across_a_depth_jump():
    """Two walls, 2 m and 6 m away, meeting in one column: no range is made up between
    them."""
    az = np.radians(np.arange(-30.0, 30.0, 0.6))
    el = np.radians(np.arange(-10.0, 10.0, 1.6))
    A, E = np.meshgrid(az, el)
    d = np.column_stack([(np.cos(E) * np.cos(A)).ravel(), (np.cos(E) * np.sin(A)).ravel(),
                         np.sin(E).ravel()])
    r = np.where(d[:, 1] < 0, 2.0, 6.0)
    pts = d * r[:, None]
    proj = project(pts, np.zeros(3), deg_per_px=1.2, deg_el=1.85, two_pass=False)
    first = np.where(proj.count.reshape(-1) > 0, proj.mean.reshape(-1), np.nan
                     ).astype(np.float32)
    probe = np.array([[4.0, 0.01, 0.0], [4.0, -0.01, 0.0]])
    at, _ = _range_at(probe, proj, first)
    assert not np.isfinite(at).any()
