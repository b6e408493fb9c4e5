"""Per-stage tests against oracles: projection, variance, rectangle test, PCA features."""

from __future__ import annotations

import numpy as np
import pytest

from glasscore.frustum import region_indices
from glasscore.images import to_uint8
from glasscore.params import DbscanParams, ImageParams, ScoreParams
from glasscore.projection import grid_shape, project
from glasscore.thesis.candidates import corner_angles_deg, is_rectangle
from glasscore.thesis.clusters import dbscan_labels
from glasscore.thesis.scoring import cluster_score, features_from_eigen, pca


def test_thesis_grid_is_1800_by_3600():
    assert grid_shape(0.1) == (1800, 3600)


def test_bin_variance_equals_np_var_per_bin():
    rng = np.random.default_rng(1)
    pts = rng.normal(0, 5, size=(20000, 3)) + np.array([1e5, 4e5, 10.0])
    s = np.array([1e5, 4e5, 10.0]) + 0.3
    pr = project(pts, s, deg_per_px=2.0)
    rel = pts - s
    r = np.linalg.norm(rel, axis=1)
    flat = pr.pixel
    for pix in np.unique(flat)[:200]:
        sel = flat == pix
        expect = np.var(r[sel]) if sel.sum() >= 2 else 0.0
        got = pr.variance.ravel()[pix]
        assert got == pytest.approx(expect, rel=1e-4, abs=1e-9)
        assert pr.count.ravel()[pix] == sel.sum()


@pytest.mark.parametrize(("az", "el", "row", "col"), [
    (0.0, 0.0, 900, 1800), (90.05, 45.05, 449, 2700), (-179.95, -89.95, 1799, 0),
    (179.95, 10.05, 799, 3599), (-90.05, -30.05, 1200, 899),
], ids=["ahead", "left-up", "bottom-corner", "seam", "right-down"])
def test_point_lands_in_expected_pixel(az, el, row, col):
    s = np.array([10.0, -5.0, 2.0])
    a, e = np.radians(az), np.radians(el)
    p = s + 7.0 * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    pr = project(p[None, :], s, deg_per_px=0.1)
    assert divmod(int(pr.pixel[0]), pr.width) == (row, col)


def test_direction_behind_scanner_uses_atan2():
    # eq. 4.3 with atan(y/x) would put (-1, -1) and (1, 1) in the same column.
    s = np.zeros(3)
    pr = project(np.array([[1.0, 1.0, 0.0], [-1.0, -1.0, 0.0]]), s, deg_per_px=1.0)
    cols = pr.pixel % pr.width
    assert cols[0] == 225 and cols[1] == 45


def test_uint8_scaling_keeps_empty_bins_black_and_max_white():
    v = np.array([[0.0, 0.01, 100.0]])
    u = to_uint8(v, params=ImageParams())
    assert u[0, 0] == 0 and u[0, 2] == 255 and 0 < u[0, 1] < 255


def test_rectangle_accepted_and_rhombus_rejected():
    rect = np.array([[0, 0], [40, 0], [40, 20], [0, 20]])
    ok, _ = is_rectangle(rect, margin_deg=30)
    assert ok
    assert corner_angles_deg(rect) == pytest.approx([90, 90, 90, 90])
    a = np.radians(50)
    rhombus = np.array([[0, 0], [30, 0], [30 + 30 * np.cos(a), 30 * np.sin(a)],
                        [30 * np.cos(a), 30 * np.sin(a)]])
    ang = corner_angles_deg(rhombus)
    assert sorted(np.round(ang)) == [50, 50, 130, 130]
    ok, reason = is_rectangle(rhombus, margin_deg=30)
    assert not ok and "outside 90 +- 30" in reason
    ok, reason = is_rectangle(rect[:3], margin_deg=30)
    assert not ok and "3 corners" in reason


def test_pca_features_match_eigh_oracle():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(500, 3)) * [3.0, 1.0, 0.2]
    _, vals, vecs = pca(pts)
    oracle = np.sort(np.linalg.eigvalsh(np.cov((pts - pts.mean(0)).T, bias=True)))[::-1]
    assert vals == pytest.approx(oracle)
    f = features_from_eigen(vals, vecs)
    l1, l2, l3 = oracle
    assert f["linearity"] == pytest.approx((l1 - l2) / l1)
    assert f["planarity"] == pytest.approx((l2 - l3) / l1)
    assert f["sphericity"] == pytest.approx(l3 / l1)
    assert f["change_of_curvature"] == pytest.approx(l3 / (l1 + l2 + l3))


@pytest.mark.parametrize(("shape", "expect"), [
    ("line", {"linearity": 1.0, "planarity": 0.0, "sphericity": 0.0}),
    ("vertical_plane", {"linearity": 0.0, "planarity": 1.0, "sphericity": 0.0,
                        "verticality": 0.0}),
    ("floor", {"planarity": 1.0, "verticality": 1.0}),
    ("ball", {"linearity": 0.0, "planarity": 0.0, "sphericity": 1.0}),
])
def test_pca_features_known_values(shape, expect):
    rng = np.random.default_rng(4)
    n = 20000
    if shape == "line":
        pts = np.column_stack([rng.uniform(-5, 5, n), np.zeros(n), np.zeros(n)])
    elif shape == "vertical_plane":
        pts = np.column_stack([np.zeros(n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)])
    elif shape == "floor":
        pts = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), np.zeros(n)])
    else:
        v = rng.normal(size=(n, 3))
        pts = v / np.linalg.norm(v, axis=1, keepdims=True)
    _, vals, vecs = pca(pts)
    f = features_from_eigen(vals, vecs)
    for key, value in expect.items():
        assert f[key] == pytest.approx(value, abs=0.05), key


