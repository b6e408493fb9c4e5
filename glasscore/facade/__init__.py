"""The scanner-free method (preset ``facade``): windows and doors as framed recesses and
gaps in the walls, for clouds that carry no scanner position.

Input: the points (N, 3), metres, and optionally their intensity. Output: a
:class:`~glasscore.result.DetectionResult` whose ``scanner`` is None.

Without a position there are no rays, so nothing can be said about what a ray went
through. What remains is the shape of the walls. On real street facades (measured on
four hand-cut shop buildings; docs/tutorial-facades.md) a window is not a
hole: it is a surface 0.1-0.2 m behind the facade plane, glass and frames, often dimmer
than the wall, with some of the inside seen through it. A door lies 0.02-0.25 m back,
or deeper in an entrance. The method therefore looks at the wall's plane, not at rays:

1. **Walls.** Normals of a random sample (PCA of 16 neighbours); near-vertical planar
   neighbourhoods vote for the azimuth of their normal, and along each dominant azimuth
   the offsets of the points vote for planes (histograms, deterministic). A plane that
   lies within ``recess_max_m`` behind a stronger parallel one, with less support, is the
   glass of that wall's recesses, not a wall. Each wall's front (the side its points
   were seen from) is the side away from its recesses where they are clear, else the
   side the ground or floor lies on at the wall's foot: a street, or a room.
2. **The wall's grid.** Every point near a wall is put in a cell of the wall plane
   (``cell_m``: twice the wall's own point spacing) with its depth behind the plane. A
   cell is *wall* where its wall-band points (within a few robust sigmas of the plane)
   reach ``wall_share`` of the wall's local density: the wall's own sampling density is
   the reference, so a thinned or merged cloud works the same as a raw station.
3. **Windows and doors** are the connected regions of non-wall cells that are framed by
   wall: left, right and above, and below unless they reach the ground (a door). Points
   a little behind the plane inside such a region (recessed glass and frames) are
   evidence for a window, not against it. A region is cut into rectangles where its
   lower or upper edge steps (a door beside a shop window) and at frames: columns and
   rows whose surface comes forward to the wall band, or a run of wall cells across it.
4. **Kind.** A region with a surface in its recess (glass, frames) is ``glass``; a
   door-high region reaching the ground with no surface in it, only what lies far
   behind, is an ``opening``. A framed region nothing was seen in is missing data and
   is dropped: without a position no ray is known to have gone through it, and real
   windows are not empty (on the measured TLS facades they held 0.5-1.8 times the
   wall's points per m²; in real street frames of spinning lidars nearly every ray
   into a window 9-19 m away returned). Such a gap is a cut-out (a removed shop sign),
   the shadow of something in front, or a part no station saw.

   A closed shutter or door leaf in a recess is *not* told from glass: it is as flat
   and as recessed as a pane. Brightness would tell them apart on most facades (glass
   returns a tenth to a half of the wall's intensity), but one of the four measured
   facades had windows as bright as the wall, and a rule that dropped bright flat
   panels would drop those windows.

Everything is in the input's frame; windows' normals point to the wall's front.

One module per stage, in order: :mod:`~glasscore.facade.walls` (1),
:mod:`~glasscore.facade.grid` (2), :mod:`~glasscore.facade.regions` (3) and
:mod:`~glasscore.facade.kinds` (4); :mod:`~glasscore.facade.method` runs them.
"""

# The stages share their helpers under their private names (_Grid, _Box, _judge, ...):
# the method's interface is what this package exports.
from glasscore.facade.method import detect_facade, detect_without_scanner
from glasscore.facade.walls import FacadeWall, find_facade_walls

__all__ = ["FacadeWall", "detect_facade", "detect_without_scanner", "find_facade_walls"]
