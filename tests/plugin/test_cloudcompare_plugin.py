"""The CloudCompare plugin against a stand-in ``pycc`` that follows pycc-api.txt.

The key test (``test_fields_equal_glasscore_labels``) runs the real glasscore.detect on a
synthetic scan and checks that the plugin's scalar fields are exactly glasscore's labels.
"""

from __future__ import annotations

import importlib
import json
import re
import runpy
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

import glasscore
from glasscore.cloudcompare import BATCH_SCRIPT, ICON_PATH, adapter
from glasscore.errors import Cancelled
from glasscore.params import get_preset, with_overrides
from glasscore.result import Candidate, DetectionResult, Window
from tests.glasscore.synthetic import scan_hole_room
from tests.plugin.fake_pycc import (
    SF_APIS,
    load_as_from_file,
    make_cloud,
    make_pycc,
    read_field,
    snapshot,
)

ROOT = Path(__file__).resolve().parents[2]
#: settings under which the small synthetic room yields a window (coarse grid, few points)
FAST = {"projection.deg_per_px": "0.4", "dbscan.min_samples": "100", "closing.shape": "square",
        "closing.size_px": "5"}
SCENE_STEP_DEG = 0.15
FAR_ORIGIN = (2_600_000.0, 1_200_000.0, 400.0)  # national-grid-like coordinates


# ------------------------------------------------------------------------ helpers
@pytest.fixture(scope="module")
def scene() -> tuple[np.ndarray, np.ndarray]:
    """Synthetic room scan (about 470 000 points) and its scanner position."""
    return scan_hole_room(step_deg=SCENE_STEP_DEG, seed=0)


def _cloud_from_global(pycc: Any, pts: np.ndarray, scanner: np.ndarray, *,
                       shift: tuple[float, float, float] = (0.0, 0.0, 0.0), **kw: Any) -> Any:
    """A fake cloud as CloudCompare would hold ``pts``: local = global + shift (float32)."""
    sh = np.asarray(shift)
    return make_cloud(pycc, (pts + sh).astype(np.float32), shift=shift,
                      scanner_local=tuple((scanner + sh).astype(np.float32)), **kw)


def _global_of(cloud: Any) -> np.ndarray:
    """What the cloud's points are in global coordinates, computed here independently."""
    return cloud._xyz.astype(np.float64) / cloud.getGlobalScale() - cloud._shift


def _sensor_global(cloud: Any) -> np.ndarray:
    return cloud.getChild(0)._rigid._m[:3, 3].astype(np.float64) - cloud._shift


def _group(cloud: Any) -> list[Any]:
    return [c for c in cloud._children if c.getName() == adapter.GROUP_NAME]


