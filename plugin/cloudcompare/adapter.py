"""The one adapter between CloudCompare (``pycc``) and glasscore.

The GUI actions (:mod:`glasscore.cloudcompare.plugin`) and the command-line script
(:mod:`glasscore.cloudcompare.batch`) both go through :func:`run_on_cloud`. It only moves
data: it reads a ``ccPointCloud`` into the arrays :func:`glasscore.detect` takes, maps
preset and setting names onto :mod:`glasscore.params`, and writes the core's labels and
windows back as scalar fields and entities. Every decision (which points are glass,
which settings) is the core's.

Coordinates. CloudCompare stores points as float32 in a *local* frame; the entity's
Global Shift and Scale say how they relate to the file's coordinates
(``ccShiftedObject.h``: "Pglobal = Plocal/scale - shift", "Plocal = (Pglobal + shift) *
scale"). glasscore always receives global float64 coordinates, so its windows are in
the input's own coordinate system; new entities get local coordinates again and the
source's shift and scale (``copyGlobalShiftAndScale``).

This module never imports ``pycc`` at import time; pass ``pycc_module`` or let
:func:`run_on_cloud` import it inside CloudCompare.
"""

from __future__ import annotations

import importlib
import json
import logging
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import Cancelled, GlassError
from glasscore.io import read_sidecar_scanner, unit_intensity
from glasscore.params import Method, Params, get_preset, with_overrides

log = logging.getLogger(__name__)

#: Scalar fields written on the cloud (names follow the LAS/PLY output contract).
FIELD_WINDOW_ID = "glass_window_id"
FIELD_SCORE = "glass_score"
FIELD_CANDIDATE_ID = "glass_candidate_id"
FIELDS = (FIELD_WINDOW_ID, FIELD_SCORE, FIELD_CANDIDATE_ID)
#: Name of the child group that holds one mesh per window (replaced on every run).
GROUP_NAME = "Glass windows"
#: Metadata key on that group: its windows as JSON, the ``windows`` list of
#: ``windows.json`` (global coordinates), so an export can use the last detection; it is
#: saved with the group in a ``.bin`` file.
WINDOWS_KEY = "glasscore_windows"
#: Metadata key under which CloudCompare's E57 reader keeps the scan pose
#: (``E57Filter.cpp``: ``s_e57PoseKey = "E57_pose"``, ``poseMat.toString(12, ' ')``:
#: four text rows of four numbers, translation in the last column, local frame).
E57_POSE_KEY = "E57_pose"
#: Scalar-field names taken as the scan's intensity (E57 and LAS readers: "Intensity").
INTENSITY_NAMES = ("intensity", "scalar_intensity")

ProgressCallback = Callable[[str, float], None]
DetectFn = Callable[..., Any]


@dataclass(frozen=True)
class CloudSummary:
    """What one run did to one cloud.

    ``status`` is ``"ok"``, ``"cancelled"`` (cloud unchanged) or ``"error"`` (cloud
    unchanged, ``message`` says why and how to fix it).
    """

    cloud_name: str
    status: str
    message: str = ""
    n_points: int = 0
    n_candidates: int = 0
    n_accepted: int = 0
    n_windows: int = 0
    n_labelled: int = 0
    seconds: float = 0.0
    scanner: tuple[float, float, float] | None = None


# ------------------------------------------------------------------------ reading
def _import_pycc(pycc_module: ModuleType | None) -> ModuleType:
    if pycc_module is not None:
        return pycc_module
    return importlib.import_module("pycc")


def _vec(v: Any) -> NDArray[np.float64]:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def shift_and_scale(cloud: Any, /) -> tuple[NDArray[np.float64], float]:
    """The cloud's Global Shift (3,) and Global Scale."""
    return _vec(cloud.getGlobalShift()), float(cloud.getGlobalScale())


def local_to_global(cloud: Any, local: NDArray[Any], /) -> NDArray[np.float64]:
    """``global = local / scale - shift`` (CloudCompare's ``ccShiftedObject::toGlobal3d``)."""
    shift, scale = shift_and_scale(cloud)
    return np.asarray(local, dtype=np.float64) / scale - shift


