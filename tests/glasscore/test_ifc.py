"""``windows.ifc`` (``--ifc``): a valid IFC4 model whose elements lie on ``windows.json``'s
corners, one class per kind, the detection's values as properties, georeferenced, and
read back the same by a second reader that shares no code with IfcOpenShell."""

from __future__ import annotations

import builtins
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import laspy
import numpy as np
import pytest

from glasscore.cli import main
from glasscore.io.ifc import (
    CLASS_OF_KIND,
    PANE_THICKNESS_M,
    PSET_NAME,
    crs_for,
    local_origin,
    parse_crs,
    write_ifc,
)
from glasscore.io.las import las_crs_name
from glasscore.result import Window
from tests.glasscore.ifc_models import validation_errors
from tests.glasscore.synthetic import scan_hole_room

ifcopenshell = pytest.importorskip("ifcopenshell")
ifc_geom = pytest.importorskip("ifcopenshell.geom")
ifc_element = pytest.importorskip("ifcopenshell.util.element")
ifc_validate = pytest.importorskip("ifcopenshell.validate")

CORRIDOR = Path(__file__).resolve().parents[2] / "sample_data" / "corridor" / "corridor.laz"
GRID = (85000.0, 445000.0, 0.0)  # a national grid's size (the Dutch RD, metres)
RD_WKT = ('PROJCS["Amersfoort / RD New",GEOGCS["Amersfoort",DATUM["Amersfoort",'
          'SPHEROID["Bessel 1841",6377397.155,299.1528128,AUTHORITY["EPSG","7004"]],'
          'AUTHORITY["EPSG","6289"]],PRIMEM["Greenwich",0],UNIT["degree",0.0174532925199433],'
          'AUTHORITY["EPSG","4289"]],PROJECTION["Oblique_Stereographic"],'
          'UNIT["metre",1,AUTHORITY["EPSG","9001"]],AUTHORITY["EPSG","28992"]]')


def _window(wid: int, kind: str, corner0: tuple[float, float, float], *, width: float = 0.9,
            height: float = 1.4, azimuth_deg: float = 30.0, tilt_deg: float = 0.0,
            confidence: float | None = 0.8123456) -> Window:
    """A rectangle from ``corner0`` (bottom-left seen from the scanner), its width edge
    horizontal at ``azimuth_deg``, leaning back by ``tilt_deg``."""
    a, t = np.radians(azimuth_deg), np.radians(tilt_deg)
    x = np.array([np.cos(a), np.sin(a), 0.0])
    n0 = np.cross(x, [0.0, 0.0, 1.0])  # towards the scanner
    up = np.cos(t) * np.array([0.0, 0.0, 1.0]) - np.sin(t) * n0
    n = np.cross(up, x)
    n /= np.linalg.norm(n)
    c0 = np.asarray(corner0, dtype=np.float64)
    c = np.array([c0, c0 + width * x, c0 + width * x + height * up, c0 + height * up])
    return Window(id=wid, candidate_id=wid, score=0.75 + 0.01 * wid, kind=kind, corners=c,
                  center=c.mean(axis=0), normal=n, width_m=width, height_m=height,
                  n_points=100 + wid, kind_confidence=confidence,
                  kind_basis=("pane_returns",) if confidence is not None else ())


def _three_kinds(origin: tuple[float, float, float]) -> list[Window]:
    o = np.asarray(origin)
    return [_window(1, "glass", tuple(o + [1.2, 3.4, 0.9])),
            _window(2, "opening", tuple(o + [4.0, 5.0, 0.0]), height=2.1, azimuth_deg=-60),
            _window(3, "mirror", tuple(o + [2.0, -1.0, 1.1]), azimuth_deg=120,
                    confidence=None),
            _window(4, "glass", tuple(o + [6.0, 1.0, 2.5]), tilt_deg=35)]




