"""Relative trajectories and target attitude motion in the LVLH (Hill) frame.

World frame W = LVLH at the target's centre of mass: x radial (away from the Earth), y
along-track (V-bar), z orbit normal (H-bar). ``R_world_target`` orients the target body;
camera positions are in W, metres.
"""

from __future__ import annotations

import math

import numpy as np

from harness.core import se3
from scenarios.spec import (
    ApproachTrajectory,
    AttitudeSpec,
    DriftTrajectory,
    FlyAroundTrajectory,
    HoldTrajectory,
)

MU_EARTH_M3_S2 = 3.986004418e14
R_EARTH_M = 6378137.0
E_X, E_Y, E_Z = np.eye(3)


def mean_motion_rad_s(altitude_km: float) -> float:
    """Circular-orbit mean motion n = sqrt(mu / a^3)."""
    a = R_EARTH_M + altitude_km * 1e3
    return math.sqrt(MU_EARTH_M3_S2 / a**3)


def rot_z(angle_rad: float) -> np.ndarray:
    return se3.so3_exp([0.0, 0.0, angle_rad])


# --- attitude ------------------------------------------------------------------------------


def attitude_R_world_target(att: AttitudeSpec, t_s: np.ndarray, n_rad_s: float) -> np.ndarray:
    """Target orientation in LVLH per time, (N, 3, 3)."""
    R0 = se3.euler_xyz_deg_to_rotmat(att.initial_rpy_deg)
    w_body = np.radians(np.asarray(att.omega_dps, dtype=float))
    if att.mode == "lvlh_hold":
        return np.repeat(R0[None], len(t_s), axis=0)
    if att.mode == "inertial_hold":  # LVLH turns at +n about z relative to inertial space
        return np.stack([rot_z(-n_rad_s * t) @ R0 for t in t_s])
    if att.mode == "spin":  # constant body rate relative to LVLH
        return np.stack([R0 @ se3.so3_exp(w_body * t) for t in t_s])
    R_inertial = torque_free_rotation(R0, w_body, np.asarray(att.inertia_kgm2), t_s)
    return np.stack([rot_z(-n_rad_s * t) @ R for t, R in zip(t_s, R_inertial, strict=True)])