def global_to_local(cloud: Any, xyz: NDArray[Any], /) -> NDArray[np.float32]:
    """``local = (global + shift) * scale`` as float32 (``ccShiftedObject::toLocal3d``)."""
    shift, scale = shift_and_scale(cloud)
    return ((np.asarray(xyz, dtype=np.float64) + shift) * scale).astype(np.float32)


def cloud_points(cloud: Any, /) -> NDArray[np.float64]:
    """The cloud's points in global coordinates.

    Returns
    -------
    ndarray of shape (N, 3), float64
        A copy: ``points()`` is a float32 view that does not keep the cloud alive.
    """
    local = np.array(cloud.points(), dtype=np.float64, copy=True).reshape(-1, 3)
    return local_to_global(cloud, local)


def read_scalar_field(cloud: Any, index: int, /) -> NDArray[np.float64]:
    """Values of scalar field ``index`` on either API: ``toArray()`` (a float64 copy, newer
    builds) or the ``asArray()`` view (2.13)."""
    sf = cloud.getScalarField(index)
    to_array = getattr(sf, "toArray", None)
    if to_array is not None:
        return np.asarray(to_array(), dtype=np.float64)
    return np.asarray(sf.asArray()[:], dtype=np.float64).copy()


def find_intensity(cloud: Any, /) -> NDArray[np.float32] | None:
    """The scalar field named like "Intensity" (any case) scaled to 0..1, or None.

    The scaling is the core's own (the one :func:`glasscore.read_scan` applies to a
    file's intensity), so the plugin and ``glasscore detect`` see the same values.
    """
    for i in range(cloud.getNumberOfScalarFields()):
        if str(cloud.getScalarFieldName(i)).strip().lower() in INTENSITY_NAMES:
            return unit_intensity(read_scalar_field(cloud, i))
    return None


def _children(entity: Any) -> list[Any]:
    return [entity.getChild(i) for i in range(entity.getChildrenNumber())]


def _parse_pose_translation(text: str) -> NDArray[np.float64] | None:
    try:
        values = [float(v) for v in str(text).split()]
    except ValueError:
        return None
    if len(values) != 16:
        return None
    # ccGLMatrixTpl::toString writes the matrix row by row: translation = column 4
    return np.array([values[3], values[7], values[11]], dtype=np.float64)


def sensor_position(cloud: Any, /, *, pycc_module: ModuleType | None = None
                    ) -> tuple[NDArray[np.float64] | None, str]:
    """The scanner position (global coordinates) CloudCompare knows for ``cloud``.

    First a ``ccGBLSensor`` child (E57/PTX imports add one, named ``TLS/GBL``; its rigid
    transformation's translation is in the cloud's local frame), then the ``E57_pose``
    metadata the E57 reader leaves on the cloud.

    Returns
    -------
    position : ndarray of shape (3,) or None
    source : str
        Where it came from (for the log), empty when not found.
    """
    pycc = _import_pycc(pycc_module)
    for child in _children(cloud):
        if isinstance(child, pycc.ccGBLSensor):
            t = child.getRigidTransformation().getTranslationAsVec3D()
            local = _vec(t)
            if np.all(np.isfinite(local)):
                return local_to_global(cloud, local[None, :])[0], f"sensor '{child.getName()}'"
    if cloud.hasMetaData(E57_POSE_KEY):
        pose = _parse_pose_translation(cloud.getMetaData(E57_POSE_KEY))
        if pose is not None and np.all(np.isfinite(pose)):
            return local_to_global(cloud, pose[None, :])[0], f"metadata '{E57_POSE_KEY}'"
    return None, ""


#: The name CloudCompare gives the group of entities read from one file
#: (``FileIOFilter::LoadFromFile``: ``"%1 (%2)"`` of the file name and its folder).
_LOADED_FROM = re.compile(r"^(?P<name>.+) \((?P<folder>.+)\)$")


