"""A project of several scans: stations of a LAS, the stations file, the azimuth seam,
and ``glasscore detect`` over an E57 of posed scans and over the registered LAS."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import laspy
import numpy as np
import pytest

from glasscore.errors import InputFileError
from glasscore.frustum import grow_box, region_indices, union_bbox, wrapped_bbox
from glasscore.io import read_scan, read_stations_file, stations_of

# ----------------------------------------------------------------------------- stations


def test_stations_by_point_source_id_then_gps_gaps_then_one():
    psid = np.array([3, 3, 7, 7, 3], dtype=np.uint16)
    st = stations_of(psid, None)
    assert st.by == "point_source_id" and st.stations == (3, 7)
    assert st.ids is not None and st.ids.tolist() == [3, 3, 7, 7, 3]
    # one source id: stations from pauses in GPS time longer than a minute
    gps = np.array([0.0, 1.0, 2.0, 500.0, 501.0, 3.0, 1200.0], dtype=np.float32)
    st = stations_of(np.zeros(7, dtype=np.uint16), gps)
    assert st.by == "gps_time" and st.stations == (0, 1, 2)
    assert st.ids is not None and st.ids.tolist() == [0, 0, 0, 1, 1, 0, 2]
    # a scan's own time, without a pause, is one station; the gap is "more than 60 s"
    st = stations_of(np.zeros(3001, dtype=np.uint16), np.linspace(0, 300, 3001,
                                                                   dtype=np.float32))
    assert st.ids is None
    st = stations_of(np.zeros(3, dtype=np.uint16), np.array([0, 59, 118], dtype=np.float32))
    assert st.ids is None


def test_read_las_finds_its_stations(tmp_path: Path):
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = np.array([0.001] * 3)
    las = laspy.LasData(header)
    n = 400
    rng = np.random.default_rng(0)
    las.x, las.y, las.z = rng.uniform(0, 5, n), rng.uniform(0, 5, n), rng.uniform(0, 3, n)
    las.point_source_id = np.repeat([1, 2], n // 2).astype(np.uint16)
    las.write(tmp_path / "two.las")
    scan = read_scan(tmp_path / "two.las")
    assert scan.stations is not None and scan.stations.stations == (1, 2)
    las.point_source_id = np.zeros(n, dtype=np.uint16)
    las.write(tmp_path / "one.las")
    assert read_scan(tmp_path / "one.las").stations is None


def test_stations_file(tmp_path: Path):
    f = tmp_path / "s.csv"
    f.write_text("id,x,y,z\n# the living room\n0, 1.5, 2, 1.6\n1;3;4;1.5\n2 5 6 1.4\n")
    got = read_stations_file(f)
    assert sorted(got) == [0, 1, 2] and got[1].tolist() == [3.0, 4.0, 1.5]
    f.write_text("0,1,2,3\n0,1,2,3\n")
    with pytest.raises(InputFileError, match="given twice"):
        read_stations_file(f)
    f.write_text("0,1,2\n")
    with pytest.raises(InputFileError, match="line 1"):
        read_stations_file(f)
    with pytest.raises(InputFileError, match="does not exist"):
        read_stations_file(tmp_path / "none.csv")


# ----------------------------------------------------------------------------- the seam


def test_boxes_across_the_azimuth_seam():
    width = 100
    rows = np.array([5, 5, 6, 6])
    cols = np.array([98, 99, 0, 2])
    assert wrapped_bbox(rows, cols, width) == (98, 5, 102, 6)
    assert wrapped_bbox(rows, np.array([10, 11, 12, 14]), width) == (10, 5, 14, 6)
    assert union_bbox((97, 1, 99, 2), (0, 1, 3, 4), width) == (97, 1, 103, 4)
    assert union_bbox((10, 1, 20, 2), (30, 1, 40, 4), width) == (10, 1, 40, 4)
    assert grow_box((98, 5, 102, 6), 3, 10, width) == (95, 2, 105, 9)
    assert grow_box((1, 5, 3, 6), 3, 10, width) == (0, 2, 6, 9)  # unwrapped: clipped
    pixel = np.array([5 * width + 99, 5 * width + 1, 5 * width + 50, -1], dtype=np.int32)
    (inside,) = region_indices(pixel, [(98, 5, 102, 6)], height=10, width=width)
    assert inside.tolist() == [0, 1]


@pytest.mark.slow
def test_a_window_behind_the_seam_is_one_window():
    """The office turned so that its first window lies at azimuth 180 degrees from the
    scanner, where the panorama's first and last columns meet."""
    import glasscore
    from glasscore.evaluation.simulate import build_scene, simulate_scan

    scene = build_scene("office", seed=1)
    pane = scene.panes[0]
    d = np.asarray(pane.center) - np.asarray(scene.scanner)
    turn = 180.0 - float(np.degrees(np.arctan2(d[1], d[0])))
    scene = scene.with_transform(rotation_deg=turn)
    scan = simulate_scan(scene, step_deg=0.3, physics="real-glass-tls", seed=1)
    result = glasscore.detect(scan.points, scanner=scene.scanner_world,
                              intensity=scan.intensity)
    centre = scene.to_world(np.asarray([pane.center]))[0]
    near = [w for w in result.windows if np.linalg.norm(w.center - centre) < 0.6]
    assert len(near) == 1, [(w.width_m, w.center) for w in near]
    assert abs(near[0].width_m - pane.width_m) < 0.15
    wrapped = [c for c in result.candidates if c.bbox_px[0] > c.bbox_px[2]]
    assert wrapped  # the candidate runs across the seam (col0 > col1 in windows.json)


