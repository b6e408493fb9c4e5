"""Simulate a laser scan of a scene, in memory or streamed to LAS/LAZ.

The scan pattern is a TLS grid (:class:`~.raycast.RayGrid`, ``step_deg``) or a
multi-ring spinning lidar (:class:`~.raycast.RingGrid`, e.g. ``pattern="ring64"``); the
physics is the legacy model or the optical model (:mod:`.physics`). The scan is produced
band by band (one band = one row of culling tiles, all azimuths), so memory stays
bounded whatever the angular step: a 0.036-degree scan (about 42 M rays) holds one band
of ~1 M rays at a time. Randomness comes from ``numpy.random.default_rng([seed, 1,
band])``: the same seed, pattern and physics give the same scan, bit for bit.

With the optical model a ray can give several points (LAS ``return_number`` /
``number_of_returns``, 1 = nearest); the legacy model gives at most one point per ray
and writes those LAS fields as 0, as it always did.
"""

from __future__ import annotations

import enum
import logging
import math
import os
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import OutputError, ParameterError

from .model import Scene
from .physics import (
    GLASS,
    MIRROR,
    OPAQUE,
    PhysicsParams,
    fresnel_pane,
    pane_glint_probability,
    resolve_physics,
)
from .raycast import (
    Geometry,
    RayGrid,
    RingGrid,
    ScanPattern,
    Tracer,
    compile_scene,
    reflect,
    scan_pattern,
)

log = logging.getLogger(__name__)

Progress = Callable[[str, float], None]

#: LAS coordinate scale (metres per unit) used for scans and truth clouds.
LAS_SCALE = 0.001


class ReturnKind(enum.IntEnum):
    """Why a point exists: not in the scan file; the scene folder writes it to
    ``truth/points.npz`` (see :mod:`.folder`)."""

    DIRECT = 0          #: opaque surface seen directly
    THROUGH_GLASS = 1   #: opaque surface seen through one or more panes
    PANE = 2            #: return from the pane itself
    REFLECTED = 3       #: ghost: the ray was reflected by glass or a mirror
    MIXED = 4           #: mixed pixel between two depths


@dataclass(frozen=True)
class ScanChunk:
    """Points of one band of the ray grid (or a whole scan, concatenated).

    Attributes
    ----------
    points : ndarray of shape (K, 3), float64
        World coordinates, metres.
    intensity : ndarray of shape (K,), float32
        0..1.
    kind : ndarray of shape (K,), int8
        :class:`ReturnKind`.
    surface : ndarray of shape (K,), int32
        Index of the compiled rectangle the point was measured on (see
        :func:`~.raycast.compile_scene`).
    pane : ndarray of shape (K,), int32
        First pane (index into ``scene.panes``) the ray met, -1 if none.
    bounces : ndarray of shape (K,), int8
        Number of specular reflections on the way.
    interactions : ndarray of shape (K,), int8
        Number of pane/mirror interactions (passes and reflections).
    row, col : ndarray of shape (K,), int32
        Ray grid indices.
    return_number, number_of_returns : ndarray of shape (K,), int8
        The point's return along its ray (1 = nearest) and the ray's recorded returns
        (the legacy model: 1 and 1).
    """

    points: NDArray[np.float64]
    intensity: NDArray[np.float32]
    kind: NDArray[np.int8]
    surface: NDArray[np.int32]
    pane: NDArray[np.int32]
    bounces: NDArray[np.int8]
    interactions: NDArray[np.int8]
    row: NDArray[np.int32]
    col: NDArray[np.int32]
    return_number: NDArray[np.int8]
    number_of_returns: NDArray[np.int8]

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @staticmethod
    def concatenate(chunks: list[ScanChunk]) -> ScanChunk:
        if not chunks:
            z = np.zeros(0)
            return ScanChunk(np.zeros((0, 3)), z.astype(np.float32), z.astype(np.int8),
                             z.astype(np.int32), z.astype(np.int32), z.astype(np.int8),
                             z.astype(np.int8), z.astype(np.int32), z.astype(np.int32),
                             z.astype(np.int8), z.astype(np.int8))
        return ScanChunk(*(np.concatenate([getattr(c, f) for c in chunks])
                           for f in ScanChunk.__dataclass_fields__))

    def take(self, index: NDArray[np.intp], /) -> ScanChunk:
        """The points at ``index`` (in that order)."""
        return ScanChunk(*(getattr(self, f)[index] for f in ScanChunk.__dataclass_fields__))


def _seed_of(scene: Scene, seed: int | None) -> int:
    if seed is not None:
        return int(seed)
    return int(scene.seed) if scene.seed is not None else 0


