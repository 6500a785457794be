"""The Earth and the Sun behind the target, checked against geometry computed here independently."""

import math

import numpy as np
import pytest

from harness.core import se3
from harness.core.camera import CameraIntrinsics
from renderers import backdrop as bd
from scenarios.spec import EarthViewSpec, LightingSpec
from scenarios.trajectories import R_EARTH_M

INTR = CameraIntrinsics.from_hfov(1024, 768, 40.0)
GEO_KM = 35786.0


def _nadir_camera(height_m: float = 20.0) -> np.ndarray:
    """T_target_cam of a camera ``height_m`` above the target (LVLH +x) looking down (-x)."""
    return se3.look_at(np.array([height_m, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]))


def _frame(altitude_km: float, sun_dir: np.ndarray, sun_fraction: float = 1.0) -> bd.BackdropFrame:
    centre = np.array([-(R_EARTH_M + altitude_km * 1e3), 0.0, 0.0])
    return bd.BackdropFrame(centre, sun_dir / np.linalg.norm(sun_dir), sun_fraction, np.eye(3))


def test_the_earth_disc_has_its_geometric_centre_and_radius():
    lighting = LightingSpec(earth_view=EarthViewSpec(texture="uniform", ocean_glint=False), earth_albedo=0.3)
    back = bd.Backdrop(lighting)
    T = _nadir_camera()
    img = back.image(INTR, T, _frame(GEO_KM, np.array([1.0, 0.0, 0.0])), supersample=1, coarse_step=1)
    disc = img > 0
    v, u = np.nonzero(disc)
    # independent: the Earth's centre projected, and a sphere's image on the optical axis
    d = R_EARTH_M + GEO_KM * 1e3 + 20.0
    c = INTR.project(se3.transform_points(se3.invert(T), np.array([[-(d - 20.0), 0.0, 0.0]])))[0]
    r_px = INTR.fx_px * math.tan(math.asin(R_EARTH_M / d))
    assert abs(u.mean() - c[0]) < 1.0 and abs(v.mean() - c[1]) < 1.0
    assert abs(math.sqrt(disc.sum() / math.pi) / r_px - 1) < 0.01


def test_a_uniform_patch_has_lambert_radiance():
    lighting = LightingSpec(earth_view=EarthViewSpec(texture="uniform", ocean_glint=False), earth_albedo=0.3)
    back = bd.Backdrop(lighting)
    sun = np.array([0.8, 0.3, 0.52])
    fr = _frame(500.0, sun)
    T = _nadir_camera()
    img = back.image(INTR, T, fr, supersample=1, coarse_step=1)
    # independent: intersect the pixel's ray with the sphere here
    for uv in ((100, 100), (900, 650), (512, 40)):
        ray = T[:3, :3] @ INTR.rays(np.array([uv], float))[0]
        ray /= np.linalg.norm(ray)
        o = T[:3, 3]
        c = fr.earth_centre_t
        b = ray @ (o - c)
        t = -b - math.sqrt(b * b - ((o - c) @ (o - c) - R_EARTH_M**2))
        n = (o + t * ray - c) / R_EARTH_M
        expect = 0.3 * 1361.0 * max(n @ fr.sun_dir_t, 0) / math.pi
        assert abs(img[uv[1], uv[0]] / expect - 1) < 0.05, (uv, img[uv[1], uv[0]], expect)


def test_the_night_side_is_dark_and_the_terminator_crosses_the_disc():
    lighting = LightingSpec(earth_view=EarthViewSpec(texture="uniform", ocean_glint=False))
    back = bd.Backdrop(lighting)

    # Sun at right angles to the line of sight: half the disc lit
    def exact(sun):
        return back.image(INTR, _nadir_camera(), _frame(GEO_KM, np.array(sun)), supersample=1, coarse_step=1)

    img = exact([0.0, 1.0, 0.0])
    disc = exact([1.0, 0.0, 0.0]) > 0
    lit = (img > 0) & disc
    assert 0.4 < lit.sum() / disc.sum() < 0.6


