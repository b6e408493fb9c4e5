"""Read a glasscore output folder (and optional truth) into arrays for viewing.

Nothing here imports PyVista or matplotlib, and nothing here writes files: viewing never
changes the output folder (only the key that adds ``windows.ifc``, :mod:`.export`,
does). Every problem a user can cause is a :class:`glasscore.errors.GlassError` whose
message names the file concerned.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import GlassError
from glasscore.projection import direction_of, image_position
from glasscore.result import WINDOWS_FORMAT

log = logging.getLogger(__name__)

REGIONS_FORMAT = "glasscore.regions/1"
IMAGE_STAGES = ("variance", "clahe", "edges", "contours")

#: Default cap on the number of points drawn; above it a uniform seeded subsample is shown.
DEFAULT_MAX_POINTS = 3_000_000


class ViewerError(GlassError):
    """Something the viewer needs is missing or malformed (file, extra, display)."""


@dataclass(frozen=True)
class WindowInfo:
    """One window of ``windows.json``.

    ``corners`` has shape (4, 3), metres, input coordinates, ordered bottom-left,
    bottom-right, top-right, top-left as seen from the scanner.
    """

    id: int
    candidate_id: int
    score: float
    kind: str
    corners: NDArray[np.float64]
    center: NDArray[np.float64]
    normal: NDArray[np.float64]
    width_m: float = 0.0
    height_m: float = 0.0
    n_points: int = 0
    kind_confidence: float | None = None
    #: The window's evidence (``features`` of windows.json).
    features: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class CandidateInfo:
    """One candidate of ``windows.json``; pixels are ``(col, row)``."""

    id: int
    accepted: bool
    polygon_px: NDArray[np.float64]
    bbox_px: tuple[int, int, int, int]
    reason: str


@dataclass(frozen=True)
class TruthRegion:
    """One rectangle of ``truth/regions.json`` (a region or an opening)."""

    id: int
    kind: str
    corners: NDArray[np.float64]


@dataclass(frozen=True)
class ScanInfo:
    """One entry of ``windows.json``'s ``scans``: a station, or a mobile run's slice.

    ``scanner`` has shape (3,), metres, input coordinates: where the scan was seen from.
    """

    index: int
    name: str
    scanner: NDArray[np.float64]


@dataclass(frozen=True)
class Detection:
    """The parts of ``windows.json`` the viewer draws.

    Attributes
    ----------
    scanner : ndarray of shape (3,), metres
        Scanner position in input coordinates.
    deg_per_px : float
        Angular size of one image pixel along azimuth, degrees.
    deg_per_px_el : float or None
        Along elevation, where it differs (``image.deg_per_px_el``; ring lidars).
    image_size : tuple of int
        ``(width, height)`` of the spherical images, pixels.
    """

    path: Path
    source: str
    scanner: NDArray[np.float64]
    deg_per_px: float
    image_size: tuple[int, int]
    windows: list[WindowInfo]
    candidates: list[CandidateInfo]
    preset: str = ""
    deg_per_px_el: float | None = None
    #: Where the image's columns start after azimuth -180, and its rows below +90.
    az0_deg: float = 0.0
    el0_deg: float = 0.0
    #: The detector that ran: ``contours`` (thesis), ``openings`` (physics) or ``facade``.
    method: str = "contours"
    #: No scanner (preset facade): ``scanner`` is a viewpoint in front of the windows and
    #: there are no spherical images or candidate frustums.
    scanner_free: bool = False
    #: The scans the windows come from (``scans``), those with a position, in file order.
    scans: list[ScanInfo] = field(default_factory=list)
    #: How several scans were told apart (``scans_by``): ``e57``, ``point_source_id``,
    #: ``gps_time`` or ``trajectory`` (a mobile run); empty for a one-scan run.
    scans_by: str = ""

    @property
    def mobile(self) -> bool:
        """True for a mobile run: its scans are time slices along one trajectory."""
        return self.scans_by == "trajectory" and len(self.scans) >= 2

    def trajectory(self) -> NDArray[np.float64]:
        """A mobile run's sensor path: its slices' positions in time order, shape (K, 3),
        input coordinates (a slice's ``index`` counts time steps from the run's start)."""
        order = sorted(self.scans, key=lambda scan: scan.index)
        return np.array([scan.scanner for scan in order], dtype=np.float64).reshape(-1, 3)

    def stations(self) -> list[ScanInfo]:
        """The stations of a multi-station run (not a mobile run's slices), else none."""
        return [] if self.mobile or len(self.scans) < 2 else list(self.scans)


@dataclass(frozen=True)
class Cloud:
    """Points to draw.

    Attributes
    ----------
    points : ndarray of shape (N, 3), float64, metres
        Input coordinates.
    window_id : ndarray of shape (N,), int32
        Window of each point, 0 = none.
    source : Path
        File the points came from.
    n_total : int
        Number of points with coordinates in the file, before subsampling (a pulse
        that returned nothing is not a point here).
    """

    points: NDArray[np.float64]
    window_id: NDArray[np.int32]
    source: Path
    n_total: int
    notes: list[str] = field(default_factory=list)

    @property
    def subsampled(self) -> bool:
        """True when fewer points are held than the file has."""
        return len(self.points) < self.n_total


def _as_vec(value: Any, shape: tuple[int, ...], what: str, path: Path) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ViewerError(f"{path}: {what} is not numeric ({exc})") from None
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise ViewerError(f"{path}: {what} should be finite numbers of shape {shape}, "
                          f"got {np.shape(value)}")
    return arr


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ViewerError(f"{path} not found")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ViewerError(f"cannot read {path}: {exc}") from None
    if not isinstance(doc, dict):
        raise ViewerError(f"{path}: expected a JSON object, got {type(doc).__name__}")
    return doc


def read_detection(out_dir: Path, /) -> Detection:
    """Read ``OUT_DIR/windows.json``.

    Parameters
    ----------
    out_dir : Path
        A folder written by ``glasscore detect --out``.

    Returns
    -------
    Detection

    Raises
    ------
    ViewerError
        The folder or ``windows.json`` is missing or malformed.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ViewerError(f"output folder {out_dir} not found; give the folder written by "
                          "'glasscore detect --out DIR'")
    path = out_dir / "windows.json"
    if not path.is_file():
        raise ViewerError(f"{path} not found; is {out_dir} a folder written by "
                          "'glasscore detect --out DIR'?")
    doc = _read_json(path)
    if doc.get("format") != WINDOWS_FORMAT:
        raise ViewerError(f"{path}: format is {doc.get('format')!r}, expected {WINDOWS_FORMAT!r}")
    try:
        image = doc["image"]
        deg = float(image["deg_per_px"])
        deg_el = float(image.get("deg_per_px_el", deg))
        az0, el0 = float(image.get("az0_deg", 0.0)), float(image.get("el0_deg", 0.0))
        size = (int(image["width"]), int(image["height"]))
        windows = [
            WindowInfo(
                id=int(w["id"]),
                candidate_id=int(w.get("candidate_id", 0)),
                score=float(w["score"]),
                kind=str(w.get("kind", "glass")),
                corners=_as_vec(w["corners"], (4, 3), f"window {w['id']} corners", path),
                center=_as_vec(w["center"], (3,), f"window {w['id']} center", path),
                normal=_as_vec(w["normal"], (3,), f"window {w['id']} normal", path),
                width_m=float(w.get("width_m", 0.0)),
                height_m=float(w.get("height_m", 0.0)),
                n_points=int(w.get("n_points", 0)),
                kind_confidence=(None if w.get("kind_confidence") is None
                                 else float(w["kind_confidence"])),
                features={str(k): float(v) for k, v in (w.get("features") or {}).items()},
            )
            for w in doc["windows"]
        ]
        candidates = [
            CandidateInfo(
                id=int(c["id"]),
                accepted=bool(c["accepted"]),
                polygon_px=np.asarray(c.get("polygon_px", []), dtype=np.float64).reshape(-1, 2),
                bbox_px=tuple(int(v) for v in c["bbox_px"]),  # type: ignore[arg-type]
                reason=str(c.get("reason", "")),
            )
            for c in doc["candidates"]
        ]
        scans = _scans(doc.get("scans") or [], path)
        scans_by = str(doc.get("scans_by") or "")
        scanner_free = doc["scanner"] is None
        if scanner_free:
            # the scanner-free method (preset facade): no scanner, no spherical image;
            # a viewpoint 10 m in front of the windows stands in for the scanner
            scanner = _viewpoint(windows)
            deg = deg_el = 1.0
        else:
            scanner = _as_vec(doc["scanner"], (3,), "scanner", path)
    except (KeyError, TypeError, ValueError) as exc:
        raise ViewerError(f"{path}: malformed ({type(exc).__name__}: {exc})") from None
    if not (deg > 0 and deg_el > 0):
        raise ViewerError(f"{path}: image.deg_per_px and deg_per_px_el must be > 0, got "
                          f"{deg} and {deg_el}")
    return Detection(path=path, source=str(doc.get("source", "")), scanner=scanner,
                     deg_per_px=deg, image_size=size, windows=windows,
                     candidates=[] if scanner_free else candidates,
                     preset=str(doc.get("preset", "")),
                     deg_per_px_el=None if deg_el == deg else deg_el,
                     az0_deg=az0, el0_deg=el0,
                     scanner_free=scanner_free, method=_method(doc),
                     scans=scans, scans_by=scans_by)


def _scans(entries: Any, path: Path) -> list[ScanInfo]:
    """The ``scans`` of a ``windows.json`` that carry a position (``scanner``)."""
    if not isinstance(entries, list):
        raise ViewerError(f"{path}: scans should be a list, got {type(entries).__name__}")
    out = []
    for k, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ViewerError(f"{path}: scans[{k}] should be an object, got "
                              f"{type(entry).__name__}")
        index = int(entry.get("index", k))
        if entry.get("scanner") is None:
            log.warning("%s: scan %d has no scanner position; not drawn", path, index)
            continue
        out.append(ScanInfo(index=index, name=str(entry.get("name", f"scan {index}")),
                            scanner=_as_vec(entry["scanner"], (3,), f"scans[{k}].scanner",
                                            path)))
    return out


def _method(doc: dict[str, Any]) -> str:
    """The detector of a ``windows.json``: its ``params.pipeline.method``, else the one of
    its preset's name."""
    method = ((doc.get("params") or {}).get("pipeline") or {}).get("method")
    if isinstance(method, str) and method:
        return method
    preset = str(doc.get("preset", ""))
    return {"physics": "openings", "facade": "facade"}.get(preset, "contours")


def _viewpoint(windows: list[WindowInfo]) -> NDArray[np.float64]:
    """A point 10 m in front of the windows' middle (the origin without windows)."""
    if not windows:
        return np.zeros(3)
    centre = np.mean([w.center for w in windows], axis=0)
    normal = np.mean([w.normal for w in windows], axis=0)
    norm = float(np.linalg.norm(normal))
    return np.asarray(centre + (10.0 * normal / norm if norm > 1e-9 else 0.0),
                      dtype=np.float64)


def find_cloud_file(out_dir: Path, /, *, source: str = "") -> Path:
    """The labelled cloud of an output folder: ``<stem>_glass.las``, else ``_glass.ply``.

    The LAS is preferred because it carries ``glass_window_id`` natively. When several
    clouds are present, the one whose stem matches ``source`` wins.

    Raises
    ------
    ViewerError
        Neither file exists.
    """
    out_dir = Path(out_dir)
    stem = Path(source).stem if source else ""
    for suffix in (".las", ".laz", ".ply"):
        if stem and (out_dir / f"{stem}_glass{suffix}").is_file():
            return out_dir / f"{stem}_glass{suffix}"
        found = sorted(out_dir.glob(f"*_glass{suffix}"))
        if found:
            return found[0]
    raise ViewerError(f"no labelled cloud (*_glass.las or *_glass.ply) in {out_dir}; "
                      "give the scan with --scan SCAN")


# --- cloud readers ---------------------------------------------------------------------

def _read_labelled(path: Path) -> tuple[NDArray[np.float64], NDArray[np.int32] | None]:
    """Points and (if stored) ``glass_window_id`` of a LAS/LAZ/PLY; None for other formats."""
    suffix = path.suffix.lower()
    if suffix in (".las", ".laz"):
        import laspy  # a core dependency of glasscore

        try:
            las = laspy.read(path)
        except (OSError, laspy.errors.LaspyException) as exc:
            raise ViewerError(f"cannot read {path}: {exc}") from None
        points = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])
        names = set(las.point_format.dimension_names)
        wid = (np.asarray(las["glass_window_id"], dtype=np.int32)
               if "glass_window_id" in names else None)
        points = points.astype(np.float64)
        # LAS has no NaN: glasscore writes a point without coordinates (a ring lidar's
        # pulse that returned nothing) at the header's offset, flagged withheld
        withheld = np.asarray(las.withheld, dtype=bool)
        if withheld.any():
            points[withheld] = np.nan
        return points, wid
    if suffix == ".ply":
        from glasscore.io import read_ply_properties

        try:
            props = read_ply_properties(path)
        except GlassError as exc:
            raise ViewerError(str(exc)) from None
        except (OSError, KeyError, ValueError, StopIteration, UnicodeDecodeError) as exc:
            raise ViewerError(f"cannot read PLY {path}: {type(exc).__name__}: {exc}") from None
        if not {"x", "y", "z"} <= props.keys():
            raise ViewerError(f"{path}: PLY vertices lack x, y, z")
        points = np.column_stack([props["x"], props["y"], props["z"]]).astype(np.float64)
        key = next((k for k in ("scalar_glass_window_id", "glass_window_id") if k in props), "")
        wid = np.rint(props[key]).astype(np.int32) if key else None
        return points, wid
    raise ViewerError(f"{path}: cannot read {suffix!r} here")


