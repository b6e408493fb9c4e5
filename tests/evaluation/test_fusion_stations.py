"""Two simulated stations in one office: every pane found once, seen from both."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import glasscore
from glasscore.evaluation.simulate.scan import simulate_scan
from glasscore.evaluation.simulate.scenes import build_scene


@pytest.mark.slow
def test_two_stations_give_each_pane_once_seen_from_both():
    scene = build_scene("office", seed=1)
    per_scan = []
    for i, shift in enumerate(([0.0, 0.0, 0.0], [1.5, -0.5, 0.0])):
        station = np.asarray(scene.scanner, dtype=float) + shift
        scan = simulate_scan(dataclasses.replace(scene, scanner=tuple(station)), step_deg=0.3,
                             physics="real-glass-tls", seed=i)
        result = glasscore.detect(scan.points, scanner=station, intensity=scan.intensity)
        per_scan.append((i, result.windows))
    fused = glasscore.fuse_windows(per_scan)
    glass = [f for f in fused if f.window.kind == "glass"]
    panes = [np.asarray(p.center) for p in scene.panes if p.kind != "mirror"]
    assert len(panes) == 4
    for centre in panes:  # each pane is one fused window, and both stations saw it
        # (the panes sit in the reveal, a little behind the wall's face where the
        # windows are reported: compare along the wall, x and z, and the depth apart)
        near = [f for f in glass if np.linalg.norm((f.window.center - centre)[[0, 2]]) < 0.15
                and abs(f.window.center[1] - centre[1]) < 0.3]
        assert len(near) == 1, centre
        assert near[0].seen_from == (0, 1)
    assert len(glass) == len(panes)
