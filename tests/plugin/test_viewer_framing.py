"""The viewer frames the scan it is given: a room or a street, a multi-station run's
stations and a mobile run's path, on small hand-built output folders."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import laspy
import numpy as np
import pytest

from glasscore.viewer import register_command
from glasscore.viewer.data import load_cloud, read_detection
from glasscore.viewer.framing import classify_frame, facades

ORIGIN = np.array([400_000.0, 5_700_000.0, 50.0])  # national-grid-like coordinates
#: Facade A (y = 8 m, four windows) faces the sensor across the street; facade B (y = -6
#: m) has one. The street runs along x.
FACADE_A_Y, FACADE_B_Y = 8.0, -6.0
A_WINDOWS_X = (-3.0, -1.0, 1.0, 3.0)
B_WINDOW_X = 2.0


def _grid(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid(a, b, indexing="ij")
    return u.ravel(), v.ravel()


def _pane(x: float, y: float, normal_y: float) -> np.ndarray:
    """Corners (4, 3), local, of a 1.2 x 1.5 m window centred at x on the facade y."""
    z0, z1 = 0.5, 2.0
    return np.array([[x - 0.6, y, z0], [x + 0.6, y, z0], [x + 0.6, y, z1],
                     [x - 0.6, y, z1]])


def _street_points() -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Local points of a street frame, their window ids, and named parts."""
    gx, gy = _grid(np.arange(-40.0, 40.01, 0.5), np.arange(-6.0, 8.01, 0.5))
    ground = np.column_stack([gx, gy, np.full(gx.size, -1.8)])
    fx, fz = _grid(np.arange(-40.0, 40.01, 0.25), np.arange(-1.8, 10.01, 0.25))
    wall_a = np.column_stack([fx, np.full(fx.size, FACADE_A_Y), fz])
    wall_b = np.column_stack([fx, np.full(fx.size, FACADE_B_Y), fz])
    # the street goes on: returns down it, and a tower 150 m away
    far_x, far_z = _grid(np.arange(120.0, 180.0, 0.5), np.arange(-1.8, 30.0, 0.5))
    far = np.column_stack([far_x, np.full(far_x.size, 1.0), far_z])
    parts = {"ground": ground, "wall_a": wall_a, "wall_b": wall_b, "far": far}
    pts = np.concatenate(list(parts.values()))
    wid = np.zeros(len(pts), dtype=np.int32)
    panes = [_pane(x, FACADE_A_Y, -1.0) for x in A_WINDOWS_X] + [
        _pane(B_WINDOW_X, FACADE_B_Y, 1.0)]
    for k, corners in enumerate(panes, start=1):
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        on = np.all((pts >= lo - 1e-9) & (pts <= hi + 1e-9), axis=1)
        wid[on] = k
    return pts, wid, parts


def _write_las(path: Path, points: np.ndarray, wid: np.ndarray) -> None:
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.add_extra_dims([laspy.ExtraBytesParams("glass_window_id", np.int32)])
    header.offsets = points.min(axis=0)
    header.scales = np.array([0.001, 0.001, 0.001])
    las = laspy.LasData(header)
    las.x, las.y, las.z = points[:, 0], points[:, 1], points[:, 2]
    las.glass_window_id = wid
    las.write(path)


def make_street(root: Path, *, scans: list[dict] | None = None,
                scans_by: str | None = None) -> Path:
    """An output folder of a street frame seen from ``ORIGIN``: a LAS and windows.json."""
    out = root / "street"
    out.mkdir(parents=True)
    local, wid, _ = _street_points()
    _write_las(out / "street_glass.las", local + ORIGIN, wid)
    windows = []
    panes = [(_pane(x, FACADE_A_Y, -1.0), -1.0) for x in A_WINDOWS_X] + [
        (_pane(B_WINDOW_X, FACADE_B_Y, 1.0), 1.0)]
    for k, (corners, ny) in enumerate(panes, start=1):
        windows.append({"id": k, "candidate_id": k, "score": 0.9, "kind": "glass",
                        "corners": (corners + ORIGIN).tolist(),
                        "center": (corners.mean(axis=0) + ORIGIN).tolist(),
                        "normal": [0.0, ny, 0.0], "width_m": 1.2, "height_m": 1.5,
                        "n_points": int((wid == k).sum())})
    doc: dict = {"format": "glasscore.windows/1", "source": "street.pcd",
                 "scanner": ORIGIN.tolist(), "preset": "physics", "params": {},
                 "timings_s": {}, "image": {"width": 720, "height": 360, "deg_per_px": 0.5},
                 "candidates": [], "windows": windows}
    if scans is not None:
        doc["scans"] = scans
    if scans_by is not None:
        doc["scans_by"] = scans_by
    (out / "windows.json").write_text(json.dumps(doc))
    return out


