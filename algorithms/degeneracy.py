"""Directions of the pose that a point-to-plane fit leaves free, and a tracked pose kept at its
prediction along them (after "solution remapping": Zhang, Kaess and Singh, "On degeneracy of
optimization-based state estimation problems", ICRA 2016, here as a soft prior rather than a cut).

A flat face that fills the view pins the depth and two tilts; the slide across it and the turn about
its normal are the fit's noise, and ICP left to itself walks along them (measured on
mv_comms_rbar_highsun at f39965e: from 4.5 m the track slid along the face, 0.85 m off at 2.1 m,
41 % of the range, with the rotation within 2 deg down to 2.7 m). Along those directions the prediction is the better
estimate; along the others the fit is.

Frames: every array is in the camera frame (OpenCV), metres. A twist ``x = (w * lever_m, v)`` (6,)
turns by ``w`` (rad, rotation vector) about ``centre_m`` and moves that centre by ``v`` (m); the
rotation is scaled by ``lever_m`` (the points' RMS spread about the centre) so that both halves are
in metres of point motion and their eigenvalues compare.
"""

from __future__ import annotations

import numpy as np

from harness.core import se3


def pose_information(
    points_cam_m: np.ndarray, normals_cam: np.ndarray, centre_m: np.ndarray, lever_m: float
) -> np.ndarray:
    """(6, 6) ``J^T J`` of the point-to-plane residuals ``n . (p - q)`` (points (N, 3), unit normals
    (N, 3)) with respect to the twist ``(w * lever_m, v)`` about ``centre_m``."""
    q = points_cam_m - centre_m
    J = np.hstack([np.cross(q, normals_cam) / lever_m, normals_cam])
    return J.T @ J


def twist_between(T: np.ndarray, T_ref: np.ndarray, centre_m: np.ndarray, lever_m: float) -> np.ndarray:
    """(6,) twist ``x`` with ``T = D(x) T_ref`` (``D`` turning about ``centre_m``)."""
    D = T @ se3.invert(T_ref)
    w = se3.so3_log(D[:3, :3])
    v = D[:3, :3] @ centre_m + D[:3, 3] - centre_m
    return np.concatenate([w * lever_m, v])


def apply_twist(x: np.ndarray, T_ref: np.ndarray, centre_m: np.ndarray, lever_m: float) -> np.ndarray:
    """``D(x) T_ref``, the inverse of ``twist_between``."""
    R = se3.so3_exp(x[:3] / lever_m)
    return se3.make_T(R, centre_m + x[3:] - R @ centre_m) @ T_ref


def shrunk_pose(
    T: np.ndarray, T_pred: np.ndarray, info: np.ndarray, ratio: float, centre_m: np.ndarray, lever_m: float
) -> np.ndarray:
    """``T``'s move from ``T_pred`` shrunk along each eigen-twist of ``info`` by
    ``lambda / (lambda + ratio * lambda_max)``: the minimiser of ``x' H x' - 2 x' H x + mu |x'|^2``
    (``H = info``, ``x`` the fit's move, ``mu = ratio * lambda_max``), a prior at the prediction.
    A null twist keeps the prediction's value; the best-pinned one keeps ``1 / (1 + ratio)`` of the
    fit's move (0.95 at ratio 0.05)."""
    w, V = np.linalg.eigh(info)
    w = np.maximum(w, 0.0)
    s = w / (w + ratio * max(float(w[-1]), 1e-12))
    x = twist_between(T, T_pred, centre_m, lever_m)
    return apply_twist(V @ (s * (V.T @ x)), T_pred, centre_m, lever_m)


def held_pose(
    T: np.ndarray, T_ref: np.ndarray, points_cam_m: np.ndarray, normals_cam: np.ndarray, ratio: float
) -> np.ndarray:
    """``shrunk_pose`` of ``T`` towards ``T_ref`` with the information of the points (N, 3) and
    their model normals (N, 3) at ``T``, about the points' centroid and with their RMS spread as
    the lever: the fit's move kept where the points pin it, ``T_ref``'s value where they do not."""
    c = points_cam_m.mean(axis=0)
    lever = float(np.sqrt(np.mean(np.sum((points_cam_m - c) ** 2, axis=1))))
    return shrunk_pose(T, T_ref, pose_information(points_cam_m, normals_cam, c, lever), ratio, c, lever)


def surface_normals(grid, points_cam_m: np.ndarray, T_cam_target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points (M, 3) inside the grid at the pose and the model normals at their closest model
    points (M, 3), both in the camera frame."""
    _, n_target, inside = grid.lookup(se3.transform_points(se3.invert(T_cam_target), points_cam_m))
    return points_cam_m[inside], n_target[inside] @ T_cam_target[:3, :3].T
