"""``Scenario``: the ground truth a spec implies, a pure function of (spec, target model)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.geometry import distance_to_mesh, ray_hit_count, ray_hits_triangles, segments_hit_triangles
from harness.core.types import FrameTruth, TargetModel
from harness.core.vec3 import dot3, norm3
from scenarios import trajectories as tr
from scenarios.spec import NO_DISTORTION, ApproachTrajectory, HoldTrajectory, LightingSpec, ScenarioSpec

MIN_CLEARANCE_M = 0.05


class ScenarioError(ValueError):
    """A spec that is valid on its own but impossible with its target (field, problem)."""

    def __init__(self, field: str, problem: str):
        self.field, self.problem = field, problem
        super().__init__(f"{field}: {problem}")


def rig_from_spec(spec: ScenarioSpec) -> StereoRig:
    """The rig that renders the images: one focal length, each camera's own lens distortion."""
    r = spec.rig
    if r.focal_px is not None:
        f = r.focal_px
        intr = CameraIntrinsics(r.width_px, r.height_px, f, f, (r.width_px - 1) / 2, (r.height_px - 1) / 2)
    else:
        intr = CameraIntrinsics.from_hfov(r.width_px, r.height_px, r.hfov_deg)
    rig = StereoRig.parallel(intr, r.baseline_m)
    if r.distortion_left == r.distortion_right == NO_DISTORTION:
        return rig
    return StereoRig(
        replace(intr, dist=tuple(r.distortion_left)), replace(intr, dist=tuple(r.distortion_right)), rig.T_left_right
    )


def given_rig(spec: ScenarioSpec, rig: StereoRig) -> StereoRig:
    """The calibration the system under test is told (``rig.json``): ``rig`` itself, or ``rig``
    with the scenario's ``calibration_error`` (``CalibrationErrorSpec``)."""
    e = spec.rig.calibration_error
    if e is None:
        return rig

    def cam(c: CameraIntrinsics) -> CameraIntrinsics:
        s = 1.0 + e.focal_pct / 100.0
        k = list(c.dist)
        k[0] += e.k1_error
        du, dv = e.principal_point_px
        return replace(c, fx_px=c.fx_px * s, fy_px=c.fy_px * s, cx_px=c.cx_px + du, cy_px=c.cy_px + dv, dist=tuple(k))

    T = rig.T_left_right.copy()
    T[:3, :3] = T[:3, :3] @ se3.so3_exp(np.radians(e.right_rotation_deg))
    T[:3, 3] *= 1.0 + e.baseline_pct / 100.0
    return StereoRig(cam(rig.left), cam(rig.right), T)


@dataclass(frozen=True)
class Scenario:
    """Per-frame truth arrays; frame i is at ``t_s[i]``. World = LVLH at the target."""

    spec: ScenarioSpec
    model: TargetModel
    rig: StereoRig
    t_s: np.ndarray
    T_world_target: np.ndarray  # (N, 4, 4)
    T_world_left: np.ndarray  # (N, 4, 4)
    aim_w: np.ndarray  # (N, 3)
    sun_dir_world: np.ndarray  # (N, 3) unit, target -> Sun
    earth_dir_world: np.ndarray  # (N, 3) unit, target -> Earth centre
    sun_fraction: np.ndarray  # (N,)

    @property
    def n_frames(self) -> int:
        return len(self.t_s)

    @property
    def rig_given(self) -> StereoRig:
        """The calibration the system under test is given (the true rig without a calibration error)."""
        return given_rig(self.spec, self.rig)

    def T_target_left(self, i: int) -> np.ndarray:
        return se3.invert(self.T_world_target[i]) @ self.T_world_left[i]

    def T_target_right(self, i: int) -> np.ndarray:
        return self.T_target_left(i) @ self.rig.T_left_right

    def truth(self, i: int) -> FrameTruth:
        T_target_left = self.T_target_left(i)
        T_left_target = se3.invert(T_target_left)
        T_right_target = se3.invert(self.rig.T_left_right) @ T_left_target
        R_left_world = self.T_world_left[i][:3, :3].T
        p_cam_w = self.T_world_left[i][:3, 3]
        p_target_w = self.T_world_target[i][:3, 3]
        p_if_w = se3.transform_points(self.T_world_target[i], self.model.T_target_interface[None, :3, 3])[0]
        range_centre = float(np.linalg.norm(p_cam_w - p_target_w))
        range_interface = float(np.linalg.norm(p_cam_w - p_if_w))
        los = (p_cam_w - p_target_w) / max(range_centre, 1e-12)
        phase = math.degrees(math.acos(float(np.clip(np.dot(los, self.sun_dir_world[i]), -1, 1))))
        return FrameTruth(
            index=i,
            t_s=float(self.t_s[i]),
            T_left_target=T_left_target,
            T_right_target=T_right_target,
            range_m=range_interface if _aims_at_interface(self.spec) else range_centre,
            range_centre_m=range_centre,
            range_interface_m=range_interface,
            sun_dir_left=R_left_world @ self.sun_dir_world[i],
            earth_dir_left=R_left_world @ self.earth_dir_world[i],
            sun_fraction=float(self.sun_fraction[i]),
            sun_phase_deg=phase,
            dots_visible_left=visible_dots(self.model, T_target_left, self.rig.left),
            dots_visible_right=visible_dots(self.model, T_target_left @ self.rig.T_left_right, self.rig.right),
        )


