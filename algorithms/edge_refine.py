"""Joint refinement of a tracked pose by its points and the image's edges (medium range).

Sparse stereo pins a pose poorly in some directions: at 15-20 m the depth noise is 0.2 m for a
quarter pixel of disparity (0.3 m baseline), and a target seen face on leaves the turns about the
camera's x and z axes nearly free to point-to-plane ICP (the smallest over the largest eigenvalue
of its normal matrix: 0.4-1.6 % on make demo's 19-10 m frames, where ICP from the truth ends
0.3-3.7 deg off). The left image pins exactly those directions: a turn about the line of sight
moves every crease in the image, a turn about x moves the far ones against the near ones.

``refine_with_edges`` takes a few Gauss-Newton steps on the sum of

- the point-to-plane residuals of the stereo points (closest points from the tracker's grid,
  within the gate), each of variance ``sigma_p^2`` (their robust spread at the start pose), and
- the distances (px) from the model's visible crease samples, projected at the pose, to the
  nearest Canny edge of the left image (the distance transform of ``EdgeScorer``, read bilinearly,
  with its gradient), each of variance ``sigma_e_px^2``, Huber-weighted, beyond ``tau_px`` dropped:
  the chamfer matching of Barrow et al. (1977) as a least-squares term, as in edge-based trackers
  (Drummond and Cipolla's RAPiD-style trackers, 2002).

The pose is perturbed on the left, in the camera frame: ``T = exp(xi) T0``, ``xi = (omega, v)``.
The result is kept only when it lowers the joint cost it was started from (with the closest points
and edge distances recomputed there) and moves less than ``max_step_deg`` / ``max_step_frac`` of
the range; otherwise the start pose is returned unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harness.core import se3
from harness.core.camera import CameraIntrinsics

HUBER_PX = 1.5  # edge residuals beyond this are down-weighted (Huber)


@dataclass(frozen=True)
class EdgeRefineResult:
    T_cam_target: np.ndarray  # (4, 4) the refined pose, or the start pose when not kept
    kept: bool
    cost_start: float
    cost_end: float
    n_points: int
    n_edges: int


def _bilinear(img: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``img`` (H, W) read bilinearly at (u, v) (px, inside [0, W - 1] x [0, H - 1])."""
    return _Bilinear(u, v, img.shape).read(img)


class _Bilinear:
    """The corners and weights of bilinear reads at (u, v) (px) in images of ``shape`` (H, W),
    computed once for the several maps read at the same pixels (a distance map and its gradient);
    each read is the same arithmetic, in the same order, as one ``_bilinear`` call."""

    def __init__(self, u: np.ndarray, v: np.ndarray, shape: tuple[int, int]):
        u0 = np.minimum(np.floor(u).astype(np.intp), shape[1] - 2)
        v0 = np.minimum(np.floor(v).astype(np.intp), shape[0] - 2)
        self.a, self.b = u - u0, v - v0
        self.a1, self.b1 = 1 - self.a, 1 - self.b
        self.i00, self.w = v0 * shape[1] + u0, shape[1]

    def read(self, img: np.ndarray) -> np.ndarray:
        f, i, w, a, b, a1, b1 = img.ravel(), self.i00, self.w, self.a, self.b, self.a1, self.b1
        return f[i] * a1 * b1 + f[i + 1] * a * b1 + f[i + w] * a1 * b + f[i + w + 1] * a * b

    def subset(self, keep: np.ndarray) -> _Bilinear:
        out = object.__new__(_Bilinear)
        out.a, out.b, out.a1, out.b1, out.i00, out.w = (
            self.a[keep],
            self.b[keep],
            self.a1[keep],
            self.b1[keep],
            self.i00[keep],
            self.w,
        )
        return out


