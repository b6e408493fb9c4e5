"""Damaged files of every format end in one ``error:`` line and exit 2, never a traceback.

Each sample (LAS, LAZ, E57, PLY in both encodings, PCD, text) is truncated at several
lengths and has bytes flipped at seeded places; the budget is fixed (``CASES`` per
format). A damaged file may still be readable (a flipped byte inside a coordinate):
then the run must succeed. Either way the input is left as it was, and a failed run
writes no ``--out``.
"""

from __future__ import annotations

import hashlib
import struct
from pathlib import Path

import numpy as np
import pytest

from glasscore.cli import main
from glasscore.io import write_las, write_ply
from tests.glasscore.synthetic import scan_hole_room
from tests.glasscore.test_io import _lzf_literals

#: Damaged variants per format: truncations at these shares of the file, then flips.
TRUNCATE_AT = (0.0, 0.01, 0.05, 0.1, 0.3, 0.5, 0.9, 0.999)
FLIPS = 12
SEED = 16


@pytest.fixture(scope="module")
def samples(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    pts, scanner = scan_hole_room(step_deg=1.0, seed=3)
    inten = np.random.default_rng(1).uniform(0.1, 0.9, len(pts))
    d = tmp_path_factory.mktemp("samples")
    out = {}
    for name in ("scan.las", "scan.laz"):
        write_las(d / name, pts, intensity=inten)
        out[name] = d / name
    write_ply(d / "binary.ply", pts, binary=True)
    write_ply(d / "ascii.ply", pts, binary=False)
    out["binary.ply"], out["ascii.ply"] = d / "binary.ply", d / "ascii.ply"
    f32 = pts.astype(np.float32)
    header = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
              f"COUNT 1 1 1\nWIDTH {len(f32)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
              f"POINTS {len(f32)}\nDATA binary\n").encode()
    (d / "scan.pcd").write_bytes(header + f32.tobytes())
    out["scan.pcd"] = d / "scan.pcd"
    # binary_compressed (LZF, as the real PCL room scans): fields one after another
    soa = b"".join(np.ascontiguousarray(f32[:, k]).tobytes() for k in range(3))
    comp = _lzf_literals(soa)
    (d / "lzf.pcd").write_bytes(header.replace(b"DATA binary", b"DATA binary_compressed")
                                + struct.pack("<II", len(comp), len(soa)) + comp)
    out["lzf.pcd"] = d / "lzf.pcd"
    np.savetxt(d / "scan.xyz", pts, fmt="%.4f")
    out["scan.xyz"] = d / "scan.xyz"
    pye57 = pytest.importorskip("pye57")
    e57 = pye57.E57(str(d / "scan.e57"), mode="w")
    try:
        e57.write_scan_raw({"cartesianX": pts[:, 0] - scanner[0],
                            "cartesianY": pts[:, 1] - scanner[1],
                            "cartesianZ": pts[:, 2] - scanner[2]},
                           name="station 0", rotation=np.array([1.0, 0.0, 0.0, 0.0]),
                           translation=np.asarray(scanner, dtype=np.float64))
    finally:
        e57.close()
    out["scan.e57"] = d / "scan.e57"
    for p in out.values():  # every sample has its position beside it
        p.with_suffix(".scanner.txt").write_text(" ".join(f"{v:.4f}" for v in scanner))
    return out