def test_the_sun_disc_has_its_angular_size_position_and_radiance():
    lighting = LightingSpec(sun_disc=True)
    back = bd.Backdrop(lighting)
    T = se3.look_at(np.zeros(3), np.array([0.0, 10.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    sun = np.array([0.05, 1.0, 0.03])
    img = back.image(INTR, T, _frame(500.0, sun), supersample=8)
    L = bd.sun_radiance(1361.0)
    area_px = img.sum() / L
    r_rad = math.sqrt(area_px / math.pi) / INTR.fx_px  # small angles: px / f
    assert abs(r_rad / math.radians(0.2666) - 1) < 0.05
    c = INTR.project((se3.invert(T)[:3, :3] @ (sun / np.linalg.norm(sun)))[None])[0]
    v, u = np.mgrid[: img.shape[0], : img.shape[1]]
    assert abs((img * u).sum() / img.sum() - c[0]) < 1.0 and abs((img * v).sum() / img.sum() - c[1]) < 1.0
    # its irradiance is the solar constant
    solid_angle_px = 1.0 / INTR.fx_px**2
    assert abs(img.sum() * solid_angle_px / 1361.0 - 1) < 0.02
    assert back.image(INTR, T, _frame(500.0, sun, sun_fraction=0.0)).max() == 0


def test_the_glint_sits_at_the_mirror_point():
    fr = _frame(500.0, np.array([1.0, 0.0, 0.3]))
    n = np.array([[1.0, 0.0, 0.0]])
    s = fr.sun_dir_t[None]
    mirror = (2 * (n @ s.T) * n - s) / np.linalg.norm(2 * (n @ s.T) * n - s)
    off = np.array([[1.0, 1.0, 0.0]]) / math.sqrt(2.0)  # 45 deg off the mirror direction
    assert bd.ocean_glint(n, mirror, s, 7.0)[0] > 20 * bd.ocean_glint(n, off, s, 7.0)[0]


def test_procedural_maps_have_their_fractions():
    spec = EarthViewSpec(land_fraction=0.3, clouds_fraction=0.4, texture_seed=5)
    albedo, cloud = bd.surface_maps(spec, 0.3, h=128)
    _, lat = bd._latlong_units(128)
    w = np.cos(lat)  # equal-area weights
    land = (albedo > bd.OCEAN_ALBEDO + 1e-6).ravel() & (np.abs(lat.ravel()) < math.radians(bd.ICE_LATITUDE_DEG))
    assert albedo.min() >= 0.05 and albedo.max() <= 0.6
    assert 0.2 < (land * w.ravel()).sum() / w.sum() < 0.4
    assert 0.3 < (cloud.ravel() * w.ravel()).sum() / w.sum() < 0.5
    again, _ = bd.surface_maps(EarthViewSpec(land_fraction=0.3, clouds_fraction=0.4, texture_seed=5), 0.3, h=128)
    assert np.array_equal(albedo, again)


@pytest.mark.render
def test_envmap_directions_are_mitsubas():
    from renderers.mitsuba.llvm import load_mitsuba

    mi = load_mitsuba("llvm_ad_rgb", 1)
    import drjit as dr

    h = 16
    dirs = bd.envmap_directions(h)
    rng = np.random.default_rng(0)
    for r, c in rng.integers([0, 0], [h, 2 * h], size=(6, 2)):
        img = np.zeros((h, 2 * h, 3), np.float32)
        img[r, c] = 1.0
        env = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(img)})
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wi = mi.Vector3f(*(float(x) for x in -dirs[r, c]))
        assert np.asarray(env.eval(si))[0, 0] == pytest.approx(1.0, abs=1e-4), (r, c)
        p = mi.traverse(env)
        padded = np.concatenate([img[:, -1:], img, img[:, :1]], axis=1)
        assert np.array_equal(np.asarray(p["data"]), padded)  # the layout the renderer writes


@pytest.mark.parametrize("altitude_km", [500.0, GEO_KM])
def test_the_interpolated_backdrop_is_the_exact_one(altitude_km):
    lighting = LightingSpec(earth_view=EarthViewSpec(texture_seed=2), sun_disc=True)
    back = bd.Backdrop(lighting)
    T = _nadir_camera()
    # the Sun low over the limb, in view at GEO: both edges cross the image
    fr = _frame(altitude_km, np.array([-0.98, 0.15, 0.12]) if altitude_km > 1e4 else np.array([0.7, 0.4, 0.3]))
    fast = back.image(INTR, T, fr)
    exact = back.image(INTR, T, fr, coarse_step=1)
    scale = np.percentile(exact[exact > 0], 99) if (exact > 0).any() else 1.0
    assert np.abs(fast - exact).max() / scale < 0.01
    assert np.abs(fast - exact).mean() / scale < 1e-3
