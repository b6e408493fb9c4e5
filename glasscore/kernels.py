"""Compiled inner loops, with numba where it is installed and numpy where it is not.

A few loops of the detector touch every (point, hypothesis) pair or every point several
times over; numpy then makes an array per step of the arithmetic, and the time goes into
memory traffic. Each such loop is written here once as plain Python over scalars, which
numba compiles (``njit``, cached on disk beside this module: the first run on a machine
compiles for about a second, later processes load the cache in about 0.5 s), and once as
the numpy code it replaces. The numpy version runs where numba cannot be imported (an
embedded Python such as CloudCompare's may lack it) or where ``GLASSCORE_NUMBA=0`` is
set; the tests compare the two on the same inputs.

Both give the same result up to the order of a floating-point sum (a relative 1e-14 on
the office sample's hypothesis weights) and the last bit of a trigonometric function
(numpy's vectorised ``arctan2`` against the C library's, in :func:`direction_pass`);
most kernels give the same bits.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Set to ``0`` to run the numpy versions (for comparison, or where numba misbehaves).
ENV_SWITCH = "GLASSCORE_NUMBA"


def _numba() -> Any:
    """The numba module, or None when it is switched off or cannot be imported."""
    if os.environ.get(ENV_SWITCH, "1").strip() == "0":
        return None
    return _import_numba()


@cache
def _import_numba() -> Any:
    try:
        import numba  # 0.3 s to import: only when a kernel first runs
    except Exception:  # an embedded Python without numba, or a broken install
        return None
    return numba


def compiled() -> bool:
    """Whether the kernels run compiled (numba importable and not switched off)."""
    return _numba() is not None


_compiled: dict[str, Callable[..., Any]] = {}


def _kernel(fn: Callable[..., Any], use_numba: bool | None, /) -> Callable[..., Any] | None:
    """``fn`` compiled, or None for the numpy version (``use_numba`` None: compiled where
    numba is available; True: compiled or an error)."""
    numba = _numba() if use_numba is not False else None
    if numba is None:
        if use_numba:
            raise RuntimeError("numba is not available")
        return None
    if fn.__name__ not in _compiled:
        try:
            jit = numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
        except RuntimeError:  # no writable place for the cache: compile in each process
            jit = numba.njit(cache=False, nogil=True, error_model="numpy")(fn)
        _compiled[fn.__name__] = jit
    return _compiled[fn.__name__]


def _hypothesis_weights_py(xy: Any, nxy: Any, area: Any, ev: Any, n0: Any, n1: Any, cs: Any,
                           tol: float, cos_min: float, out: Any) -> None:
    for j in range(len(ev)):
        i = ev[j]
        nxi, nyi = nxy[i, 0], nxy[i, 1]
        if np.sqrt(nxi * nxi + nyi * nyi) <= cos_min:
            continue  # faces no line: |n . n2| <= |n_xy| for unit n2
        xi, yi, ai = xy[i, 0], xy[i, 1], area[i]
        for h in range(len(cs)):
            d = xi * n0[h] + yi * n1[h] - cs[h]
            f = nxi * n0[h] + nyi * n1[h]
            if abs(d) < tol and abs(f) > cos_min:
                out[h] += ai


#: Points per block of the numpy version: its (points x hypotheses) masks take a few MB
#: a block, where those of all 60,000 evaluation points took ~0.5 GB.
HYPOTHESIS_BLOCK = 4096


def hypothesis_weights(xy: NDArray[np.float64], nxy: NDArray[np.float64],
                       area: NDArray[np.float64], ev: NDArray[np.integer],
                       normals2: NDArray[np.float64], cs: NDArray[np.float64], tol: float,
                       cos_min: float, /, *, use_numba: bool | None = None,
                       ) -> NDArray[np.float64]:
    """For each line ``normals2[h] . p = cs[h]``: the summed ``area`` of the points
    ``xy[ev]`` within ``tol`` of it whose normals ``nxy[ev]`` face it (``|nxy .
    normals2[h]| > cos_min``). A point whose normal's horizontal part is ``cos_min`` long
    or shorter faces no line and is skipped first. ``use_numba`` None: compiled where
    available."""
    kern = _kernel(_hypothesis_weights_py, use_numba)
    if kern is not None:
        out = np.zeros(len(cs))
        col = np.ascontiguousarray
        kern(xy, nxy, area, col(ev, dtype=np.int64), col(normals2[:, 0]), col(normals2[:, 1]),
             col(cs, dtype=np.float64), float(tol), float(cos_min), out)
        return out
    nxy = nxy[ev]
    facing = np.sqrt(nxy[:, 0] * nxy[:, 0] + nxy[:, 1] * nxy[:, 1]) > cos_min
    sel = ev[facing]
    xy, nxy, area = xy[sel], nxy[facing], area[sel]
    weight = np.zeros(len(cs))
    for start in range(0, len(xy), HYPOTHESIS_BLOCK):
        sl = slice(start, start + HYPOTHESIS_BLOCK)
        on = ((np.abs(xy[sl] @ normals2.T - cs) < tol)
              & (np.abs(nxy[sl] @ normals2.T) > cos_min))
        weight += area[sl] @ on
    return weight


def _direction_pass_py(points: Any, sx: float, sy: float, sz: float, stride: int,
                       fine: float, h: int, w: int, bits: Any, coarse: Any,
                       el_out: Any) -> tuple[int, int]:
    distinct = 0
    m = 0
    for i in range(0, points.shape[0], stride):
        x = points[i, 0] - sx
        y = points[i, 1] - sy
        z = points[i, 2] - sz
        r = np.sqrt(x * x + y * y + z * z)
        if not (np.isfinite(r) and r > 0):
            continue
        az = np.degrees(np.arctan2(y, x))
        el = np.degrees(np.arcsin(min(max(z / r, -1.0), 1.0)))
        row = min(max(int((90.0 - el) / fine), 0), h - 1)
        col = min(max(int((az + 180.0) / fine), 0), w - 1)
        key = row * w + col
        byte = key >> 3
        bit = np.uint8(1 << (key & 7))
        if bits[byte] & bit == 0:
            bits[byte] |= bit
            distinct += 1
        crow = min(max(int(90.0 - el), 0), 179)
        ccol = min(max(int(az + 180.0), 0), 359)
        coarse[crow * 360 + ccol] = True
        el_out[m] = el
        m += 1
    return distinct, m


def direction_pass(points: NDArray[np.float64], scanner: NDArray[np.float64], stride: int,
                   fine: float, /, *, use_numba: bool | None = None,
                   ) -> tuple[int, NDArray[np.bool_], NDArray[np.float64]]:
    """Over every ``stride``-th point with a finite, non-zero range from ``scanner``: the
    number of distinct cells of a ``fine``-degree azimuth/elevation grid they fall in,
    the occupied 1-degree cells (180 x 360, flat), and their elevations in degrees."""
    h, w = round(180 / fine), round(360 / fine)
    coarse = np.zeros(180 * 360, dtype=bool)
    kern = _kernel(_direction_pass_py, use_numba)
    if kern is not None:
        bits = np.zeros((h * w + 7) // 8, dtype=np.uint8)
        el = np.empty((points.shape[0] + stride - 1) // stride)
        s = np.asarray(scanner, dtype=np.float64)
        distinct, m = kern(points, float(s[0]), float(s[1]), float(s[2]), int(stride),
                           float(fine), h, w, bits, coarse, el)
        return int(distinct), coarse, el[:m]
    from glasscore.projection import CHUNK

    keys = []
    els = []
    sample = points[::stride]
    for start in range(0, len(sample), CHUNK):
        rel = sample[start:start + CHUNK] - scanner
        x, y, z = rel[:, 0], rel[:, 1], rel[:, 2]
        r = np.sqrt(x * x + y * y + z * z)
        ok = np.isfinite(r) & (r > 0)
        az = np.degrees(np.arctan2(y[ok], x[ok]))
        el_ = np.degrees(np.arcsin(np.clip(z[ok] / r[ok], -1, 1)))
        row = np.clip(((90.0 - el_) / fine).astype(np.int64), 0, h - 1)
        col = np.clip(((az + 180.0) / fine).astype(np.int64), 0, w - 1)
        keys.append(row * w + col)
        crow = np.clip((90.0 - el_).astype(np.int64), 0, 179)
        ccol = np.clip((az + 180.0).astype(np.int64), 0, 359)
        coarse[crow * 360 + ccol] = True
        els.append(el_)
    if not keys:
        return 0, coarse, np.zeros(0)
    k = np.sort(np.concatenate(keys))
    distinct = 1 + int(np.count_nonzero(k[1:] != k[:-1])) if len(k) else 0
    return distinct, coarse, np.concatenate(els)


def _pixel_sums_py(points: Any, pixel: Any, lut: Any, sx: float, sy: float, sz: float,
                   keep: Any, acc: Any) -> None:
    for i in range(points.shape[0]):
        p = pixel[i]
        if p < 0:
            continue
        k = lut[p]
        if k < 0:
            continue
        if keep.shape[0] > 0 and not keep[i]:
            continue
        acc[0, k] += points[i, 0] - sx
        acc[1, k] += points[i, 1] - sy
        acc[2, k] += points[i, 2] - sz
        acc[3, k] += 1.0


def pixel_sums(points: NDArray[np.float64], pixel: NDArray[np.integer],
               lut: NDArray[np.int64], scanner: NDArray[np.float64], n_slots: int, /, *,
               keep: NDArray[np.bool_] | None = None,
               use_numba: bool | None = None) -> NDArray[np.float64]:
    """(4, ``n_slots``): the summed x, y, z relative to ``scanner`` and the count of the
    points whose bin ``pixel`` maps to a slot ``lut[pixel] >= 0`` (``lut`` has a spare
    last entry of -1 for pixel -1), of those in ``keep`` (N,) where it is given. Points
    in chunks of ``CHUNK`` for the numpy version."""
    acc = np.zeros((4, n_slots))
    kern = _kernel(_pixel_sums_py, use_numba)
    s = np.asarray(scanner, dtype=np.float64)
    kp = np.zeros(0, dtype=bool) if keep is None else np.ascontiguousarray(keep, dtype=bool)
    if kern is not None:
        kern(points, pixel, lut, float(s[0]), float(s[1]), float(s[2]), kp, acc)
        return acc
    from glasscore.projection import CHUNK

    for start in range(0, len(points), CHUNK):
        ids = lut[pixel[start:start + CHUNK]]
        ok = ids >= 0
        if not ok.any():
            continue
        if keep is not None:
            ok &= kp[start:start + CHUNK]
        block = points[start:start + CHUNK][ok]
        ids = ids[ok]
        acc[3] += np.bincount(ids, minlength=n_slots)
        for k in range(3):
            acc[k] += np.bincount(ids, weights=block[:, k] - scanner[k], minlength=n_slots)
    return acc


#: A neighbour whose range differs from the bin's by this share of it or more lies
#: across a depth jump: an edge, not the bin's surface (:func:`ring_normals`, and the
#: rows' normals of :func:`glasscore.physics.walls.sample_surfaces`).
DEPTH_JUMP_SHARE = 0.1


def _ring_normals_py(acc: Any, lut: Any, pixels: Any, h: int, w: int, kr: int, kc: int,
                     out: Any) -> None:
    cen = np.empty((5, 3))
    for k in range(len(pixels)):
        row, col = pixels[k] // w, pixels[k] % w
        if row < kr or row >= h - kr:
            continue
        ring = (row * w + col, row * w + (col + kc) % w, row * w + (col - kc) % w,
                (row + kr) * w + col, (row - kr) * w + col)
        ok = True
        for j in range(5):
            s = lut[ring[j]]
            c = acc[3, s]
            if c <= 0:
                ok = False
                break
            for a in range(3):
                cen[j, a] = acc[a, s] / c
        if not ok:
            continue
        r0 = np.sqrt(cen[0, 0] ** 2 + cen[0, 1] ** 2 + cen[0, 2] ** 2)
        for j in range(1, 5):
            rj = np.sqrt(cen[j, 0] ** 2 + cen[j, 1] ** 2 + cen[j, 2] ** 2)
            if not abs(rj - r0) < DEPTH_JUMP_SHARE * r0:
                ok = False
        if not ok:
            continue
        ax, ay, az = cen[1, 0] - cen[2, 0], cen[1, 1] - cen[2, 1], cen[1, 2] - cen[2, 2]
        bx, by, bz = cen[3, 0] - cen[4, 0], cen[3, 1] - cen[4, 1], cen[3, 2] - cen[4, 2]
        nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        if norm > 0:
            out[k, 0], out[k, 1], out[k, 2] = nx / norm, ny / norm, nz / norm


def neighbour_pixels(pixels: NDArray[np.int64], h: int, w: int, kr: int = 1, kc: int = 1, /,
                     ) -> list[NDArray[np.int64]]:
    """The flat pixels (here, right, left, down, up) ``kc`` columns and ``kr`` rows away
    from each of ``pixels``, azimuth wrapping around, rows clipped to the grid."""
    row, col = np.divmod(np.asarray(pixels, dtype=np.int64), w)
    r_up, r_dn = np.clip(row - kr, 0, h - 1), np.clip(row + kr, 0, h - 1)
    c_l, c_r = np.mod(col - kc, w), np.mod(col + kc, w)
    return [row * w + col, row * w + c_r, row * w + c_l, r_dn * w + col, r_up * w + col]


def ring_normals(acc: NDArray[np.float64], lut: NDArray[np.int64],
                 pixels: NDArray[np.int64], h: int, w: int, kr: int = 1, kc: int = 1, /, *,
                 use_numba: bool | None = None) -> NDArray[np.float32]:
    """Unit normals (K, 3), float32, at the flat ``pixels`` of an ``h`` x ``w`` grid, from
    the centroids (``acc``, :func:`pixel_sums`, slots by ``lut``) of the neighbours
    ``kc`` columns and ``kr`` rows away: ``(right - left) x (down - up)``, azimuth
    wrapping around. Zero within ``kr`` rows of the grid's top and bottom, where a
    neighbour is empty, or where a neighbour's range differs from the pixel's by
    ``DEPTH_JUMP_SHARE`` or more (a depth jump: an edge, not a surface)."""
    out = np.zeros((len(pixels), 3), dtype=np.float32)
    kern = _kernel(_ring_normals_py, use_numba)
    if kern is not None:
        kern(acc, lut, np.ascontiguousarray(pixels, dtype=np.int64), int(h), int(w), int(kr),
             int(kc), out)
        return out
    row = np.asarray(pixels, dtype=np.int64) // w
    ring = neighbour_pixels(pixels, h, w, kr, kc)
    cnt = acc[3]
    cen = (acc[:3] / np.maximum(cnt, 1)).T
    here, right, left, down, up = (cen[lut[p]] for p in ring)
    good = (row >= kr) & (row < h - kr)
    for p in ring:
        good &= cnt[lut[p]] > 0
    rng_ = np.linalg.norm(here, axis=1)
    for nb in (right, left, down, up):
        good &= np.abs(np.linalg.norm(nb, axis=1) - rng_) < DEPTH_JUMP_SHARE * rng_
    n = np.cross(right - left, down - up)
    norm = np.linalg.norm(n, axis=1)
    good &= norm > 0
    out[good] = (n[good] / norm[good, None]).astype(np.float32)
    return out


def _scatter_stats_py(pix: Any, r: Any, inten: Any, count: Any, sum_r: Any, sum_sq: Any,
                      sum_i: Any, with_i: bool) -> None:
    for j in range(len(pix)):
        p = pix[j]
        if p < 0:
            continue
        rj = r[j]
        count[p] += 1
        sum_r[p] += rj
        sum_sq[p] += rj * rj
        if with_i:
            sum_i[p] += np.float64(inten[j])


def scatter_stats(pix: NDArray[np.int64], r: NDArray[np.float64],
                  inten: NDArray[np.floating] | None, count: NDArray[np.int32],
                  sum_r: NDArray[np.float64], sum_sq: NDArray[np.float64],
                  sum_i: NDArray[np.float64] | None, /, *,
                  use_numba: bool | None = None) -> None:
    """Add each point's count, range, squared range and intensity (where given) to its
    bin ``pix`` (skipped where -1), in point order, in place."""
    kern = _kernel(_scatter_stats_py, use_numba)
    with_i = inten is not None and sum_i is not None
    if kern is not None:
        dummy = np.zeros(1)
        kern(pix, r, inten if with_i else dummy, count, sum_r, sum_sq,
             sum_i if with_i else dummy, with_i)
        return
    ok = pix >= 0
    if not ok.all():
        pix, r = pix[ok], r[ok]
        if with_i and inten is not None:
            inten = inten[ok]
    np.add.at(count, pix, np.int32(1))
    np.add.at(sum_r, pix, r)
    np.add.at(sum_sq, pix, r * r)
    if with_i and inten is not None and sum_i is not None:
        np.add.at(sum_i, pix, np.asarray(inten, dtype=np.float64))


def _wall_classes_py(points: Any, pixel: Any, pix_wall: Any, redo: Any, use_redo: bool,
                     nx: Any, ny: Any, cs: Any, sx: float, sy: float, sz: float,
                     behind_m: float, front_m: float, inten: Any, dim_below: float,
                     with_dim: bool, cls: Any, dim_on: Any) -> None:
    for i in range(points.shape[0]):
        p = pixel[i]
        if use_redo:
            if not redo[p if p >= 0 else len(redo) - 1]:
                continue
            cls[i] = -1
            if with_dim:
                dim_on[i] = False
        if p < 0:
            continue
        k = pix_wall[p]
        if k < 0:
            continue
        dx = points[i, 0] - sx
        dy = points[i, 1] - sy
        dz = points[i, 2] - sz
        r = np.sqrt(dx * dx + dy * dy + dz * dz)
        dot = nx[k] * dx + ny[k] * dy
        dr = r * (1.0 - cs[k] / dot)
        c = 0  # ON
        if dr > behind_m:
            c = 1  # BEHIND
        if dr < -front_m:
            c = 2  # FRONT
        cls[i] = c
        if with_dim:
            cos_inc = abs(dot) / r
            dim_on[i] = c == 0 and np.float64(inten[i]) < dim_below * cos_inc


def wall_classes(points: NDArray[np.float64], pixel: NDArray[np.integer],
                 pix_wall: NDArray[np.integer], redo: NDArray[np.bool_] | None,
                 normals: NDArray[np.float64], cs: NDArray[np.float64],
                 scanner: NDArray[np.float64], behind_m: float, front_m: float,
                 intensity: NDArray[np.floating] | None, dim_below: float | None,
                 cls: NDArray[np.int8], dim_on: NDArray[np.bool_] | None, /) -> bool:
    """The compiled per-point pass of :func:`glasscore.physics.rays.classify`, in place:
    the class of each point against its pixel's wall (0 on, 1 behind, 2 in front; -1
    without a wall), and whether an on-point is dim. With ``redo`` (H * W + 1, a last
    False slot for pixel -1) only the points of pixels marked there are done again.
    False (nothing done) where numba is not available: the caller runs its numpy code."""
    kern = _kernel(_wall_classes_py, None)
    if kern is None:
        return False
    s = np.asarray(scanner, dtype=np.float64)
    with_dim = intensity is not None and dim_below is not None and dim_on is not None
    dummy_b = np.zeros(1, dtype=np.bool_)
    kern(points, pixel, pix_wall, redo if redo is not None else dummy_b, redo is not None,
         np.ascontiguousarray(normals[:, 0]) if len(normals) else np.zeros(1),
         np.ascontiguousarray(normals[:, 1]) if len(normals) else np.zeros(1),
         cs if len(cs) else np.zeros(1), float(s[0]), float(s[1]), float(s[2]),
         float(behind_m), float(front_m), intensity if with_dim else np.zeros(1, np.float32),
         float(dim_below) if dim_below is not None else 0.0, with_dim, cls,
         dim_on if with_dim and dim_on is not None else dummy_b)
    return True


def _class_counts_py(pixel: Any, cls: Any, dim_on: Any, with_dim: bool, n_behind: Any,
                     n_front: Any, n_dim: Any) -> None:
    for i in range(len(pixel)):
        p = pixel[i]
        if p < 0:
            continue
        c = cls[i]
        if c == 1:
            n_behind[p] += 1
        elif c == 2:
            n_front[p] += 1
        if with_dim and dim_on[i]:
            n_dim[p] += 1


def class_counts(pixel: NDArray[np.int32], cls: NDArray[np.int8],
                 dim_on: NDArray[np.bool_] | None, npx: int, /,
                 ) -> tuple[NDArray[np.int32], NDArray[np.int32], NDArray[np.int32]] | None:
    """Per pixel, in one pass: the points of class 1 (behind), of class 2 (in front), and
    those marked in ``dim_on`` (zeros without it); int32. None where numba is not
    available: the caller counts with numpy."""
    kern = _kernel(_class_counts_py, None)
    if kern is None:
        return None
    out = (np.zeros(npx, dtype=np.int32), np.zeros(npx, dtype=np.int32),
           np.zeros(npx if dim_on is not None else 1, dtype=np.int32))
    kern(pixel, cls, dim_on if dim_on is not None else np.zeros(1, dtype=np.bool_),
         dim_on is not None, *out)
    return out


def _scale_into_py(xr: Any, yr: Any, zr: Any, sx: float, sy: float, sz: float, ox: float,
                   oy: float, oz: float, out: Any) -> None:
    for i in range(len(xr)):
        out[i, 0] = xr[i] * sx + ox
        out[i, 1] = yr[i] * sy + oy
        out[i, 2] = zr[i] * sz + oz


def scale_into(raw: tuple[NDArray[np.integer], NDArray[np.integer], NDArray[np.integer]],
               scales: NDArray[np.float64], offsets: NDArray[np.float64],
               out: NDArray[np.float64], /) -> None:
    """``out[:, k] = raw[k] * scales[k] + offsets[k]``: LAS integer coordinates to metres,
    the arithmetic of laspy's scaled views, written row by row into ``out`` (K, 3)."""
    kern = _kernel(_scale_into_py, None)
    if kern is not None:
        kern(raw[0], raw[1], raw[2], float(scales[0]), float(scales[1]), float(scales[2]),
             float(offsets[0]), float(offsets[1]), float(offsets[2]), out)
        return
    for k in range(3):
        out[:, k] = raw[k] * scales[k] + offsets[k]


