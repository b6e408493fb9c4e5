"""The Ouster reader (glasscore/io/ouster.py): recordings that ouster-sdk itself writes
(OSF through its writer, pcap from its packets plus the sensor's JSON), both returns,
the frame choice, the missing extra, ``glasscore detect`` end to end, and the shared
real OSF frame against the PCD its authors decoded from it (skipped where the shared
data is absent)."""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

import laspy
import numpy as np
import pytest

from glasscore.cli import main
from glasscore.errors import InputFileError
from glasscore.io import read_scan

sdk = pytest.importorskip("ouster.sdk", reason="ouster-sdk (glasscore[ouster]) not installed")
from ouster.sdk import core, osf, pcap  # noqa: E402

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "realdata" / "lidar"
OS0_OSF = REAL / "raw" / "ouster_os0-128_residential_street_osf" / "single_scan_016.osf"
OS0_PCD = REAL / "ouster_os0-128_residential_street_osf.pcd"
OS1_OSF = REAL / "raw" / "ouster_os1-128_industrial_street_osf" / "pose_delta_2_128.osf"

#: A room 10 x 6 x 3 m around the sensor (1 m above the floor), metres.
ROOM_LO, ROOM_HI = np.array([-5.0, -3.0, -1.0]), np.array([5.0, 3.0, 2.0])
#: A window in the +y wall: x and z extent (metres); beyond it a facade 4 m further out.
WINDOW_X, WINDOW_Z = (-1.0, 1.0), (-0.5, 0.6)


def _info(*, dual: bool = True) -> core.SensorInfo:
    info = core.SensorInfo.from_default(core.LidarMode._1024x10)
    info.format.udp_profile_lidar = (core.UDPProfileLidar.RNG19_RFL8_SIG16_NIR16_DUAL if dual
                                     else core.UDPProfileLidar.RNG19_RFL8_SIG16_NIR16)
    info.config.udp_port_lidar = 7502
    info.config.udp_port_imu = 7503
    return info


def _rays(info: core.SensorInfo) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's beam origin and unit direction (destaggered, H x W x 3), from the
    SDK's own table: the points at 1 m and 2 m lie on the ray."""
    h, w = info.format.pixels_per_column, info.format.columns_per_frame
    lut = core.XYZLut(info, use_extrinsics=True)
    one = core.destagger(info, lut(np.full((h, w), 1000, np.uint32)))
    two = core.destagger(info, lut(np.full((h, w), 2000, np.uint32)))
    d = two - one
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    return one - d, d


def _box_range(origin: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d > 0, (hi - origin) / d, np.where(d < 0, (lo - origin) / d, np.inf))
    return t.min(axis=2)


def _room_frame(info: core.SensorInfo, *, frame_id: int = 1, shift_m: float = 0.0):
    """A frame of the room (walls ``shift_m`` further out): ranges in mm, staggered as
    the SDK stores them. Rays through the window return from the facade behind it (first
    return) and, one pixel in three, weakly from the pane first with the facade second.
    Returns the frame and the destaggered first and second range images."""
    origin, d = _rays(info)
    lo, hi = ROOM_LO - shift_m, ROOM_HI + shift_m
    t = _box_range(origin, d, lo, hi)
    hit = origin + d * t[..., None]
    window = ((np.abs(hit[..., 1] - hi[1]) < 1e-6) & (hit[..., 0] > WINDOW_X[0])
              & (hit[..., 0] < WINDOW_X[1]) & (hit[..., 2] > WINDOW_Z[0])
              & (hit[..., 2] < WINDOW_Z[1]))
    behind = (hi[1] + 4.0 - origin[..., 1]) / d[..., 1]
    pane = window & (np.arange(t.size).reshape(t.shape) % 3 == 0)
    r1 = np.where(window & ~pane, behind, t)
    r2 = np.where(pane, behind, 0.0)
    refl1 = np.where(pane, 4, np.where(window, 60, 120))
    r1_mm = np.round(r1 * 1000).astype(np.uint32)
    r2_mm = np.round(r2 * 1000).astype(np.uint32)
    frame = core.LidarFrame(info)
    for name, img in (("RANGE", r1_mm), ("RANGE2", r2_mm), ("REFLECTIVITY", refl1),
                      ("REFLECTIVITY2", np.where(pane, 50, 0)), ("SIGNAL", refl1 * 10),
                      ("SIGNAL2", np.where(pane, 500, 0))):
        if frame.has_field(name):
            field = frame.field(name)
            field[:] = core.destagger(info, img.astype(field.dtype), inverse=True)
    frame.status[:] = 1
    frame.timestamp[:] = 10**9 + np.arange(frame.w) * 100_000
    frame.measurement_id[:] = np.arange(frame.w)
    frame.frame_id = frame_id
    return frame, r1_mm, r2_mm


