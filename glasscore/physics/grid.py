"""Grid stage of the ``physics`` method: the scan's own angular step, and the bin size.

Input: the points (N, 3) in the scan's frame and the scanner position (3,). Output: the
angular step between neighbouring rays, in degrees, and the grid (bin sizes and where
the bins start) that puts about a chosen number of rays into each bin of the projection
(:func:`glasscore.projection.project`). Used when ``projection.auto_resolution`` is set.

A terrestrial scanner steps its mirror and its head in equal angular increments (Lichti
and Jamtsho 2006, "Angular resolution of terrestrial laser scanners", Photogramm. Rec.
21(114)), so seen from its position the points' elevations, and often their azimuths,
fall on a comb ``phase + j * step``. Where they do, the bins are whole multiples of
a quarter of that step and their edges keep at least an eighth of a step clear of every
ray (:func:`scanner_raster`, :func:`_aligned`): each bin holds the same rays, and a ray
moves to another bin only when its direction changes by that much. A bin size from a
ladder of round values cuts through the rays somewhere whatever its size, and a scanner
position moved by 1 mm then moves rays across bin edges there; a bin size from an
estimate that jitters jumps between rungs (both were seen on simulated scans). Scans without
such a comb (spinning lidars with uneven rings, moving platforms, merged or resampled
clouds) keep the ladder.
"""

from __future__ import annotations

from fractions import Fraction
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from glasscore import kernels

STEP_SAMPLE = 1_000_000


def estimate_step_deg(points: NDArray[np.float64], scanner: NDArray[np.float64], /) -> float:
    """The scan's angular sampling step, degrees, from the directions alone.

    Distinct directions are counted on a 0.02 degree occupancy grid (exact duplicates,
    common in merged or re-exported scans, fall together); the solid angle the scan
    covers is the area of the occupied 1 degree cells. ``step = sqrt(solid angle / rays)``.
    Above ``STEP_SAMPLE`` points every k-th point is used and the count of directions
    scaled by k, which holds for any point order (but cannot see exact duplicates).
    Non-finite rows are skipped. One pass (:func:`glasscore.kernels.direction_pass`).
    """
    return _step_estimates(points, scanner)[0]