def _map_offset(model: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """The map conversion as (offset (3,), x axis (2,), scale); none: zero, identity."""
    ops = model.by_type("IfcMapConversion")
    if not ops:
        return np.zeros(3), np.array([1.0, 0.0]), 1.0
    mc = ops[0]
    ax = np.array([mc.XAxisAbscissa or 1.0, mc.XAxisOrdinate or 0.0])
    return (np.array([mc.Eastings, mc.Northings, mc.OrthogonalHeight]),
            ax / np.linalg.norm(ax), float(mc.Scale or 1.0))


def _to_map(v: np.ndarray, conv: tuple[np.ndarray, np.ndarray, float]) -> np.ndarray:
    off, (a, b), s = conv
    return np.column_stack([off[0] + s * (a * v[:, 0] - b * v[:, 1]),
                            off[1] + s * (b * v[:, 0] + a * v[:, 1]), off[2] + s * v[:, 2]])


def _world_vertices(model: Any, element: Any) -> np.ndarray:
    """The vertices (M, 3) of the shape IfcOpenShell builds for ``element``, in the
    input's coordinates (the map conversion applied)."""
    settings = ifc_geom.settings()
    settings.set(settings.USE_WORLD_COORDS, True)
    shape = ifc_geom.create_shape(settings, element)
    verts = np.asarray(shape.geometry.verts, dtype=np.float64).reshape(-1, 3)
    return _to_map(verts, _map_offset(model))


def _assert_on_corners(verts: np.ndarray, w: dict[str, Any], *, tol_m: float = 0.01) -> None:
    """The solid's front face is the rectangle, the rest lies a pane's thickness behind
    it (away from the scanner)."""
    c = np.asarray(w["corners"])
    n = np.asarray(w["normal"])
    d = np.linalg.norm(verts[:, None, :] - c[None], axis=2)
    assert d.min(axis=0).max() < tol_m, "a corner without a vertex on it"
    back = c - PANE_THICKNESS_M * n
    near = np.minimum(d.min(axis=1), np.linalg.norm(verts[:, None] - back[None], axis=2)
                      .min(axis=1))
    assert near.max() < tol_m, "a vertex neither on a corner nor behind one"


def _elements(model: Any) -> dict[int, Any]:
    """The detection's elements by window id (their ``Tag``)."""
    out = {}
    for cls in set(CLASS_OF_KIND.values()):
        for e in model.by_type(cls):
            out[int(e.Tag)] = e
    return out


# ----------------------------------------------------------------------- the model itself


@pytest.mark.parametrize("origin, crs", [((0.0, 0.0, 0.0), None),
                                         (GRID, "EPSG:28992"), (GRID, None)],
                         ids=["local", "grid-crs", "grid-no-crs"])
def test_the_model_is_valid_ifc4(tmp_path: Path, origin, crs):
    path = write_ifc(tmp_path / "windows.ifc", _three_kinds(origin), crs=crs,
                     seen_from={1: [0, 2]})
    assert validation_errors(path) == []
    model = ifcopenshell.open(str(path))
    assert model.schema == "IFC4"
    (unit,) = [u for u in model.by_type("IfcSIUnit") if u.UnitType == "LENGTHUNIT"]
    assert unit.Name == "METRE" and unit.Prefix is None
    assert [len(model.by_type(c)) for c in ("IfcProject", "IfcSite", "IfcBuilding",
                                           "IfcBuildingStorey")] == [1, 1, 1, 1]


def test_an_opening_alone_would_be_invalid_so_it_voids_a_shapeless_wall(tmp_path: Path):
    model = ifcopenshell.open(str(write_ifc(tmp_path / "w.ifc", _three_kinds(GRID))))
    (opening,) = model.by_type("IfcOpeningElement")
    (rel,) = opening.VoidsElements
    wall = rel.RelatingBuildingElement
    assert wall.is_a("IfcWall") and wall.Representation is None
    assert ifc_element.get_container(wall).is_a("IfcBuildingStorey")
    # and the opening is not put into the storey itself: it is part of the wall
    assert not opening.ContainedInStructure


@pytest.mark.parametrize("origin, crs", [((0.0, 0.0, 0.0), None),
                                         (GRID, "EPSG:28992"), (GRID, None)],
                         ids=["local", "grid-crs", "grid-no-crs"])
def test_the_built_geometry_lies_on_the_corners(tmp_path: Path, origin, crs):
    windows = _three_kinds(origin)
    model = ifcopenshell.open(str(write_ifc(tmp_path / "w.ifc", windows, crs=crs)))
    found = _elements(model)
    assert sorted(found) == [w.id for w in windows]
    for w in windows:
        _assert_on_corners(_world_vertices(model, found[w.id]), w.to_json())
    # national grid: the numbers in the placements stay small either way
    if origin == GRID:
        for p in model.by_type("IfcLocalPlacement"):
            rel = np.asarray(p.RelativePlacement.Location.Coordinates)
            on_site = p.PlacesObject and p.PlacesObject[0].is_a("IfcSite")
            assert on_site or np.abs(rel).max() < 100.0


def test_georeferencing_with_and_without_a_crs(tmp_path: Path):
    windows = _three_kinds(GRID)
    lo = np.floor(np.min([w.corners.min(axis=0) for w in windows], axis=0))
    assert local_origin(windows).tolist() == [lo[0], lo[1], 0.0]
    with_crs = ifcopenshell.open(str(write_ifc(tmp_path / "a.ifc", windows, crs="EPSG:28992")))
    (mc,) = with_crs.by_type("IfcMapConversion")
    assert (mc.Eastings, mc.Northings, mc.OrthogonalHeight) == (lo[0], lo[1], 0.0)
    assert mc.TargetCRS.Name == "EPSG:28992" and mc.TargetCRS.MapUnit.Name == "METRE"
    assert mc.SourceCRS.is_a("IfcGeometricRepresentationContext")
    site = with_crs.by_type("IfcSite")[0].ObjectPlacement.RelativePlacement.Location
    assert list(site.Coordinates) == [0.0, 0.0, 0.0]
    # without a name no map conversion (it needs one); the site carries the origin
    plain = ifcopenshell.open(str(write_ifc(tmp_path / "b.ifc", windows)))
    assert not plain.by_type("IfcMapConversion") and not plain.by_type("IfcProjectedCRS")
    site = plain.by_type("IfcSite")[0].ObjectPlacement.RelativePlacement.Location
    assert list(site.Coordinates) == [lo[0], lo[1], 0.0]
    # small coordinates with a name: the conversion is there, with no offset
    local = ifcopenshell.open(str(write_ifc(tmp_path / "c.ifc", _three_kinds((0, 0, 0)),
                                            crs="EPSG:28992")))
    (mc,) = local.by_type("IfcMapConversion")
    assert (mc.Eastings, mc.Northings, mc.OrthogonalHeight) == (0.0, 0.0, 0.0)


def test_classes_follow_the_kinds_and_the_properties_the_window(tmp_path: Path):
    windows = _three_kinds((0.0, 0.0, 0.0))
    model = ifcopenshell.open(str(write_ifc(tmp_path / "w.ifc", windows,
                                            seen_from={1: [0, 2], 3: [5]})))
    found = _elements(model)
    for w in windows:
        e = found[w.id]
        assert e.is_a() == CLASS_OF_KIND[w.kind]
        pset = ifc_element.get_pset(e, PSET_NAME)
        assert pset["Kind"] == w.kind and pset["Id"] == w.id
        assert pset["Score"] == w.score and pset["PointCount"] == w.n_points
        if w.kind_confidence is None:
            assert "KindConfidence" not in pset and "KindBasis" not in pset
        else:
            assert pset["KindConfidence"] == round(w.kind_confidence, 4)  # as windows.json
            assert pset["KindBasis"] == list(w.kind_basis)
        assert pset.get("SeenFrom") == {1: [0, 2], 3: [5]}.get(w.id)
        # nothing of the standard set is known, so none of it is written
        assert ifc_element.get_pset(e, "Pset_WindowCommon") is None
    glass = found[1]
    assert glass.PredefinedType == "NOTDEFINED"
    assert glass.OverallWidth == pytest.approx(0.9) and glass.OverallHeight == pytest.approx(1.4)
    qto = ifc_element.get_pset(glass, "Qto_WindowBaseQuantities")
    assert qto["Area"] == pytest.approx(0.9 * 1.4)
    assert found[3].PredefinedType == "USERDEFINED" and found[3].ObjectType == "MIRROR"
    assert found[2].PredefinedType == "OPENING"


def test_an_unknown_kind_is_refused(tmp_path: Path):
    from glasscore.errors import OutputError

    with pytest.raises(OutputError, match=r"'door'.*no IFC class"):
        write_ifc(tmp_path / "w.ifc", [_window(1, "door", (0, 0, 0))])


# ------------------------------------------------------------------ coordinate systems


def _las_with(path: Path, points: np.ndarray, vlrs: list[Any] | None = None,
              **fields: np.ndarray) -> Path:
    header = laspy.LasHeader(point_format=1, version="1.4")
    header.scales = np.array([0.001] * 3)
    header.offsets = np.floor(points.min(axis=0))
    for v in vlrs or []:
        header.vlrs.append(v)
    las = laspy.LasData(header)
    las.x, las.y, las.z = points.T
    las.intensity = np.full(len(points), 30000, dtype=np.uint16)
    for name, values in fields.items():
        setattr(las, name, values)
    las.write(path)
    return path


def _geokeys(code: int) -> Any:
    """A GeoTIFF key directory VLR naming ``ProjectedCSTypeGeoKey`` = ``code``."""
    import struct

    keys = [(1, 1, 0, 2), (1024, 0, 1, 1), (3072, 0, 1, code)]  # header, model type, PCS
    data = struct.pack("<" + "H" * 4 * len(keys), *(v for k in keys for v in k))
    return laspy.VLR(user_id="LASF_Projection", record_id=34735, record_data=data)


def test_the_crs_a_las_header_names(tmp_path: Path):
    pts = np.array([[85000.0, 445000.0, 0.0], [85001.0, 445001.0, 1.0]])
    wkt = laspy.vlrs.known.WktCoordinateSystemVlr(RD_WKT)
    assert las_crs_name(_las_with(tmp_path / "wkt.las", pts, [wkt])) == "EPSG:28992"
    assert las_crs_name(_las_with(tmp_path / "tiff.las", pts, [_geokeys(32631)])) == "EPSG:32631"
    assert las_crs_name(_las_with(tmp_path / "none.las", pts)) is None
    # --crs wins over the file; other formats carry none
    assert crs_for(tmp_path / "wkt.las", explicit="epsg:7415") == "EPSG:7415"
    assert crs_for(tmp_path / "wkt.las") == "EPSG:28992"
    assert crs_for(tmp_path / "scan.ply") is None


@pytest.mark.parametrize("text", ["28992", "EPSG:", "EPSG:28992x", "RD New"])
def test_a_bad_crs_is_refused(text):
    from glasscore.errors import ParameterError

    with pytest.raises(ParameterError, match="AUTHORITY:CODE"):
        parse_crs(text)


# ----------------------------------------------------------------------- the command line


@pytest.fixture(scope="module")
def corridor_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bundled corridor (national-grid coordinates, no CRS in the file) with --ifc."""
    out = tmp_path_factory.mktemp("corridor") / "out"
    assert main(["detect", str(CORRIDOR), "--out", str(out), "--ifc", "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def grid_room(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small room with a hole in national-grid coordinates, its LAS naming EPSG:28992."""
    pts, s = scan_hole_room(step_deg=0.4, az_range=(-60.0, 60.0), el_range=(-45.0, 60.0),
                            origin=GRID)
    d = tmp_path_factory.mktemp("grid_room")
    path = _las_with(d / "room.las", pts, [laspy.vlrs.known.WktCoordinateSystemVlr(RD_WKT)])
    (d / "room.scanner.txt").write_text(" ".join(f"{v:.6f}" for v in s))
    return path


def test_detect_ifc_on_the_bundled_corridor(corridor_run: Path, capsys):
    doc = json.loads((corridor_run / "windows.json").read_text())
    assert "write_ifc" in doc["timings_s"]
    model = ifcopenshell.open(str(corridor_run / "windows.ifc"))
    assert validation_errors(corridor_run / "windows.ifc") == []
    found = _elements(model)
    assert sorted(found) == [w["id"] for w in doc["windows"]]
    assert {w["kind"] for w in doc["windows"]} >= {"glass", "opening"}
    assert model.by_type("IfcProject")[0].Name == "corridor.laz"
    for w in doc["windows"]:
        e = found[w["id"]]
        assert e.is_a() == CLASS_OF_KIND[w["kind"]]
        _assert_on_corners(_world_vertices(model, e), w)
        pset = ifc_element.get_pset(e, PSET_NAME)
        assert pset["Kind"] == w["kind"] and pset["Score"] == w["score"]
        assert pset["PointCount"] == w["n_points"]
        assert pset["KindConfidence"] == w["kind_confidence"]
        assert pset["KindBasis"] == w["kind_basis"] and pset["SeenFrom"] == w["seen_from"]
    # the file names no coordinate system: no map conversion, the origin on the site
    assert not model.by_type("IfcMapConversion")


def test_detect_ifc_takes_the_crs_from_the_las_and_crs_wins(grid_room: Path, tmp_path: Path,
                                                           capsys):
    for extra, name in (([], "EPSG:28992"), (["--crs", "epsg:7415"], "EPSG:7415")):
        out = tmp_path / name.replace(":", "_")
        assert main(["detect", str(grid_room), "--out", str(out), "--ifc", "--no-progress",
                     *extra]) == 0
        model = ifcopenshell.open(str(out / "windows.ifc"))
        (mc,) = model.by_type("IfcMapConversion")
        assert mc.TargetCRS.Name == name and mc.Eastings > 80_000
        doc = json.loads((out / "windows.json").read_text())
        assert doc["windows"]
        for w in doc["windows"]:
            _assert_on_corners(_world_vertices(model, _elements(model)[w["id"]]), w)
    capsys.readouterr()


def test_without_ifcopenshell_ifc_is_one_error_line_before_any_work(
        tmp_path: Path, monkeypatch, capsys):
    real_import = builtins.__import__

    def no_ifcopenshell(name, *args, **kwargs):
        if name == "ifcopenshell" or name.startswith("ifcopenshell."):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ifcopenshell)

    def no_work(*args, **kwargs):
        raise AssertionError("the scan was read before --ifc was checked")

    monkeypatch.setattr("glasscore.cli.read_scan", no_work)
    out = tmp_path / "out"
    code = main(["detect", str(CORRIDOR), "--out", str(out), "--ifc"])
    _, err = capsys.readouterr()
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1
    assert "glasscore[ifc]" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, message", [
    (["--crs", "EPSG:28992"], "add --ifc"),
    (["--ifc", "--crs", "RD"], "AUTHORITY:CODE"),
], ids=["crs-without-ifc", "bad-crs"])
def test_crs_errors_are_one_line(tmp_path: Path, capsys, args, message):
    out = tmp_path / "out"
    assert main(["detect", str(CORRIDOR), "--out", str(out), *args]) == 2
    _, err = capsys.readouterr()
    assert err.startswith("error: ") and message in err and err.count("\n") == 1
    assert not out.exists()