def loaded_file(cloud: Any, /) -> Path | None:
    """The file ``cloud`` was read from, when CloudCompare tells it, else None.

    CloudCompare names the group it puts a file's entities in after the file and its
    folder, ``"scan.las (/data/site)"``; the cloud is a child of that group (or deeper,
    for an E57's scans). The name is the only place the GUI's Python API gives the path.
    """
    node = cloud.getParent()
    while node is not None:
        m = _LOADED_FROM.match(str(node.getName()))
        if m:
            path = Path(m["folder"]) / m["name"]
            if path.is_file():
                return path
        node = node.getParent()
    return None


HOW_TO_GIVE_A_POSITION = (
    "To use the scanner position, select the cloud and create a sensor at the scanner "
    "centre with Edit > Sensors > TLS/GBL > Create, or put a <name>.scanner.txt with "
    "'x y z' beside the scan file and open it again, or open the scan from an E57 file "
    "with scan poses.")


def find_position(cloud: Any, points: NDArray[np.float64], /, *,
                  pycc_module: ModuleType | None = None
                  ) -> tuple[NDArray[np.float64] | None, str]:
    """The scanner position of a cloud with none given, as ``glasscore detect`` finds
    one: the TLS/GBL sensor or the ``E57_pose`` metadata, then the ``<stem>.scanner.txt``
    beside the file the cloud was loaded from (:func:`loaded_file`), then the estimate
    from the points (:func:`glasscore.station.reference_for`) when it is sure enough.

    Returns the position (global coordinates) or None, and where it came from (or, when
    None, why there is none). A sidecar that cannot be read raises ``GlassError``.
    """
    from glasscore.station import reference_for

    found, source = sensor_position(cloud, pycc_module=pycc_module)
    if found is not None:
        return found, source
    path = loaded_file(cloud)
    if path is not None:
        side = read_sidecar_scanner(path)
        if side is not None:
            return (np.asarray(side, dtype=np.float64),
                    f"'{path.with_suffix('.scanner.txt').name}' beside {path.name}")
    ref = reference_for(points, given=None, source="none")
    if ref.position is not None:
        return ref.position, f"the estimate from the points (sigma {ref.info['sigma_m']} m)"
    return None, ("no TLS/GBL sensor, no 'E57_pose' metadata, no sidecar file, and "
                  f"{ref.why_none or 'no estimate'}")


def make_params(preset: str, overrides: Mapping[str, Any] | None = None, /) -> Params:
    """The core's settings for ``preset`` with dotted-name overrides (``canny.high``...)."""
    return with_overrides(get_preset(preset), dict(overrides or {}))


# ------------------------------------------------------------------------ progress
class DialogProgress:
    """A glasscore progress callback shown in a ``pycc.ccProgressDialog``.

    ``(stage, fraction)`` becomes ``setInfo(stage)`` (when the stage changes) and
    ``update(100 * fraction)``; a press on Cancel raises :class:`glasscore.errors.Cancelled`
    from the callback, which stops the detection before anything is written.
    Use as a context manager so the dialog is always stopped.
    """

    def __init__(self, pycc_module: ModuleType, /, *, title: str) -> None:
        self._pycc = pycc_module
        self._dialog = pycc_module.ccProgressDialog(True)
        self._dialog.setMethodTitle(title)
        self._stage = ""

    def __enter__(self) -> DialogProgress:
        self._dialog.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._dialog.stop()

    def __call__(self, stage: str, fraction: float) -> None:
        if self._dialog.isCancelRequested():
            raise Cancelled(f"cancelled by the user during '{stage}'")
        if stage != self._stage:
            self._stage = stage
            self._dialog.setInfo(stage)
        self._dialog.update(float(np.clip(fraction, 0.0, 1.0)) * 100.0)
        process_events = getattr(self._pycc, "ProcessEvents", None)
        if process_events is not None:
            process_events()  # keep the Cancel button responsive


