"""Walls, openings and panes on real-scan geometry: a facade in front of its recessed
glass, grazing rays with no return, the sky above a roof, mullions that split panes."""

from __future__ import annotations

import numpy as np
import pytest

from glasscore.geometry import Rectangle
from glasscore.physics.openings import Opening, _open_above, split_at_frames
from glasscore.physics.rays import GRAZING_COS, _cos_incidence
from glasscore.physics.walls import Wall, _drop_screens
from glasscore.projection import Projection, angles_deg, grid_shape, pixel_of

# The plane y = 4 seen from the origin: n . x = c with n towards the scanner, u along x.
WALL = Wall(normal=np.array([0.0, -1.0, 0.0]), c=-4.0, u_axis=np.array([1.0, 0.0, 0.0]),
            u_range=(-5.0, 5.0), z_range=(-1.5, 2.5))
DEG = 0.2


def _plane(c: float, cover: float, u: tuple[float, float] = (-5.0, 5.0)) -> Wall:
    return Wall(normal=np.array([0.0, -1.0, 0.0]), c=c, u_axis=np.array([1.0, 0.0, 0.0]),
                u_range=u, z_range=(-1.5, 2.5), cover=cover)


def test_a_facade_is_no_screen_of_its_recessed_glass_but_columns_are():
    facade, glass = _plane(-4.0, 0.35), _plane(-4.15, 0.05)
    assert _drop_screens([facade, glass]) == [facade, glass]
    columns, curtain_wall = _plane(-3.6, 0.08), _plane(-4.0, 0.04)
    assert _drop_screens([columns, curtain_wall]) == [curtain_wall]
    # A row of cupboards is solid, but the wall behind shows above it all along.
    cupboards, wall = _plane(-3.4, 0.9, u=(-2.0, 2.0)), _plane(-4.0, 0.7)
    assert _drop_screens([cupboards, wall]) == [wall]
    # A plane of signs and sills 0.1 m before a facade screens it too.
    signs = _plane(-3.9, 0.04)
    assert _drop_screens([signs, facade]) == [facade]


def _projection(points: np.ndarray) -> Projection:
    h, w = grid_shape(DEG, None)
    az, el, _ = angles_deg(points)
    row, col = pixel_of(az, el, DEG)
    pixel = (row * w + col).astype(np.int32)
    count = np.bincount(pixel, minlength=h * w).reshape(h, w).astype(np.int32)
    return Projection(deg_per_px=DEG, height=h, width=w, pixel=pixel, count=count,
                      mean=np.zeros((h, w)), variance=np.zeros((h, w)))


def _wall_points(u: np.ndarray, z: np.ndarray, depth: np.ndarray | float = 0.0) -> np.ndarray:
    """Points whose rays cross y = 4 at (u, z), ``depth`` metres behind it."""
    cross = np.column_stack([u, np.full_like(u, 4.0), z])
    return cross * ((4.0 + np.broadcast_to(depth, u.shape)) / 4.0)[:, None]


def test_a_ray_that_grazes_its_wall_is_no_evidence_of_a_hole():
    proj = _projection(_wall_points(np.array([0.0, 20.0]), np.array([0.0, 0.0])))
    pts = _wall_points(np.array([0.0, 4.0, 20.0]), np.zeros(3))
    az, el, _ = angles_deg(pts)
    row, col = pixel_of(az, el, DEG)
    flat = row * proj.width + col
    pix_wall = np.zeros(proj.height * proj.width, dtype=np.int16)
    cos = _cos_incidence(proj, [WALL], pix_wall, flat)
    # Head-on, at 45 degrees and at 79 degrees (u = 20 m on a wall 4 m away).
    assert cos == pytest.approx([1.0, np.cos(np.radians(45)), np.cos(np.arctan(5.0))],
                                abs=0.01)
    assert (cos >= GRAZING_COS).tolist() == [True, True, False]


def _opening(box: tuple[float, float, float, float], proj: Projection) -> Opening:
    uu, zz = np.meshgrid(np.linspace(box[0], box[1], 60), np.linspace(box[2], box[3], 60))
    az, el, _ = angles_deg(_wall_points(uu.ravel(), zz.ravel()))
    row, col = pixel_of(az, el, DEG)
    pixels = np.unique(row * proj.width + col)
    r, c = np.divmod(pixels, proj.width)
    rect = Rectangle(corners=np.zeros((4, 3)), center=np.zeros(3), normal=WALL.normal,
                     u=WALL.u_axis, v=np.array([0.0, 0.0, 1.0]), width_m=box[1] - box[0],
                     height_m=box[3] - box[2])
    return Opening(wall=0, rect=rect, box=box, pixels=pixels,
                   bbox_px=(int(c.min()), int(r.min()), int(c.max()), int(r.max())),
                   fill=1.0, score=0.0, kind="opening", evidence={})