def _step_estimates(points: NDArray[np.float64], scanner: NDArray[np.float64], /,
                    ) -> tuple[float, float, NDArray[np.float64]]:
    """:func:`estimate_step_deg`; the same with the solid angle of the occupied cells
    closed (:func:`_closed_cells`); and the elevations (degrees) of the points used."""
    stride = max(1, len(points) // STEP_SAMPLE)
    distinct, coarse, el = kernels.direction_pass(points, np.asarray(scanner, dtype=np.float64),
                                                  stride, 0.02)
    n_dirs = distinct * stride
    steps = []
    for cells in (coarse, _closed_cells(coarse.reshape(180, 360))):
        rows = np.flatnonzero(cells) // 360
        el_c = np.radians(90.0 - (rows + 0.5))
        solid = float(np.sum(np.cos(el_c))) * np.radians(1.0) ** 2
        steps.append(0.1 if n_dirs < 10 or solid <= 0
                     else float(np.degrees(np.sqrt(solid / n_dirs))))
    return steps[0], steps[1], el


def _closed_cells(occupied: NDArray[np.bool_], /) -> NDArray[np.bool_]:
    """The occupied 1 degree cells (180 x 360, flat) with the holes one cell wide filled:
    a morphological closing by 3 x 3 cells, wrapping around in azimuth."""
    wide = np.pad(occupied, ((2, 2), (2, 2)), mode="wrap")
    wide[:2] = wide[-2:] = False  # rows do not wrap over the poles
    square = np.ones((3, 3), dtype=bool)
    closed = ndimage.binary_erosion(ndimage.binary_dilation(wide, square), square,
                                    border_value=1)[2:-2, 2:-2]
    return (closed | occupied).ravel()


#: The bin sizes the grid is chosen from: 0.1 degree times powers of 2^(1/16), 4.4 % apart.
LADDER_BASE_DEG = 0.1
LADDER_STEPS_PER_OCTAVE = 16


def snap_to_ladder(deg: float, /) -> float:
    """``deg`` rounded (geometrically) to the nearest bin size of the ladder.

    The estimated step moves a little with the scanner position (0.3 % for a position
    moved by 1 mm on a coarse room scan): fed straight into the grid, it changes the
    grid's width by a column and with it every bin. Snapped, the grid stays the same
    unless the estimate sits within that much of a rung's edge.
    """
    k = round(LADDER_STEPS_PER_OCTAVE * np.log2(deg / LADDER_BASE_DEG))
    return float(LADDER_BASE_DEG * 2.0 ** (k / LADDER_STEPS_PER_OCTAVE))


def auto_deg_per_px(points: NDArray[np.float64], scanner: NDArray[np.float64], /, *,
                    points_per_px: float) -> float:
    """Bin size that puts about ``points_per_px`` rays into each bin, on the ladder of
    :func:`snap_to_ladder`."""
    return _snapped(estimate_step_deg(points, scanner), points_per_px)


def _snapped(step: float, points_per_px: float, /) -> float:
    return float(np.clip(snap_to_ladder(step * np.sqrt(points_per_px)), 0.02, 3.0))


#: A row of the grid is empty where it holds less than this share of the median row's
#: points; such a row between two full ones is a gap between a ring lidar's rings.
#: Rows between rings are seldom quite empty: clutter within a metre turns the beams'
#: offsets from the optical centre into elevations between the rings (2-26 % of a full
#: row on the shared XT32 room, see :func:`auto_grid`), and a frame whose points are
#: placed from the sensor's pose at each moment (a de-skewed frame of a walking sensor,
#: the ``motion`` stress) moves each return off its ring's cone by up to ``v t / r``
#: (15-47 % of a full row in the ring64 hall at 1 m/s). At 0.05 such rows counted as
#: full, the bins stayed square, and a square row without a ring read as rays through
#: every wall (hall_ring_s2: no window of 34). A full row of a scan without rings holds
#: at least half the median's rays (bins 1.75 ray rows high hold one or two), so 0.3
#: keeps clear of both.
EMPTY_ROW_SHARE = 0.3
#: Growth of the elevation step per try, and how far it may grow (times the isotropic
#: bin): the rings of 32-128-ring sensors lie 1-3 times their azimuth step apart.
ROW_GROWTH = 1.08
MAX_ROW_FACTOR = 4.0


#: A bin is a whole number of quarters of the raster's step across (a quarter-step
#: pattern repeats every 4 bins, so no ray comes closer than an eighth of a step to a
#: bin's edge).
RASTER_QUARTERS = 4
#: The direction count (:func:`estimate_step_deg`) takes the several returns of one ray
#: (glass, then what lies behind) as several directions once the file's rounding has
#: moved them apart, and runs 12-15 % low on simulated stations (0.213-0.215 degrees on
#: 0.25 degree rasters, 0.17-0.19 on 0.2, 0.256 on 0.3), so the ladder's bins, on which
#: the detector was tuned and measured, were ``sqrt(points_per_px)`` times 0.87 of a
#: raster step across: 1.75 steps for 4 points a bin.
RASTER_STEP_SHARE = 0.875


def raster_ratio(points_per_px: float, /) -> Fraction:
    """A bin's size in raster steps, along each axis: ``sqrt(points_per_px) *
    RASTER_STEP_SHARE`` to the nearest quarter (at least one)."""
    q = RASTER_QUARTERS
    n = max(q, round(float(np.sqrt(points_per_px)) * RASTER_STEP_SHARE * q))
    return Fraction(n, q)


def raster_fill(step_deg: float, el_comb: Comb, az_comb: Comb, /) -> float:
    """How many raster steps apart the kept rays lie, on average, against a whole raster:
    the direction-count step over ``RASTER_STEP_SHARE`` of the raster's step (its value
    on a scan that keeps every ray). About 1 for a scanner's own export (0.96-1.05 on
    the simulated stations); a cloud thinned after the scan keeps its rays on the
    raster but fewer of them: 1.1-2.0 for the realistic stations thinned to 2 cm,
    1.4-2.1 to 5 cm, 1.9-2.1 to 10 cm.

    Where it exceeds the bin's :func:`raster_ratio`, a bin of that many steps keeps less
    than one ray on average, and most bins on a near wall are empty though the wall is
    there: read as rays that went through, they made every near wall a window and no
    wall (the realistic hall thinned to 10 cm: 0 of its 45 windows). :func:`auto_grid`
    then grows the bins by ``fill`` along each axis, back to the rays a bin holds on
    the whole raster (the hall: 34 of 45)."""
    return step_deg / (RASTER_STEP_SHARE * float(np.sqrt(el_comb.step_deg * az_comb.step_deg)))


def _aligned(comb: Comb, ratio: Fraction, /) -> tuple[float, float]:
    """Bin size and start (degrees) of bins ``ratio`` steps of ``comb`` across: with
    ``ratio = p / q`` in lowest terms the rays sit at ``1 / q`` steps from each other
    modulo the bins, and an edge half of that before a ray keeps every ray at least
    ``step / 2q`` from an edge."""
    return (float(ratio) * comb.step_deg,
            comb.phase_deg - comb.step_deg / (2.0 * ratio.denominator))


class Grid(NamedTuple):
    """Bin sizes and where the bins start, degrees (:class:`~glasscore.projection.Projection`)."""

    deg_az: float
    deg_el: float
    az0_deg: float = 0.0
    el0_deg: float = 0.0


def auto_grid(points: NDArray[np.float64], scanner: NDArray[np.float64], /, *,
              points_per_px: float) -> Grid:
    """The grid with about ``points_per_px`` rays a bin.

    Where the scanner's rays lie on a raster (:func:`scanner_raster`), a bin is
    :func:`raster_ratio` of its steps across, and its edges keep clear of the rays
    (:func:`_aligned`); where the cloud keeps only some of the raster's rays
    (:func:`raster_fill`, a cloud thinned after the scan), as many more steps as it
    takes to hold as many of them. Otherwise, square bins of :func:`auto_deg_per_px`:
    a TLS samples a regular grid, which they fit. A spinning lidar's rings lie further
    apart than its steps along a ring, and unevenly: square bins of that size leave
    whole rows empty between rings, which would read as rays that went through every
    wall. Where the rings lie on an even comb further apart than a square bin, each
    ring gets a row of its own, its edges half-way between rings. Otherwise, where rows
    are empty between full rows (isolated gaps, not the sky's band above a building),
    the elevation step grows until no such gap is left. Either way the azimuth step
    shrinks to keep about the same rays per bin.
    """
    step_deg, closed_step, el = _step_estimates(points, scanner)
    el_comb, az_comb = _combs(points, scanner, guess_deg=step_deg)
    if el_comb is not None and az_comb is not None:
        ratio = raster_ratio(points_per_px)
        fill = raster_fill(step_deg, el_comb, az_comb)
        if fill > float(ratio):
            # a thinned cloud on its raster: fewer than one ray kept a bin on average
            ratio = raster_ratio(points_per_px * fill * fill)
        deg_el, el0 = _aligned(el_comb, ratio)
        deg_az, az0 = _aligned(az_comb, ratio)
        if abs(deg_el / deg_az - 1.0) < SAME_STEP:
            deg_el = deg_az = float(np.sqrt(deg_az * deg_el))  # a square raster
        return Grid(deg_az, deg_el, az0, el0)
    if el_comb is not None:
        # A stepped scanner whose columns are no comb (the shared real room scans: rows
        # 0.972 degrees apart, coherence 0.999; 315 columns 0.8-1.5 degrees apart). Its
        # rays further apart than the 1 degree cells leave about one cell column in six
        # empty, by chance and not for want of coverage: the open count ran 8 % short
        # (0.783 against 0.851 degrees, 0.852-0.857 on 2-5 degree cells), and moved by
        # 0.3 % with a 1 mm move of the scanner, which tipped room_scan1's bins between
        # the ladder's 1.532 and 1.600 degree rungs; closed, by 0.02 %. Scans without
        # an elevation comb keep the open count: closed, a spinning lidar's frame comes
        # out 28 % coarser (0.726 against 0.931 degrees), and its bins were chosen on
        # the open count.
        step_deg = closed_step
    square = _snapped(step_deg, points_per_px)
    if el_comb is not None and el_comb.step_deg > square:
        # Rings on an even comb further apart than a square bin (a 32-ring head at 1
        # degree): one ring a row, the row edges half-way between rings, and the
        # azimuth bins narrowed to keep the rays a bin. The gap search below counts
        # rows, and clutter within a metre of a ring lidar (59 % of the shared XT32
        # room's returns) turns its beams' offsets from the optical centre into
        # elevations between the rings: rows empty of rings held 2-26 % of a full
        # row, whether the search saw a gap hung on which rung of the ladder the
        # square bin fell (0.835 degrees: none found; 0.872: four).
        deg_el, el0 = _aligned(el_comb, Fraction(1))
        return Grid(float(max(square * square / deg_el, 0.02)), deg_el, 0.0, el0)
    if len(el) < 1000:
        return Grid(square, square)
    step = square
    while step <= MAX_ROW_FACTOR * square:
        rows = np.bincount(np.floor((90.0 - el) / step).astype(np.int64))
        full = rows >= EMPTY_ROW_SHARE * np.median(rows[rows > 0])
        gaps = ~full[1:-1] & full[:-2] & full[2:]
        if np.count_nonzero(gaps) < 2:
            break
        step *= ROW_GROWTH
    if step == square:
        return Grid(square, square)
    return Grid(float(max(square * square / step, 0.02)), float(min(step, 3.0 * MAX_ROW_FACTOR)))


#: Points the combs are taken over.
RASTER_SAMPLE = 200_000
#: Histogram bins per expected step, and zero padding of its FFT.
RASTER_BINS_PER_STEP = 20
RASTER_PAD = 4
#: Steps sought, as multiples of the direction-count estimate (a comb of step ``s`` is
#: also one of ``s / 2``, ``s / 3``, ...: the longest step with a strong comb is the
#: scanner's), and the bounds in degrees.
RASTER_STEP_RANGE = (0.5, 4.0)
RASTER_STEP_DEG = (0.005, 10.0)
#: A comb is the scanner's raster when its coherence (``|mean exp(2 pi i x / step)|``,
#: 1 for rays exactly on it) is at least this: for rays that scatter about the comb
#: with a normal spread ``sigma``, coherence is ``exp(-2 pi^2 sigma^2 / step^2)``, and
#: 0.7 is ``sigma = 0.134 step``, rays too scattered for the comb to be a raster.
#: The simulated stations have 0.97-0.99 in elevation and 0.95-0.98 in azimuth
#: (``sigma`` 0.02-0.05 step: the eighth of a step between a ray and a bin edge is
#: 2.4-5.5 ``sigma``). The
#: shared real room scans have 0.999 in elevation but 0.48-0.59 in azimuth, where
#: their 315 columns stand 0.78-1.55 degrees apart: they keep the ladder (on bins of
#: 1.70 degrees, 1.75 of their rows, and columns from azimuth -180, one lost its
#: window's kind and the wall search moved with a 1 mm move of the scanner).
RASTER_MIN_COHERENCE = 0.7
#: Of the local peaks, the lowest frequency within this share of the strongest.
RASTER_PEAK_SHARE = 0.8


#: Steps this close (relative) are one: the combs measure a step to about 1e-6 of
#: itself, and a square raster then keeps square bins (no ``deg_per_px_el``).
SAME_STEP = 2e-5


class Comb(NamedTuple):
    """Rays at ``phase_deg + j * step_deg`` along one axis, measured from the image's
    origin (azimuth + 180, or 90 - elevation); ``phase_deg`` in ``[0, step_deg)``."""

    step_deg: float
    phase_deg: float
    coherence: float


def scanner_raster(points: NDArray[np.float64], scanner: NDArray[np.float64], /, *,
                   guess_deg: float) -> tuple[Comb, Comb] | None:
    """The combs of the rays' elevations and azimuths seen from ``scanner``, or None
    where either has none (see the module docstring). ``guess_deg`` is the
    direction-count step (:func:`estimate_step_deg`).

    Each comb is the lowest-frequency strong peak of the spectrum of a histogram of the
    angles (``RASTER_BINS_PER_STEP`` bins a step, searched at the steps sought), refined
    by evaluating the comb's sum at frequencies around the peak; the phase is that
    sum's angle. A random sample of ``RASTER_SAMPLE`` points is used (a fixed seed).

    The refining sums weigh each ray by its range squared. A scanner position off by
    ``d`` turns a ray at range ``r`` by up to ``d / r``, so that is the inverse of the
    variance of its angle: counted alike, the rays 1.3 m away on the corridor sample's
    walls, turned by 0.04 degrees by a 1 mm move, stretched the fitted step by up to
    3e-4 of itself, and the bin edges far from the phase's reference moved by 0.03
    degrees (a window on a wall seen at 77 degrees by 1.2 cm). The peak and the
    coherence test count the rays alike: weighed, a spinning lidar's few far rings
    looked like a comb.
    """
    el, az = _combs(points, scanner, guess_deg=guess_deg)
    return None if el is None or az is None else (el, az)


def _combs(points: NDArray[np.float64], scanner: NDArray[np.float64], /, *,
           guess_deg: float) -> tuple[Comb | None, Comb | None]:
    """The combs of :func:`scanner_raster`, each None where there is none (the azimuths
    are not searched where the elevations have none)."""
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) > RASTER_SAMPLE:
        # a random sample: every k-th point of a scan stored row by row can take every
        # other column, and the comb then has twice the scanner's step
        pick = np.sort(np.random.default_rng(0).integers(0, len(pts), RASTER_SAMPLE))
        pts = pts[pick]
    rel = pts - np.asarray(scanner, dtype=np.float64)
    rel = rel[np.isfinite(rel).all(axis=1)]
    horiz = np.hypot(rel[:, 0], rel[:, 1])
    keep = (horiz > 0) | (rel[:, 2] != 0)
    rel, horiz = rel[keep], horiz[keep]
    if len(rel) < 1000 or not np.isfinite(guess_deg) or guess_deg <= 0:
        return None, None
    x_el = 90.0 - np.degrees(np.arctan2(rel[:, 2], horiz))
    r2 = np.einsum("ij,ij->i", rel, rel)
    el = _comb(x_el, guess_deg, r2)
    if el is None:
        return None, None
    x_az = np.degrees(np.arctan2(rel[:, 1], rel[:, 0])) + 180.0
    # columns converge at the poles, where their azimuths say little
    mid = np.abs(x_el - 90.0) < 60.0
    return el, _comb(x_az[mid], guess_deg, r2[mid])


