"""A building model as truth: the windows and doors of an IFC model as truth regions, so a
scan's detections can be scored against the model (``glasscore-eval score SCAN --truth
MODEL.ifc``) and the report can list what the scan shows that the model lacks, and the
reverse.

Regions. Each element's shape as IfcOpenShell builds it (world coordinates, metres) is a
box in its own frame (:class:`glasscore.io.ifc_model.ElementBox`: the normal its largest
faces share, horizontal along it, up); the region is the rectangle through the box's
middle, of its width and height, turned to face the scanner when one is known. Its
coordinates are taken back to the scan's through the model's ``IfcMapConversion``
(:mod:`glasscore.io.ifc_model`). Elements without a shape are left out (and logged).

Kinds (as ``regions.json`` has them, :mod:`glasscore.evaluation.truth`):

- ``IfcWindow``: ``window`` (glass).
- ``IfcDoor``: ``door`` (glass) when its ``Pset_DoorCommon.GlazingAreaFraction`` is
  above 0, a glazed door; else ``opening``: a model's door of unknown or no glazing is
  not counted as glass the scan missed, and a glass claim on it is a false positive
  for the reason ``opening``.
- ``IfcCovering`` with ``ObjectType`` MIRROR (as ``windows.ifc`` writes mirrors):
  ``mirror``.
- ``IfcOpeningElement`` of type ``OPENING`` that nothing fills (an open passage; the
  simulator's scene models write open doorways so, and ``windows.ifc`` the openings
  found): ``opening``. The openings a window or door fills are that element's.

The regions carry no points: point-level scores are not computed against a model.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from glasscore.evaluation.matching import PRIMARY_IOU, Detection, SceneScore
from glasscore.evaluation.truth import PlaneRect, SceneTruth, TruthError, TruthRegion
from glasscore.io.ifc_model import element_boxes, model_frame, open_model

__all__ = ["IFC_SUFFIXES", "IfcTruth", "comparison_markdown", "is_ifc_path", "load_ifc_truth"]

log = logging.getLogger(__name__)

IFC_SUFFIXES = (".ifc",)


def is_ifc_path(path: str | Path, /) -> bool:
    """Whether ``--truth`` names an IFC model rather than a truth folder."""
    return Path(path).suffix.lower() in IFC_SUFFIXES


@dataclass(frozen=True)
class IfcTruth:
    """The truth of a model and what each region is in it.

    Attributes
    ----------
    truth : SceneTruth
    elements : dict of int to str
        Per region id, the element: its class, name and GlobalId.
    georeferenced : bool
        Whether the model's map conversion took the regions to the scan's coordinates.
    """

    truth: SceneTruth
    elements: dict[int, str]
    georeferenced: bool


def _door_kind(door: Any) -> str:
    import ifcopenshell.util.element

    glazing = ifcopenshell.util.element.get_pset(door, "Pset_DoorCommon",
                                                 "GlazingAreaFraction")
    return "door" if isinstance(glazing, int | float) and glazing > 0 else "opening"


def load_ifc_truth(path: str | Path, /, *, scanner: ArrayLike | None = None,
                   scene: str | None = None, default_scene: str | None = None) -> IfcTruth:
    """The truth regions of the IFC model in ``path`` (module docstring).

    Parameters
    ----------
    path : str or Path
        The model (IFC4 or IFC4X3).
    scanner : array_like of shape (3,), optional
        In the scan's coordinates; turns the regions' normals towards it.
    scene, default_scene : str, optional
        The scene's name; default ``default_scene``, else the model's file stem.

    Raises
    ------
    TruthError
        If the model cannot be read, or holds no window, door or mirror with a shape.
    """
    from glasscore.errors import InputFileError

    p = Path(path)
    try:
        f = open_model(p, what="--truth")
    except InputFileError as exc:
        raise TruthError(str(exc)) from None
    mf = model_frame(f)
    kinds: dict[int, str] = {}
    for e in f.by_type("IfcWindow"):
        kinds[e.id()] = "window"
    for e in f.by_type("IfcDoor"):
        kinds[e.id()] = _door_kind(e)
    for e in f.by_type("IfcCovering"):
        if (e.ObjectType or "").upper() == "MIRROR":
            kinds[e.id()] = "mirror"
    for e in f.by_type("IfcOpeningElement"):
        if e.PredefinedType == "OPENING" and not e.HasFillings:
            kinds[e.id()] = "opening"
    elements = [f.by_id(i) for i in sorted(kinds)]
    boxes = element_boxes(f, elements)
    if len(boxes) < len(elements):
        built = {b.element.id() for b in boxes}
        log.info("%s: %d windows/doors without a shape are left out: %s", p,
                 len(elements) - len(boxes),
                 ", ".join(e.GlobalId for e in elements if e.id() not in built))
    if not boxes:
        raise TruthError(f"--truth {p}: the model holds no IfcWindow, IfcDoor or mirror "
                         "with a shape to score against")
    origin = None if scanner is None else np.asarray(scanner, dtype=np.float64).reshape(3)
    regions, names = [], {}
    for rid, b in enumerate(boxes, start=1):
        centre = mf.input_points(b.centre)[0]
        normal = mf.input_direction(b.normal)
        if origin is not None and np.dot(origin - centre, normal) < 0:
            normal = -normal
        # the rectangle along the box's own axes (input frame), not plane_axes: the same
        # for an upright element, and right for a tilted one
        u, v = mf.input_direction(b.u), mf.input_direction(b.v)
        hw, hh = 0.5 * float(b.size[0]), 0.5 * float(b.size[1])
        if np.dot(np.cross(u, v), normal) < 0:
            u = -u  # corners anticlockwise seen from the normal's side
        corners = np.stack([centre - hw * u - hh * v, centre + hw * u - hh * v,
                            centre + hw * u + hh * v, centre - hw * u + hh * v])
        rect = PlaneRect(corners=corners, center=centre, normal=normal,
                         width_m=2 * hw, height_m=2 * hh)
        e = b.element
        regions.append(TruthRegion(id=rid, kind=kinds[e.id()], rect=rect,
                                   point_index=np.zeros(0, dtype=np.int64), file=p))
        names[rid] = f"{e.is_a()} {e.Name!r} ({e.GlobalId})" if e.Name else \
            f"{e.is_a()} {e.GlobalId}"
    truth = SceneTruth(scene=scene or default_scene or p.stem, regions=regions,
                       n_scene_points=0, truth_dir=p.parent)
    return IfcTruth(truth=truth, elements=names, georeferenced=mf.georeferenced)


def _nearest(centre: Any, others: Sequence[tuple[str, Any]]) -> str:
    if not others:
        return "none to compare with"
    d = [float(np.linalg.norm(np.asarray(c) - centre)) for _, c in others]
    k = int(np.argmin(d))
    return f"nearest {others[k][0]} at {d[k]:.2f} m"


def comparison_markdown(score: SceneScore, model: IfcTruth, /) -> str:
    """The report's "Scan versus model" section: the glass detections that match no
    element of the model (at IoU 0.5; those on a door of unknown glazing or a mirror are
    listed with the truth's reason), and the model's glass windows and doors that no
    detection matches, each with the centre distance to the nearest of the other side."""
    ts = score.thresholds[PRIMARY_IOU]
    regions = {r.id: r for r in model.truth.regions}
    dets = {d.id: d for d in score.detections}
    model_side = [(model.elements[r.id], r.rect.center) for r in model.truth.regions]
    scan_side = [(f"detection {d.id}", d.center) for d in score.detections]

    def det_line(d: Detection, why: str) -> str:
        c = d.center
        return (f"- detection {d.id} ({d.kind}, score {d.score:.2f}) at ({c[0]:.2f}, "
                f"{c[1]:.2f}, {c[2]:.2f}){why}: {_nearest(c, model_side)}")

    lines = ["", "## Scan versus model", "",
             "Coordinates: " + ("the model's, through its IfcMapConversion" if
                                model.georeferenced else "the model's world coordinates, "
                                "taken as the scan's (no IfcMapConversion)") + ".", "",
             f"In the scan, not in the model (IoU {PRIMARY_IOU:g}):"]
    scan_only = []
    for fp in ts.false_positives:
        if fp.reason == "duplicate":  # the window is in the model; another claim took it
            continue
        on = ("" if fp.region_id is None or fp.reason == "no_match" else
              f" (on {fp.reason} {model.elements[fp.region_id]})")
        scan_only.append(det_line(dets[fp.detection_id], on))
    lines += scan_only or ["- none"]
    lines += ["", f"In the model, not in the scan (IoU {PRIMARY_IOU:g}):"]
    model_only = []
    for rid in ts.missed:
        r = regions[rid]
        c = r.rect.center
        model_only.append(f"- {model.elements[rid]} ({r.kind}) at ({c[0]:.2f}, {c[1]:.2f}, "
                          f"{c[2]:.2f}): {_nearest(c, scan_side)}")
    lines += model_only or ["- none"]
    return "\n".join(lines) + "\n"
