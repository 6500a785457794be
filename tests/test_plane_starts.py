"""The close-range starts' geometry: a model's face orientations, a cloud's dominant plane."""

import numpy as np
import trimesh

from algorithms.plane_starts import dominant_plane, face_hypotheses, face_orientations, frame_with_x
from harness.core import se3
from harness.core.types import TargetModel


def _box_model(extents=(3.0, 1.2, 0.6)) -> TargetModel:
    box = trimesh.creation.box(extents=extents)
    return TargetModel(
        name="box",
        vertices_m=np.asarray(box.vertices, float),
        faces=np.asarray(box.faces),
        part_of_face=np.zeros(len(box.faces), int),
        part_names=("box",),
        surface_points_m=np.zeros((0, 3)),
        surface_normals=np.zeros((0, 3)),
        visual_target=None,
        T_target_interface=np.eye(4),
        symmetries=np.eye(4)[None],
    )


def test_a_box_has_six_face_orientations_largest_first():
    n = face_orientations(_box_model(), 10)
    assert n.shape == (6, 3)
    assert np.allclose(np.abs(n).max(axis=1), 1.0)  # each along an axis
    assert {tuple(np.round(v).astype(int)) for v in n} == {
        (1, 0, 0),
        (-1, 0, 0),
        (0, 1, 0),
        (0, -1, 0),
        (0, 0, 1),
        (0, 0, -1),
    }
    # by area: the 3 x 1.2 faces (normal z), then the 3 x 0.6 (y), then the 1.2 x 0.6 (x)
    assert list(np.abs(n).argmax(axis=1)) == [2, 2, 1, 1, 0, 0]
    assert len(face_orientations(_box_model(), 2)) == 2


def test_the_dominant_plane_is_found_and_faces_the_camera(rng):
    R = se3.random_rotation(rng)
    normal = R[:, 2] * (-1 if R[2, 2] > 0 else 1)  # towards the camera (z forward)
    centre = np.array([0.3, -0.2, 4.0])
    u, v = R[:, 0], R[:, 1]
    plane = centre + rng.uniform(-1, 1, (700, 1)) * u + rng.uniform(-1, 1, (700, 1)) * v
    plane += rng.normal(0, 0.005, plane.shape)
    clutter = centre + rng.uniform(-1, 1, (300, 3))
    n, fraction, c = dominant_plane(np.vstack([plane, clutter]), 0.02, rng)
    assert n @ normal > np.cos(np.radians(1.0))
    assert 0.7 <= fraction < 0.8
    assert np.linalg.norm(c - centre) < 0.1


def test_frame_with_x_is_a_rotation_led_by_the_axis(rng):
    for _ in range(20):
        a = rng.normal(size=3)
        R = frame_with_x(a)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(R), 1.0)
        assert np.allclose(R[0], a / np.linalg.norm(a))


def _face_on_view(model, normal: np.ndarray, rng, range_m: float = 5.0):
    """T_cam_target with the model's face of outward ``normal`` towards the camera (random roll),
    and a single-view cloud of it cropped to a 40 x 30 deg field of view."""
    from scenarios.clouds import sample_cloud

    a = rng.uniform(0, 2 * np.pi)
    C = np.array([[0, 0, -1], [np.cos(a), -np.sin(a), 0], [-np.sin(a), -np.cos(a), 0]]).T  # x onto -z
    T = se3.make_T(C @ frame_with_x(normal), np.array([0, 0, range_m]) + rng.uniform(-0.3, 0.3, 3))
    p = sample_cloud(model, T, 2000, rng, view="single")
    return T, p[(np.abs(p[:, 0] / p[:, 2]) < 0.36) & (np.abs(p[:, 1] / p[:, 2]) < 0.27)]


def _near(hyps, T, deg=10.0, m=0.3) -> bool:
    """Some pose of ``hyps`` lies within ``deg`` and ``m`` of ``T``."""
    return any(
        se3.rotation_angle_deg(H[:3, :3].T @ T[:3, :3]) < deg and np.linalg.norm(H[:3, 3] - T[:3, 3]) < m for H in hyps
    )


def test_face_starts_reach_close_face_on_views_that_the_pca_starts_miss(model_cache):
    """The comms mockup 5 m from one of its faces, the view cropped to the camera's field: the
    plane's starts put one within 10 deg / 30 cm of the truth on most views (measured 10 of 12),
    the PCA starts on few (1 of 12)."""
    from algorithms.acquisition import VoxelAcquisition, VoxelAcquisitionConfig, pca_frame
    from algorithms.plane_starts import build_face_templates
    from renderers.assets import build_target_model

    model = build_target_model("comms")
    tp = build_face_templates(model, 6, 36, 40.0)
    acq = VoxelAcquisition(VoxelAcquisitionConfig(data_axes=3, voxels_per_radius=10), model, cache_dir=model_cache)
    rng = np.random.default_rng(3)
    face_hits = pca_hits = 0
    n = 12
    for _ in range(n):
        T, p = _face_on_view(model, tp.frames[rng.integers(len(tp.frames)), 0], rng)
        normal, _, centre = dominant_plane(p, 0.05, rng)
        face_hits += _near([H for H, _, _ in face_hypotheses(p, normal, centre, 0.05, tp, 4)], T)
        c, R = pca_frame(p)
        pca = [H for k in range(3) for H, _, _ in acq._hypotheses(p, c, R[[k, (k + 1) % 3, (k + 2) % 3]], k)]
        pca_hits += _near(pca, T)
    assert face_hits >= 0.7 * n
    assert pca_hits <= 0.4 * n


def test_the_acquisition_adds_the_face_starts_only_within_plane_within_radii(model_cache):
    """``plane_faces`` with ``plane_within_radii`` 2: starts from the plane on a face-on view at 5 m
    (the comms mockup's radius is 4.75 m), one of them near the truth, none on the same view moved
    out to 12 m; each start is a proper rigid motion."""
    from algorithms.acquisition import VoxelAcquisition, VoxelAcquisitionConfig
    from renderers.assets import build_target_model

    model = build_target_model("comms")
    cfg = VoxelAcquisitionConfig(plane_faces=6, plane_within_radii=2.0, voxels_per_radius=10)
    acq = VoxelAcquisition(cfg, model, cache_dir=model_cache)
    rng = np.random.default_rng(5)
    T, p = _face_on_view(model, face_orientations(model, 1)[0], rng)
    near = acq._plane_hypotheses(p)
    assert 0 < len(near) <= cfg.plane_keep
    assert _near([H for H, _, _ in near], T)  # the kept starts (by inliers) still hold one near the truth
    for H, _, (group, _) in near:
        assert np.allclose(H[:3, :3] @ H[:3, :3].T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(H[:3, :3]), 1)
        assert group >= 3  # labelled apart from the PCA starts' data axes 0-2
    far = p + np.array([0.0, 0.0, 7.0])
    assert acq._plane_hypotheses(far) == []