def _result(n: int, windows: list[tuple[int, np.ndarray, float]], *, seed: int = 0,
            ) -> DetectionResult:
    """A hand-made DetectionResult: windows (id, corners (4, 3), score) over n points."""
    rng = np.random.default_rng(seed)
    window_id = np.zeros(n, dtype=np.int32)
    score = np.zeros(n, dtype=np.float32)
    cand = np.zeros(n, dtype=np.int32)
    wins = []
    for wid, corners, s in windows:
        idx = rng.choice(n, size=max(n // 10, 1), replace=False)
        window_id[idx] = wid
        score[idx] = s
        cand[idx] = wid + 10
        c = np.asarray(corners, dtype=np.float64)
        wins.append(Window(id=wid, candidate_id=wid + 10, score=s, kind="glass", corners=c,
                           center=c.mean(axis=0), normal=np.array([-1.0, 0, 0]),
                           width_m=1.0, height_m=1.0, n_points=int(idx.size)))
    cands = [Candidate(id=w.candidate_id, accepted=True, polygon_px=[[0, 0]] * 4,
                       bbox_px=(0, 0, 1, 1), corner_angles_deg=[90.0] * 4) for w in wins]
    return DetectionResult(scanner=np.zeros(3), deg_per_px=0.1, image_shape=(10, 10),
                           candidates=cands, windows=wins, window_id=window_id,
                           candidate_id=cand, score=score, images={}, timings_s={}, n_points=n)


class RecordingDetect:
    """A stand-in for glasscore.detect that records its arguments."""

    def __init__(self, result_for: Any) -> None:
        self.result_for = result_for
        self.calls: list[dict[str, Any]] = []

    def __call__(self, points: Any, /, **kw: Any) -> DetectionResult:
        self.calls.append({"points": np.array(points), **kw})
        return self.result_for(np.asarray(points))


QUAD = np.array([[4.0, -0.5, 1.0], [4.0, 0.5, 1.0], [4.0, 0.5, 2.0], [4.0, -0.5, 2.0]])


def _errors(pycc: Any) -> list[str]:
    return [m for level, m in pycc._log if level == "Error"]


@pytest.fixture
def plugin_module(monkeypatch: pytest.MonkeyPatch) -> Any:
    """Import glasscore.cloudcompare.plugin against a fresh stand-in pycc."""
    fake = make_pycc(mode="gui")
    monkeypatch.setitem(sys.modules, "pycc", fake)
    monkeypatch.delitem(sys.modules, "glasscore.cloudcompare.plugin", raising=False)
    module = importlib.import_module("glasscore.cloudcompare.plugin")
    return module


# ------------------------------------------------------------------------ discovery
def test_entry_point_names_a_direct_subclass_with_three_actions(plugin_module: Any) -> None:
    fake = sys.modules["pycc"]
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    value = eps["cloudcompare.plugins"]["glasscore"]
    mod_name, _, cls_name = value.partition(":")
    assert mod_name == "glasscore.cloudcompare.plugin"
    cls = getattr(importlib.import_module(mod_name), cls_name)
    assert cls is plugin_module.GlassCorePlugin
    assert cls.__bases__ == (fake.PythonPluginInterface,), "must be a direct subclass"

    instance = cls()  # CloudCompare constructs it off the GUI thread: no dialogs, no work
    assert fake.ccProgressDialog._instances == [] and fake._log == []
    actions = instance.getActions()
    assert [a._name for a in actions] == ["Detect glass windows",
                                           "Detect glass windows (thesis preset)",
                                           "Export glass windows as IFC"]
    assert all(isinstance(a, fake.Action) and callable(a._target) for a in actions)
    icon = Path(instance.getIcon())
    assert all(Path(a._icon) == icon for a in actions)
    assert icon == ICON_PATH and icon.is_file() and icon.stat().st_size < 4096
    img = cv2.imread(str(icon), cv2.IMREAD_UNCHANGED)
    assert img is not None and img.shape[:2] == (64, 64)


def test_package_imports_neither_pycc_nor_pyvista() -> None:
    code = ("import sys, glasscore.cloudcompare, glasscore.cloudcompare.adapter; "
            "bad = [m for m in ('pycc', 'pyvista', 'vtk') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT,
                   env={"PYTHONPATH": str(ROOT), "PATH": ""})


def test_action_marks_selected_clouds_like_glasscore(plugin_module: Any, scene: Any) -> None:
    fake = sys.modules["pycc"]
    pts, s = scene
    cloud = _cloud_from_global(fake, pts, s)
    other = fake.ccHObject("not a cloud")
    gui = fake.GetInstance()
    gui._selected = [other, cloud]

    thesis_action = plugin_module.GlassCorePlugin().getActions()[1]
    summaries = thesis_action._target()

    assert [x.status for x in summaries] == ["ok"]
    want = glasscore.detect(_global_of(cloud), scanner=_sensor_global(cloud),
                            params=get_preset("thesis"))
    np.testing.assert_array_equal(read_field(cloud, "glass_window_id"), want.window_id)
    np.testing.assert_array_equal(read_field(cloud, "glass_candidate_id"), want.candidate_id)
    np.testing.assert_array_equal(read_field(cloud, "glass_score"), want.score)
    dialog, = fake.ccProgressDialog._instances
    assert dialog._started and dialog._stopped and dialog._updates
    assert set(dialog._infos) <= {"projection", "candidates", "regions", "clusters", "windows"}
    assert gui._redraws >= 1


def test_action_without_a_selected_cloud_says_so(plugin_module: Any) -> None:
    fake = sys.modules["pycc"]
    assert plugin_module.GlassCorePlugin().getActions()[0]._target() == []
    assert any("select" in m for m in _errors(fake))


# ------------------------------------------------------------------------ the key test
@pytest.mark.parametrize("sf_api", SF_APIS)
def test_fields_equal_glasscore_labels(scene: Any, sf_api: str) -> None:
    pycc = make_pycc(sf_api=sf_api)
    pts, s = scene
    rng = np.random.default_rng(7)
    raw_intensity = rng.integers(0, 65535, size=pts.shape[0]).astype(np.float64)
    cloud = _cloud_from_global(pycc, pts, s, intensity=raw_intensity)

    summary = adapter.run_on_cloud(cloud, preset="thesis", overrides=FAST, pycc_module=pycc)

    params = with_overrides(get_preset("thesis"), FAST)
    unit = ((raw_intensity - raw_intensity.min()) / np.ptp(raw_intensity)).astype(np.float32)
    want = glasscore.detect(_global_of(cloud), scanner=_sensor_global(cloud), params=params,
                            intensity=unit)
    assert want.windows, "the synthetic scan must give a window, else this proves little"
    assert summary.status == "ok" and summary.n_windows == len(want.windows)
    np.testing.assert_array_equal(read_field(cloud, "glass_window_id"), want.window_id)
    np.testing.assert_array_equal(read_field(cloud, "glass_candidate_id"), want.candidate_id)
    np.testing.assert_array_equal(read_field(cloud, "glass_score"), want.score)
    assert summary.n_labelled == np.count_nonzero(want.window_id)
    # the window id is what CloudCompare shows, with its colour scale
    shown = cloud.getCurrentDisplayedScalarField()
    assert shown.getName() == "glass_window_id" and cloud.sfShown()
    assert cloud.sfColorScaleShown() and shown.getMax() == want.window_id.max()
    # one quad per window, named by id and score, with that window's points as a child
    group, = _group(cloud)
    assert [m.getName() for m in group._children] == [
        f"window {w.id} (score {w.score:.2f})" for w in want.windows]
    for mesh, w in zip(group._children, want.windows, strict=True):
        assert mesh._triangles == [(0, 1, 2), (0, 2, 3)]
        np.testing.assert_allclose(mesh.getAssociatedCloud()._xyz, w.corners, atol=1e-4)
        pts_cloud, = [c for c in mesh._children if c.getName() == f"window {w.id} points"]
        assert pts_cloud.size() == np.count_nonzero(want.window_id == w.id)
    assert any(level == "Print" and "window(s)" in m and " s" in m for level, m in pycc._log)
    # the original intensity field is untouched
    np.testing.assert_array_equal(read_field(cloud, "Intensity"), raw_intensity)


# ------------------------------------------------------------------------ replace, not add
@pytest.mark.parametrize("mode", ["gui", "cmdline"])
def test_second_run_replaces_fields_and_group(mode: str) -> None:
    pycc = make_pycc(mode=mode)
    rng = np.random.default_rng(1)
    cloud = make_cloud(pycc, rng.uniform(-5, 5, (500, 3)), scanner_local=(0, 0, 0),
                       intensity=rng.uniform(0, 1, 500))
    first = RecordingDetect(lambda p: _result(len(p), [(1, QUAD, 0.9), (2, QUAD + 1, 0.8)]))
    second = RecordingDetect(lambda p: _result(len(p), [(3, QUAD + 2, 0.7)], seed=5))
    adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc, detect=first)
    old_group, = _group(cloud)
    assert len(old_group._children) == 2
    summary = adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc, detect=second)

    assert summary.status == "ok"
    names = [cloud.getScalarFieldName(i) for i in range(cloud.getNumberOfScalarFields())]
    assert sorted(names) == sorted(["Intensity", *adapter.FIELDS])
    want = second.result_for(np.zeros((500, 3)))
    np.testing.assert_array_equal(read_field(cloud, "glass_window_id"), want.window_id)
    np.testing.assert_array_equal(read_field(cloud, "glass_score"), want.score)
    group, = _group(cloud)
    assert group is not old_group and [m.getName() for m in group._children] == [
        "window 3 (score 0.70)"]
    if mode == "gui":
        assert old_group in pycc.GetInstance()._removed  # deleted from the DB tree, too
    assert old_group.getParent() is None
    assert cloud.getCurrentDisplayedScalarField().getName() == "glass_window_id"


