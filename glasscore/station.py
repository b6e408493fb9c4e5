"""The scanner position of one station's points, for clouds that lost it.

Input: one station's points (N, 3), metres (a registered LAS's points of one
``point_source_id``, say). Output: a :class:`StationEstimate`, the position in the
points' frame with its uncertainty.

A terrestrial scanner samples directions on a regular angular grid (steps ``da`` in
azimuth and ``de`` in elevation), so one sample covers the solid angle
``cos(el) * da * de`` at elevation ``el`` (the columns of constant azimuth converge at
the zenith and the nadir). A surface at range ``r`` whose normal makes the angle ``t``
with the ray therefore carries

    density = cos(t) / (r^2 * cos(el) * da * de)        points per square metre,

the geometry of angular sampling that every TLS point-density model starts from (e.g.
Lichti, Gordon and Tipdecho 2005, "Error models and propagation in directly
georeferenced terrestrial laser scanner networks", J. Surv. Eng. 131(4); Soudarissanane
et al. 2011, "Scanning geometry: influencing factor on the quality of terrestrial laser
scanning points", ISPRS J. 66(4)). Only from the true position does
``log density + 2 log r - log cos t + log cos el`` come out the same for every point,
so the position is found by robust least squares over it (``scipy.optimize.least_squares``,
soft-L1 loss for edges, glass and mixed pixels), from the points' centroid, then again
over the points that face the first fit's position (``FIT_COS``). Each point's
density and normal come from its ``K`` nearest neighbours in a random sample of
``SAMPLE`` points (a random sample keeps density ratios), on planar neighbourhoods only.

The uncertainty ``sigma_m`` is the square root of the trace of the position's
covariance from the solution's Jacobian, scaled by the robust spread of the residuals.

The density fit is a few centimetres off, mostly in height (measured 4.5 and 5.8 cm too
high on the two real PCD rooms, 2-5 cm too low on simulated stations, 11 cm too high on
a simulated street). :func:`refine_on_grid` then sharpens it on the sampling grid
itself. A scanner steps its elevation in equal increments (Lichti and Jamtsho 2006,
"Angular resolution of terrestrial laser scanners", Photogramm. Rec. 21(114): the equal
angular increment sampling process), and range noise lies along the ray, so seen from
the true position the points' elevations fall on one comb ``phase + k * step``; seen
from a few centimetres off they smear. The comb's strength is the peak of the
elevations' spectrum near ``1 / step`` (its *coherence*, 1 for a perfect comb), and the
refined position is the one that maximises it: the height scanned first (its few best
peaks kept), then each axis in turn, from coarse to fine steps. On the real rooms the
coherence rises from 0.31 and 0.40 at the density estimate to 0.999, within 0.2 mm of
their origin; on 37 simulated 0.2 degree stations from 0.04-0.07 to 0.94-0.99, within
1 mm. A scan without such a grid (a tilted or resampled frame, a spinning or
hand-held sensor with its rings at uneven elevations) keeps the density
estimate: its coherence stays below ``GRID_MIN_COHERENCE``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from glasscore.checks import as_points
from glasscore.errors import ScannerPositionError
from glasscore.geometry import neighbourhoods

#: Points the estimate uses (a random sample), and neighbours per density.
SAMPLE = 150_000
K = 40
#: A neighbourhood is planar when its smallest eigenvalue is below this share of the sum.
PLANAR = 0.02
#: No estimate where the residuals' robust spread (log density) is beyond this, or the
#: uncertainty beyond ``MAX_SIGMA_M``: the points are no single station.
MAX_SPREAD = 1.0
MAX_SIGMA_M = 0.25
#: Cosines below this (grazing rays) are clipped in the model; the second fit keeps only
#: points seen at no more than about 70 degrees of incidence from the first fit's
#: position, where a neighbourhood's spacing is least stretched.
MIN_COS = 0.05
FIT_COS = 0.34
#: A neighbourhood is one-sided (an edge of the data) when its centroid lies further than
#: this share of its radius from its point (about 0.1-0.2 inside a surface, 0.4 at a
#: straight edge, for uniform sampling).
EDGE = 0.3


def _finite_rows(pts: NDArray[np.float64], /) -> NDArray[np.float64]:
    """The rows of ``pts`` with finite coordinates: ``pts`` itself when all are (a
    boolean index would copy the whole cloud)."""
    finite = np.all(np.isfinite(pts), axis=1)
    return pts if finite.all() else pts[finite]


@dataclass(frozen=True)
class StationEstimate:
    """The estimated position, its uncertainty and the residuals' robust spread."""

    position: NDArray[np.float64]
    sigma_m: float
    spread: float
    #: The elevation step of the sampling grid (degrees) and its coherence, when the
    #: position was refined on it (:func:`refine_on_grid`); None when not.
    grid_step_deg: float | None = None
    grid_coherence: float | None = None

    def info(self) -> dict[str, object]:
        """The ``scanner_info`` entries of an estimated position (``windows.json``)."""
        out: dict[str, object] = {"source": "estimated", "sigma_m": round(self.sigma_m, 4)}
        if self.grid_step_deg is not None and self.grid_coherence is not None:
            out["grid_step_deg"] = round(self.grid_step_deg, 5)
            out["grid_coherence"] = round(self.grid_coherence, 3)
        return out