class LogProgress:
    """A progress callback for command-line mode: one ``ccLog.Print`` per stage."""

    def __init__(self, pycc_module: ModuleType, /, *, prefix: str) -> None:
        self._pycc = pycc_module
        self._prefix = prefix
        self._stage = ""

    def __call__(self, stage: str, fraction: float) -> None:
        if stage != self._stage:
            self._stage = stage
            self._pycc.ccLog.Print(f"{self._prefix} {stage} ...")


# ------------------------------------------------------------------------ writing
def set_scalar_field(cloud: Any, name: str, values: NDArray[Any], /) -> int:
    """Replace (or add) scalar field ``name`` with ``values``; returns its index.

    An existing field of that name is deleted first (``addScalarField`` raises on a
    duplicate). Values go through the writable ``asArray()`` view where the build has
    one (2.13), else through ``addScalarField(name, values)`` (newer builds, where
    ``toArray()`` is only a copy).
    """
    old = cloud.getScalarFieldIndexByName(name)
    if old >= 0:
        cloud.deleteScalarField(old)
    values64 = np.ascontiguousarray(values, dtype=np.float64)
    idx = cloud.addScalarField(name)
    sf = cloud.getScalarField(idx)
    as_array = getattr(sf, "asArray", None)
    if as_array is not None:
        as_array()[:] = values64
    else:
        cloud.deleteScalarField(idx)
        cloud.addScalarField(name, values64)
    idx = cloud.getScalarFieldIndexByName(name)  # deleting may have moved indices
    cloud.getScalarField(idx).computeMinAndMax()
    return int(idx)


def _remove_child_group(cloud: Any, app: Any) -> None:
    """Remove the ``Glass windows`` group(s) a previous run left under ``cloud``."""
    remove = getattr(app, "removeFromDB", None)  # GUI instance only
    for child in _children(cloud):
        if child.getName() == GROUP_NAME and child.isGroup():
            if remove is not None:
                remove(child)  # detaches and deletes: do not touch `child` afterwards
            else:
                cloud.detachChild(child)


def _new_cloud(pycc: Any, source: Any, local: NDArray[np.float32], name: str) -> Any:
    pts = np.ascontiguousarray(local, dtype=np.float32)
    out = pycc.ccPointCloud(pts[:, 0].copy(), pts[:, 1].copy(), pts[:, 2].copy())
    out.setName(name)
    out.copyGlobalShiftAndScale(source)
    return out


def _window_mesh(pycc: Any, cloud: Any, window: Any, local_points: NDArray[np.float32],
                 mask: NDArray[np.bool_]) -> Any:
    corners = global_to_local(cloud, np.asarray(window.corners, dtype=np.float64))
    vertices = _new_cloud(pycc, cloud, corners, "vertices")
    mesh = pycc.ccMesh(vertices)
    mesh.addTriangle(0, 1, 2)
    mesh.addTriangle(0, 2, 3)
    mesh.setName(f"window {window.id} (score {window.score:.2f})")
    vertices.setEnabled(False)  # CloudCompare's convention for a mesh's own vertices
    mesh.addChild(vertices)
    mesh.refreshBB()
    if np.any(mask):
        pts = _new_cloud(pycc, cloud, local_points[mask], f"window {window.id} points")
        mesh.addChild(pts)
    return mesh