def _comb(x_deg: NDArray[np.float64], guess_deg: float, weights: NDArray[np.float64], /,
          ) -> Comb | None:
    """The comb of the positions ``x_deg`` (all >= 0), or None (see :func:`scanner_raster`).
    ``weights`` (one per position) weigh the refining sums only.

    The spectrum is searched only at the frequencies of the steps sought (at least
    ``1 / hi`` for the longest step ``hi``), where the slow spread of the angles
    themselves (a room's walls, the sky's band) has no weight; the refining sums run
    over the occupied histogram bins only (the rays of a raster fill few of them).
    """
    if len(x_deg) < 1000:
        return None
    lo_s = max(RASTER_STEP_RANGE[0] * guess_deg, RASTER_STEP_DEG[0])
    hi_s = min(RASTER_STEP_RANGE[1] * guess_deg, RASTER_STEP_DEG[1])
    bin_deg = lo_s / RASTER_BINS_PER_STEP
    idx = np.floor(x_deg / bin_deg).astype(np.int64)
    idx = np.clip(idx, 0, None)
    hist = np.bincount(idx).astype(np.float64)
    if len(hist) > 2_000_000:
        return None
    w_hist = np.bincount(idx, weights=weights).astype(np.float64)
    nfft = 1 << int(np.ceil(np.log2(len(hist) * RASTER_PAD)))
    f = np.fft.rfftfreq(nfft, d=bin_deg)
    sel = np.flatnonzero((f >= 1.0 / hi_s) & (f <= 1.0 / lo_s))
    if len(sel) < 3:
        return None
    amp = np.abs(np.fft.rfft(hist, nfft)[sel]) / len(x_deg)
    peaks = np.flatnonzero((amp[1:-1] >= amp[:-2]) & (amp[1:-1] >= amp[2:])) + 1
    if len(peaks) == 0:
        return None
    strong = peaks[amp[peaks] >= RASTER_PEAK_SHARE * amp[peaks].max()]
    f0 = float(f[sel[strong[0]]])
    # refine: the comb's sum over the histogram at frequencies around the peak
    occupied = np.flatnonzero(hist)
    count, weight = hist[occupied], w_hist[occupied]
    centres = (occupied + 0.5) * bin_deg
    df = float(f[1] - f[0])
    # the phase is taken near the data: a step measured 1e-5 off moves the phase
    # extrapolated to the origin (90 degrees away, for elevations) by a tenth of a step
    # on a 0.036 degree raster
    ref = 10.0 * round(float(np.average(centres, weights=weight)) / 10.0)
    centres -= ref

    def comb_sum(freq: float, w: NDArray[np.float64]) -> complex:
        return complex(np.exp(-2j * np.pi * freq * centres) @ w)

    for span in (1.5 * df, 0.1 * df):
        trial = f0 + np.linspace(-span, span, 31)
        f0 = float(trial[int(np.argmax([abs(comb_sum(t, weight)) for t in trial]))])
    coherence = abs(comb_sum(f0, count)) / len(x_deg)
    if coherence < RASTER_MIN_COHERENCE:
        return None
    total = comb_sum(f0, weight)
    step = 1.0 / f0
    phase = float((ref - np.angle(total) / (2.0 * np.pi) * step) % step)
    return Comb(step_deg=step, phase_deg=phase, coherence=float(coherence))