def label_by_panes(points: NDArray[np.float64], windows: list[WindowInfo], /, *,
                   plane_tol_m: float = 0.1, grow_m: float = 0.05) -> NDArray[np.int32]:
    """Label points lying on a window pane (for scans that carry no ``glass_window_id``).

    A point gets window ``w.id`` when it is within ``plane_tol_m`` of the pane's plane and
    inside its rectangle grown by ``grow_m`` on every side.

    Parameters
    ----------
    points : ndarray of shape (N, 3), metres
    windows : list of WindowInfo

    Returns
    -------
    ndarray of shape (N,), int32
        Window id per point, 0 = none.
    """
    out = np.zeros(len(points), dtype=np.int32)
    for w in windows:
        c0 = w.corners[0]
        u = w.corners[1] - c0
        v = w.corners[3] - c0
        lu, lv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
        if lu == 0 or lv == 0:
            continue
        u, v = u / lu, v / lv
        n = np.cross(u, v)
        rel = points - c0
        su, sv, sn = rel @ u, rel @ v, rel @ n
        hit = ((np.abs(sn) <= plane_tol_m) & (su >= -grow_m) & (su <= lu + grow_m)
               & (sv >= -grow_m) & (sv <= lv + grow_m) & (out == 0))
        out[hit] = w.id
    return out