#: A fit whose position uncertainty exceeds this found no scanner at all: the density
#: law fits as well from a kilometre away, where every range is alike (an evenly thinned
#: cloud); its sigma is then not a measurement worth printing.
NO_FIT_SIGMA_M = 1000.0

#: Points on planar patches the estimate needs at least (a cloud of scattered points has
#: none, and no density law to fit).
MIN_PLANAR = 200


def estimate_station(points: NDArray[np.floating], /, *, seed: int = 0) -> StationEstimate:
    """The scanner position of one station's points; see the module docstring.

    Raises
    ------
    ScannerPositionError
        Too few points, or no position that explains the density as one station's.
    """
    from scipy.optimize import least_squares

    pts = as_points(points)
    pts = _finite_rows(pts)
    if len(pts) < 1000:
        raise ScannerPositionError(f"{len(pts)} points are too few to estimate the "
                                   "scanner position (at least 1000)")
    rng = np.random.default_rng(seed)
    if len(pts) > SAMPLE:
        pts = pts[rng.choice(len(pts), size=SAMPLE, replace=False)]
    hood = neighbourhoods(pts, K + 1)
    dist = hood.dist
    planar = hood.planar(PLANAR) & (dist[:, -1] > 0)
    # At the edge of the data (the blind cone under the tripod, a shadow's rim) the
    # neighbours lie to one side and the density comes out too low: such points, whose
    # neighbours' centroid is off by more than EDGE of the neighbourhood's radius, are
    # left out.
    off = np.linalg.norm(hood.centroid - pts, axis=1)
    planar &= off < EDGE * dist[:, -1]
    p, normal = pts[planar], hood.evecs[planar, :, 0]
    if len(p) < MIN_PLANAR:
        raise ScannerPositionError(
            f"only {len(p)} of the points lie on surfaces (at least {MIN_PLANAR} are "
            "needed to estimate the scanner position)")
    log_density = np.log(K / (np.pi * dist[planar, -1] ** 2))

    def cosines(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        rel = p - x[:3]
        r = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        return r, np.abs(np.einsum("ij,ij->i", rel, normal)) / np.maximum(r, 1e-9)

    def cos_elevation(x: NDArray[np.float64]) -> NDArray[np.float64]:
        rel = p - x[:3]
        return np.hypot(rel[:, 0], rel[:, 1]) / np.maximum(np.linalg.norm(rel, axis=1), 1e-9)

    use = np.ones(len(p), dtype=bool)

    def residuals(x: NDArray[np.float64]) -> NDArray[np.float64]:
        r, cos = cosines(x)
        # equal steps of azimuth and elevation: a sample's solid angle is
        # cos(elevation) da de, so the directions crowd towards the zenith and nadir
        return np.asarray((log_density - (x[3] - 2.0 * np.log(np.maximum(r, 1e-3))
                                          + np.log(np.maximum(cos, MIN_COS))
                                          - np.log(np.maximum(cos_elevation(x), MIN_COS))
                                          ))[use])

    x0 = np.r_[p.mean(axis=0), 0.0]
    x0[3] = float(np.median(residuals(x0)))
    sol = least_squares(residuals, x0, loss="soft_l1", f_scale=0.3)
    use = cosines(sol.x)[1] >= FIT_COS
    if np.count_nonzero(use) >= 1000:
        sol = least_squares(residuals, sol.x, loss="soft_l1", f_scale=0.3)
    res = sol.fun
    spread = float(1.4826 * np.median(np.abs(res - np.median(res))))
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * spread ** 2
        sigma = float(np.sqrt(max(np.trace(cov[:3, :3]), 0.0)))
    except np.linalg.LinAlgError:
        sigma = float("inf")
    if not np.isfinite(sigma) or sigma > NO_FIT_SIGMA_M:
        # (the fit ran off to where every range is alike: a figure would mean nothing)
        raise ScannerPositionError(
            "the points do not show where they were scanned from: their density does not "
            "fall with range from any one place (a cloud thinned or resampled to an even "
            "spacing has lost that)")
    if spread > MAX_SPREAD or sigma > MAX_SIGMA_M:
        raise ScannerPositionError(
            f"the points do not show where they were scanned from (density spread "
            f"{spread:.2f}, position uncertainty {sigma:.2f} m)")
    position = np.asarray(sol.x[:3], dtype=np.float64)
    fit = refine_on_grid(pts, position, seed=seed)
    if fit is None:
        return StationEstimate(position=position, sigma_m=sigma, spread=spread)
    return StationEstimate(position=fit.position, sigma_m=fit.sigma_m, spread=spread,
                           grid_step_deg=fit.step_deg, grid_coherence=fit.coherence)


#: Points the grid refinement uses (a random sample), and the coherence a refined
#: position must reach to be used (sampling noise alone gives about ``1 / sqrt(n)``,
#: 0.006; a real scanner's angular noise of 0.002-0.005 degrees on a 0.2 degree grid
#: still leaves 0.99).
GRID_SAMPLE = 30_000
GRID_MIN_COHERENCE = 0.5
#: The elevation steps looked for at the start (degrees): from dense 0.02 degree scans
#: to coarse 5 degree ones; and the bin of the elevation histogram there.
GRID_STEP_RANGE_DEG = (0.02, 5.0)
GRID_BIN_DEG = 0.002
#: The elevations' histogram has ``bins`` per step in each stage of the search, and its
#: FFT is zero-padded ``pad`` times (:data:`GRID_COARSE`: a phase resolution of 22.5
#: degrees, which lowers a perfect comb's peak by 0.6 %, for the centimetre stages; 50
#: per step for the sub-millimetre ones, whose moves shift an elevation by less than a
#: coarse bin; the final peak is read with 16 times the padding).
GRID_COARSE = (16, 2)
GRID_FINE = (50, 4)
#: The search: first the height alone, over ``GRID_HEIGHT_SPAN_M`` either way in steps
#: of ``GRID_HEIGHT_INC_M``, the peak sought within ``GRID_START_WINDOW`` of the step
#: found at the start (the height is what the density fit gets most wrong, and seen from
#: 11 cm too high a simulated street's 0.2 degree step looked 3.5 % coarser). A height
#: off by one step times some range puts the points at that range back on the comb, so
#: the height scan has side peaks: its ``GRID_CANDIDATES`` best, at least
#: ``GRID_CANDIDATE_GAP_M`` apart, each go through the first of ``GRID_STAGES``, and the
#: best of them through all of them. Each stage is an axis-by-axis search (z, x, y): the
#: half-span of z and of x and y (metres), the step (metres), the relative window
#: around the step the peak is sought in, and the histogram's (bins, pad).
GRID_HEIGHT_SPAN_M = 0.15
GRID_HEIGHT_INC_M = 0.002
GRID_START_WINDOW = 0.08
GRID_CANDIDATES = 4
GRID_CANDIDATE_GAP_M = 0.01
GRID_STAGES = (((0.03, 0.03), 0.001, 0.01, GRID_COARSE),
               ((0.003, 0.003), 0.0002, 0.005, GRID_FINE),
               ((0.0004, 0.0004), 0.00004, 0.002, GRID_FINE))


@dataclass(frozen=True)
class GridFit:
    """A position refined on the elevation grid (:func:`refine_on_grid`)."""

    position: NDArray[np.float64]
    step_deg: float
    coherence: float
    sigma_m: float


def _comb_peak(points: NDArray[np.float64], position: NDArray[np.float64], *,
               fmin: float, fmax: float, bin_rad: float, pad: int = 4,
               high_pass: bool = False) -> tuple[float, float]:
    """The strongest comb of the elevations seen from ``position``: (coherence, step in
    radians), over frequencies ``fmin..fmax`` (cycles per radian), from the FFT of the
    elevations' histogram (bins of ``bin_rad``, zero-padded ``pad`` times)."""
    from scipy.ndimage import gaussian_filter1d

    if not (np.isfinite(bin_rad) and bin_rad > 0) or len(points) == 0:
        return 0.0, float("nan")
    rel = points - position
    el = np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))
    el = el[np.isfinite(el)]
    if el.size == 0:
        return 0.0, float("nan")
    idx = ((el - el.min()) / bin_rad).astype(np.int64)
    hist = np.bincount(idx).astype(np.float64)
    if high_pass:  # the spread of the elevations themselves is no comb
        hist -= gaussian_filter1d(hist, np.radians(2.0) / bin_rad, mode="constant")
    nfft = 1 << int(np.ceil(np.log2(len(hist) * pad)))
    f = np.fft.rfftfreq(nfft, d=bin_rad)
    sel = np.flatnonzero((f >= fmin) & (f <= fmax))
    if len(sel) == 0:
        return 0.0, float("nan")
    amp = np.abs(np.fft.rfft(hist, nfft)[sel]) / len(el)
    k = int(np.argmax(amp))
    return float(amp[k]), float(1.0 / f[sel[k]])