# ------------------------------------------------------------------------ scanner position
def test_missing_scanner_logs_an_error_and_changes_nothing() -> None:
    pycc = make_pycc()
    cloud = make_cloud(pycc, np.random.default_rng(2).uniform(-5, 5, (200, 3)))
    before = snapshot(cloud)
    detect = RecordingDetect(lambda p: _result(len(p), []))

    summary = adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc, detect=detect)

    assert summary.status == "error" and detect.calls == []
    error, = _errors(pycc)
    assert "no scanner position" in error and "Edit > Sensors > TLS/GBL > Create" in error
    assert "scanner.txt" in error and "facade" in error and snapshot(cloud) == before


def test_the_facade_preset_runs_without_any_scanner_position() -> None:
    pycc = make_pycc()
    cloud = make_cloud(pycc, np.random.default_rng(2).uniform(-5, 5, (200, 3)))
    detect = RecordingDetect(lambda p: _result(len(p), []))

    summary = adapter.run_on_cloud(cloud, preset="facade", pycc_module=pycc, detect=detect)

    assert summary.status == "ok" and summary.scanner is None
    assert len(detect.calls) == 1 and detect.calls[0]["scanner"] is None
    assert _errors(pycc) == []


def test_gui_uses_the_sidecar_beside_the_file_the_cloud_came_from(tmp_path: Path) -> None:
    pycc = make_pycc()
    cloud = make_cloud(pycc, np.random.default_rng(2).uniform(-5, 5, (200, 3)),
                       shift=(-100.0, 0.0, 0.0))
    (tmp_path / "room.las").write_bytes(b"")  # only its name and folder matter here
    (tmp_path / "room.scanner.txt").write_text("101.5 2.5 1.25\n")
    load_as_from_file(pycc, cloud, tmp_path / "room.las")
    detect = RecordingDetect(lambda p: _result(len(p), []))

    summary = adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc, detect=detect)

    assert summary.status == "ok" and _errors(pycc) == []
    np.testing.assert_array_equal(detect.calls[0]["scanner"], [101.5, 2.5, 1.25])
    assert "room.scanner.txt" in pycc._log[-1][1]


def test_gui_estimates_the_position_when_nothing_gives_it(scene: Any) -> None:
    pycc = make_pycc()
    pts, s = scene
    cloud = make_cloud(pycc, pts.astype(np.float32), name="bare")
    detect = RecordingDetect(lambda p: _result(len(p), []))

    summary = adapter.run_on_cloud(cloud, preset="physics", pycc_module=pycc, detect=detect)

    assert summary.status == "ok"
    assert np.linalg.norm(detect.calls[0]["scanner"] - s) < 0.1
    assert "estimate" in pycc._log[-1][1]


def test_default_action_runs_the_scanner_free_method_when_no_position_is_found(
        plugin_module: Any) -> None:
    pycc = sys.modules["pycc"]
    cloud = make_cloud(pycc, np.random.default_rng(2).uniform(-5, 5, (300, 3)))
    pycc.GetInstance().setSelectedInDB(cloud, True)

    summary, = plugin_module.GlassCorePlugin().detect_default()

    assert summary.status == "ok" and summary.scanner is None and _errors(pycc) == []
    warning = next(m for lvl, m in pycc._log if lvl == "Warning")
    assert "scanner-free" in warning and "Edit > Sensors > TLS/GBL > Create" in warning
    # the thesis action, a named preset, stops instead
    summary, = plugin_module.GlassCorePlugin().detect_thesis()
    assert summary.status == "error" and "no scanner position" in _errors(pycc)[-1]


