"""Pose tracking speed and accuracy on identical clouds, one thread each, printed as ratios:
our grid ICP (point-to-plane default, the same with the numpy closest points in place of the
compiled kernels, and the seed's point-to-point) against small_gicp's PLANE_ICP
and Open3D's point-to-plane ICP (both optional: skipped with a note when not installed).

Each case: points sampled from the radarsat mockup (2 mm noise) at a random pose ~12 m ahead and a
start pose up to 10 cm / 5 deg off. Peers register against dense model samples with normals, with
their model structure (k-d tree, normals) built once, as ours is.

    .venv/bin/python benchmarks/tracking.py [--cases 100]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from algorithms.model_index import load_or_build_grid, sample_surface  # noqa: E402
from algorithms.tracking import GridICP, GridICPConfig  # noqa: E402
from harness.core import se3  # noqa: E402
from renderers.assets import build_target_model  # noqa: E402
from tests.test_tracking import perturbed  # noqa: E402

REPEATS = 3


def cases(model, n_points, n_cases, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_cases):
        T = se3.make_T(se3.random_rotation(rng), rng.uniform(-1, 1, 3) + np.array([0, 0, 12.0]))
        idx = rng.choice(len(model.surface_points_m), n_points, replace=False)
        p = se3.transform_points(T, model.surface_points_m[idx]) + rng.normal(0, 0.002, (n_points, 3))
        out.append((p, T, perturbed(T, rng)))
    return out


class NumpyClosest:
    """The grid with its numpy closest points (``exact_fast_numpy``, ``on_faces_numpy``) in place of
    the compiled kernels: what the kernels buy, in the same run."""

    def __init__(self, grid):
        self.grid = grid

    def __getattr__(self, name):
        return getattr(self.grid, name)

    def exact_fast(self, p):
        return self.grid.exact_fast_numpy(p)

    def on_faces(self, p, faces):
        return self.grid.on_faces_numpy(p, faces)


def ours(model, grid, error):
    icp = GridICP(GridICPConfig(error=error, max_iterations=60 if error == "point_to_point" else 30), model, grid=grid)
    return lambda p, T0: icp.track(p, T0).T_cam_target


def small_gicp_method(dense, normals):
    import small_gicp

    target = small_gicp.PointCloud(dense)
    tree = small_gicp.KdTree(target, num_threads=1)
    small_gicp.estimate_normals(target, tree, num_neighbors=20, num_threads=1)

    def run(p, T0):
        src = small_gicp.PointCloud(p)
        # target = model frame, source = camera frame: T_target_source = T_target_cam
        r = small_gicp.align(
            target,
            src,
            tree,
            se3.invert(T0),
            registration_type="PLANE_ICP",
            max_correspondence_distance=0.5,
            num_threads=1,
            max_iterations=50,
            rotation_epsilon=1e-6,
            translation_epsilon=1e-7,
        )
        return se3.invert(r.T_target_source)

    return run


def open3d_method(dense, normals):
    import open3d as o3d

    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(dense))
    target.normals = o3d.utility.Vector3dVector(normals)
    est = o3d.pipelines.registration.TransformationEstimationPointToPlane()
    crit = o3d.pipelines.registration.ICPConvergenceCriteria(1e-9, 1e-9, 50)

    def run(p, T0):
        src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
        r = o3d.pipelines.registration.registration_icp(src, target, 0.5, se3.invert(T0), est, crit)
        return se3.invert(np.asarray(r.transformation))

    return run


def measure(fn, data):
    fn(*data[0][::2])  # warm up
    et, er, dt = [], [], []
    for p, T, T0 in data:
        best = np.inf
        for _ in range(REPEATS):  # best of a few runs: this VM's timings are noisy
            t0 = time.perf_counter()
            Te = fn(p, T0)
            best = min(best, time.perf_counter() - t0)
        dt.append(best)
        et.append(np.linalg.norm(Te[:3, 3] - T[:3, 3]))
        er.append(se3.rotation_angle_deg(Te[:3, :3].T @ T[:3, :3]))
    et, er = np.array(et), np.array(er)
    return {
        "hz": 1.0 / np.median(dt),
        "t_mm": 1e3 * np.median(et),
        "r_deg": np.median(er),
        "ok": np.mean((et < 1e-3) & (er < 0.05)),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--peer-spacing-m", type=float, default=0.01, help="spacing of the peers' model samples")
    args = ap.parse_args()
    model = build_target_model("radarsat")
    grid = load_or_build_grid(model, model.bounding_radius_m / 100.0, 0.5)
    dense, face = sample_surface(model, args.peer_spacing_m)
    tri = model.triangles_m[face]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-15)
    methods = {
        "grid_icp (point_to_plane)": ours(model, grid, "point_to_plane"),
        "grid_icp (seed point_to_point)": ours(model, grid, "point_to_point"),
        "grid_icp (p2plane, numpy closest)": ours(model, NumpyClosest(grid), "point_to_plane"),
    }
    for name, mod, make in (
        ("small_gicp PLANE_ICP", "small_gicp", small_gicp_method),
        ("open3d point-to-plane", "open3d", open3d_method),
    ):
        if importlib.util.find_spec(mod) is None:
            print(f"# {name}: not installed (pip install {mod.replace('_', '-')}), skipped")
        else:
            methods[name] = make(dense, nrm)
    print(
        f"# {args.cases} cases per size (best of {REPEATS} runs each, median over cases), 2 mm noise, start <= "
        "10 cm / 5 deg, one thread; dense peer model "
        f"{len(dense)} points"
    )
    print(
        f"{'points':>6}  {'method':<32} {'Hz':>8} {'median t mm':>12} {'median deg':>11} {'<1mm&<0.05deg':>14} "
        f"{'speed vs small_gicp':>20}"
    )
    for n in (1000, 4000):
        data = cases(model, n, args.cases)
        res = {name: measure(fn, data) for name, fn in methods.items()}
        ref = res.get("small_gicp PLANE_ICP")
        for name, r in res.items():
            ratio = f"{r['hz'] / ref['hz']:.2f}x" if ref else "n/a"
            print(
                f"{n:>6}  {name:<32} {r['hz']:>8.0f} {r['t_mm']:>12.3f} {r['r_deg']:>11.4f} {100 * r['ok']:>13.0f}% "
                f"{ratio:>20}"
            )


if __name__ == "__main__":
    main()
