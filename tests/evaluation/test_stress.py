"""The real-scan stresses (:mod:`glasscore.evaluation.simulate.stress`): each does to the
scan what its docstring says, and the truth still fits the stressed scan."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import laspy
import numpy as np
import pytest

from glasscore.evaluation.simulate import build_scene, load_point_truth, write_scene_folder
from glasscore.evaluation.simulate.stress import STRESSES, stress_scene
from glasscore.evaluation.suite import load_scene
from glasscore.io import read_scan


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("stress") / "office"
    write_scene_folder(build_scene("office", seed=1), d, step_deg=0.5,
                       physics="real-glass-tls", seed=1)
    return d


#: Stresses that need a street (the storefront layout): tested on one below.
STREET_ONLY = ("cut-signs", "no-ground", "occlusion")
#: Stresses that need a frame of the 64-ring lidar: tested on one below.
RING_ONLY = ("azimuth-offsets",)


@pytest.mark.parametrize("name", sorted(set(STRESSES) - set(STREET_ONLY) - set(RING_ONLY)))
def test_a_stressed_scene_loads_with_its_truth(scene: Path, tmp_path: Path, name: str):
    import json

    out = stress_scene(scene, tmp_path / name, name, seed=3)
    before, after = load_scene(scene), load_scene(out)
    hidden = json.loads((out / "scene.json").read_text(encoding="utf-8"))["stress"][
        "hidden_regions"]
    if name in ("motion", "no-intensity", "no-returns"):  # nothing lost
        assert hidden == []
    assert [r.id for r in after.truth.regions] == [
        r.id for r in before.truth.regions if r.id not in hidden]
    # a window out of view counts neither way: unseen, its rectangle kept
    by_id = {r.id: r for r in before.truth.regions}
    unseen = {u.id: u for u in after.truth.unseen}
    assert set(hidden) <= set(unseen)
    for rid in hidden:
        assert np.allclose(unseen[rid].rect.corners, by_id[rid].rect.corners)
    n0, n1 = len(before.scan.points), len(after.scan.points)
    kind = load_point_truth(out)["kind"]
    assert kind.shape == (n1,)
    seen = [r for r in before.truth.regions if r.id not in hidden]
    for r0, r1 in zip(seen, after.truth.regions, strict=True):
        assert np.allclose(r0.rect.corners, r1.rect.corners)  # the rectangles stay
        assert len(r1.point_index) <= len(r0.point_index)
    lost = 1 - n1 / n0
    if name.startswith("dropout-"):
        assert lost == pytest.approx(int(name.split("-")[1]) / 100, abs=0.01)
    elif name == "bursts-15":
        assert lost == pytest.approx(0.15, abs=0.01)
        gone = np.flatnonzero(~np.isin(np.arange(n0), _kept_rows(scene, out)))
        runs = np.split(gone, np.flatnonzero(np.diff(gone) > 1) + 1)
        assert np.median([len(r) for r in runs]) >= 30  # whole packets, not single returns
    elif name.startswith("thin-"):
        size = float(name.removeprefix("thin-").removesuffix("cm")) / 100
        keys = np.floor((after.scan.points - before.scan.points.min(axis=0)) / size)
        assert len(np.unique(keys, axis=0)) == n1  # one point per voxel
        assert n1 < 0.8 * n0
    elif name == "operator":
        r = np.linalg.norm(after.scan.points - after.scanner, axis=1)
        moved = (r < 1.5) & (np.linalg.norm(before.scan.points - before.scanner, axis=1) >= 1.5)
        assert moved.mean() == pytest.approx(0.20, abs=0.02)
        assert np.all(kind[moved] == 0)  # the operator's returns are direct, of no pane
        rel = after.scan.points[moved] - after.scanner
        az = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))
        middle = np.median(az)
        spread = (az - middle + 180) % 360 - 180
        assert np.ptp(spread) <= 121  # one 120-degree sector
        # opaque: within the body's span and elevations, every ray ends on it
        centre = middle + (spread.max() + spread.min()) / 2
        half = (spread.max() - spread.min()) / 2
        rel0 = before.scan.points - before.scanner
        off0 = (np.degrees(np.arctan2(rel0[:, 1], rel0[:, 0])) - centre + 180) % 360 - 180
        el0 = np.degrees(np.arcsin(rel0[:, 2] / np.linalg.norm(rel0, axis=1)))
        inside = ((np.abs(off0) < 0.95 * half) & (el0 > -47) & (el0 < 42)
                  & (np.linalg.norm(rel0, axis=1) > 1.5))
        assert moved[inside].mean() > 0.99
        # the windows it hides at least half of are out of the truth, and only those
        for r in before.truth.regions:
            assert (np.mean(moved[r.point_index]) >= 0.5) == (r.id in hidden)
    elif name == "packets-15":
        assert lost == pytest.approx(0.15, abs=0.04)
        # whole columns of the scan: the rays beside a lost one in azimuth are lost too
        rel0 = before.scan.points - before.scanner
        az0 = np.degrees(np.arctan2(rel0[:, 1], rel0[:, 0]))
        gone = ~np.isin(np.arange(n0), _kept_rows(scene, out))
        col = np.round(az0 / 0.5).astype(int)  # the scene's 0.5 degree step
        share = np.bincount(col - col.min(), weights=gone) / np.bincount(col - col.min())
        share = share[np.isfinite(share)]
        assert np.mean((share < 0.05) | (share > 0.95)) > 0.95
    elif name == "no-intensity":
        assert before.scan.intensity is not None and after.scan.intensity is None
    elif name == "no-returns":
        las = laspy.read(next(out.glob("*.la[sz]")))
        assert np.all(np.asarray(las.return_number) == 1) and n1 == n0
    elif name == "motion":
        assert n1 == n0  # the file's order is kept: point k is point k
        shift = after.scan.points - before.scan.points
        assert np.allclose(after.scanner, before.scanner)
        assert np.abs(shift[:, 2]).max() < 2e-3  # walking on level ground
        size = np.linalg.norm(shift, axis=1)
        assert size.max() == pytest.approx(0.1, abs=3e-3)  # 1 m/s for 0.1 s
        # one way for every point: back, against the walk toward the first window
        way = before.truth.regions[0].rect.center - before.scanner
        way[2] = 0
        way /= np.linalg.norm(way)
        big = size > 0.01
        assert np.allclose(-shift[big] / size[big, None], way, atol=0.05)
        # the time of a return grows with its azimuth from behind the sensor
        rel = before.scan.points - before.scanner
        az = np.arctan2(rel[:, 1], rel[:, 0])
        t = np.mod(az - np.arctan2(-way[1], -way[0]), 2 * np.pi) / (2 * np.pi) * 0.1
        assert np.allclose(size, t, atol=2e-3)


def _kept_rows(scene: Path, out: Path) -> np.ndarray:
    a = read_scan(next(scene.glob("*.la[sz]"))).points
    b = read_scan(next(out.glob("*.la[sz]"))).points
    view = lambda p: np.ascontiguousarray(p).view("V24").ravel()  # noqa: E731
    return np.flatnonzero(np.isin(view(a), view(b)))


def test_the_azimuth_offsets_stress_gives_each_ring_its_own_comb(tmp_path: Path):
    """The frame simulated again by the QT64 with its channels' azimuth offsets: each
    ring's returns lie on its own comb, the offset modulo the step past the columns,
    and the truth is the simulator's own (it loads against the new scan)."""
    from glasscore.evaluation.simulate.raycast import (
        PANDAR_QT64_AZIMUTH_OFFSETS_DEG,
        PANDAR_QT64_ELEVATIONS_DEG,
    )

    src = tmp_path / "ring"
    write_scene_folder(build_scene("glass_corridor", seed=1), src, pattern="ring64",
                       physics="real-glass-64", seed=1)
    out = stress_scene(src, tmp_path / "offsets", "azimuth-offsets")
    before, after = load_scene(src), load_scene(out)
    assert [r.id for r in after.truth.regions] == [r.id for r in before.truth.regions]
    assert len(load_point_truth(out)["kind"]) == len(after.scan.points)
    step = 0.6

    def phases(scan_points: np.ndarray, scanner: np.ndarray) -> dict[float, float]:
        rel = scan_points - scanner
        el = np.degrees(np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1])))
        az = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))
        out: dict[float, float] = {}
        for e in PANDAR_QT64_ELEVATIONS_DEG:
            ring = np.abs(el - e) < 0.02  # range noise is along the ray
            if ring.sum() < 50:
                continue
            # the phase past the columns' azimuths, -180 + (j + 0.5) * step
            frac = np.mod(az[ring] + 180.0 - step / 2, step) / step * 2 * np.pi
            out[e] = float(np.mod(np.angle(np.exp(1j * frac).mean()), 2 * np.pi)
                           / (2 * np.pi) * step)
        return out

    plain = phases(before.scan.points, before.scanner)
    shifted = phases(after.scan.points, after.scanner)
    assert len(shifted) > 40
    assert max(min(p, step - p) for p in plain.values()) < 0.02  # one comb
    want = dict(zip(PANDAR_QT64_ELEVATIONS_DEG, PANDAR_QT64_AZIMUTH_OFFSETS_DEG, strict=True))
    for e, p in shifted.items():
        d = abs(p - np.mod(want[e], step))
        assert min(d, step - d) < 0.02, e
    assert len({round(p, 2) for p in shifted.values()}) > 20  # no longer one comb


