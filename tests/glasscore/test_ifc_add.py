"""``glasscore ifc add``: detections put into an existing model, in the wall that holds
them, windows the model has left alone, the input untouched, bad input refused."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from glasscore.cli import main
from glasscore.io.ifc import PANE_THICKNESS_M
from tests.glasscore.ifc_models import (
    EXISTING,
    NEW,
    build_model,
    validation_errors,
    window_entry,
    write_detections,
)

ifcopenshell = pytest.importorskip("ifcopenshell")
ifc_geom = pytest.importorskip("ifcopenshell.geom")
ifc_validate = pytest.importorskip("ifcopenshell.validate")

GRID = (85000.0, 445000.0, 2.0)  # a national grid's size (the Dutch RD, metres)




def _world(element: Any) -> np.ndarray:
    settings = ifc_geom.settings()
    settings.set(settings.USE_WORLD_COORDS, True)
    shape = ifc_geom.create_shape(settings, element)
    return np.asarray(shape.geometry.verts, dtype=np.float64).reshape(-1, 3)


def _by_tag(model: Any, cls: str, tag: str) -> list[Any]:
    return [e for e in model.by_type(cls) if e.Tag == tag]


@pytest.fixture
def scene(tmp_path: Path) -> tuple[Path, Path]:
    model = build_model(tmp_path / "model.ifc")
    det = write_detections(tmp_path / "out", [window_entry(1, EXISTING), window_entry(2, NEW)])
    return model, det


def _add(model: Path, det: Path, out: Path, *extra: str) -> int:
    return main(["ifc", "add", str(model), str(det), "--out", str(out), *extra])


def test_one_new_window_voids_the_right_wall(scene, tmp_path: Path, capsys):
    model, det = scene
    out = tmp_path / "with_windows.ifc"
    assert _add(model, det, out) == 0
    assert "already IfcWindow 'Window A1'" in capsys.readouterr().out
    assert validation_errors(out) == []
    before, after = ifcopenshell.open(str(model)), ifcopenshell.open(str(out))
    assert len(after.by_type("IfcWindow")) == len(before.by_type("IfcWindow")) + 1
    (window,) = _by_tag(after, "IfcWindow", "2")
    assert not _by_tag(after, "IfcWindow", "1")  # the existing window was not duplicated
    (fills,) = window.FillsVoids
    opening = fills.RelatingOpeningElement
    (voids,) = opening.VoidsElements
    assert voids.RelatingBuildingElement.Name == "Wall B"
    assert window.ContainedInStructure[0].RelatingStructure.Name == "Ground floor"
    # the opening goes right through wall B (x 8 to 8.2)
    xs = _world(opening)[:, 0]
    assert xs.min() < 8.0 and xs.max() > 8.2


def test_the_input_file_is_not_changed(scene, tmp_path: Path):
    model, det = scene
    digest = hashlib.sha256(model.read_bytes()).hexdigest()
    assert _add(model, det, tmp_path / "o.ifc") == 0
    assert hashlib.sha256(model.read_bytes()).hexdigest() == digest


def test_adding_again_adds_nothing(scene, tmp_path: Path, capsys):
    model, det = scene
    first, second = tmp_path / "first.ifc", tmp_path / "second.ifc"
    assert _add(model, det, first) == 0
    capsys.readouterr()
    assert _add(first, det, second) == 0
    assert "nothing added: all 2 windows are in the model already" in capsys.readouterr().out
    a, b = ifcopenshell.open(str(first)), ifcopenshell.open(str(second))
    for cls in ("IfcWindow", "IfcOpeningElement", "IfcRelVoidsElement", "IfcRelFillsElement"):
        assert len(b.by_type(cls)) == len(a.by_type(cls)), cls


@pytest.mark.parametrize("millimetres", [False, True], ids=["metres", "millimetres"])
def test_the_window_lies_on_the_detected_corners(tmp_path: Path, millimetres: bool):
    model = build_model(tmp_path / "model.ifc", millimetres=millimetres)
    det = write_detections(tmp_path / "out", [window_entry(2, NEW)])
    out = tmp_path / "o.ifc"
    assert _add(model, det, out) == 0
    f = ifcopenshell.open(str(out))  # (kept: its entities die with it)
    (window,) = _by_tag(f, "IfcWindow", "2")
    verts = _world(window)
    corners = np.asarray(NEW)
    d = np.linalg.norm(verts[:, None] - corners[None], axis=2)
    assert d.min(axis=0).max() < 0.01, "a corner without a vertex on it"
    # the rest of the pane lies a pane's thickness behind, in the wall (x > 8)
    assert np.allclose(np.sort(np.unique(verts[:, 0].round(6))), [8.0, 8.0 + PANE_THICKNESS_M])
    if millimetres:
        assert window.OverallWidth == pytest.approx(1000.0)


@pytest.mark.parametrize("millimetres", [False, True], ids=["metres", "millimetres"])
def test_map_conversion_places_grid_coordinates(tmp_path: Path, millimetres: bool):
    model = build_model(tmp_path / "model.ifc", offset=GRID, millimetres=millimetres)
    det = write_detections(tmp_path / "out", [window_entry(2, NEW, shift=GRID),
                                              window_entry(1, EXISTING, shift=GRID)])
    out = tmp_path / "o.ifc"
    assert _add(model, det, out) == 0
    f = ifcopenshell.open(str(out))
    (window,) = _by_tag(f, "IfcWindow", "2")
    d = np.linalg.norm(_world(window)[:, None] - np.asarray(NEW)[None], axis=2)
    assert d.min(axis=0).max() < 0.01
    assert not _by_tag(f, "IfcWindow", "1")


def test_a_window_in_no_wall_goes_to_the_storey_with_a_warning(scene, tmp_path: Path,
                                                               caplog):
    model, _ = scene
    free = [[3.0, -2.0, 1.0], [4.0, -2.0, 1.0], [4.0, -2.0, 2.0], [3.0, -2.0, 2.0]]
    det = write_detections(tmp_path / "free", [window_entry(5, free)])
    out = tmp_path / "o.ifc"
    assert _add(model, det, out) == 0
    (warning,) = [r for r in caplog.records if r.levelname == "WARNING"]
    assert "1 of the added windows lie in no wall" in warning.getMessage()
    f = ifcopenshell.open(str(out))
    (window,) = _by_tag(f, "IfcWindow", "5")
    assert not window.FillsVoids
    assert window.ContainedInStructure[0].RelatingStructure.is_a("IfcBuildingStorey")


@pytest.mark.parametrize("kind, cls", [("opening", "IfcOpeningElement"),
                                       ("mirror", "IfcCovering")], ids=["opening", "mirror"])
def test_other_kinds_in_a_wall(tmp_path: Path, kind: str, cls: str):
    model = build_model(tmp_path / "model.ifc")
    det = write_detections(tmp_path / "out", [window_entry(2, NEW, kind=kind)])
    out = tmp_path / "o.ifc"
    assert _add(model, det, out) == 0
    f = ifcopenshell.open(str(out))
    (element,) = _by_tag(f, cls, "2")
    assert not _by_tag(f, "IfcWindow", "2")
    if kind == "opening":
        assert element.VoidsElements[0].RelatingBuildingElement.Name == "Wall B"
        assert not element.HasFillings
    else:
        assert element.ObjectType == "MIRROR"
        assert element.CoversElements[0].RelatingBuildingElement.Name == "Wall B"
    assert validation_errors(out) == []


def _not_ifc(tmp_path: Path) -> list[str]:
    bad = tmp_path / "model.ifc"
    bad.write_text("this is no IFC\n", encoding="utf-8")
    return [str(bad), str(write_detections(tmp_path / "out", [window_entry(1, NEW)])),
            "--out", str(tmp_path / "res" / "o.ifc")]


def _no_walls(tmp_path: Path) -> list[str]:
    model = build_model(tmp_path / "model.ifc", walls=False)
    return [str(model), str(write_detections(tmp_path / "out", [window_entry(1, NEW)])),
            "--out", str(tmp_path / "res" / "o.ifc")]


def _no_windows_json(tmp_path: Path) -> list[str]:
    model = build_model(tmp_path / "model.ifc")
    (tmp_path / "out").mkdir()
    return [str(model), str(tmp_path / "out"), "--out", str(tmp_path / "res" / "o.ifc")]


def _missing_model(tmp_path: Path) -> list[str]:
    return [str(tmp_path / "nothere.ifc"),
            str(write_detections(tmp_path / "out", [window_entry(1, NEW)])),
            "--out", str(tmp_path / "res" / "o.ifc")]


def _out_is_input(tmp_path: Path) -> list[str]:
    model = build_model(tmp_path / "res" / "model.ifc")
    return [str(model), str(write_detections(tmp_path / "out", [window_entry(1, NEW)])),
            "--out", str(model), "--overwrite"]


def _out_exists(tmp_path: Path) -> list[str]:
    model = build_model(tmp_path / "model.ifc")
    (tmp_path / "res" / "o.ifc").write_text("keep me", encoding="utf-8")
    return [str(model), str(write_detections(tmp_path / "out", [window_entry(1, NEW)])),
            "--out", str(tmp_path / "res" / "o.ifc")]


@pytest.mark.parametrize("make, message", [
    (_not_ifc, "cannot read as IFC"), (_no_walls, "no walls"),
    (_no_windows_json, "no windows.json"), (_missing_model, "no such file"),
    (_out_is_input, "is the input model"), (_out_exists, "exists; pass --overwrite"),
], ids=["not-ifc", "no-walls", "no-windows-json", "missing-model", "out-is-input",
        "out-exists"])
def test_bad_input_is_one_error_line_and_writes_nothing(tmp_path: Path, capsys, make,
                                                        message: str):
    (tmp_path / "res").mkdir()
    args = make(tmp_path)
    before = {p: p.read_bytes() for p in (tmp_path / "res").iterdir()}
    assert main(["ifc", "add", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err
    assert {p: p.read_bytes() for p in (tmp_path / "res").iterdir()} == before