def test_an_opening_with_the_sky_above_it_is_no_hole_in_the_wall():
    # A wall up to z = 2.5 with a window in it; above z = 1.6 in another case, nothing.
    uu, zz = np.meshgrid(np.arange(-2.0, 2.0, 0.01), np.arange(-1.5, 2.5, 0.01))
    u, z = uu.ravel(), zz.ravel()
    window = (np.abs(u) < 0.6) & (z > 0.0) & (z < 1.5)
    box = (-0.6, 0.6, 0.0, 1.5)
    with_lintel = _projection(_wall_points(u[~window], z[~window]))
    assert not _open_above(_opening(box, with_lintel), WALL, with_lintel)
    roofline = ~window & (z < 1.5)
    under_sky = _projection(_wall_points(u[roofline], z[roofline]))
    assert _open_above(_opening(box, under_sky), WALL, under_sky)


def _glazing(mullion: bool, *, scatter: float = 0.0, seed: int = 0):
    """A 2.4 x 1.5 m window 0.15 m behind a wall's face; with a 7 cm mullion in its
    middle, and ``scatter``: the share of rays returning from the pane itself."""
    rng = np.random.default_rng(seed)
    uu, zz = np.meshgrid(np.arange(-1.2, 1.2, 0.012), np.arange(0.0, 1.5, 0.012))
    u, z = uu.ravel(), zz.ravel()
    on_mullion = np.abs(u) < 0.035 if mullion else np.zeros(len(u), dtype=bool)
    pane = rng.random(len(u)) < scatter
    depth = np.where(on_mullion | pane, 0.15, 3.0)  # behind the pane: the room
    return _wall_points(u, z, depth), np.ones(len(u), dtype=bool)


def test_a_mullion_splits_a_window_into_its_two_panes():
    rel, bright = _glazing(True)
    proj = _projection(rel)
    op = _opening((-1.2, 1.2, 0.0, 1.5), proj)
    parts = split_at_frames(op, WALL, proj, rel, bright, footprint_m=(0.014, 0.014))
    assert len(parts) == 2
    left, right = sorted(p.box for p in parts)
    assert left[1] == pytest.approx(-0.035, abs=0.03)
    assert right[0] == pytest.approx(0.035, abs=0.03)
    assert len(parts[0].pixels) + len(parts[1].pixels) <= len(op.pixels)


def test_panes_that_return_at_random_and_dim_mullions_split_nothing():
    # A pane returning from a third of its rays near normal incidence has no mullion.
    rel, bright = _glazing(False, scatter=0.35)
    proj = _projection(rel)
    op = _opening((-1.2, 1.2, 0.0, 1.5), proj)
    assert split_at_frames(op, WALL, proj, rel, bright, footprint_m=(0.014, 0.014)) == [op]
    # The same mullion, but its returns dim (a glass return): no frame member.
    rel, bright = _glazing(True)
    assert split_at_frames(op, WALL, proj, rel, np.zeros_like(bright),
                           footprint_m=(0.014, 0.014)) == [op]


def _class_image(proj: Projection, occluded: tuple[float, float]) -> np.ndarray:
    """Classes (H * W,) of the wall y = 4 seen from the origin: occluded (3) between
    u = occluded[0] and occluded[1], on the wall (1) elsewhere."""
    uu, zz = np.meshgrid(np.arange(-3.0, 3.0, 0.01), np.arange(-1.5, 2.5, 0.01))
    u, z = uu.ravel(), zz.ravel()
    az, el, _ = angles_deg(_wall_points(u, z))
    row, col = pixel_of(az, el, DEG)
    img = np.zeros(proj.height * proj.width, dtype=np.int8)
    img[row * proj.width + col] = np.where((u > occluded[0]) & (u < occluded[1]), 3, 1)
    return img


def test_a_pane_cut_short_by_a_column_grows_to_the_mullion_grid():
    from glasscore.params import OpeningsParams
    from glasscore.physics.openings import _completed_to_grid

    proj = _projection(_wall_points(np.array([0.0]), np.array([0.0])))
    params = OpeningsParams()
    grids = ((-1.2, 1.2), None)  # mullions at u = -1.2, 0, 1.2, 2.4
    cut = _opening((0.1, 0.8, 0.0, 1.5), proj)  # the pane 0..1.2, seen only to 0.8
    behind_column = _class_image(proj, (0.8, 1.25))
    grown = _completed_to_grid([cut], WALL, proj, behind_column, grids, params=params)[0]
    assert grown.box == pytest.approx((0.1, 1.2, 0.0, 1.5))
    assert grown.fill == cut.fill
    # Where the strip shows the wall itself, the edge is the pane's.
    wall_seen = _class_image(proj, (5.0, 6.0))
    kept = _completed_to_grid([cut], WALL, proj, wall_seen, grids, params=params)[0]
    assert kept.box == cut.box


