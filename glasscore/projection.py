"""Stage 3: the scan on an azimuth/elevation grid around the scanner (thesis §4.2.3-4.2.4).

Image layout: ``height = round(180 / deg_per_px)`` rows, row 0 at elevation +90 degrees;
``width = round(360 / deg_per_px)`` columns, column 0 at azimuth -180 degrees. With the
thesis's 0.1 degree this is the 1800 x 3600 image of §5.3.3. A grid fitted to the
scanner's own raster (:func:`glasscore.physics.grid.auto_grid`) starts its columns
``az0_deg`` after -180 degrees and its rows ``el0_deg`` below +90, so that the edges of
its bins keep clear of the scanner's rays (both offsets are 0 otherwise).

Angles are taken relative to the scanner (the thesis's eq. 4.2/4.3 are written with the
point's absolute coordinates, which only holds for a scanner at the origin) and the
azimuth uses ``atan2`` (eq. 4.3's ``atan(y / x)`` folds opposite directions onto each
other and divides by zero on the y axis).

Per-bin count, mean and variance of range come from ``np.bincount`` in a two-pass,
chunked computation (mean first, then the mean squared deviation, eq. 4.4; ranges are
recomputed in float64 in the second pass rather than stored), so no
per-bin lists are built and memory stays bounded on 40-million-point scans. The first
pass bins a chunk in one vectorised sweep over contiguous coordinate columns, in place
(:func:`_bin_chunk`); the chunk size fixes the order of the floating-point sums, so it
is part of the result and stays at 4 M points. The ``physics`` preset, which uses the
variance only for its diagnostic images, takes it from one pass (``two_pass=False``) and
also keeps the per-bin mean intensity.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from glasscore import kernels

CHUNK = 4_000_000
#: Points per block of the passes whose result does not depend on the block: counts,
#: per-point classes, and sums scattered with ``np.add.at`` (which adds in point order
#: whatever the blocks). A quarter of ``CHUNK``: each (K,) float64 temporary of a block
#: takes 8 MB instead of 32 MB, and a pass makes five to ten of them.
POINT_BLOCK = 1 << 20


@dataclass
class Projection:
    """Result of :func:`project`.

    Attributes
    ----------
    pixel : ndarray of shape (N,), int32
        Flat bin index ``row * width + col`` of each point; -1 for non-finite points.
    count : ndarray of shape (height, width), int32
    mean : ndarray of shape (height, width), float64, metres
    variance : ndarray of shape (height, width), float64, m²; 0 where count < 2
    intensity_mean : ndarray of shape (height, width), float64, or None
        Mean intensity per bin (0 where empty), when :func:`project` was given one.
    """

    deg_per_px: float
    height: int
    width: int
    pixel: NDArray[np.int32]
    count: NDArray[np.int32]
    mean: NDArray[np.float64]
    variance: NDArray[np.float64]
    intensity_mean: NDArray[np.float64] | None = None
    #: Elevation step of a row, degrees, where it differs from ``deg_per_px`` (the
    #: azimuth step of a column): a spinning lidar's rings lie further apart than its
    #: steps along a ring.
    deg_el: float | None = None
    #: Where column 0 starts after azimuth -180, and row 0 below elevation +90, degrees.
    az0_deg: float = 0.0
    el0_deg: float = 0.0

    @property
    def deg_per_row(self) -> float:
        """Elevation step of a row, degrees."""
        return self.deg_per_px if self.deg_el is None else self.deg_el

    def pixel_of(self, az_deg: NDArray[np.float64], el_deg: NDArray[np.float64], /,
                 ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(row, col) of directions in this image (:func:`pixel_of`)."""
        return pixel_of(az_deg, el_deg, self.deg_per_px, self.deg_el, self.az0_deg,
                        self.el0_deg)

    def direction_of(self, col: NDArray[np.float64], row: NDArray[np.float64], /,
                     ) -> NDArray[np.float64]:
        """Unit directions of (fractional) pixel positions (:func:`direction_of`)."""
        return direction_of(col, row, self.deg_per_px, self.deg_el, self.az0_deg,
                            self.el0_deg)

    def column_azimuths_deg(self) -> NDArray[np.float64]:
        """Azimuth of each column's centre, degrees."""
        return -180.0 + self.az0_deg + (np.arange(self.width, dtype=np.float64) + 0.5
                                        ) * self.deg_per_px

    def row_elevations_deg(self) -> NDArray[np.float64]:
        """Elevation of each row's centre, degrees."""
        return 90.0 - self.el0_deg - (np.arange(self.height, dtype=np.float64) + 0.5
                                      ) * self.deg_per_row

    def release_statistics(self, *names: str) -> None:
        """Drop per-bin statistics images (about 100 MB each at 40 M points) once a caller
        is done with them: those named (``variance``, ``mean``, ``intensity_mean``), or
        all three. ``count`` and ``pixel`` stay."""
        for name in names or ("variance", "mean", "intensity_mean"):
            if name == "intensity_mean":
                self.intensity_mean = None
            elif name in ("variance", "mean"):
                setattr(self, name, _empty_image())
            else:
                raise ValueError(f"no statistics image {name!r}")


