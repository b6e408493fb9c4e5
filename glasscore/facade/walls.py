"""Wall stage of the scanner-free method (step 1 of :mod:`glasscore.facade`): the planes.

Input: the points (N, 3), metres, and the :class:`~glasscore.params.FacadeParams`.
Output: the wall planes (:class:`FacadeWall`), strongest first, each with its front, the
side its points were seen from. Near-vertical planar neighbourhoods of a seeded sample
vote for the walls' azimuths and the points' offsets for planes; planes just behind a
stronger parallel wall (the glass of its recesses) are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from glasscore.geometry import neighbourhoods
from glasscore.params import FacadeParams

#: Neighbours per normal, the planarity a neighbourhood needs, and how vertical a
#: wall's normal is (``|n_z|`` below this).
K_NORMAL = 16
PLANAR = 0.05
VERTICAL_NZ = 0.25
#: Bins of the azimuth (degrees) and offset (metres) votes.
AZ_BIN_DEG = 1.0
OFFSET_BIN_M = 0.02
#: The ground decides a wall's front only where it runs along at least this share of
#: the wall's length (in bins of ``GROUND_BIN_M``): a street or a room's floor does, a
#: shop floor seen through one door does not.
GROUND_BIN_M = 0.5
GROUND_MIN_ALONG = 0.3
#: ... and only the ground within this of the wall's plane (its foot) counts.
GROUND_NEAR_M = 1.0
#: The recesses decide a wall's front first where the points within the recess depth
#: on one side outnumber the other side's this many times over (and are this many).
RECESS_CLEAR = 3.0
RECESS_MIN_POINTS = 100


@dataclass(frozen=True)
class FacadeWall:
    """A vertical plane ``n . x = c`` (input frame), ``n`` horizontal, unit, pointing to
    the wall's front; ``u_axis`` runs along it, horizontal."""

    normal: NDArray[np.float64]
    c: float
    u_axis: NDArray[np.float64]
    u_range: tuple[float, float]
    z_range: tuple[float, float]
    tol_m: float
    support: int
    #: How clearly the recesses tell the front: the points within the recess depth
    #: behind the wall over those in front (0 where the recesses did not decide).
    front_clarity: float = 0.0