def test_a_run_without_ifc_removes_an_earlier_windows_ifc(grid_room: Path, tmp_path: Path,
                                                          capsys):
    out = tmp_path / "out"
    assert main(["detect", str(grid_room), "--out", str(out), "--ifc", "--no-progress"]) == 0
    assert (out / "windows.ifc").is_file()
    assert main(["detect", str(grid_room), "--out", str(out), "--overwrite",
                 "--no-progress"]) == 0
    assert not (out / "windows.ifc").exists()
    capsys.readouterr()


@pytest.mark.slow
def test_stations_export_their_fused_windows(tmp_path: Path):
    """Two stations of one registered LAS (the same room seen twice, national grid):
    windows.ifc holds the fused windows, each seen from both."""
    pts, s = scan_hole_room(step_deg=0.4, az_range=(-60.0, 60.0), el_range=(-45.0, 60.0),
                            origin=GRID)
    las = _las_with(tmp_path / "two.las", np.vstack([pts, pts]),
                    [laspy.vlrs.known.WktCoordinateSystemVlr(RD_WKT)],
                    point_source_id=np.repeat([1, 2], len(pts)).astype(np.uint16))
    csv = tmp_path / "stations.csv"
    csv.write_text("id,x,y,z\n" + "".join(f"{i},{s[0]},{s[1]},{s[2]}\n" for i in (1, 2)))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "glasscore.cli", "detect", str(las),
                           "--out", str(out), "--stations", str(csv), "--workers", "1",
                           "--ifc", "--no-progress"], capture_output=True, text=True,
                          timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "windows.json").read_text())
    assert doc["windows"] and "write_ifc" in doc["timings_s"]
    model = ifcopenshell.open(str(out / "windows.ifc"))
    assert validation_errors(out / "windows.ifc") == []
    found = _elements(model)
    assert sorted(found) == [w["id"] for w in doc["windows"]]
    for w in doc["windows"]:
        assert w["seen_from"] == [1, 2]
        pset = ifc_element.get_pset(found[w["id"]], PSET_NAME)
        assert pset["SeenFrom"] == [1, 2]
        _assert_on_corners(_world_vertices(model, found[w["id"]]), w)
    assert model.by_type("IfcMapConversion")[0].TargetCRS.Name == "EPSG:28992"