def test_properties_panel_is_refreshed_after_writing() -> None:
    pycc = make_pycc()
    cloud = make_cloud(pycc, np.zeros((50, 3)), scanner_local=(1, 1, 1))
    detect = RecordingDetect(lambda p: _result(len(p), [(1, QUAD, 0.5)]))
    app = pycc.GetInstance()
    assert app._ui_updates == 0
    adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc, detect=detect)
    assert app._ui_updates == 1  # MainWindow::updateUI -> updatePropertiesView


def test_e57_pose_metadata_is_used_when_there_is_no_sensor() -> None:
    pycc = make_pycc()
    cloud = make_cloud(pycc, np.random.default_rng(3).uniform(-5, 5, (100, 3)),
                       shift=(-1000.0, 20.0, 0.5))
    # what E57Filter stores: ccGLMatrixd::toString(12, ' '), rows, local (shifted) frame
    pose = "\n".join(" ".join(f"{v:.12f}" for v in row) for row in
                     [[0, -1, 0, 1.25], [1, 0, 0, -2.5], [0, 0, 1, 1.75], [0, 0, 0, 1]])
    cloud.setMetaData("E57_pose", pose)
    detect = RecordingDetect(lambda p: _result(len(p), []))

    assert adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc,
                                detect=detect).status == "ok"
    np.testing.assert_allclose(detect.calls[0]["scanner"], [1001.25, -22.5, 1.25])


def test_explicit_scanner_wins_over_the_sensor() -> None:
    pycc = make_pycc()
    cloud = make_cloud(pycc, np.zeros((10, 3)), scanner_local=(1, 2, 3))
    detect = RecordingDetect(lambda p: _result(len(p), []))
    adapter.run_on_cloud(cloud, preset="thesis", scanner=[7, 8, 9], pycc_module=pycc,
                         detect=detect)
    np.testing.assert_array_equal(detect.calls[0]["scanner"], [7, 8, 9])


# ------------------------------------------------------------------------ cancel
def test_cancel_stops_cleanly_and_leaves_the_cloud_unchanged(plugin_module: Any,
                                                            scene: Any) -> None:
    fake = sys.modules["pycc"]
    pts, s = scene
    cloud = _cloud_from_global(fake, pts, s)
    fake.GetInstance()._selected = [cloud]
    fake.ccProgressDialog._cancel_after = 2  # the user presses Cancel early on
    before = snapshot(cloud)

    summaries = plugin_module.GlassCorePlugin().detect_default()

    assert [x.status for x in summaries] == ["cancelled"]
    assert snapshot(cloud) == before and _group(cloud) == []
    assert fake.ccProgressDialog._instances[0]._stopped
    assert any(level == "Warning" and "unchanged" in m for level, m in fake._log)
    assert _errors(fake) == []


def test_dialog_progress_maps_stage_and_fraction() -> None:
    pycc = make_pycc()
    with adapter.DialogProgress(pycc, title="t") as progress:
        progress("projection", 0.25)
        progress("projection", 0.5)
        progress("candidates", 1.0)
        pycc.ccProgressDialog._cancel_after = 3
        with pytest.raises(Cancelled, match="cancelled by the user"):
            progress("regions", 0.0)
    dialog, = pycc.ccProgressDialog._instances
    assert dialog._updates == [25.0, 50.0, 100.0]
    assert dialog._infos == ["projection", "candidates"]
    assert dialog._started and dialog._stopped and dialog._title == "t"


def test_core_errors_are_logged_and_change_nothing() -> None:
    pycc = make_pycc()
    cloud = make_cloud(pycc, np.full((50, 3), np.nan), scanner_local=(0, 0, 0))
    before = snapshot(cloud)
    summary = adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc)
    assert summary.status == "error" and snapshot(cloud) == before
    assert len(_errors(pycc)) == 1

    bad = adapter.run_on_cloud(cloud, preset="no-such-preset", pycc_module=pycc)
    assert bad.status == "error" and "unknown preset" in bad.message
    bad = adapter.run_on_cloud(cloud, preset="thesis", overrides={"canny.nope": 1},
                               pycc_module=pycc)
    assert bad.status == "error" and "canny" in bad.message


# ------------------------------------------------------------------------ global shift
def test_global_shift_and_scale_round_trip() -> None:
    """CloudCompare: local = (global + shift) * scale; the core gets global coordinates."""
    pycc = make_pycc()
    rng = np.random.default_rng(4)
    local = rng.uniform(-20, 20, (300, 3)).astype(np.float32)
    cloud = make_cloud(pycc, local, shift=(-2_600_000.0, -1_200_000.0, -400.0),
                       scanner_local=(1.0, 2.0, 3.0))
    cloud.setGlobalScale(2.0)
    corners = np.array([[2_600_010.0, 1_200_000.0, 401.0], [2_600_011.0, 1_200_000.0, 401.0],
                        [2_600_011.0, 1_200_000.0, 402.0], [2_600_010.0, 1_200_000.0, 402.0]])
    detect = RecordingDetect(lambda p: _result(len(p), [(1, corners, 0.5)]))

    adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc, detect=detect)

    call = detect.calls[0]
    np.testing.assert_allclose(call["points"], local / 2.0 + [2_600_000.0, 1_200_000.0, 400.0])
    np.testing.assert_allclose(call["scanner"], [2_600_000.5, 1_200_001.0, 401.5])
    mesh, = _group(cloud)[0]._children
    vertices = mesh.getAssociatedCloud()
    np.testing.assert_allclose(vertices._xyz, (corners - [2_600_000, 1_200_000, 400]) * 2.0)
    assert vertices.getGlobalShift().x == -2_600_000.0 and vertices.getGlobalScale() == 2.0