def torque_free_rotation(
    R0: np.ndarray,
    w0_body: np.ndarray,
    inertia: np.ndarray,
    t_s: np.ndarray,
    dt_max: float = 0.01,
    return_rates: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Integrate Euler's torque-free equations (principal inertia) with RK4; returns R(t_s)
    (and the body rates (N, 3), rad/s, with ``return_rates``).

    State: R_inertial_body and body rate w. dw/dt = I^-1 (I w x w), dR/dt = R [w]x.
    """
    I = np.asarray(inertia, dtype=float)

    def wdot(w: np.ndarray) -> np.ndarray:
        return np.cross(I * w, w) / I

    out, rates = [], []
    R, w, t = R0.copy(), np.asarray(w0_body, dtype=float).copy(), 0.0
    for t_next in t_s:
        while abs(t_next - t) > 1e-12:  # backwards too, for exposure windows that start before t = 0
            h = float(np.clip(t_next - t, -dt_max, dt_max))
            k1 = wdot(w)
            k2 = wdot(w + 0.5 * h * k1)
            k3 = wdot(w + 0.5 * h * k2)
            k4 = wdot(w + h * k3)
            w_new = w + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            # midpoint rotation update keeps R orthonormal
            R = R @ se3.so3_exp(0.5 * h * (w + w_new))
            w, t = w_new, t + h
        out.append(R.copy())
        rates.append(w.copy())
    return (np.stack(out), np.stack(rates)) if return_rates else np.stack(out)


# --- camera paths --------------------------------------------------------------------------


def range_profile(r0: float, r1: float, t_s: np.ndarray, duration_s: float, kind: str) -> np.ndarray:
    s = np.clip(t_s / duration_s, 0.0, 1.0)
    if kind == "geometric":
        return r0 * (r1 / r0) ** s
    return r0 + (r1 - r0) * s


def camera_path(
    traj: ApproachTrajectory | FlyAroundTrajectory | HoldTrajectory | DriftTrajectory,
    t_s: np.ndarray,
    duration_s: float,
    R_world_target: np.ndarray,
    T_target_interface: np.ndarray,
    n_rad_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera positions (N, 3), aim points (N, 3) and up hints (N, 3) in the world frame."""
    N = len(t_s)
    p_if_t = T_target_interface[:3, 3]
    n_if_t = T_target_interface[:3, 2]
    up_if_t = -T_target_interface[:3, 1]
    interface_w = np.einsum("nij,j->ni", R_world_target, p_if_t)
    normal_w = np.einsum("nij,j->ni", R_world_target, n_if_t)
    up_if_w = np.einsum("nij,j->ni", R_world_target, up_if_t)
    centre = np.zeros((N, 3))
    up_x = np.repeat(E_X[None], N, axis=0)

    if isinstance(traj, ApproachTrajectory):
        r = range_profile(traj.range_start_m, traj.range_end_m, t_s, duration_s, traj.profile)
        aim = interface_w if traj.aim == "interface" else centre
        if traj.axis == "interface":
            ex = np.einsum("nij,j->ni", R_world_target, T_target_interface[:3, 0])
            ey = np.einsum("nij,j->ni", R_world_target, T_target_interface[:3, 1])
            lat = traj.lateral_offset_m[0] * ex + traj.lateral_offset_m[1] * ey
            return aim + r[:, None] * normal_w + lat, aim, up_if_w
        # V-bar: orbit normal up in the image, so an along-radial long axis lies across the frame
        axis, up, lat_axes = {
            "vbar": (E_Y, E_Z, (E_X, E_Z)),
            "rbar": (-E_X, E_Z, (E_Y, E_Z)),  # from below: deep space behind the target
            "rbar_above": (E_X, E_Z, (E_Y, E_Z)),  # from above, looking nadir: the Earth behind it
        }[traj.axis]
        lat = traj.lateral_offset_m[0] * lat_axes[0] + traj.lateral_offset_m[1] * lat_axes[1]
        return aim + r[:, None] * axis + lat, aim, np.repeat(up[None], N, axis=0)

    if isinstance(traj, FlyAroundTrajectory):
        th = np.radians(traj.start_angle_deg + traj.rate_dps * t_s)
        other = E_X if traj.plane == "vbar_rbar" else E_Z
        up = E_Z if traj.plane == "vbar_rbar" else E_X
        pos = traj.range_m * (np.cos(th)[:, None] * E_Y + np.sin(th)[:, None] * other)
        return pos, centre, np.repeat(up[None], N, axis=0)

    if isinstance(traj, HoldTrajectory):
        if traj.axis == "interface":
            p = interface_w[0] + traj.range_m * normal_w[0]
            return np.repeat(p[None], N, axis=0), np.repeat(interface_w[:1], N, axis=0), up_if_w[:1].repeat(N, 0)
        axis = {"vbar": E_Y, "rbar": -E_X, "hbar": E_Z}[traj.axis]
        up = E_X if traj.axis == "hbar" else E_Z
        return np.repeat(traj.range_m * axis[None], N, axis=0), centre, np.repeat(up[None], N, axis=0)

    pos = cw_propagate(np.asarray(traj.position_m), np.asarray(traj.velocity_mps), t_s, n_rad_s)
    return pos, centre, up_x


def cw_propagate(p0: np.ndarray, v0: np.ndarray, t_s: np.ndarray, n: float) -> np.ndarray:
    """Clohessy-Wiltshire closed form in the Hill frame (x radial, y along-track, z normal)."""
    x0, y0, z0 = p0
    vx, vy, vz = v0
    nt = n * t_s
    s, c = np.sin(nt), np.cos(nt)
    x = (4 - 3 * c) * x0 + s / n * vx + 2 / n * (1 - c) * vy
    y = 6 * (s - nt) * x0 + y0 - 2 / n * (1 - c) * vx + (4 * s - 3 * nt) / n * vy
    z = z0 * c + vz / n * s
    return np.column_stack([x, y, z])


def camera_poses(
    pos_w: np.ndarray, aim_w: np.ndarray, up_w: np.ndarray, yaw_deg: float, pitch_deg: float
) -> np.ndarray:
    """T_world_left (N, 4, 4): OpenCV cameras looking at the aim points, then turned by the
    boresight offsets (yaw about camera y, pitch about camera x)."""
    R_off = se3.so3_exp([0.0, math.radians(yaw_deg), 0.0]) @ se3.so3_exp([math.radians(pitch_deg), 0, 0])
    out = []
    for p, a, u in zip(pos_w, aim_w, up_w, strict=True):
        T = se3.look_at(p, a, u)
        T[:3, :3] = T[:3, :3] @ R_off
        out.append(T)
    return np.stack(out)