def _aims_at_interface(spec: ScenarioSpec) -> bool:
    t = spec.trajectory
    return (isinstance(t, ApproachTrajectory) and t.aim == "interface") or (
        isinstance(t, HoldTrajectory) and t.axis == "interface"
    )


def visible_dots(model: TargetModel, T_target_cam: np.ndarray, intr: CameraIntrinsics) -> np.ndarray:
    """(N,) bool: dot centre in front of the camera, inside the image, its plate facing the
    camera, and the line of sight to it unobstructed by the target's mesh."""
    vt = model.visual_target
    dots_t = vt.dots_target_m
    T_cam_target = se3.invert(T_target_cam)
    p_cam = se3.transform_points(T_cam_target, dots_t)
    cam_t = T_target_cam[:3, 3]
    out = np.zeros(len(dots_t), dtype=bool)
    front = p_cam[:, 2] > 1e-6
    if not front.any():
        return out
    uv = intr.project(np.where(front[:, None], p_cam, 1.0))
    facing = (cam_t - dots_t) @ vt.normal_target > 0
    cand = front & intr.in_image(uv) & facing
    tris = model.triangles_m
    for k in np.flatnonzero(cand):
        d = dots_t[k] - cam_t
        out[k] = not ray_hits_triangles(cam_t, d, tris, t_max=1.0 - 1e-4)
    return out


def sun_fraction(lighting: LightingSpec, t_s: np.ndarray) -> np.ndarray:
    """1 in sunlight, 0 in umbra, linear over ``penumbra_s`` at the edges of each interval."""
    f = np.ones_like(t_s, dtype=float)
    pen = lighting.penumbra_s
    for a, b in lighting.eclipse_s:
        if pen > 0:
            g = np.clip(np.maximum((a - t_s) / pen, (t_s - b) / pen), 0.0, 1.0)
        else:
            g = ((t_s < a) | (t_s > b)).astype(float)
        f = np.minimum(f, g)
    return f


def initial_sun_direction(lighting: LightingSpec, los_w: np.ndarray) -> np.ndarray:
    """Target-to-Sun unit vector at t = 0 from phase (in-plane) and elevation (see LightingSpec)."""
    e1 = los_w / np.linalg.norm(los_w)
    e3 = tr.E_Z - np.dot(tr.E_Z, e1) * e1
    if np.linalg.norm(e3) < 1e-6:
        e3 = tr.E_X - np.dot(tr.E_X, e1) * e1
    e3 /= np.linalg.norm(e3)
    e2 = np.cross(e3, e1)
    ph, el = math.radians(lighting.sun_phase_deg), math.radians(lighting.sun_elevation_deg)
    return math.cos(el) * (math.cos(ph) * e1 + math.sin(ph) * e2) + math.sin(el) * e3


def build_scenario(spec: ScenarioSpec, model: TargetModel) -> Scenario:
    """Ground truth for every frame. Raises ScenarioError when the camera would hit the target."""
    sc = scenario_at_times(spec, model, np.asarray(spec.times_s(), dtype=float))
    check_clearance(sc)
    return sc


def subframe_times(spec: ScenarioSpec) -> np.ndarray:
    """(N, K) times of the K sub-frame renders of each frame: evenly spaced over the exposure window
    centred on the frame's time (``RenderSpec``); (N, 1), the frame times, without motion blur."""
    t = np.asarray(spec.times_s(), dtype=float)
    k = spec.render.motion_blur_subframes
    offsets = ((np.arange(k) + 0.5) / k - 0.5) * spec.blur_window_ms / 1000.0 if k > 1 else np.zeros(1)
    return t[:, None] + offsets[None, :]