def resolve_pattern(pattern: ScanPattern | str | None, step_deg: float | None,
                    physics: PhysicsParams) -> ScanPattern:
    """The scan pattern: a grid object, a name (:data:`~.raycast.SCAN_PATTERNS`), or
    None for the TLS grid with ``step_deg`` (the legacy behaviour)."""
    if pattern is None or pattern == "tls":
        if step_deg is None:
            raise ParameterError("give step_deg (the TLS angular step) or a ring pattern")
        return RayGrid(step_deg, physics.min_elevation_deg)
    if isinstance(pattern, str):
        return scan_pattern(pattern, step_deg=step_deg,
                            min_elevation_deg=physics.min_elevation_deg)
    if not isinstance(pattern, RayGrid | RingGrid):
        raise ParameterError(f"pattern must be a RayGrid, a RingGrid or a name, got {pattern!r}")
    return pattern


def iter_scan_chunks(scene: Scene, /, *, step_deg: float | None = None,
                     physics: PhysicsParams | str | None = None,
                     seed: int | None = None, progress: Progress | None = None,
                     pattern: ScanPattern | str | None = None) -> Iterator[ScanChunk]:
    """Simulate a scan band by band.

    Parameters
    ----------
    scene : Scene
    step_deg : float, optional
        Angular step of the TLS ray grid in degrees (0.2 for tests, 0.036 = Leica
        RTC360); with ``pattern="ring64"`` the azimuth step (default 0.6).
    physics : PhysicsParams or str, optional
        A model or a preset name (``legacy``, ``real-glass-64``); default legacy.
    seed : int, optional
        Seed of the noise and glass draws; defaults to ``scene.seed`` (or 0).
    progress : callable(stage, fraction), optional
        Called with ``("trace", f)`` after every band; it may raise
        :class:`glasscore.errors.Cancelled`.
    pattern : RayGrid, RingGrid or str, optional
        The scan pattern (``"tls"``, ``"ring64"``, or a grid); default the TLS grid
        with ``step_deg`` and ``physics.min_elevation_deg``.

    Yields
    ------
    ScanChunk
        One band's points (world coordinates).
    """
    phys = resolve_physics(physics)
    grid = resolve_pattern(pattern, step_deg, phys)
    geom = compile_scene(scene)
    tracer = Tracer(geom, grid)
    base_seed = _seed_of(scene, seed)
    ts = grid.tile_shape[0]
    n_bands = -(-grid.n_rows // ts)
    log.debug("simulating %s: %d x %d rays, %d rectangles, %d bands", scene.name,
              grid.n_rows, grid.n_cols, geom.size, n_bands)
    simulate = _simulate_rays if phys.model == "legacy" else _simulate_rays_optical
    for band in range(n_bands):
        rng = np.random.default_rng([base_seed, 1, band])
        r0, r1 = band * ts, min(grid.n_rows, (band + 1) * ts)
        rows, cols = np.meshgrid(np.arange(r0, r1), np.arange(grid.n_cols), indexing="ij")
        chunk = simulate(scene, geom, tracer, grid, phys, rng, rows.ravel(), cols.ravel(),
                         shape=(r1 - r0, grid.n_cols))
        chunk = _export_effects(chunk, phys, rng)
        if progress is not None:
            progress("trace", (band + 1) / n_bands)
        yield chunk


def simulate_scan(scene: Scene, /, *, step_deg: float | None = None,
                  physics: PhysicsParams | str | None = None,
                  seed: int | None = None, progress: Progress | None = None,
                  pattern: ScanPattern | str | None = None) -> ScanChunk:
    """Simulate a whole scan in memory (fine up to a few million points).

    See :func:`iter_scan_chunks` for the parameters.

    Examples
    --------
    >>> from glasscore.evaluation.simulate.scenes import build_scene
    >>> scan = simulate_scan(build_scene("office", seed=1), step_deg=2.0)
    >>> scan.points.shape[1], len(scan) > 1000
    (3, True)
    >>> ring = simulate_scan(build_scene("glass_corridor"), pattern="ring64",
    ...                      physics="real-glass-64")
    >>> int(ring.number_of_returns.max())
    2
    """
    return ScanChunk.concatenate(list(iter_scan_chunks(
        scene, step_deg=step_deg, physics=physics, seed=seed, progress=progress,
        pattern=pattern)))


def _export_effects(chunk: ScanChunk, phys: PhysicsParams,
                    rng: np.random.Generator) -> ScanChunk:
    """Duplicated points and missing intensity (both models; off by default)."""
    if phys.duplicate_fraction > 0 and len(chunk):
        dup = rng.random(len(chunk)) < phys.duplicate_fraction
        chunk = chunk.take(np.repeat(np.arange(len(chunk)), 1 + dup.astype(np.intp)))
    if not phys.export_intensity:
        chunk = replace(chunk, intensity=np.zeros(len(chunk), dtype=np.float32))
    return chunk


def _simulate_rays(scene: Scene, geom: Geometry, tracer: Tracer, grid: ScanPattern,
                   phys: PhysicsParams, rng: np.random.Generator, rows: NDArray[np.intp],
                   cols: NDArray[np.intp], *, shape: tuple[int, int]) -> ScanChunk:
    k = rows.size
    d0 = grid.directions(rows, cols)
    # final per-ray results
    rng_out = np.full(k, np.nan)
    inten = np.zeros(k)
    kind = np.full(k, -1, dtype=np.int8)
    surf = np.full(k, -1, dtype=np.int32)
    # per-ray state
    on_line = np.ones(k, dtype=bool)
    line_t = np.zeros(k)
    exclude = np.full(k, -1, dtype=np.intp)
    origin = np.zeros((k, 3))
    cur_d = d0.copy()
    path = np.zeros(k)
    gain = np.ones(k)
    pane_first = np.full(k, -1, dtype=np.int32)
    bounces = np.zeros(k, dtype=np.int8)
    inter = np.zeros(k, dtype=np.int8)
    max_inc = phys.glass_return_max_incidence_deg

    active = np.arange(k)
    for step in range(phys.max_interactions + 1):
        if active.size == 0:
            break
        ol = on_line[active]
        a_on, a_off = active[ol], active[~ol]
        idx, tot, hit, alive = _trace_step(
            tracer, phys, rows[a_on], cols[a_on], d0[a_on], line_t[a_on], exclude[a_on],
            origin[a_off], cur_d[a_off], exclude[a_off], path[a_off])
        ids = np.concatenate([a_on, a_off])[alive]
        optic = geom.optic[idx]
        cosi = np.abs(np.einsum("ij,ij->i", cur_d[ids], geom.normal[idx]))

        # opaque: a point
        m = optic == OPAQUE
        r = ids[m]
        rng_out[r] = tot[m]
        inten[r] = geom.reflectivity[idx[m]] * cosi[m] * gain[r]
        kind[r] = np.where(bounces[r] > 0, ReturnKind.REFLECTED,
                           np.where(inter[r] > 0, ReturnKind.THROUGH_GLASS, ReturnKind.DIRECT))
        surf[r] = idx[m]
        if step == phys.max_interactions:
            break  # rays still bouncing are lost

        # glass: draw an outcome per ray
        g = optic == GLASS
        gi, gidx, gtot, ghit, gcos = ids[g], idx[g], tot[g], hit[g], cosi[g]
        inc_deg = np.degrees(np.arccos(np.clip(gcos, 0.0, 1.0)))
        p_ret = phys.glass_return_p * np.clip(1.0 - inc_deg / max_inc, 0.0, 1.0)
        u = rng.random(gi.size)
        ret = u < p_ret
        refl = ~ret & (u < p_ret + phys.glass_reflect_p)
        absorbed = ~ret & ~refl & (u < p_ret + phys.glass_reflect_p + phys.glass_absorb_p)
        passes = ~ret & ~refl & ~absorbed
        first = pane_first[gi] < 0
        pane_first[gi[first]] = geom.pane[gidx[first]]
        # pane return
        r = gi[ret]
        rng_out[r] = gtot[ret]
        inten[r] = phys.glass_return_reflectivity * gcos[ret] * gain[r]
        kind[r] = ReturnKind.PANE
        surf[r] = gidx[ret]
        # pass-through: continue along the same line (or the same reflected ray)
        r = gi[passes]
        inter[r] += 1
        gain[r] *= phys.glass_transmit_gain
        exclude[r] = gidx[passes]
        ol_p = on_line[r]
        line_t[r[ol_p]] = gtot[passes][ol_p]
        off = r[~ol_p]
        origin[off] = ghit[passes][~ol_p]
        path[off] = gtot[passes][~ol_p]
        # specular reflection off glass, and mirrors (always)
        mi = optic == MIRROR
        first_m = pane_first[ids[mi]] < 0
        pane_first[ids[mi][first_m]] = geom.pane[idx[mi][first_m]]
        r = np.concatenate([gi[refl], ids[mi]])
        ridx = np.concatenate([gidx[refl], idx[mi]])
        rtot = np.concatenate([gtot[refl], tot[mi]])
        rhit = np.concatenate([ghit[refl], hit[mi]])
        rgain = np.concatenate([np.full(int(refl.sum()), phys.glass_reflect_gain),
                                np.full(int(mi.sum()), phys.mirror_reflect_gain)])
        cur_d[r] = reflect(cur_d[r], geom.normal[ridx])
        origin[r] = rhit
        path[r] = rtot
        exclude[r] = ridx
        on_line[r] = False
        bounces[r] += 1
        inter[r] += 1
        gain[r] *= rgain
        active = np.sort(np.concatenate([gi[passes], r]))

    valid = np.isfinite(rng_out)
    if phys.mixed_pixel_p > 0:
        _mixed_pixels(rng_out, inten, kind, valid, shape, phys, rng)
    noise_sd = phys.range_noise_base_m + phys.range_noise_per_m * np.where(valid, rng_out, 0.0)
    ranges = rng_out + rng.standard_normal(k) * noise_sd
    valid &= ranges >= phys.min_range_m
    sel = np.flatnonzero(valid)
    local = d0[sel] * ranges[sel, None] + np.asarray(scene.scanner)
    i = inten[sel]
    if phys.intensity_noise > 0:
        i = i * (1.0 + phys.intensity_noise * rng.standard_normal(sel.size))
    return ScanChunk(
        points=scene.to_world(local),
        intensity=np.clip(i, 0.0, 1.0).astype(np.float32),
        kind=kind[sel], surface=surf[sel], pane=pane_first[sel], bounces=bounces[sel],
        interactions=inter[sel], row=rows[sel].astype(np.int32), col=cols[sel].astype(np.int32),
        return_number=np.ones(sel.size, dtype=np.int8),
        number_of_returns=np.ones(sel.size, dtype=np.int8))


def _mixed_pixels(rng_out: NDArray[np.float64], inten: NDArray[np.float64],
                  kind: NDArray[np.int8], valid: NDArray[np.bool_], shape: tuple[int, int],
                  phys: PhysicsParams, rng: np.random.Generator) -> None:
    """Blend some rays at depth edges with their azimuth neighbour (in place)."""
    r2 = rng_out.reshape(shape)
    nb = np.roll(r2, -1, axis=1).ravel()
    nb_i = np.roll(inten.reshape(shape), -1, axis=1).ravel()
    with np.errstate(invalid="ignore"):
        edge = valid & np.isfinite(nb) & (np.abs(nb - rng_out) > phys.mixed_pixel_min_jump_m)
    u = rng.random(rng_out.size)
    f = rng.uniform(0.2, 0.8, rng_out.size)
    m = edge & (u < phys.mixed_pixel_p)
    rng_out[m] = rng_out[m] + f[m] * (nb[m] - rng_out[m])
    inten[m] = (1 - f[m]) * inten[m] + f[m] * nb_i[m]
    kind[m] = ReturnKind.MIXED


# -- the optical model -----------------------------------------------------------------

@dataclass
class _Echoes:
    """Echo candidates of a band (before detection), one row per echo."""

    ray: list[NDArray[np.intp]]
    rng: list[NDArray[np.float64]]
    amp: list[NDArray[np.float64]]
    kind: list[NDArray[np.int8]]
    surf: list[NDArray[np.int32]]
    pane: list[NDArray[np.int32]]
    bounces: list[NDArray[np.int8]]
    inter: list[NDArray[np.int8]]

    @classmethod
    def empty(cls) -> _Echoes:
        return cls([], [], [], [], [], [], [], [])

    def add(self, ray: NDArray[np.intp], rng: NDArray[np.float64], amp: NDArray[np.float64],
            kind: NDArray[np.int8] | int, surf: NDArray[np.intp], pane: NDArray[np.int32],
            bounces: NDArray[np.int8], inter: NDArray[np.int8]) -> None:
        n = ray.size
        if n == 0:
            return
        self.ray.append(ray)
        self.rng.append(rng)
        self.amp.append(amp)
        self.kind.append(np.broadcast_to(np.asarray(kind, dtype=np.int8), (n,)).copy())
        self.surf.append(surf.astype(np.int32))
        self.pane.append(pane.astype(np.int32))
        self.bounces.append(bounces.astype(np.int8))
        self.inter.append(inter.astype(np.int8))

    def arrays(self) -> dict[str, NDArray[Any]]:
        names = ("ray", "rng", "amp", "kind", "surf", "pane", "bounces", "inter")
        dtypes = (np.intp, np.float64, np.float64, np.int8, np.int32, np.int32, np.int8,
                  np.int8)
        return {n: (np.concatenate(getattr(self, n)) if getattr(self, n)
                    else np.zeros(0, dtype=t)) for n, t in zip(names, dtypes, strict=True)}


def detection_power(phys: PhysicsParams) -> float:
    """Smallest received power (apparent reflectivity / range², 1/m²) the optical model
    detects: a ``detection_reflectivity`` target at ``detection_range_m``."""
    return phys.detection_reflectivity / phys.detection_range_m ** 2


def _simulate_rays_optical(scene: Scene, geom: Geometry, tracer: Tracer, grid: ScanPattern,
                           phys: PhysicsParams, rng: np.random.Generator,
                           rows: NDArray[np.intp], cols: NDArray[np.intp], *,
                           shape: tuple[int, int]) -> ScanChunk:
    """Split every ray at every pane, collect echoes, detect them, keep some as returns.

    See "The optical model" in :mod:`.physics`.
    """
    k = rows.size
    d0 = grid.directions(rows, cols)
    echoes = _Echoes.empty()
    # beams: every ray starts as one beam from the scanner along its own line
    b_ray = np.arange(k)
    b_origin = np.zeros((k, 3))
    b_dir = d0.copy()
    b_path = np.zeros(k)
    b_online = np.ones(k, dtype=bool)
    b_linet = np.zeros(k)
    b_excl = np.full(k, -1, dtype=np.intp)
    b_factor = np.ones(k)
    b_pane = np.full(k, -1, dtype=np.int32)
    b_bounce = np.zeros(k, dtype=np.int8)
    b_inter = np.zeros(k, dtype=np.int8)
    # a beam whose best possible echo (reflectivity 1 at normal incidence) stays this far
    # below the threshold is not followed: exp(-5 sigma) is a 3e-7 chance of detection
    margin = math.exp(-5.0 * phys.echo_fluctuation)
    p_min = detection_power(phys)

    for step in range(phys.max_interactions + 1):
        if b_ray.size == 0:
            break
        on = np.flatnonzero(b_online)
        off = np.flatnonzero(~b_online)
        r_on = b_ray[on]
        idx, tot, hit, alive = _trace_step(
            tracer, phys, rows[r_on], cols[r_on], d0[r_on], b_linet[on], b_excl[on],
            b_origin[off], b_dir[off], b_excl[off], b_path[off])
        bi = np.concatenate([on, off])[alive]
        optic = geom.optic[idx]
        cosi = np.abs(np.einsum("ij,ij->i", b_dir[bi], geom.normal[idx]))

        # opaque: an echo
        m = optic == OPAQUE
        b = bi[m]
        kind = np.where(b_bounce[b] > 0, ReturnKind.REFLECTED,
                        np.where(b_inter[b] > 0, ReturnKind.THROUGH_GLASS, ReturnKind.DIRECT))
        echoes.add(b_ray[b], tot[m], geom.reflectivity[idx[m]] * cosi[m] * b_factor[b],
                   kind.astype(np.int8), idx[m], b_pane[b], b_bounce[b], b_inter[b])
        if step == phys.max_interactions:
            break  # beams still bouncing are lost

        g = optic == GLASS
        gb, gidx, gtot, ghit, gcos = bi[g], idx[g], tot[g], hit[g], cosi[g]
        gpane = np.where(b_pane[gb] >= 0, b_pane[gb], geom.pane[gidx]).astype(np.int32)
        if phys.pane_return and gb.size:
            glint = rng.random(gb.size) < pane_glint_probability(phys, gcos)
            sel = gb[glint]
            echoes.add(b_ray[sel], gtot[glint], phys.pane_return_reflectivity * b_factor[sel],
                       int(ReturnKind.PANE),
                       gidx[glint], geom.pane[gidx[glint]].astype(np.int32), b_bounce[sel],
                       b_inter[sel])
        refl_f, trans_f = fresnel_pane(gcos, phys.glass_refractive_index,
                                       phys.glass_transmittance, angular=phys.glass_fresnel)
        mi = optic == MIRROR
        mb, midx, mtot, mhit = bi[mi], idx[mi], tot[mi], hit[mi]
        mpane = np.where(b_pane[mb] >= 0, b_pane[mb], geom.pane[midx]).astype(np.int32)

        # children: transmitted beams (same line or same reflected ray), reflected beams
        c_parent = np.concatenate([gb, gb, mb])
        c_idx = np.concatenate([gidx, gidx, midx])
        c_tot = np.concatenate([gtot, gtot, mtot])
        c_hit = np.concatenate([ghit, ghit, mhit])
        c_gain = np.concatenate([trans_f, refl_f, np.full(mb.size, phys.mirror_reflect_gain)])
        c_refl = np.concatenate([np.zeros(gb.size, dtype=bool), np.ones(gb.size, dtype=bool),
                                 np.ones(mb.size, dtype=bool)])
        c_pane = np.concatenate([gpane, gpane, mpane])
        c_factor = b_factor[c_parent] * c_gain
        keep = c_factor >= p_min * margin * c_tot * c_tot
        c_parent, c_idx, c_tot, c_hit = c_parent[keep], c_idx[keep], c_tot[keep], c_hit[keep]
        c_refl, c_pane, c_factor = c_refl[keep], c_pane[keep], c_factor[keep]
        new_dir = b_dir[c_parent].copy()
        new_dir[c_refl] = reflect(new_dir[c_refl], geom.normal[c_idx[c_refl]])
        new_online = b_online[c_parent] & ~c_refl
        b_ray = b_ray[c_parent]
        b_origin = c_hit
        b_dir = new_dir
        b_path = c_tot
        b_linet = np.where(new_online, c_tot, 0.0)
        b_online = new_online
        b_excl = c_idx
        b_factor = c_factor
        b_pane = c_pane
        b_bounce = (b_bounce[c_parent] + c_refl).astype(np.int8)
        b_inter = (b_inter[c_parent] + 1).astype(np.int8)

    e = echoes.arrays()
    if phys.beam_divergence_mrad > 0 and e["ray"].size:
        e = _straddle_edges(e, shape, grid, phys, rng)
    return _record_returns(scene, d0, rows, cols, e, phys, rng)


def _straddle_edges(e: dict[str, NDArray[Any]], shape: tuple[int, int], grid: ScanPattern,
                    phys: PhysicsParams, rng: np.random.Generator) -> dict[str, NDArray[Any]]:
    """Mixed pixels: a sample next to a depth edge whose footprint covers the edge gets
    part of its neighbour's first echo (kind MIXED); its own echoes keep the rest."""
    k = shape[0] * shape[1]
    first_rng = np.full(k, np.inf)
    np.minimum.at(first_rng, e["ray"], e["rng"])
    order = np.lexsort((e["rng"], e["ray"]))
    first_of_ray = np.full(k, -1, dtype=np.intp)
    starts = order[np.r_[True, e["ray"][order][1:] != e["ray"][order][:-1]]]
    first_of_ray[e["ray"][starts]] = starts
    grid_r = first_rng.reshape(shape)
    nb = np.roll(grid_r, -1, axis=1).ravel()
    nb_first = np.roll(first_of_ray.reshape(shape), -1, axis=1).ravel()
    own_surf = np.where(first_of_ray >= 0, e["surf"][first_of_ray], -1)
    nb_surf = np.where(nb_first >= 0, e["surf"][nb_first], -1)
    # a depth edge: two different surfaces, farther apart than the range resolution (a
    # surface seen at grazing incidence changes range fast but is no edge)
    with np.errstate(invalid="ignore"):
        edge = (np.isfinite(first_rng) & np.isfinite(nb) & (own_surf != nb_surf)
                & (np.abs(nb - first_rng) > phys.range_resolution_m))
    # footprint width / (2 * sample spacing): the share of the samples beside an edge
    # whose footprint reaches over it
    p = min(1.0, phys.beam_divergence_mrad * 1e-3 / (2.0 * math.radians(grid.step_deg)))
    u = rng.random(k)
    frac = rng.uniform(0.0, 0.5, k)
    rays = np.flatnonzero(edge & (u < p) & (nb_first >= 0))
    if rays.size == 0:
        return e
    src = nb_first[rays]
    own = np.isin(e["ray"], rays)
    scale = np.ones(e["ray"].size)
    f_of_ray = np.zeros(k)
    f_of_ray[rays] = frac[rays]
    scale[own] = 1.0 - f_of_ray[e["ray"][own]]
    out = {n: a.copy() for n, a in e.items()}
    out["amp"] = e["amp"] * scale
    extra = {n: a[src].copy() for n, a in e.items()}
    extra["ray"] = rays
    extra["amp"] = e["amp"][src] * frac[rays]
    extra["kind"] = np.full(rays.size, ReturnKind.MIXED, dtype=np.int8)
    return {n: np.concatenate([out[n], extra[n]]) for n in out}


def _trace_step(tracer: Tracer, phys: PhysicsParams, rows: NDArray[np.intp],
                cols: NDArray[np.intp], d0: NDArray[np.float64], line_t: NDArray[np.float64],
                excl_on: NDArray[Any], origin: NDArray[np.float64],
                dirs: NDArray[np.float64], excl_off: NDArray[Any],
                path: NDArray[np.float64],
                ) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64],
                           NDArray[np.bool_]]:
    """One tracing step of both models: rays still on their scanner line (``rows``,
    ``cols``, ``d0``, beyond ``line_t``) and rays that left it (``origin``, ``dirs``,
    after ``path`` metres), in that order. Returns the surface hit, the total path and
    the hit point of those that hit within range, and the mask of them over all rays."""
    t_on, i_on = tracer.trace_from_scanner(rows, cols, d0, t_min=line_t + 1e-7,
                                           exclude=excl_on)
    t_off, i_off = tracer.trace_general(origin, dirs, exclude=excl_off)
    idx = np.concatenate([i_on, i_off])
    tot = np.concatenate([t_on, path + t_off])
    alive = (idx >= 0) & (tot <= phys.max_range_m)
    # (a ray that hit nothing has an infinite t: only the live rays' hits are placed)
    on, off = alive[:t_on.size], alive[t_on.size:]
    hit = np.concatenate([d0[on] * t_on[on, None],
                          origin[off] + dirs[off] * t_off[off, None]])
    return idx[alive], tot[alive], hit, alive