def _write_osf(path: Path, info: core.SensorInfo, frames) -> Path:
    writer = osf.Writer(str(path), info)
    for frame in frames:
        writer.save(0, frame)
    writer.close()
    return path


@pytest.fixture(scope="module")
def room_osf(tmp_path_factory) -> tuple[Path, np.ndarray, np.ndarray]:
    info = _info()
    frame, r1, r2 = _room_frame(info)
    path = _write_osf(tmp_path_factory.mktemp("osf") / "room.osf", info, [frame])
    return path, r1, r2


def test_osf_gives_both_returns_as_las_return_numbers(room_osf):
    path, r1, r2 = room_osf
    scan = read_scan(path)
    n1, n2 = int(np.count_nonzero(r1)), int(np.count_nonzero(r2))
    assert n2 > 100  # the pane pixels
    assert scan.points.shape == (n1 + n2, 3)
    assert scan.points.dtype == np.float64
    assert np.count_nonzero(scan.return_number == 1) == n1
    assert np.count_nonzero(scan.return_number == 2) == n2
    # both points of a pixel with a second return: number_of_returns 2; the rest 1
    assert np.count_nonzero(scan.number_of_returns == 2) == 2 * n2
    assert np.count_nonzero(scan.number_of_returns == 1) == n1 - n2
    assert np.all(scan.number_of_returns[scan.return_number == 2] == 2)


def test_osf_points_lie_at_their_range_from_the_lidar_origin(room_osf):
    path, r1, r2 = room_osf
    scan = read_scan(path)
    info = _info()
    origin = np.asarray(info.lidar_to_sensor_transform)[:3, 3] / 1000
    np.testing.assert_allclose(scan.scanner, origin)
    assert scan.scanner_source == "viewpoint" and not scan.scanner_is_default
    # first returns first, row by row in destaggered order; then the second returns
    ranges = np.concatenate([r1[r1 > 0], r2[r2 > 0]]) / 1000
    dist = np.linalg.norm(scan.points - scan.scanner, axis=1)
    # ranges start at the beam origin, a few centimetres off the lidar origin
    assert np.max(np.abs(dist - ranges)) < 0.05
    # the room's points are on its walls (1 mm range quantisation)
    first = scan.points[scan.return_number == 1]
    on_wall = np.min(np.abs(np.concatenate([first - ROOM_LO, first - ROOM_HI], axis=1)), axis=1)
    assert np.mean(on_wall < 0.005) > 0.95


def test_osf_intensity_is_reflectivity_over_255(room_osf):
    path, _, _ = room_osf
    scan = read_scan(path)
    assert scan.intensity is not None and scan.intensity.dtype == np.float32
    np.testing.assert_allclose(np.unique(scan.intensity), np.array([4, 50, 60, 120]) / 255,
                               rtol=1e-6)
    # the second returns (behind the pane) have their own reflectivity, 50
    np.testing.assert_allclose(scan.intensity[scan.return_number == 2], 50 / 255, rtol=1e-6)


def test_single_return_recording_has_no_return_numbers(tmp_path):
    info = _info(dual=False)
    frame, r1, _ = _room_frame(info)
    scan = read_scan(_write_osf(tmp_path / "single.osf", info, [frame]))
    assert scan.points.shape == (np.count_nonzero(r1), 3)
    assert scan.return_number is None and scan.number_of_returns is None


def test_pixels_without_a_return_are_left_out(tmp_path):
    info = _info()
    frame, r1, _ = _room_frame(info)
    rng = frame.field("RANGE")
    rng[:, ::2] = 0  # every other measurement block returned nothing
    scan = read_scan(_write_osf(tmp_path / "gaps.osf", info, [frame]))
    assert np.count_nonzero(scan.return_number == 1) == np.count_nonzero(rng)
    assert np.count_nonzero(rng) < 0.6 * np.count_nonzero(r1)