# ------------------------------------------------------------------ a second reader


def _spf_corners(model: Any, element: Any) -> np.ndarray:
    """The front rectangle's corners (4, 3) of ``element`` in map coordinates, from the
    STEP instances alone (positional attributes of the IFC4 schema; no IfcOpenShell)."""

    def vec(ref: Any) -> np.ndarray:
        return np.asarray(model.get(ref).params[0], dtype=np.float64)

    def axes(ref: Any) -> np.ndarray:  # IfcAxis2Placement3D(Location, Axis, RefDirection)
        loc, z_ref, x_ref = model.get(ref).params[:3]
        z = vec(z_ref) if z_ref is not None else np.array([0.0, 0.0, 1.0])
        x = vec(x_ref) if x_ref is not None else np.array([1.0, 0.0, 0.0])
        z, x = z / np.linalg.norm(z), x - np.dot(x, z / np.linalg.norm(z)) * z
        x /= np.linalg.norm(x)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(z, x), z, vec(loc)
        return m

    def placement(ref: Any) -> np.ndarray:  # IfcLocalPlacement(PlacementRelTo, Relative)
        rel_to, rel = model.get(ref).params[:2]
        here = axes(rel)
        return here if rel_to is None else placement(rel_to) @ here

    _name, _description, reps = model.get(element.params[6]).params[:3]  # IfcProductDefinitionShape
    (rep,) = reps
    (solid,) = model.get(rep).params[3]  # IfcShapeRepresentation(..., Items)
    swept, position = model.get(solid).params[:2]  # IfcExtrudedAreaSolid
    profile = model.get(swept)  # IfcRectangleProfileDef(Type, Name, Position, XDim, YDim)
    assert profile.type == "IFCRECTANGLEPROFILEDEF" and profile.params[2] is None
    hx, hy = profile.params[3] / 2, profile.params[4] / 2
    local = np.array([[-hx, -hy, 0, 1], [hx, -hy, 0, 1], [hx, hy, 0, 1], [-hx, hy, 0, 1]])
    world = (placement(element.params[5]) @ axes(position) @ local.T).T[:, :3]
    (conv,) = model.of_type("IfcMapConversion") or [None]
    if conv is not None:  # (SourceCRS, TargetCRS, Eastings, Northings, OrthogonalHeight, ...)
        world = world + np.asarray(conv.params[2:5], dtype=np.float64)
    return world


