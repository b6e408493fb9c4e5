"""Scanner and material physics of the simulator: two models, with documented constants.

Two models, chosen by :attr:`PhysicsParams.model`:

``"legacy"`` (``PhysicsParams()``, ``PhysicsParams.legacy()``, preset ``legacy``)
    The original Monte-Carlo glass model below, kept bit for bit: the committed suite
    (``evaluation/suites/default.json``) regenerates the same scans with it. It is kinder
    than real glass: few pane returns, rare reflections, one return per ray.
``"optical"`` (preset ``real-glass-64``, :meth:`PhysicsParams.calibrated_glass_wall`)
    Every ray is split at every pane into a reflected and a transmitted beam with the
    Fresnel reflectance of a glass slab; every beam that ends on a surface is an *echo*
    with an apparent reflectivity; the pane itself may glint back; echoes are detected
    against a range-dependent threshold, merged when closer than the range resolution,
    and the sensor keeps some of them (first, last, strongest, strongest + last, all),
    written as LAS returns. See "The optical model" below.

The legacy model
----------------
How glass behaves for a laser scanner (thesis §3.1): most of the beam passes through
the pane and measures whatever is behind it, or nothing (sky); a small part is
reflected specularly and, because the scanner only measures time of flight along the
outgoing direction, measures a *ghost* point behind the pane at the length of the
reflected path (a mirror image of the room); close to normal incidence a weak part
returns straight from the pane. A mirror reflects everything.

Per ray that meets a glass pane, with incidence angle ``i`` (0 = normal):

=====================  =============================================================
outcome                probability (defaults)
=====================  =============================================================
pane return            ``glass_return_p * max(0, 1 - i / glass_return_max_incidence_deg)``
                       (0.2 at normal incidence, 0 beyond 20 degrees); intensity
                       ``glass_return_reflectivity * cos(i)`` (0.08: low)
specular reflection    ``glass_reflect_p`` = 0.07: the ray continues in the mirrored
                       direction; its point is placed along the *original* direction at
                       the total path length (a ghost behind the pane); intensity gain
                       ``glass_reflect_gain`` = 0.25
absorbed / lost        ``glass_absorb_p`` = 0.03: no point
pass-through           the rest (0.90 at oblique incidence, 0.70 at normal incidence);
                       intensity gain ``glass_transmit_gain`` = 0.9 per pane passed
=====================  =============================================================

Set ``glass_reflect_p = glass_return_p = glass_absorb_p = 0`` for perfectly clear glass
(pass-through probability 1).

Scanner defaults: rays on a spherical grid (azimuth x elevation, equal angular step),
none below ``min_elevation_deg`` = -60 (the tripod cone), no returns beyond
``max_range_m`` = 120 m (total path) or closer than ``min_range_m`` = 0.5 m; range noise
Gaussian with ``sigma = range_noise_base_m + range_noise_per_m * range`` = 2 mm + 0.1 mm/m,
along the ray. Intensity is Lambertian: ``reflectivity * cos(incidence)`` times the
gains of the glass/mirror interactions on the way, times ``1 + N(0, intensity_noise)``,
clipped to 0..1 (written to LAS as uint16 0..65535). Optional mixed pixels: with
probability ``mixed_pixel_p`` a ray whose azimuth neighbour's range differs by more than
``mixed_pixel_min_jump_m`` returns a point at a random fraction between the two ranges.
The legacy model's constants are the simulator's original choices, not measurements.

The optical model
-----------------
Each effect has its own switch (a field); the constants of the preset ``real-glass-64``
(:meth:`PhysicsParams.calibrated_glass_wall`) are given with their source. "The table"
is the project's reference measurement ``real-glass-returns.md`` (a dual-return 64-ring
905 nm spinning lidar 5 m in front of a 12 m x 3.3 m glass wall in a corridor, 30
frames), reproduced in :data:`.calibration.MEASURED`; "fitted" means chosen so that the
simulated ``glass_corridor`` scene reproduces it (:func:`.calibration.glass_wall_table`;
the simulated table is in ``tests/evaluation/test_realistic_glass.py``).

*Reflection and transmission of a pane* (``glass_fresnel``). The Fresnel equations for
unpolarised light at an air/glass interface of refractive index ``glass_refractive_index``
= 1.5 (soda-lime float glass in the near infrared; E. Hecht, *Optics*, 5th ed., Pearson
2017, §4.6; M. Rubin, "Optical properties of soda lime silica glasses", *Solar Energy
Materials* 12, 1985) give 4 % reflectance per surface at normal incidence, rising
steeply towards grazing incidence. A pane has two surfaces; summing the multiple
reflections incoherently with an internal transmittance ``tau`` per pass (Beer-Lambert:
``tau = glass_transmittance ** (1 / cos(refraction angle))``) gives, per polarisation,
``R = r + (1 - r)^2 r tau^2 / (1 - r^2 tau^2)`` and ``T = (1 - r)^2 tau / (1 - r^2 tau^2)``
(Hecht §4.6; Rubin 1985), averaged over s and p (:func:`fresnel_pane`); clear glass
(``tau`` = 1) has R = 7.7 %, T = 92.3 % at normal incidence. The reflected and the
transmitted beam are both followed, up to ``max_interactions`` pane or mirror
interactions per beam. Switched off, R and T keep their normal-incidence values at every
angle. A mirror reflects ``mirror_reflect_gain`` (0.9) of the beam.
``glass_transmittance`` = 0.15 is fitted (the share of rays that see through: 25 % at
normal incidence, 5-18 % elsewhere, with median intensity 20-28): with clear glass the
office behind the simulated wall would be seen through in 40-80 % of the rays. The
measured wall is tinted or coated, or what is behind it is dark; the table cannot tell
which, this setting stands for both (it also lowers R to 4.1 %: the second surface is
seen through the absorbing glass).

*Echoes, intensity and detection.* A beam ending on an opaque surface is an echo of
apparent reflectivity ``A = reflectivity * cos(incidence) * F``, ``F`` the product of the
pane reflectances and transmittances on its way, so a reflection is the imaged surface
times the reflectance and a point seen through glass is dimmed by the transmittance. Its
received power is ``P = A' / range^2`` (the lidar equation for an extended Lambertian
target; A. G. Kashani et al., "A review of LIDAR radiometric processing: from ad hoc
intensity correction to rigorous radiometric calibration", *Sensors* 15(11), 2015), with
``A' = A * exp(echo_fluctuation * N(0, 1))``: speckle and surface roughness make the
received power fluctuate (J. W. Goodman, *Speckle Phenomena in Optics*, Roberts & Co.
2007; the log-normal stands in for the gamma law of integrated speckle);
``echo_fluctuation`` = 0.7 is fitted. An echo is recorded when ``P`` reaches the power of
a ``detection_reflectivity`` = 10 % target at ``detection_range_m`` = 24.5 m (the way
datasheets state range; fitted to the share of rays with a reflection, 22-51 %). The
reported intensity is the raw received power, ``min(1, intensity_gain * P)``
(``intensity_falloff``; switched off: ``intensity_gain * A'``, a range-compensated
reflectivity), written to LAS as 0..65535; the table's 0-255 scale is ``255 *
intensity``. ``intensity_gain`` = 225 m² is fitted: the detection threshold then reads
10 of 255, the dim glass-related medians come out at 15-37 (measured 17-29) and painted
walls within 10 m saturate at 255, as measured.

*Pane return* (``pane_return``). The pane itself returns near normal incidence: the
intensity peaks at perpendicular incidence (X. Zhao, Z. Yang, S. Schwertfeger, "Mapping
with Reflection: Detection and Utilization of Reflection in 3D Lidar Scans", IEEE SSRR
2020), and with a Pandar QT64 in dual-return mode the glass is usually the strongest
return (Y. Li, X. Zhao, S. Schwertfeger, "Detection and Utilization of Reflections in
LiDAR Scans through Plane Optimization and Plane SLAM", *Sensors* 24(15) 4794, 2024).
A glint occurs with probability ``pane_return_p / (1 + (sin i / sin
pane_return_half_deg) ^ pane_return_exponent)`` (:func:`pane_glint_probability`; the
shape of the ABg scatter law of smooth, contaminated optical surfaces, R. N. Pfisterer,
"Approximated scatter models for stray light analysis", *Optics & Photonics News* 22(10),
2011), fitted: 1.0, 16.5° and 3.3 reproduce the table's "glass return" column from 0 to
40° within 3 points (the measured rise to 14 % at 40-50° is no optical effect of the
pane). A glint has the apparent reflectivity ``pane_return_reflectivity`` = 0.013
(fitted: median pane intensity 25-30 of 255 near normal incidence, measured 25-29) and
fluctuates by ``pane_return_fluctuation`` = 0.35 only: a specular glint off a smooth
surface has no developed speckle (Goodman 2007), so the pane stays the strongest return
(measured: 100 % of the reflection and seen-through points near normal incidence are
second returns).

*Several returns* (``returns``, ``max_returns``). ``"first"``, ``"last"`` and
``"strongest"`` keep one echo per ray; ``"dual"`` keeps the strongest and the last, and
when the last is also the strongest, the strongest and the second strongest (the
Pandar QT64's "last and strongest" dual-return mode: Hesai PandarQT user manual,
§3.1.2; the rule for the last being the strongest: Hesai QT128C2X user manual, return
mode 0x39); ``"all"`` keeps up to ``max_returns`` echoes, nearest first (multi-target
TLS). They are written to LAS as ``return_number`` / ``number_of_returns`` (1 = nearest).
Echoes closer than ``range_resolution_m`` along a ray merge into one echo at their
power-weighted mean range (a point between the two surfaces); 0.2 m: the table has
reflections from 0.2 m behind the glass, so the sensor separates echoes that close.

*Range noise* grows with range: ``sigma = range_noise_base_m * (1 + P_min / P) +
range_noise_per_m * range``. Time-of-flight jitter is inversely proportional to the
signal-to-noise ratio (A. Kilpelä, R. Pennala, J. Kostamovaara, "Precise pulsed
time-of-flight laser range finder for industrial distance measurements", *Rev. Sci.
Instrum.* 72(4), 2001): an echo at the detection threshold ``P_min`` has twice the noise
of a strong one, and ``P`` falls with range squared. ``range_noise_base_m`` = 0.03 m:
"range accuracy up to ±3 cm (typical)", the figure of 905 nm spinning lidars of this
class (Velodyne VLP-16 datasheet 63-9229; the PandarQT's own figure was not checked).

*Mixed pixels* (``beam_divergence_mrad``). Next to a depth edge (azimuth neighbours on
different surfaces, farther apart than the range resolution) the beam footprint reaches
over the edge on a share ``divergence / (2 * azimuth step)`` of the samples; such a
sample gets an echo from the other side too, with a uniform 0-50 % of the power (kind
``MIXED``).
3 mrad: the VLP-16's horizontal beam divergence (datasheet 63-9229).

*Range limits* of the preset, 0.1-60 m (``min_range_m``, ``max_range_m``), are not
measured: the threshold above already limits a white (80 %) wall to 69 m, and 0.1 m
keeps the sensor's own mount out.

*Exports* (both models): ``duplicate_fraction`` writes that share of the points twice,
exactly (some exports duplicate about half of them; 0 in every preset);
``export_intensity = False`` writes intensity 0 everywhere (LAS has no "no intensity";
glasscore reads an all-zero intensity as none).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from glasscore.errors import ParameterError

#: Built-in material reflectivities (0..1, Lambertian albedo at the laser wavelength).
DEFAULT_REFLECTIVITY: dict[str, float] = {
    "plaster": 0.75,
    "ceiling": 0.80,
    "floor": 0.35,
    "concrete": 0.45,
    "wood": 0.50,
    "fabric": 0.30,
    "metal": 0.55,
    "steel": 0.40,
    "frame": 0.60,
    "door": 0.55,
    "brick": 0.30,
    "facade": 0.40,
    "asphalt": 0.12,
    "grass": 0.35,
    "foliage": 0.45,
    "car": 0.50,
}

#: Optical behaviour codes of a compiled surface.
OPAQUE, GLASS, MIRROR = 0, 1, 2

MODELS = ("legacy", "optical")
RETURN_MODES = ("first", "last", "strongest", "dual", "all")


def _check(cond: bool, message: str) -> None:
    if not cond:
        raise ParameterError(message)


@dataclass(frozen=True)
class PhysicsParams:
    """Scanner and glass model settings (see the module docstring for both models).

    All probabilities are in 0..1, lengths in metres, angles in degrees. The defaults
    are the legacy model; :meth:`calibrated_glass_wall` is the calibrated optical model.
    """

    min_elevation_deg: float = -60.0
    max_range_m: float = 120.0
    min_range_m: float = 0.5
    range_noise_base_m: float = 0.002
    range_noise_per_m: float = 0.0001
    glass_return_p: float = 0.2
    glass_return_max_incidence_deg: float = 20.0
    glass_return_reflectivity: float = 0.08
    glass_reflect_p: float = 0.07
    glass_absorb_p: float = 0.03
    glass_transmit_gain: float = 0.9
    glass_reflect_gain: float = 0.25
    mirror_reflect_gain: float = 0.9
    intensity_noise: float = 0.03
    mixed_pixel_p: float = 0.0
    mixed_pixel_min_jump_m: float = 0.3
    max_interactions: int = 4
    # -- the optical model (model = "optical"); ignored by the legacy model ----------
    model: str = "legacy"
    glass_fresnel: bool = True
    glass_refractive_index: float = 1.5
    glass_transmittance: float = 1.0
    pane_return: bool = True
    pane_return_p: float = 1.0
    pane_return_half_deg: float = 16.5
    pane_return_exponent: float = 3.3
    pane_return_reflectivity: float = 0.013
    pane_return_fluctuation: float = 0.35
    detection_reflectivity: float = 0.10
    detection_range_m: float = 24.5
    echo_fluctuation: float = 0.7
    intensity_gain: float = 225.0
    intensity_falloff: bool = True
    returns: str = "dual"
    max_returns: int = 2
    range_resolution_m: float = 0.2
    beam_divergence_mrad: float = 0.0
    # -- exports (both models) --------------------------------------------------------
    duplicate_fraction: float = 0.0
    export_intensity: bool = True

    def __post_init__(self) -> None:
        _check(-90.0 <= self.min_elevation_deg < 90.0,
               f"min_elevation_deg must be in [-90, 90), got {self.min_elevation_deg}")
        _check(0.0 <= self.min_range_m < self.max_range_m,
               f"need 0 <= min_range_m < max_range_m, got {self.min_range_m}, "
               f"{self.max_range_m}")
        for name in ("range_noise_base_m", "range_noise_per_m", "intensity_noise",
                     "mixed_pixel_min_jump_m", "echo_fluctuation", "range_resolution_m",
                     "pane_return_fluctuation",
                     "beam_divergence_mrad"):
            val = getattr(self, name)
            _check(math.isfinite(val) and val >= 0, f"{name} must be >= 0, got {val}")
        for name in ("glass_return_p", "glass_reflect_p", "glass_absorb_p", "mixed_pixel_p",
                     "glass_return_reflectivity", "glass_transmit_gain", "glass_reflect_gain",
                     "mirror_reflect_gain", "glass_transmittance", "pane_return_p",
                     "pane_return_reflectivity", "duplicate_fraction"):
            val = getattr(self, name)
            _check(0.0 <= val <= 1.0, f"{name} must be in 0..1, got {val}")
        total = self.glass_return_p + self.glass_reflect_p + self.glass_absorb_p
        _check(total <= 1.0 + 1e-12,
               "glass_return_p + glass_reflect_p + glass_absorb_p must be <= 1 "
               f"(the rest passes through), got {total:g}")
        _check(0.0 < self.glass_return_max_incidence_deg <= 90.0,
               "glass_return_max_incidence_deg must be in (0, 90], got "
               f"{self.glass_return_max_incidence_deg}")
        _check(isinstance(self.max_interactions, int) and 1 <= self.max_interactions <= 16,
               f"max_interactions must be an integer 1..16, got {self.max_interactions!r}")
        _check(self.model in MODELS,
               f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        _check(self.returns in RETURN_MODES,
               f"returns must be one of {', '.join(RETURN_MODES)}, got {self.returns!r}")
        _check(isinstance(self.max_returns, int) and 1 <= self.max_returns <= 7,
               f"max_returns must be an integer 1..7 (LAS stores 3 bits), "
               f"got {self.max_returns!r}")
        _check(self.pane_return_half_deg < 90.0,
               f"pane_return_half_deg must be < 90, got {self.pane_return_half_deg}")
        _check(1.0 < self.glass_refractive_index < 4.0,
               f"glass_refractive_index must be in (1, 4), got {self.glass_refractive_index}")
        for name in ("pane_return_half_deg", "pane_return_exponent", "detection_reflectivity",
                     "detection_range_m", "intensity_gain"):
            val = getattr(self, name)
            _check(math.isfinite(val) and val > 0, f"{name} must be > 0, got {val}")

    # -- presets ----------------------------------------------------------------------
    @classmethod
    def legacy(cls) -> PhysicsParams:
        """The original model (the defaults): what the committed suite was made with."""
        return cls()

    @classmethod
    def calibrated_glass_wall(cls) -> PhysicsParams:
        """The optical model calibrated to the measured glass wall (preset ``real-glass-64``).

        A dual-return 905 nm 64-ring spinning lidar (see "The optical model" in the
        module docstring for every constant); use it with the ``ring64`` scan pattern
        (:meth:`~.raycast.RingGrid.pandar_qt64`) to reproduce the measurement.
        """
        return cls(model="optical", min_range_m=0.1, max_range_m=60.0,
                   range_noise_base_m=0.03, range_noise_per_m=0.0,
                   glass_transmittance=0.15, beam_divergence_mrad=3.0,
                   mirror_reflect_gain=0.9, max_interactions=4)

    @classmethod
    def calibrated_glass_wall_tls(cls) -> PhysicsParams:
        """The same glass, seen by a terrestrial laser scanner (preset ``real-glass-tls``).

        Two settings differ, both the scanner's and not the glass's:

        - the range noise: 5 mm, the accuracy of a RIEGL VZ-400 as HELIOS++ models it
          (3dgeo-heidelberg/helios, ``data/scanners_tls.xml``: ``accuracy_m = 0.005``),
          where the spinning lidar's is 3 cm;
        - the sensitivity: a survey TLS ranges natural targets of 20 % reflectivity to
          280 m (RIEGL VZ-400 data sheet, long-range mode), which under the lidar
          equation above is a 10 % target at 198 m (``280 / sqrt(2)``), where the
          short-range spinning lidar reaches 24.5 m. With the short range, a facade
          8-11 m across the street returned nothing from the faint pane glints and the
          inside behind the glass, and its windows came out as holes; with the survey
          range they hold points at about the wall's density, as real street-side TLS
          facades do (0.5-1.8 times the facade's points per m²).

        Use it with the ``tls`` pattern.
        """
        return replace(cls.calibrated_glass_wall(), range_noise_base_m=0.005,
                       detection_range_m=198.0)

    @classmethod
    def calibrated_glass_wall_street(cls) -> PhysicsParams:
        """The same glass, seen by a street-class spinning lidar (preset
        ``real-glass-os1``): the 64-ring lidar's model with the sensitivity of an Ouster
        OS1, 40 m on a 10 % Lambertian target in 100 klx sunlight (Ouster OS1 data
        sheet). Real street frames of Ouster sensors show why it matters: 55
        hand-labelled street windows 9-19 m away returned as many points per area as
        the wall around them (0.97-1.63 times, median per frame), 23-87 % of them within
        0.3 m of the pane's plane (``glasscore-eval window-stats``). The short-range
        sensor's 24.5 m leaves such windows empty.
        """
        return replace(cls.calibrated_glass_wall(), detection_range_m=40.0)

    @property
    def multi_return(self) -> bool:
        """True when points carry LAS return numbers (the optical model)."""
        return self.model == "optical"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def with_overrides(self, overrides: dict[str, Any], /) -> PhysicsParams:
        """A copy with some fields replaced; values given as strings are converted."""
        names = {f.name: f for f in fields(self)}
        changes: dict[str, Any] = {}
        for key, value in overrides.items():
            if key not in names:
                raise ParameterError(f"unknown physics setting {key!r}; expected one of "
                                     f"{', '.join(sorted(names))}")
            current = getattr(self, key)
            typ: type = type(current)
            try:
                if typ is bool:
                    changes[key] = _to_bool(value)
                elif typ is str:
                    changes[key] = str(value)
                else:
                    changes[key] = typ(value)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"physics setting {key}: expected {typ.__name__}, "
                                     f"got {value!r}") from exc
        return replace(self, **changes)


def _to_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off"):
        return False
    raise ValueError(value)


#: Named physics settings (``--physics NAME``, ``"physics": NAME`` in a suite entry).
PHYSICS_PRESETS: dict[str, PhysicsParams] = {
    "legacy": PhysicsParams.legacy(),
    "real-glass-64": PhysicsParams.calibrated_glass_wall(),
    "real-glass-tls": PhysicsParams.calibrated_glass_wall_tls(),
    "real-glass-os1": PhysicsParams.calibrated_glass_wall_street(),
}


def physics_preset(name: str, /) -> PhysicsParams:
    """The named physics setting (:data:`PHYSICS_PRESETS`)."""
    if name not in PHYSICS_PRESETS:
        raise ParameterError(f"unknown physics {name!r}; expected one of "
                             f"{', '.join(PHYSICS_PRESETS)}")
    return PHYSICS_PRESETS[name]


def resolve_physics(physics: PhysicsParams | str | None, /) -> PhysicsParams:
    """``None`` -> legacy, a name -> its preset, a PhysicsParams -> itself."""
    if physics is None:
        return PhysicsParams()
    if isinstance(physics, str):
        return physics_preset(physics)
    if not isinstance(physics, PhysicsParams):
        raise ParameterError(f"physics must be a PhysicsParams or a preset name, "
                             f"got {physics!r}")
    return physics


def preset_name(physics: PhysicsParams, /) -> str:
    """The name of the preset equal to ``physics``, else ``"custom"``."""
    for name, p in PHYSICS_PRESETS.items():
        if p == physics:
            return name
    return "custom"


def fresnel_pane(cos_i: NDArray[np.float64], n: float, transmittance: float, *,
                 angular: bool = True) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Reflectance and transmittance of a glass pane (two surfaces, incoherent sum).

    Parameters
    ----------
    cos_i : ndarray
        Cosine of the incidence angle (0..1).
    n : float
        Refractive index of the glass.
    transmittance : float
        Internal transmittance of one pass at normal incidence (1 = clear); the path in
        the glass grows as ``1 / cos(refraction angle)`` (Beer-Lambert).
    angular : bool
        False: the normal-incidence values at every angle.

    Returns
    -------
    R, T : ndarray
        Unpolarised (mean of s and p) reflectance and transmittance of the pane.
    """
    c = np.clip(np.asarray(cos_i, dtype=np.float64), 1e-9, 1.0)
    if not angular:
        c = np.ones_like(c)
    s2 = 1.0 - c * c
    ct = np.sqrt(np.clip(1.0 - s2 / (n * n), 0.0, 1.0))
    rs = ((c - n * ct) / (c + n * ct)) ** 2
    rp = ((n * c - ct) / (n * c + ct)) ** 2
    tau = transmittance ** (1.0 / np.maximum(ct, 1e-9))
    R = np.zeros_like(c)
    T = np.zeros_like(c)
    for r in (rs, rp):
        den = 1.0 - r * r * tau * tau
        R += r + (1.0 - r) ** 2 * r * tau * tau / den
        T += (1.0 - r) ** 2 * tau / den
    return R / 2.0, T / 2.0


def reflectivity_table(scene_materials: tuple[tuple[str, float], ...]) -> dict[str, float]:
    """Built-in reflectivities updated with a scene's own ``materials``."""
    table = dict(DEFAULT_REFLECTIVITY)
    table.update(dict(scene_materials))
    return table


def pane_glint_probability(phys: PhysicsParams, cos_i: NDArray[np.float64], /,
                           ) -> NDArray[np.float64]:
    """Chance that a pane glints back at incidence ``arccos(cos_i)`` (the optical model):
    ``pane_return_p / (1 + (sin i / sin pane_return_half_deg) ** pane_return_exponent)``."""
    sin_i = np.sqrt(np.clip(1.0 - np.asarray(cos_i, dtype=np.float64) ** 2, 0.0, 1.0))
    x = sin_i / math.sin(math.radians(phys.pane_return_half_deg))
    return phys.pane_return_p / (1.0 + x ** phys.pane_return_exponent)