def _record_returns(scene: Scene, d0: NDArray[np.float64], rows: NDArray[np.intp],
                    cols: NDArray[np.intp], e: dict[str, NDArray[Any]], phys: PhysicsParams,
                    rng: np.random.Generator) -> ScanChunk:
    """Fluctuate, merge, detect and select echoes; place the returns with range noise."""
    n = e["ray"].size
    # speckle on diffuse surfaces; a pane's specular glint fluctuates less
    sigma_e = np.where(e["kind"] == ReturnKind.PANE, phys.pane_return_fluctuation,
                       phys.echo_fluctuation)
    amp = e["amp"] * np.exp(sigma_e * rng.standard_normal(n))
    # received power (lidar equation for an extended target): apparent reflectivity / r²
    power = amp / np.maximum(e["rng"], 1e-3) ** 2
    # merge echoes of one ray closer than the range resolution (chained): powers add
    order = np.lexsort((e["rng"], e["ray"]))
    ray, rr, power = e["ray"][order], e["rng"][order], power[order]
    # (a band of rays with no echo at all, open sky, leaves every array empty)
    new = (np.r_[True, (ray[1:] != ray[:-1]) | (np.diff(rr) >= phys.range_resolution_m)]
           if n else np.zeros(0, dtype=bool))
    grp = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    g_pow = np.add.reduceat(power, starts) if n else np.zeros(0)
    g_rng = (np.add.reduceat(power * rr, starts) / np.maximum(g_pow, 1e-300)) if n else g_pow
    # the strongest component names the merged echo (its kind, surface, pane)
    strongest = np.lexsort((-power, grp))
    lead = order[strongest[np.r_[True, grp[strongest][1:] != grp[strongest][:-1]]]] \
        if n else np.zeros(0, dtype=np.intp)
    g_ray = ray[starts]
    # detection and the blind zone
    p_min = detection_power(phys)
    det = (g_pow >= p_min) & (g_rng >= phys.min_range_m)
    g_ray, g_rng, g_pow, lead = g_ray[det], g_rng[det], g_pow[det], lead[det]
    sel = _select_returns(g_ray, g_pow, phys)
    g_ray, g_rng, g_pow, lead = g_ray[sel], g_rng[sel], g_pow[sel], lead[sel]
    # return numbers: echoes are sorted by ray, then range
    m = g_ray.size
    first = np.r_[True, g_ray[1:] != g_ray[:-1]] if m else np.zeros(0, dtype=bool)
    gid = np.cumsum(first) - 1
    gstart = np.flatnonzero(first)
    ret_no = (np.arange(m) - gstart[gid] + 1) if m else np.zeros(0, dtype=np.intp)
    n_ret = np.diff(np.r_[gstart, m])[gid] if m else np.zeros(0, dtype=np.intp)
    sigma = (phys.range_noise_base_m * (1.0 + p_min / np.maximum(g_pow, 1e-300))
             + phys.range_noise_per_m * g_rng)
    ranges = g_rng + rng.standard_normal(m) * sigma
    local = d0[g_ray] * ranges[:, None] + np.asarray(scene.scanner)
    level = g_pow if phys.intensity_falloff else g_pow * g_rng * g_rng
    return ScanChunk(
        points=scene.to_world(local),
        intensity=np.clip(phys.intensity_gain * level, 0.0, 1.0).astype(np.float32),
        kind=e["kind"][lead], surface=e["surf"][lead], pane=e["pane"][lead],
        bounces=e["bounces"][lead], interactions=e["inter"][lead],
        row=rows[g_ray].astype(np.int32), col=cols[g_ray].astype(np.int32),
        return_number=ret_no.astype(np.int8), number_of_returns=n_ret.astype(np.int8))


