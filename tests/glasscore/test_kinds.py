"""The physics method's kind decision, its confidence and basis, and the edge refinement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from glasscore.geometry import Rectangle
from glasscore.params import get_preset
from glasscore.physics.evidence import Evidence
from glasscore.physics.kinds import NO_INTENSITY_MAX_CONFIDENCE, decide_kind
from glasscore.physics.openings import Opening, refine_box
from glasscore.physics.walls import Wall

PARAMS = get_preset("physics").openings


def _evidence(**changes) -> Evidence:
    """A window-sized opening with points behind it and nothing else, no intensity."""
    base = Evidence(
        n_points=400, n_behind=400, n_pane=0, n_front=0, n_tested=300, n_reflect=0,
        reflection_fraction=0.0, reflection_density=0.0, plane_offset_m=0.0,
        perpendicular_share=0.0, ghost_ratio=float("nan"), n_dim=0,
        pane_mean_intensity=None, chance_fraction=0.0, chance_dim=0, n_recessed=0,
        n_beyond=400, empty_share=0.0, area_m2=1.5, cos_incidence=0.9, n_later_behind=-1,
        through_intensity_ratio=float("nan"),
        floor_gap_m=0.9, top_above_floor_m=2.2, sill_on_wall=0.6, has_intensity=False,
        ghost_idx=np.zeros(0, dtype=np.int64), ghost_dim=np.zeros(0, dtype=bool))
    return dataclasses.replace(base, **changes)


def _reflecting(frac: float, chance: float, **changes) -> Evidence:
    n = round(frac * 300)
    return _evidence(n_reflect=n, reflection_fraction=frac, reflection_density=n / 400,
                     chance_fraction=chance, **changes)


def test_reflections_that_beat_chance_make_glass_without_intensity():
    d = decide_kind(_reflecting(0.25, 0.06), params=PARAMS)
    assert d.kind == "glass"
    assert "reflections_above_chance" in d.basis and "no_intensity" in d.basis
    assert 0.5 <= d.confidence <= NO_INTENSITY_MAX_CONFIDENCE


@pytest.mark.parametrize("chance", [0.16, 0.21], ids=["ratio-1.6", "ratio-1.2"])
def test_reflections_at_chance_level_are_no_evidence(chance):
    # A passage into a room with walls: its behind-points match as well about planes
    # that no reflection follows.
    assert decide_kind(_reflecting(0.25, chance), params=PARAMS).kind == "opening"


def test_passage_is_an_opening_whatever_its_reflections():
    passage = _reflecting(0.3, 0.07, floor_gap_m=0.1, top_above_floor_m=2.3, sill_on_wall=0.0)
    d = decide_kind(passage, params=PARAMS)
    assert d.kind == "opening" and "reaches_floor" in d.basis
    # The same opening with a sill, window height: glass.
    assert decide_kind(dataclasses.replace(passage, floor_gap_m=0.9),
                       params=PARAMS).kind == "glass"
    # A low opening that reaches the floor (an open hatch) is no passage.
    assert decide_kind(dataclasses.replace(passage, top_above_floor_m=1.2),
                       params=PARAMS).kind == "glass"


def test_glass_door_with_dim_ghosts_stays_glass():
    door = _reflecting(0.3, 0.1, floor_gap_m=0.05, top_above_floor_m=2.1, has_intensity=True,
                       ghost_ratio=0.2, n_dim=60)
    d = decide_kind(door, params=PARAMS)
    assert d.kind == "glass" and d.basis == ("dim_reflections",)


def test_furnished_passage_with_dim_matches_at_the_chance_rate_is_no_glass_door():
    # The simulated apartment's passage: dim matches 3.6 times those about the best
    # control plane, but all matches together at the chance rate (0.072 against 0.069).
    passage = _reflecting(0.072, 0.069, floor_gap_m=0.09, top_above_floor_m=2.1,
                          has_intensity=True, ghost_ratio=1.0, n_dim=319, chance_dim=88)
    d = decide_kind(passage, params=PARAMS)
    assert d.kind == "opening" and "reaches_floor" in d.basis
    # A glass door's reflections beat chance as a whole too.
    door = dataclasses.replace(passage, reflection_fraction=0.25, n_reflect=75)
    assert decide_kind(door, params=PARAMS).kind == "glass"
    assert d.confidence > NO_INTENSITY_MAX_CONFIDENCE


def test_recessed_pane_needs_something_behind_it():
    window = _evidence(n_recessed=80)
    assert decide_kind(window, params=PARAMS).basis[0] == "recessed_pane"
    niche = _evidence(n_recessed=80, n_beyond=0, n_behind=80)
    assert decide_kind(niche, params=PARAMS).kind == "opening"


def test_opening_to_the_outside_is_glass_unless_a_passage():
    outside = _evidence(empty_share=0.8, n_behind=20, n_beyond=20)
    assert decide_kind(outside, params=PARAMS).basis[0] == "opens_to_outside"
    gate = dataclasses.replace(outside, floor_gap_m=0.0, top_above_floor_m=2.5)
    assert decide_kind(gate, params=PARAMS).kind == "opening"
    # Seen at a slant, rays that bring nothing back say nothing about a view out.
    slant = dataclasses.replace(outside, cos_incidence=0.3)
    assert decide_kind(slant, params=PARAMS).kind == "opening"


def test_mirror_and_confidence_grows_with_evidence():
    mirror = _reflecting(0.95, 0.1, has_intensity=True, ghost_ratio=0.9)
    mirror = dataclasses.replace(mirror, reflection_density=0.9)
    assert decide_kind(mirror, params=PARAMS).kind == "mirror"
    weak = decide_kind(_evidence(n_pane=4), params=PARAMS)
    strong = decide_kind(_evidence(n_pane=40), params=PARAMS)
    assert weak.kind == strong.kind == "glass"
    assert weak.confidence < strong.confidence


# --------------------------------------------------------------------- edge refinement

# The plane y = 4 seen from the origin: n . x = c with n towards the scanner, u along x.
WALL = Wall(normal=np.array([0.0, -1.0, 0.0]), c=-4.0, u_axis=np.array([1.0, 0.0, 0.0]),
            u_range=(-5.0, 5.0), z_range=(-1.5, 1.5))


def _opening(box):
    rect = Rectangle(corners=np.zeros((4, 3)), center=np.zeros(3), normal=WALL.normal,
                     u=WALL.u_axis, v=np.array([0.0, 0.0, 1.0]), width_m=box[1] - box[0],
                     height_m=box[3] - box[2])
    return Opening(wall=0, rect=rect, box=box, pixels=np.arange(4), bbox_px=(0, 0, 1, 1),
                   fill=1.0, score=0.0, kind="opening", evidence={})


def _points_on_wall(u, z, depth):
    """Points whose rays cross y = 4 at (u, z), ``depth`` metres behind it."""
    cross = np.column_stack([u, np.full_like(u, 4.0), z])
    return cross * ((4.0 + depth) / 4.0)[:, None]


def test_refine_box_grows_to_the_opening_and_stops_at_the_wall():
    uu, zz = np.meshgrid(np.arange(-1.0, 1.0, 0.02), np.arange(-0.5, 0.5, 0.02))
    u, z = uu.ravel(), zz.ravel()
    inside = (np.abs(u) < 0.3) & (np.abs(z) < 0.3)  # the true opening: 0.6 x 0.6 m
    depth = np.where(inside, 0.2, 0.0)  # a pane recessed 0.2 m, wall around it
    rel = _points_on_wall(u, z, depth)
    op = _opening((-0.2, 0.2, -0.2, 0.2))  # the pixel box came out a pixel short
    got = refine_box(op, WALL, rel, footprint_m=(0.1, 0.1)).box
    assert got == pytest.approx((-0.3, 0.3, -0.3, 0.3), abs=0.04)
    # An edge never moves inwards, and never beyond the wall's face.
    wide = refine_box(_opening((-0.4, 0.4, -0.4, 0.4)), WALL, rel, footprint_m=(0.1, 0.1))
    assert wide.box == pytest.approx((-0.4, 0.4, -0.4, 0.4))


def test_refine_box_ends_at_the_same_place_whichever_sparse_edge_pixel_the_box_kept():
    # A passage to the floor: returns behind the wall all the way below the box. The
    # box of a large opening leaves out its outermost few pixel corners, so as one
    # pixel more or less sits in the sparse bottom row, its edge moves by a row (0.1 m
    # here); the walk, counted from the pixels' whole extent, ends at the same place.
    uu, zz = np.meshgrid(np.arange(-1.0, 1.0, 0.02), np.arange(-1.5, 0.5, 0.02))
    u, z = uu.ravel(), zz.ravel()
    depth = np.where(np.abs(u) < 0.3, 0.5, 0.0)
    rel = _points_on_wall(u, z, depth)
    extent = (-0.3, 0.3, -0.3, 0.3)
    kept = refine_box(_opening((-0.3, 0.3, -0.3, 0.3)), WALL, rel, footprint_m=(0.1, 0.1),
                      extent=extent).box
    trimmed = refine_box(_opening((-0.3, 0.3, -0.2, 0.3)), WALL, rel,
                         footprint_m=(0.1, 0.1), extent=extent).box
    assert trimmed[2] == pytest.approx(kept[2], abs=0.005)
    assert kept[2] == pytest.approx(-0.5, abs=0.02)  # two pixels beyond the extent


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_refine_box_edge_follows_a_column_of_rays_that_sits_on_a_strips_boundary(side):
    # Off the scanner's raster, a column of rays may lie where two strips meet. A move
    # of 0.2 mm takes it from one strip to the next; the edge moves with it, not by a
    # strip (1.4 cm here), as it did when each edge went to its strip's outer side.
    strip = 0.1 / 7
    zs = np.arange(-0.2, 0.2, 0.02)
    edges = []
    for nudge in (-1e-4, 1e-4):
        at = 0.3 + 4 * strip + nudge  # the column of rays through the opening
        u = np.concatenate([np.full_like(zs, side * 0.25), np.full_like(zs, side * at),
                            np.full_like(zs, side * 0.45)])  # then the wall's face
        z = np.tile(zs, 3)
        depth = np.concatenate([np.full(2 * len(zs), 0.4), np.zeros(len(zs))])
        rel = _points_on_wall(u, z, depth)
        box = refine_box(_opening((-0.3, 0.3, -0.2, 0.2)), WALL, rel,
                         footprint_m=(0.1, 0.1)).box
        edges.append(box[1] if side > 0 else -box[0])
    assert edges[0] > 0.3 + 4 * strip  # it moved out past the column
    assert abs(edges[1] - edges[0]) < 0.001


def test_each_new_piece_of_evidence_can_be_switched_off():
    passage = _reflecting(0.3, 0.07, floor_gap_m=0.1, top_above_floor_m=2.3, sill_on_wall=0.0)
    no_rule = dataclasses.replace(PARAMS, passage_rule=False)
    assert decide_kind(passage, params=no_rule).kind == "glass"
    chance_level = _reflecting(0.25, 0.2)
    assert decide_kind(chance_level, params=PARAMS).kind == "opening"
    assert decide_kind(chance_level,
                       params=dataclasses.replace(PARAMS, chance_test=False)).kind == "glass"
    recessed = _evidence(n_recessed=80)
    assert decide_kind(recessed, params=dataclasses.replace(PARAMS, reveal_returns=False)
                       ).kind == "opening"
    outside = _evidence(empty_share=0.8, n_behind=20, n_beyond=20)
    assert decide_kind(outside, params=dataclasses.replace(PARAMS, outside_views=False)
                       ).kind == "opening"


def test_a_window_to_the_sky_with_dim_images_is_glass_not_a_mirror():
    # Behind a window that looks out at nothing, its reflections are all that returns:
    # nearly every behind-point is an image, as behind a mirror, but a dim one.
    sky_window = _reflecting(0.92, 0.2, has_intensity=True, ghost_ratio=0.1, n_dim=270)
    assert decide_kind(sky_window, params=PARAMS).kind == "glass"
    mirror = dataclasses.replace(sky_window, ghost_ratio=0.9, n_dim=5)
    assert decide_kind(mirror, params=PARAMS).kind == "mirror"


def test_join_candidates_are_the_pairs_the_cheap_tests_pass():
    """The pieces a wall falls into are paired for joining with the loop's own cheap
    tests (aligned across the gap, no larger than a pane, a gap within bridge_m), worked
    out for all pairs at once: the same pairs as the tests pair by pair."""
    from glasscore.physics.openings import MAX_MERGED_SHARE, _gap_box, _join_candidates

    rng = np.random.default_rng(4)
    boxes = []
    for _ in range(60):
        u0, z0 = rng.uniform(0, 8), rng.uniform(0, 2.5)
        boxes.append((u0, u0 + rng.uniform(0.05, 1.5), z0, z0 + rng.uniform(0.05, 1.5)))
    ops = [Opening(wall=0, rect=None, box=b, pixels=np.zeros(0, dtype=np.int64),  # type: ignore[arg-type]
                   bbox_px=(0, 0, 1, 1), fill=1.0, score=0.0, kind="opening", evidence={})
           for b in boxes]
    typical = (0.9, 1.1)
    expected = []
    for i in range(len(ops)):
        for j in range(i + 1, len(ops)):
            a, b = boxes[i], boxes[j]
            for axis in (0, 1):
                lo, hi = (0, 1) if axis == 0 else (2, 3)
                olo, ohi = (2, 3) if axis == 0 else (0, 1)
                tol = max(0.15, 0.15 * min(a[ohi] - a[olo], b[ohi] - b[olo]))
                if abs(a[olo] - b[olo]) > tol or abs(a[ohi] - b[ohi]) > tol:
                    continue
                if max(a[hi], b[hi]) - min(a[lo], b[lo]) > MAX_MERGED_SHARE * typical[axis]:
                    continue
                if _gap_box(a, b, axis)[2] > 0.3:
                    continue
                expected.append((i, j))
                break
    got = _join_candidates(ops, typical, 0.3)
    assert got == expected and len(got) >= 5
