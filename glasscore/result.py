"""What a detection returns: candidates, windows, per-point labels, images, timings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

WINDOWS_FORMAT = "glasscore.windows/1"


@dataclass(frozen=True)
class Candidate:
    """A contour of the edge image that had four corners after Douglas-Peucker.

    ``polygon_px`` and ``bbox_px`` are in image pixels, ``(col, row)`` order, with
    ``bbox_px = (col0, row0, col1, row1)`` inclusive. ``reason`` says why a rejected
    candidate was rejected (empty when accepted).
    """

    id: int
    accepted: bool
    polygon_px: list[list[int]]
    bbox_px: tuple[int, int, int, int]
    corner_angles_deg: list[float]
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "accepted": self.accepted,
            "polygon_px": [[int(c), int(r)] for c, r in self.polygon_px],
            "bbox_px": [int(v) for v in self.bbox_px],
            "corner_angles_deg": [round(float(a), 3) for a in self.corner_angles_deg],
            "reason": self.reason,
        }


@dataclass(frozen=True)
class Window:
    """A detected window as a plane rectangle, in the input's coordinates.

    ``corners`` has shape (4, 3), metres, in order around the rectangle (bottom-left,
    bottom-right, top-right, top-left as seen from the scanner). ``normal`` is a unit
    vector pointing from the pane towards the scanner.
    """

    id: int
    candidate_id: int
    score: float
    kind: str
    corners: NDArray[np.float64]
    center: NDArray[np.float64]
    normal: NDArray[np.float64]
    width_m: float
    height_m: float
    n_points: int
    features: dict[str, float] = field(default_factory=dict)
    #: How sure the kind is, 0.5..1 (None: the method does not tell kinds apart).
    kind_confidence: float | None = None
    #: The evidence the kind rests on (names of ``features`` tests; empty: not given).
    kind_basis: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "id": self.id,
            "candidate_id": self.candidate_id,
            "score": float(self.score),
            "kind": self.kind,
            "corners": [[float(v) for v in c] for c in self.corners],
            "center": [float(v) for v in self.center],
            "normal": [float(v) for v in self.normal],
            "width_m": float(self.width_m),
            "height_m": float(self.height_m),
            "n_points": int(self.n_points),
            "features": {k: float(v) for k, v in self.features.items()},
        }
        if self.kind_confidence is not None:
            doc["kind_confidence"] = round(float(self.kind_confidence), 4)
            doc["kind_basis"] = list(self.kind_basis)
        return doc

    @classmethod
    def from_json(cls, doc: dict[str, Any], /) -> Window:
        """The window of a ``windows[]`` entry of ``windows.json`` (:meth:`to_json`)."""
        conf = doc.get("kind_confidence")
        return cls(id=int(doc["id"]), candidate_id=int(doc["candidate_id"]),
                   score=float(doc["score"]), kind=str(doc["kind"]),
                   corners=np.asarray(doc["corners"], dtype=np.float64).reshape(4, 3),
                   center=np.asarray(doc["center"], dtype=np.float64).reshape(3),
                   normal=np.asarray(doc["normal"], dtype=np.float64).reshape(3),
                   width_m=float(doc["width_m"]), height_m=float(doc["height_m"]),
                   n_points=int(doc["n_points"]),
                   features={k: float(v) for k, v in doc.get("features", {}).items()},
                   kind_confidence=None if conf is None else float(conf),
                   kind_basis=tuple(doc.get("kind_basis", ())))


@dataclass
class DetectionResult:
    """Everything :func:`glasscore.detect` found.

    Attributes
    ----------
    window_id, candidate_id : ndarray of shape (N,), int32
        Per input point: the window / accepted candidate it belongs to, 0 = none.
    score : ndarray of shape (N,), float32
        Per input point: its window's score, 0 where ``window_id`` is 0.
    ghost : ndarray of shape (N,), bool, or None
        Points found to be ghosts: mirror images of the room seen behind glass or a
        mirror (``physics`` preset only; None for ``thesis``).
    images : dict of str to ndarray
        ``variance`` (float32, m²), ``variance8``, ``clahe``, ``edges`` (uint8) and
        ``contours`` (uint8 BGR, accepted green, rejected yellow).
    """

    #: The reference position; None for the scanner-free method (preset ``facade``).
    scanner: NDArray[np.float64] | None
    deg_per_px: float
    image_shape: tuple[int, int]
    candidates: list[Candidate]
    windows: list[Window]
    window_id: NDArray[np.int32]
    candidate_id: NDArray[np.int32]
    score: NDArray[np.float32]
    images: dict[str, NDArray[Any]]
    timings_s: dict[str, float]
    n_points: int
    ghost: NDArray[np.bool_] | None = None
    #: Tests that could not run on this input, e.g. ``ghost_intensity`` without intensity.
    tests_not_run: tuple[str, ...] = ()
    #: A row's elevation step where it differs from ``deg_per_px`` (a column's azimuth step).
    deg_el: float | None = None
    #: The scanner-free method's grid cell on the wall plane (its images are that grid,
    #: ``deg_per_px`` is 0 there).
    cell_m: float | None = None
    #: Where column 0 starts after azimuth -180, and row 0 below elevation +90, degrees
    #: (a grid fitted to the scanner's raster; 0 otherwise).
    az0_deg: float = 0.0
    el0_deg: float = 0.0

    def to_json(self, *, source: str, preset: str, params: dict[str, Any]) -> dict[str, Any]:
        """The ``windows.json`` document of the output contract (docs/output-contract.md)."""
        height, width = self.image_shape
        doc: dict[str, Any] = {
            "format": WINDOWS_FORMAT,
            "source": source,
            "scanner": None if self.scanner is None else [float(v) for v in self.scanner],
            "preset": preset,
            "params": params,
            "timings_s": {k: round(float(v), 4) for k, v in self.timings_s.items()},
            "n_points": int(self.n_points),
            "image": {"width": int(width), "height": int(height),
                      "deg_per_px": float(self.deg_per_px)},
            "candidates": [c.to_json() for c in self.candidates],
            "windows": [w.to_json() for w in self.windows],
        }
        if self.deg_el is not None and self.deg_el != self.deg_per_px:
            # Rows step further than columns (a ring lidar): an additive key, written
            # only then, so square-grid documents stay as they were.
            doc["image"]["deg_per_px_el"] = float(self.deg_el)
        if self.az0_deg or self.el0_deg:
            # A grid fitted to the scanner's raster starts off the round angles: additive
            # keys, written only then.
            doc["image"]["az0_deg"] = float(self.az0_deg)
            doc["image"]["el0_deg"] = float(self.el0_deg)
        if self.cell_m is not None:
            doc["image"]["cell_m"] = float(self.cell_m)
        if self.ghost is not None:
            doc["ghost_points"] = self.n_ghosts
        if self.tests_not_run:
            doc["tests_not_run"] = list(self.tests_not_run)
        return doc

    @property
    def n_ghosts(self) -> int:
        """Number of ghost points (0 for a method that does not find them)."""
        return 0 if self.ghost is None else int(np.count_nonzero(self.ghost))