def _empty_image() -> NDArray[np.float64]:
    return np.zeros((0, 0))


def grid_shape(deg_per_px: float, deg_el: float | None = None, /) -> tuple[int, int]:
    """(height, width) of the image for a bin size in degrees (azimuth, and elevation
    when it differs)."""
    return round(180.0 / (deg_per_px if deg_el is None else deg_el)), round(360.0 / deg_per_px)


def angles_deg(rel: NDArray[np.floating], /) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                        NDArray[np.float64]]:
    """Azimuth, elevation (degrees) and range (m) of points relative to the scanner."""
    x = rel[:, 0].astype(np.float64)
    y = rel[:, 1].astype(np.float64)
    z = rel[:, 2].astype(np.float64)
    r = np.sqrt(x * x + y * y + z * z)
    az = np.degrees(np.arctan2(y, x))
    with np.errstate(invalid="ignore", divide="ignore"):
        el = np.degrees(np.arcsin(np.clip(z / r, -1.0, 1.0)))
    el = np.where(r > 0, el, 0.0)
    return az, el, r


def pixel_of(az_deg: NDArray[np.float64], el_deg: NDArray[np.float64], deg_per_px: float,
             deg_el: float | None = None, az0_deg: float = 0.0, el0_deg: float = 0.0, /,
             ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(row, col) of directions; azimuth wraps, elevation is clipped into the image."""
    height, width = grid_shape(deg_per_px, deg_el)
    row = np.floor(((90.0 - el0_deg) - el_deg) / (deg_per_px if deg_el is None else deg_el)
                   ).astype(np.int64)
    col = np.floor((az_deg + (180.0 - az0_deg)) / deg_per_px).astype(np.int64)
    return np.clip(row, 0, height - 1), np.mod(col, width)


def image_position(rel: NDArray[np.floating], deg_per_px: float, deg_el: float | None = None,
                   az0_deg: float = 0.0, el0_deg: float = 0.0, /) -> NDArray[np.float64]:
    """Continuous image coordinates ``(col, row)`` (K, 2) of points relative to the
    scanner: pixel ``(c, r)`` spans ``[c, c + 1) x [r, r + 1)``, the inverse of
    :func:`direction_of` (azimuth not wrapped, elevation not clipped)."""
    az, el, _ = angles_deg(np.atleast_2d(np.asarray(rel, dtype=np.float64)))
    de = deg_per_px if deg_el is None else deg_el
    return np.column_stack([(az + (180.0 - az0_deg)) / deg_per_px, ((90.0 - el0_deg) - el) / de])


def direction_of(col: NDArray[np.float64], row: NDArray[np.float64], deg_per_px: float,
                 deg_el: float | None = None, az0_deg: float = 0.0, el0_deg: float = 0.0,
                 /) -> NDArray[np.float64]:
    """Unit direction vectors (K, 3) of image positions given in (fractional) pixels.

    Pixel ``(c, r)`` covers azimuth ``[-180 + a0 + c*d, -180 + a0 + (c+1)*d)`` (``a0`` =
    ``az0_deg``); its centre is ``c + 0.5``. Rows step by ``deg_el`` where given, else by
    ``deg_per_px``, from ``90 - el0_deg``.
    """
    az = np.radians(-180.0 + az0_deg + np.asarray(col, dtype=np.float64) * deg_per_px)
    el = np.radians(90.0 - el0_deg - np.asarray(row, dtype=np.float64)
                    * (deg_per_px if deg_el is None else deg_el))
    return np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def _bin_chunk(block: NDArray[np.float64], scanner: NDArray[np.float64], deg_per_px: float,
               height: int, width: int, deg_el: float | None = None,
               az0_deg: float = 0.0, el0_deg: float = 0.0,
               ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_] | None]:
    """Flat bin (-1 = none), range and validity of one chunk of points, in one pass.

    The arithmetic is that of :func:`angles_deg` and :func:`pixel_of`, operation for
    operation (so the bins are bit-for-bit the same), but on contiguous coordinate
    columns and in place, without the (K, 3) temporary and its column copies. The mask is
    None when every point is valid (the usual case), which saves the masked copies.
    """
    x = block[:, 0] - scanner[0]  # float64: no loss on national-grid values
    y = block[:, 1] - scanner[1]
    z = block[:, 2] - scanner[2]
    r = x * x
    tmp = y * y
    r += tmp
    np.multiply(z, z, out=tmp)
    r += tmp
    np.sqrt(r, out=r)
    az = np.arctan2(y, x, out=y)
    np.degrees(az, out=az)
    with np.errstate(invalid="ignore", divide="ignore"):
        el = np.divide(z, r, out=z)
        np.clip(el, -1.0, 1.0, out=el)
        np.arcsin(el, out=el)
    np.degrees(el, out=el)
    positive = r > 0
    valid = np.isfinite(r) & positive
    ok: NDArray[np.bool_] | None = None
    if not valid.all():
        ok = valid
        el[~positive] = 0.0
        el[~ok] = 0.0
        az[~ok] = 0.0
    # row = floor((90 - el0 - el) / d), col = floor((az + 180 - az0) / d): integers, exact
    # in float64 (with both offsets 0, the bits of the grid without them).
    np.subtract(90.0 - el0_deg, el, out=el)
    np.divide(el, deg_per_px if deg_el is None else deg_el, out=el)
    np.floor(el, out=el)
    np.add(az, 180.0 - az0_deg, out=az)
    np.divide(az, deg_per_px, out=az)
    np.floor(az, out=az)
    row = el.astype(np.int64)
    np.clip(row, 0, height - 1, out=row)
    col = az.astype(np.int64)
    np.mod(col, width, out=col)
    row *= width
    row += col
    if ok is not None:
        row[~ok] = -1
    return row, r, ok


def project(points: NDArray[np.float64], scanner: NDArray[np.float64], /, *,
            deg_per_px: float,
            progress: Callable[[float], None] | None = None,
            intensity: NDArray[np.floating] | None = None,
            two_pass: bool = True, deg_el: float | None = None,
            az0_deg: float = 0.0, el0_deg: float = 0.0) -> Projection:
    """Bin points by direction from the scanner and compute per-bin range statistics.

    Parameters
    ----------
    points : ndarray of shape (N, 3), metres, any (large) coordinates
    scanner : ndarray of shape (3,), metres, same frame
    deg_per_px : float
        Bin size in degrees (along azimuth, and along elevation unless ``deg_el``).
    progress : callable, optional
        Called with the fraction done (0..1).
    intensity : ndarray of shape (N,), optional
        When given, its per-bin mean is kept as ``intensity_mean``.
    two_pass : bool
        True (the thesis preset): the variance is the mean squared deviation from the
        bin's mean, in a second pass over the cloud. False: one pass, the variance from
        the sums of range and squared range (``E[r²] - E[r]²``, clipped at 0). In float64
        with ranges below a few hundred metres the two agree to about 1e-10 m², far below
        the image's 8-bit steps; the second pass costs as much as the first.
    deg_el : float, optional
        A row's elevation step where it differs from the azimuth step (one pass only).
    az0_deg, el0_deg : float
        Where column 0 starts after azimuth -180 and row 0 below elevation +90, degrees
        (one pass only where not 0).
    """
    height, width = grid_shape(deg_per_px, deg_el)
    n = points.shape[0]
    scanner = np.asarray(scanner, dtype=np.float64)
    if not two_pass:
        return _project_one_pass(points, scanner, deg_per_px, progress, intensity, deg_el,
                                 az0_deg, el0_deg)
    if deg_el is not None and deg_el != deg_per_px:
        raise ValueError("separate elevation steps need the one-pass projection")
    if az0_deg or el0_deg:
        raise ValueError("a grid offset needs the one-pass projection")
    npx = height * width
    pixel = np.empty(n, dtype=np.int32)
    count = np.zeros(npx, dtype=np.int64)
    sum_r = np.zeros(npx, dtype=np.float64)
    all_ok = True
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        pix, r, ok = _bin_chunk(points[start:stop], scanner, deg_per_px, height, width)
        pixel[start:stop] = pix
        if ok is not None:
            all_ok = False
            pix, r = pix[ok], r[ok]
        count += np.bincount(pix, minlength=npx)
        sum_r += np.bincount(pix, weights=r, minlength=npx)
        del pix, r
        if progress is not None:
            progress(0.5 * stop / max(n, 1))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, sum_r / np.maximum(count, 1), 0.0)
    del sum_r
    sum_sq = np.zeros(npx, dtype=np.float64)
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        pix = pixel[start:stop].astype(np.int64)
        if all_ok:
            rel = points[start:stop] - scanner
        else:
            ok = pix >= 0
            pix = pix[ok]
            rel = points[start:stop][ok] - scanner
        # Ranges recomputed as in the first version of this function (einsum, not the
        # first pass's sum of squares: the two differ in the last bit).
        d = np.einsum("ij,ij->i", rel, rel)
        del rel
        np.sqrt(d, out=d)
        d -= mean[pix]
        d *= d
        sum_sq += np.bincount(pix, weights=d, minlength=npx)
        del pix, d
        if progress is not None:
            progress(0.5 + 0.5 * stop / max(n, 1))
    variance = np.where(count >= 2, sum_sq / np.maximum(count, 1), 0.0)
    return Projection(
        deg_per_px=deg_per_px, height=height, width=width, pixel=pixel,
        count=count.reshape(height, width).astype(np.int32),
        mean=mean.reshape(height, width), variance=variance.reshape(height, width),
    )


def _project_one_pass(points: NDArray[np.float64], scanner: NDArray[np.float64],
                      deg_per_px: float, progress: Callable[[float], None] | None,
                      intensity: NDArray[np.floating] | None,
                      deg_el: float | None = None, az0_deg: float = 0.0,
                      el0_deg: float = 0.0) -> Projection:
    """:func:`project` with ``two_pass=False``.

    The sums are scattered in place (:func:`glasscore.kernels.scatter_stats`, compiled,
    or ``np.add.at``) into image-sized accumulators that then become the results: a
    bincount per chunk and statistic would allocate, fill and add an image-sized array
    each time, which costs more than the scatter itself. The scatter adds in point
    order, so blocks of ``POINT_BLOCK`` give the sums of one pass.
    """
    if deg_el is not None and deg_el == deg_per_px:
        deg_el = None
    height, width = grid_shape(deg_per_px, deg_el)
    n = points.shape[0]
    npx = height * width
    pixel = np.empty(n, dtype=np.int32)
    count = np.zeros(npx, dtype=np.int32)
    one = np.int32(1)
    sum_r = np.zeros(npx, dtype=np.float64)
    sum_sq = np.zeros(npx, dtype=np.float64)
    sum_i = None if intensity is None else np.zeros(npx, dtype=np.float64)
    for start in range(0, n, POINT_BLOCK):
        stop = min(start + POINT_BLOCK, n)
        pix, r, _ = _bin_chunk(points[start:stop], scanner, deg_per_px, height, width,
                               deg_el, az0_deg, el0_deg)
        pixel[start:stop] = pix
        kernels.scatter_stats(pix, r, None if intensity is None else intensity[start:stop],
                              count, sum_r, sum_sq, sum_i)
        del pix, r
        if progress is not None:
            progress(stop / max(n, 1))
    # In place: the sums become the means (0 where a bin is empty, as its sums are).
    safe = np.maximum(count, one)
    mean = np.divide(sum_r, safe, out=sum_r)
    if sum_i is not None:
        np.divide(sum_i, safe, out=sum_i)
    variance = np.divide(sum_sq, safe, out=sum_sq)
    del safe
    for lo in range(0, npx, 1 << 20):  # E[r²] - E[r]², in blocks: no image-sized temporary
        block = variance[lo:lo + (1 << 20)]
        block -= np.square(mean[lo:lo + (1 << 20)])
        np.maximum(block, 0.0, out=block)
    variance[count < 2] = 0.0
    return Projection(
        deg_per_px=deg_per_px, height=height, width=width, pixel=pixel,
        count=count.reshape(height, width), mean=mean.reshape(height, width),
        variance=variance.reshape(height, width),
        intensity_mean=None if sum_i is None else sum_i.reshape(height, width), deg_el=deg_el,
        az0_deg=az0_deg, el0_deg=el0_deg)
