"""SE(3) and SO(3) helpers.

Conventions: ``T_a_b`` is a 4x4 homogeneous matrix that maps points expressed in frame ``b`` into
frame ``a`` (``p_a = T_a_b @ p_b``), so ``T_a_c = T_a_b @ T_b_c``. Quaternions are ``q_wxyz``
(scalar first, Hamilton product, unit norm). Rotation vectors are axis * angle in radians.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12
# identities for the small-matrix helpers below, never written to (np.eye costs more than the
# arithmetic it starts: 23k calls in make demo's pipeline)
_EYE3, _EYE4 = np.eye(3), np.eye(4)
_EYE3.flags.writeable = _EYE4.flags.writeable = False


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Build a 4x4 transform from a 3x3 rotation and a 3-vector translation."""
    T = _EYE4.copy()
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def invert(T_a_b: np.ndarray) -> np.ndarray:
    """Invert rigid transforms, shape (..., 4, 4): returns T_b_a."""
    T_a_b = np.asarray(T_a_b, dtype=float)
    R = T_a_b[..., :3, :3]
    t = T_a_b[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(T_a_b)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def transform_points(T_a_b: np.ndarray, p_b: np.ndarray) -> np.ndarray:
    """Map points (N, 3) from frame b into frame a."""
    p_b = np.asarray(p_b, dtype=float)
    return p_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def rot_x(a: float) -> np.ndarray:
    """(3, 3): a turn of ``a`` rad about x."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def skew(v: np.ndarray) -> np.ndarray:
    """The 3x3 cross-product matrix of v: skew(v) @ w == cross(v, w)."""
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def so3_exp(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (rad), Rodrigues' formula."""
    rotvec = np.asarray(rotvec, dtype=float)
    theta = float(np.linalg.norm(rotvec))
    K = skew(rotvec)
    if theta < 1e-8:
        return _EYE3 + K + 0.5 * K @ K
    return _EYE3 + np.sin(theta) / theta * K + (1 - np.cos(theta)) / theta**2 * K @ K


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (rad) of a rotation matrix; robust near 0 and pi."""
    return quat_to_rotvec(rotmat_to_quat(R))


def rotation_angle_deg(R: np.ndarray) -> float:
    """Geodesic angle of a rotation matrix, degrees, in [0, 180]."""
    c = (np.trace(R) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def pose_distance(T1: np.ndarray, T2: np.ndarray) -> float:
    """A rough distance between two poses (4, 4): metres of translation plus radians of rotation."""
    return float(np.linalg.norm(T1[:3, 3] - T2[:3, 3]) + np.radians(rotation_angle_deg(T1[:3, :3].T @ T2[:3, :3])))


def quat_to_rotmat(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z); the quaternion is normalised first."""
    q = np.asarray(q_wxyz, dtype=float)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotmat_to_quat(R: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) with w >= 0 of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_multiply(q1_wxyz: np.ndarray, q2_wxyz: np.ndarray) -> np.ndarray:
    """Hamilton product q1 * q2 (rotation q2 first, then q1)."""
    w1, x1, y1, z1 = q1_wxyz
    w2, x2, y2, z2 = q2_wxyz
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_to_rotvec(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation vector (rad) of a quaternion, shortest path."""
    q = np.asarray(q_wxyz, dtype=float)
    q = q / np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    v = q[1:]
    s = float(np.linalg.norm(v))
    if s < _EPS:
        return 2.0 * v
    angle = 2.0 * np.arctan2(s, q[0])
    return v / s * angle


def euler_xyz_deg_to_rotmat(angles_deg: tuple[float, float, float]) -> np.ndarray:
    """R = Rz(yaw) @ Ry(pitch) @ Rx(roll) for (roll, pitch, yaw) in degrees."""
    rx, ry, rz = np.radians(np.asarray(angles_deg, dtype=float))
    return so3_exp([0, 0, rz]) @ so3_exp([0, ry, 0]) @ so3_exp([rx, 0, 0])


def look_at(eye: np.ndarray, target: np.ndarray, up_hint: np.ndarray) -> np.ndarray:
    """T_world_cam of an OpenCV camera at ``eye`` looking at ``target``.

    OpenCV camera axes: x right, y down, z forward. ``up_hint`` is a world direction that appears
    "up" (towards -y) in the image; it is replaced by another axis if nearly parallel to the view.
    """
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    z /= np.linalg.norm(z)
    up = np.asarray(up_hint, dtype=float)
    if abs(np.dot(up, z)) > 0.99 * np.linalg.norm(up):
        up = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = np.cross(z, up)  # right = forward x up  (y down => up = -y)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_T(np.column_stack([x, y, z]), eye)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation matrix (from a uniform unit quaternion)."""
    q = rng.normal(size=4)
    return quat_to_rotmat(q / np.linalg.norm(q))
