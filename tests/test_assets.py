import numpy as np
import pytest

from renderers.assets import MOCKUPS, build_target_model


@pytest.fixture(scope="module", params=["radarsat", "comms", "cubesat"])
def model(request):
    return build_target_model(request.param)


def test_registry_names():
    assert {"radarsat", "comms", "cubesat"} <= set(MOCKUPS.names())


def test_visual_target_has_asymmetric_dots(model):
    vt = model.visual_target
    dots = vt.dots_vt_m[:, :2]
    assert len(dots) >= 6
    # sorted distances to the other dots identify each dot: no isometry maps the set onto itself
    d = np.linalg.norm(dots[:, None] - dots[None], axis=-1)
    sig = np.sort(d, axis=1)
    for i in range(len(dots)):
        for j in range(i + 1, len(dots)):
            assert np.abs(sig[i] - sig[j]).max() > 0.02 * vt.plate_size_m[0], (i, j)
    # dots sit on the plate, inside it, facing +z of the visual-target frame
    assert np.all(np.abs(dots) + vt.dot_radii_m[:, None] < vt.plate_size_m[0] / 2)
    np.testing.assert_allclose(vt.normal_target, model.T_target_interface[:3, 2])


def test_surface_samples_lie_on_the_mesh(model):
    from harness.core.geometry import distance_to_mesh

    pts = model.surface_points_m[:200]
    assert distance_to_mesh(pts, model.triangles_m).max() < 1e-9
    np.testing.assert_allclose(np.linalg.norm(model.surface_normals, axis=1), 1.0, atol=1e-9)


def test_symmetries_start_with_identity(model):
    np.testing.assert_allclose(model.symmetries[0], np.eye(4))
    for S in model.symmetries:
        assert abs(np.linalg.det(S[:3, :3]) - 1) < 1e-9


def test_radarsat_is_elongated_along_x():
    m = build_target_model("radarsat")
    P = m.surface_points_m - m.surface_points_m.mean(0)
    w, v = np.linalg.eigh(np.cov(P.T))
    assert abs(v[0, -1]) > 0.99 and w[-1] > 3 * w[-2]


def test_scale_parameter():
    a, b = build_target_model("cubesat"), build_target_model("cubesat", {"scale": 2.0})
    np.testing.assert_allclose(b.bounding_radius_m, 2 * a.bounding_radius_m, rtol=1e-9)


@pytest.mark.parametrize("name", MOCKUPS.names())
def test_symmetries_equal_the_reference_without_the_box_test(name):
    """The box pre-test only skips rotations that the distance test rejects: the same symmetries."""
    from harness.core import se3
    from harness.core.geometry import distance_to_mesh
    from renderers.assets.mockups import cube_group, find_symmetries

    m = build_target_model(name, n_surface_points=3000)
    tri = m.vertices_m[m.faces]
    rng = np.random.default_rng(0)
    probe = m.surface_points_m[rng.choice(len(m.surface_points_m), size=400, replace=False)]
    ref = [np.eye(4)]
    for R in cube_group():  # the code before the box pre-test
        if np.allclose(R, np.eye(3)) or distance_to_mesh((probe @ R.T)[:16], tri).max() > 1e-3:
            continue
        if distance_to_mesh(probe @ R.T, tri).max() <= 1e-3:
            ref.append(se3.make_T(R, np.zeros(3)))
    assert np.array_equal(find_symmetries(m.surface_points_m, tri), np.stack(ref))
