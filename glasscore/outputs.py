"""Writing a detection as the output contract (docs/output-contract.md), and resolving the
scanner position.

Files are first written into a hidden staging folder beside ``out_dir`` and moved into
place only when all of them are complete, so a failure never leaves partial outputs.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from glasscore.checks import as_position
from glasscore.errors import OutputError, ScannerPositionError
from glasscore.io import Scan, read_sidecar_scanner, write_labelled_las, write_ply
from glasscore.io.ifc import IFC_NAME, crs_for, require_ifcopenshell, write_ifc
from glasscore.params import Params, to_dict
from glasscore.result import DetectionResult, Window

log = logging.getLogger(__name__)


def file_position(scan: Scan, /) -> tuple[NDArray[np.float64], str] | None:
    """The position the scan's files give, and where it comes from (the
    ``scanner_info.source``): the E57 scan's pose or the PCD's own ``VIEWPOINT``, else
    ``<stem>.scanner.txt`` (``"sidecar"``), else the identity ``VIEWPOINT`` that PCL
    writes into every PCD unasked (a sidecar the user wrote beats that one), else None.
    """
    own = None
    if scan.scanner is not None:
        own = (as_position(scan.scanner, name=position_name(scan)), scan.scanner_source)
        if not scan.scanner_is_default:
            return own
    side = read_sidecar_scanner(scan.source)
    if side is not None:
        return side, "sidecar"
    return own


def position_name(scan: Scan, /) -> str:
    """What the scan's own position is called in messages: ``"E57 scan pose"``, ``"PCD
    VIEWPOINT"``, ``"Ouster lidar origin"``."""
    if scan.scanner_source == "viewpoint":
        return ("PCD VIEWPOINT" if scan.source.suffix.lower() == ".pcd"
                else "Ouster lidar origin")
    return {"e57_pose": "E57 scan pose"}.get(scan.scanner_source, "scan pose")


def resolve_scanner(scan: Scan, /, *, explicit: Any = None) -> NDArray[np.float64]:
    """The reference position: ``explicit`` > E57 pose or PCD ``VIEWPOINT`` >
    ``<stem>.scanner.txt`` > PCL's default ``VIEWPOINT`` > error (:func:`file_position`).

    Raises
    ------
    ScannerPositionError
        If none of them gives a position.
    """
    if explicit is not None:
        return as_position(explicit, name="--scanner")
    found = file_position(scan)
    if found is not None:
        return found[0]
    raise ScannerPositionError(
        f"no scanner position for {scan.source.name!r}: give one with --scanner X Y Z, or "
        f"write 'x y z' into {scan.source.stem}.scanner.txt beside the scan"
    )


def check_out_dir(out_dir: Path, /, *, overwrite: bool) -> None:
    """Refuse an existing non-empty folder unless ``overwrite``; refuse a file."""
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"--out {str(out_dir)!r} exists and is not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not overwrite:
        raise OutputError(
            f"--out {str(out_dir)!r} exists and is not empty; choose another folder or "
            "pass --overwrite to replace its glasscore outputs"
        )
    # The outputs are staged beside --out and moved in: both must be writable, which is
    # checked now rather than after the whole detection has run. The permission bits
    # are not enough: root passes os.access on /proc and on a filesystem that refuses
    # every new file, so a folder is made there and removed.
    for folder in (out_dir.parent, out_dir):
        probe = folder
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        if not os.access(probe, os.W_OK | os.X_OK):
            raise OutputError(f"cannot write into {str(probe)!r} (read-only, or no "
                              f"permission) for --out {str(out_dir)!r}; choose another "
                              "folder")
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".glasscore-probe-", dir=probe))
        except OSError as exc:
            raise OutputError(f"cannot write into {str(probe)!r} ({exc.strerror or exc}) "
                              f"for --out {str(out_dir)!r}; choose another folder") from None


@contextmanager
def staging(out_dir: Path) -> Iterator[Path]:
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.partial-", dir=out_dir.parent))
    try:
        yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def windows_obj(windows: list[Window], /) -> str:
    """The panes as an OBJ of quads (one named group per window), input coordinates."""
    lines = ["# glasscore windows: one quad per detected window", ""]
    for k, w in enumerate(windows):
        lines.append(f"o window_{w.id}_score_{w.score:.3f}_{w.kind}")
        lines.extend(f"v {c[0]:.6f} {c[1]:.6f} {c[2]:.6f}" for c in w.corners)
        base = 4 * k + 1
        lines.append(f"f {base} {base + 1} {base + 2} {base + 3}")
    return "\n".join(lines) + "\n"