def test_score_prefers_window_like_cluster():
    window = {"linearity": 0.5, "planarity": 0.5, "sphericity": 0.0, "verticality": 0.0,
              "change_of_curvature": 0.0}
    floor = dict(window, verticality=1.0)
    assert cluster_score(window, params=ScoreParams()) == pytest.approx(0.85)
    assert cluster_score(floor, params=ScoreParams()) < cluster_score(window, params=ScoreParams())


def test_voxel_dbscan_agrees_with_exact_on_separated_blobs():
    rng = np.random.default_rng(5)
    a = rng.uniform(0, 1, size=(3000, 3))
    b = rng.uniform(0, 1, size=(3000, 3)) + [5, 0, 0]
    c = rng.uniform(0, 0.1, size=(50, 3)) + [10, 0, 0]  # too small: noise
    pts = np.vstack([a, b, c])
    exact = dbscan_labels(pts, params=DbscanParams(eps_m=0.5, min_samples=200, voxel_m=0.0))
    vox = dbscan_labels(pts, params=DbscanParams(eps_m=0.5, min_samples=200, voxel_m=0.1))
    for lab in (exact, vox):
        assert len(set(lab[:3000])) == 1 and len(set(lab[3000:6000])) == 1
        assert lab[0] != lab[3000] and np.all(lab[6000:] == -1)


def test_region_indices_equal_bruteforce():
    rng = np.random.default_rng(6)
    pixel = rng.integers(-1, 50 * 80, size=5000).astype(np.int32)
    boxes = [(10, 5, 20, 9), (15, 7, 30, 30), (0, 0, 0, 0)]
    got = region_indices(pixel, boxes, height=50, width=80)
    for (c0, r0, c1, r1), idx in zip(boxes, got, strict=True):
        rows, cols = pixel // 80, pixel % 80
        want = np.flatnonzero((pixel >= 0) & (rows >= r0) & (rows <= r1)
                              & (cols >= c0) & (cols <= c1))
        assert np.array_equal(np.sort(idx), want)


@pytest.mark.parametrize(("pane_depth", "noise"), [(0.0, 0.002), (0.13, 0.002), (0.0, 0.025),
                                                   (0.15, 0.03)])
def test_pane_layer_keeps_the_panes_returns_only(pane_depth, noise):
    """A window 4 m before the scanner: its pane ``pane_depth`` behind the wall's plane
    (a shop window's recess) with the scan's range noise, the wall around it, a frame
    0.08 m before the glass, a reflection layer and the room close behind. Only the
    pane's returns are its glass."""
    from glasscore.geometry import in_rectangle_slab, pane_layer, rectangle_from_points

    rng = np.random.default_rng(7)

    def layer(n, depth, u_half, v_half, sd):
        u, v = rng.uniform(-u_half, u_half, n), rng.uniform(-v_half, v_half, n)
        return np.column_stack([-4.0 - depth + rng.normal(0, sd, n), u, 1.0 + v])

    pane = layer(600, pane_depth, 0.6, 0.8, noise)
    wall = layer(2000, 0.0, 0.75, 0.95, noise)
    wall = wall[(np.abs(wall[:, 1]) > 0.6) | (np.abs(wall[:, 2] - 1.0) > 0.8)]  # the margin
    frame = layer(80, pane_depth - 0.08, 0.6, 0.8, noise)
    frame = frame[np.abs(frame[:, 1]) > 0.55]
    ghosts = layer(150, pane_depth + 0.2, 0.6, 0.8, noise)
    pts = np.concatenate([pane, wall, frame, ghosts])
    truth = np.zeros(len(pts), dtype=bool)
    truth[:len(pane)] = True
    rect = rectangle_from_points(pane * [0, 1, 1] + [-4.0, 0, 0],
                                 plane_point=np.array([-4.0, 0.0, 1.0]),
                                 plane_normal=np.array([1.0, 0.0, 0.0]))
    slab = in_rectangle_slab(pts, rect, grow_m=0.15, slab_m=0.25)
    assert slab[truth].all() and slab[~truth].sum() > 300  # the slab holds them all
    on = np.zeros(len(pts), dtype=bool)
    on[np.flatnonzero(slab)] = pane_layer(pts[slab], rect, tol=0.04, slab_m=0.25)
    assert on[truth].mean() > 0.97
    n_wall = len(wall)
    in_wall = np.zeros(len(pts), dtype=bool)
    in_wall[len(pane):len(pane) + n_wall] = True
    others = ~truth & ~in_wall  # the frame, the reflections and the room behind
    assert np.count_nonzero(on & others) < 0.05 * np.count_nonzero(others)
    if pane_depth > 0:  # a recessed pane: the wall around it is not its glass either
        assert np.count_nonzero(on & in_wall) < 0.05 * n_wall
    # (a pane in the wall's own plane shares it with the wall: the margin, where the
    # rectangle may have fallen short of the pane, keeps the points on that plane)
