"""Reading and writing point clouds: LAS/LAZ, E57, PLY, PCD, ASC/XYZ text and Ouster
recordings (OSF, pcap).

Coordinates are returned as float64 in the file's own frame, so national-grid values
(1e5..1e6 m) lose nothing; the pipeline subtracts the scanner position itself.
Intensity is kept where the file has one. pye57 is imported only when an E57 is read,
ouster-sdk only when an Ouster recording is.

Modules
-------
scan
    :class:`Scan`, :class:`LasSource`, :func:`read_scan` (reads any registered format),
    :func:`unit_intensity`.
registry
    File suffix -> reader; :data:`SCAN_SUFFIXES` is its list.
las
    LAS/LAZ reader, :func:`write_las`, :func:`write_labelled_las`,
    :func:`~las.las_part_records` and :func:`~las.start_las_from_parts` (a project's scans into
    one file, each scan's records written in place), :func:`stations_of` (which
    station each point of a registered file came from).
e57
    E57 reader (pye57); :func:`e57_scans` lists a file's scans and poses.
ply
    PLY reader, :func:`read_ply_properties`, :func:`write_ply`.
pcd
    PCD reader (ascii, binary, binary_compressed), :func:`lzf_decompress`.
text
    ASC/XYZ/TXT/PTS reader.
ouster
    Ouster OSF and pcap (with ``<stem>.json``) reader (ouster-sdk, the extra
    ``glasscore[ouster]``): one frame, both returns, from its lidar origin.
sidecar
    :func:`read_sidecar_scanner` (``<stem>.scanner.txt``), :func:`read_stations_file`
    (a CSV of station positions ``id,x,y,z``),
    :func:`read_trajectory_file` (a mobile run's ``time,x,y,z``).
atomic
    :func:`atomic_path` (write to a temporary name, then rename), :func:`write_at`.
ifc
    ``windows.ifc``: :func:`~glasscore.io.ifc.write_ifc`, the windows as an IFC4 model
    (IfcOpenShell, the extra ``glasscore[ifc]``, imported only when one is written).
    Not a scan format, so not registered, and not imported here.

A new format is a module with a reader ``read_x(path) -> Scan`` and one
:func:`~glasscore.io.registry.register` line below.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> write_ply(d / "a.ply", np.zeros((2, 3)), scalars={"glass_window_id": np.array([0, 1])})
>>> read_scan(d / "a.ply").points.shape
(2, 3)
"""

from glasscore.io import e57, las, ouster, pcd, ply, text
from glasscore.io.atomic import atomic_path, write_at
from glasscore.io.e57 import E57ScanInfo, e57_scans
from glasscore.io.las import stations_of, write_labelled_las, write_las
from glasscore.io.pcd import lzf_decompress
from glasscore.io.ply import read_ply_properties, write_ply
from glasscore.io.registry import register, scan_suffixes
from glasscore.io.scan import LasSource, LasStations, Scan, read_scan, unit_intensity
from glasscore.io.sidecar import read_sidecar_scanner, read_stations_file, read_trajectory_file

# The scan formats by suffix, in the order messages list them.
register(las.read_las, ".las", ".laz")
register(e57.read_e57, ".e57", multi_scan=True)
register(ply.read_ply, ".ply")
register(pcd.read_pcd, ".pcd")
register(text.read_text, ".xyz", ".asc", ".txt", ".pts")
register(ouster.read_ouster, ".osf", ".pcap", multi_scan=True)

SCAN_SUFFIXES = scan_suffixes()

__all__ = [
    "SCAN_SUFFIXES",
    "E57ScanInfo",
    "LasSource",
    "LasStations",
    "Scan",
    "atomic_path",
    "e57_scans",
    "lzf_decompress",
    "read_ply_properties",
    "read_scan",
    "read_sidecar_scanner",
    "read_stations_file",
    "read_trajectory_file",
    "stations_of",
    "unit_intensity",
    "write_at",
    "write_labelled_las",
    "write_las",
    "write_ply",
]