def _scan(pts: NDArray[np.float64], c: NDArray[np.float64], step: float, axis: int,
          span: float, inc: float, window: float, hist: tuple[int, int],
          ) -> tuple[NDArray[np.float64], list[tuple[float, float]]]:
    """The comb's (coherence, step) with ``c`` moved along ``axis`` by each offset, from
    a histogram of ``hist`` = (bins per step, padding)."""
    offsets = np.arange(-span, span + inc / 2, inc)
    found = []
    for off in offsets:
        moved = c.copy()
        moved[axis] += off
        found.append(_comb_peak(pts, moved, fmin=(1 - window) / step,
                                fmax=(1 + window) / step, bin_rad=step / hist[0],
                                pad=hist[1]))
    return offsets, found


def _stages(pts: NDArray[np.float64], c: NDArray[np.float64], step: float,
            stages: tuple[tuple[tuple[float, float], float, float, tuple[int, int]], ...],
            ) -> tuple[NDArray[np.float64], float, float, NDArray[np.float64]]:
    """``c`` after the axis-by-axis ``stages``: (position, coherence, step, the half-widths
    of the last stage's offsets within three sampling-noise units of the best)."""
    c = c.copy()
    best = 0.0
    widths = np.zeros(3)
    for (span_z, span_xy), inc, window, hist in stages:
        for axis in (2, 0, 1):
            offsets, found = _scan(pts, c, step, axis, span_z if axis == 2 else span_xy,
                                   inc, window, hist)
            # (an offset whose elevations span too little for any comb in the window
            # has no step: it never wins, and with no step anywhere ``c`` stays)
            coh = np.array([v if np.isfinite(st) else -1.0 for v, st in found])
            k = int(np.argmax(coh))
            if coh[k] < 0:
                continue
            c[axis] += offsets[k]
            best, step = found[k]
            near = offsets[coh >= coh[k] - 3.0 / np.sqrt(len(pts))]
            widths[axis] = 0.5 * float(near.max() - near.min()) + inc / 2
    return c, best, step, widths


