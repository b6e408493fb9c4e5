"""Hand-cut ground truth: one point cloud per glass region, mapped back onto the scene.

A truth folder holds the clouds a person cut out of the scan in CloudCompare (LAS, LAZ,
PLY, ASC/XYZ/TXT or PCD, one file per region) and, optionally, ``regions.json``::

    {"format": "glasscore.regions/1", "scene": "office_s1",
     "regions": [{"id": 1, "file": "region_001.las", "kind": "window",
                  "corners": [[x, y, z], ...4], "center": [...], "normal": [...],
                  "width_m": 1.2, "height_m": 1.5}, ...],
     "openings": [{"id": 9, "kind": "opening", "corners": [...]}],
     "unseen": [{"id": 4, "kind": "window", "corners": [...]}]}

Every key but ``file`` or ``corners`` (one of the two) is optional; ``kind`` defaults to
``window``. Without ``regions.json`` every cloud file of the folder is a ``window``
region. Cloud files that ``regions.json`` does not name are added as ``window`` regions
too (and logged).

Each cut cloud is mapped back onto the scene's points by nearest neighbour within
``tolerance_m`` (default 1 mm, enough for the quantisation of a LAS round trip); if
fewer than ``min_matched_frac`` (default half) of its points find a scene point, the
file does not belong to the scene and :class:`TruthError` names it.

Where a region has no rectangle, it is derived from its points by
:func:`robust_plane_rect`: a RANSAC plane refined by PCA on its inliers (so frame
profiles standing off the pane and stray points behind it drop out), then trimmed
percentiles (2nd to 98th) of the inliers' in-plane coordinates along the horizontal
in-plane axis and the vertical-ish axis, widened by the share the trimming cuts off a
uniformly sampled pane (so a clean pane is not shrunk).

Kinds: ``window``, ``door``, ``curtain_wall_pane`` and ``glass`` are glass; ``mirror``
regions are not glass (a detection there is a false positive, and their points are left
out of the point-level truth); ``opening`` regions (open doorways, empty frames) are not
glass and carry no points.

``unseen`` lists windows that are in the scene but that nobody could cut: the scan holds
too few of their points (the simulator lists a pane with fewer than 20 points so). They
are no truth to find, and a glass claim on one is no false positive either: it counts
neither way (``SceneTruth.unseen``; the matching's "don't care" regions). An unseen
mirror stays no glass: a claim there is still a false positive. Each entry needs
``corners``; ``kind`` defaults to ``window``.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from glasscore.errors import GlassError

__all__ = [
    "CLOUD_SUFFIXES",
    "GLASS_KINDS",
    "KIND_CLASS",
    "REGIONS_FORMAT",
    "PlaneRect",
    "SceneTruth",
    "TruthError",
    "TruthRegion",
    "load_truth",
    "map_to_scene",
    "plane_axes",
    "read_cloud_points",
    "robust_plane_rect",
    "scene_tree",
]

log = logging.getLogger(__name__)

REGIONS_FORMAT = "glasscore.regions/1"
CLOUD_SUFFIXES = (".las", ".laz", ".ply", ".asc", ".xyz", ".txt", ".pts", ".pcd")
GLASS_KINDS = ("window", "door", "curtain_wall_pane", "glass")
#: What a detection of the right kind on a region of this kind would say.
KIND_CLASS = {**{k: "glass" for k in GLASS_KINDS}, "mirror": "mirror", "opening": "opening"}


def scene_tree(points: ArrayLike, /) -> cKDTree:
    """A k-d tree over a scene's points whose indices are the points' rows. A row
    without coordinates (a ring lidar's pulse that returned nothing, NaN in an organized
    PCD) stands far out of reach, so it keeps its index and no cut point ever matches it
    (cKDTree refuses non-finite data)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    finite = np.all(np.isfinite(pts), axis=1)
    if not finite.all():
        pts = np.where(finite[:, None], pts, 1e30)
    return cKDTree(pts)


class TruthError(GlassError):
    """A truth folder, ``regions.json`` or cut cloud is missing, malformed, or does not
    belong to the scene it is scored against."""


