"""The Earth and the Sun in rendered frames: the backdrop behind the target, the target's Earth fill
painted from the same function, the Earth's mask class, and a backdrop-free scene untouched."""

import numpy as np
import pytest

from harness import render_job
from renderers import backdrop as bd

pytestmark = [pytest.mark.render, pytest.mark.slow]

SMALL = {"frames": 3, "rig": {"width_px": 160, "height_px": 120}, "render": {"spp": 2}}


@pytest.fixture(scope="module")
def renderer():
    from renderers.mitsuba.renderer import MitsubaStereoRenderer

    sc = render_job.prepare("earth_rbar_above", SMALL)
    r = MitsubaStereoRenderer(sc, threads=1)
    r.set_frame(1)
    return r


def test_sky_pixels_are_the_backdrop_and_the_target_covers_it(renderer):
    sc = renderer.sc
    lum = renderer.render("left", 7)
    behind = renderer.backdrop.image(sc.rig.left, sc.T_target_left(1), bd.frame_geometry(sc, 1))
    _, label = renderer.cast_pixel_rays("left", 1)
    earth = label == len(renderer.material_names)
    assert earth.mean() > 0.5 and not (label == -1).any()  # looking nadir from 500 km: Earth everywhere
    # where no ray meets the target the pixel is the backdrop itself (the tracer adds nothing there)
    inner = earth & np.roll(earth, 1, 0) & np.roll(earth, -1, 0) & np.roll(earth, 1, 1) & np.roll(earth, -1, 1)
    np.testing.assert_allclose(lum[inner], behind[inner], rtol=1e-5)
    target = (label >= 0) & (label < len(renderer.material_names))
    assert target.sum() > 20


def test_the_earth_fill_is_painted_from_the_drawn_earth(renderer):
    mi, dr = renderer.mi, renderer.dr
    sc = renderer.sc
    fr = bd.frame_geometry(sc, 1)
    from renderers.mitsuba.scene import EARTH_MAP_HEIGHT

    all_dirs = bd.envmap_directions(EARTH_MAP_HEIGHT).reshape(-1, 3)
    lit = np.flatnonzero(renderer.backdrop.envmap_radiance(all_dirs, fr) > 0)
    dirs = all_dirs[np.concatenate([np.random.default_rng(0).choice(lit, 6), [0, len(all_dirs) // 3]])]
    emitter = renderer.scene.environment()
    si = dr.zeros(mi.SurfaceInteraction3f, len(dirs))
    si.wi = mi.Vector3f(*(mi.Float(-dirs[:, k]) for k in range(3)))
    got = np.asarray(emitter.eval(si))[0]
    want = renderer.backdrop.envmap_radiance(dirs, fr)
    assert (want > 0).sum() >= 6 and len(lit) > 0.2 * len(all_dirs)  # 68 deg of Earth below
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4)


def test_the_sun_disc_shows_where_the_sun_is():
    from renderers.mitsuba.renderer import MitsubaStereoRenderer

    small = {"frames": 2, "rig": {"width_px": 256, "height_px": 192}, "render": {"spp": 1}}
    sc = render_job.prepare("sun_glare", small)
    assert sc.spec.lighting.sun_disc
    r = MitsubaStereoRenderer(sc, threads=1)
    r.set_frame(0)
    lum = r.render("left", 3)
    behind = r.backdrop.image(sc.rig.left, sc.T_target_left(0), bd.frame_geometry(sc, 0))
    assert behind.max() > 1e6  # the disc is in view
    peak = np.unravel_index(np.argmax(behind), behind.shape)
    assert lum[peak] > 0.5 * behind[peak]