def subsample_indices(n: int, /, *, max_points: int, seed: int = 0) -> NDArray[np.intp] | None:
    """Sorted indices of a uniform seeded subsample of ``max_points`` of ``n``, or None.

    Examples
    --------
    >>> subsample_indices(10, max_points=20) is None
    True
    >>> len(subsample_indices(10, max_points=4, seed=1))
    4
    """
    if max_points <= 0 or n <= max_points:
        return None
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(n, size=max_points, replace=False))


def load_cloud(path: Path, /, *, detection: Detection, max_points: int = DEFAULT_MAX_POINTS,
               seed: int = 0) -> Cloud:
    """Read the cloud to draw, with per-point window ids, subsampled above ``max_points``.

    LAS/LAZ/PLY files with ``glass_window_id`` keep their labels. Any other scan (or one
    without labels) is read with :func:`glasscore.io.read_scan` and labelled from the
    panes in ``windows.json`` (:func:`label_by_panes`).
    """
    path = Path(path)
    if not path.is_file():
        raise ViewerError(f"scan {path} not found")
    notes: list[str] = []
    points: NDArray[np.float64]
    wid: NDArray[np.int32] | None
    if path.suffix.lower() in (".las", ".laz", ".ply"):
        points, wid = _read_labelled(path)
    else:
        from glasscore.io import read_scan

        try:
            points = np.asarray(read_scan(path).points, dtype=np.float64)
        except GlassError as exc:
            raise ViewerError(str(exc)) from None
        wid = None
    if len(points) == 0:
        raise ViewerError(f"{path}: the cloud holds no points")
    # pulses that returned nothing (NaN in a PCD or PLY, withheld in a LAS) are not drawn
    valid = np.isfinite(points).all(axis=1)
    if not valid.all():
        if not valid.any():
            raise ViewerError(f"{path}: none of its {len(points):,} points has finite "
                              "coordinates")
        notes.append(f"{int((~valid).sum()):,} points without coordinates (no return) "
                     "left out")
        log.info(notes[-1])
        points = points[valid]
        wid = None if wid is None else wid[valid]
    n_total = len(points)
    # Subsample first: a point's label depends on the point alone, so labelling only the
    # points drawn gives the same labels without a pass over the whole scan per pane.
    idx = subsample_indices(n_total, max_points=max_points, seed=seed)
    if idx is not None:
        points = points[idx]
        wid = None if wid is None else wid[idx]
    if wid is None:
        wid = label_by_panes(points, detection.windows)
        notes.append(f"{path.name} has no glass_window_id: window points taken from the panes")
        log.warning(notes[-1])
    if idx is not None:
        notes.append(f"showing a uniform subsample of {len(idx):,} of {n_total:,} points "
                     f"(seed {seed}; raise --max-points to see more)")
        log.warning(notes[-1])
    return Cloud(points=points, window_id=wid, source=path, n_total=n_total, notes=notes)


