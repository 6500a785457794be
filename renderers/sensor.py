"""Sensor model, applied to radiance images in a separate, seeded step (no re-render needed).

signal_e = L [W m^-2 sr^-1] * exposure_ms * responsivity  (mean photo-electrons per pixel)
e = Poisson(signal_e) + Normal(0, read_noise_e), clipped to [0, full_well_e]
DN = round(e / full_well_e * (2**bit_depth - 1))
"""

from __future__ import annotations

import numpy as np

from scenarios.spec import SensorSpec

SENSOR_STREAM = 0x53454E53  # "SENS": keeps sensor noise independent of render seeds
RENDER_STREAM = 0x52454E44  # "REND"


def sensor_rng(scenario_seed: int, frame: int, eye: int) -> np.random.Generator:
    """The noise generator of one frame and eye; independent across frames, eyes and seeds."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([scenario_seed, frame, eye, SENSOR_STREAM])))


def render_seed(scenario_seed: int, frame: int, eye: int) -> int:
    """Mitsuba's per-render sampler seed (uint32) of one frame and eye."""
    return int(np.random.SeedSequence([scenario_seed, frame, eye, RENDER_STREAM]).generate_state(1)[0])


def auto_exposure_ms(radiance: np.ndarray, spec: SensorSpec) -> float:
    """Exposure that puts the ``auto_percentile`` of lit pixels at ``auto_target`` of full well.

    Lit pixels: radiance above 1e-3 of the image maximum. A black image gets the longest exposure.
    """
    if spec.exposure == "fixed":
        return spec.exposure_ms
    peak = float(np.max(radiance)) if radiance.size else 0.0
    if not np.isfinite(peak) or peak <= 0:
        return spec.exposure_max_ms
    lit = radiance[radiance > 1e-3 * peak]
    level = float(np.percentile(lit, spec.auto_percentile))
    t = spec.auto_target * spec.full_well_e / (level * spec.responsivity_e_per_radiance_ms)
    return float(np.clip(t, spec.exposure_min_ms, spec.exposure_max_ms))


def expose(radiance: np.ndarray, exposure_ms: float, spec: SensorSpec, rng: np.random.Generator) -> np.ndarray:
    """Digital numbers (H, W) uint16 in [0, 2**bit_depth - 1] from a radiance image."""
    signal_e = np.clip(radiance.astype(np.float64), 0.0, None) * (exposure_ms * spec.responsivity_e_per_radiance_ms)
    if spec.shot_noise:
        # Poisson for small means; above the full well the value is clipped anyway
        e = rng.poisson(np.minimum(signal_e, 10.0 * spec.full_well_e)).astype(np.float64)
    else:
        e = signal_e
    if spec.read_noise_e > 0:
        e = e + rng.normal(0.0, spec.read_noise_e, size=e.shape)
    e = np.clip(e, 0.0, spec.full_well_e)
    max_dn = (1 << spec.bit_depth) - 1
    return np.rint(e * (max_dn / spec.full_well_e)).astype(np.uint16)


def dn_per_electron(spec: SensorSpec) -> float:
    return ((1 << spec.bit_depth) - 1) / spec.full_well_e