def _normals(sample: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    hood = neighbourhoods(sample, K_NORMAL)
    return hood.evecs[:, :, 0], hood.planar(PLANAR)


def _peaks(hist: NDArray[np.float64], *, min_count: float, suppress: int, max_n: int,
           circular: bool) -> list[int]:
    h = hist.astype(np.float64).copy()
    out: list[int] = []
    n = len(h)
    while len(out) < max_n:
        k = int(np.argmax(h))
        if h[k] < min_count:
            break
        out.append(k)
        lo, hi = k - suppress, k + suppress + 1
        if circular:
            h[np.arange(lo, hi) % n] = 0
        else:
            h[max(lo, 0):min(hi, n)] = 0
    return out


def find_facade_walls(points: NDArray[np.float64], p: FacadeParams, /
                      ) -> list[FacadeWall]:
    """The wall planes of a cloud, strongest first (step 1 of :mod:`glasscore.facade`)."""
    rng = np.random.default_rng(p.seed)
    pts = points
    if len(pts) > p.sample_points:
        pts = pts[rng.choice(len(pts), size=p.sample_points, replace=False)]
    if len(pts) < 100:
        return []
    normals, planar = _normals(pts)
    vertical = planar & (np.abs(normals[:, 2]) < VERTICAL_NZ)
    ground = planar & (np.abs(normals[:, 2]) > 0.9)
    vp, vn = pts[vertical], normals[vertical]
    if len(vp) < 50:
        return []
    az = np.degrees(np.arctan2(vn[:, 1], vn[:, 0])) % 180.0
    nbins = round(180.0 / AZ_BIN_DEG)
    hist = np.bincount(np.minimum((az / AZ_BIN_DEG).astype(np.int64), nbins - 1),
                       minlength=nbins).astype(np.float64)
    hist = ndimage.convolve1d(hist, np.ones(5), mode="wrap")
    gz = pts[ground, 2]
    ground_pts = pts[ground][gz < np.percentile(gz, 5) + 0.5] if len(gz) else pts[:0]
    walls: list[FacadeWall] = []
    for k in _peaks(hist, min_count=max(50.0, 0.05 * len(vp)), suppress=int(10 / AZ_BIN_DEG),
                    max_n=4, circular=True):
        centre = (k + 0.5) * AZ_BIN_DEG
        diff = (az - centre + 90.0) % 180.0 - 90.0
        near = np.abs(diff) <= 6.0
        # the mean of doubled angles: an axis, not a direction
        ang2 = np.radians(2 * az[near])
        theta = 0.5 * np.arctan2(np.sin(ang2).mean(), np.cos(ang2).mean())
        n = np.array([np.cos(theta), np.sin(theta), 0.0])
        t = np.array([-n[1], n[0], 0.0])
        d = vp[near] @ n
        lo = float(d.min())
        obins = np.floor((d - lo) / OFFSET_BIN_M).astype(np.int64)
        oh = np.bincount(obins).astype(np.float64)
        oh = ndimage.convolve1d(oh, np.ones(3), mode="constant")
        for j in _peaks(oh, min_count=max(30.0, 0.02 * len(vp)), suppress=4,
                        max_n=p.max_planes, circular=False):
            c0 = lo + (j + 0.5) * OFFSET_BIN_M
            d_all = pts @ n
            inl = np.abs(d_all - c0) <= p.plane_tol_m
            if np.count_nonzero(inl) < 50:
                continue
            c = float(np.median(d_all[inl]))
            dev = d_all[inl] - c
            sigma = 1.4826 * float(np.median(np.abs(dev)))
            tol = float(np.clip(3.0 * sigma, p.min_plane_tol_m, p.plane_tol_m))
            inl = np.abs(d_all - c) <= tol
            u = pts[inl] @ t
            z = pts[inl, 2]
            u0, u1 = np.percentile(u, [0.5, 99.5])
            z0, z1 = np.percentile(z, [0.5, 99.5])
            if u1 - u0 < p.min_wall_extent_m or z1 - z0 < p.min_wall_extent_m:
                continue
            sign, clarity = _front_sign(pts, d_all - c, pts @ t, (u0, u1), ground_pts, n, t,
                                        c, tol, p.recess_max_m)
            nn = sign * n
            walls.append(FacadeWall(normal=nn, c=sign * c, u_axis=np.cross([0.0, 0.0, 1.0], nn),
                                    u_range=(float(u0), float(u1)) if sign > 0 else
                                    (float(-u1), float(-u0)),
                                    z_range=(float(z0), float(z1)), tol_m=tol,
                                    support=int(np.count_nonzero(inl)),
                                    front_clarity=clarity))
    walls.sort(key=lambda w: -w.support)
    return _drop_recess_layers(walls, p)[:p.max_planes]


def _front_sign(pts: NDArray[np.float64], side: NDArray[np.float64], u: NDArray[np.float64],
                u_range: tuple[float, float], ground_pts: NDArray[np.float64],
                n: NDArray[np.float64], t: NDArray[np.float64], c: float, tol: float,
                recess_max: float) -> tuple[float, float]:
    """+1 where the wall's front (the side it was seen from) is along ``n``, else -1, and
    how clearly the recesses said so (0 where they did not decide).

    A facade's windows and doors are surfaces a little *behind* it (glass, frames, the
    inside), and what stands a little in front (sills, signs) is far less: where the
    points within the recess depth on one side outnumber the other side's
    ``RECESS_CLEAR`` times over, that decides. Otherwise the ground or floor at the
    wall's foot (within ``GROUND_NEAR_M``) lies in front: a street, a sidewalk, a room's
    floor, running along the wall. Only the foot counts because a floor behind the wall
    is seen through its openings too: a street of shops cut out of its street showed
    its shop floors through display windows and doors all along it, but right behind
    the wall only through the doors (the wall and the sills hide the rest). Ground
    that covers only a little of the wall's length decides nothing (a shop floor seen
    through one door: 86 such points turned a real facade inside out). Where neither is
    clear, the recesses' and the ground's weaker votes decide."""
    u0, u1 = u_range
    within = (u >= u0) & (u <= u1)
    near = within & (np.abs(side) > tol) & (np.abs(side) <= recess_max)
    ahead = int(np.count_nonzero(near & (side > 0)))
    behind = int(np.count_nonzero(near & (side < 0)))
    ratio = max(ahead, behind) / max(min(ahead, behind), 1)
    recess_sign = 1.0 if behind > ahead else -1.0  # the recesses are behind
    if ratio >= RECESS_CLEAR and max(ahead, behind) >= RECESS_MIN_POINTS:
        return recess_sign, ratio
    votes = 0.0
    if len(ground_pts):
        gu = ground_pts @ t
        inside = (gu >= u0) & (gu <= u1)
        g, gu = ground_pts[inside] @ n - c, gu[inside]
        # only the ground at the wall's foot: a floor behind a facade is hidden there by
        # the wall and the sills, and shows only through its doors
        foot = np.abs(g) <= GROUND_NEAR_M
        g, gu = g[foot], gu[foot]
        front, back = int(np.count_nonzero(g > 0)), int(np.count_nonzero(g < 0))
        more = g > 0 if front >= back else g < 0
        n_bins = max(int(np.ceil((u1 - u0) / GROUND_BIN_M)), 1)
        along = len(np.unique(np.clip(((gu[more] - u0) / GROUND_BIN_M).astype(np.int64),
                                      0, n_bins - 1))) / n_bins
        if (max(front, back) >= 2 * max(min(front, back), 1)
                and along >= GROUND_MIN_ALONG):
            return (1.0 if front >= back else -1.0), 0.0
        votes = float(front - back) * min(along / GROUND_MIN_ALONG, 1.0)
    if ratio >= 1.5:
        return recess_sign, ratio
    return (1.0 if votes >= 0 else -1.0), 0.0


def _drop_recess_layers(walls: list[FacadeWall], p: FacadeParams) -> list[FacadeWall]:
    """Leave out planes that lie just behind a stronger parallel wall, within its extent:
    the glass and frames of that wall's recesses."""
    kept: list[FacadeWall] = []
    for w in walls:
        layer = False
        for i, s in enumerate(kept):
            if abs(float(w.normal @ s.normal)) < np.cos(np.radians(5)):
                continue
            # depth of w behind s (positive: behind s's front)
            depth = s.c - w.c * float(np.sign(w.normal @ s.normal))
            if 0 < depth <= p.recess_max_m and w.support < 0.6 * s.support:
                layer = True
                break
            if abs(depth) < 2 * s.tol_m:  # the same plane found twice
                layer = True
                # a noisy facade can give two planes a few centimetres apart; the one
                # whose recesses tell its front more clearly decides it for both
                opposed = float(w.normal @ s.normal) < 0
                if (opposed and w.front_clarity >= RECESS_CLEAR
                        and w.front_clarity > s.front_clarity):
                    kept[i] = _flipped(s, w.front_clarity)
                break
        if not layer:
            kept.append(w)
    return kept


def _flipped(w: FacadeWall, clarity: float) -> FacadeWall:
    """The same plane with its front on the other side."""
    return replace(w, normal=-w.normal, c=-w.c, u_axis=-w.u_axis,
                   u_range=(-w.u_range[1], -w.u_range[0]), front_clarity=clarity)