def test_scan_index_picks_a_frame_and_more_frames_are_announced(tmp_path, caplog):
    info = _info()
    frames = [_room_frame(info, frame_id=i + 1, shift_m=0.5 * i)[0] for i in range(3)]
    path = _write_osf(tmp_path / "drive.osf", info, frames)
    with caplog.at_level(logging.WARNING, logger="glasscore.io"):
        first = read_scan(path)
    assert "drive.osf holds more than one frame: read frame 0" in caplog.text
    third = read_scan(path, scan_index=2)
    assert third.scan_index == 2
    # the third frame's room is 1 m wider: its farthest wall point is ~1 m farther out
    assert np.max(np.abs(third.points[:, 0])) == pytest.approx(
        np.max(np.abs(first.points[:, 0])) + 1.0, abs=0.01)
    with pytest.raises(InputFileError, match=r"--scan-index 3 is out of range: 'drive.osf' "
                                             r"holds 3 frame\(s\), valid indices 0..2"):
        read_scan(path, scan_index=3)


def test_one_frame_gives_no_warning(room_osf, caplog):
    with caplog.at_level(logging.WARNING, logger="glasscore.io"):
        read_scan(room_osf[0])
    assert "more than one frame" not in caplog.text


def test_pcap_with_its_json_reads_like_the_osf(tmp_path, room_osf):
    info = _info()
    frame, _, _ = _room_frame(info)
    packets = core.frame_to_packets(frame, core.PacketFormat(info), info.init_id, int(info.sn))
    pcap.record(packets, str(tmp_path / "drive.pcap"))
    (tmp_path / "drive.json").write_text(info.to_json_string(), encoding="utf-8")
    from_pcap = read_scan(tmp_path / "drive.pcap")
    from_osf = read_scan(room_osf[0])
    np.testing.assert_array_equal(from_pcap.points, from_osf.points)
    np.testing.assert_array_equal(from_pcap.return_number, from_osf.return_number)
    np.testing.assert_array_equal(from_pcap.intensity, from_osf.intensity)


def test_pcap_without_its_json_is_refused(tmp_path):
    (tmp_path / "drive.pcap").write_bytes(b"\xd4\xc3\xb2\xa1" + bytes(20))
    with pytest.raises(InputFileError, match=r"'drive.pcap': an Ouster pcap is decoded with "
                                             r"its sensor metadata, expected as 'drive.json'"):
        read_scan(tmp_path / "drive.pcap")


def test_corrupt_osf_is_one_clear_error(tmp_path):
    (tmp_path / "bad.osf").write_bytes(b"not an osf file at all" * 10)
    with pytest.raises(InputFileError, match=r"cannot read 'bad.osf' as an Ouster recording"):
        read_scan(tmp_path / "bad.osf")