def test_large_shift_gives_the_same_windows_as_no_shift(scene: Any) -> None:
    pycc = make_pycc()
    pts, s = scene
    far = _cloud_from_global(pycc, pts + FAR_ORIGIN, s + FAR_ORIGIN,
                             shift=tuple(-np.asarray(FAR_ORIGIN)))
    near = _cloud_from_global(pycc, pts, s)
    a = adapter.run_on_cloud(far, preset="thesis", overrides=FAST, pycc_module=pycc)
    b = adapter.run_on_cloud(near, preset="thesis", overrides=FAST, pycc_module=pycc)

    assert a.status == b.status == "ok" and a.n_windows == b.n_windows >= 1
    np.testing.assert_allclose(a.scanner, s + FAR_ORIGIN, atol=1e-3)
    for name in adapter.FIELDS:
        np.testing.assert_array_equal(read_field(far, name), read_field(near, name))
    for m_far, m_near in zip(_group(far)[0]._children, _group(near)[0]._children, strict=True):
        assert m_far.getName() == m_near.getName()
        np.testing.assert_allclose(m_far.getAssociatedCloud()._xyz,
                                   m_near.getAssociatedCloud()._xyz, atol=1e-3)


# ------------------------------------------------------------------------ both SF APIs
@pytest.mark.parametrize("sf_api", SF_APIS)
def test_both_scalar_field_apis(sf_api: str) -> None:
    pycc = make_pycc(sf_api=sf_api)
    probe = pycc.ScalarField("probe")
    assert hasattr(probe, "asArray") == (sf_api != "toArray")
    assert hasattr(probe, "toArray") == (sf_api != "asArray")
    rng = np.random.default_rng(5)
    raw = rng.uniform(100, 4000, 400)
    cloud = make_cloud(pycc, rng.uniform(-3, 3, (400, 3)), scanner_local=(0, 0, 0),
                       intensity=raw)
    detect = RecordingDetect(lambda p: _result(len(p), [(4, QUAD, 0.25)]))

    adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc, detect=detect)

    np.testing.assert_allclose(detect.calls[0]["intensity"],
                               (raw - raw.min()) / (raw.max() - raw.min()), atol=1e-6)
    want = detect.result_for(np.zeros((400, 3)))
    np.testing.assert_array_equal(read_field(cloud, "glass_window_id"), want.window_id)
    np.testing.assert_array_equal(read_field(cloud, "glass_candidate_id"), want.candidate_id)
    np.testing.assert_array_equal(read_field(cloud, "glass_score"), want.score)
    # CloudCompare stores scalar values as float32
    np.testing.assert_array_equal(adapter.read_scalar_field(cloud, 0), raw.astype(np.float32))


# ------------------------------------------------------------------------ batch mode
def _cmdline_with(pycc: Any, tmp_path: Path, clouds: dict[str, Any]) -> Any:
    cmd = pycc.GetCmdLineInstance()
    for filename, cloud in clouds.items():
        cmd._clouds.append(pycc.CLCloudDesc(cloud, str(tmp_path / filename)))
    return cmd


def test_batch_script_runs_under_cloudcompare(monkeypatch: pytest.MonkeyPatch,
                                              tmp_path: Path, scene: Any) -> None:
    """Run batch.py as CloudCompare does: as a script, argv after the script name."""
    pycc = make_pycc(mode="cmdline")
    pts, s = scene
    with_sensor = _cloud_from_global(pycc, pts, s)
    bare = make_cloud(pycc, pts.astype(np.float32), name="bare")
    (tmp_path / "room2.scanner.txt").write_text(" ".join(map(str, s)) + "\n")
    _cmdline_with(pycc, tmp_path, {"room1.e57": with_sensor, "room2.ply": bare})
    monkeypatch.setitem(sys.modules, "pycc", pycc)
    argv = ["/usr/bin/CloudCompare", "--preset", "thesis"]
    for item in FAST.items():
        argv += ["--set", "=".join(item)]
    monkeypatch.setattr(sys, "argv", argv)

    runpy.run_path(str(BATCH_SCRIPT), run_name="__main__")  # raises SystemExit on failure

    params = with_overrides(get_preset("thesis"), FAST)
    want = glasscore.detect(_global_of(bare), scanner=s, params=params)
    for cloud in (with_sensor, bare):
        np.testing.assert_array_equal(read_field(cloud, "glass_window_id"), want.window_id)
    assert pycc._saved == [str(tmp_path / "room1_glass.bin"), str(tmp_path / "room2_glass.bin")]
    saved = json.loads((tmp_path / "room2_glass.bin").read_text())
    assert set(adapter.FIELDS) <= set(saved["fields"])
    assert _errors(pycc) == []


