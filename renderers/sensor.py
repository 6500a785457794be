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

from renderers import sensor_effects as fx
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
    """Exposure that puts the ``auto_percentile`` of the metered pixels at ``auto_target`` of full well.

    Metered pixels (in ``auto_region``): with ``auto_metering`` ``lit`` (the reference), those
    above 1e-3 of the image maximum; with ``histogram``, all of them. A black image gets the
    longest exposure. Meters the frame's own radiance (no lag: ``ExposureMeter``
    adds the control loop).
    """
    if spec.exposure == "fixed":
        return spec.exposure_ms
    region = fx.metering_region(radiance, spec)
    peak = float(np.max(region)) if region.size else 0.0
    if not np.isfinite(peak) or peak <= 0:
        return spec.exposure_max_ms
    lit = region[region > 1e-3 * peak] if spec.auto_metering == "lit" else region
    level = float(np.percentile(lit, spec.auto_percentile))
    if level <= 0:
        return spec.exposure_max_ms
    t = spec.auto_target * spec.full_well_e / (level * spec.responsivity_e_per_radiance_ms)
    return float(np.clip(t, spec.exposure_min_ms, spec.exposure_max_ms))


MAX_SKEW = 0.1  # the Normal stands in for Poisson + read noise where its skewness error is below this


def expose(
    radiance: np.ndarray, exposure_ms: float, spec: SensorSpec, rng: np.random.Generator, eye: int = 0
) -> np.ndarray:
    """Digital numbers (H, W) uint16 in [0, 2**bit_depth - 1] from a radiance image (H, W) of
    camera ``eye`` (0 left, 1 right: its fixed-pattern maps, when any effect is on)."""
    if spec.has_effects:
        return _expose_with_effects(radiance, exposure_ms, spec, rng, fx.defect_maps(spec, radiance.shape, eye))
    gain = np.float32(exposure_ms * spec.responsivity_e_per_radiance_ms)
    signal_e = np.clip(radiance, 0.0, None, dtype=np.float32)
    signal_e *= gain
    np.minimum(signal_e, np.float32(10.0 * spec.full_well_e), out=signal_e)  # above the full well: clipped anyway
    return _quantise(_noisy(signal_e, spec, rng), spec)


def _expose_with_effects(radiance, exposure_ms, spec, rng, maps) -> np.ndarray:
    # optics: PSF and stray light, on radiance
    photo_e = np.clip(fx.optics(radiance, spec), 0.0, None)
    # photo-electrons through each pixel's gain (PRNU), plus the smear of the frame transfer
    photo_e *= np.float32(exposure_ms * spec.responsivity_e_per_radiance_ms)
    if maps.gain is not None:
        photo_e *= maps.gain
    if spec.smear_transfer_ms > 0:
        photo_e += fx.smear_e(photo_e, exposure_ms, spec.smear_transfer_ms)[None, :]
    # dark charge grows with the exposure and has shot noise like the signal
    if maps.dark_e_per_s is not None:
        photo_e += maps.dark_e_per_s * np.float32(exposure_ms / 1000.0)
    if not spec.blooming:
        np.minimum(photo_e, np.float32(10.0 * spec.full_well_e), out=photo_e)
    e = _noisy(photo_e, spec, rng)
    # the fixed offset of each pixel (DSNU), then charge above full well down its column
    if maps.offset_e is not None:
        e += maps.offset_e
    if spec.blooming:
        e, _ = fx.bloom_columns(e, spec.full_well_e)
    return _quantise(e, spec)


def _noisy(signal_e: np.ndarray, spec: SensorSpec, rng: np.random.Generator) -> np.ndarray:
    """Electrons (H, W) float32: mean ``signal_e`` with shot and read noise (see the module doc)."""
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
    return e


def _quantise(e: np.ndarray, spec: SensorSpec) -> np.ndarray:
    np.clip(e, 0.0, np.float32(spec.full_well_e), out=e)
    e *= np.float32(((1 << spec.bit_depth) - 1) / spec.full_well_e)
    return np.rint(e, out=e).astype(np.uint16)


def dn_per_electron(spec: SensorSpec) -> float:
    return ((1 << spec.bit_depth) - 1) / spec.full_well_e


SATURATED_STEP = 0.5  # a saturated meter reading says only "too bright": the exposure is halved below target
DARK_STEP = 4.0  # a reading at the black level says only "too dark": the exposure is quadrupled


class ExposureMeter:
    """Exposure per frame as a flight camera's loop sets it (``SensorSpec`` metering fields).

    Lag 0 meters the frame's own radiance (an ideal meter, the reference). Lag L >= 1 meters the
    left image of frame i - L in digital numbers and scales that frame's exposure so that its
    ``auto_percentile`` lands on ``auto_target`` of full scale; the first L frames use
    ``exposure_ms``. Call ``exposure_for(i, radiance)``, then ``observe(i, exposure, dn)``, in
    frame order."""

    def __init__(self, spec: SensorSpec):
        self.spec = spec
        self._seen: dict[int, tuple[float, np.ndarray]] = {}

    def exposure_for(self, i: int, radiance_left: np.ndarray) -> float:
        s = self.spec
        if s.exposure == "fixed" or s.auto_lag_frames == 0:
            return auto_exposure_ms(radiance_left, s)
        past = self._seen.get(i - s.auto_lag_frames)
        if past is None:
            return float(np.clip(s.exposure_ms, s.exposure_min_ms, s.exposure_max_ms))
        exposure, dn = past
        full = (1 << s.bit_depth) - 1
        level = float(np.percentile(fx.metering_region(dn, s), s.auto_percentile))
        if level >= full:
            t = exposure * s.auto_target * SATURATED_STEP
        elif level <= 0:
            t = exposure * DARK_STEP
        else:
            t = exposure * s.auto_target * full / level
        return float(np.clip(t, s.exposure_min_ms, s.exposure_max_ms))

    def observe(self, i: int, exposure_ms: float, dn_left: np.ndarray) -> None:
        if self.spec.exposure == "auto" and self.spec.auto_lag_frames > 0:
            self._seen[i] = (exposure_ms, dn_left)
            self._seen.pop(i - self.spec.auto_lag_frames, None)