def write_outputs(result: DetectionResult, scan: Scan, out_dir: str | os.PathLike[str], /, *,
                  preset: str, params: Params, overwrite: bool = False,
                  clean: bool = False, ifc: bool = False, crs: str | None = None,
                  extra_json: dict[str, Any] | None = None,
                  timings: dict[str, float] | None = None) -> dict[str, Path]:
    """Write ``windows.json``, ``<stem>_glass.las``, ``<stem>_glass.ply``, ``windows.obj``
    and ``images/`` into ``out_dir``.

    With ``clean``, also ``<stem>_clean.las``: the labelled cloud without the points
    found to be ghosts (mirror images of the room behind glass or a mirror; thesis §6.3,
    §7.2). Needs a result of the ``physics`` preset.

    With ``ifc``, also ``windows.ifc`` (:mod:`glasscore.io.ifc`; needs the extra
    ``glasscore[ifc]``), georeferenced in ``crs`` (e.g. ``"EPSG:28992"``; None: the
    system a LAS/LAZ input's header names, if any).

    ``timings`` (seconds by stage) are the stages before the detection (``load``, the
    position's ``position_check`` or ``position_estimate``): ``windows.json``'s
    ``timings_s`` lists them, the detection's stages, then the writing of each output
    (``write_las``, ``write_ply``, ``write_obj``, ``write_clean``, ``write_ifc``,
    ``write_images``),
    which are also added to ``timings`` for the caller's summary.

    Returns
    -------
    dict of str to Path
        What was written, by role (``json``, ``las``, ``ply``, ``obj``, ``images``,
        and ``clean`` and ``ifc`` when asked for).

    Raises
    ------
    OutputError
        If ``out_dir`` exists, is not empty and ``overwrite`` is false, or ``ifc`` is
        asked for without IfcOpenShell.
    """
    out = Path(out_dir)
    if ifc:
        require_ifcopenshell()
    check_out_dir(out, overwrite=overwrite)
    stem = scan.source.stem
    names = {"json": "windows.json", "las": f"{stem}_glass.las", "ply": f"{stem}_glass.ply",
             "obj": "windows.obj", "images": "images"}
    if clean and result.ghost is None:
        raise OutputError(
            f"--clean needs ghost points, which only the physics preset finds; preset "
            f"{preset!r} does not: run with --preset physics or without --clean")
    if clean:
        names["clean"] = f"{stem}_clean.las"
    if ifc:
        names["ifc"] = IFC_NAME
        crs = crs_for(scan.source, explicit=crs)
    doc = result.to_json(source=str(scan.source), preset=preset, params=to_dict(params))
    # One scan: seen from it alone (the keys a project of several scans fills; see
    # glasscore.building).
    for w in doc["windows"]:
        w["seen_from"] = [int(scan.scan_index)]
    doc["scans"] = [{"index": int(scan.scan_index), "name": scan.source.name,
                     "scanner": None if result.scanner is None
                     else [float(v) for v in result.scanner],
                     "n_points": int(result.n_points), "windows": len(result.windows)}]
    if extra_json:
        doc.update(extra_json)
    labels = {"glass_window_id": result.window_id, "glass_score": result.score,
              "glass_candidate_id": result.candidate_id}
    before = dict(timings or {})
    spent: dict[str, float] = {}
    with staging(out) as stage:
        with _timed(spent, "write_las"):
            write_labelled_las(stage / names["las"], scan, labels)
        with _timed(spent, "write_ply"):
            write_ply(stage / names["ply"], scan.points, scalars=labels)
        with _timed(spent, "write_obj"):
            (stage / names["obj"]).write_text(windows_obj(result.windows), encoding="utf-8")
        if clean and result.ghost is not None:
            with _timed(spent, "write_clean"):
                write_labelled_las(stage / names["clean"], scan, labels, keep=~result.ghost)
        if ifc:
            with _timed(spent, "write_ifc"):
                write_ifc(stage / names["ifc"], result.windows, crs=crs, name=scan.source.name,
                          seen_from={w.id: [int(scan.scan_index)] for w in result.windows})
        img_dir = stage / names["images"]
        img_dir.mkdir()
        with _timed(spent, "write_images"):
            write_images(result, img_dir)
        # (last, so that it holds the other outputs' times)
        doc["timings_s"] = {k: round(float(v), 4) for k, v in
                            {**before, **result.timings_s, **spent}.items()}
        (stage / names["json"]).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        move_into(stage, out, names.values())
        remove_stale(out, stem=stem, clean=clean, ifc=ifc)
    if timings is not None:
        timings.update(spent)
    return {role: out / name for role, name in names.items()}