def test_batch_scanner_precedence_and_failures(tmp_path: Path) -> None:
    from glasscore.cloudcompare import batch

    pycc = make_pycc(mode="cmdline")
    sensor = make_cloud(pycc, np.zeros((20, 3)), name="sensor", scanner_local=(1, 1, 1))
    sidecar = make_cloud(pycc, np.zeros((20, 3)), name="sidecar")
    nothing = make_cloud(pycc, np.zeros((20, 3)), name="nothing")
    (tmp_path / "b.scanner.txt").write_text("5 6 7")
    cmd = _cmdline_with(pycc, tmp_path, {"a.e57": sensor, "b.las": sidecar, "c.ply": nothing})
    detect = RecordingDetect(lambda p: _result(len(p), []))

    assert batch.main(["--suffix", "win", "--preset", "thesis"], pycc_module=pycc,
                      detect=detect) == 1
    np.testing.assert_array_equal([c["scanner"] for c in detect.calls], [[1, 1, 1], [5, 6, 7]])
    assert pycc._saved == [str(tmp_path / "a_win.bin"), str(tmp_path / "b_win.bin")]
    error, = _errors(pycc)
    assert "'nothing'" in error and "no scanner position" in error and "--scanner" in error

    detect.calls.clear()
    assert batch.main(["--scanner", "9", "9", "9", "--no-save"], pycc_module=pycc,
                      detect=detect) == 0
    np.testing.assert_array_equal([c["scanner"] for c in detect.calls], [[9, 9, 9]] * 3)
    assert len(pycc._saved) == 2  # --no-save saved nothing more
    assert cmd is pycc.GetCmdLineInstance()


def test_batch_without_a_preset_runs_the_scanner_free_method_where_no_position_is(
        tmp_path: Path) -> None:
    from glasscore.cloudcompare import batch

    pycc = make_pycc(mode="cmdline")
    _cmdline_with(pycc, tmp_path, {"c.ply": make_cloud(pycc, np.random.default_rng(4).uniform(
        -5, 5, (300, 3)), name="nothing")})
    detect = RecordingDetect(lambda p: _result(len(p), []))
    assert batch.main([], pycc_module=pycc, detect=detect) == 0
    assert detect.calls[0]["scanner"] is None
    assert detect.calls[0]["params"].pipeline.method.value == "facade"
    assert any("scanner-free" in m for lvl, m in pycc._log if lvl == "Warning")


def test_batch_never_overwrites_unasked_and_checks_before_running(tmp_path: Path) -> None:
    from glasscore.cloudcompare import batch

    pycc = make_pycc(mode="cmdline")
    _cmdline_with(pycc, tmp_path, {"a.e57": make_cloud(pycc, np.zeros((20, 3)),
                                                       scanner_local=(1, 1, 1))})
    (tmp_path / "a_glass.bin").write_text("the user's earlier result")
    detect = RecordingDetect(lambda p: _result(len(p), []))

    assert batch.main([], pycc_module=pycc, detect=detect) == 1
    assert detect.calls == [] and (tmp_path / "a_glass.bin").read_text() == (
        "the user's earlier result")
    error, = _errors(pycc)
    assert "exists" in error and "--overwrite" in error

    assert batch.main(["--overwrite"], pycc_module=pycc, detect=detect) == 0
    assert json.loads((tmp_path / "a_glass.bin").read_text())["name"] == "scan"