def test_the_azimuth_offsets_stress_refuses_a_tls_scene(scene: Path, tmp_path: Path):
    from glasscore.errors import GlassError

    with pytest.raises(GlassError, match="64-ring"):
        stress_scene(scene, tmp_path / "x", "azimuth-offsets")
    assert not (tmp_path / "x").exists()  # nothing written


def test_an_unknown_stress_is_refused(scene: Path, tmp_path: Path):
    from glasscore.errors import GlassError

    with pytest.raises(GlassError, match="unknown stress"):
        stress_scene(scene, tmp_path / "x", "rain")


@pytest.fixture(scope="module")
def street(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("stress") / "storefront"
    write_scene_folder(build_scene("storefront", seed=2), d, step_deg=0.5,
                       physics="real-glass-tls", seed=1)
    return d


@pytest.mark.parametrize("name", ["cut-signs", "no-ground"])
def test_signs_and_the_street_are_cut_out_of_a_facade(street: Path, tmp_path: Path,
                                                      name: str):
    import json

    from glasscore.evaluation.simulate.stress import CUT_MARGIN_M, _in_boxes, _on_rects

    out = stress_scene(street, tmp_path / name, name, seed=3)
    before, after = load_scene(street), load_scene(out)
    assert len(after.truth.regions) == len(before.truth.regions)
    doc = json.loads((street / "scene.json").read_text(encoding="utf-8"))
    if name == "cut-signs":
        signs = [b for b in doc["boxes"] if b["label"] == "shop sign"]
        assert signs
        assert _in_boxes(before.scan.points, signs, CUT_MARGIN_M).sum() > 100
        assert not _in_boxes(after.scan.points, signs, CUT_MARGIN_M).any()
    else:
        ground = [r for r in doc["surfaces"] if r["label"] in ("street", "sidewalk", "curb")]
        floors = [r for r in doc["surfaces"] if r["label"] == "shop floor"]
        assert _on_rects(before.scan.points, ground, CUT_MARGIN_M).sum() > 1000
        assert not _on_rects(after.scan.points, ground, CUT_MARGIN_M).any()
        # a shop floor seen through the glass stays
        assert _on_rects(after.scan.points, floors, 0.02).sum() > 0
    assert len(after.scan.points) < len(before.scan.points)


@pytest.mark.parametrize("name", ["cut-signs", "occlusion"])
def test_a_street_stress_on_a_scene_without_a_street_is_refused(scene: Path, tmp_path: Path,
                                                                name: str):
    from glasscore.errors import GlassError

    with pytest.raises(GlassError, match="storefront"):
        stress_scene(scene, tmp_path / "x", name)


def test_the_lowest_band_of_a_sign_is_cut_too(street: Path, tmp_path: Path):
    """A box's ``center`` in scene.json is its middle: the cut reaches its bottom."""
    doc = json.loads((street / "scene.json").read_text(encoding="utf-8"))
    sign = next(b for b in doc["boxes"] if b["label"] == "shop sign")
    out = stress_scene(street, tmp_path / "cut", "cut-signs", seed=3)
    p = load_scene(out).scan.points
    cx, cy, cz = sign["center"]
    sx, sy, sz = sign["size"]
    low = ((np.abs(p[:, 0] - cx) < sx / 2) & (np.abs(p[:, 1] - cy) < sy / 2 + 0.05)
           & (p[:, 2] > cz - sz / 2) & (p[:, 2] < cz))
    assert not low.any()


def test_the_operator_walks_behind_the_sensor_of_a_mobile_run(tmp_path: Path):
    """On a mobile run the operator is behind the sensor where it was at each point's
    time, facing the way it walks; the trajectory goes with the stressed copy."""
    from glasscore.evaluation.simulate import write_mobile_folder
    from glasscore.io import read_trajectory_file

    scene = build_scene("office", seed=2)
    run = tmp_path / "run"
    write_mobile_folder(scene, run, start=scene.scanner, end=scene.stations[0],
                        physics="real-glass-64", seed=2, step_deg=1.2)
    out = stress_scene(run, tmp_path / "op", "operator", seed=1)
    assert (out / "office.trajectory.csv").is_file()
    before = laspy.read(run / "office.las")
    after = laspy.read(out / "office.las")
    t, xyz = read_trajectory_file(run / "office.trajectory.csv")
    gps = np.asarray(after.gps_time, dtype=np.float64)
    sensor = np.column_stack([np.interp(gps, t, xyz[:, i]) for i in range(3)])
    p0 = np.column_stack([before.x, before.y, before.z])
    p1 = np.column_stack([after.x, after.y, after.z])
    r0 = np.linalg.norm(p0 - sensor, axis=1)
    r1 = np.linalg.norm(p1 - sensor, axis=1)
    moved = (r1 < 1.5 + 1e-6) & (r0 > 1.5)
    assert moved.mean() == pytest.approx(0.20, abs=0.02)
    walk = xyz[-1, :2] - xyz[0, :2]
    walk /= np.linalg.norm(walk)
    rel = (p1 - sensor)[moved]
    assert np.all(rel[:, :2] @ walk < 0)  # behind the walking sensor, not in front
    # along their own rays from the sensor of their time
    d0 = (p0 - sensor)[moved] / r0[moved, None]
    assert np.allclose(d0, rel / r1[moved, None], atol=5e-3)  # millimetre coordinates
    doc = json.loads((out / "scene.json").read_text(encoding="utf-8"))
    assert doc["stress"]["hidden_regions"] == []  # a run sees its windows from elsewhere too
    # its motion is in its trajectory: the one-frame stresses refuse it, writing nothing
    from glasscore.errors import GlassError

    for name in ("motion", "azimuth-offsets"):
        with pytest.raises(GlassError, match="mobile run") as err:
            stress_scene(run, tmp_path / name, name)
        assert not (tmp_path / name).exists(), err.value


# ---------------------------------------------------------------- occlusion (street obstacles)


@pytest.fixture(scope="module")
def survey(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A registered export of three stations along a street, thinned to 5 cm, as the
    facades suite makes them (coarser)."""
    from glasscore.evaluation.simulate.building import write_building_folder

    d = tmp_path_factory.mktemp("stress") / "survey"
    write_building_folder(build_scene("storefront", seed=1), d, stations=3, step_deg=1.0,
                          physics="real-glass-tls", seed=1, detect_input="merged",
                          thin_m=0.05)
    return d


@pytest.fixture(scope="module")
def occluded(survey: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return stress_scene(survey, tmp_path_factory.mktemp("occl") / "s", "occlusion", seed=3)


def _obstacles(d: Path) -> list:
    from glasscore.evaluation.simulate.occlusion import Obstacle

    doc = json.loads((d / "scene.json").read_text(encoding="utf-8"))
    return [Obstacle(o["kind"], tuple(o["center"]), tuple(o["size"]))
            for o in doc["stress"]["obstacles"]]


def _stations(d: Path) -> np.ndarray:
    doc = json.loads((d / "scene.json").read_text(encoding="utf-8"))
    return np.asarray([s["world"] for s in doc["simulation"]["stations"]])


def test_the_occlusion_stress_places_cars_trees_and_poles_on_the_street(occluded: Path):
    obstacles = _obstacles(occluded)
    kinds = [o.kind for o in obstacles]
    assert kinds.count("car") >= 3 and kinds.count("trunk") == kinds.count("crown") >= 1
    doc = json.loads((occluded / "scene.json").read_text(encoding="utf-8"))
    curb = max(r["center"][1] for r in doc["surfaces"] if r["label"] == "curb")
    stations = _stations(occluded)
    for o in obstacles:
        assert o.center[1] < 0  # in front of the facade, on the street side
        if o.kind == "car":
            assert o.center[1] + o.size[1] / 2 <= curb  # in the road, by the curb
            assert 3.9 <= o.size[0] <= 4.8 and 1.45 <= o.size[2] <= 1.70
        else:
            assert curb < o.center[1]  # trees and poles stand in the sidewalk
        assert np.all(np.abs(stations[:, 1] - o.center[1]) > 1.0)


@pytest.mark.parametrize("seed", range(6))
def test_obstacles_keep_their_clearances(seed: int):
    """Trees and poles 1 m along the street from each other and from the scene's own
    posts; cars off the scene's own car and clear of the station; all kinds appear."""
    from glasscore.evaluation.simulate.occlusion import place_obstacles

    own_posts, own_car = [(-11.8, -11.6), (0.4, 0.6)], [(-8.3, -4.0)]
    obs = place_obstacles(x_range=(-17.0, 18.0), curb_y=-3.8, road_z=0.0, sidewalk_z=0.12,
                          stations=np.array([[0.0, -8.0, 1.8]]), taken_sidewalk=own_posts,
                          taken_lane=own_car, rng=np.random.default_rng(seed))
    upright = sorted((o.center[0] - o.size[0] / 2, o.center[0] + o.size[0] / 2)
                     for o in obs if o.kind in ("trunk", "pole"))
    for a, b in itertools.pairwise(upright):
        assert b[0] - a[1] >= 1.0
    for x0, x1 in upright:
        assert all(x1 + 1.0 <= a or x0 - 1.0 >= b for a, b in own_posts)
    cars = sorted((o.center[0] - o.size[0] / 2, o.center[0] + o.size[0] / 2)
                  for o in obs if o.kind == "car")
    assert all(x1 <= -8.3 or x0 >= -4.0 for x0, x1 in cars)
    assert all(b[0] - a[1] >= 0.6 - 1e-9 for a, b in itertools.pairwise(cars))
    if seed == 3:
        assert {o.kind for o in obs} == {"car", "trunk", "crown", "pole"}


def test_no_return_lies_behind_an_opaque_obstacle_from_its_station(survey: Path,
                                                                   occluded: Path):
    """The shadows: no return's ray from the station that took it passes through a car,
    trunk or pole; before the stress many did."""
    from glasscore.evaluation.simulate.occlusion import _entries

    obstacles = [o for o in _obstacles(occluded) if o.kind != "crown"]
    stations = _stations(occluded)
    for d, expect_none in ((survey, False), (occluded, True)):
        p = load_scene(d).scan.points
        st = stations[load_point_truth(d)["station"].astype(int)]
        r = np.linalg.norm(p - st, axis=1)
        unit = (p - st) / r[:, None]
        behind = np.zeros(len(p), dtype=bool)
        for o in obstacles:
            t_in, _ = _entries(o, st, unit)
            behind |= t_in < r - 0.06  # past the entry by more than ON_SURFACE_M + noise
        if expect_none:
            assert not behind.any()
        else:
            assert behind.sum() > 1000


def _rows(las: laspy.LasData) -> np.ndarray:
    xyz = np.column_stack([np.asarray(las.X), np.asarray(las.Y), np.asarray(las.Z)])
    return np.ascontiguousarray(xyz.astype(np.int64)).view("V24").ravel()


def test_the_returns_that_stay_keep_every_attribute(survey: Path, occluded: Path):
    before = laspy.read(next(survey.glob("*.las")))
    after = laspy.read(next(occluded.glob("*.las")))
    info = json.loads((occluded / "scene.json").read_text(encoding="utf-8"))["stress"]
    a, b = _rows(before), _rows(after)
    stayed = np.isin(b, a)
    gone = ~np.isin(a, b)
    # every return that did not stay moved onto an obstacle (some thinned away there)
    assert gone.sum() == info["occluded_points"] > 1000
    assert (~stayed).sum() == info["occluded_points"] - info["thinned_obstacle_points"]
    # the ones that stayed are bit-identical records, in the same order
    assert np.array_equal(before.points.array[~gone], after.points.array[stayed])
    # the moved ones are single echoes of no region
    kind = load_point_truth(occluded)["kind"]
    assert np.all(np.asarray(after.return_number)[~stayed] == 1)
    assert np.all(np.asarray(after.number_of_returns)[~stayed] == 1)
    assert np.all(kind[~stayed] == 0)
    assert len(kind) == len(after.points)


def _inside(o, p: np.ndarray, grow: float) -> np.ndarray:
    """Points inside obstacle ``o`` grown by ``grow`` metres (shrunk when negative)."""
    c, sz = np.asarray(o.center), np.asarray(o.size)
    if o.kind == "car":
        return (np.all(np.abs(p[:, :2] - c[:2]) <= sz[:2] / 2 + grow, axis=1)
                & (p[:, 2] >= c[2] - grow) & (p[:, 2] <= c[2] + sz[2] + grow))
    if o.kind == "crown":
        return np.linalg.norm((p - c) / (sz + grow), axis=1) <= 1.0
    return ((np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) <= sz[0] / 2 + grow)
            & (p[:, 2] >= c[2] - grow) & (p[:, 2] <= c[2] + sz[2] + grow))


def test_the_obstacle_returns_lie_on_the_obstacles(occluded: Path, survey: Path):
    before = laspy.read(next(survey.glob("*.las")))
    after = laspy.read(next(occluded.glob("*.las")))
    new = ~np.isin(_rows(after), _rows(before))
    p = np.column_stack([after.x, after.y, after.z])[new]
    obstacles = _obstacles(occluded)
    on = np.zeros(len(p), dtype=bool)
    deep = np.zeros(len(p), dtype=bool)
    for o in obstacles:
        on |= _inside(o, p, 0.03)
        if o.kind != "crown":  # opaque: on the surface, not inside
            deep |= _inside(o, p, -0.03)
    assert on.all() and not deep.any()
    # a crown's returns fill it (porous), not only its skin
    crowns = [o for o in obstacles if o.kind == "crown"]
    assert any(_inside(o, p, -0.5).sum() > 20 for o in crowns)
    # a thinned export thins them too: one per 5 cm voxel at most
    keys = np.floor(p / 0.05).astype(np.int64)
    assert len(np.unique(keys, axis=0)) == len(p)


def _seen_area_lost(points: np.ndarray, region, gone: np.ndarray) -> float:
    """The share of the 0.2 m cells of a window's rectangle that held its returns and
    hold none once the ``gone`` points are gone (0 for a window with no returns),
    counted here cell by cell."""
    c = np.asarray(region.rect.corners)
    eu, ev = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0]), (c[3] - c[0]) / np.linalg.norm(
        c[3] - c[0])

    def cells(idx: np.ndarray) -> set[tuple[int, int]]:
        return {(int(np.floor((q - c[0]) @ eu / 0.2)), int(np.floor((q - c[0]) @ ev / 0.2)))
                for q in points[idx]}

    before = cells(region.point_index)
    after = cells(region.point_index[~gone[region.point_index]])
    return 1 - len(after) / len(before) if before else 0.0