def test_a_second_reader_finds_the_same_elements_properties_and_corners(
        corridor_run: Path, tmp_path: Path):
    ifcspf = pytest.importorskip("ifcspf")
    runs = {"corridor": corridor_run / "windows.ifc",
            "grid-crs": write_ifc(tmp_path / "w.ifc", _three_kinds(GRID), crs="EPSG:28992",
                                  seen_from={1: [0, 2]})}
    docs = {"corridor": json.loads((corridor_run / "windows.json").read_text())["windows"],
            "grid-crs": [w.to_json() for w in _three_kinds(GRID)]}
    for key, path in runs.items():
        # (from the text: its Model.open leaves the file open, a ResourceWarning)
        model = ifcspf.Model.from_text(Path(path).read_text(encoding="utf-8"))
        index = ifcspf.Index(model)
        assert model.schema.upper() == "IFC4"
        windows = {w["id"]: w for w in docs[key]}
        seen = {}
        for kind, cls in CLASS_OF_KIND.items():
            for e in model.of_type(cls):
                props = index.flat(e)
                wid = int(props[f"{PSET_NAME}.Id"])
                assert model.attr(e, "Tag") == str(wid)
                assert props[f"{PSET_NAME}.Kind"] == kind == windows[wid]["kind"]
                assert props[f"{PSET_NAME}.Score"] == windows[wid]["score"]
                assert props[f"{PSET_NAME}.PointCount"] == windows[wid]["n_points"]
                c = _spf_corners(model, e)
                want = np.asarray(windows[wid]["corners"])
                d = np.linalg.norm(c[:, None] - want[None], axis=2)
                assert d.min(axis=0).max() < 0.01 and d.min(axis=1).max() < 0.01
                seen[wid] = cls
        assert sorted(seen) == sorted(windows)
        assert model.type_counts().get("IFCWINDOW", 0) == sum(
            w["kind"] == "glass" for w in docs[key])
