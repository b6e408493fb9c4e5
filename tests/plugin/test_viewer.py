"""Tests of the PyVista viewer (``glasscore view``), on a hand-built output folder."""

from __future__ import annotations

import argparse
import colorsys
import ctypes.util
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import laspy
import numpy as np
import pytest

from glasscore.viewer import register_command
from glasscore.viewer.data import (
    label_by_panes,
    load_cloud,
    pixel_to_direction,
    points_to_pixel,
    read_detection,
    read_truth,
)

REPO = Path(__file__).resolve().parents[2]
SCANNER = np.array([500_000.0, 5_400_000.0, 100.0])  # national-grid-like coordinates
DEG = 0.5
WIDTH, HEIGHT = int(360 / DEG), int(180 / DEG)
# bottom-left, bottom-right, top-right, top-left as seen from the scanner (looking +x)
PANE = np.array([[5.0, 1.0, 0.0], [5.0, -1.0, 0.0], [5.0, -1.0, 1.5], [5.0, 1.0, 1.5]])


def _at(x: float, y: float, z: float) -> np.ndarray:
    """Input coordinates of a point given relative to the scanner."""
    return SCANNER + np.array([x, y, z])


def _pixel(local: np.ndarray) -> np.ndarray:
    """The grid's pixel formula (docs/output-contract.md), written out independently of the
    viewer (oracle)."""
    d = np.atleast_2d(local)
    az = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    el = np.degrees(np.arcsin(d[:, 2] / np.linalg.norm(d, axis=1)))
    return np.column_stack([(az + 180) / DEG - 0.5, (90 - el) / DEG - 0.5])


