"""Every output path keeps every input point and attribute (property tests).

Each example runs ``glasscore detect`` as a user would, on one of the project's kinds of
input, and checks the outputs against the input itself:

- the labelled LAS holds every input point, in the input's order; from a LAS input its
  raw integer coordinates, every field and extra byte bit-identical, and the input's
  scales, offsets and point format;
- the clean LAS is the labelled cloud less exactly ``ghost_points`` points, in the same
  order, the kept records bit-identical, with the same header (from a LAS input, the
  input's);
- the PLY holds the same points and labels as the LAS.

The paths: a single LAS/LAZ of point formats 0-10 with and without extra bytes; a
two-scan E57; a registered LAS of two stations with and without a stations file; a
mobile run with its trajectory; merged or per-scan labels; with and without
``--clean``; and ``--resume`` after an interrupted run.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import laspy
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from glasscore.cli import main
from glasscore.io import read_scan
from glasscore.io.ply import read_ply_properties

pytestmark = pytest.mark.slow

LABELS = ("glass_window_id", "glass_score", "glass_candidate_id")
COORDS = {"X", "Y", "Z"}


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A coarse two-station office (E57, a registered LAS, its stations file) and a
    mobile run through the same office with its trajectory."""
    from glasscore.evaluation.simulate import (
        build_scene,
        write_building_folder,
        write_mobile_folder,
    )

    root = tmp_path_factory.mktemp("nodataloss")
    survey = root / "survey"
    write_building_folder(build_scene("office", seed=1), survey, step_deg=0.8,
                          physics="real-glass-tls", seed=1)
    (survey / "office.scanner.txt").unlink()  # a project brings no one-scanner sidecar
    scene = build_scene("office", seed=2)
    run = root / "run"
    write_mobile_folder(scene, run, start=scene.scanner, end=scene.stations[0],
                        physics="real-glass-64", seed=2)
    # one station of the survey, as a single scan seen from its own position
    las = laspy.read(survey / "office.las")
    one = root / "single" / "station.las"
    one.parent.mkdir()
    keep = np.asarray(las.point_source_id) == las.point_source_id[0]
    single = laspy.LasData(las.header)
    single.points = las.points[keep]
    single.write(one)
    sim = json.loads((survey / "scene.json").read_text())["simulation"]
    (one.parent / "station.scanner.txt").write_text(
        " ".join(str(v) for v in sim["stations"][0]["world"]) + "\n")
    return {"survey": survey, "run": run, "single": one, "root": root}


def _detect(*args: str | Path) -> None:
    status = main(["detect", *map(str, args), "--no-progress"])
    assert status == 0


# ------------------------------------------------------------------------- the checks


def _input_records(path: Path) -> tuple[Any, np.ndarray]:
    las = laspy.read(path)
    return las, np.asarray(las.points.array)


def _check_same_fields(src: Any, out: Any, rows: np.ndarray | slice) -> None:
    """``out`` holds ``src``'s records ``rows``: every field of the input, raw."""
    assert out.header.point_format.id == src.header.point_format.id
    assert np.array_equal(out.header.scales, src.header.scales)
    assert np.array_equal(out.header.offsets, src.header.offsets)
    for name in src.point_format.dimension_names:  # raw X, Y, Z, bit fields, extra bytes
        if name not in LABELS:
            a, b = np.asarray(src.points[name])[rows], np.asarray(out.points[name])
            if a.dtype.kind == "f":  # bit-identical, NaN payloads too
                a, b = a.view(f"u{a.dtype.itemsize}"), b.view(f"u{b.dtype.itemsize}")
            assert np.array_equal(a, b), name