def _select_returns(ray: NDArray[np.intp], power: NDArray[np.float64],
                    phys: PhysicsParams) -> NDArray[np.intp]:
    """Indices (sorted) of the echoes the sensor records; input sorted by ray, range."""
    m = ray.size
    if m == 0:
        return np.zeros(0, dtype=np.intp)
    first = np.r_[True, ray[1:] != ray[:-1]]
    last = np.r_[ray[1:] != ray[:-1], True]
    gid = np.cumsum(first) - 1
    # strength rank within each ray (0 = strongest)
    by_amp = np.lexsort((-power, ray))
    rank = np.empty(m, dtype=np.intp)
    head = np.r_[True, ray[by_amp][1:] != ray[by_amp][:-1]]
    hstart = np.flatnonzero(head)
    rank[by_amp] = np.arange(m) - hstart[np.cumsum(head) - 1]
    mode = phys.returns
    if mode == "first":
        keep = first
    elif mode == "last":
        keep = last
    elif mode == "strongest":
        keep = rank == 0
    elif mode == "dual":
        strongest_is_last = np.zeros(gid[-1] + 1, dtype=bool)
        strongest_is_last[gid[last & (rank == 0)]] = True
        keep = (rank == 0) | np.where(strongest_is_last[gid], rank == 1, last)
    else:  # all: the nearest max_returns
        pos = np.arange(m) - np.flatnonzero(first)[gid]
        keep = pos < phys.max_returns
    return np.flatnonzero(keep)