def _variants(data: bytes) -> list[tuple[str, bytes]]:
    rng = np.random.default_rng(SEED)
    out = [(f"cut at {f:.1%}", data[:int(len(data) * f)]) for f in TRUNCATE_AT]
    for k in range(FLIPS):
        buf = bytearray(data)
        # the first flips land in the header, where a file says how much data follows
        at = rng.integers(0, min(len(buf), 512) if k < FLIPS // 2 else len(buf), 4)
        for i in at:
            buf[i] ^= 1 << int(rng.integers(0, 8))
        out.append((f"bytes flipped at {sorted(int(i) for i in at)}", bytes(buf)))
    return out


@pytest.mark.parametrize("name", ["scan.las", "scan.laz", "scan.e57", "binary.ply",
                                  "ascii.ply", "scan.pcd", "lzf.pcd", "scan.xyz"])
def test_damaged_files_give_one_error_line_or_a_result(samples, name, tmp_path, capsys):
    good = samples[name].read_bytes()
    failed = 0
    for k, (what, data) in enumerate(_variants(good)):
        path = tmp_path / name
        path.write_bytes(data)
        path.with_suffix(".scanner.txt").write_text(
            samples[name].with_suffix(".scanner.txt").read_text())
        digest = hashlib.sha256(data).hexdigest()
        out = tmp_path / f"out-{k}"
        try:
            code = main(["detect", str(path), "--out", str(out), "--no-progress",
                         "--preset", "physics"])
        except BaseException as exc:  # the point: nothing escapes main
            pytest.fail(f"{name}, {what}: {type(exc).__name__} escaped: {exc}")
        _, err = capsys.readouterr()
        assert code in (0, 2), f"{name}, {what}: exit {code}"
        assert "Traceback" not in err
        assert hashlib.sha256(path.read_bytes()).hexdigest() == digest  # input unchanged
        if code == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: "), f"{name}, {what}: {err}"
            assert not out.exists()
            failed += 1
    assert failed >= 3  # the truncations at least are refused


def test_points_without_coordinates_keep_their_rows_in_the_las(samples, tmp_path, capsys):
    """A PCD's invalid points are NaN; LAS has no NaN, so they are written at the
    offset and flagged withheld, and every row of the input keeps its label."""
    import laspy

    pts, scanner = scan_hole_room(step_deg=1.0, seed=3)
    pts = pts.astype(np.float32)
    pts[::7] = np.nan
    header = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
              f"COUNT 1 1 1\nWIDTH {len(pts)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
              f"POINTS {len(pts)}\nDATA binary\n").encode()
    path = tmp_path / "nan.pcd"
    path.write_bytes(header + pts.tobytes())
    out = tmp_path / "out"
    assert main(["detect", str(path), "--out", str(out), "--no-progress",
                 "--scanner", *map(str, scanner)]) == 0
    capsys.readouterr()
    las = laspy.read(out / "nan_glass.las")
    assert len(las.points) == len(pts)
    np.testing.assert_array_equal(np.asarray(las.withheld, dtype=bool), np.isnan(pts[:, 0]))
    assert np.all(np.asarray(las.glass_window_id)[np.isnan(pts[:, 0])] == 0)


_RNG = np.random.default_rng(0)
DEGENERATE = {
    "a line": np.column_stack([np.linspace(0, 10, 5000), np.zeros(5000), np.zeros(5000)]),
    "a plane": np.column_stack([_RNG.uniform(-5, 5, 20000), _RNG.uniform(-5, 5, 20000),
                                np.zeros(20000)]),
    "two points": np.array([[1.0, 0, 0], [2.0, 0, 0]]),
    "scattered points and one far away": np.vstack([_RNG.uniform(-5, 5, (5000, 3)),
                                                    [[1e7, 0, 0]]]),
    "a sphere around the scanner": (lambda v: 5 * v / np.linalg.norm(v, axis=1)[:, None])(
        _RNG.normal(size=(50000, 3))),
}


@pytest.mark.parametrize("what", list(DEGENERATE))
@pytest.mark.parametrize("scanner", [None, (0.0, 0.0, 0.0)])
def test_degenerate_geometry_is_a_result_or_one_error_line(what, scanner, tmp_path, capsys):
    path = tmp_path / "scan.las"
    write_las(path, DEGENERATE[what])
    args = ["detect", str(path), "--out", str(tmp_path / "out"), "--no-progress"]
    if scanner is not None:
        args += ["--scanner", *map(str, scanner)]
    try:
        code = main(args)
    except BaseException as exc:  # the point: nothing escapes main
        pytest.fail(f"{what}: {type(exc).__name__} escaped: {exc}")
    _, err = capsys.readouterr()
    assert code in (0, 2) and "Traceback" not in err
    # at most one line: the error, or the warning that the scanner-free method ran
    assert len(err.strip().splitlines()) <= 1, err