def _unit(vec: ArrayLike, what: str) -> NDArray[np.float64]:
    v = np.asarray(vec, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-12:
        raise TruthError(f"{what}: expected a non-zero finite 3-vector, got {v.tolist()}")
    return v / n


def plane_axes(normal: ArrayLike, /) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """In-plane axes of a plane: ``u`` horizontal, ``v`` vertical-ish (upwards).

    ``u = normalize(z × n)``, so seen from the side ``normal`` points to, ``u`` points
    right; ``v = n × u``. For a horizontal plane ``u`` is the x axis projected into it.

    Parameters
    ----------
    normal : array_like of shape (3,)
        The plane's normal (need not be unit).

    Returns
    -------
    u, v : ndarray of shape (3,)
        Orthonormal in-plane axes.

    Examples
    --------
    >>> u, v = plane_axes([-1.0, 0.0, 0.0])
    >>> u.round(6).tolist(), v.round(6).tolist()
    ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0])
    """
    n = _unit(normal, "normal")
    u = np.cross([0.0, 0.0, 1.0], n)
    if np.linalg.norm(u) < 1e-6:
        u = np.array([1.0, 0.0, 0.0]) - n * n[0]
    u = u / np.linalg.norm(u)
    v = np.cross(n, u)
    return u, v / np.linalg.norm(v)


@dataclass(frozen=True)
class PlaneRect:
    """A planar quadrilateral (nominally a rectangle), in the scene's coordinates.

    Attributes
    ----------
    corners : ndarray of shape (4, 3), metres
        In order around the quadrilateral.
    center : ndarray of shape (3,), metres
    normal : ndarray of shape (3,)
        Unit normal; towards the scanner when that was known.
    width_m, height_m : float
        Mean lengths of the two pairs of opposite edges.
    """

    corners: NDArray[np.float64]
    center: NDArray[np.float64]
    normal: NDArray[np.float64]
    width_m: float
    height_m: float

    @classmethod
    def from_corners(cls, corners: ArrayLike, /, *, normal: ArrayLike | None = None,
                     center: ArrayLike | None = None,
                     scanner: ArrayLike | None = None) -> PlaneRect:
        """Build from 4 corners in order around the quadrilateral.

        Parameters
        ----------
        corners : array_like of shape (4, 3), metres
        normal : array_like of shape (3,), optional
            Default: from the cross product of the diagonals.
        center : array_like of shape (3,), optional
            Default: the mean of the corners.
        scanner : array_like of shape (3,), optional
            If given and ``normal`` is not, the normal is turned to face it.
        """
        c = np.asarray(corners, dtype=np.float64)
        if c.shape != (4, 3) or not np.all(np.isfinite(c)):
            raise TruthError(f"corners: expected 4 finite [x, y, z] points, got shape {c.shape}")
        if normal is None:
            n = _unit(np.cross(c[2] - c[0], c[3] - c[1]), "normal from the corners' diagonals")
            if scanner is not None and np.dot(np.asarray(scanner, float) - c.mean(0), n) < 0:
                n = -n
        else:
            n = _unit(normal, "normal")
        ctr = c.mean(axis=0) if center is None else np.asarray(center, np.float64).reshape(3)
        width = 0.5 * (np.linalg.norm(c[1] - c[0]) + np.linalg.norm(c[2] - c[3]))
        height = 0.5 * (np.linalg.norm(c[3] - c[0]) + np.linalg.norm(c[2] - c[1]))
        return cls(corners=c, center=ctr, normal=n, width_m=float(width),
                   height_m=float(height))

    @classmethod
    def from_extent(cls, center: ArrayLike, normal: ArrayLike, /, *, width_m: float,
                    height_m: float) -> PlaneRect:
        """An axis-aligned rectangle (along :func:`plane_axes`) of the given size.

        Corners are bottom-left, bottom-right, top-right, top-left as seen from the
        side the normal points to.
        """
        ctr = np.asarray(center, dtype=np.float64).reshape(3)
        n = _unit(normal, "normal")
        u, v = plane_axes(n)
        hw, hh = 0.5 * float(width_m), 0.5 * float(height_m)
        corners = np.stack([ctr - hw * u - hh * v, ctr + hw * u - hh * v,
                            ctr + hw * u + hh * v, ctr - hw * u + hh * v])
        return cls(corners=corners, center=ctr, normal=n, width_m=float(width_m),
                   height_m=float(height_m))

    def to_plane(self, points: ArrayLike, /) -> NDArray[np.float64]:
        """In-plane coordinates ``(s, t)`` along :func:`plane_axes`, relative to the centre.

        Parameters
        ----------
        points : array_like of shape (K, 3), metres

        Returns
        -------
        ndarray of shape (K, 2), metres
        """
        u, v = plane_axes(self.normal)
        d = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.center
        return np.stack([d @ u, d @ v], axis=1)

    def to_json(self) -> dict[str, Any]:
        """``corners``, ``center``, ``normal``, ``width_m``, ``height_m`` as plain lists."""
        return {
            "corners": [[round(float(x), 6) for x in c] for c in self.corners],
            "center": [round(float(x), 6) for x in self.center],
            "normal": [round(float(x), 6) for x in self.normal],
            "width_m": round(self.width_m, 6),
            "height_m": round(self.height_m, 6),
        }


@dataclass(frozen=True)
class TruthRegion:
    """One truth region.

    Attributes
    ----------
    id : int
    kind : str
        ``window``, ``door``, ``curtain_wall_pane``, ``glass``, ``mirror`` or ``opening``.
    rect : PlaneRect
    point_index : ndarray of shape (K,), int64
        Indices of the scene points the cut cloud maps to (sorted, unique); empty for
        regions without a file.
    file : Path or None
    matched_frac : float
        Share of the cut cloud's points that found a scene point (1.0 without a file).
    rect_derived : bool
        True when the rectangle was derived from the points.
    """

    id: int
    kind: str
    rect: PlaneRect
    point_index: NDArray[np.int64] = field(repr=False)
    file: Path | None = None
    matched_frac: float = 1.0
    rect_derived: bool = False

    @property
    def is_glass(self) -> bool:
        """Whether the region is glass (not a mirror, not an opening)."""
        return self.kind in GLASS_KINDS

    @property
    def kind_class(self) -> str:
        """``glass``, ``mirror`` or ``opening``."""
        return KIND_CLASS[self.kind]


@dataclass(frozen=True)
class SceneTruth:
    """All truth regions of one scene."""

    scene: str
    regions: list[TruthRegion]
    n_scene_points: int
    truth_dir: Path | None = None
    #: Windows of the scene with too few points to cut (``regions.json``'s ``unseen``):
    #: neither truth to find nor false positives where claimed.
    unseen: list[TruthRegion] = field(default_factory=list)

    @property
    def glass_regions(self) -> list[TruthRegion]:
        """The regions that are glass (window, door, curtain-wall pane)."""
        return [r for r in self.regions if r.is_glass]

    def glass_point_mask(self) -> NDArray[np.bool_]:
        """Per scene point: does it belong to a glass region (mirrors excluded)?

        Returns
        -------
        ndarray of shape (n_scene_points,), bool
        """
        mask = np.zeros(self.n_scene_points, dtype=bool)
        for r in self.glass_regions:
            mask[r.point_index] = True
        return mask


# --------------------------------------------------------------------------- reading


def read_cloud_points(path: str | Path, /) -> NDArray[np.float64]:
    """Read the XYZ of a point cloud file.

    Uses :func:`glasscore.io.read_scan` (every format it knows).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    ndarray of shape (N, 3), float64, metres

    Raises
    ------
    TruthError
        If the file is missing.
    glasscore.errors.GlassError
        Whatever :func:`glasscore.io.read_scan` raises for a bad file.
    """
    p = Path(path)
    if not p.is_file():
        raise TruthError(f"{p}: no such file")
    from glasscore.io import read_scan

    return np.asarray(read_scan(p).points, dtype=np.float64)


# --------------------------------------------------------------------------- geometry


def robust_plane_rect(points: ArrayLike, /, *, scanner: ArrayLike | None = None,
                      inlier_m: float = 0.02, trim_pct: float = 2.0, n_iter: int = 256,
                      max_sample: int = 4000, seed: int = 0) -> PlaneRect:
    """Plane rectangle of a cut cloud that frames and stray points do not inflate.

    1. RANSAC over ``n_iter`` random point triples (scored on at most ``max_sample``
       points): the plane with most points within ``inlier_m``.
    2. Twice: PCA (smallest singular vector) of the inliers, then inliers again.
    3. In-plane coordinates of the inliers along :func:`plane_axes` (horizontal,
       vertical-ish); the ``trim_pct`` and ``100 - trim_pct`` percentiles on each axis,
       widened by the share trimming removes from a uniformly sampled interval
       (``span / (1 - 2 trim_pct / 100)``), so a clean pane keeps its size.

    Parameters
    ----------
    points : array_like of shape (N, 3), metres
    scanner : array_like of shape (3,), optional
        If given, the normal faces it.
    inlier_m : float
        Distance to the plane that counts as on it, metres.
    trim_pct : float
        Percent trimmed on each side of each axis, in [0, 25).
    n_iter, max_sample, seed : int
        RANSAC trials, points used to score a trial, seed of the local RNG.

    Returns
    -------
    PlaneRect
        Corners bottom-left, bottom-right, top-right, top-left seen from the normal side.

    Raises
    ------
    TruthError
        With fewer than 3 finite points, or if all points lie on a line.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 3:
        raise TruthError(f"need at least 3 points to derive a plane rectangle, got {len(pts)}")
    if not 0 <= trim_pct < 25:
        raise TruthError(f"trim_pct must be in [0, 25), got {trim_pct}")
    rng = np.random.default_rng(seed)
    origin = pts.mean(axis=0)
    rel = pts - origin
    sample = rel if len(rel) <= max_sample else rel[rng.choice(len(rel), max_sample,
                                                                replace=False)]
    tri = rng.integers(0, len(rel), size=(n_iter, 3))
    normals = np.cross(rel[tri[:, 1]] - rel[tri[:, 0]], rel[tri[:, 2]] - rel[tri[:, 0]])
    lengths = np.linalg.norm(normals, axis=1)
    ok = lengths > 1e-9
    best_normal: NDArray[np.float64] | None = None
    if np.any(ok):
        normals = normals[ok] / lengths[ok, None]
        offsets = np.einsum("ij,ij->i", normals, rel[tri[ok, 0]])
        counts = (np.abs(sample @ normals.T - offsets) <= inlier_m).sum(axis=0)
        k = int(np.argmax(counts))
        best_normal, best_offset = normals[k], offsets[k]
        inliers = np.abs(rel @ best_normal - best_offset) <= inlier_m
    else:
        inliers = np.ones(len(rel), dtype=bool)
    for _ in range(2):
        if inliers.sum() < 3:
            break
        centre = rel[inliers].mean(axis=0)
        _, sing, vt = np.linalg.svd(rel[inliers] - centre, full_matrices=False)
        if sing[1] < 1e-9:
            raise TruthError("the points lie on a line; cannot derive a plane rectangle")
        best_normal = vt[2]
        inliers = np.abs((rel - centre) @ best_normal) <= inlier_m
    if best_normal is None or inliers.sum() < 3:
        raise TruthError("no plane with at least 3 points found in the cut cloud")
    normal = best_normal
    plane_pts = pts[inliers]
    centre = plane_pts.mean(axis=0)
    if scanner is not None and np.dot(np.asarray(scanner, float) - centre, normal) < 0:
        normal = -normal
    elif scanner is None and (normal[0], normal[1], normal[2]) < (0.0, 0.0, 0.0):
        normal = -normal  # deterministic sign without a scanner
    u, v = plane_axes(normal)
    s = (plane_pts - centre) @ u
    t = (plane_pts - centre) @ v
    widen = 1.0 / (1.0 - 2.0 * trim_pct / 100.0)
    s_lo, s_hi = np.percentile(s, [trim_pct, 100.0 - trim_pct])
    t_lo, t_hi = np.percentile(t, [trim_pct, 100.0 - trim_pct])
    width = float(s_hi - s_lo) * widen
    height = float(t_hi - t_lo) * widen
    rect_centre = centre + 0.5 * (s_lo + s_hi) * u + 0.5 * (t_lo + t_hi) * v
    return PlaneRect.from_extent(rect_centre, normal, width_m=width, height_m=height)


# --------------------------------------------------------------------------- mapping


def map_to_scene(cut_points: ArrayLike, tree: cKDTree, /, *,
                 tolerance_m: float = 0.001) -> tuple[NDArray[np.int64], float]:
    """Scene point indices of a cut cloud's points (nearest neighbour within a tolerance).

    Parameters
    ----------
    cut_points : array_like of shape (K, 3), metres
    tree : scipy.spatial.cKDTree
        Built over the scene's points.
    tolerance_m : float
        Largest distance at which a cut point is the same as a scene point.

    Returns
    -------
    index : ndarray of shape (M,), int64
        Sorted unique scene indices that some cut point maps to.
    matched_frac : float
        Share of the cut points that found a scene point within the tolerance.
    """
    cut = np.asarray(cut_points, dtype=np.float64).reshape(-1, 3)
    if len(cut) == 0:
        return np.zeros(0, dtype=np.int64), 0.0
    dist, idx = tree.query(cut, k=1, distance_upper_bound=tolerance_m)
    hit = np.isfinite(dist)
    return np.unique(idx[hit]).astype(np.int64), float(hit.mean())


def read_json(path: Path, error: type[Exception], /) -> Any:
    """The JSON document in ``path``; ``error`` (one line, with the path) if the file
    cannot be read or is not JSON."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(f"{path}: cannot read as JSON ({exc})") from None


def _load_regions_json(path: Path) -> dict[str, Any]:
    doc = read_json(path, TruthError)
    if not isinstance(doc, dict):
        raise TruthError(f"{path}: expected a JSON object, got {type(doc).__name__}")
    fmt = doc.get("format", REGIONS_FORMAT)
    if fmt != REGIONS_FORMAT:
        raise TruthError(f"{path}: format {fmt!r} is not {REGIONS_FORMAT!r}")
    for key in ("regions", "openings", "unseen"):
        if not isinstance(doc.get(key, []), list):
            raise TruthError(f"{path}: {key!r} must be a list")
    return doc


def load_truth(truth_dir: str | Path, scene_points: ArrayLike, /, *,
               scanner: ArrayLike | None = None, tolerance_m: float = 0.001,
               min_matched_frac: float = 0.5, scene: str | None = None,
               default_scene: str | None = None, tree: cKDTree | None = None) -> SceneTruth:
    """Load a truth folder and map its cut clouds onto the scene's points.

    Parameters
    ----------
    truth_dir : str or Path
        Folder with cut clouds and optionally ``regions.json``.
    scene_points : array_like of shape (N, 3), metres
        The scene's points, in the scan's order.
    scanner : array_like of shape (3,), optional
        Turns derived normals towards the scanner.
    tolerance_m : float
        Nearest-neighbour tolerance of the mapping, metres (default 1 mm).
    min_matched_frac : float
        A cut cloud with a smaller share of mapped points does not belong to the scene.
    scene : str, optional
        Scene name; default ``regions.json``'s ``scene``, else ``default_scene``, else
        the name of the truth folder's parent.
    default_scene : str, optional
    tree : cKDTree, optional
        A tree over ``scene_points`` to reuse.

    Returns
    -------
    SceneTruth

    Raises
    ------
    TruthError
        If the folder is missing or empty, ``regions.json`` is malformed, a listed file
        is missing, or a cut cloud does not belong to the scene (the message names it).
    """
    tdir = Path(truth_dir)
    if not tdir.is_dir():
        raise TruthError(f"truth folder {tdir} does not exist (expected a folder of cut "
                         "clouds, optionally with regions.json)")
    if tolerance_m <= 0:
        raise TruthError(f"tolerance_m must be > 0, got {tolerance_m}")
    pts = np.asarray(scene_points, dtype=np.float64).reshape(-1, 3)
    if tree is None:
        tree = scene_tree(pts)
    rj = tdir / "regions.json"
    doc = _load_regions_json(rj) if rj.is_file() else {}
    entries: list[tuple[dict[str, Any], str]] = [(e, "window") for e in doc.get("regions", [])]
    # The simulator numbers openings on their own; an opening whose id a glass region
    # already has gets the next free id, so every region of the scene has its own.
    taken = {int(e["id"]) for e, _ in entries if isinstance(e, dict) and "id" in e}
    next_free = max(taken, default=0) + 1
    for e in doc.get("openings", []):
        if isinstance(e, dict) and "id" in e and int(e["id"]) in taken:
            e = {**e, "id": next_free}
        if isinstance(e, dict) and "id" in e:
            taken.add(int(e["id"]))
            next_free = max(taken) + 1
        entries.append((e, "opening"))
    listed = {str(e.get("file")) for e, _ in entries if isinstance(e, dict) and e.get("file")}
    extra = sorted(p for p in tdir.iterdir()
                   if p.suffix.lower() in CLOUD_SUFFIXES and p.is_file() and p.name not in listed
                   and not p.name.endswith(".scanner.txt"))
    if extra and doc:
        log.info("%s: cut clouds not named in regions.json, scored as windows: %s", tdir,
                 ", ".join(p.name for p in extra))
    used_ids = {int(e["id"]) for e, _ in entries if isinstance(e, dict) and "id" in e}
    next_id = max(used_ids, default=0) + 1
    for p in extra:
        entries.append(({"id": next_id, "file": p.name}, "window"))
        next_id += 1
    if not entries:
        raise TruthError(f"truth folder {tdir} holds neither regions.json nor cut clouds "
                         f"({', '.join(CLOUD_SUFFIXES)})")
    regions = [_build_region(e, default_kind, tdir, tree, scanner=scanner,
                             tolerance_m=tolerance_m, min_matched_frac=min_matched_frac,
                             where=rj if doc else tdir)
               for e, default_kind in entries]
    ids = [r.id for r in regions]
    if len(set(ids)) != len(ids):
        raise TruthError(f"{rj}: region ids are not unique: {sorted(ids)}")
    unseen = [_unseen_region(e, rj, scanner=scanner) for e in doc.get("unseen", [])]
    name = scene or str(doc.get("scene") or default_scene or tdir.resolve().parent.name)
    return SceneTruth(scene=name, regions=regions, n_scene_points=len(pts), truth_dir=tdir,
                      unseen=unseen)


def _unseen_region(entry: Any, where: Path, *, scanner: ArrayLike | None) -> TruthRegion:
    """One ``unseen`` entry of ``regions.json``: a rectangle, no points."""
    if not isinstance(entry, dict) or entry.get("corners") is None:
        raise TruthError(f"{where}: an unseen region must be a JSON object with 'corners', "
                         f"got {entry!r}")
    kind = str(entry.get("kind", "window"))
    if kind not in KIND_CLASS:
        raise TruthError(f"{where}: unseen region {entry.get('id')}: unknown kind {kind!r}; "
                         f"expected one of {', '.join(KIND_CLASS)}")
    try:
        rid = int(entry.get("id", 0))
        rect = PlaneRect.from_corners(entry["corners"], normal=entry.get("normal"),
                                      center=entry.get("center"), scanner=scanner)
    except (TruthError, TypeError, ValueError) as exc:
        raise TruthError(f"{where}: unseen region {entry.get('id')}: {exc}") from None
    return TruthRegion(id=rid, kind=kind, rect=rect, point_index=np.zeros(0, dtype=np.int64))


def _build_region(entry: Any, default_kind: str, tdir: Path, tree: cKDTree, *,
                  scanner: ArrayLike | None, tolerance_m: float, min_matched_frac: float,
                  where: Path) -> TruthRegion:
    if not isinstance(entry, dict):
        raise TruthError(f"{where}: a region must be a JSON object, got {entry!r}")
    kind = str(entry.get("kind", default_kind))
    if kind not in KIND_CLASS:
        raise TruthError(f"{where}: region {entry.get('id')}: unknown kind {kind!r}; "
                         f"expected one of {', '.join(KIND_CLASS)}")
    try:
        rid = int(entry["id"])
    except (KeyError, TypeError, ValueError):
        raise TruthError(f"{where}: every region needs an integer 'id', got {entry!r}") from None
    file = entry.get("file")
    index = np.zeros(0, dtype=np.int64)
    frac = 1.0
    cut: NDArray[np.float64] | None = None
    path: Path | None = None
    if file:
        path = tdir / str(file)
        if not path.is_file():
            raise TruthError(f"{where}: region {rid}: cut cloud {path} does not exist")
        cut = read_cloud_points(path)
        if len(cut) == 0:
            raise TruthError(f"{path}: the cut cloud is empty")
        index, frac = map_to_scene(cut, tree, tolerance_m=tolerance_m)
        if frac < min_matched_frac:
            raise TruthError(
                f"{path}: only {100 * frac:.1f}% of its {len(cut)} points lie within "
                f"{1000 * tolerance_m:g} mm of a scene point (need {100 * min_matched_frac:g}%);"
                " it was not cut from this scene (wrong file, or shifted coordinates?)")
    corners = entry.get("corners")
    if corners is not None:
        rect = PlaneRect.from_corners(corners, normal=entry.get("normal"),
                                      center=entry.get("center"), scanner=scanner)
        derived = False
    elif cut is not None:
        try:
            rect = robust_plane_rect(cut, scanner=scanner)
        except TruthError as exc:
            raise TruthError(f"{path}: {exc}") from None
        derived = True
    else:
        raise TruthError(f"{where}: region {rid} has neither 'file' nor 'corners'")
    return TruthRegion(id=rid, kind=kind, rect=rect, point_index=index, file=path,
                       matched_frac=frac, rect_derived=derived)