def refine_on_grid(points: NDArray[np.float64], position: NDArray[np.float64], /, *,
                   seed: int = 0) -> GridFit | None:
    """``position`` moved to where the points' elevations form the sharpest comb (see the
    module docstring), or None when no comb of ``GRID_MIN_COHERENCE`` is found there.

    ``sigma_m`` is the half-width, summed over the axes in quadrature, of the offsets of
    the last stage whose coherence stays within three sampling-noise units
    (``3 / sqrt(n)``) of the best.
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) > GRID_SAMPLE:
        pts = pts[np.random.default_rng(seed).choice(len(pts), GRID_SAMPLE, replace=False)]
    c = np.asarray(position, dtype=np.float64).copy()
    lo_deg, hi_deg = GRID_STEP_RANGE_DEG
    _, step = _comb_peak(pts, c, fmin=1.0 / np.radians(hi_deg),
                         fmax=1.0 / np.radians(lo_deg), bin_rad=np.radians(GRID_BIN_DEG),
                         high_pass=True)
    if not np.isfinite(step):
        return None
    offsets, found = _scan(pts, c, step, 2, GRID_HEIGHT_SPAN_M, GRID_HEIGHT_INC_M,
                           GRID_START_WINDOW, GRID_COARSE)
    coh = np.array([v if np.isfinite(st) else -1.0 for v, st in found])
    if coh.max() < 0:
        return None
    picks: list[int] = []
    for k in np.argsort(-coh, kind="stable"):
        if len(picks) == GRID_CANDIDATES:
            break
        if all(abs(offsets[k] - offsets[j]) >= GRID_CANDIDATE_GAP_M for j in picks):
            picks.append(int(k))
    fits = []
    for k in picks:
        start = c + np.array([0.0, 0.0, offsets[k]])
        fits.append(_stages(pts, start, found[k][1], GRID_STAGES[:1]))
    best_fit = max(fits, key=lambda f: f[1])
    # the best again from its first stage: one pass of z, x and y leaves the height off
    # by what x and y were off before them
    c, best, step, widths = _stages(pts, best_fit[0], best_fit[2], GRID_STAGES)
    best, step = _comb_peak(pts, c, fmin=0.998 / step, fmax=1.002 / step,
                            bin_rad=step / 50, pad=16)
    if best < GRID_MIN_COHERENCE or not np.isfinite(step):
        return None
    return GridFit(position=c, step_deg=float(np.degrees(step)), coherence=best,
                   sigma_m=float(np.sqrt(np.sum(widths ** 2))))


#: An estimate a one-scan input runs on without being asked (else the scanner-free
#: method runs): its uncertainty at most this, and the position a scanner's height above
#: the ground beneath it (a tripod or a vehicle's mast: ``HEIGHT_RANGE_M``), where the
#: ground is the 5th percentile of the heights within ``GROUND_RADIUS_M``.
AUTO_MAX_SIGMA_M = 0.05
HEIGHT_RANGE_M = (0.2, 4.0)
GROUND_RADIUS_M = 3.0


@dataclass(frozen=True)
class Reference:
    """Where a one-scan input is seen from: ``position`` (None: nowhere known, the
    scanner-free method runs) and ``info``, the ``scanner_info`` of ``windows.json``."""

    position: NDArray[np.float64] | None
    info: dict[str, object]
    #: Why no position could be had (for the log), empty when there is one.
    why_none: str = ""


def plausible_height(points: NDArray[np.float64], position: NDArray[np.float64], /) -> bool:
    """Whether ``position`` stands at a scanner's height above the points below it."""
    d = np.hypot(points[:, 0] - position[0], points[:, 1] - position[1])
    near = points[d <= GROUND_RADIUS_M, 2]
    if len(near) < 20:
        return False
    height = float(position[2] - np.percentile(near, 5))
    return HEIGHT_RANGE_M[0] <= height <= HEIGHT_RANGE_M[1]