def scenario_at_times(spec: ScenarioSpec, model: TargetModel, t_s: np.ndarray) -> Scenario:
    """The geometry of ``spec`` at any increasing times ``t_s`` (sub-frames of an exposure), without
    the clearance check."""
    t_s = np.asarray(t_s, dtype=float)
    if len(t_s) == 0 or t_s[0] != 0.0:
        # what is fixed at t = 0 (the Sun's direction from the line of sight, a hold's station)
        # is fixed there whatever times are asked for: compute from t = 0, then drop it
        sc = scenario_at_times(spec, model, np.concatenate([[0.0], t_s]))
        keep = slice(1, None)
        return Scenario(
            spec, model, sc.rig, t_s, sc.T_world_target[keep], sc.T_world_left[keep], sc.aim_w[keep],
            sc.sun_dir_world[keep], sc.earth_dir_world[keep], sc.sun_fraction[keep],
        )  # fmt: skip
    n = tr.mean_motion_rad_s(spec.orbit.altitude_km)
    R_wt = tr.attitude_R_world_target(spec.attitude, t_s, n)
    T_world_target = np.repeat(np.eye(4)[None], len(t_s), axis=0)
    T_world_target[:, :3, :3] = R_wt
    pos, aim, up = tr.camera_path(spec.trajectory, t_s, spec.duration_s, R_wt, model.T_target_interface, n)
    T_world_left = tr.camera_poses(pos, aim, up, spec.rig.boresight_yaw_deg, spec.rig.boresight_pitch_deg)
    s0 = initial_sun_direction(spec.lighting, pos[0])
    sun = np.stack([tr.rot_z(-n * t) @ s0 for t in t_s])
    earth = np.repeat(-tr.E_X[None], len(t_s), axis=0)
    rig = rig_from_spec(spec)
    with np.errstate(all="ignore"):
        finite = all(np.all(np.isfinite(a)) for a in (T_world_target, T_world_left, sun, rig.T_left_right))
    if not finite:
        raise ScenarioError(
            "scenario",
            "these values give non-finite geometry (a position, attitude or direction "
            "overflows); use physically sized values",
        )
    return Scenario(
        spec, model, rig, t_s, T_world_target, T_world_left, aim, sun, earth, sun_fraction(spec.lighting, t_s)
    )


def _segment_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (S,) from the origin to each segment a -> b ((S, 3) each)."""
    d = b - a
    t = np.clip(-dot3(a, d) / np.maximum(dot3(d, d), 1e-300), 0.0, 1.0)
    return norm3(a + t[:, None] * d)


def check_clearance(sc: Scenario, min_clearance_m: float = MIN_CLEARANCE_M) -> None:
    """Raise ScenarioError if a camera starts inside the target, crosses its surface between
    frames, or comes closer than ``min_clearance_m`` to it (the first such frame is named). The
    frames near the target (within its bounding sphere and the clearance) are tested together."""
    tris = sc.model.triangles_m
    R = sc.model.bounding_radius_m + min_clearance_m
    cams = np.stack(
        [np.stack([T[:3, 3], (T @ sc.rig.T_left_right)[:3, 3]]) for T in map(sc.T_target_left, range(sc.n_frames))]
    )  # (n, 2, 3): both cameras' centres, target frame
    near = np.linalg.norm(cams, axis=2) < R  # (n, 2)
    d_min = np.full(sc.n_frames, np.inf)
    if near.any():
        np.minimum.at(d_min, np.nonzero(near)[0], distance_to_mesh(cams[near], tris))
    # a move from the frame before that passes through the sphere (its ends may both lie outside it)
    a, b = cams[:-1].reshape(-1, 3), cams[1:].reshape(-1, 3)
    passes = (_segment_distance(a, b) < R).reshape(-1, 2)
    crossed = np.zeros(sc.n_frames, bool)
    moved = np.flatnonzero(passes.any(axis=1))
    if len(moved):
        hits = segments_hit_triangles(cams[moved].reshape(-1, 3), cams[moved + 1].reshape(-1, 3), tris)
        crossed[moved + 1] = hits.reshape(-1, 2).any(axis=1)
    frames = np.flatnonzero(near.any(axis=1) | crossed)
    for i in frames:
        problem = None
        if d_min[i] < min_clearance_m:
            problem = f"a camera comes within {d_min[i]:.3f} m of the target's surface"
        elif i == 0 and any(ray_hit_count(c, np.array([1.0, 0.3, 0.1]), tris) % 2 for c in cams[0]):
            problem = "a camera starts inside the target"
        elif crossed[i]:
            problem = "a camera passes through the target's surface"
        if problem:
            raise ScenarioError(
                "trajectory",
                f"{problem} at t = {sc.t_s[i]:.2f} s (frame {i}); the minimum clearance is {min_clearance_m} m",
            )