def apply_result(cloud: Any, result: Any, /, *, pycc_module: ModuleType) -> int:
    """Write a :class:`glasscore.result.DetectionResult` onto ``cloud``.

    Scalar fields ``glass_window_id``, ``glass_score``, ``glass_candidate_id`` (replaced,
    never duplicated), the window id displayed, and a child group ``Glass windows``
    (replaced) with one two-triangle quad per window and that window's points; the
    group keeps the windows themselves as metadata (:data:`WINDOWS_KEY`).

    Returns
    -------
    int
        Number of points with a window id.
    """
    pycc = pycc_module
    n = cloud.size()
    window_id = np.asarray(result.window_id)
    if window_id.shape != (n,):
        raise ValueError(f"detection returned labels of shape {window_id.shape} for a cloud "
                         f"of {n} points")
    set_scalar_field(cloud, FIELD_SCORE, np.asarray(result.score))
    set_scalar_field(cloud, FIELD_CANDIDATE_ID, np.asarray(result.candidate_id))
    idx = set_scalar_field(cloud, FIELD_WINDOW_ID, window_id)
    cloud.setCurrentDisplayedScalarField(idx)
    cloud.showSF(True)
    cloud.showSFColorsScale(True)
    shown = cloud.getCurrentDisplayedScalarField()
    if shown is not None:
        # one colour step per id: neighbouring window ids stay distinguishable
        shown.setColorRampSteps(int(min(max(int(window_id.max(initial=0)) + 1, 2), 1024)))

    app = pycc.GetInstance()
    _remove_child_group(cloud, app)
    group = pycc.ccHObject(GROUP_NAME)
    group.setMetaData(WINDOWS_KEY, json.dumps([w.to_json() for w in result.windows]))
    local_points = np.asarray(cloud.points(), dtype=np.float32)
    for window in result.windows:
        group.addChild(_window_mesh(pycc, cloud, window, local_points,
                                    window_id == window.id))
    cloud.addChild(group)
    add_to_db = getattr(app, "addToDB", None)  # GUI instance only
    if add_to_db is not None:
        add_to_db(group)
    return int(np.count_nonzero(window_id))


# ------------------------------------------------------------------------ running
def _default_detect() -> DetectFn:
    import glasscore

    detect: DetectFn = glasscore.detect
    return detect


def run_on_cloud(cloud: Any, *, preset: str, overrides: Mapping[str, Any] | None = None,
                 scanner: Sequence[float] | NDArray[Any] | None = None,
                 progress: ProgressCallback | None = None,
                 pycc_module: ModuleType | None = None,
                 detect: DetectFn | None = None,
                 facade_fallback: bool = False,
                 how_to: str = HOW_TO_GIVE_A_POSITION) -> CloudSummary:
    """Detect glass windows on one ``ccPointCloud`` and mark them in CloudCompare.

    Parameters
    ----------
    cloud : pycc.ccPointCloud
        The scan. Its points, Global Shift/Scale, TLS/GBL sensor or ``E57_pose``
        metadata and "Intensity" scalar field are read; nothing else.
    preset : str
        A :func:`glasscore.params.preset_names` name.
    overrides : mapping of str to value, optional
        Dotted setting names of :mod:`glasscore.params` (``{"canny.high": "30"}``).
    scanner : array-like of shape (3,), optional
        Scanner position in the cloud's global coordinates (metres). When given it wins
        over the sensor, like ``glasscore detect --scanner``.
    progress : callable (stage, fraction), optional
        Passed to :func:`glasscore.detect`; may raise ``Cancelled``.
    pycc_module : module, optional
        The ``pycc`` module (tests pass a stand-in); imported when omitted.
    detect : callable, optional
        Replaces :func:`glasscore.detect` (tests only).
    facade_fallback : bool
        With no position to be had (:func:`find_position`), run the scanner-free preset
        ``facade`` with a Console warning, as ``glasscore detect`` does when no preset
        is named. False: stop with an error that says how to give a position.
    how_to : str
        How to give a position, for the warning or the error (the batch script names
        its ``--scanner``).

    Returns
    -------
    CloudSummary
        On ``"cancelled"`` or ``"error"`` the cloud is unchanged and the reason has been
        logged with ``ccLog``.
    """
    pycc = _import_pycc(pycc_module)
    name = str(cloud.getName())
    tag = f"[glasscore] '{name}':"

    def fail(message: str, *, status: str = "error") -> CloudSummary:
        (pycc.ccLog.Warning if status == "cancelled" else pycc.ccLog.Error)(f"{tag} {message}")
        return CloudSummary(name, status, message)

    try:
        params = make_params(preset, overrides)
    except GlassError as exc:
        return fail(str(exc))

    points = cloud_points(cloud)
    position: NDArray[np.float64] | None
    if params.pipeline.method is Method.FACADE:
        position, source = None, "none (the scanner-free method)"
    elif scanner is not None:
        position = np.asarray(scanner, dtype=np.float64).reshape(3)
        source = "given position"
    else:
        try:
            position, source = find_position(cloud, points, pycc_module=pycc)
        except GlassError as exc:
            return fail(str(exc))
        if position is None and facade_fallback:
            pycc.ccLog.Warning(
                f"{tag} no scanner position ({source}); running the scanner-free method "
                f"(preset 'facade'). {how_to}")
            params = make_params("facade", overrides)
            preset, source = "facade", "none (the scanner-free method)"
        elif position is None:
            return fail(f"the scan has no scanner position ({source}). "
                        f"{how_to} Or choose the scanner-free preset "
                        "'facade'.")

    intensity = find_intensity(cloud)
    run = detect or _default_detect()
    t0 = time.perf_counter()
    try:
        result = run(points, scanner=position, params=params, intensity=intensity,
                     progress=progress)
    except Cancelled as exc:
        return fail(f"{exc}; the cloud was left unchanged", status="cancelled")
    except GlassError as exc:  # includes ScannerPositionError, EmptyCloudError
        return fail(f"{exc}; the cloud was left unchanged")
    seconds = time.perf_counter() - t0

    n_labelled = apply_result(cloud, result, pycc_module=pycc)
    n_accepted = sum(1 for c in result.candidates if c.accepted)
    summary = CloudSummary(
        name, "ok", n_points=int(points.shape[0]), n_candidates=len(result.candidates),
        n_accepted=n_accepted, n_windows=len(result.windows), n_labelled=n_labelled,
        seconds=seconds,
        scanner=None if position is None else (float(position[0]), float(position[1]),
                                               float(position[2])),
    )
    pycc.ccLog.Print(
        f"{tag} {summary.n_windows} window(s) from {summary.n_candidates} candidate(s) "
        f"({n_accepted} accepted), {n_labelled} of {summary.n_points} points marked, "
        f"preset '{preset}', scanner from {source}, {seconds:.1f} s")
    log.info("%s %d windows in %.2f s", tag, summary.n_windows, seconds)
    refresh_gui(pycc)
    return summary


