import numpy as np

from renderers import sensor as sm
from scenarios.spec import SensorSpec


def test_flat_field_noise_and_saturation():
    spec = SensorSpec(exposure="fixed", exposure_ms=2.0, full_well_e=20000, read_noise_e=8.0, bit_depth=12)
    g = sm.dn_per_electron(spec)
    for L in (5.0, 40.0, 120.0):
        signal_e = L * 2.0 * spec.responsivity_e_per_radiance_ms
        dn = sm.expose(np.full((400, 400), L, np.float32), 2.0, spec, sm.sensor_rng(1, 0, 0)).astype(float)
        expected_std = np.sqrt((signal_e + spec.read_noise_e**2) * g**2 + 1 / 12)  # + quantisation
        assert abs(dn.mean() - signal_e * g) < 0.01 * signal_e * g
        assert abs(dn.std() / expected_std - 1) < 0.05, (L, dn.std(), expected_std)
    sat = sm.expose(np.full((50, 50), 1e4, np.float32), 2.0, spec, sm.sensor_rng(1, 0, 0))
    assert np.all(sat == 4095)


def test_sensor_is_bit_exact_per_seed_and_independent_across_streams():
    spec = SensorSpec()
    rad = np.random.default_rng(0).uniform(0, 100, size=(64, 64)).astype(np.float32)
    a = sm.expose(rad, 1.0, spec, sm.sensor_rng(7, 3, 0))
    b = sm.expose(rad, 1.0, spec, sm.sensor_rng(7, 3, 0))
    assert np.array_equal(a, b)
    for other in (sm.sensor_rng(7, 3, 1), sm.sensor_rng(7, 4, 0), sm.sensor_rng(8, 3, 0)):
        assert not np.array_equal(a, sm.expose(rad, 1.0, spec, other))
    seeds = {sm.render_seed(s, f, e) for s in (0, 1) for f in range(20) for e in (0, 1)}
    assert len(seeds) == 80


def test_auto_exposure_targets_the_percentile():
    spec = SensorSpec(auto_target=0.5, auto_percentile=99.0)
    rad = np.zeros((100, 100), np.float32)
    rad[40:60, 40:60] = 100.0
    t = sm.auto_exposure_ms(rad, spec)
    assert abs(100.0 * t * spec.responsivity_e_per_radiance_ms - 0.5 * spec.full_well_e) < 1e-6
    assert sm.auto_exposure_ms(np.zeros((8, 8), np.float32), spec) == spec.exposure_max_ms
