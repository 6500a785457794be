"""The closest-point grid against brute force (the slow, obviously correct reference)."""

import numpy as np
import pytest

from algorithms.model_index import build_grid, load_or_build_grid
from harness.core.geometry import closest_points_on_triangles, distance_to_mesh
from renderers.assets import build_target_model


def test_exact_pass_matches_brute_force_on_the_surface(radarsat, radarsat_grid, rng):
    p = radarsat.surface_points_m[rng.choice(len(radarsat.surface_points_m), 2000, replace=False)]
    p = p + rng.normal(0, 0.002, p.shape)
    d_ref = distance_to_mesh(p, radarsat.triangles_m)
    q, n, inside, faces = radarsat_grid.exact(p)
    d = np.linalg.norm(q - p, axis=1)
    assert inside.all()
    assert np.all(d >= d_ref - 1e-9)  # a point on the mesh is never closer than the closest
    assert np.mean(np.abs(d - d_ref) < 1e-9) > 0.99
    assert np.percentile(np.abs(d - d_ref), 99.9) < 5e-3
    # the returned point lies on the returned face
    on = closest_points_on_triangles(q, radarsat.triangles_m[faces])
    assert np.abs(on - q).max() < 1e-9
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)


def test_grid_lookup_is_within_a_cell(radarsat, radarsat_grid, rng):
    p = radarsat.surface_points_m[:3000] + rng.normal(0, 0.01, (3000, 3))
    q, _, inside = radarsat_grid.lookup(p)
    d_ref = distance_to_mesh(p, radarsat.triangles_m)
    excess = np.linalg.norm(q - p, axis=1) - d_ref
    assert inside.all()
    assert np.all(excess > -1e-9)
    assert np.percentile(excess, 95) < 1.5 * radarsat_grid.cell_m


def test_points_outside_the_grid_are_flagged(radarsat_grid):
    far = np.array([[100.0, 0, 0], [0, -50.0, 0]])
    assert not radarsat_grid.lookup(far)[2].any()


def test_cache_round_trip(radarsat, tmp_path):
    g1 = load_or_build_grid(radarsat, 0.2, 0.3, tmp_path)
    assert len(list(tmp_path.glob("grid-*.npz"))) == 1
    g2 = load_or_build_grid(radarsat, 0.2, 0.3, tmp_path)
    assert g1.shape == g2.shape and np.array_equal(g1.seed_of_cell, g2.seed_of_cell)
    (next(tmp_path.glob("grid-*.npz"))).write_bytes(b"damaged")
    g3 = load_or_build_grid(radarsat, 0.2, 0.3, tmp_path)  # rebuilt, not trusted
    assert np.array_equal(g1.faces_of_seed, g3.faces_of_seed)


def test_build_is_deterministic(radarsat):
    a, b = build_grid(radarsat, 0.25, 0.2), build_grid(radarsat, 0.25, 0.2)
    assert np.array_equal(a.sample_of_seed, b.sample_of_seed)


def test_padded_cells_read_what_the_unpadded_grid_holds(radarsat_grid, rng):
    """``cells`` (padded tables, inside from a table) against ``cells_reference`` (the grid's own
    tables, clamped): the same samples, faces and inside flags, for points in the grid, beyond
    each of its six faces and its corners, and NaN."""
    g = radarsat_grid
    lo = g.origin_m - 0.5 * g.cell_m
    hi = lo + np.array(g.shape) * g.cell_m
    span = hi - lo
    p = lo + rng.uniform(-0.3, 1.3, (20000, 3)) * span  # a quarter of them inside: 0.625 ** 3
    p[:50] = lo - rng.uniform(0, 3, (50, 3))  # beyond the low corner
    p[50:100] = hi + rng.uniform(0, 3, (50, 3))  # beyond the high corner
    p[100, 1] = np.nan
    cell, inside = g.cells(p)
    ref, inside_ref = g.cells_reference(p)
    assert 0.2 < inside.mean() < 0.3
    assert np.array_equal(inside, inside_ref)
    sample = g.sample_of_seed[g.seed_of_cell]
    assert np.array_equal(g._sample_of_cell[cell], sample[ref])
    assert np.array_equal(g._seed_of_cell[cell], g.seed_of_cell[ref])
    assert np.array_equal(g._face_of_cell[cell], g.face_of_sample[sample[ref]])


@pytest.mark.parametrize("name", ["radarsat", "comms", "cubesat"])
def test_compiled_closest_points_are_the_numpy_ones(name, rng):
    """``exact_fast`` and ``on_faces`` (compiled loops) against their numpy forms on seeded points:
    on the surface, 2 cm off it, far outside the grid, and NaN."""
    model = build_target_model(name)
    g = load_or_build_grid(model, model.bounding_radius_m / 100.0, 0.5)
    p = model.surface_points_m[rng.choice(len(model.surface_points_m), 5000)]
    p = p + rng.normal(0, 0.02, p.shape) * (rng.random((len(p), 1)) < 0.8)
    p[:50] = rng.uniform(-4, 4, (50, 3)) * model.bounding_radius_m
    p[50, 2] = np.nan
    q, n, inside, f = g.exact_fast(p)
    q_ref, n_ref, inside_ref, f_ref = g.exact_fast_numpy(p)
    ok = ~np.isnan(p).any(axis=1)
    assert np.array_equal(inside, inside_ref)
    assert np.array_equal(f[ok], f_ref[ok])
    np.testing.assert_allclose(q[ok], q_ref[ok], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(n[ok], n_ref[ok])
    assert np.isnan(q[~ok]).all() and np.isnan(q_ref[~ok]).all()
    faces = rng.integers(0, len(model.faces), len(p))  # any face, mostly far from the point
    q, n = g.on_faces(p[ok], faces[ok])
    q_ref, n_ref = g.on_faces_numpy(p[ok], faces[ok])
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(n, n_ref)