def reference_for(points: NDArray[np.float64], /, *, given: NDArray[np.float64] | None,
                  source: str) -> Reference:
    """``given`` (flag, E57 pose or sidecar, named by ``source``) when there is one; else
    the estimate of :func:`estimate_station` if it is sure enough (``AUTO_MAX_SIGMA_M``,
    :func:`plausible_height`); else none, and the scanner-free method is the one that can
    run. A given position that does not explain the cloud (:func:`hidden_share` above
    ``MAX_HIDDEN``: several stations merged, or a wrong position) carries that share as
    ``info["hidden_share"]``."""
    if given is not None:
        pos = np.asarray(given, dtype=np.float64)
        hidden = hidden_share(points, pos)
        info: dict[str, object] = {"source": source}
        if hidden > MAX_HIDDEN:
            info["hidden_share"] = round(hidden, 4)
        return Reference(pos, info)
    try:
        est = estimate_station(points)
    except ScannerPositionError as exc:
        return Reference(None, {"source": "none"}, why_none=str(exc))
    if est.sigma_m > AUTO_MAX_SIGMA_M:
        return Reference(None, {"source": "none"}, why_none=(
            f"the estimated position is uncertain ({est.sigma_m:.2f} m; "
            f"at most {AUTO_MAX_SIGMA_M} m is used)"))
    pts = as_points(points)
    pts = _finite_rows(pts)
    if not plausible_height(pts, est.position):
        return Reference(None, {"source": "none"}, why_none=(
            "the estimated position is not at a scanner's height above the ground "
            "beneath it"))
    return Reference(est.position, est.info())


