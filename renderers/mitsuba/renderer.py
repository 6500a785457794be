"""``MitsubaStereoRenderer``: one scene per sequence, per-frame parameter updates, two renders."""

from __future__ import annotations

import numpy as np

from harness.core import se3
from harness.core.camera import StereoRig
from harness.core.conventions import mitsuba_to_world
from renderers.backdrop import Backdrop, envmap_directions, frame_geometry
from renderers.distortion import lens_warp
from renderers.mitsuba.llvm import load_mitsuba
from renderers.mitsuba.scene import EARTH_MAP_HEIGHT, earth_radiance, scene_dict
from renderers.mitsuba.version import RENDERER_VERSION
from scenarios.scenario import Scenario, scenario_at_times, subframe_times

LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
EYES = ("left", "right")


def frame_z_to(direction: np.ndarray) -> np.ndarray:
    """A 4x4 rotation whose z axis is ``direction`` (unit)."""
    z = direction / np.linalg.norm(direction)
    a = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return se3.make_T(np.column_stack([x, np.cross(z, x), z]), np.zeros(3))


class MitsubaStereoRenderer:
    """Renders mono radiance (W m^-2 sr^-1, Rec. 709 luminance of the RGB render) per eye.

    World frame = target frame. Call ``set_frame(i)`` then ``render(eye, seed)``.
    """

    def __init__(self, scenario: Scenario, variant: str = "llvm_ad_rgb", threads: int | None = None):
        self.mi = mi = load_mitsuba(variant, threads)
        import drjit as dr

        self.dr = dr
        self.variant = variant
        self.sc = scenario
        spec = scenario.spec
        self.spp = spec.render.spp
        # a distorting lens: Mitsuba renders an ideal, wider pinhole image, remapped afterwards
        self._warp = {"left": lens_warp(scenario.rig.left), "right": lens_warp(scenario.rig.right)}
        self._render_intr = {
            eye: w.ideal if w is not None else getattr(scenario.rig, eye) for eye, w in self._warp.items()
        }
        render_rig = StereoRig(self._render_intr["left"], self._render_intr["right"], scenario.rig.T_left_right)
        self.scene = mi.load_dict(scene_dict(mi, spec, scenario.model, render_rig))
        self.params = mi.traverse(self.scene)
        # Sensor.id() is unreliable here (both report the first key); the placeholder poses of
        # scene_dict tell them apart: left at x = 0, right at x = 1.
        xs = [float(np.asarray(s.world_transform().translation()).ravel()[0]) for s in self.scene.sensors()]
        self._sensor_index = {"left": int(np.argmin(xs)), "right": int(np.argmax(xs))}
        self._earth_L = earth_radiance(spec)
        self._sun_E = spec.lighting.sun_irradiance_w_m2
        self._has_lamp = spec.lighting.camera_light is not None
        self.backdrop = Backdrop(spec.lighting)
        self._frame = 0
        # motion blur: the geometry at every sub-frame time, frame-major (N * K)
        blur = spec.render.motion_blur_subframes > 1
        self._sub = scenario_at_times(spec, scenario.model, subframe_times(spec).ravel()) if blur else None
        if spec.lighting.earth_view is not None:
            self._env_dirs = envmap_directions(EARTH_MAP_HEIGHT).reshape(-1, 3)
        self.material_names = sorted(s.id() for s in self.scene.shapes())
        self.version = RENDERER_VERSION

    # -- per frame --------------------------------------------------------------------------
    def set_frame(self, i: int) -> None:
        """Move the cameras and lights to frame i (parameter updates only: no recompilation).
        With motion blur the sub-frames' poses are set inside ``render``."""
        self._frame = i
        if self.backdrop.earth is not None:
            self._paint_earth(frame_geometry(self.sc, i))
        self._place(self.sc, i)

    def _place(self, sc: Scenario, i: int) -> None:
        """Cameras, Sun, Earth fill and lamp at index i of the geometry ``sc`` (the frames, or the
        sub-frames of the exposures)."""
        mi, dr, p = self.mi, self.dr, self.params
        T_tl = sc.T_target_left(i)
        T_tr = T_tl @ sc.rig.T_left_right
        R_tw = sc.T_world_target[i][:3, :3].T
        p["left.to_world"] = mi.Transform4f(mitsuba_to_world(T_tl))
        p["right.to_world"] = mi.Transform4f(mitsuba_to_world(T_tr))
        sun_t = R_tw @ sc.sun_dir_world[i]
        p["sun.to_world"] = mi.Transform4f(frame_z_to(-sun_t))  # light travels away from the Sun
        f = float(sc.sun_fraction[i])
        p["sun.irradiance.value"] = dr.opaque(mi.Color3f, self._sun_E * f)
        if self.backdrop.earth is None:
            # the Earth's disc sits around the envmap's local +y: turn +y onto the Earth direction
            earth_t = R_tw @ sc.earth_dir_world[i]
            R = frame_z_to(earth_t)[:3, :3]
            T_earth = se3.make_T(np.column_stack([R[:, 0], R[:, 2], -R[:, 1]]), np.zeros(3))
            p["earth.to_world"] = mi.Transform4f(T_earth)
            p["earth.scale"] = dr.opaque(mi.Float, self._earth_L * f)  # night side below in eclipse
        if self._has_lamp:
            cl = sc.spec.lighting.camera_light
            p["lamp.to_world"] = mi.Transform4f(T_tl @ se3.make_T(np.eye(3), np.asarray(cl.offset_m)))
            # pick the Sun and the lamp in proportion to the irradiance each brings to the target
            r = float(np.linalg.norm(T_tl[:3, 3] - sc.model.T_target_interface[:3, 3]))
            p["sun.sampling_weight"] = max(self._sun_E * f, 1e-6)
            p["lamp.sampling_weight"] = max(cl.intensity_w_sr / r**2, 1e-6)
        p.update()

    def _paint_earth(self, fr) -> None:
        """The Earth fill, painted from the backdrop's radiance as the target's centre sees it
        (envmap local frame = target frame; Mitsuba pads each row with its wrapped neighbours)."""
        mi, dr, p = self.mi, self.dr, self.params
        h = EARTH_MAP_HEIGHT
        L = self.backdrop.envmap_radiance(self._env_dirs, fr).reshape(h, 2 * h).astype(np.float32)
        L = np.concatenate([L[:, -1:], L, L[:, :1]], axis=1)
        p["earth.data"] = mi.TensorXf(np.repeat(L[..., None], 3, axis=2))
        p["earth.to_world"] = mi.Transform4f(np.eye(4))
        p["earth.scale"] = dr.opaque(mi.Float, 1.0)

    def render(self, eye: str, seed: int) -> np.ndarray:
        """Mono radiance (H, W) float32 of one eye at the current frame, with the backdrop (the
        Earth, the Sun) behind the target where the scenario draws one. With motion blur: the
        sample-weighted mean of the sub-frame renders (their seeds drawn from ``seed``)."""
        lum = self._render_exposure(eye, seed)
        warp = self._warp[eye]
        return warp.apply(lum) if warp is not None else lum

    def _render_exposure(self, eye: str, seed: int) -> np.ndarray:
        if self._sub is None:
            return self._render_at(self.sc, self._frame, eye, seed, self.spp)
        k = self.sc.spec.render.motion_blur_subframes
        spps = [self.spp // k + (j < self.spp % k) for j in range(k)]
        seeds = np.random.SeedSequence([int(seed), 0x424C5552]).generate_state(k)  # "BLUR"
        intr = self._render_intr[eye]
        out = np.zeros((intr.height_px, intr.width_px), np.float32)
        for j in range(k):
            at = self._frame * k + j
            self._place(self._sub, at)
            out += np.float32(spps[j] / self.spp) * self._render_at(self._sub, at, eye, seeds[j], spps[j])
        self._place(self.sc, self._frame)
        return out

    def _render_at(self, sc: Scenario, i: int, eye: str, seed: int, spp: int) -> np.ndarray:
        img = np.asarray(self.mi.render(self.scene, sensor=self._sensor_index[eye], spp=spp, seed=int(seed)))
        lum = img[..., :3].astype(np.float32) @ LUMA
        if self.backdrop.active:
            intr = self._render_intr[eye]
            T_tc = sc.T_target_left(i) if eye == "left" else sc.T_target_right(i)
            behind = self.backdrop.image(intr, T_tc, frame_geometry(sc, i))
            lum += (1.0 - img[..., 3].astype(np.float32)) * behind
        return lum

    # -- ground-truth passes ----------------------------------------------------------------
    def cast_pixel_rays(self, eye: str, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Exact z-depth (m, OpenCV camera z; inf for sky) and material index into the sorted
        material names (-1 for sky) at
        every pixel centre of one eye, from one ray per pixel (no filter, no near-clip bias)."""
        mi, dr, sc = self.mi, self.dr, self.sc
        if self.variant.startswith("scalar"):
            raise ValueError("depth and mask passes need a JIT variant (llvm_ad_rgb or cuda_ad_rgb)")
        intr = sc.rig.left if eye == "left" else sc.rig.right
        T_tc = sc.T_target_left(i) if eye == "left" else sc.T_target_left(i) @ sc.rig.T_left_right
        W, H = intr.width_px, intr.height_px
        u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
        d_cam = intr.rays(np.column_stack([u.ravel(), v.ravel()]))
        d_t = d_cam @ T_tc[:3, :3].T
        o = T_tc[:3, 3]
        n = len(d_t)
        ray = mi.Ray3f(
            mi.Point3f(np.full(n, o[0]), np.full(n, o[1]), np.full(n, o[2])),
            mi.Vector3f(d_t[:, 0], d_t[:, 1], d_t[:, 2]),
        )
        si = self.scene.ray_intersect(ray)
        valid = np.asarray(si.is_valid())
        t = np.asarray(si.t, dtype=np.float64)
        depth = np.where(valid, t * d_cam[:, 2], np.inf).reshape(H, W)
        shape_id = np.asarray(dr.reinterpret_array(mi.UInt32, si.shape))
        label = np.full(n, -1, dtype=np.int16)
        for s in self.scene.shapes():
            sid = int(np.asarray(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s)))[0])
            label[valid & (shape_id == sid)] = self.material_names.index(s.id())
        if self.backdrop.earth is not None:  # the Earth's own class, after the materials
            unit = d_t / np.linalg.norm(d_t, axis=1, keepdims=True)
            earth, _ = self.backdrop.earth_hit(o, unit, frame_geometry(sc, i))
            label[~valid & earth] = len(self.material_names)
        return depth.astype(np.float32), label.reshape(H, W)