def test_windows_are_unseen_only_when_out_of_view(survey: Path,
                                                        occluded: Path):
    info = json.loads((occluded / "scene.json").read_text(encoding="utf-8"))["stress"]
    area = {int(k): v for k, v in info["hidden_share"].items()}
    lost = {int(k): v for k, v in info["seen_area_lost"].items()}
    assert sorted(i for i in area if max(area[i], lost[i]) >= 0.5) == info[
        "hidden_regions"]
    # the lost area: 0.2 m cells of the window's rectangle that held its returns and
    # hold none of them after the stress (counted here on the stressed truth's clouds)
    before_truth = {r.id: r for r in load_scene(survey).truth.regions}
    p0 = load_scene(survey).scan.points
    a, b = _rows(laspy.read(next(survey.glob("*.las")))), _rows(
        laspy.read(next(occluded.glob("*.las"))))
    gone = ~np.isin(a, b)
    for rid, share in lost.items():
        assert share == pytest.approx(_seen_area_lost(p0, before_truth[rid], gone), abs=1e-4)
    before, after = load_scene(survey), load_scene(occluded)
    assert [r.id for r in after.truth.regions] == [
        r.id for r in before.truth.regions if r.id not in info["hidden_regions"]]
    assert info["hidden_regions"]
    assert set(info["hidden_regions"]) <= {u.id for u in after.truth.unseen}
    assert max(lost.values()) > 0  # some window is in a shadow