# -- LAS/LAZ output ------------------------------------------------------------------

def las_offsets(scene: Scene, /) -> NDArray[np.float64]:
    """LAS header offsets used for a scene: the scanner's world position, floored."""
    return np.floor(scene.scanner_world)


def quantize(points: NDArray[np.float64], offsets: NDArray[np.float64], /,
             ) -> tuple[NDArray[np.int32], NDArray[np.float64]]:
    """LAS integer coordinates and the float coordinates a LAS reader will see."""
    ints = np.round((points - offsets) / LAS_SCALE).astype(np.int32)
    return ints, ints * LAS_SCALE + offsets


def intensity_u16(intensity: NDArray[np.floating], /) -> NDArray[np.uint16]:
    """0..1 intensity -> LAS uint16 0..65535."""
    return np.round(np.clip(intensity, 0.0, 1.0) * 65535.0).astype(np.uint16)


class LasStreamWriter:
    """Write x, y, z, intensity (and return numbers) in chunks to LAS or LAZ (by suffix).

    Point format 0, LAS 1.2. ``return_number`` / ``number_of_returns`` are written when
    given (the optical model) and stay 0 otherwise (the legacy model, as it always did).

    Writes to a temporary name beside ``path`` and renames on :meth:`close`;
    :meth:`abort` removes the temporary file.
    """

    def __init__(self, path: Path, offsets: NDArray[np.float64]) -> None:
        import laspy

        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in (".las", ".laz"):
            raise OutputError(f"output file {self.path} must end in .las or .laz")
        self.tmp = self.path.with_name(f".{self.path.name}.{uuid.uuid4().hex[:8]}.tmp")
        self.offsets = np.asarray(offsets, dtype=np.float64)
        header = laspy.LasHeader(point_format=0, version="1.2")
        header.scales = np.array([LAS_SCALE] * 3)
        header.offsets = self.offsets
        header.generating_software = "glasscore-eval simulate"
        self._header = header
        self._laspy = laspy
        self._writer = laspy.open(self.tmp, mode="w", header=header,
                                  do_compress=suffix == ".laz")
        self.count = 0

    def write(self, ints: NDArray[np.int32], intensity: NDArray[np.uint16],
              returns: tuple[NDArray[np.integer], NDArray[np.integer]] | None = None,
              ) -> None:
        """Append points given as LAS integer coordinates (see :func:`quantize`);
        ``returns`` = (return_number, number_of_returns), 1..7."""
        if ints.shape[0] == 0:
            return
        rec = self._laspy.ScaleAwarePointRecord.zeros(ints.shape[0], header=self._header)
        rec.X = ints[:, 0]
        rec.Y = ints[:, 1]
        rec.Z = ints[:, 2]
        rec.intensity = intensity
        if returns is not None:
            rec.return_number = np.asarray(returns[0], dtype=np.uint8)
            rec.number_of_returns = np.asarray(returns[1], dtype=np.uint8)
        self._writer.write_points(rec)
        self.count += int(ints.shape[0])

    def close(self) -> Path:
        self._writer.close()
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        self._writer.close()
        self.tmp.unlink(missing_ok=True)