def refresh_gui(pycc: ModuleType, /) -> None:
    """Redraw the 3D views and refresh the Properties panel (GUI only): CloudCompare
    otherwise shows the new scalar fields only once another entity is clicked.
    ``updateUI`` is ``MainWindow::updateUI``, which ends in ``updatePropertiesView``."""
    app = pycc.GetInstance()
    for name in ("updateUI", "redrawAll"):
        call = getattr(app, name, None)  # the command-line interface has neither
        if call is not None:
            call()


def point_clouds(entities: Sequence[Any], /, *, pycc_module: ModuleType) -> list[Any]:
    """The ``ccPointCloud`` entities among ``entities``."""
    return [e for e in entities if isinstance(e, pycc_module.ccPointCloud)]


def run_on_selection(*, preset: str, overrides: Mapping[str, Any] | None = None,
                     pycc_module: ModuleType | None = None,
                     detect: DetectFn | None = None,
                     facade_fallback: bool = False) -> list[CloudSummary]:
    """The GUI action: :func:`run_on_cloud` on every selected point cloud, with a
    progress dialog whose Cancel button stops the current cloud cleanly."""
    pycc = _import_pycc(pycc_module)
    app = pycc.GetInstance()
    clouds = point_clouds(app.getSelectedEntities(), pycc_module=pycc)
    if not clouds:
        pycc.ccLog.Error("[glasscore] select one or more point clouds in the DB tree first")
        return []
    summaries = []
    for cloud in clouds:
        with DialogProgress(pycc, title=f"Glass windows: {cloud.getName()}") as progress:
            summary = run_on_cloud(cloud, preset=preset, overrides=overrides,
                                   progress=progress, pycc_module=pycc, detect=detect,
                                   facade_fallback=facade_fallback)
        summaries.append(summary)
        if summary.status == "cancelled":
            break
    return summaries