def test_the_same_seed_gives_the_same_occlusion(survey: Path, occluded: Path,
                                                tmp_path: Path):
    again = stress_scene(survey, tmp_path / "again", "occlusion", seed=3)
    other = stress_scene(survey, tmp_path / "other", "occlusion", seed=4)
    a = laspy.read(next(occluded.glob("*.las"))).points.array
    assert np.array_equal(a, laspy.read(next(again.glob("*.las"))).points.array)
    assert _obstacles(other) != _obstacles(occluded)


def test_occlusion_works_on_a_one_station_scan(street: Path, tmp_path: Path):
    """A one-scan scene: every return was taken from its scanner file's position."""
    from glasscore.evaluation.simulate.occlusion import _entries

    out = stress_scene(street, tmp_path / "one", "occlusion", seed=1)
    after = load_scene(out)
    p, st = after.scan.points, after.scanner
    r = np.linalg.norm(p - st, axis=1)
    unit = (p - st) / r[:, None]
    starts = np.broadcast_to(st, p.shape)
    for o in _obstacles(out):
        if o.kind != "crown":
            assert not np.any(_entries(o, starts, unit)[0] < r - 0.06)


def test_a_car_shadows_the_wall_behind_it():
    """The ray-casting kernel on a wall 10 m away with a car 5 m out: the returns behind
    the car end on its near face, the others stay; a crown passes about exp(-G LAD L)."""
    from glasscore.evaluation.simulate.occlusion import (
        LEAF_AREA_DENSITY,
        LEAF_PROJECTION_G,
        Obstacle,
        hidden_share,
        occlude,
    )

    gx, gz = np.meshgrid(np.linspace(-4, 4, 81), np.linspace(0, 3, 31))
    wall = np.column_stack([gx.ravel(), np.full(gx.size, 10.0), gz.ravel()])
    sensor = np.array([0.0, 0.0, 1.6])
    car = Obstacle("car", (0.0, 5.0, 0.0), (4.0, 1.8, 1.5))
    out, by = occlude(wall, np.broadcast_to(sensor, wall.shape), [car],
                      np.random.default_rng(0))
    # behind the car: the ray to the wall point passes through the box (y 4.1-5.9)
    def at(y: float) -> np.ndarray:
        return sensor + (wall - sensor) * ((y - sensor[1]) / (wall[:, 1] - sensor[1]))[:, None]

    shadow = np.zeros(len(wall), dtype=bool)
    for y in np.linspace(4.1, 5.9, 181):
        shadow |= (np.abs(at(y)[:, 0]) < 2.0) & (at(y)[:, 2] < 1.5)
    front = (np.abs(at(4.1)[:, 0]) < 2.0) & (at(4.1)[:, 2] < 1.5)
    assert shadow.sum() > 200 and np.array_equal(by >= 0, shadow)
    assert np.allclose(out[front, 1], 4.1)  # on the near face
    assert np.allclose(out[shadow & ~front, 2], 1.5)  # or on the roof
    assert np.array_equal(out[~shadow], wall[~shadow])
    # a rectangle on the wall wholly in the shadow, from one station and from two
    rect = np.array([[-1, 10, 0.2], [1, 10, 0.2], [1, 10, 0.8], [-1, 10, 0.8]], float)
    assert hidden_share(rect, sensor[None], [car]) == 1.0
    assert hidden_share(rect, np.array([sensor, [12.0, 0.0, 1.6]]), [car]) == 0.0
    # a crown of radius 2 on every ray's way: it passes exp(-G LAD 4) of rays through
    # its middle
    crown = Obstacle("crown", (0.0, 5.0, 1.6), (2.0, 2.0, 2.0))
    far = np.tile([[0.0, 10.0, 1.6]], (20000, 1))
    _, by = occlude(far, np.broadcast_to(sensor, far.shape), [crown],
                    np.random.default_rng(1))
    expect = np.exp(-LEAF_PROJECTION_G * LEAF_AREA_DENSITY * 4.0)
    assert np.mean(by < 0) == pytest.approx(expect, abs=0.01)


