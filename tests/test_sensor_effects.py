"""Flight-camera sensor effects: each one's statistics against its configured value, charge
conservation, and the reference path untouched when they are off."""

import numpy as np
import pytest

from renderers import sensor as sm
from renderers import sensor_effects as fx
from scenarios.spec import SENSOR_EFFECT_FIELDS, SensorSpec, key_dump


def _frames(spec: SensorSpec, radiance: np.ndarray, exposure_ms: float, n: int, eye: int = 0) -> np.ndarray:
    return np.stack([sm.expose(radiance, exposure_ms, spec, sm.sensor_rng(3, i, eye), eye=eye) for i in range(n)])


def _fixed_pattern_sd_e(dn: np.ndarray, spec: SensorSpec) -> tuple[float, float]:
    """(mean, spatial sd of the fixed pattern) in e- from a stack (K, H, W): the spatial variance of
    the temporal mean, less the temporal variance's share (EMVA 1288, section 8)."""
    e = dn.astype(np.float64) / sm.dn_per_electron(spec)
    k = e.shape[0]
    mean = e.mean(axis=0)
    var_t = e.var(axis=0, ddof=1).mean()
    return float(mean.mean()), float(np.sqrt(mean.var(ddof=1) - var_t / k))


def test_effects_at_their_defaults_keep_the_reference_images_and_keys():
    spec = SensorSpec()
    explicit = SensorSpec(**{f: SensorSpec.model_fields[f].default for f in SENSOR_EFFECT_FIELDS})
    assert key_dump(explicit) == key_dump(spec)
    assert not any(f in key_dump(spec) for f in SENSOR_EFFECT_FIELDS) and not spec.has_effects
    rad = np.random.default_rng(0).uniform(0, 200, size=(48, 64)).astype(np.float32)
    ref = sm.expose(rad, 1.0, spec, sm.sensor_rng(1, 2, 0))
    # the effects path with nothing on gives the reference's bytes too
    metered = SensorSpec(auto_metering="histogram")
    assert metered.has_effects and "auto_metering" in key_dump(metered)
    assert np.array_equal(ref, sm.expose(rad, 1.0, metered, sm.sensor_rng(1, 2, 0)))
    assert not np.array_equal(ref, sm.expose(rad, 1.0, SensorSpec(prnu_pct=1.0), sm.sensor_rng(1, 2, 0)))


def test_prnu_and_dsnu_flat_field_statistics_match_the_configuration():
    spec = SensorSpec(exposure="fixed", prnu_pct=1.0, dsnu_e=4.0, dark_current_e_per_s=400.0, read_noise_e=5.0)
    shape = (160, 160)
    # DSNU: dark frames; 1 s of dark current lifts the signal clear of the clip at zero
    dark = _frames(spec, np.zeros(shape, np.float32), 1000.0, 48)
    mean_dark, sd_dark = _fixed_pattern_sd_e(dark, spec)
    assert abs(mean_dark / 400.0 - 1) < 0.02
    assert abs(sd_dark / spec.dsnu_e - 1) < 0.05, sd_dark
    # PRNU: a flat field at half full well; the dark pattern is removed in quadrature
    level = 10000.0 / (1000.0 * spec.responsivity_e_per_radiance_ms)
    flat = _frames(spec, np.full(shape, level, np.float32), 1000.0, 48)
    mean_flat, sd_flat = _fixed_pattern_sd_e(flat, spec)
    prnu = np.sqrt(sd_flat**2 - sd_dark**2) / (mean_flat - mean_dark)
    assert abs(prnu / (spec.prnu_pct / 100) - 1) < 0.05, prnu


def test_dark_current_grows_with_exposure_and_hot_pixels_have_their_fraction():
    spec = SensorSpec(exposure="fixed", dark_current_e_per_s=50.0, hot_pixel_fraction=1e-3, hot_pixel_e_per_s=5000.0)
    shape = (300, 300)
    zero = np.zeros(shape, np.float32)
    short, long_ = (_frames(spec, zero, t, 8).astype(float) / sm.dn_per_electron(spec) for t in (2000.0, 8000.0))
    maps = fx.defect_maps(spec, shape, 0)
    cold = maps.dark_e_per_s == 50.0
    assert abs(short.mean(axis=0)[cold].mean() / 100.0 - 1) < 0.02
    assert abs(long_.mean(axis=0)[cold].mean() / 400.0 - 1) < 0.02
    hot = ~cold
    assert abs(hot.mean() / 1e-3 - 1) < 0.25  # 90 expected hot pixels: a Poisson count
    assert abs(short.mean(axis=0)[hot].mean() / 10000.0 - 1) < 0.02


def test_maps_are_fixed_per_camera_and_independent_of_each_other():
    a = fx.defect_maps(SensorSpec(prnu_pct=1.0), (32, 32), 0)
    b = fx.defect_maps(SensorSpec(prnu_pct=1.0, dsnu_e=2.0), (32, 32), 0)
    right = fx.defect_maps(SensorSpec(prnu_pct=1.0), (32, 32), 1)
    other_camera = fx.defect_maps(SensorSpec(prnu_pct=1.0, defect_seed=9), (32, 32), 0)
    assert np.array_equal(a.gain, b.gain)  # turning DSNU on leaves the PRNU map as it was
    assert not np.array_equal(a.gain, right.gain) and not np.array_equal(a.gain, other_camera.gain)
    spec = SensorSpec(exposure="fixed", prnu_pct=2.0, shot_noise=False, read_noise_e=0.0)
    rad = np.full((32, 32), 50.0, np.float32)
    f0, f1 = (sm.expose(rad, 2.0, spec, sm.sensor_rng(0, i, 0)) for i in (0, 5))
    assert np.array_equal(f0, f1)  # without temporal noise two frames are the same pattern