def point_terms(grid, points_cam_m: np.ndarray, T: np.ndarray, gate_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Point-to-plane residuals (K,) m and their Jacobians (K, 6) w.r.t. ``xi`` at pose ``T`` for the
    points (N, 3, camera frame) whose closest model point lies within ``gate_m``."""
    return _point_terms(_lookup(grid, points_cam_m, T), T, gate_m)


def _lookup(grid, points_cam_m: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, ...]:
    """(closest model points (N, 3), their normals, inside (N,), point-to-plane residuals (N,) m),
    target frame, of the points at ``T``: what the residuals and their Jacobians both start from."""
    p_t = se3.transform_points(se3.invert(T), points_cam_m)
    m, n, inside = grid.lookup(p_t)
    return m, n, inside, np.einsum("ij,ij->i", p_t - m, n)


def _point_terms(looked, T: np.ndarray, gate_m: float) -> tuple[np.ndarray, np.ndarray]:
    m, n, inside, r = looked
    ok = inside & (np.abs(r) <= gate_m)
    R = T[:3, :3]
    n_c = n[ok] @ R.T
    m_c = m[ok] @ R.T + T[:3, 3]
    J = -np.hstack([np.cross(m_c, n_c), n_c])
    return r[ok], J


def edge_terms(
    samples_m: np.ndarray,
    normals: np.ndarray,
    T: np.ndarray,
    intr: CameraIntrinsics,
    dist: np.ndarray,
    grad: tuple[np.ndarray, np.ndarray],
    tau_px: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Distances (K,) px from the visible crease samples (M, 3, target frame; ``normals`` (M, 2, 3)
    of their faces) projected at ``T`` to the image's nearest edge, and their Jacobians (K, 6)."""
    return _edge_terms(_seen(samples_m, normals, T, intr, dist), intr, grad, tau_px)


def _seen(samples_m, normals, T, intr: CameraIntrinsics, dist: np.ndarray):
    """(camera-frame points (K, 3), their bilinear reads, the distance map read there (K,) px) of
    the visible crease samples at ``T``: what the edge distances and their Jacobians both start from."""
    X, u, v = _visible(samples_m, normals, T, intr, dist.shape)
    at = _Bilinear(u, v, dist.shape)
    return X, at, at.read(dist)


def _edge_terms(seen, intr: CameraIntrinsics, grad: tuple[np.ndarray, np.ndarray], tau_px: float):
    X, at, d = seen
    near = d < tau_px
    X, d, at = X[near], d[near], at.subset(near)
    Z = X[:, 2]
    gu, gv = at.read(grad[0]), at.read(grad[1])
    # d(dist)/dX through the pinhole projection
    dX = np.column_stack(
        [gu * intr.fx_px / Z, gv * intr.fy_px / Z, -(gu * intr.fx_px * X[:, 0] + gv * intr.fy_px * X[:, 1]) / Z**2]
    )
    # X' = X + omega x X + v: dX'/domega = -[X]x, dX'/dv = I
    J = np.hstack([np.cross(X, dX), dX])
    return d, J


def point_residuals(grid, points_cam_m: np.ndarray, T: np.ndarray, gate_m: float) -> np.ndarray:
    """Point-to-plane residuals (N,) m of every point at ``T``, ``gate_m`` where the closest model
    point is beyond the gate or outside the grid (the cost of a point that left its gate)."""
    return _residuals(_lookup(grid, points_cam_m, T), gate_m)


def _residuals(looked, gate_m: float) -> np.ndarray:
    _, _, inside, r = looked
    return np.where(inside, np.minimum(np.abs(r), gate_m), gate_m)


def edge_distances(
    samples_m: np.ndarray, normals: np.ndarray, T: np.ndarray, intr: CameraIntrinsics, dist: np.ndarray, tau_px: float
) -> np.ndarray:
    """Distances (K,) px, truncated at ``tau_px``, of every visible crease sample inside the image."""
    return np.minimum(_seen(samples_m, normals, T, intr, dist)[2], tau_px)


def _visible(samples_m, normals, T, intr: CameraIntrinsics, shape) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera-frame points (K, 3) and pixels (u, v) of the crease samples with a face towards the
    camera, in front of it and inside the image (``shape`` (H, W))."""
    eye = se3.invert(T)[:3, 3]
    facing = np.any(np.einsum("nkj,nj->nk", normals, eye - samples_m) > 0, axis=1)
    X = se3.transform_points(T, samples_m[facing])  # the facing ones only: about half
    X = X[X[:, 2] > 0.05]
    u = intr.fx_px * X[:, 0] / X[:, 2] + intr.cx_px
    v = intr.fy_px * X[:, 1] / X[:, 2] + intr.cy_px
    h, w = shape
    inside = (u >= 0) & (v >= 0) & (u <= w - 1) & (v <= h - 1)
    return X[inside], u[inside], v[inside]


def _huber_w(r: np.ndarray, k: float) -> np.ndarray:
    a = np.abs(r)
    return np.where(a <= k, 1.0, k / np.maximum(a, 1e-12))


def _huber_cost(r: np.ndarray, k: float) -> float:
    a = np.abs(r)
    return float(np.sum(np.where(a <= k, 0.5 * a**2, k * (a - 0.5 * k))))


def refine_with_edges(
    T0: np.ndarray,
    points_cam_m: np.ndarray,
    grid,
    samples_m: np.ndarray,
    normals: np.ndarray,
    intr: CameraIntrinsics,
    dist: np.ndarray,
    grad: tuple[np.ndarray, np.ndarray],
    *,
    gate_m: float,
    sigma_e_px: float = 2.0,
    tau_px: float = 4.0,
    iterations: int = 5,
    max_step_deg: float = 3.0,
    max_step_frac: float = 0.01,
) -> EdgeRefineResult:
    """Gauss-Newton on the joint point + edge cost from ``T0`` (module doc); shapes: points (N, 3)
    camera frame, m; crease samples (M, 3) target frame, m; ``dist``/``grad`` (H, W) px."""
    looked0 = _lookup(grid, points_cam_m, T0)  # T0's closest points and image reads: for its cost and its step
    r0, J0 = _point_terms(looked0, T0, gate_m)
    if len(r0) < 6:
        return EdgeRefineResult(T0, False, np.nan, np.nan, len(r0), 0)
    sigma_p = max(1.4826 * float(np.median(np.abs(r0 - np.median(r0)))), 1e-4)
    k_p = 1.5 * sigma_p
    seen0 = _seen(samples_m, normals, T0, intr, dist)

    def cost(rp: np.ndarray, seen) -> tuple[float, int]:
        de = np.minimum(seen[2], tau_px)
        return _huber_cost(rp, k_p) / sigma_p**2 + _huber_cost(de, HUBER_PX) / sigma_e_px**2, len(de)

    c_start, n_e_start = cost(_residuals(looked0, gate_m), seen0)
    T = T0
    for it in range(iterations):
        rp, Jp = (r0, J0) if it == 0 else point_terms(grid, points_cam_m, T, gate_m)
        de, Je = _edge_terms(seen0 if it == 0 else _seen(samples_m, normals, T, intr, dist), intr, grad, tau_px)
        wp = _huber_w(rp, k_p) / sigma_p**2
        we = _huber_w(de, HUBER_PX) / sigma_e_px**2
        H = (Jp * wp[:, None]).T @ Jp + (Je * we[:, None]).T @ Je
        g = (Jp * wp[:, None]).T @ rp + (Je * we[:, None]).T @ de
        try:
            xi = -np.linalg.solve(H + 1e-9 * np.trace(H) * np.eye(6), g)
        except np.linalg.LinAlgError:
            break
        T = se3.make_T(se3.so3_exp(xi[:3]), xi[3:]) @ T
        if np.linalg.norm(xi[:3]) < 1e-5 and np.linalg.norm(xi[3:]) < 1e-5:
            break
    c_end, n_e = cost(point_residuals(grid, points_cam_m, T, gate_m), _seen(samples_m, normals, T, intr, dist))
    range_m = float(np.linalg.norm(T0[:3, 3]))
    moved_m = float(np.linalg.norm(T[:3, 3] - T0[:3, 3]))
    turned = se3.rotation_angle_deg(T0[:3, :3].T @ T[:3, :3])
    kept = bool(c_end < c_start and turned <= max_step_deg and moved_m <= max_step_frac * range_m and n_e >= 6)
    return EdgeRefineResult(T if kept else T0, kept, c_start, c_end, len(r0), n_e_start)


def refine_on_image(
    T0: np.ndarray,
    points_cam_m: np.ndarray,
    grid,
    scorer,
    intr: CameraIntrinsics,
    image: np.ndarray,
    bit_depth: int,
    **kw,
) -> EdgeRefineResult:
    """``refine_with_edges`` on the left ``image`` (DN, ``bit_depth`` bits) through ``scorer``
    (``EdgeScorer``: its crease samples, and its distance map and gradient of the image, kept for
    the frame's other readers), with the points' gate at 2 % of the pose's range (3 cm at least);
    ``kw``: ``refine_with_edges``' weights and steps."""
    dist = scorer.distance_map(image, bit_depth)
    gate_m = max(0.03, 0.02 * float(np.linalg.norm(T0[:3, 3])))
    grad = scorer.distance_gradient(dist)
    return refine_with_edges(
        T0, points_cam_m, grid, scorer.points, scorer.normals, intr, dist, grad, gate_m=gate_m, **kw
    )