def _rows_of(src_records: np.ndarray, out: Any, src_itemsize: int) -> np.ndarray:
    """Where the records of ``out`` stand in the input, matched in order (the first
    ``src_itemsize`` bytes of each are the input's record; equal records, such as two
    returns at one spot, are taken in turn). Fails if ``out`` is not a subsequence."""
    key_in = src_records.view(f"V{src_records.dtype.itemsize}").ravel()
    raw = np.asarray(out.points.array)
    key_out = np.ascontiguousarray(
        raw.view(np.uint8).reshape(len(raw), -1)[:, :src_itemsize]).view(
        f"V{src_itemsize}").ravel()
    where: dict[bytes, list[int]] = {}
    for i, k in enumerate(key_in):
        where.setdefault(bytes(k), []).append(i)
    rows = np.empty(len(key_out), dtype=np.int64)
    last = -1
    for j, k in enumerate(key_out):
        cand = where.get(bytes(k))
        assert cand, "a record of the output is not one of the input's"
        at = int(np.searchsorted(cand, last, side="right"))
        assert at < len(cand), "the output's records are not in the input's order"
        last = rows[j] = cand[at]
    return rows


def _check_clean(out_dir: Path, doc: dict[str, Any], *, reference: np.ndarray,
                 header_of: Any, fields_of: Any | None, wid: np.ndarray) -> None:
    """The clean LAS is ``reference`` (the input's records, or the labelled cloud's where
    the input is no LAS) less exactly ``ghost_points`` records, in the same order, each
    kept record bit-identical, with ``header_of``'s scales, offsets and point format;
    ``wid`` is every reference point's window id."""
    clean = laspy.read(out_dir / "office_clean.las") if (out_dir / "office_clean.las").is_file() \
        else laspy.read(next(out_dir.glob("*_clean.las")))
    assert doc["ghost_points"] > 0  # the check has something to find
    assert clean.header.point_count == reference.shape[0] - doc["ghost_points"]
    assert clean.header.point_format.id == header_of.header.point_format.id
    assert np.array_equal(clean.header.scales, header_of.header.scales)
    assert np.array_equal(clean.header.offsets, header_of.header.offsets)
    rows = _rows_of(reference, clean, reference.dtype.itemsize)
    assert np.all(np.diff(rows) > 0)
    if fields_of is not None:
        _check_same_fields(fields_of, clean, rows)
    assert np.array_equal(np.asarray(clean.glass_window_id), wid[rows])


def _check_ply(las: Any, ply_path: Path) -> None:
    ply = read_ply_properties(ply_path)
    assert ply["x"].shape[0] == las.header.point_count
    xyz = np.column_stack([ply["x"], ply["y"], ply["z"]])
    tol = np.asarray(las.header.scales) / 2 + 1e-9 * (1 + np.abs(xyz).max())
    assert np.all(np.abs(xyz - np.column_stack([las.x, las.y, las.z])) <= tol)
    for name in LABELS:
        assert np.array_equal(ply[f"scalar_{name}"], np.asarray(las[name])), name


def _check_labels(las: Any, doc: dict[str, Any]) -> None:
    ids = {0, *(int(w["id"]) for w in doc["windows"])}
    assert set(np.unique(np.asarray(las.glass_window_id)).tolist()) <= ids


# ------------------------------------------------------------------------- single LAS


def _reformat(src: Path, dst: Path, point_format: int, extra: bool, seed: int) -> None:
    """``src`` in another point format, every field but the coordinates, the station
    and the clock filled with random values (so a field lost or moved shows)."""
    rng = np.random.default_rng(seed)
    las = laspy.convert(laspy.read(src), point_format_id=point_format)
    keep = {"X", "Y", "Z", "point_source_id", "gps_time"}
    for name in las.point_format.dimension_names:
        if name in keep:
            continue
        dim = las.point_format.dimension_by_name(name)
        values = np.asarray(las[name])
        if values.dtype.kind == "f":  # the waveform fields of formats 4, 5, 9, 10
            las[name] = rng.normal(size=len(values)).astype(values.dtype)
        elif dim.num_bits < 8 * values.dtype.itemsize:
            las[name] = rng.integers(0, 2 ** dim.num_bits, len(values)).astype(values.dtype)
        else:
            info = np.iinfo(values.dtype)
            las[name] = rng.integers(info.min, info.max, len(values), endpoint=True,
                                     dtype=values.dtype)
    if extra:
        las.add_extra_dims([laspy.ExtraBytesParams(name="deviation", type=np.float64),
                            laspy.ExtraBytesParams(name="tag", type=np.uint8)])
        las.deviation = rng.normal(size=len(las.points))
        las.tag = rng.integers(0, 256, len(las.points)).astype(np.uint8)
    las.write(dst)