def write_las_points(path: Path, ints: NDArray[np.int32], intensity: NDArray[np.uint16],
                     offsets: NDArray[np.float64], /,
                     returns: tuple[NDArray[np.integer], NDArray[np.integer]] | None = None,
                     ) -> Path:
    """Write one cloud (LAS integer coordinates) to ``path`` atomically."""
    w = LasStreamWriter(path, offsets)
    ok = False
    try:
        w.write(ints, intensity, returns)
        ok = True
    finally:
        if ok:
            w.close()
        else:
            w.abort()
    return Path(path)


def stream_scan_to_las(scene: Scene, path: str | os.PathLike[str], /, *,
                       step_deg: float | None = None,
                       physics: PhysicsParams | str | None = None, seed: int | None = None,
                       progress: Progress | None = None, overwrite: bool = False,
                       on_chunk: Callable[[NDArray[np.int32], NDArray[np.float64],
                                           NDArray[np.uint16], ScanChunk], None] | None = None,
                       pattern: ScanPattern | str | None = None) -> int:
    """Simulate a scan and stream it to a LAS/LAZ file (x, y, z, intensity; with the
    optical model also return_number and number_of_returns).

    Memory stays bounded (one band at a time), so 40 M-point scans are fine.

    Parameters
    ----------
    scene : Scene
    path : path-like
        ``.las`` or ``.laz``; written to a temporary name and renamed at the end.
    step_deg, physics, seed, progress, pattern
        As for :func:`iter_scan_chunks`.
    overwrite : bool
        Replace an existing file (default: refuse with OutputError).
    on_chunk : callable(ints, xyz, intensity_u16, chunk), optional
        Called for each written band with the LAS integer coordinates, the exact float
        coordinates a reader will see, and the uint16 intensities.

    Returns
    -------
    int
        Number of points written.
    """
    out = Path(path)
    if out.exists() and not overwrite:
        raise OutputError(f"output file {out} exists; pass overwrite=True to replace it")
    if not out.parent.is_dir():
        raise OutputError(f"output folder {out.parent} does not exist")
    offsets = las_offsets(scene)
    phys = resolve_physics(physics)
    writer = LasStreamWriter(out, offsets)
    ok = False
    try:
        for chunk in iter_scan_chunks(scene, step_deg=step_deg, physics=phys, seed=seed,
                                      progress=progress, pattern=pattern):
            ints, xyz = quantize(chunk.points, offsets)
            iu = intensity_u16(chunk.intensity)
            writer.write(ints, iu, (chunk.return_number, chunk.number_of_returns)
                         if phys.multi_return else None)
            if on_chunk is not None:
                on_chunk(ints, xyz, iu, chunk)
        ok = True
    finally:
        if ok:
            writer.close()
        else:
            writer.abort()
    return writer.count
