"""Readers and writers: round trips per format and the shared real scans."""

from __future__ import annotations

import struct
from pathlib import Path

import laspy
import numpy as np
import pytest

from glasscore.errors import InputFileError
from glasscore.io import (
    SCAN_SUFFIXES,
    lzf_decompress,
    read_ply_properties,
    read_scan,
    read_sidecar_scanner,
    registry,
    write_labelled_las,
    write_las,
    write_ply,
)

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "realdata"
BIG = np.array([85000.0, 445000.0, 10.0])


@pytest.fixture()
def cloud():
    rng = np.random.default_rng(7)
    return rng.uniform(-20, 20, size=(1000, 3)) + BIG, rng.uniform(0, 1, 1000).astype(np.float32)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_round_trip_with_extra_dims(tmp_path, cloud, suffix):
    pts, inten = cloud
    ids = np.arange(1000, dtype=np.int32) % 5
    sc = np.linspace(0, 1, 1000, dtype=np.float32)
    path = tmp_path / f"a{suffix}"
    write_las(path, pts, intensity=inten, extra={"glass_window_id": ids, "glass_score": sc})
    back = read_scan(path)
    assert np.allclose(back.points, pts, atol=1e-4)
    assert np.allclose(back.intensity, inten, atol=1e-4)
    las = laspy.read(path)
    assert np.array_equal(las["glass_window_id"], ids)
    assert np.array_equal(las["glass_score"], sc)


def _rich_las(path: Path, n: int = 3000, *, version: str = "1.2", fmt: int = 3) -> laspy.LasData:
    """A LAS with colour, classification, GPS time, returns, a user VLR and an extra dim."""
    rng = np.random.default_rng(11)
    header = laspy.LasHeader(point_format=fmt, version=version)
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = BIG
    header.add_extra_dims([laspy.ExtraBytesParams(name="reflectance", type=np.float32)])
    header.vlrs.append(laspy.VLR(user_id="survey_crs", record_id=7, description="site grid",
                                 record_data=b"EPSG:28992"))
    las = laspy.LasData(header)
    las.x = BIG[0] + rng.uniform(-20, 20, n)
    las.y = BIG[1] + rng.uniform(-20, 20, n)
    las.z = BIG[2] + rng.uniform(-2, 2, n)
    las.intensity = rng.integers(1, 65535, n)
    las.red = rng.integers(0, 65535, n)
    las.green = rng.integers(0, 65535, n)
    las.blue = rng.integers(0, 65535, n)
    las.classification = rng.integers(0, 10, n)
    las.gps_time = np.arange(n) * 1e-3
    las.return_number = np.ones(n, dtype=np.uint8)
    las.number_of_returns = np.ones(n, dtype=np.uint8)
    las.reflectance = rng.random(n).astype(np.float32)
    las.write(path)
    return laspy.read(path)


def _glass_labels(n: int, shift: int = 0) -> dict[str, np.ndarray]:
    return {"glass_window_id": ((np.arange(n) + shift) % 4).astype(np.int32),
            "glass_score": np.linspace(0, 1, n, dtype=np.float32),
            "glass_candidate_id": ((np.arange(n) + shift) % 7).astype(np.int32)}


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_labelled_las_keeps_every_field_of_the_input(tmp_path, suffix):
    """Colour, classification, GPS time, the user's extra dimension, the VLRs and the raw
    integer coordinates survive; the labels are added; the output is LAS 1.4."""
    src = _rich_las(tmp_path / f"scan{suffix}")
    scan = read_scan(tmp_path / f"scan{suffix}")
    labels = _glass_labels(len(src.points))
    write_labelled_las(tmp_path / "out.las", scan, labels)
    out = laspy.read(tmp_path / "out.las")
    assert str(out.header.version) == "1.4" and out.header.point_format.id == 3
    for name in ("X", "Y", "Z", "intensity", "red", "green", "blue", "classification",
                 "gps_time", "reflectance", "return_number"):
        assert np.array_equal(out[name], src[name]), name
    assert np.array_equal(out.header.scales, src.header.scales)
    assert np.array_equal(out.header.offsets, src.header.offsets)
    for name, values in labels.items():
        assert np.array_equal(out[name], values), name
    vlr = out.header.vlrs.get_by_id("survey_crs", [7])
    assert len(vlr) == 1 and vlr[0].record_data == b"EPSG:28992"
    assert np.allclose(out.header.mins, src.header.mins)
    assert out.header.point_count == len(src.points)