def _scene(out: Path, **kwargs):  # -> glasscore.viewer.scene.Scene
    pytest.importorskip("pyvista")
    from glasscore.viewer.scene import build_scene

    det = read_detection(out)
    cloud = load_cloud(out / "street_glass.las", detection=det)
    return build_scene(det, cloud, off_screen=True, size=(640, 400), **kwargs)


def _drawn(actor) -> np.ndarray:  # the points an actor draws, scene coordinates
    actor.mapper.Update()  # run its pipeline, as a render would
    return np.asarray(actor.mapper.dataset.points, dtype=np.float64)


def view(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="glasscore")
    register_command(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["view", *argv])
    return args.func(args)


# --- room or street ----------------------------------------------------------------------

def _room(*, ceiling: bool = True, size: tuple[float, float] = (8.0, 6.0),
          narrow: bool = False) -> np.ndarray:
    """Local points of a box room around the scanner (floor 1.5 m below, ceiling 1.3 m
    above); ``narrow``: a ring lidar of +-15 degrees sees the ceiling from 4.9 m out only."""
    hx, hy = size[0] / 2, size[1] / 2
    fx, fy = _grid(np.arange(-hx, hx + 0.01, 0.25), np.arange(-hy, hy + 0.01, 0.25))
    floor = np.column_stack([fx, fy, np.full(fx.size, -1.5)])
    top = np.column_stack([fx, fy, np.full(fx.size, 1.3)])
    if narrow:
        top = top[np.hypot(top[:, 0], top[:, 1]) >= 1.3 / np.tan(np.radians(15.0))]
        floor = floor[np.hypot(floor[:, 0], floor[:, 1]) >= 1.5 / np.tan(np.radians(15.0))]
    wx, wz = _grid(np.arange(-hx, hx + 0.01, 0.25), np.arange(-1.5, 1.31, 0.25))
    wy, wz2 = _grid(np.arange(-hy, hy + 0.01, 0.25), np.arange(-1.5, 1.31, 0.25))
    walls = np.concatenate([np.column_stack([wx, np.full(wx.size, s * hy), wz]) for s in (-1, 1)]
                           + [np.column_stack([np.full(wy.size, s * hx), wy, wz2])
                              for s in (-1, 1)])
    return np.concatenate([floor, walls] + ([top] if ceiling else []))


@pytest.mark.parametrize(("points", "kind"), [
    pytest.param(_room(), "room", id="room"),
    pytest.param(_room(size=(30.0, 12.0)), "room", id="hall"),
    pytest.param(_room(narrow=True), "room", id="room-narrow-lidar"),
    pytest.param(_room(ceiling=False), "street", id="roofless-box"),
    pytest.param(_street_points()[0], "street", id="street"),
    pytest.param(_street_points()[2]["far"], "street", id="nothing-near"),
])
def test_room_or_street_is_told_from_the_points(points: np.ndarray, kind: str) -> None:
    assert classify_frame(points).kind == kind


def test_windows_are_grouped_by_facade() -> None:
    from glasscore.viewer.data import WindowInfo

    def win(k: int, x: float, y: float, ny: float) -> WindowInfo:
        corners = _pane(x, y, ny) + ORIGIN
        return WindowInfo(id=k, candidate_id=k, score=0.9, kind="glass", corners=corners,
                          center=corners.mean(axis=0), normal=np.array([0.0, ny, 0.0]),
                          width_m=1.2, height_m=1.5)

    # normals as a detector may write them: some away from the scanner
    windows = [win(1, -3, 8.0, -1.0), win(2, 2, -6.0, 1.0), win(3, 1, 8.1, 1.0),
               win(4, 3, 7.9, -1.0), win(5, 6, 8.0, -1.0)]
    groups = sorted(sorted(windows[i].id for i in g) for g in facades(windows, origin=ORIGIN))
    assert groups == [[1, 3, 4, 5], [2]]