#: From the one position that scanned a cloud nothing lies behind anything else on its
#: own line of sight, but what was seen through glass or foliage or around an edge the
#: beam straddled: a point is *hidden* when a point nearer by more than 0.3 m plus 5 % of
#: the range lies within half the scan's own ray spacing of its direction (the median
#: angle to the nearest other direction, measured on the cloud), and not on the same ray
#: (within ``SAME_RAY`` of the spacing: a later echo of the same pulse, which a dual-
#: return ring lidar records through glass and leaves, is no sign of another station).
#: The neighbourhood follows the scan's sampling, so a grazing floor or a depth edge
#: inside a coarse bin is not taken for hiding. Measured: the real ring-lidar frames of
#: seven sensor models from their own origins 0.0-0.7 % (with fixed 0.5 degree bins it
#: was 2-18 %, the dual returns of the Hesai rooms included), the real PCD rooms 0 %,
#: the realistic suite's simulated scenes 0.0-0.7 %; two rooms merged, seen from one,
#: over 5 %; a street merged from stations along one road only 0.5-2.2 % (it is nearly
#: all in view of each): see docs/results.md. Above ``MAX_HIDDEN`` one position does not
#: explain the cloud.
MAX_HIDDEN = 0.05
#: Directions the neighbourhoods are taken among, and points tested, at most.
HIDDEN_TREE = 2_000_000
HIDDEN_SAMPLE = 200_000
#: A neighbour this close (a share of the ray spacing) is the same ray.
SAME_RAY = 0.1
HIDDEN_NEIGHBOURS = 8


def hidden_share(points: NDArray[np.floating], position: NDArray[np.floating], /, *,
                 seed: int = 0) -> float:
    """The share of the points that lie behind others as seen from ``position`` (see
    ``MAX_HIDDEN``): of a random sample of at most ``HIDDEN_SAMPLE`` points, among at
    most ``HIDDEN_TREE``."""
    from scipy.spatial import cKDTree

    pts = as_points(points)
    pts = _finite_rows(pts)
    rng = np.random.default_rng(seed)
    if len(pts) > HIDDEN_TREE:
        pts = pts[rng.choice(len(pts), HIDDEN_TREE, replace=False)]
    # (in place where it can be: this check is the peak of a small scan's memory)
    u = pts - np.asarray(position, dtype=np.float64)
    r = np.linalg.norm(u, axis=1)
    keep = r > 1e-9
    if not keep.all():
        u, r = u[keep], r[keep]
    if len(r) < 2:
        return 0.0
    u /= r[:, None]
    tree = cKDTree(u, balanced_tree=False, compact_nodes=False)
    q = (np.arange(len(u)) if len(u) <= HIDDEN_SAMPLE
         else rng.choice(len(u), HIDDEN_SAMPLE, replace=False))
    # the ray spacing: the nearest other direction (exact duplicates, which some
    # exports hold for half their points, left out)
    d, _ = tree.query(u[q], k=min(4, len(u)))
    d = np.where(d > 1e-12, d, np.inf).min(axis=1)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return 0.0
    spacing = float(np.median(d))
    d, j = tree.query(u[q], k=min(HIDDEN_NEIGHBOURS, len(u)),
                      distance_upper_bound=0.5 * spacing)
    d, j = d.reshape(len(q), -1), j.reshape(len(q), -1)
    other = np.isfinite(d) & (d > SAME_RAY * spacing)
    nearer = np.where(other, r[np.minimum(j, len(r) - 1)], np.inf).min(axis=1)
    rq = r[q]
    return float(np.mean(rq > nearer + 0.3 + 0.05 * rq))