def read_truth(truth_dir: Path, /) -> list[TruthRegion]:
    """Rectangles of ``TRUTH_DIR/regions.json`` (or ``TRUTH_DIR/truth/regions.json``).

    Regions keep their kind (``window``, ``door``, ...); openings get kind ``opening``.
    """
    truth_dir = Path(truth_dir)
    path = truth_dir / "regions.json"
    if not path.is_file() and (truth_dir / "truth" / "regions.json").is_file():
        path = truth_dir / "truth" / "regions.json"
    if not path.is_file():
        raise ViewerError(f"no regions.json in truth folder {truth_dir}")
    doc = _read_json(path)
    if doc.get("format", REGIONS_FORMAT) != REGIONS_FORMAT:
        raise ViewerError(f"{path}: format is {doc.get('format')!r}, expected {REGIONS_FORMAT!r}")
    out: list[TruthRegion] = []
    try:
        for key in ("regions", "openings"):
            for r in doc.get(key, []):
                if "corners" not in r:
                    log.warning("%s: %s %s has no corners; not drawn", path, key, r.get("id"))
                    continue
                kind = "opening" if key == "openings" else str(r.get("kind", "window"))
                out.append(TruthRegion(id=int(r["id"]), kind=kind,
                                       corners=_as_vec(r["corners"], (4, 3),
                                                       f"{key} {r['id']} corners", path)))
    except (KeyError, TypeError, ValueError) as exc:
        raise ViewerError(f"{path}: malformed ({type(exc).__name__}: {exc})") from None
    return out