def test_labelled_las_replaces_its_own_labels_and_filters(tmp_path):
    """Labelling glasscore's own output replaces the glass_* dimensions (no duplicates);
    ``keep`` writes only the selected points, with their own labels."""
    src = _rich_las(tmp_path / "scan.las", version="1.4", fmt=7)
    n = len(src.points)
    write_labelled_las(tmp_path / "first.las", read_scan(tmp_path / "scan.las"),
                       _glass_labels(n))
    again = read_scan(tmp_path / "first.las")
    labels = _glass_labels(n, shift=1)
    keep = np.arange(n) % 3 != 0
    write_labelled_las(tmp_path / "second.las", again, labels, keep=keep)
    out = laspy.read(tmp_path / "second.las")
    names = list(out.point_format.extra_dimension_names)
    assert names == ["reflectance", "glass_window_id", "glass_score", "glass_candidate_id"]
    assert len(out.points) == int(keep.sum())
    assert np.array_equal(out.X, src.X[keep]) and np.array_equal(out.red, src.red[keep])
    for name, values in labels.items():
        assert np.array_equal(out[name], values[keep]), name


def test_labelled_las_of_a_changed_file_writes_from_memory(tmp_path, caplog):
    """If the input file changed after it was read, its records are not copied: the
    points in memory are written (with a warning), with the labels."""
    _rich_las(tmp_path / "scan.las")
    scan = read_scan(tmp_path / "scan.las")
    _rich_las(tmp_path / "scan.las", n=10)  # replaced on disk by another scan
    labels = _glass_labels(len(scan.points))
    with caplog.at_level("WARNING"):
        write_labelled_las(tmp_path / "out.las", scan, labels)
    assert "changed since it was read" in caplog.text
    out = laspy.read(tmp_path / "out.las")
    assert len(out.points) == len(scan.points)
    assert np.allclose(np.column_stack([out.x, out.y, out.z]), scan.points, atol=1e-4)
    assert np.array_equal(out.glass_window_id, labels["glass_window_id"])


