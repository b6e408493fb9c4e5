"""Kind stage of the ``physics`` method: glass, mirror or opening, the score, the ghosts.

Input: an opening's :class:`~glasscore.physics.evidence.Evidence`. Outputs: its kind,
its score in 0..1, and the point indices of its ghosts (the mirror images that
``--clean`` removes).

Two numbers tell the three kinds apart. The ghost fraction f: of the testable
behind-points, how many are mirror images of surfaces the scanner saw. The ghost density
g: matched reflections per ray that went into the opening.

- ``mirror``: nearly every ray comes back as a ghost (f and g high), and, where the
  file has intensity, the ghosts are about as bright as what they image;
- ``glass``: a minority of rays reflect (g low, f > 0) or the pane itself returns;
- ``opening``: no ghosts at all, or many imperfect matches (g high, f not near 1),
  which a layout that repeats itself across the wall produces by coincidence (side rooms
  whose partitions line up with the corridor's end walls).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from glasscore.params import OpeningsParams
from glasscore.physics.evidence import DIM_GHOST_RATIO, Evidence

MIRROR_DENSITY = 0.4
DIM_GHOST_SHARE = 0.03
MIN_DIM_GHOSTS = 8
MAX_MIRROR_PERPENDICULAR_SHARE = 0.5
#: Reflections count without intensity only when they beat the chance rate of the same
#: scan (:mod:`glasscore.physics.evidence`) by this factor and margin: a passage into a
#: room with walls matches 10-30 % by chance (measured on the PCL room scans: 0.07-0.21).
CHANCE_FACTOR = 2.0
MIN_CHANCE_MARGIN = 0.05
#: A pane or blind in the reveal returns from a good share of the rays into the
#: opening; a passage's jambs, kept out by the inset, give a few at most (measured on
#: the PCL room scans: 23 % in the window, 0.1-0.9 % in the three passages).
RECESS_SHARE = 0.05
#: A passage reaches the floor: its lowest through pixels start at the floor, or a
#: threshold or furniture height above it. Window sills sit higher (building codes ask
#: for about 0.8-0.9 m where there is no railing); floor-to-ceiling glass shows pane
#: evidence instead.
PASSAGE_MAX_FLOOR_GAP_M = 0.35
#: ... and it is at least a door high (doors are 2.0-2.1 m; the box's top edge may fall
#: one bin short).
PASSAGE_MIN_TOP_M = 1.8
#: Without intensity the ghost-brightness test cannot run: no kind is then more than
#: this sure.
NO_INTENSITY_MAX_CONFIDENCE = 0.75
#: An opening whose rays mostly came back with nothing looks out of the building (sky,
#: or beyond the scanner's range); a passage into another room always returns. Openings
#: to the outside that are not passages are windows, and windows are glazed.
OUTSIDE_EMPTY_SHARE = 0.5
#: ... and is window-sized: a few bins without a return (a dark surface at a slant, a
#: dropout) are no view out (windows are rarely under half a square metre).
OUTSIDE_MIN_AREA_M2 = 0.5
#: ... and seen at no more than 60 degrees of incidence: at a slant any surface returns
#: weakly (a Lambertian surface with the cosine; the range grows too), and rays that
#: bring nothing back there say nothing about a view out (the far ends of a street seen
#: from the road, 70-75 degrees, were the most common false glass of the realistic suite).
OUTSIDE_MIN_COS_INCIDENCE = 0.5
#: Behind-points dimmer than this share of the scan's typical surface were seen through
#: glass (the real glass wall: a median of 20-28 on 0-255, walls near 255). Twice as
#: dim again, they outweigh the passage rule: a floor-to-ceiling pane is no passage.
DIM_THROUGH_RATIO = 0.45
DIM_THROUGH_OVER_PASSAGE = 2.0
#: Later echoes behind the plane: on a real glass wall 38 % of the reflections and 59 %
#: of what was seen through were a pulse's second echo (the first on the pane); behind a
#: passage only the edges give split echoes.
LATER_ECHO_SHARE = 0.2
MIN_LATER_ECHOES = 10


@dataclass(frozen=True)
class KindDecision:
    """A kind, how sure it is (0.5: at a threshold, 1: far beyond), and what it rests on."""

    kind: str
    confidence: float
    basis: tuple[str, ...]


def _sureness(strength: float) -> float:
    """Confidence from how far evidence exceeds its threshold (``strength`` >= 1)."""
    return float(np.clip(1.0 - 0.5 / max(strength, 1e-9), 0.5, 1.0))


def glass_strengths(ev: Evidence, /, *, params: OpeningsParams) -> dict[str, float]:
    """Each piece of glass evidence as a multiple of its threshold (>= 1: it holds)."""
    out: dict[str, float] = {}
    out["pane_returns"] = ev.n_pane / max(params.min_evidence_points,
                                          params.glass_pane_fraction * ev.n_points)
    if params.reveal_returns and ev.n_beyond >= params.min_evidence_points:
        # (a niche has nothing behind it)
        out["recessed_pane"] = ev.n_recessed / max(params.min_evidence_points,
                                                   RECESS_SHARE * ev.n_points)
    if ev.n_reflect >= params.min_evidence_points:
        dim_need = max(MIN_DIM_GHOSTS, params.min_evidence_points,
                       DIM_GHOST_SHARE * ev.n_reflect)
        out["dim_reflections"] = ev.n_dim / dim_need
        floor = ev.reflection_fraction / max(params.glass_reflection_fraction, 1e-9)
        if not params.chance_test:  # the rule before the chance test: a fixed fraction
            out["reflections_above_chance"] = floor
        else:
            ratio = (ev.reflection_fraction / (CHANCE_FACTOR * ev.chance_fraction)
                     if ev.chance_fraction > 0 else np.inf)
            out["reflections_above_chance"] = min(
                ratio, ev.reflection_margin / MIN_CHANCE_MARGIN, floor)
    if ev.n_later_behind >= 0 and ev.n_behind >= MIN_LATER_ECHOES:
        out["later_echoes"] = min(ev.n_later_behind / MIN_LATER_ECHOES,
                                  ev.n_later_behind / (LATER_ECHO_SHARE * ev.n_behind))
    if params.dim_through and np.isfinite(ev.through_intensity_ratio):
        out["dim_through"] = DIM_THROUGH_RATIO / max(ev.through_intensity_ratio, 1e-9)
    return out


def decide_kind(ev: Evidence, /, *, params: OpeningsParams) -> KindDecision:
    """Glass, mirror or opening from the evidence; see the module docstring.

    Glass rests on pane returns, returns from a pane in the reveal with points behind
    it, dim ghosts (with intensity) or, without intensity, reflections that beat the
    chance rate. A passage (reaching the floor, a door high) without pane evidence is
    an ``opening`` whatever its reflections.
    """
    # A mirror's images are nearly as bright as what they image (a silvered mirror
    # reflects most of the light); glass reflects a few per cent, so a window that
    # looks out at the sky, whose only returns behind the pane are its reflections,
    # shows as many images, but dim ones.
    dim_images = (ev.has_intensity and np.isfinite(ev.ghost_ratio)
                  and ev.ghost_ratio < DIM_GHOST_RATIO)
    if (ev.n_tested >= 20 and ev.reflection_fraction >= params.mirror_fraction
            and ev.reflection_density >= MIRROR_DENSITY
            and ev.perpendicular_share <= MAX_MIRROR_PERPENDICULAR_SHARE
            and not dim_images):
        s = min(ev.reflection_fraction / params.mirror_fraction,
                ev.reflection_density / MIRROR_DENSITY)
        return _capped(KindDecision("mirror", _sureness(s), ("mirror_images",)), ev)
    strengths = glass_strengths(ev, params=params)
    passage = (params.passage_rule and ev.floor_gap_m < PASSAGE_MAX_FLOOR_GAP_M
               and ev.top_above_floor_m >= PASSAGE_MIN_TOP_M)
    pane = {k: v for k, v in strengths.items()
            if v >= 1 and k in ("pane_returns", "recessed_pane", "later_echoes")}
    if pane:
        return _capped(KindDecision("glass", _sureness(max(pane.values())), tuple(pane)), ev)
    ghosts = {k: v for k, v in strengths.items()
              if v >= 1 and k in ("dim_reflections", "dim_through")}
    if not ev.has_intensity or not np.isfinite(ev.ghost_ratio):
        ghosts.pop("dim_reflections", None)
        ghosts.update({k: v for k, v in strengths.items()
                       if v >= 1 and k == "reflections_above_chance"
                       and ev.reflection_density < MIRROR_DENSITY})
    if ghosts and not passage:
        return _capped(KindDecision("glass", _sureness(max(ghosts.values())), tuple(ghosts)),
                       ev)
    # A floor-reaching glass door or wall: dim ghosts, or a clearly dimmed view through,
    # are pane evidence enough.
    # Dim ghosts outweigh the passage rule only where they beat the dim matches about
    # the control planes: a passage into a furnished room matches dimly by chance too.
    # And the reflections as a whole must beat chance too: behind a furnished passage
    # the dim things of the room beyond match dimly more often about the opening's plane
    # than about any one control plane (3.6 times on a simulated apartment), while all
    # matches together stay at the chance rate (margin 0.003-0.014).
    dim_beats_chance = (ev.n_dim >= CHANCE_FACTOR * ev.chance_dim
                        and strengths.get("reflections_above_chance", 0.0) >= 1.0)
    strong = {k: v for k, v in ghosts.items()
              if (k == "dim_reflections" and dim_beats_chance)
              or (k == "dim_through" and v >= DIM_THROUGH_OVER_PASSAGE)}
    if strong:
        return _capped(KindDecision("glass", _sureness(max(strong.values())), tuple(strong)),
                       ev)
    if passage:
        return _capped(KindDecision("opening", 0.9, ("reaches_floor", "no_pane_evidence")), ev)
    if (params.outside_views and ev.empty_share >= OUTSIDE_EMPTY_SHARE
            and ev.area_m2 >= OUTSIDE_MIN_AREA_M2
            and ev.cos_incidence >= OUTSIDE_MIN_COS_INCIDENCE):
        # No pane seen, only a view to nothing: never quite sure.
        return _capped(KindDecision("glass", min(0.8, _sureness(ev.empty_share
                                                                / OUTSIDE_EMPTY_SHARE)),
                                    ("opens_to_outside",)), ev)
    best = max(strengths.values(), default=0.0)
    return _capped(KindDecision("opening", _sureness(1.0 / max(best, 1e-9)),
                                ("no_pane_evidence",)), ev)


def _capped(d: KindDecision, ev: Evidence, /) -> KindDecision:
    """Without intensity, at most ``NO_INTENSITY_MAX_CONFIDENCE``."""
    if ev.has_intensity:
        return d
    return KindDecision(d.kind, min(d.confidence, NO_INTENSITY_MAX_CONFIDENCE),
                        (*d.basis, "no_intensity"))


def ghost_points(kind: str, ev: Evidence, /) -> NDArray[np.int64]:
    """The point indices that are ghosts of an opening of this ``kind``."""
    if kind == "mirror" and ev.n_reflect:
        return ev.ghost_idx  # a mirror returns nothing but images of the room
    if kind == "glass" and ev.n_reflect:
        # Behind glass, a match is a ghost when it is also dim (a partial reflection);
        # bright matches may be real things behind the pane that happen to line up.
        return ev.ghost_idx[ev.ghost_dim]
    return np.zeros(0, dtype=np.int64)


def opening_score(fill: float, ev: Evidence, /) -> float:
    """Score in 0..1: half the fill of the rectangle, half the share of its points that
    are not occluded."""
    through_frac = 1.0 - ev.n_front / max(ev.n_points, 1)
    return float(np.clip(0.5 * fill + 0.5 * through_frac, 0.0, 1.0))