def test_touching_pieces_stay_apart_where_the_wall_shows_between_them():
    from glasscore.params import OpeningsParams
    from glasscore.physics.openings import _merge_split_panes

    proj = _projection(_wall_points(np.array([0.0]), np.array([0.0])))
    params = OpeningsParams()
    left, right = _opening((-1.0, 0.0, 0.0, 1.5), proj), _opening((0.0, 1.0, 0.0, 1.5), proj)
    # A mullion narrower than a pixel: a thin line of wall between the two pieces.
    mullion = _class_image(proj, (5.0, 6.0))  # all on the wall ...
    mullion[mullion == 1] = 2  # ... but through everywhere except a 2 cm line at u = 0
    uu, zz = np.meshgrid(np.arange(-0.01, 0.011, 0.002), np.arange(-1.5, 2.5, 0.01))
    az, el, _ = angles_deg(_wall_points(uu.ravel(), zz.ravel()))
    row, col = pixel_of(az, el, DEG)
    mullion[row * proj.width + col] = 1
    assert len(_merge_split_panes([left, right], WALL, proj, mullion, params=params)) == 2
    # A post in front instead (occluded): one pane behind it.
    post = _class_image(proj, (-0.02, 0.02))
    post[post == 1] = 2
    assert len(_merge_split_panes([left, right], WALL, proj, post, params=params)) == 1


def test_a_street_facade_keeps_the_top_of_its_tallest_building():
    from glasscore.params import OpeningsParams
    from glasscore.physics.walls import find_walls

    # A facade 8 m in front of the scanner: a 30 m row 7.5 m high, and one narrow
    # building going on to 12 m, far less than 1 % of the points: the scan's own 99th
    # height percentile lies in the low row.
    rng = np.random.default_rng(3)
    low = np.column_stack([rng.uniform(-15, 15, 60_000), np.full(60_000, 8.0),
                           rng.uniform(-1.5, 6.0, 60_000)])
    tall = np.column_stack([rng.uniform(0.0, 0.5, 400), np.full(400, 8.0),
                            rng.uniform(6.0, 12.0, 400)])
    pts = np.vstack([low, tall])
    normals = np.tile([0.0, -1.0, 0.0], (len(pts), 1))
    walls = find_walls(pts, normals, params=OpeningsParams(),
                       solid_angle=np.full(len(pts), np.radians(0.2) ** 2),
                       n_total=len(pts))
    assert len(walls) >= 1
    facade = walls[0]
    assert facade.c == pytest.approx(-8.0, abs=0.02)
    assert facade.z_range[1] > 11.5


def test_a_mullion_splits_panes_on_a_coarse_grid_too():
    # A ring lidar's bins are 0.17 m wide on the wall here: the mullion's strip and its
    # neighbour together are wider than a mullion, and must still count as one.
    rel, bright = _glazing(True)
    proj = _projection(rel)
    op = _opening((-1.13, 1.27, 0.0, 1.5), proj)  # the mullion straddles two strips
    parts = split_at_frames(op, WALL, proj, rel, bright, footprint_m=(0.17, 0.2))
    assert len(parts) == 2


def test_an_edge_near_its_grid_line_moves_with_it_smoothly():
    """An edge a pixel short of its mullion line once moved all the way to it or not at
    all: a gap a hair under the pixel moved it one pixel, a hair over, nothing."""
    from glasscore.params import OpeningsParams
    from glasscore.physics.openings import GRID_SNAP_FADE, _completed_to_grid, pixel_size

    proj = _projection(_wall_points(np.array([0.0]), np.array([0.0])))
    params = OpeningsParams()
    grids = ((-1.2, 1.2), None)  # mullion lines at u = 0 and 1.2
    wall_seen = _class_image(proj, (5.0, 6.0))  # no occluder: only the snap can move it
    probe = _opening((0.1, 1.1, 0.0, 1.5), proj)
    px = pixel_size(probe, 0)
    edges = 1.2 - px * np.linspace(0.7, 1.3, 601)
    out, gap = [], []
    for e in edges:
        op = Opening(wall=0, rect=probe.rect, box=(0.1, float(e), 0.0, 1.5),
                     pixels=probe.pixels, bbox_px=probe.bbox_px, fill=1.0, score=0.0,
                     kind="opening", evidence={})
        out.append(_completed_to_grid([op], WALL, proj, wall_seen, grids,
                                      params=params)[0].box[1])
        gap.append((1.2 - e) / pixel_size(op, 0))
    out, gap = np.array(out), np.array(gap)
    assert gap.min() < 1 - 2 * GRID_SNAP_FADE and gap.max() > 1 + 2 * GRID_SNAP_FADE
    assert np.allclose(out[gap <= 1 - GRID_SNAP_FADE - 0.01], 1.2)  # within a pixel: the line
    far = gap >= 1 + GRID_SNAP_FADE + 0.01
    assert np.allclose(out[far], edges[far])  # beyond it, the edge stays
    # and in between no jump: the edge moves at most 1 / (2 * fade) times as fast as its
    # input (pixel_size moves with the box too), never by a pixel at once
    steps = np.abs(np.diff(out)) / np.abs(np.diff(edges))
    assert steps.max() <= 1.2 / (2 * GRID_SNAP_FADE)