def find_images(out_dir: Path, /) -> dict[str, Path]:
    """Paths of ``OUT_DIR/images/{variance,clahe,edges,contours}.png``; all must exist."""
    folder = Path(out_dir) / "images"
    paths = {stage: folder / f"{stage}.png" for stage in IMAGE_STAGES}
    missing = [p.name for p in paths.values() if not p.is_file()]
    if missing:
        raise ViewerError(f"{folder}: missing {', '.join(missing)}; the pipeline figure needs "
                          "the images written by 'glasscore detect'")
    return paths


# --- spherical pixel geometry (docs/output-contract.md) ------------------------------

def pixel_to_direction(col: NDArray[np.float64], row: NDArray[np.float64], /, *,
                       deg_per_px: float, deg_el: float | None = None, az0_deg: float = 0.0,
                       el0_deg: float = 0.0) -> NDArray[np.float64]:
    """Unit direction from the scanner through pixel centres ``(col, row)``.

    ``azimuth = -180 + az0 + (col + 0.5) * deg``, ``elevation = 90 - el0 - (row + 0.5) *
    deg_el`` (``deg_el`` defaults to ``deg``; the offsets are ``image.az0_deg`` and
    ``image.el0_deg``, 0 when absent).

    Returns
    -------
    ndarray of shape (..., 3)
    """
    c, r = np.broadcast_arrays(np.asarray(col, dtype=np.float64),
                               np.asarray(row, dtype=np.float64))
    d = direction_of(c.ravel() + 0.5, r.ravel() + 0.5, deg_per_px, deg_el, az0_deg, el0_deg)
    return d.reshape(*c.shape, 3)


def points_to_pixel(points: NDArray[np.float64], /, *, scanner: NDArray[np.float64],
                    deg_per_px: float, deg_el: float | None = None, az0_deg: float = 0.0,
                    el0_deg: float = 0.0) -> NDArray[np.float64]:
    """Continuous ``(col, row)`` of points, the inverse of :func:`pixel_to_direction`.

    Returns
    -------
    ndarray of shape (N, 2)
    """
    rel = np.atleast_2d(np.asarray(points, dtype=np.float64)) - scanner
    return image_position(rel, deg_per_px, deg_el, az0_deg, el0_deg) - 0.5


def sample_polygon(corners: NDArray[np.float64], /, *, per_edge: int = 24) -> NDArray[np.float64]:
    """Points along the closed polygon through ``corners`` (K, D), ``per_edge`` per edge.

    Returns
    -------
    ndarray of shape (K * per_edge + 1, D)
        The first point is repeated at the end.
    """
    c = np.asarray(corners, dtype=np.float64)
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)[:, None]
    nxt = np.roll(c, -1, axis=0)
    pts = np.concatenate([a + t * (b - a) for a, b in zip(c, nxt, strict=True)])
    return np.vstack([pts, c[:1]])