def test_a_failed_save_is_one_console_error(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """Where SaveToFile fails, exportEntity is tried; the stand-in rejects it as the real
    build does, and the cloud is reported once, with no file left."""
    from glasscore.cloudcompare import batch

    pycc = make_pycc(mode="cmdline")
    _cmdline_with(pycc, tmp_path, {"a.e57": make_cloud(pycc, np.zeros((20, 3)),
                                                       scanner_local=(1, 1, 1))})

    def broken(*args: Any, **kwargs: Any) -> None:
        raise RuntimeError("disk full")

    monkeypatch.setattr(pycc.FileIOFilter, "SaveToFile", staticmethod(broken))
    detect = RecordingDetect(lambda p: _result(len(p), []))
    assert batch.main([], pycc_module=pycc, detect=detect) == 1
    error, = _errors(pycc)
    assert "could not be saved" in error and "disk full" in error and "exportEntity" in error
    assert "\n" not in error and not (tmp_path / "a_glass.bin").exists()


def test_stand_in_rejects_what_the_real_build_rejects(tmp_path: Path) -> None:
    pycc = make_pycc(mode="cmdline")
    cloud = make_cloud(pycc, np.zeros((5, 3)))
    cmd = _cmdline_with(pycc, tmp_path, {"a.ply": cloud})
    desc = cmd.clouds()[0]
    for args in [(desc,), (desc, "glass"), (desc, "glass", str(tmp_path / "x"))]:
        with pytest.raises(TypeError, match="incompatible function arguments"):
            cmd.exportEntity(*args)
    with pytest.raises(TypeError):
        cmd.saveCloud(desc)  # its first argument is the suffix
    with pytest.raises(TypeError):
        pycc.FileIOFilter.SaveToFile(cloud, tmp_path / "a.bin", pycc.FileIOFilter.SaveParameters())
    pycc.FileIOFilter.SaveToFile(cloud, str(tmp_path / "a.bin"),
                                 pycc.FileIOFilter.SaveParameters(), batch_filter())
    assert (tmp_path / "a.bin").is_file()


def batch_filter() -> str:
    from glasscore.cloudcompare import batch

    return batch.BIN_FILTER


def test_batch_without_clouds_or_with_bad_options(tmp_path: Path) -> None:
    from glasscore.cloudcompare import batch

    pycc = make_pycc(mode="cmdline")
    assert batch.main([], pycc_module=pycc) == 2
    assert "-O" in _errors(pycc)[-1]
    _cmdline_with(pycc, tmp_path, {"a.ply": make_cloud(pycc, np.zeros((5, 3)))})
    assert batch.main(["--set", "nonsense"], pycc_module=pycc) == 2
    with pytest.raises(SystemExit):
        batch.main(["--preset", "no-such-preset"], pycc_module=pycc)


# ------------------------------------------------------------------------ the stand-in
# shared/ lies beside the repository checkout (as in CI), not inside it.
LISTING_CANDIDATES = (ROOT.parent / "shared" / "reference" / "pycc-api.txt",)


def _listing() -> str:
    for p in LISTING_CANDIDATES:
        if p.is_file():
            return p.read_text(encoding="utf-8")
    pytest.skip("pycc-api.txt (the listing of the real pycc API) is not available")


def _sections(text: str) -> dict[str, dict[str, list[set[str]]]]:
    """CLASS name -> attribute -> parameter-name sets of its overloads."""
    out: dict[str, dict[str, list[set[str]]]] = {}
    current: dict[str, list[set[str]]] | None = None
    for line in text.splitlines():
        if line.startswith("CLASS "):
            current = out.setdefault(line.split()[1].rstrip(":"), {})
            continue
        m = re.match(r"  (\w+)  <", line)
        if current is not None and m:
            params = set(re.findall(r"(?:\(|, )(\w+): ", line.split("  ", 3)[-1]))
            current.setdefault(m.group(1), []).append(params - {"self"})
    return out


FAKE_TO_LISTED = {
    "ccPointCloud": "pycc.ccPointCloud", "ccGenericPointCloud": "pycc.ccGenericPointCloud",
    "ccHObject": "pycc.ccHObject", "ccScalarField": "pycc.ccScalarField",
    "ScalarField": "cccorelib.ScalarField", "ScalarFieldView": "cccorelib.ScalarFieldView",
    "ccGBLSensor": "pycc.ccGBLSensor", "ccSensor": "pycc.ccSensor",
    "ccGLMatrix": "pycc.ccGLMatrix", "ccMesh": "pycc.ccMesh", "ccGenericMesh": "pycc.ccGenericMesh",
    "ccProgressDialog": "pycc.ccProgressDialog", "ccLog": "pycc.ccLog",
    "PythonPluginInterface": "pycc.PythonPluginInterface", "Action": "pycc.Action",
    "ccPythonInstance": "pycc.ccPythonInstance",
    "ccCommandLineInterface": "pycc.ccCommandLineInterface",
    "CLEntityDesc": "pycc.CLEntityDesc", "CLCloudDesc": "pycc.CLCloudDesc",
    "FileIOFilter": "pycc.FileIOFilter",
    "CCVector3": "cccorelib.CCVector3",
}


@pytest.mark.parametrize("sf_api", SF_APIS)
def test_stand_in_uses_only_listed_names_and_parameters(sf_api: str) -> None:
    import inspect

    sections = _sections(_listing())
    fake = make_pycc(sf_api=sf_api)
    module_names = set(re.findall(r"^  (?:class|def|value)\s+(\w+)", _listing(), re.M))
    public = {n for n in vars(fake) if not n.startswith("_")}
    assert public - module_names - {"CCVector3d"} == set()  # CCVector3d is cccorelib's
    for fake_name, listed in FAKE_TO_LISTED.items():
        members = sections[listed]
        cls = getattr(fake, fake_name)
        for attr in (a for a in dir(cls) if not a.startswith("_")):
            assert attr in members, f"{fake_name}.{attr} is not in the listing of {listed}"
            fn = inspect.getattr_static(cls, attr)
            fn = getattr(fn, "__func__", fn)
            if not inspect.isfunction(fn):
                continue
            sig = inspect.signature(fn)
            if any(p.kind is p.VAR_POSITIONAL for p in sig.parameters.values()):
                continue
            names = {p for p in sig.parameters if p != "self"}
            assert any(names <= listed_params for listed_params in members[attr]), (
                f"{fake_name}.{attr}{sig} does not match the listing {members[attr]}")


# ------------------------------------------------------------------------ IFC export
def _ifc_vertices(path: Path) -> dict[int, np.ndarray]:
    """Per element (by its ``Tag``, the window id): the world vertices IfcOpenShell builds
    for its shape, the map conversion (if any) applied: the input's coordinates."""
    import ifcopenshell
    import ifcopenshell.geom

    model = ifcopenshell.open(str(path))
    (mc,) = model.by_type("IfcMapConversion") or [None]
    offset = np.zeros(3) if mc is None else np.array([mc.Eastings, mc.Northings,
                                                      mc.OrthogonalHeight])
    settings = ifcopenshell.geom.settings()
    settings.set(settings.USE_WORLD_COORDS, True)
    out = {}
    for element in model.by_type("IfcWindow"):
        shape = ifcopenshell.geom.create_shape(settings, element)
        out[int(element.Tag)] = (np.asarray(shape.geometry.verts, dtype=np.float64)
                                 .reshape(-1, 3) + offset)
    return out


def test_export_action_writes_the_ifc_glasscore_detect_writes(scene: Any, tmp_path: Path
                                                              ) -> None:
    pytest.importorskip("ifcopenshell.geom")
    from glasscore.cli import main
    from glasscore.cloudcompare import ifc_export
    from glasscore.io import write_ply
    from tests.glasscore.ifc_models import validation_errors

    pts, s = scene
    far_pts, far_s = pts + FAR_ORIGIN, s + FAR_ORIGIN
    scan = tmp_path / "room.ply"
    write_ply(scan, far_pts)
    (tmp_path / "room.scanner.txt").write_text(" ".join(f"{v:.6f}" for v in far_s) + "\n")
    settings = [a for k, v in FAST.items() for a in ("--set", f"{k}={v}")]
    assert main(["detect", str(scan), "--preset", "thesis", *settings, "--ifc",
                 "--out", str(tmp_path / "out")]) == 0
    doc = json.loads((tmp_path / "out" / "windows.json").read_text())
    assert doc["windows"], "the synthetic scan must give a window, else this proves little"

    pycc = make_pycc()
    shift = tuple(-np.floor(far_pts.min(axis=0)))  # as CloudCompare suggests for big values
    cloud = make_cloud(pycc, (far_pts + shift).astype(np.float32), shift=shift)
    load_as_from_file(pycc, cloud, scan)
    pycc.GetInstance()._selected = [cloud]
    summary, = ifc_export.export_selection(preset="thesis", overrides=FAST, pycc_module=pycc)

    target = tmp_path / "room_windows.ifc"
    assert summary.status == "ok" and summary.path == target and target.is_file()
    assert _errors(pycc) == [] and any(str(target) in m for _, m in pycc._log)
    assert validation_errors(target) == []
    verts = _ifc_vertices(target)
    assert sorted(verts) == [w["id"] for w in doc["windows"]]  # one IfcWindow per window
    assert sorted(_ifc_vertices(tmp_path / "out" / "windows.ifc")) == sorted(verts)
    for w in doc["windows"]:
        corners = np.asarray(w["corners"])
        dist = np.linalg.norm(verts[w["id"]][:, None, :] - corners[None], axis=2)
        assert dist.min(axis=0).max() < 0.01, f"window {w['id']}: a corner off by > 1 cm"
    # the cloud was marked as by the detect action (the export detected it first)
    assert _group(cloud) and read_field(cloud, "glass_window_id").max() >= 1


def _detected_cloud(pycc: Any, tmp_path: Path) -> tuple[Any, RecordingDetect]:
    """A cloud opened from tmp_path/room.ply and detected with two hand-made windows."""
    rng = np.random.default_rng(3)
    cloud = make_cloud(pycc, rng.uniform(-5, 5, (400, 3)), scanner_local=(0, 0, 0),
                       shift=(-1000.0, -2000.0, 0.0))
    (tmp_path / "room.ply").write_bytes(b"")  # only its name and folder matter here
    load_as_from_file(pycc, cloud, tmp_path / "room.ply")
    detect = RecordingDetect(lambda p: _result(len(p), [(1, QUAD + 1000, 0.9),
                                                        (2, QUAD + [1001, 2002, 0], 0.8)]))
    assert adapter.run_on_cloud(cloud, preset="thesis", pycc_module=pycc,
                                detect=detect).status == "ok"
    return cloud, detect


def test_export_uses_the_last_detection_and_never_overwrites(plugin_module: Any,
                                                             tmp_path: Path) -> None:
    pytest.importorskip("ifcopenshell.geom")
    fake = sys.modules["pycc"]
    cloud, detect = _detected_cloud(fake, tmp_path)
    fake.GetInstance()._selected = [cloud]
    action = plugin_module.GlassCorePlugin().getActions()[2]
    assert action._name == "Export glass windows as IFC"

    summary, = action._target()
    target = tmp_path / "room_windows.ifc"
    assert summary.status == "ok" and summary.n_windows == 2 and _errors(fake) == []
    assert len(detect.calls) == 1, "the last detection is exported, not run again"
    assert fake.ccProgressDialog._instances == [], "no detection, no progress dialog"
    verts = _ifc_vertices(target)
    np.testing.assert_allclose(sorted(verts), [1, 2])
    for wid, corners in [(1, QUAD + 1000), (2, QUAD + [1001, 2002, 0])]:
        dist = np.linalg.norm(verts[wid][:, None, :] - corners[None], axis=2)
        assert dist.min(axis=0).max() < 0.01

    before = target.read_bytes()
    again, = action._target()
    assert again.status == "error" and target.read_bytes() == before
    error, = _errors(fake)
    assert str(target) in error and "not replaced" in error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["room.ply", "room_windows.ifc"]


def test_export_without_ifcopenshell_is_one_console_error(
        plugin_module: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = sys.modules["pycc"]
    rng = np.random.default_rng(4)
    cloud = make_cloud(fake, rng.uniform(-5, 5, (300, 3)), scanner_local=(0, 0, 0))
    (tmp_path / "room.ply").write_bytes(b"")
    load_as_from_file(fake, cloud, tmp_path / "room.ply")
    fake.GetInstance()._selected = [cloud]
    before = snapshot(cloud)
    for name in ("ifcopenshell", "ifcopenshell.api"):
        monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError

    assert plugin_module.GlassCorePlugin().getActions()[2]._target() == []

    error, = _errors(fake)
    assert "IfcOpenShell" in error and "glasscore[ifc]" in error and "CloudCompare" in error
    assert "Traceback" not in error and len(fake._log) == 1
    assert snapshot(cloud) == before and fake.ccProgressDialog._instances == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["room.ply"]


def test_export_of_a_cloud_without_a_file_says_so(tmp_path: Path) -> None:
    from glasscore.cloudcompare import ifc_export

    pycc = make_pycc()
    cloud = make_cloud(pycc, np.zeros((10, 3)))
    summary = ifc_export.export_ifc(cloud, preset="thesis", pycc_module=pycc)
    assert summary.status == "error" and summary.path is None
    error, = _errors(pycc)
    assert "which file" in error and "save the cloud" in error