def _finite_bounds_py(points: Any, lo: Any, hi: Any) -> None:
    for i in range(points.shape[0]):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
            continue
        lo[0] = min(lo[0], x)
        lo[1] = min(lo[1], y)
        lo[2] = min(lo[2], z)
        hi[0] = max(hi[0], x)
        hi[1] = max(hi[1], y)
        hi[2] = max(hi[2], z)


def finite_bounds(points: NDArray[np.float64], /,
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """(min, max) over the rows with three finite coordinates, in one compiled pass
    (``inf`` and ``-inf`` where no row is finite); None where numba is not available
    (the caller uses numpy)."""
    kern = _kernel(_finite_bounds_py, None)
    if kern is None:
        return None
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    kern(points, lo, hi)
    return lo, hi


def _pixel_classes_py(pix_wall: Any, n_all: Any, n_behind: Any, n_front: Any, n_dim: Any,
                      with_dim: bool, first: Any, with_first: bool, covered: Any, w: int,
                      nx: Any, ny: Any, cos_az: Any, sin_az: Any, cos_el: Any,
                      grazing_cos: float, near_cos: float, through_fraction: float,
                      through: Any, front: Any, on_px: Any, near: Any) -> None:
    for p in range(len(pix_wall)):
        k = pix_wall[p]
        if k < 0:
            continue
        row, col = p // w, p % w
        cos_inc = abs(nx[k] * cos_az[col] + ny[k] * sin_az[col]) * cos_el[row]
        nn = cos_inc >= near_cos
        near[p] = nn
        na = n_all[p]
        passed = n_behind[p]
        if with_dim and n_behind[p] > 0:
            passed += n_dim[p]
        rays = na
        if with_first and nn and first[p] > 0:
            rays = first[p]
            passed = min(passed, rays)
        empty = na == 0 and covered[p] and cos_inc >= grazing_cos
        thr = (na > 0 and passed > through_fraction * rays) or empty
        through[p] = thr
        fr = na > 0 and n_front[p] > 0.5 * na and not thr
        front[p] = fr
        on_px[p] = na > 0 and not thr and not fr


def pixel_classes(pix_wall: NDArray[np.integer], n_all: NDArray[np.int32],
                  n_behind: NDArray[np.int32], n_front: NDArray[np.int32],
                  n_dim: NDArray[np.int32] | None, first_returns: NDArray[np.int32] | None,
                  covered: NDArray[np.bool_], width: int, normals: NDArray[np.float64],
                  angles: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
                  grazing_cos: float, near_cos: float, through_fraction: float, /,
                  ) -> tuple[NDArray[np.bool_], ...] | None:
    """The compiled per-pixel end of :func:`glasscore.physics.rays.classify`: (through,
    front, on, near normal) for every pixel, from its wall, its counts and its centre
    ray's cosine of incidence (``angles``: cos azimuth per column, sin azimuth per
    column, cos elevation per row). None where numba is not available."""
    kern = _kernel(_pixel_classes_py, None)
    if kern is None:
        return None
    npx = len(pix_wall)
    out = tuple(np.zeros(npx, dtype=bool) for _ in range(4))
    zero = np.zeros(1, dtype=np.int32)
    kern(pix_wall, n_all, n_behind, n_front, n_dim if n_dim is not None else zero,
         n_dim is not None, first_returns if first_returns is not None else zero,
         first_returns is not None, covered, int(width),
         np.ascontiguousarray(normals[:, 0]) if len(normals) else np.zeros(1),
         np.ascontiguousarray(normals[:, 1]) if len(normals) else np.zeros(1),
         *angles, float(grazing_cos), float(near_cos), float(through_fraction), *out)
    return out