# ----------------------------------------------------------------------------- projects


def _glasscore(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "glasscore.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def survey(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The office surveyed from its two stations, coarse (0.4 degrees)."""
    from glasscore.evaluation.simulate import build_scene, write_building_folder

    d = tmp_path_factory.mktemp("survey") / "office"
    write_building_folder(build_scene("office", seed=1), d, step_deg=0.4,
                          physics="real-glass-tls", seed=1)
    (d / "office.scanner.txt").unlink()  # a project brings no one-scanner sidecar
    return d


@pytest.fixture(scope="module")
def e57_run(survey: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("e57run") / "out"
    proc = _glasscore("detect", survey / "office.e57", "--out", out, "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    assert "scans       2 (e57)" in proc.stdout
    return out


@pytest.mark.slow
def test_e57_project_windows_json(e57_run: Path, survey: Path):
    doc = json.loads((e57_run / "windows.json").read_text())
    truth = json.loads((survey / "truth" / "regions.json").read_text())
    assert [s["index"] for s in doc["scans"]] == [0, 1]
    sim = json.loads((survey / "scene.json").read_text())["simulation"]
    for entry, st in zip(doc["scans"], sim["stations"], strict=True):
        assert np.allclose(entry["pose"]["translation"], st["world"], atol=1e-6)
        assert entry["n_points"] == st["n_points"]
    assert doc["n_points"] == sum(s["n_points"] for s in doc["scans"])
    glass = [w for w in doc["windows"] if w["kind"] == "glass"]
    panes = [r for r in truth["regions"] if r["kind"] == "window"]
    assert len(glass) == len(panes) == 4
    for r in panes:  # each pane once, and both stations saw it
        c = np.asarray(r["center"])
        near = [w for w in glass if np.linalg.norm((np.asarray(w["center"]) - c)[[0, 2]]) < 0.15]
        assert len(near) == 1
        assert near[0]["seen_from"] == [0, 1]
    ids = {c["id"] for c in doc["candidates"]}
    assert all(w["candidate_id"] in ids for w in doc["windows"])
    assert {c["scan"] for c in doc["candidates"]} == {0, 1}


@pytest.mark.slow
def test_e57_project_labels_every_scan(e57_run: Path):
    las = laspy.read(e57_run / "office_glass.las")
    doc = json.loads((e57_run / "windows.json").read_text())
    src = np.asarray(las.point_source_id)
    assert np.bincount(src).tolist() == [s["n_points"] for s in doc["scans"]]
    wid = np.asarray(las.glass_window_id)
    for w in doc["windows"]:
        if w["kind"] != "glass":
            continue
        for scan in (0, 1):  # every scan's points of the pane carry its id
            assert np.count_nonzero((wid == w["id"]) & (src == scan)) > 20
    assert set(np.unique(wid)) <= {0, *(w["id"] for w in doc["windows"])}
    assert (e57_run / "images" / "scan_1" / "variance.png").is_file()


@pytest.mark.slow
def test_las_with_stations_gives_the_e57_windows(e57_run: Path, survey: Path,
                                                 tmp_path: Path):
    out = tmp_path / "las"
    proc = _glasscore("detect", survey / "office.las", "--out", out,
                      "--stations", survey / "office.stations.csv", "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    a = json.loads((e57_run / "windows.json").read_text())["windows"]
    b = json.loads((out / "windows.json").read_text())
    assert b["scans_by"] == "point_source_id"
    assert len(a) == len(b["windows"])
    for wa in a:
        d = min(np.linalg.norm(np.asarray(wa["center"]) - np.asarray(wb["center"]))
                for wb in b["windows"])
        assert d < 0.05
    las = laspy.read(out / "office_glass.las")  # the input's records, labelled
    assert las.header.point_count == b["n_points"]
    assert np.asarray(las.gps_time).max() > 0  # a field of the input, kept


@pytest.mark.slow
def test_las_without_positions_estimates_each_station(e57_run: Path, survey: Path,
                                                      tmp_path: Path):
    out = tmp_path / "nopos"
    proc = _glasscore("detect", survey / "office.las", "--out", out, "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "windows.json").read_text())
    sim = json.loads((survey / "scene.json").read_text())["simulation"]
    for entry, st in zip(doc["scans"], sim["stations"], strict=True):
        assert entry["scanner_info"]["source"] == "estimated"
        assert np.linalg.norm(np.asarray(entry["scanner"]) - st["world"]) < 0.1
    a = json.loads((e57_run / "windows.json").read_text())["windows"]
    assert len(doc["windows"]) == len(a)
    for wa in a:
        d = min(np.linalg.norm(np.asarray(wa["center"]) - np.asarray(wb["center"]))
                for wb in doc["windows"])
        assert d < 0.1


@pytest.mark.slow
def test_resume_reuses_the_scans(e57_run: Path, survey: Path, tmp_path: Path):
    out = tmp_path / "again"
    import shutil

    shutil.copytree(e57_run, out)
    before = json.loads((out / "windows.json").read_text())
    proc = _glasscore("detect", survey / "office.e57", "--out", out, "--resume",
                      "--labels", "per-scan")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "windows.json").read_text())
    assert all(s.get("resumed") for s in doc["scans"])
    assert [w["center"] for w in doc["windows"]] == [w["center"] for w in before["windows"]]
    assert (out / "scans" / "office_scan0_glass.las").is_file()
    assert (out / "scans" / "office_scan1_glass.ply").is_file()
    # without --resume (or --overwrite) the full folder is refused
    proc = _glasscore("detect", survey / "office.e57", "--out", out)
    assert proc.returncode == 2 and proc.stderr.startswith("error: ")


@pytest.mark.slow
def test_a_failing_station_is_named_and_the_others_kept(survey: Path, tmp_path: Path):
    csv = tmp_path / "bad.csv"
    rows = survey.joinpath("office.stations.csv").read_text().splitlines()
    rows[2] = "1,500.0,500.0,1.5"  # station 1 put far from its points
    csv.write_text("\n".join(rows) + "\n")
    out = tmp_path / "out"
    proc = _glasscore("detect", survey / "office.las", "--out", out, "--stations", csv,
                      "--workers", "1")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "station 1" in proc.stderr
    assert "--resume" in proc.stderr and not (out / "windows.json").exists()
    proc = _glasscore("detect", survey / "office.las", "--out", out, "--stations", csv,
                      "--resume", "--skip-failed")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "windows.json").read_text())
    assert [s["index"] for s in doc["scans"]] == [0] and doc["scans"][0]["resumed"]
    assert doc["scans_failed"][0]["index"] == 1


@pytest.mark.slow
@pytest.mark.parametrize("args, message", [
    (["office.las", "--stations", "missing.csv"], "does not exist"),
    (["office.e57", "--scan-index", "5"], "out of range"),
    (["office.e57", "--scanner", "0", "0", "0"], "--scan-index I"),
])
def test_project_errors(survey: Path, tmp_path: Path, args: list[str], message: str):
    out = tmp_path / "out"
    proc = _glasscore("detect", survey / args[0], *args[1:], "--out", out)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1
    assert message in proc.stderr
    assert not out.exists() or not any(p for p in out.iterdir() if not p.name.startswith("."))


def test_simulate_cli_writes_a_survey(tmp_path: Path):
    out = tmp_path / "s"
    proc = subprocess.run([sys.executable, "-m", "glasscore.evaluation.simulate", "office",
                           "--stations", "2", "--step", "1.0", "--physics", "real-glass-tls",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = (out / "office.stations.csv").read_text().split()
    assert rows[0] == "id,x,y,z" and len(rows) == 3
    sim = json.loads((out / "scene.json").read_text())["simulation"]
    las = laspy.read(out / "office.las")
    assert np.bincount(np.asarray(las.point_source_id)).tolist() == [
        s["n_points"] for s in sim["stations"]]
    import pye57

    e57 = pye57.E57(str(out / "office.e57"))
    assert e57.scan_count == 2
    assert np.allclose(e57.get_header(1).translation, sim["stations"][1]["world"])
    proc = subprocess.run([sys.executable, "-m", "glasscore.evaluation.simulate", "office",
                           "--stations", "5", "--out", str(tmp_path / "t")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "has 2 station(s)" in proc.stderr


# ----------------------------------------------------------------------------- mobile runs


def test_trajectory_file(tmp_path: Path):
    from glasscore.io import read_trajectory_file

    f = tmp_path / "t.csv"
    f.write_text("time,x,y,z,qx,qy,qz,qw\n0.0,0,0,1.5,0,0,0,1\n1.0,1,0,1.5,0,0,0,1\n")
    t, xyz = read_trajectory_file(f)
    assert t.tolist() == [0.0, 1.0] and xyz[1].tolist() == [1.0, 0.0, 1.5]
    f.write_text("0,0,0,1\n0,1,0,1\n")
    with pytest.raises(InputFileError, match="increase"):
        read_trajectory_file(f)
    f.write_text("0,0,0\n1,1,0\n")
    with pytest.raises(InputFileError, match="line 1"):
        read_trajectory_file(f)


@pytest.mark.slow
def test_mobile_run_finds_the_office_windows(tmp_path: Path):
    from glasscore.evaluation.simulate import build_scene, write_mobile_folder

    scene = build_scene("office", seed=2)
    run = tmp_path / "run"
    write_mobile_folder(scene, run, start=scene.scanner, end=scene.stations[0],
                        physics="real-glass-64", seed=2)
    out = tmp_path / "out"
    proc = _glasscore("detect", run / "office.las", "--trajectory", run / "office.trajectory.csv",
                      "--out", out, "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "windows.json").read_text())
    assert doc["scans_by"] == "trajectory" and len(doc["scans"]) >= 15
    truth = json.loads((run / "truth" / "regions.json").read_text())["regions"]
    glass = [w for w in doc["windows"] if w["kind"] == "glass"]
    for r in truth:  # every pane once, seen from many slices
        c = np.asarray(r["center"])
        near = [w for w in glass if np.linalg.norm((np.asarray(w["center"]) - c)[[0, 2]]) < 0.2]
        assert len(near) == 1 and len(near[0]["seen_from"]) >= 5
    # a trajectory from another time base is refused
    bad = tmp_path / "late.csv"
    bad.write_text("time,x,y,z\n1000,0,0,1.5\n1001,1,0,1.5\n")
    proc = _glasscore("detect", run / "office.las", "--trajectory", bad, "--out",
                      tmp_path / "o2")
    assert proc.returncode == 2 and "time base" in proc.stderr


@pytest.mark.slow
def test_las_stations_by_gps_time_gaps(survey: Path, tmp_path: Path):
    """The registered LAS without point_source_id: the pauses in GPS time between the
    stations tell them apart, and every station's position is estimated."""
    las = laspy.read(survey / "office.las")
    las.point_source_id = np.zeros(len(las.points), dtype=np.uint16)
    las.write(tmp_path / "office.las")
    out = tmp_path / "out"
    proc = _glasscore("detect", tmp_path / "office.las", "--out", out, "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "windows.json").read_text())
    assert doc["scans_by"] == "gps_time" and [s["index"] for s in doc["scans"]] == [0, 1]
    sim = json.loads((survey / "scene.json").read_text())["simulation"]
    for entry, st in zip(doc["scans"], sim["stations"], strict=True):
        assert entry["n_points"] == st["n_points"]
        assert np.linalg.norm(np.asarray(entry["scanner"]) - st["world"]) < 0.1
    assert any(len(w["seen_from"]) == 2 for w in doc["windows"])


def test_a_second_run_at_the_same_time_gives_no_dashboard_warning():
    """Two runs at once (or any program on Dask's dashboard port 8787) once printed
    "UserWarning: Port 8787 is already in use" into the one-line error contract; the
    local cluster now takes a free port for its (unused) dashboard."""
    import socket

    from glasscore import building

    holder = socket.socket()
    try:
        holder.bind(("", 8787))
        holder.listen()
    except OSError:
        pass  # someone holds it already: the same situation
    try:
        with building.dask_client(workers=1, scheduler=None, memory_limit=None) as client:
            assert client.submit(sum, [1, 2]).result() == 3
    finally:
        holder.close()


@pytest.mark.slow
def test_labelled_parts_written_in_blocks_are_the_same(survey: Path,
                                                       tmp_path: Path, monkeypatch):
    """Each scan's labelled records go into the project's files block by block: with
    blocks of 5,000 points the LAS, the PLY and the clean LAS are the same bytes."""
    runs = {}
    for name, block in (("whole", ""), ("blocks", "5000")):
        monkeypatch.setenv("GLASSCORE_PART_BLOCK", block)
        out = tmp_path / name
        proc = _glasscore("detect", survey / "office.e57", "--out", out, "--workers", "1",
                          "--clean")
        assert proc.returncode == 0, proc.stderr
        runs[name] = out
    for f in ("office_glass.las", "office_clean.las"):
        a, b = laspy.read(runs["whole"] / f), laspy.read(runs["blocks"] / f)
        assert len(a.points) > 5000 * 3
        assert a.points.array.tobytes() == b.points.array.tobytes()
    ply = [(runs[k] / "office_glass.ply").read_bytes() for k in ("whole", "blocks")]
    assert ply[0] == ply[1]
