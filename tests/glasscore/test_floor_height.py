"""The floor the passage rule measures from is the room's, not the ground outside."""

from __future__ import annotations

import numpy as np

import glasscore
from glasscore.evaluation.simulate import build_scene, simulate_scan
from glasscore.params import get_preset


def test_the_ground_outside_an_upper_floors_windows_does_not_lower_the_floor():
    """A survey scanner sees the ground below an upper-floor apartment through its
    windows. With the floor taken from every point, it came out a metre too low, the
    passages (reaching the floor) stood a metre above it, and two became glass."""
    scene = build_scene("apartment", seed=3)
    scan = simulate_scan(scene, step_deg=0.4, physics="real-glass-tls", seed=1)
    res = glasscore.detect(scan.points, scanner=np.asarray(scene.scanner_world),
                           params=get_preset("physics"), intensity=scan.intensity)
    passages = [o.center for o in scene.openings]
    assert passages
    for centre in passages:
        near = [w for w in res.windows
                if np.linalg.norm(np.asarray(w.center) - scene.to_world(np.asarray([centre]))[0])
                < 0.5]
        assert near, f"the passage at {centre} was not found"
        assert all(w.kind == "opening" for w in near)
        assert all(w.features["floor_gap_m"] < 0.35 for w in near)