@pytest.mark.parametrize("seed", range(5))
def test_blooming_conserves_charge_and_stays_in_its_column(seed):
    rng = np.random.default_rng(seed)
    fw = 1000.0
    e = rng.uniform(0, 900, size=(60, 40)).astype(np.float32)
    hot = rng.random(e.shape) < 0.02
    e[hot] = rng.uniform(1e3, 5e4, size=hot.sum())
    out, lost = fx.bloom_columns(e, fw)
    assert out.max() <= fw * (1 + 1e-6)
    assert abs(out.sum(dtype=np.float64) + lost - e.sum(dtype=np.float64)) < 1e-6 * e.sum(dtype=np.float64)
    clean = ~hot.any(axis=0)
    assert np.array_equal(out[:, clean], e[:, clean])
    assert np.all(out[~hot] >= e[~hot] - 1e-3)


def test_a_single_overflow_spreads_evenly_up_and_down():
    e = np.zeros((41, 3), np.float32)
    e[20, 1] = 9 * 100.0  # 8 full wells of excess
    out, lost = fx.bloom_columns(e, 100.0)
    assert lost == 0
    assert np.flatnonzero(out[:, 1]).tolist() == list(range(16, 25))
    assert np.all(out[16:25, 1] == 100.0) and not out[:, [0, 2]].any()
    edge = np.zeros((5, 1), np.float32)
    edge[0, 0] = 1000.0
    out, lost = fx.bloom_columns(edge, 100.0)
    assert out.sum() == 500 and lost == 500  # the upward half leaves the array at once, and 50 at the bottom


def test_smear_adds_the_column_light_over_the_transfer_time():
    spec = SensorSpec(exposure="fixed", smear_transfer_ms=2.0, shot_noise=False, read_noise_e=0.0, bit_depth=16)
    rad = np.zeros((100, 20), np.float32)
    rad[50, 7] = 100.0  # 100 * 10 ms * 60 = 60000 e- -> clipped, but its smear is not
    dn = sm.expose(rad, 10.0, spec, sm.sensor_rng(0, 0, 0)).astype(float) / sm.dn_per_electron(spec)
    expect = 60000.0 * 2.0 / 10.0 / 100
    assert np.allclose(np.delete(dn[:, 7], 50), expect, atol=0.6)
    assert not np.delete(dn, 7, axis=1).any()


def test_the_psf_and_the_halo_conserve_light_and_follow_their_shapes():
    rad = np.zeros((121, 161), np.float32)
    rad[60, 80] = 1e6
    blurred = fx.optics(rad, SensorSpec(psf_sigma_px=1.5))
    assert abs(blurred.sum() / 1e6 - 1) < 1e-4
    sd = np.sqrt((blurred * (np.arange(161) - 80.0) ** 2).sum() / blurred.sum())
    assert abs(sd / 1.5 - 1) < 0.02
    spec = SensorSpec(stray_light_fraction=0.01, stray_light_scale_px=2.0, stray_light_slope=-2.5)
    halo = fx.optics(rad, spec)
    assert halo.sum() <= 1e6 * (1 + 1e-4) and halo.sum() > 0.995 * 1e6
    k = fx.harvey_kernel((121, 161), 2.0, -2.5)
    assert abs(halo[60, 80 + 40] / (0.01 * 1e6 * k[120, 160 + 40]) - 1) < 1e-3
    r1, r2 = 10.0, 40.0
    shape_ratio = ((1 + (r2 / 2.0) ** 2) / (1 + (r1 / 2.0) ** 2)) ** (-2.5 / 2)
    assert abs(halo[60, 80 + 40] / halo[60, 80 + 10] / shape_ratio - 1) < 1e-3


def _scene() -> np.ndarray:
    rad = np.full((120, 160), 0.02, np.float32)
    yy, xx = np.mgrid[:120, :160]
    disc = (yy - 60) ** 2 + (xx - 80) ** 2 < 30**2
    rad[disc] = 40.0 + 20.0 * np.sin(xx / 7.0)[disc]
    return rad


@pytest.mark.parametrize("region", ["full", "centre"])
def test_histogram_metering_puts_the_percentile_on_target(region):
    spec = SensorSpec(auto_metering="histogram", auto_region=region, auto_percentile=95.0, auto_target=0.6)
    rad = _scene()
    t = sm.auto_exposure_ms(rad, spec)
    dn = sm.expose(rad, t, spec, sm.sensor_rng(0, 0, 0))
    level = np.percentile(fx.metering_region(dn, spec), 95.0)
    assert abs(level / (0.6 * 4095) - 1) < 0.05, level


def test_the_lagged_loop_starts_at_the_set_exposure_and_settles_on_target():
    spec = SensorSpec(auto_metering="histogram", auto_region="centre", auto_lag_frames=2, exposure_ms=0.2)
    meter = sm.ExposureMeter(spec)
    rad = _scene()
    levels, exposures = [], []
    for i in range(12):
        t = meter.exposure_for(i, rad)
        dn = sm.expose(rad, t, spec, sm.sensor_rng(0, i, 0))
        meter.observe(i, t, dn)
        exposures.append(t)
        levels.append(np.percentile(fx.metering_region(dn, spec), spec.auto_percentile))
    assert exposures[0] == exposures[1] == 0.2
    assert all(abs(v / (0.7 * 4095) - 1) < 0.05 for v in levels[-4:]), levels
    assert len(meter._seen) <= spec.auto_lag_frames