# --- the street camera -------------------------------------------------------------------

def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    cos = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def test_street_camera_stands_at_the_sensor_and_faces_the_facade_with_most_windows(
        tmp_path: Path) -> None:
    from glasscore.viewer.scene import screenshot, set_camera, world_to_pixel

    scene = _scene(make_street(tmp_path))  # the default camera: auto
    try:
        assert scene.camera == "street" and scene.framing is not None
        assert scene.framing.kind == "street" and scene.room is None
        view = scene.street
        assert view is not None
        assert view.window_ids == (1, 2, 3, 4)  # facade A's, not facade B's window 5
        np.testing.assert_allclose(view.position, 0.0, atol=1e-9)  # at the sensor
        a_centre = np.array([np.mean(A_WINDOWS_X), FACADE_A_Y, 1.25])
        assert _angle_deg(view.focal_point - view.position, a_centre) < 3.0
        assert np.linalg.norm(view.focal_point - a_centre) < 0.5
        set_camera(scene)  # auto: the street view the scene was built for
        cam = scene.plotter.camera
        np.testing.assert_allclose(cam.position, view.position, atol=1e-6)
        assert _angle_deg(np.subtract(cam.focal_point, cam.position), a_centre) < 3.0
        screenshot(scene)
        det = scene.detection
        px = world_to_pixel(scene, np.array([w.center for w in det.windows]))
        inside = (px[:, 0] > 0) & (px[:, 0] < 640) & (px[:, 1] > 0) & (px[:, 1] < 400)
        assert inside[:4].all()  # every window of facade A is in the picture
        look = np.subtract(cam.focal_point, cam.position)
        assert (scene.to_local(det.windows[4].center) - cam.position) @ look < 0  # B behind
    finally:
        scene.plotter.close()


def test_street_view_leaves_out_far_returns_and_what_lies_behind(tmp_path: Path) -> None:
    scene = _scene(make_street(tmp_path))
    try:
        view = scene.street
        assert view is not None and 15.0 <= view.keep_m <= 40.0
        drawn = _drawn(scene.layers["cloud"][0])
        assert np.hypot(drawn[:, 0], drawn[:, 1]).max() <= view.keep_m + 1e-3
        assert drawn[:, 0].max() < 100.0  # the tower 150 m down the street is gone
        assert drawn[:, 1].min() > -0.1  # and so is facade B behind the sensor
        _, _, parts = _street_points()
        near_a = parts["wall_a"][np.abs(parts["wall_a"][:, 0]) <= 10.0]
        assert len(drawn) >= len(near_a) and (drawn[:, 1] == FACADE_A_Y).sum() >= len(near_a)
        # everything above stays: the facade's upper storeys are not a ceiling
        assert drawn[:, 2].max() == pytest.approx(parts["wall_a"][:, 2].max(), abs=1e-3)
        assert any("farther than" in note for note in scene.notes)
    finally:
        scene.plotter.close()


def test_room_camera_stays_for_rooms(tmp_path: Path) -> None:
    from tests.plugin.test_viewer import make_out_dir

    out = make_out_dir(tmp_path)
    det = read_detection(out)
    cloud = load_cloud(out / "scene_glass.las", detection=det)
    # the hand-built room of the viewer's tests with its ceiling put on
    x, y = _grid(np.arange(0.0, 5.01, 0.1), np.arange(-4.0, 4.01, 0.1))
    ceiling = np.column_stack([x, y, np.full(x.size, 2.5)]) + det.scanner
    cloud = type(cloud)(points=np.vstack([cloud.points, ceiling]),
                        window_id=np.r_[cloud.window_id, np.zeros(len(x), np.int32)],
                        source=cloud.source, n_total=len(cloud.points) + len(x))
    pytest.importorskip("pyvista")
    from glasscore.viewer.scene import build_scene

    scene = build_scene(det, cloud, off_screen=True, size=(320, 200))
    try:
        assert scene.camera == "room" and scene.room is not None and scene.street is None
    finally:
        scene.plotter.close()


