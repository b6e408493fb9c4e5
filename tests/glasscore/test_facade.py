"""The scanner-free method (preset ``facade``) on synthetic facades with known openings."""

from __future__ import annotations

import json
from pathlib import Path

import laspy
import numpy as np
import pytest

from glasscore import detect
from glasscore.cli import main
from glasscore.params import get_preset
from glasscore.station import plausible_height

SPACING = 0.04


def _grid(u0: float, u1: float, z0: float, z1: float, rng: np.random.Generator
          ) -> np.ndarray:
    u, z = np.meshgrid(np.arange(u0, u1, SPACING), np.arange(z0, z1, SPACING))
    pts = np.column_stack([u.ravel(), z.ravel()])
    return pts + rng.normal(0.0, 0.004, pts.shape)


def _facade(windows: list[tuple[float, float, float, float]], *, mullion_at: float | None = None,
            seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A 12 x 8 m wall in the plane y = 0 seen from y < 0 (the street, with its ground),
    its openings recessed: glass 0.15 m behind the plane (dim), the inside 4 m behind."""
    rng = np.random.default_rng(seed)
    wall = _grid(0.0, 12.0, 0.0, 8.0, rng)
    inside = np.zeros(len(wall), dtype=bool)
    for a0, a1, b0, b1 in windows:
        inside |= (wall[:, 0] >= a0) & (wall[:, 0] <= a1) & (wall[:, 1] >= b0) & (wall[:, 1] <= b1)
    wall = wall[~inside]
    parts = [np.column_stack([wall[:, 0], rng.normal(0, 0.005, len(wall)), wall[:, 1]])]
    inten = [np.full(len(wall), 0.8)]
    for a0, a1, b0, b1 in windows:
        g = _grid(a0, a1, b0, b1, rng)
        keep = rng.random(len(g)) < 0.7  # glass returns, not everywhere
        g = g[keep]
        parts.append(np.column_stack([g[:, 0], np.full(len(g), 0.15), g[:, 1]]))
        inten.append(np.full(len(g), 0.15))
        back = _grid(a0, a1, b0, b1, rng)[::6]
        parts.append(np.column_stack([back[:, 0], np.full(len(back), 4.0), back[:, 1]]))
        inten.append(np.full(len(back), 0.1))
        if mullion_at is not None and a0 < mullion_at < a1:
            m = _grid(mullion_at - 0.04, mullion_at + 0.04, b0, b1, rng)
            parts.append(np.column_stack([m[:, 0], np.full(len(m), 0.10), m[:, 1]]))
            inten.append(np.full(len(m), 0.8))
    gx, gy = np.meshgrid(np.arange(0.0, 12.0, 0.08), np.arange(-5.0, -0.05, 0.08))
    parts.append(np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)]))
    inten.append(np.full(gx.size, 0.5))
    return np.concatenate(parts), np.concatenate(inten)


WINDOWS = [(1.0, 2.5, 1.0, 2.6), (4.0, 5.5, 1.0, 2.6), (1.0, 2.5, 4.5, 6.1),
           (7.5, 9.5, 0.0, 2.4)]  # the last one is a door: it reaches the ground


def _iou(w: object, box: tuple[float, float, float, float]) -> float:
    c = np.asarray(w.corners)  # type: ignore[attr-defined]
    a0, a1, b0, b1 = c[:, 0].min(), c[:, 0].max(), c[:, 2].min(), c[:, 2].max()
    iu = max(0.0, min(a1, box[1]) - max(a0, box[0]))
    iz = max(0.0, min(b1, box[3]) - max(b0, box[2]))
    inter = iu * iz
    return inter / ((a1 - a0) * (b1 - b0) + (box[1] - box[0]) * (box[3] - box[2]) - inter)


def test_finds_the_recessed_windows_and_the_door_without_a_scanner() -> None:
    pts, inten = _facade(WINDOWS)
    res = detect(pts, scanner=None, params=get_preset("facade"), intensity=inten)
    assert res.scanner is None
    assert len(res.windows) == len(WINDOWS)
    for box in WINDOWS:
        best = max(res.windows, key=lambda w: _iou(w, box))
        assert _iou(best, box) > 0.7, box
        assert best.kind == "glass"
        # the normal points to the street, where the ground is
        assert best.normal[1] < -0.99
        # the pane is placed at the glass, 0.15 m behind the wall
        assert abs(best.center[1] - 0.15) < 0.05
    door = max(res.windows, key=lambda w: _iou(w, WINDOWS[3]))
    assert door.features["reaches_ground"] == 1.0
    # the labelled points are the window's own, not the wall's
    assert np.all(np.abs(pts[res.window_id > 0, 1]) > 0.02)


def test_without_any_ground_the_recesses_tell_the_front() -> None:
    # a facade cut out of its street: no ground; the windows lie behind it
    pts, inten = _facade(WINDOWS[:3])
    keep = pts[:, 2] > 0.05
    res = detect(pts[keep], scanner=None, params=get_preset("facade"), intensity=inten[keep])
    assert len(res.windows) == 3
    assert all(w.normal[1] < -0.99 for w in res.windows)


def test_a_mullion_splits_a_window_into_two_panes() -> None:
    box = (3.0, 5.4, 1.0, 2.6)
    pts, inten = _facade([box], mullion_at=4.2)
    res = detect(pts, scanner=None, params=get_preset("facade"), intensity=inten)
    assert len(res.windows) == 2
    left, right = sorted(res.windows, key=lambda w: w.center[0])
    assert _iou(left, (3.0, 4.16, 1.0, 2.6)) > 0.7
    assert _iou(right, (4.24, 5.4, 1.0, 2.6)) > 0.7


def test_the_empty_gap_behind_a_sign_is_a_shadow_not_a_window() -> None:
    pts, inten = _facade([(1.0, 2.5, 1.0, 2.6)])
    hole = (pts[:, 0] >= 6.0) & (pts[:, 0] <= 7.5) & (pts[:, 2] >= 1.0) & (pts[:, 2] <= 2.6)
    pts, inten = pts[~hole], inten[~hole]
    rng = np.random.default_rng(3)
    sign = _grid(6.0, 7.5, 1.0, 2.6, rng)
    pts = np.concatenate([pts, np.column_stack([sign[:, 0], np.full(len(sign), -0.5),
                                                sign[:, 1]])])
    inten = np.concatenate([inten, np.full(len(sign), 0.9)])
    res = detect(pts, scanner=None, params=get_preset("facade"), intensity=inten)
    assert len(res.windows) == 1
    assert not any(_iou(w, (6.0, 7.5, 1.0, 2.6)) > 0.1 for w in res.windows)


def test_an_empty_band_where_a_sign_was_cut_out_is_missing_data_not_a_window() -> None:
    # real street exports have shop signs cut out of the cloud: a band between storeys
    # holds no points at all; without a position no ray is known to have gone through
    # it, and real windows are not empty, so it is no window
    pts, inten = _facade(WINDOWS)
    band = (pts[:, 0] >= 3.0) & (pts[:, 0] <= 9.0) & (pts[:, 2] >= 3.0) & (pts[:, 2] <= 3.9)
    res = detect(pts[~band], scanner=None, params=get_preset("facade"), intensity=inten[~band])
    assert not any(_iou(w, (3.0, 9.0, 3.0, 3.9)) > 0.1 for w in res.windows)
    assert len(res.windows) == len(WINDOWS)
    for box in WINDOWS:
        assert max(_iou(w, box) for w in res.windows) > 0.7


def test_a_cut_out_band_right_above_a_window_does_not_grow_the_window() -> None:
    # the sign above a shop window was cut out: the empty band joins the window's
    # region, and the window must still end at its own top
    pts, inten = _facade(WINDOWS)
    band = (pts[:, 0] >= 0.5) & (pts[:, 0] <= 3.0) & (pts[:, 2] > 2.6) & (pts[:, 2] <= 3.4)
    res = detect(pts[~band], scanner=None, params=get_preset("facade"), intensity=inten[~band])
    assert max(_iou(w, WINDOWS[0]) for w in res.windows) > 0.7
    assert not any(_iou(w, (0.5, 3.0, 2.6, 3.4)) > 0.1 for w in res.windows)


def test_a_bowed_wall_and_near_flush_bright_glass() -> None:
    # the wall bows by 4 cm over its length; the windows sit 6 cm back and are as bright
    # as the wall (one of the measured facades): depth alone must find them
    pts, inten = _facade(WINDOWS[:3])
    wall_or_glass = pts[:, 1] < 1.0
    pts[wall_or_glass & (np.abs(pts[:, 1] - 0.15) < 0.01), 1] = 0.06
    pts[wall_or_glass, 1] += 0.04 * np.sin(np.pi * pts[wall_or_glass, 0] / 12.0)
    inten[:] = 0.8
    res = detect(pts, scanner=None, params=get_preset("facade"), intensity=inten)
    assert len(res.windows) == 3
    for box in WINDOWS[:3]:
        assert max(_iou(w, box) for w in res.windows) > 0.7


def test_the_other_methods_refuse_to_run_without_a_scanner() -> None:
    pts, _ = _facade(WINDOWS[:1])
    from glasscore.errors import ScannerPositionError

    with pytest.raises(ScannerPositionError, match="facade"):
        detect(pts, scanner=None)


def test_plausible_height_wants_a_scanner_above_the_ground_beneath_it() -> None:
    pts, _ = _facade(WINDOWS[:1])
    assert plausible_height(pts, np.array([6.0, -3.0, 1.6]))
    assert not plausible_height(pts, np.array([6.0, -3.0, 14.0]))
    assert not plausible_height(pts, np.array([60.0, -3.0, 1.6]))  # nothing beneath


def _write_las(path: Path, pts: np.ndarray, inten: np.ndarray) -> None:
    header = laspy.LasHeader(point_format=1, version="1.2")
    header.scales = np.array([0.001] * 3)
    header.offsets = np.floor(pts.min(axis=0))
    las = laspy.LasData(header)
    las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    las.intensity = np.round(inten * 65535).astype(np.uint16)
    las.write(path)


def test_cli_runs_the_facade_method_when_no_position_can_be_had(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pts, inten = _facade(WINDOWS)
    scan = tmp_path / "street.las"
    _write_las(scan, pts, inten)
    before = scan.read_bytes()
    out = tmp_path / "out"
    assert main(["detect", str(scan), "--out", str(out), "--no-progress"]) == 0
    doc = json.loads((out / "windows.json").read_text(encoding="utf-8"))
    assert doc["preset"] == "facade"
    assert doc["scanner"] is None
    assert doc["scanner_info"]["source"] == "none"
    assert len(doc["windows"]) == len(WINDOWS)
    assert doc["image"]["cell_m"] > 0
    assert (out / "street_glass.las").is_file() and (out / "windows.obj").is_file()
    assert "scanner-free" in capsys.readouterr().out
    assert scan.read_bytes() == before


def test_cli_with_a_named_preset_that_needs_a_position_stops_with_one_error_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pts, inten = _facade(WINDOWS[:1])
    scan = tmp_path / "street.las"
    _write_las(scan, pts, inten)
    out = tmp_path / "out"
    assert main(["detect", str(scan), "--out", str(out), "--preset", "physics",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: no scanner position") and "--preset facade" in err[-1]
    assert not out.exists()


def test_national_grid_coordinates_give_the_same_windows() -> None:
    pts, inten = _facade(WINDOWS)
    off = np.array([512345.0, 5712345.0, 312.0])
    a = detect(pts, scanner=None, params=get_preset("facade"), intensity=inten)
    b = detect(pts + off, scanner=None, params=get_preset("facade"), intensity=inten)
    assert len(a.windows) == len(b.windows) == len(WINDOWS)
    for wa, wb in zip(a.windows, b.windows, strict=True):
        np.testing.assert_allclose(wb.center - off, wa.center, atol=1e-3)


def _box(x0: float, x1: float, y0: float, y1: float, h: float, rng: np.random.Generator
         ) -> np.ndarray:
    """Points on the inside of a closed box room (walls, floor, ceiling), 5 cm apart."""
    out = []
    for (a0, a1), fixed, axis in (((y0, y1), x0, 0), ((y0, y1), x1, 0), ((x0, x1), y0, 1),
                                  ((x0, x1), y1, 1)):
        g = _grid(a0, a1, 0.0, h, rng)
        p = np.zeros((len(g), 3))
        p[:, 1 - axis], p[:, axis], p[:, 2] = g[:, 0], fixed, g[:, 1]
        out.append(p)
    for z in (0.0, h):
        xx, yy = np.meshgrid(np.arange(x0, x1, 0.05), np.arange(y0, y1, 0.05))
        out.append(np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, z)]))
    return np.concatenate(out)


def test_a_position_that_does_not_explain_the_cloud_runs_the_facade_method(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    from glasscore.station import MAX_HIDDEN, hidden_share

    rng = np.random.default_rng(5)
    room = _box(0.0, 5.0, 0.0, 4.0, 2.7, rng)
    beyond = _box(5.2, 10.0, 0.0, 4.0, 2.7, rng)  # the next room, another station's
    station = np.array([2.5, 2.0, 1.5])
    assert hidden_share(room, station) < 0.01
    both = np.concatenate([room, beyond])
    assert hidden_share(both, station) > MAX_HIDDEN
    scan = tmp_path / "two_rooms.las"
    _write_las(scan, both, np.full(len(both), 0.5))
    out = tmp_path / "out"
    assert main(["detect", str(scan), "--scanner", "2.5", "2", "1.5", "--out", str(out),
                 "--no-progress"]) == 0
    doc = json.loads((out / "windows.json").read_text(encoding="utf-8"))
    assert doc["preset"] == "facade" and doc["scanner"] is None
    assert doc["scanner_info"]["given"] == "flag"
    assert doc["scanner_info"]["hidden_share"] > MAX_HIDDEN
    assert any("one position does not explain" in r.getMessage() for r in caplog.records)
    # asked for by name, physics runs from the position all the same
    out2 = tmp_path / "out2"
    assert main(["detect", str(scan), "--scanner", "2.5", "2", "1.5", "--out", str(out2),
                 "--preset", "physics", "--no-progress"]) == 0
    doc = json.loads((out2 / "windows.json").read_text(encoding="utf-8"))
    assert doc["preset"] == "physics" and doc["scanner"] == [2.5, 2.0, 1.5]


def _facade_cut_out_of_its_street(floor_points: int, seed: int = 0) -> np.ndarray:
    """A shop building's facade as a registered export gives it: no street, no ground, a
    5 cm grid; recessed windows on two upper floors, a display window and a glass door
    0.15 m behind the facade, and the only horizontal points a shop floor seen through
    the door (``floor_points`` of them, 0.4-2.5 m behind the facade)."""
    rng = np.random.default_rng(seed)
    x, z = np.meshgrid(np.arange(0, 16, 0.05), np.arange(0, 9, 0.05))
    x, z = x.ravel(), z.ravel()
    upper = ((x % 4) > 1) & ((x % 4) < 3) & (((z > 3.6) & (z < 5.2)) | ((z > 6.4) & (z < 8.0)))
    shop = (x > 1) & (x < 5) & (z > 0.6) & (z < 2.8)
    door = (x > 6) & (x < 7.5) & (z < 2.3)
    y = np.where(upper | shop | door, 0.15, 0.0)
    floor = np.column_stack([rng.uniform(6.1, 7.4, floor_points),
                             rng.uniform(0.4, 2.5, floor_points), np.zeros(floor_points)])
    pts = np.vstack([np.column_stack([x, y, z]), floor])
    return pts + rng.normal(0, 0.003, pts.shape) + np.array([85000.0, 445000.0, 10.0])


@pytest.mark.parametrize("floor_points", [0, 86, 2000])
def test_a_shop_floor_seen_through_a_door_does_not_turn_the_facade_inside_out(floor_points):
    """The front is the side the facade was scanned from. A shop floor behind the door
    is ground on the wrong side: it covers a door's width of a 16 m facade, and the
    recessed windows say which side is the back (86 such points turned a real facade
    inside out, so all its windows looked like shadows)."""
    res = detect(_facade_cut_out_of_its_street(floor_points), scanner=None,
                 params=get_preset("facade"))
    assert len(res.windows) >= 8  # the 8 upper windows, the display window and the door
    assert all(w.normal[1] < -0.99 for w in res.windows)  # towards the street (-y)


def test_shop_floors_seen_all_along_a_street_do_not_turn_it_inside_out():
    """A street of shops cut out of its street shows its shop floors through display
    windows and doors all along it: ground behind the facade over most of its length.
    The recesses, clearly behind, decide (a simulated street's did: 11,690 points
    within the recess depth behind the facade against 3,168 in front)."""
    pts = _facade_cut_out_of_its_street(0)
    rng = np.random.default_rng(5)
    floors = np.column_stack([rng.uniform(85000.5, 85015.5, 6000),
                              445000.0 + rng.uniform(0.4, 6.0, 6000),
                              np.full(6000, 10.0) + rng.normal(0, 0.003, 6000)])
    res = detect(np.vstack([pts, floors]), scanner=None, params=get_preset("facade"))
    assert len(res.windows) >= 8
    assert all(w.normal[1] < -0.99 for w in res.windows)



def test_of_one_facade_found_twice_the_plane_whose_recesses_are_clearer_sets_the_front():
    """A ring lidar's 3 cm noise gave one facade two planes 8 cm apart. The stronger one
    had recesses on both sides about equally and took the wrong front; the other's
    recesses were 17 times clearer."""
    from dataclasses import replace as _replace

    from glasscore.facade import FacadeWall
    from glasscore.facade.walls import _drop_recess_layers

    strong = FacadeWall(normal=np.array([0.0, 1.0, 0.0]), c=0.03,
                        u_axis=np.array([-1.0, 0.0, 0.0]), u_range=(-20.0, 35.0),
                        z_range=(0.0, 9.0), tol_m=0.05, support=40000, front_clarity=1.2)
    weak = FacadeWall(normal=np.array([0.0, -1.0, 0.0]), c=0.05,
                      u_axis=np.array([1.0, 0.0, 0.0]), u_range=(-16.0, 41.0),
                      z_range=(0.0, 9.0), tol_m=0.05, support=30000, front_clarity=16.8)
    (kept,) = _drop_recess_layers([strong, weak], get_preset("facade").facade)
    assert kept.normal[1] == -1.0 and kept.c == pytest.approx(-0.03)
    assert kept.u_range == (-35.0, 20.0) and kept.support == 40000
    # a duplicate whose recesses are no clearer leaves the front alone
    (kept,) = _drop_recess_layers([strong, _replace(weak, front_clarity=1.1)],
                                  get_preset("facade").facade)
    assert kept.normal[1] == 1.0


def _parked_car(pts: np.ndarray, inten: np.ndarray, x0: float, x1: float, *,
                with_car: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The facade with a car parked 4 m in front of it from ``x0`` to ``x1``, 1.5 m high:
    the wall and what lies behind it are hidden below the car's roof (its shadow on the
    wall); the car's side and roof are in the cloud unless ``with_car`` is False (an
    export with the street's cars cut out)."""
    hidden = ((pts[:, 0] >= x0) & (pts[:, 0] <= x1) & (pts[:, 1] > -0.1)
              & (pts[:, 2] < 1.5))
    pts, inten = pts[~hidden], inten[~hidden]
    if not with_car:
        return pts, inten
    rng = np.random.default_rng(5)
    side = _grid(x0, x1, 0.0, 1.5, rng)
    roof = _grid(x0, x1, -5.8, -4.0, rng)
    car = np.concatenate([np.column_stack([side[:, 0], np.full(len(side), -4.0), side[:, 1]]),
                          np.column_stack([roof[:, 0], roof[:, 1], np.full(len(roof), 1.5)])])
    return np.concatenate([pts, car]), np.concatenate([inten, np.full(len(car), 0.6)])


def test_a_door_behind_a_parked_car_goes_on_into_its_shadow() -> None:
    """A parked car hides the door's lower 1.5 m: the door goes on down through the
    car's shadow (the first row of wall seen is the ground). With the car cut out of
    the export, the same empty band is missing data and the door ends at it, as a cut
    sign's band ends a window. The car before a blank stretch of wall is no window."""
    door = WINDOWS[3]
    pts, inten = _facade(WINDOWS)
    occluded, o_inten = _parked_car(pts, inten, 7.0, 11.5)
    res = detect(occluded, scanner=None, params=get_preset("facade"), intensity=o_inten)
    assert max(_iou(w, door) for w in res.windows) > 0.8
    assert not any(_iou(w, (9.6, 11.5, 0.0, 1.5)) > 0.1 for w in res.windows)
    cut, c_inten = _parked_car(pts, inten, 7.0, 11.5, with_car=False)
    res = detect(cut, scanner=None, params=get_preset("facade"), intensity=c_inten)
    assert max(_iou(w, door) for w in res.windows) < 0.5
