import itertools

import numpy as np
import pytest

from harness.core import se3
from renderers.assets import build_target_model
from scenarios import trajectories as tr
from scenarios.library import library_names, load_spec
from scenarios.scenario import build_scenario


@pytest.fixture(scope="module")
def radarsat():
    return build_target_model("radarsat")


@pytest.mark.parametrize("name", library_names())
def test_library_scenarios_build(name):
    spec = load_spec(name, {"frames": 6})
    sc = build_scenario(spec, build_target_model(spec.target.mockup, spec.target.params))
    assert sc.n_frames == 6
    for i in range(sc.n_frames):
        t = sc.truth(i)
        np.testing.assert_allclose(t.T_left_target, sc.rig.T_left_right @ t.T_right_target, atol=1e-9)
        assert abs(np.linalg.norm(t.sun_dir_left) - 1) < 1e-9


def test_approach_ranges(radarsat):
    for name, r0, r1 in (("medium_approach", 20, 2), ("short_capture", 2, 0.2), ("full_approach", 20, 0.2)):
        sc = build_scenario(load_spec(name, {"frames": 5}), radarsat)
        assert abs(sc.truth(0).range_m - r0) < 1e-9 and abs(sc.truth(4).range_m - r1) < 1e-9
        ranges = [sc.truth(i).range_m for i in range(5)]
        assert all(a > b for a, b in itertools.pairwise(ranges))


def test_short_capture_sees_all_dots_and_looks_at_interface(radarsat):
    sc = build_scenario(load_spec("short_capture", {"frames": 4}), radarsat)
    for i in range(4):
        t = sc.truth(i)
        assert t.dots_visible_left.all(), i
        p = se3.transform_points(t.T_left_target, radarsat.T_target_interface[None, :3, 3])[0]
        assert np.linalg.norm(p[:2]) < 1e-9 and p[2] > 0  # interface on the optical axis


def test_fly_around_keeps_range(radarsat):
    sc = build_scenario(load_spec("sun_glare", {"frames": 7}), build_target_model("comms"))
    r = [sc.truth(i).range_centre_m for i in range(7)]
    np.testing.assert_allclose(r, 10.0, atol=1e-9)
    assert sc.truth(0).sun_phase_deg > 160


def test_cw_solution_satisfies_the_equations():
    n = tr.mean_motion_rad_s(500)
    t = np.linspace(0, 600, 6001)
    p = tr.cw_propagate(np.array([5.0, 20.0, 3.0]), np.array([0.01, -0.02, 0.005]), t, n)
    dt = t[1] - t[0]
    v = np.gradient(p, dt, axis=0)
    a = np.gradient(v, dt, axis=0)
    s = slice(5, -5)
    np.testing.assert_allclose(a[s, 0], 3 * n**2 * p[s, 0] + 2 * n * v[s, 1], atol=1e-7)
    np.testing.assert_allclose(a[s, 1], -2 * n * v[s, 0], atol=1e-7)
    np.testing.assert_allclose(a[s, 2], -(n**2) * p[s, 2], atol=1e-7)
    # on V-bar with zero velocity a chaser stays put (CW equilibrium)
    np.testing.assert_allclose(tr.cw_propagate(np.array([0, 30.0, 0]), np.zeros(3), t, n)[-1], [0, 30, 0])


def test_tumble_conserves_angular_momentum_and_energy():
    I = np.array([400.0, 900.0, 1000.0])
    w0 = np.radians([2.0, 0.5, 2.0])
    t = np.linspace(0, 120, 61)
    R, w = tr.torque_free_rotation(np.eye(3), w0, I, t, return_rates=True)
    H = np.einsum("nij,nj->ni", R, I * w)
    np.testing.assert_allclose(H, np.repeat(H[:1], len(t), axis=0), atol=1e-8 * np.linalg.norm(H[0]))
    E = 0.5 * np.sum(I * w**2, axis=1)
    np.testing.assert_allclose(E, E[0], rtol=1e-9)
    assert np.linalg.norm(w[-1] - w[0]) > 1e-3  # the body rates really do nutate


def test_eclipse_fraction():
    spec = load_spec("eclipse_transition", {"frames": 61})
    sc = build_scenario(spec, build_target_model("comms"))
    f = sc.sun_fraction
    assert f[0] == 1 and f[-1] == 0
    assert np.all(np.diff(f) <= 0) and 0 < f[29] < 1  # the 8 s penumbra before t = 30 s


def test_inertial_hold_turns_at_orbit_rate(radarsat):
    spec = load_spec("medium_approach", {"attitude": {"mode": "inertial_hold"}, "frames": 3})
    sc = build_scenario(spec, radarsat)
    n = tr.mean_motion_rad_s(spec.orbit.altitude_km)
    angle = se3.rotation_angle_deg(sc.T_world_target[-1][:3, :3] @ sc.T_world_target[0][:3, :3].T)
    assert abs(angle - np.degrees(n * spec.duration_s)) < 1e-9