def test_a_window_that_lost_half_its_seen_area_is_unseen(scene: Path, tmp_path: Path):
    """Under a stress that loses returns, a window that lost at least half of the area
    where the scan had its returns (0.2 m cells) is out of view: unseen in the stressed
    truth, where a detection of it counts neither way."""
    out = stress_scene(scene, tmp_path / "packets", "packets-15", seed=4)
    info = json.loads((out / "scene.json").read_text(encoding="utf-8"))["stress"]
    assert info["truth"] == 2
    before, after = load_scene(scene), load_scene(out)
    kept = np.isin(np.arange(len(before.scan.points)), _kept_rows(scene, out))
    p0 = before.scan.points
    expected = [r.id for r in before.truth.glass_regions
                if _seen_area_lost(p0, r, ~kept) >= 0.5]
    assert info["hidden_regions"] == expected
    assert expected  # this seed's packets hide one of the office's windows
    assert {u.id for u in after.truth.unseen} >= set(expected)
    assert not set(expected) & {r.id for r in after.truth.regions}


def test_a_hand_cut_window_out_of_view_keeps_the_rectangle_its_points_gave(
        scene: Path, tmp_path: Path):
    """A hand-cut region may have no corners in regions.json (its rectangle comes from
    its points): out of view, its unseen entry gets that rectangle."""
    import shutil

    cut = tmp_path / "hand_cut"
    shutil.copytree(scene, cut)
    rj = cut / "truth" / "regions.json"
    doc = json.loads(rj.read_text(encoding="utf-8"))
    for e in doc["regions"]:
        for key in ("corners", "center", "normal", "width_m", "height_m"):
            e.pop(key, None)
    rj.write_text(json.dumps(doc), encoding="utf-8")
    before = load_scene(cut)
    out = stress_scene(cut, tmp_path / "packets", "packets-15", seed=4)
    hidden = json.loads((out / "scene.json").read_text(encoding="utf-8"))["stress"][
        "hidden_regions"]
    assert hidden
    unseen = {u.id: u for u in load_scene(out).truth.unseen}
    for rid in hidden:
        r = next(r for r in before.truth.regions if r.id == rid)
        assert np.allclose(unseen[rid].rect.corners, r.rect.corners)