def test_a_strip_share_does_not_jump_when_its_edge_sits_on_a_pixel_boundary():
    """Samples on a box's own edges fell on the pixel boundary a pane's edge lies on, and
    a 0.1 mm shift moved a whole column of them into the next pixel."""
    from glasscore.physics.openings import box_classes

    proj = _projection(_wall_points(np.array([0.0]), np.array([0.0])))
    # the boundary between two columns of pixels near u = 0.3 on y = 4
    az_b = -180.0 + DEG * np.round((np.degrees(np.arctan2(4.0, 0.3)) + 180.0) / DEG)
    u_b = 4.0 / np.tan(np.radians(az_b))
    occluded_left = _class_image(proj, (-3.0, u_b))
    shares = [box_classes(WALL, proj, occluded_left, (u_b + d, u_b + 0.1 + d, 0.0, 1.0))[0]
              for d in (-1e-4, 0.0, 1e-4)]
    assert max(shares) - min(shares) < 0.05


@pytest.mark.parametrize(("others", "found"), [("none", True), ("floor", False)])
def test_a_wall_whose_points_mostly_got_no_normal_is_still_a_wall(others, found):
    """A 64-ring lidar's coarse grid in a cluttered room: most bins lie across a depth
    jump from a neighbour and get no normal (a real office frame: 63 % of its points).
    A 3 x 2 m wall 4 m away whose facing points alone hold 0.9 m² is still a wall; the
    same points with a normal that disagrees (a floor's) make none."""
    from glasscore.params import OpeningsParams
    from glasscore.physics.walls import find_walls

    rng = np.random.default_rng(4)
    n = 6000
    pts = np.column_stack([rng.uniform(-1.5, 1.5, n), np.full(n, 4.0) + rng.normal(0, 0.005, n),
                           rng.uniform(-1.0, 1.0, n)])
    normals = np.zeros((n, 3))
    facing = rng.random(n) < 0.3
    normals[facing] = [0.0, -1.0, 0.0]
    if others == "floor":
        normals[~facing] = [0.0, 0.0, 1.0]
    # each return stands for an equal share of the wall's 6 m²
    solid = np.full(n, 6.0 / n / 16.0)
    walls = find_walls(pts, normals, params=OpeningsParams(), solid_angle=solid, n_total=n)
    assert (len(walls) == 1) == found
    if found:
        assert walls[0].c == pytest.approx(-4.0, abs=0.02)


def test_a_mullion_whose_returns_spread_over_two_strips_still_splits():
    """With the rings of a lidar on combs of their own (per-channel azimuth offsets), a
    mullion's returns land anywhere across it, in two strips: the left one holds them on
    two rows of three, the right one on every row. The strip left of the two is a member
    too (it and its right-hand neighbour hold them), and the run of three strips, 0.35 m,
    read as too wide for a mullion: the two panes stayed one opening."""
    from glasscore.physics.openings import _split_box

    step, rows = 0.116, np.arange(0.05, 2.8, 0.17)
    lo = 0.0
    left = lo + 8.5 * step  # the mullion's returns: strips 8 and 9
    right = lo + 9.5 * step
    u = np.concatenate([np.full(len(rows), right),
                        np.full(len(rows), left)[np.arange(len(rows)) % 3 != 0]])
    z = np.concatenate([rows, rows[np.arange(len(rows)) % 3 != 0]])
    frame = np.ones(len(u), dtype=bool)
    box = (lo, 2.0, 0.0, 2.8)
    parts = _split_box(box, u, z, frame, 0, (step, 0.17))
    assert len(parts) == 2
    assert parts[0][1] <= left + 1e-9 and parts[1][0] >= right - 1e-9