def remove_stale(out: Path, /, *, stem: str, clean: bool, ifc: bool) -> None:
    """Remove an earlier run's ``<stem>_clean.las`` (without ``clean``) and
    ``windows.ifc`` (without ``ifc``) from ``out``: they no longer match the new
    ``windows.json``."""
    for name, kept, flag in ((f"{stem}_clean.las", clean, "--clean"),
                             (IFC_NAME, ifc, "--ifc")):
        stale = out / name
        if not kept and stale.is_file():
            log.info("removing %s of an earlier %s run", name, flag)
            stale.unlink()


@contextmanager
def _timed(into: dict[str, float], name: str, /) -> Iterator[None]:
    t0 = time.perf_counter()
    try:
        yield
    finally:
        into[name] = into.get(name, 0.0) + time.perf_counter() - t0


def move_into(stage: Path, out: Path, names: Iterable[str]) -> None:
    """Move the staged files ``names`` into ``out``, replacing what has the same name."""
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        target = out / name
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
        os.replace(stage / name, target)


def write_images(result: DetectionResult, folder: Path) -> None:
    """The method's images, each on the detector's grid (one pixel per bin), with a PNG
    text note that says so and what a pixel spans: on a coarse scan the grid is a few
    hundred bins wide, and the picture small."""
    imgs = result.images
    var = np.asarray(imgs["variance"], dtype=np.float64)
    colour = cv2.applyColorMap(np.asarray(imgs["variance8"], dtype=np.uint8), cv2.COLORMAP_VIRIDIS)
    colour[var <= 0] = 0
    files = [("variance.png", colour), ("clahe.png", imgs["clahe"]),
             ("edges.png", imgs["edges"]), ("contours.png", imgs["contours"])]
    if "classes" in imgs:  # physics: the wall class of each bin (CLASS_PALETTE_BGR)
        codes = np.asarray(imgs["classes"], dtype=np.uint8)
        files.append(("classes.png", CLASS_PALETTE_BGR[np.minimum(codes, 4)]))
    note = _scale_note(result)
    for name, img in files:
        ok, buf = cv2.imencode(".png", np.ascontiguousarray(img))
        if not ok:
            raise OutputError(f"could not write image {name!r} into {str(folder)!r}")
        (folder / name).write_bytes(png_with_text(buf.tobytes(), "Comment", note))


#: ``images/classes.png``: BGR colour of each wall class (index: the code of
#: :data:`glasscore.physics.method.CLASS_CODES`; 0 no wall there).
CLASS_PALETTE_BGR = np.array([[0, 0, 0], [90, 90, 90], [0, 160, 255], [140, 140, 0],
                              [120, 40, 40]], dtype=np.uint8)


def _scale_note(result: DetectionResult) -> str:
    h, w = result.image_shape
    if result.cell_m is not None:
        return (f"glasscore image: {w} x {h} pixels, one per {result.cell_m:.3f} m cell of the "
                "wall with the most windows (top row up); data, not a figure: see "
                "'glasscore view --pipeline'")
    el = result.deg_el if result.deg_el is not None else result.deg_per_px
    return (f"glasscore image: {w} x {h} pixels, one per bin of {result.deg_per_px:.4g} deg "
            f"azimuth x {el:.4g} deg elevation (column 0 at azimuth -180, row 0 at the "
            "zenith); data, not a figure: see 'glasscore view --pipeline'")


def png_with_text(png: bytes, key: str, text: str, /) -> bytes:
    """``png`` with a ``tEXt`` chunk ``key: text`` after its header (PNG spec 11.3.4)."""
    import struct
    import zlib

    body = key.encode("latin-1") + b"\0" + text.encode("latin-1", "replace")
    chunk = (struct.pack(">I", len(body)) + b"tEXt" + body
             + struct.pack(">I", zlib.crc32(b"tEXt" + body) & 0xFFFFFFFF))
    end_of_ihdr = 8 + 4 + 4 + 13 + 4  # signature, length, type, IHDR data, CRC
    return png[:end_of_ihdr] + chunk + png[end_of_ihdr:]