def test_camera_can_be_forced(tmp_path: Path) -> None:
    out = make_street(tmp_path)
    scene = _scene(out, camera="room")
    try:
        assert scene.camera == "room" and scene.street is None
    finally:
        scene.plotter.close()
    png = tmp_path / "street.png"
    assert view([str(out), "--camera", "street", "--screenshot", str(png),
                 "--size", "320", "200"]) == 0
    assert png.stat().st_size > 1000


# --- stations and paths ------------------------------------------------------------------

STATIONS = np.array([[0.0, 0.0, 0.0], [12.0, 1.0, 0.1], [-10.0, 2.0, -0.2]])


def _scans(positions: np.ndarray, indices: list[int], label: str) -> list[dict]:
    return [{"index": i, "name": f"{label} {i}", "scanner": (p + ORIGIN).tolist(),
             "n_points": 1000, "windows": 1} for i, p in zip(indices, positions, strict=True)]


def test_stations_are_drawn_where_they_stood(tmp_path: Path) -> None:
    out = make_street(tmp_path, scans=_scans(STATIONS, [0, 1, 2], "station"),
                      scans_by="point_source_id")
    scene = _scene(out)
    try:
        markers, labels = scene.layers["stations"]
        np.testing.assert_allclose(_drawn(markers), STATIONS, atol=1e-4)
        assert labels.GetVisibility()
        assert "stations (3)" in [t for t, _ in scene.legend_entries()]
        # a station's points are not far returns: the cut is measured from every station
        assert scene.street is not None
        np.testing.assert_allclose(scene.street.stations, STATIONS, atol=1e-9)
        iren = scene.plotter.iren.interactor
        iren.SetKeySym("m")
        iren.InvokeEvent("KeyPressEvent")
        assert not scene.is_visible("stations")
    finally:
        scene.plotter.close()


def test_mobile_run_path_runs_through_its_slices_in_time_order(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.0, 6)
    walk = np.column_stack([20.0 * t - 10.0, 1.0 + np.sin(3.0 * t), np.zeros_like(t)])
    order = [3, 0, 5, 1, 4, 2]  # the file lists the slices out of time order
    out = make_street(tmp_path, scans=_scans(walk[order], order, "slice"),
                      scans_by="trajectory")
    det = read_detection(out)
    assert det.mobile and det.stations() == []
    np.testing.assert_allclose(det.trajectory() - ORIGIN, walk, atol=1e-9)
    scene = _scene(out)
    try:
        line, _start = scene.layers["stations"]
        _drawn(line)
        poly = line.mapper.dataset
        np.testing.assert_allclose(np.asarray(poly.points), walk, atol=1e-4)
        # one polyline, through the points in their order
        assert poly.n_lines == 1
        np.testing.assert_array_equal(poly.lines, [6, 0, 1, 2, 3, 4, 5])
        assert "sensor path (6 slices)" in [t for t, _ in scene.legend_entries()]
    finally:
        scene.plotter.close()


def test_one_scan_run_draws_no_stations(tmp_path: Path) -> None:
    out = make_street(tmp_path, scans=_scans(STATIONS[:1], [0], "scan"))
    scene = _scene(out)
    try:
        assert scene.layers["stations"] == []
    finally:
        scene.plotter.close()


@pytest.mark.parametrize("scans", [
    pytest.param({"index": 0}, id="not-a-list"),
    pytest.param(["station 0"], id="entry-not-an-object"),
    pytest.param([{"index": 0, "scanner": [1.0, 2.0]}], id="short-scanner"),
])
def test_bad_scans_are_one_error_line(tmp_path: Path, scans: object,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    out = make_street(tmp_path, scans=scans)  # type: ignore[arg-type]
    assert view([str(out), "--screenshot", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "scans" in err[0]
    assert not (tmp_path / "x.png").exists()