@settings(max_examples=12, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(point_format=st.integers(0, 10), extra=st.booleans(), clean=st.booleans(),
       laz=st.booleans())
@example(point_format=6, extra=True, clean=True, laz=False)
@example(point_format=0, extra=False, clean=True, laz=True)
def test_a_single_las_keeps_every_point_and_field(data: dict[str, Path], tmp_path: Path,
                                                  point_format: int, extra: bool,
                                                  clean: bool, laz: bool) -> None:
    name = f"pf{point_format}{'x' if extra else ''}{'c' if clean else ''}"
    folder = tmp_path / name
    folder.mkdir(exist_ok=True)
    scan = folder / f"station.{'laz' if laz else 'las'}"
    _reformat(data["single"], scan, point_format, extra, seed=point_format)
    shutil.copy(data["single"].with_suffix(".scanner.txt"), folder / "station.scanner.txt")
    before = scan.read_bytes()
    out = folder / "out"
    _detect(scan, "--out", out, "--overwrite", *(["--clean"] if clean else []))
    assert scan.read_bytes() == before  # the input is never modified
    doc = json.loads((out / "windows.json").read_text())
    src = laspy.read(scan)
    labelled = laspy.read(out / "station_glass.las")
    assert labelled.header.point_count == src.header.point_count
    _check_same_fields(src, labelled, slice(None))
    _check_labels(labelled, doc)
    _check_ply(labelled, out / "station_glass.ply")
    if clean:
        _check_clean(out, doc, reference=np.asarray(src.points.array), header_of=src,
                     fields_of=src, wid=np.asarray(labelled.glass_window_id))
    else:
        assert not list(out.glob("*_clean.las"))


# ------------------------------------------------------------------------- projects

#: The project inputs: (name, the input and its options).
PROJECTS = ("e57", "las-stations-file", "las-estimated", "trajectory")


def _project_args(data: dict[str, Path], kind: str) -> tuple[Path, list[str | Path]]:
    survey, run = data["survey"], data["run"]
    if kind == "e57":
        return survey / "office.e57", []
    if kind == "las-stations-file":
        return survey / "office.las", ["--stations", survey / "office.stations.csv"]
    if kind == "las-estimated":
        return survey / "office.las", []
    return run / "office.las", ["--trajectory", run / "office.trajectory.csv"]


def _e57_points(path: Path, n_scans: int) -> np.ndarray:
    return np.concatenate([read_scan(path, scan_index=i).points for i in range(n_scans)])


@settings(max_examples=6, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(PROJECTS), per_scan=st.booleans(), clean=st.booleans(),
       resume=st.booleans())
@example(kind="las-stations-file", per_scan=False, clean=True, resume=False)
@example(kind="trajectory", per_scan=False, clean=True, resume=False)
@example(kind="las-estimated", per_scan=True, clean=True, resume=True)
@example(kind="e57", per_scan=True, clean=True, resume=False)
@example(kind="trajectory", per_scan=True, clean=False, resume=True)
def test_every_project_path_keeps_every_point(data: dict[str, Path], tmp_path: Path,
                                              kind: str, per_scan: bool, clean: bool,
                                              resume: bool) -> None:
    scan, opts = _project_args(data, kind)
    out = tmp_path / f"{kind}-{per_scan}-{clean}-{resume}"
    if out.exists():
        shutil.rmtree(out)
    args: list[str | Path] = [scan, "--out", out, "--workers", "2", *opts]
    if per_scan:
        args += ["--labels", "per-scan"]
    if clean:
        args += ["--clean"]
    before = scan.read_bytes()
    _detect(*args)
    if resume:
        # As if the run had been interrupted after its first scans: the outputs gone, the
        # cache of one scan gone, the others kept.
        cache = out / ".glasscore-cache"
        for f in out.iterdir():
            if f != cache:
                shutil.rmtree(f) if f.is_dir() else f.unlink()
        entries = sorted(d for d in cache.iterdir() if d.name != "stations")
        shutil.rmtree(entries[0])
        _detect(*args, "--resume")
    assert scan.read_bytes() == before
    doc = json.loads((out / "windows.json").read_text())
    assert any(s.get("resumed") for s in doc["scans"]) == resume
    las_input = scan.suffix == ".las"
    src = laspy.read(scan) if las_input else None
    n_scans = len(doc["scans"])
    if las_input:
        assert src is not None
        n_in = src.header.point_count
        station_of = _stations_of(src, kind, data)
    else:
        ref = _e57_points(scan, n_scans)
        n_in = ref.shape[0]
    assert doc["n_points"] == n_in
    if per_scan:
        labelled = []
        for entry in doc["scans"]:
            part = laspy.read(out / entry["labels"])
            _check_labels(part, doc)
            _check_ply(part, (out / entry["labels"]).with_suffix(".ply"))
            if src is not None:
                rows = np.flatnonzero(station_of == entry["index"])
                assert part.header.point_count == rows.size
                _check_same_fields(src, part, rows)
            labelled.append(part)
        assert sum(p.header.point_count for p in labelled) == n_in
        if not las_input:
            xyz = np.concatenate([np.column_stack([p.x, p.y, p.z]) for p in labelled])
            assert np.all(np.abs(xyz - ref) <= np.asarray(labelled[0].header.scales))
        merged = None
    else:
        merged = laspy.read(out / "office_glass.las")
        assert merged.header.point_count == n_in
        _check_labels(merged, doc)
        _check_ply(merged, out / "office_glass.ply")
        if src is not None:
            _check_same_fields(src, merged, slice(None))
        else:
            xyz = np.column_stack([merged.x, merged.y, merged.z])
            assert np.all(np.abs(xyz - ref) <= np.asarray(merged.header.scales))
    if clean:
        if src is not None:
            if merged is not None:
                wid = np.asarray(merged.glass_window_id)
            else:  # each point's window id from its scan's file, in the input's order
                wid = np.zeros(n_in, dtype=np.int32)
                for entry, part in zip(doc["scans"], labelled, strict=True):
                    wid[station_of == entry["index"]] = np.asarray(part.glass_window_id)
            _check_clean(out, doc, reference=np.asarray(src.points.array), header_of=src,
                         fields_of=src, wid=wid)
        else:  # an E57: the labelled cloud (merged, or the scans' files in order) less ghosts
            parts = [merged] if merged is not None else labelled
            reference = np.concatenate([np.asarray(p.points.array) for p in parts])
            wid = np.concatenate([np.asarray(p.glass_window_id) for p in parts])
            _check_clean(out, doc, reference=reference, header_of=parts[0], fields_of=None,
                         wid=wid)
    else:
        assert not list(out.glob("*_clean.las"))


def _stations_of(src: Any, kind: str, data: dict[str, Path]) -> np.ndarray:
    """The scan index of every point of a LAS input, as the run numbers them."""
    if kind != "trajectory":
        return np.asarray(src.point_source_id).astype(np.int64)
    from glasscore.building import plan_trajectory
    from glasscore.params import get_preset

    scan = read_scan(data["run"] / "office.las")
    plan = plan_trajectory(data["run"] / "office.las", scan,
                           data["run"] / "office.trajectory.csv", preset="physics",
                           params=get_preset("physics"),
                           cache_dir=data["root"] / "plan-cache")
    assert plan.stations is not None and plan.stations.ids is not None
    return plan.stations.ids