def test_missing_extra_names_it(tmp_path, monkeypatch, capsys):
    """Without ouster-sdk (a None in sys.modules makes its import fail)."""
    path = tmp_path / "a.osf"
    path.write_bytes(b"x")
    for name in [m for m in sys.modules if m == "ouster" or m.startswith("ouster.")]:
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.setitem(sys.modules, "ouster.sdk", None)
    with pytest.raises(InputFileError, match=r"reading 'a.osf' needs ouster-sdk.*"
                                             r"pip install 'glasscore\[ouster\]'"):
        read_scan(path)
    code = main(["detect", str(path), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: ") and "glasscore[ouster]" in err[0]


def test_detect_on_an_osf_runs_the_ray_method_from_the_lidar_origin(room_osf, tmp_path,
                                                                      capsys):
    path, _, _ = room_osf
    scan = read_scan(path)
    out = tmp_path / "out"
    assert main(["detect", str(path), "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    doc = json.loads((out / "windows.json").read_text(encoding="utf-8"))
    assert doc["preset"] == "physics"
    assert doc["scanner_info"]["source"] == "viewpoint"
    assert "hidden_share" not in doc["scanner_info"]
    np.testing.assert_allclose(doc["scanner"], scan.scanner)
    assert doc["n_points"] == len(scan.points)
    las = laspy.read(out / "room_glass.las")
    assert len(las.points) == len(scan.points)  # every point, both returns, kept
    np.testing.assert_allclose(np.column_stack([las.x, las.y, las.z]), scan.points,
                               atol=1e-4)
    np.testing.assert_array_equal(np.asarray(las.return_number), scan.return_number)
    np.testing.assert_array_equal(np.asarray(las.number_of_returns), scan.number_of_returns)
    # the window in the +y wall is found there
    glass = [w for w in doc["windows"] if w["kind"] == "glass"]
    assert glass, doc["windows"]
    centre = np.array(glass[0]["center"])
    assert centre[1] == pytest.approx(ROOM_HI[1], abs=0.2)
    assert WINDOW_X[0] - 0.2 < centre[0] < WINDOW_X[1] + 0.2


def _real(path: Path) -> Path:
    if not path.is_file():
        pytest.skip(f"shared real data not found at {path}")
    return path


def test_real_osf_first_returns_equal_the_pcd_decoded_from_it():
    """The OS0-128 frame's authors decoded it to PCD with ouster-sdk 1.0.1 (XYZLut
    without extrinsics, destaggered, NaN where no return; intensity = reflectivity)."""
    scan = read_scan(_real(OS0_OSF))
    pcd = read_scan(_real(OS0_PCD))
    valid = np.all(np.isfinite(pcd.points), axis=1)
    first = scan.return_number == 1
    assert np.count_nonzero(first) == np.count_nonzero(valid) == 101_762
    gap = np.linalg.norm(scan.points[first] - pcd.points[valid], axis=1)
    assert gap.max() < 1e-4  # float32 in the PCD
    np.testing.assert_allclose(scan.scanner, pcd.scanner)  # VIEWPOINT 0 0 0.038195
    assert pcd.intensity is not None and scan.intensity is not None
    np.testing.assert_allclose(scan.intensity[first], pcd.intensity[valid], atol=1e-6)
    assert np.count_nonzero(scan.return_number == 2) == 6_447


def test_real_two_sensor_osf_reads_each_sensor_as_a_frame():
    path = _real(OS1_OSF)
    a, b = read_scan(path, scan_index=0), read_scan(path, scan_index=1)
    assert [np.count_nonzero(s.return_number == r) for s in (a, b) for r in (1, 2)] == [
        203_569, 7_951, 218_421, 11_862]
    assert a.intensity is not None  # reflectivity; this recording has no SIGNAL field
    with pytest.raises(InputFileError, match="holds 2 frame"):
        read_scan(path, scan_index=2)


def test_detect_on_the_real_osf_runs_from_its_lidar_origin(tmp_path, capsys):
    path = _real(OS0_OSF)
    out = tmp_path / "out"
    assert main(["detect", str(path), "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    doc = json.loads((out / "windows.json").read_text(encoding="utf-8"))
    assert doc["preset"] == "physics"
    assert doc["scanner_info"] == {"source": "viewpoint"}  # no "hidden_share": explained
    assert doc["scanner"] == pytest.approx([0.0, 0.0, 0.038195])
    assert doc["n_points"] == 101_762 + 6_447
    assert len(laspy.read(out / "single_scan_016_glass.las").points) == doc["n_points"]


def test_detect_runs_one_frame_at_a_time(room_osf, tmp_path, capsys):
    code = main(["detect", str(room_osf[0]), "--scan-index", "0", "--scan-index", "1",
                 "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "'room.osf' is an Ouster recording: one frame runs at a time" in err[0]


def test_truncated_osf_is_one_error_line_even_from_the_sdk(room_osf, tmp_path, capfd):
    """The SDK's own warnings (a discarded incomplete chunk) print from C++ to the
    process's stderr: the command line leaves only its one error line there."""
    data = room_osf[0].read_bytes()
    path = tmp_path / "cut.osf"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputFileError, match=r"'cut\.osf' holds no complete frame"):
        read_scan(path)
    capfd.readouterr()
    code = main(["detect", str(path), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2
    assert err == ["error: 'cut.osf' holds no complete frame: the recording is empty or "
                   "truncated"]


def test_a_bug_in_the_reader_is_reported_as_a_bug_not_as_a_bad_file(room_osf, tmp_path,
                                                                    monkeypatch, capsys):
    """A mistake in our own frame code is no fault of the recording: the bug status."""
    from glasscore.errors import BUG_STATUS
    from glasscore.io import ouster

    def broken(*args, **kwargs):
        raise AttributeError("'NoneType' object has no attribute 'field'")

    path, _, _ = room_osf
    monkeypatch.setattr(ouster, "_frame_scan", broken)
    code = main(["detect", str(path), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == BUG_STATUS, err
    assert "bug" in err and not (tmp_path / "out").exists()