@pytest.mark.parametrize("binary", [True, False], ids=["binary", "ascii"])
def test_ply_round_trip(tmp_path, cloud, binary):
    pts, _ = cloud
    ids = (np.arange(1000) % 3).astype(np.int32)
    path = tmp_path / "a.ply"
    write_ply(path, pts, scalars={"glass_window_id": ids}, binary=binary)
    back = read_scan(path)
    assert np.allclose(back.points, pts, atol=1e-5)
    props = read_ply_properties(path)
    assert np.array_equal(props["scalar_glass_window_id"], ids)


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian"])
def test_a_ply_without_vertices_is_an_empty_cloud_not_a_short_file(tmp_path, fmt, capsys):
    # the ASCII one said "PLY has fewer vertex values than declared"
    from glasscore.cli import main

    path = tmp_path / "none.ply"
    path.write_bytes(f"ply\nformat {fmt} 1.0\nelement vertex 0\nproperty float x\n"
                     "property float y\nproperty float z\nend_header\n".encode())
    assert len(read_scan(path).points) == 0
    assert main(["detect", str(path), "--scanner", "0", "0", "0",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the cloud is empty" in err[0]


def _pcd_header(n, mode):
    return (f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\n"
            f"COUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n"
            f"DATA {mode}\n").encode()


def _lzf_literals(raw: bytes) -> bytes:
    out = bytearray()
    for i in range(0, len(raw), 32):
        chunk = raw[i:i + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
def test_pcd_modes(tmp_path, mode):
    rng = np.random.default_rng(8)
    pts = rng.uniform(-5, 5, size=(50, 3)).astype(np.float32)
    inten = rng.uniform(0, 1, 50).astype(np.float32)
    path = tmp_path / "a.pcd"
    if mode == "ascii":
        body = "\n".join(f"{x} {y} {z} {i}" for (x, y, z), i in zip(pts, inten, strict=True))
        path.write_bytes(_pcd_header(50, mode) + body.encode())
    elif mode == "binary":
        arr = np.column_stack([pts, inten]).astype("<f4")
        path.write_bytes(_pcd_header(50, mode) + arr.tobytes())
    else:
        soa = b"".join(np.ascontiguousarray(c, dtype="<f4").tobytes()
                       for c in (pts[:, 0], pts[:, 1], pts[:, 2], inten))
        comp = _lzf_literals(soa)
        path.write_bytes(_pcd_header(50, mode) + struct.pack("<II", len(comp), len(soa)) + comp)
    back = read_scan(path)
    assert np.allclose(back.points, pts, atol=1e-5)
    assert np.allclose(back.intensity, inten, atol=1e-5)


def _ascii_pcd(path: Path, pts: np.ndarray, viewpoint: str) -> None:
    body = "\n".join(f"{x} {y} {z}" for x, y, z in pts)
    path.write_text(f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                    f"COUNT 1 1 1\nWIDTH {len(pts)}\nHEIGHT 1\nVIEWPOINT {viewpoint}\n"
                    f"POINTS {len(pts)}\nDATA ascii\n{body}\n")


def test_pcd_viewpoint_is_the_scanner_and_pcls_default_gives_way_to_a_sidecar(tmp_path):
    """The VIEWPOINT is the format's own sensor origin (a ring lidar's frame carries it):
    it ranks with the E57 pose. PCL writes the identity into every file unasked, so a
    sidecar the user wrote beats that one; with no sidecar it is used."""
    from glasscore.outputs import file_position, resolve_scanner

    pts = np.random.default_rng(3).uniform(-5, 5, size=(20, 3))
    own = tmp_path / "frame.pcd"
    _ascii_pcd(own, pts, "0.5 -1 0.038 1 0 0 0")
    scan = read_scan(own)
    assert scan.scanner.tolist() == [0.5, -1.0, 0.038] and not scan.scanner_is_default
    (tmp_path / "frame.scanner.txt").write_text("9 9 9\n")
    assert file_position(scan)[1] == "viewpoint"  # the file's own origin beats the sidecar
    default = tmp_path / "map.pcd"
    _ascii_pcd(default, pts, "0 0 0 1 0 0 0")
    scan = read_scan(default)
    assert scan.scanner_is_default and file_position(scan)[1] == "viewpoint"
    (tmp_path / "map.scanner.txt").write_text("1 2 3\n")
    assert file_position(scan)[1] == "sidecar"
    assert resolve_scanner(scan).tolist() == [1.0, 2.0, 3.0]
    broken = tmp_path / "broken.pcd"
    _ascii_pcd(broken, pts, "a b c")  # not a position: the points still load
    assert read_scan(broken).scanner is None


def test_lzf_back_reference():
    # literal "abc" then a back reference of length 6 at distance 3: "abcabcabc"
    data = bytes([2]) + b"abc" + bytes([(4 << 5) | 0, 2])
    assert lzf_decompress(data, 9) == b"abcabcabc"
    with pytest.raises(InputFileError):
        lzf_decompress(data, 12)


def test_registry_holds_each_suffix_once():
    """The formats are registered in the order messages list them; a suffix taken, or
    not lower case with a dot, is refused before anything changes."""
    assert SCAN_SUFFIXES == (".las", ".laz", ".e57", ".ply", ".pcd", ".xyz", ".asc", ".txt",
                             ".pts", ".osf", ".pcap")
    assert SCAN_SUFFIXES == registry.scan_suffixes()
    multi = [s for s in SCAN_SUFFIXES if registry.reader_for(s).multi_scan]
    assert multi == [".e57", ".osf", ".pcap"]  # an Ouster recording: frames by index
    assert registry.reader_for(".foo") is None
    for suffixes in ((".new", ".ply"), (".PLY2",), ("ply2",)):
        with pytest.raises(ValueError, match="suffix"):
            registry.register(read_scan, *suffixes)
    assert registry.scan_suffixes() == SCAN_SUFFIXES


def test_text_formats_with_header(tmp_path, cloud):
    pts, inten = cloud
    path = tmp_path / "a.asc"
    rows = "\n".join(f"{x:.4f},{y:.4f},{z:.4f},{i:.4f}"
                     for (x, y, z), i in zip(pts, inten, strict=True))
    path.write_text("//X,Y,Z,Intensity\n" + rows + "\n")
    back = read_scan(path)
    assert np.allclose(back.points, pts, atol=1e-3)
    assert back.intensity is not None


def test_sidecar(tmp_path):
    (tmp_path / "s.scanner.txt").write_text("85000.5 445000.25 1.5\n")
    assert read_sidecar_scanner(tmp_path / "s.las").tolist() == [85000.5, 445000.25, 1.5]
    (tmp_path / "t.scanner.txt").write_text("only two 1 2")
    with pytest.raises(InputFileError, match="three numbers"):
        read_sidecar_scanner(tmp_path / "t.las")
    assert read_sidecar_scanner(tmp_path / "u.las") is None


@pytest.mark.parametrize(("name", "count"), [("room_scan1.pcd", 112586),
                                             ("room_scan2.pcd", 112624),
                                             ("pumpAVisualReferenceImage.e57", 155201)])
def test_shared_real_scans_load(name, count):
    path = REAL / name
    if not path.exists():
        pytest.skip(f"shared real data not found at {path}")
    scan = read_scan(path)
    assert scan.points.shape == (count, 3)
    assert np.isfinite(scan.points).all()
    if name.endswith(".e57"):
        assert scan.intensity is not None and scan.scan_count == 1
        with pytest.raises(InputFileError, match="out of range"):
            read_scan(path, scan_index=1)


@pytest.mark.parametrize("chunk", [1 << 20, 777], ids=["one-block", "many-blocks"])
def test_e57_read_in_blocks_equals_pye57_read_scan(tmp_path, monkeypatch, chunk):
    """The block-by-block E57 reader gives pye57's ``read_scan(transform=True)`` bit for
    bit: a posed scan, points flagged invalid dropped, intensities scaled."""
    pye57 = pytest.importorskip("pye57")
    import glasscore.io.e57 as e57_io

    rng = np.random.default_rng(4)
    n = 5_000
    local = rng.uniform(-5, 5, (n, 3))
    invalid = np.zeros(n, dtype=np.int8)
    invalid[::13] = 1
    path = tmp_path / "posed.e57"
    f = pye57.E57(str(path), mode="w")
    yaw = 0.7
    f.write_scan_raw({"cartesianX": local[:, 0], "cartesianY": local[:, 1],
                      "cartesianZ": local[:, 2], "intensity": rng.uniform(0, 2000, n),
                      "cartesianInvalidState": invalid},
                     rotation=np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]),
                     translation=np.array([85000.0, 445000.0, 12.0]))
    f.close()
    monkeypatch.setattr(e57_io, "E57_CHUNK", chunk)
    got = e57_io.read_e57(path, 0)
    reader = pye57.E57(str(path))
    ref = reader.read_scan(0, intensity=True, ignore_missing_fields=True, transform=True)
    want = np.column_stack([ref["cartesianX"], ref["cartesianY"], ref["cartesianZ"]])
    assert got.points.shape == (n - len(invalid[::13]), 3)
    assert np.array_equal(got.points, want)
    assert got.intensity is not None and got.intensity.max() <= 1.0
    raw = np.asarray(ref["intensity"], dtype=np.float64)
    limits = e57_io._e57_intensity_limits(reader.get_header(0))
    assert limits is not None
    lo, hi = limits
    assert hi > lo
    assert np.allclose(got.intensity, (raw - lo) / (hi - lo), atol=1e-6)


def test_return_numbers_are_read_only_where_they_can_be_echoes(tmp_path):
    """A dual-return file's numbers are read; a file whose return numbers are random
    (a shuffled or garbage field) reads as single echoes, so the detector does not
    take three quarters of its points for later echoes."""

    import glasscore
    from glasscore.io.las import plausible_returns

    rng = np.random.default_rng(0)
    n = 2_000
    dual = np.where(rng.random(n) < 0.3, 2, 1).astype(np.uint8)
    assert plausible_returns(dual)
    assert not plausible_returns(rng.integers(0, 8, n).astype(np.uint8))
    assert not plausible_returns(np.where(dual == 2, 2, 0).astype(np.uint8))
    for name, rn in (("dual", dual), ("random", rng.integers(1, 8, n).astype(np.uint8))):
        las = laspy.create(point_format=1, file_version="1.2")
        las.x, las.y, las.z = rng.uniform(-5, 5, (3, n))
        las.return_number = rn
        las.number_of_returns = np.maximum(rn, 1)
        las.write(tmp_path / f"{name}.las")
    assert np.array_equal(glasscore.read_scan(tmp_path / "dual.las").return_number, dual)
    assert glasscore.read_scan(tmp_path / "random.las").return_number is None
