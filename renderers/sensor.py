"""Sensor model, applied to radiance images in a separate, seeded step (no re-render needed).

signal_e = L [W m^-2 sr^-1] * exposure_ms * responsivity  (mean photo-electrons per pixel)
e = Poisson(signal_e) + Normal(0, read_noise_e), clipped to [0, full_well_e]
DN = round(e / full_well_e * (2**bit_depth - 1))

The shot and read noise are drawn together as one Normal of the same mean and variance,
e = signal + sqrt(signal + read_noise^2) * z, wherever that Normal's skewness error is small: the
sum's third central moment is the Poisson's, ``signal``, so its skewness is
signal / (signal + read_noise^2)^1.5, at most 0.077 with 5 e- of read noise (at 50 e-). Where it
exceeds ``MAX_SKEW`` (a sensor with little read noise, at low signal) the shot noise is drawn
exactly (Poisson) and the read noise added. This is the linear camera model of EMVA 1288
(release 4.0, section 2), which treats the temporal noise as normal. Computed in float32.
Measured on rendered 1024x768 frames: 17 ms an eye, against 27-45 ms for float64 Poisson
everywhere (``sensor-1``); flat fields keep their mean and standard deviation
(``tests/test_sensor.py``).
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


MAX_SKEW = 0.1  # the Normal stands in for Poisson + read noise where its skewness error is below this


def expose(radiance: np.ndarray, exposure_ms: float, spec: SensorSpec, rng: np.random.Generator) -> np.ndarray:
    """Digital numbers (H, W) uint16 in [0, 2**bit_depth - 1] from a radiance image (H, W)."""
    gain = np.float32(exposure_ms * spec.responsivity_e_per_radiance_ms)
    signal_e = np.clip(radiance, 0.0, None, dtype=np.float32)
    signal_e *= gain
    np.minimum(signal_e, np.float32(10.0 * spec.full_well_e), out=signal_e)  # above the full well: clipped anyway
    read2 = np.float32(spec.read_noise_e**2)
    e = rng.standard_normal(signal_e.shape, dtype=np.float32)  # z, then e in place
    if spec.shot_noise:
        sd = np.sqrt(signal_e + read2)
        # the sum's skewness s / (s + r^2)^1.5 peaks at 0.385 / r (s = 2 r^2): with enough read
        # noise no pixel needs the exact draw
        exact = signal_e > MAX_SKEW * sd**3 if 0.385 / max(spec.read_noise_e, 1e-9) > MAX_SKEW else None
        if exact is not None and exact.any():
            z = e[exact]
            e *= sd
            e += signal_e
            e[exact] = rng.poisson(signal_e[exact]).astype(np.float32) + np.float32(spec.read_noise_e) * z
        else:
            e *= sd
            e += signal_e
    else:
        e *= np.float32(spec.read_noise_e)
        e += signal_e
    np.clip(e, 0.0, np.float32(spec.full_well_e), out=e)
    e *= np.float32(((1 << spec.bit_depth) - 1) / spec.full_well_e)
    return np.rint(e, out=e).astype(np.uint16)


def dn_per_electron(spec: SensorSpec) -> float:
    return ((1 << spec.bit_depth) - 1) / spec.full_well_e