def _grid(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid(a, b, indexing="ij")
    return u.ravel(), v.ravel()


def _scene_points(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Local points (relative to the scanner) and their window ids."""
    y, z = _grid(np.arange(-4, 4.001, 0.05), np.arange(-1.5, 2.501, 0.05))
    hole = (np.abs(y) < 1.0) & (z > 0.0) & (z < 1.5)
    wall = np.column_stack([np.full(len(y), 5.0), y, z])[~hole]
    py, pz = _grid(np.arange(-0.95, 0.951, 0.05), np.arange(0.05, 1.451, 0.05))
    keep = rng.random(len(py)) < 0.5
    pane = np.column_stack([5.0 + rng.normal(0, 0.005, len(py)), py, pz])[keep]
    by, bz = _grid(np.arange(-3, 3.001, 0.1), np.arange(-1.5, 3.001, 0.1))
    behind = np.column_stack([np.full(len(by), 9.0), by, bz])
    fx, fy = _grid(np.arange(0.5, 5.0, 0.1), np.arange(-4, 4.001, 0.1))
    floor = np.column_stack([fx, fy, np.full(len(fx), -1.5)])
    pts = np.concatenate([wall, pane, behind, floor])
    wid = np.zeros(len(pts), dtype=np.int32)
    wid[len(wall):len(wall) + len(pane)] = 1
    return pts, wid


def _write_las(path: Path, points: np.ndarray, wid: np.ndarray) -> None:
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.add_extra_dims([laspy.ExtraBytesParams("glass_window_id", np.int32),
                           laspy.ExtraBytesParams("glass_score", np.float32),
                           laspy.ExtraBytesParams("glass_candidate_id", np.int32)])
    header.offsets = points.min(axis=0)
    header.scales = np.array([0.001, 0.001, 0.001])
    las = laspy.LasData(header)
    las.x, las.y, las.z = points[:, 0], points[:, 1], points[:, 2]
    las.glass_window_id = wid
    las.glass_score = np.where(wid > 0, 0.87, 0.0).astype(np.float32)
    las.glass_candidate_id = wid
    las.write(path)


def _write_ply(path: Path, points: np.ndarray, wid: np.ndarray) -> None:
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(points)}\n"
              "property double x\nproperty double y\nproperty double z\n"
              "property int scalar_glass_window_id\nend_header\n").encode()
    rec = np.empty(len(points), dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8"),
                                       ("w", "<i4")])
    rec["x"], rec["y"], rec["z"], rec["w"] = points[:, 0], points[:, 1], points[:, 2], wid
    path.write_bytes(header + rec.tobytes())


def make_out_dir(root: Path, *, cloud: str = "las", images: bool = True) -> Path:
    """A folder shaped like ``glasscore detect --out`` output, with one window."""
    rng = np.random.default_rng(6)
    out = root / "out"
    (out / "images").mkdir(parents=True)
    local, wid = _scene_points(rng)
    points = local + SCANNER
    if cloud == "las":
        _write_las(out / "scene_glass.las", points, wid)
    elif cloud == "ply":
        _write_ply(out / "scene_glass.ply", points, wid)

    corners_px = _pixel(PANE)
    c0, r0 = (int(v) for v in np.floor(corners_px.min(axis=0)))
    c1, r1 = (int(v) for v in np.ceil(corners_px.max(axis=0)))
    rejected = [c0 + 60, r0 - 30, c0 + 75, r0 - 10]
    doc = {
        "format": "glasscore.windows/1", "source": "scene.laz",
        "scanner": SCANNER.tolist(), "preset": "thesis", "params": {}, "timings_s": {},
        "image": {"width": WIDTH, "height": HEIGHT, "deg_per_px": DEG},
        "candidates": [
            {"id": 1, "accepted": True, "polygon_px": np.rint(corners_px).astype(int).tolist(),
             "bbox_px": [int(c0), int(r0), int(c1), int(r1)],
             "corner_angles_deg": [90.0] * 4, "reason": ""},
            {"id": 2, "accepted": False,
             "polygon_px": [[rejected[0], rejected[1]], [rejected[2], rejected[1]],
                            [rejected[2], rejected[3]], [rejected[0], rejected[3]]],
             "bbox_px": rejected, "corner_angles_deg": [60.0, 120.0, 60.0, 120.0],
             "reason": "corner angles outside 90 +- 15 deg"},
        ],
        "windows": [{"id": 1, "candidate_id": 1, "score": 0.87, "kind": "glass",
                     "corners": (PANE + SCANNER).tolist(),
                     "center": (PANE.mean(axis=0) + SCANNER).tolist(),
                     "normal": [-1.0, 0.0, 0.0], "width_m": 2.0, "height_m": 1.5,
                     "n_points": int((wid > 0).sum()), "features": {"planarity": 0.9}}],
    }
    (out / "windows.json").write_text(json.dumps(doc, indent=1))

    if images:
        var = rng.integers(0, 60, size=(HEIGHT, WIDTH), dtype=np.uint8)
        var[r0:r1 + 1, c0:c1 + 1] = 220
        edges = np.zeros_like(var)
        cv2.rectangle(edges, (int(c0), int(r0)), (int(c1), int(r1)), 255, 1)
        contours = np.zeros((HEIGHT, WIDTH, 3), dtype=np.uint8)
        cv2.rectangle(contours, (int(c0), int(r0)), (int(c1), int(r1)), (0, 255, 0), 1)
        cv2.rectangle(contours, tuple(rejected[:2]), tuple(rejected[2:]), (0, 255, 255), 1)
        for name, img in [("variance", var), ("clahe", cv2.equalizeHist(var)),
                          ("edges", edges), ("contours", contours)]:
            cv2.imwrite(str(out / "images" / f"{name}.png"), img)

    truth = root / "scene" / "truth"
    truth.mkdir(parents=True)
    grown = PANE + np.array([[0, 0.05, -0.05], [0, -0.05, -0.05], [0, -0.05, 0.05],
                             [0, 0.05, 0.05]])
    (truth / "regions.json").write_text(json.dumps({
        "format": "glasscore.regions/1", "scene": "scene",
        "regions": [{"id": 1, "file": "region_001.las", "kind": "window",
                     "corners": (grown + SCANNER).tolist(),
                     "center": (grown.mean(axis=0) + SCANNER).tolist(),
                     "normal": [-1.0, 0.0, 0.0], "width_m": 2.1, "height_m": 1.6}],
        "openings": [{"id": 2, "kind": "opening",
                      "corners": (PANE + np.array([0.0, -2.5, 0.0]) + SCANNER).tolist()}],
    }))
    return out


@pytest.fixture
def out_dir(tmp_path: Path) -> Path:
    return make_out_dir(tmp_path)


def view(argv: list[str]) -> int:
    """Run ``glasscore view ARGV`` through the entry-point hook, as the CLI does."""
    parser = argparse.ArgumentParser(prog="glasscore")
    register_command(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["view", *argv])
    return args.func(args)


def _hash_tree(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _hue_chroma(rgb: np.ndarray) -> tuple[float, float]:
    """Hue (degrees) and chroma (max - min channel, 0..1) of an RGB colour (0..255)."""
    c = np.asarray(rgb, dtype=float) / 255.0
    h, _, _ = colorsys.rgb_to_hls(*c)
    return 360.0 * h, float(c.max() - c.min())


def _share_of_hue(img: np.ndarray, col: float, row: float, hue: float, half: int = 4) -> float:
    """Share of pixels around (col, row) that are coloured (chroma > 0.15) with ``hue``."""
    c, r = round(col), round(row)
    patch = img[r - half:r + half + 1, c - half:c + half + 1].reshape(-1, 3)
    hc = np.array([_hue_chroma(p) for p in patch])
    dh = np.abs((hc[:, 0] - hue + 180.0) % 360.0 - 180.0)
    return float(np.mean((hc[:, 1] > 0.15) & (dh < 20.0)))


def _patch(img: np.ndarray, col: float, row: float, half: int = 2) -> np.ndarray:
    c, r = round(col), round(row)
    return np.median(img[r - half:r + half + 1, c - half:c + half + 1].reshape(-1, 3), axis=0)


# --- pure geometry -----------------------------------------------------------------------

def test_pixel_formula_matches_design() -> None:
    d = pixel_to_direction(np.array([0.0, WIDTH / 2 - 0.5]), np.array([0.0, HEIGHT / 2 - 0.5]),
                           deg_per_px=DEG)
    az = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    el = np.degrees(np.arcsin(d[:, 2]))
    np.testing.assert_allclose(az, [-180 + 0.5 * DEG, 0.0], atol=1e-9)
    np.testing.assert_allclose(el, [90 - 0.5 * DEG, 0.0], atol=1e-9)
    rng = np.random.default_rng(1)
    px = rng.uniform([0, 1], [WIDTH - 1, HEIGHT - 2], size=(50, 2))
    dirs = pixel_to_direction(px[:, 0], px[:, 1], deg_per_px=DEG)
    back = points_to_pixel(SCANNER + 7.0 * dirs, scanner=SCANNER, deg_per_px=DEG)
    np.testing.assert_allclose(back, px, atol=1e-6)
    np.testing.assert_allclose(points_to_pixel(PANE + SCANNER, scanner=SCANNER, deg_per_px=DEG),
                               _pixel(PANE), atol=1e-9)


def test_label_by_panes_marks_pane_points_only(out_dir: Path) -> None:
    det = read_detection(out_dir)
    local, wid = _scene_points(np.random.default_rng(6))
    labels = label_by_panes(local + SCANNER, det.windows)
    np.testing.assert_array_equal(labels[wid > 0], 1)
    assert (labels[wid == 0] == 0).mean() > 0.98  # only wall points at the hole's rim


@pytest.mark.parametrize("cloud", ["las", "ply"])
def test_cloud_is_read_with_window_ids(tmp_path: Path, cloud: str) -> None:
    out = make_out_dir(tmp_path, cloud=cloud)
    det = read_detection(out)
    loaded = load_cloud(next(out.glob("scene_glass.*")), detection=det)
    _, wid = _scene_points(np.random.default_rng(6))
    np.testing.assert_array_equal(loaded.window_id, wid)
    assert loaded.points[:, 0].min() > SCANNER[0]  # input coordinates kept
    assert not loaded.subsampled and loaded.notes == []


def test_large_cloud_is_subsampled_uniformly_and_says_so(out_dir: Path) -> None:
    det = read_detection(out_dir)
    a = load_cloud(out_dir / "scene_glass.las", detection=det, max_points=2000, seed=3)
    b = load_cloud(out_dir / "scene_glass.las", detection=det, max_points=2000, seed=3)
    assert len(a.points) == 2000 and a.subsampled and a.n_total > 10_000
    np.testing.assert_array_equal(a.points, b.points)
    assert any("subsample of 2,000" in note for note in a.notes)
    share = (a.window_id > 0).mean()
    full = load_cloud(out_dir / "scene_glass.las", detection=det)
    assert abs(share - (full.window_id > 0).mean()) < 0.03  # uniform, not biased


def test_pulses_without_a_return_are_not_drawn(out_dir: Path) -> None:
    """A ring lidar's frame holds rows for pulses that returned nothing: NaN in a PCD,
    and in the labelled LAS glasscore writes at the header's offset, flagged withheld.
    Drawn, they would pile up at one far corner of the scene."""
    from glasscore.io import write_las

    det = read_detection(out_dir)
    local, wid = _scene_points(np.random.default_rng(6))
    points = local + SCANNER
    points[::7] = np.nan
    path = out_dir / "scene_glass.las"
    path.unlink()
    write_las(path, points, extra={"glass_window_id": wid})
    cloud = load_cloud(path, detection=det)
    finite = np.isfinite(points).all(axis=1)
    assert len(cloud.points) == cloud.n_total == int(finite.sum())
    np.testing.assert_allclose(cloud.points, points[finite], atol=1e-3)
    np.testing.assert_array_equal(cloud.window_id, wid[finite])
    assert not cloud.subsampled
    assert any("without coordinates (no return)" in note for note in cloud.notes)


# --- 3D scene, rendered off screen --------------------------------------------------------

pytest.importorskip("pyvista")


def _scene(out: Path, **kwargs):  # -> glasscore.viewer.scene.Scene
    from glasscore.viewer.scene import build_scene

    det = read_detection(out)
    cloud = load_cloud(out / "scene_glass.las", detection=det)
    truth = read_truth(out.parent / "scene")
    return build_scene(det, cloud, truth=truth, off_screen=True, size=(640, 400), **kwargs)


@pytest.mark.parametrize("camera", ["iso", "top", "scanner"])
def test_screenshot_has_size_and_content(out_dir: Path, tmp_path: Path, camera: str) -> None:
    png = tmp_path / f"{camera}.png"
    assert view([str(out_dir), "--screenshot", str(png), "--camera", camera,
                 "--size", "480", "320", "--truth", str(out_dir.parent / "scene"),
                 "--frustums"]) == 0
    img = cv2.imread(str(png))
    assert img.shape == (320, 480, 3)
    assert float(img.std()) > 10.0


@pytest.mark.parametrize(
    ("camera", "hidden"),
    [(dict(camera="scanner"), ()),
     (dict(camera="scanner"), ("cloud",)),
     (dict(camera="scanner"), ("panes", "labels")),
     (dict(position=_at(-1.0, 3.0, 2.0), focal_point=_at(5.0, -1.8, 0.0)), ()),
     (dict(position=_at(-1.0, 3.0, 2.0), focal_point=_at(5.0, -1.8, 0.0)),
      ("cloud",))],
    ids=["scanner", "scanner-panes-only", "scanner-points-only", "explicit", "explicit-panes-only"])
def test_pane_colour_at_projected_window_centre(out_dir: Path, camera: dict,
                                                hidden: tuple[str, ...]) -> None:
    from glasscore.viewer.scene import kind_colour, screenshot, set_camera, world_to_pixel

    scene = _scene(out_dir, show={name: False for name in hidden})
    try:
        set_camera(scene, **camera)
        img = screenshot(scene)
        assert img.shape == (400, 640, 3)
        det = scene.detection
        (col, row), = world_to_pixel(scene, det.windows[0].center[None])
        assert 5 < col < 635 and 5 < row < 395
        if "position" in camera:  # off-centre on purpose: the projection is really tested
            assert abs(col - 320) > 60 and abs(row - 200) > 30
        want_hue, _ = _hue_chroma(np.array(kind_colour("glass")) * 255)  # its kind's colour
        share = _share_of_hue(img, col, row, want_hue)
        # a pane covers the whole patch; sparse window points (panes hidden) only part of it
        need = 0.08 if "panes" in hidden else 0.8
        assert share >= need, f"{share:.0%} of pixels at the window centre in its colour"
        if not hidden:  # a wall point far from the pane is grey
            (wc, wr), = world_to_pixel(scene, (_at(5.0, -3.0, -1.0))[None])
            assert _hue_chroma(_patch(img, wc, wr))[1] < 0.06
    finally:
        scene.plotter.close()


def test_room_camera_faces_the_glass_and_shows_it(out_dir: Path) -> None:
    from glasscore.viewer.scene import kind_colour, screenshot, set_camera, world_to_pixel

    scene = _scene(out_dir, camera="room")
    try:
        room = scene.room
        assert room is not None
        np.testing.assert_allclose(room.direction, [1.0, 0.0, 0.0], atol=1e-9)
        assert room.position[0] < 0  # behind the scanner, looking past it at the pane
        set_camera(scene, camera="room")
        img = screenshot(scene)
        (col, row), = world_to_pixel(scene, scene.detection.windows[0].center[None])
        assert 5 < col < 635 and 5 < row < 395
        want_hue, _ = _hue_chroma(np.array(kind_colour("glass")) * 255)
        assert _share_of_hue(img, col, row, want_hue) >= 0.8
    finally:
        scene.plotter.close()


def test_room_view_cuts_away_what_stands_between_the_camera_and_the_windows(
        out_dir: Path) -> None:
    from glasscore.viewer.framing import CEILING_CLEARANCE_M, room_view

    det = read_detection(out_dir)
    local = np.array([[5.0, 0.0, 0.5],    # the wall around the pane: kept
                      [3.0, 2.0, -1.5],   # the floor in front: kept
                      [-2.0, 0.0, 0.5],   # the wall behind the scanner: cut
                      [2.0, 0.0, 1.5 + CEILING_CLEARANCE_M + 0.5]])  # the ceiling: cut
    view = room_view(det, origin=det.scanner)
    assert view.keep(local).tolist() == [True, True, False, False]


def test_legend_lists_only_what_is_drawn(out_dir: Path) -> None:
    scene = _scene(out_dir, camera="scanner")
    try:
        texts = [t for t, _ in scene.legend_entries()]
        assert "glass (1): pane and its points" in texts
        assert "candidate frustums" not in texts  # hidden at start
        assert "scanner" not in texts  # the camera stands in it
        assert "truth rectangles" in texts
        scene.toggle("frustums")
        assert "candidate frustums" in [t for t, _ in scene.legend_entries()]
        scene.toggle("panes")
        assert not any(t.startswith("glass") for t, _ in scene.legend_entries())
    finally:
        scene.plotter.close()
    scene = _scene(out_dir, camera="iso")
    try:
        assert "scanner" in [t for t, _ in scene.legend_entries()]
    finally:
        scene.plotter.close()


def test_gallery_shows_each_window_and_what_lies_behind_it(out_dir: Path,
                                                          tmp_path: Path) -> None:
    from glasscore.viewer.gallery import caption, close_up_points
    from glasscore.viewer.scene import BEHIND_COLOUR

    gallery = tmp_path / "gallery"
    assert view([str(out_dir), "--gallery", str(gallery)]) == 0
    assert sorted(p.name for p in gallery.iterdir()) == ["window_001.png"]
    img = cv2.imread(str(gallery / "window_001.png"))
    assert img.shape == (900, 1200, 3) and float(img.std()) > 10.0
    det = read_detection(out_dir)
    cloud = load_cloud(out_dir / "scene_glass.las", detection=det)
    w = det.windows[0]
    idx, colours = close_up_points(w, cloud.points, cloud.window_id, scanner=det.scanner)
    local = cloud.points[idx] - det.scanner
    behind = np.all(colours == np.round(np.array(BEHIND_COLOUR) * 255), axis=1)
    # the far wall at x = 9 shows through the pane, within the pane's cone from the scanner
    assert behind.any() and np.allclose(local[behind, 0], 9.0)
    cone = np.abs(local[behind, 1]) <= 1.0 * 9.0 / 5.0 + 1e-6
    assert cone.all()
    assert (cloud.window_id[idx] == 1).sum() == (cloud.window_id == 1).sum()
    assert caption(w).startswith("window 1: glass, score 0.87, 2.00 x 1.50 m")


def test_keys_toggle_layers(out_dir: Path) -> None:
    from glasscore.viewer.scene import LAYER_KEYS

    scene = _scene(out_dir)
    try:
        assert scene.is_visible("cloud") and not scene.is_visible("frustums")
        assert scene.is_visible("truth") and scene.is_visible("panes")
        iren = scene.plotter.iren.interactor
        for layer, (key, _) in LAYER_KEYS.items():
            if not scene.layers[layer]:  # nothing to toggle (a one-scan run has no stations)
                continue
            before = scene.is_visible(layer)
            iren.SetKeySym(key)
            iren.InvokeEvent("KeyPressEvent")
            assert scene.is_visible(layer) is not before, layer
    finally:
        scene.plotter.close()


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run not installed")
def test_screenshot_under_xvfb(out_dir: Path, tmp_path: Path) -> None:
    png = tmp_path / "x.png"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop("VTK_DEFAULT_OPENGL_WINDOW", None)
    proc = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", sys.executable, "-m",
         "glasscore.viewer", str(out_dir), "--screenshot", str(png), "--size", "300", "200"],
        capture_output=True, text=True, env=env, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    img = cv2.imread(str(png))
    assert img.shape == (200, 300, 3) and float(img.std()) > 10.0


@pytest.mark.skipif(not sys.platform.startswith("linux") or ctypes.util.find_library("EGL")
                    is None, reason="needs Linux with libEGL (Mesa)")
def test_screenshot_without_display_uses_egl(out_dir: Path, tmp_path: Path) -> None:
    png = tmp_path / "egl.png"
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "VTK_DEFAULT_OPENGL_WINDOW")}
    proc = subprocess.run(
        [sys.executable, "-m", "glasscore.viewer", str(out_dir), "--screenshot", str(png),
         "--size", "300", "200"],
        capture_output=True, text=True, env={**env, "PYTHONPATH": str(REPO)}, timeout=120,
        check=False)
    assert proc.returncode == 0, proc.stderr
    assert "bad X server" not in proc.stderr  # went straight to EGL
    assert cv2.imread(str(png)).shape == (200, 300, 3)


# --- pipeline figure -----------------------------------------------------------------------

def test_pipeline_figure_has_four_panels(out_dir: Path, tmp_path: Path) -> None:
    from glasscore.viewer.pipeline import pipeline_figure, truth_pixel_outlines

    det = read_detection(out_dir)
    truth = read_truth(out_dir.parent / "scene" / "truth")
    fig = pipeline_figure(out_dir, det, truth=truth)
    assert len(fig.axes) == 4
    assert [a.get_title() for a in fig.axes][3].startswith("contours")
    outline = truth_pixel_outlines(truth, det)[0]
    c0, r0, c1, r1 = det.candidates[0].bbox_px
    assert len(outline) > 100  # sampled along the edges, not 4 corners
    lo, hi = np.nanmin(outline, axis=0), np.nanmax(outline, axis=0)
    np.testing.assert_allclose([*lo, *hi], [c0, r0, c1, r1], atol=2.5)

    png = tmp_path / "pipeline.png"
    assert view([str(out_dir), "--pipeline", str(png), "--truth",
                 str(out_dir.parent / "scene")]) == 0
    img = cv2.imread(str(png))
    assert img is not None and img.shape[1] > 1000


def test_physics_figure_shows_its_own_stages(out_dir: Path, tmp_path: Path) -> None:
    """For physics: the wall classes with a legend of all four, the openings outlined in
    the colour of their kind, and the evidence; not the thesis's variance/CLAHE/Canny."""
    from glasscore.viewer.pipeline import CLASS_LEGEND, pipeline_figure
    from glasscore.viewer.scene import kind_colour

    doc = json.loads((out_dir / "windows.json").read_text())
    doc["preset"] = "physics"
    doc["params"] = {"pipeline": {"method": "openings"}}
    doc["windows"][0]["features"] = {"pane_returns": 42.0, "fill": 0.9}
    (out_dir / "windows.json").write_text(json.dumps(doc))
    codes = np.ones((HEIGHT, WIDTH), np.uint8)
    c0, r0, c1, r1 = doc["candidates"][0]["bbox_px"]
    codes[r0:r1 + 1, c0:c1 + 1] = 2
    palette = np.array([[0, 0, 0], [90, 90, 90], [0, 160, 255], [140, 140, 0], [120, 40, 40]],
                       np.uint8)
    cv2.imwrite(str(out_dir / "images" / "classes.png"), palette[codes])
    det = read_detection(out_dir)
    assert det.method == "openings"
    fig = pipeline_figure(out_dir, det)
    classes_ax, table_ax = fig.axes
    assert "variance" not in " ".join(a.get_title() for a in fig.axes)
    legend = [t.get_text() for t in classes_ax.get_legend().get_texts()]
    assert [name for name, _ in CLASS_LEGEND] == legend[:4]
    assert "glass (outline)" in legend
    outline = [p for p in classes_ax.patches if p.get_edgecolor()[:3] == kind_colour("glass")]
    assert len(outline) == 1
    cells = [t.get_text() for t in table_ax.texts] + [
        c.get_text().get_text() for c in table_ax.tables[0].get_celld().values()]
    assert "W1" in cells and "42" in cells
    png = tmp_path / "physics.png"
    assert view([str(out_dir), "--pipeline", str(png)]) == 0
    assert cv2.imread(str(png)).shape[1] >= 1000


# --- contracts: read-only, lazy imports, clear errors ------------------------------------

def test_view_never_changes_out_dir(out_dir: Path, tmp_path: Path) -> None:
    before = _hash_tree(out_dir)
    shots = tmp_path / "shots"
    shots.mkdir()
    assert view([str(out_dir), "--screenshot", str(shots / "a.png"), "--pipeline",
                 str(shots / "p.png"), "--truth", str(out_dir.parent / "scene"),
                 "--frustums", "--crop", "--size", "200", "150"]) == 0
    assert view([str(out_dir), "--screenshot", str(shots / "b.png"), "--size", "200", "150",
                 "--scan", str(out_dir / "scene_glass.las"), "--max-points", "500"]) == 0
    assert _hash_tree(out_dir) == before
    assert sorted(p.name for p in shots.iterdir()) == ["a.png", "b.png", "p.png"]


def test_import_glasscore_does_not_import_viewer() -> None:
    code = ("import glasscore, sys; "
            "assert 'glasscore.viewer' not in sys.modules and 'pyvista' not in sys.modules; "
            "import glasscore.viewer; "
            "assert 'pyvista' not in sys.modules and 'matplotlib' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO,
                   env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=60)


def _break(out: Path, what: str) -> list[str]:
    args = [str(out), "--screenshot", str(out.parent / "s.png")]
    if what == "no-out-dir":
        return [str(out.parent / "nowhere"), *args[1:]]
    if what == "no-windows-json":
        (out / "windows.json").unlink()
    elif what == "bad-windows-json":
        (out / "windows.json").write_text("{not json")
    elif what == "no-cloud":
        (out / "scene_glass.las").unlink()
    elif what == "no-truth":
        args += ["--truth", str(out.parent / "no-truth")]
    elif what == "no-images":
        shutil.rmtree(out / "images")
        args = [str(out), "--pipeline", str(out.parent / "p.png")]
    elif what == "missing-scan":
        args += ["--scan", str(out.parent / "missing.laz")]
    elif what == "half-camera":
        args += ["--camera-position", "0", "0", "0"]
    elif what == "no-screenshot-folder":
        args = [str(out), "--screenshot", str(out.parent / "nofolder" / "s.png")]
    return args


@pytest.mark.parametrize("what", ["no-out-dir", "no-windows-json", "bad-windows-json",
                                  "no-cloud", "no-truth", "no-images", "missing-scan",
                                  "half-camera", "no-screenshot-folder"])
def test_missing_pieces_exit_2_with_one_line(out_dir: Path, what: str,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    before = _hash_tree(out_dir) if out_dir.exists() else {}
    assert view(_break(out_dir, what)) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    if what in ("no-truth", "missing-scan", "half-camera"):
        assert _hash_tree(out_dir) == before


def test_missing_pyvista_names_the_extra(out_dir: Path, tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "pyvista", None)
    assert view([str(out_dir), "--screenshot", str(tmp_path / "s.png")]) == 2
    err = capsys.readouterr().err
    assert "pip install glasscore[viewer]" in err and err.count("\n") == 1


def test_interactive_without_display_is_a_clear_error(out_dir: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert view([str(out_dir)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: no display") and "--screenshot" in err


def test_thesis_figure_counts_many_rejections_instead_of_writing_them_over_each_other(
        out_dir: Path) -> None:
    from glasscore.viewer.pipeline import MAX_REJECTION_LABELS, pipeline_figure

    doc = json.loads((out_dir / "windows.json").read_text())
    extra = MAX_REJECTION_LABELS + 8
    for k in range(extra):
        c = 40 + 3 * k
        doc["candidates"].append({"id": 10 + k, "accepted": False,
                                  "polygon_px": [[c, 100], [c + 2, 100], [c + 2, 104]],
                                  "bbox_px": [c, 100, c + 2, 104],
                                  "corner_angles_deg": [45.0, 45.0, 90.0],
                                  "reason": f"{3 + k % 2} corners after Douglas-Peucker, need 4"})
    (out_dir / "windows.json").write_text(json.dumps(doc))
    fig = pipeline_figure(out_dir, read_detection(out_dir))
    ax = fig.axes[3]
    texts = [t.get_text() for t in ax.texts]
    assert not any("Douglas-Peucker" in t and t.startswith("C") for t in texts)
    summary = next(t for t in texts if "rejected:" in t)
    assert f"{extra + 1} rejected" in summary and "N corners after Douglas-Peucker" in summary


def test_ifc_key_writes_windows_ifc_once_and_never_again(out_dir: Path) -> None:
    pytest.importorskip("ifcopenshell.geom")
    import ifcopenshell
    import ifcopenshell.geom

    from glasscore.viewer.export import IFC_KEY
    from tests.glasscore.ifc_models import validation_errors

    target = out_dir / "windows.ifc"
    before = _hash_tree(out_dir)
    scene = _scene(out_dir)
    try:
        iren = scene.plotter.iren.interactor
        iren.SetKeySym(IFC_KEY)
        iren.InvokeEvent("KeyPressEvent")
        assert target.is_file() and len(scene.messages) == 1
        assert str(target) in scene.messages[0]
        assert scene.messages[0].startswith("wrote ")
        written = target.read_bytes()
        iren.SetKeySym(IFC_KEY)
        iren.InvokeEvent("KeyPressEvent")
        assert target.read_bytes() == written
        assert len(scene.messages) == 2 and "already exists" in scene.messages[1]
    finally:
        scene.plotter.close()
    after = _hash_tree(out_dir)
    assert after.pop("windows.ifc") and after == before  # nothing else touched
    assert validation_errors(target) == []
    model = ifcopenshell.open(str(target))
    window, = model.by_type("IfcWindow")
    settings = ifcopenshell.geom.settings()
    settings.set(settings.USE_WORLD_COORDS, True)
    verts = np.asarray(ifcopenshell.geom.create_shape(settings, window).geometry.verts
                       ).reshape(-1, 3)
    dist = np.linalg.norm(verts[:, None, :] - (PANE + SCANNER)[None], axis=2)
    assert dist.min(axis=0).max() < 0.01


def test_ifc_key_without_ifcopenshell_says_so_and_writes_nothing(
        out_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from glasscore.viewer.export import IFC_KEY, write_windows_ifc

    for name in ("ifcopenshell", "ifcopenshell.api"):
        monkeypatch.setitem(sys.modules, name, None)
    outcome = write_windows_ifc(out_dir)
    assert outcome.status == "error" and "glasscore[ifc]" in outcome.message
    assert f"key {IFC_KEY}" in outcome.message and not (out_dir / "windows.ifc").exists()
