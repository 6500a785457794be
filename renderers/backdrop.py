"""What lies behind the target: the Earth as a lit, textured sphere and the solar disc.

Both are analytic, so they are exact at any resolution and need no emitter in the path tracer:
a renderer adds ``(1 - coverage) * backdrop`` to each pixel, where coverage is the share of the
pixel the target's geometry covers (Mitsuba's film alpha with ``hide_emitters``). The same
radiance function paints the Earth fill that lights the target (``envmap_radiance``), so the
light on the target and the Earth in the image agree.

Frames: the target frame (the renderer's world); the Earth's texture is fixed in inertial space
(the LVLH frame at t = 0; the Earth's own rotation, 15 deg an hour, is left out). Units: metres,
radiance in W m^-2 sr^-1.

- Earth: a sphere of radius ``R_EARTH_M`` whose centre lies ``R_EARTH_M + altitude`` below the
  target (LVLH -x). Day side Lambertian, ``albedo * E_sun * cos(sun zenith) / pi``; the night
  side is black. Ocean glint: the Cox-Munk slope distribution (Cox and Munk, *J. Opt. Soc. Am.*
  44, 1954: slope variance 0.003 + 0.00512 x wind speed) with a Schlick Fresnel term of water
  (F0 = 0.02): ``L = E_sun F p(slope) / (4 cos(view) cos^4(beta))``.
- Sun: a uniform disc of angular radius asin(R_sun / 1 au) = 0.2664 deg and radiance
  ``E_sun / (2 pi (1 - cos r))`` (no limb darkening), hidden where the Earth is in front of it,
  dimmed by the scenario's sun fraction.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from scenarios.spec import EarthViewSpec, LightingSpec
from scenarios.trajectories import R_EARTH_M

R_SUN_M = 6.957e8  # IAU 2015 nominal solar radius
AU_M = 1.495978707e11
SUN_ANGULAR_RADIUS_RAD = math.asin(R_SUN_M / AU_M)
OCEAN_ALBEDO, ICE_ALBEDO, CLOUD_ALBEDO = 0.06, 0.6, 0.65
LAND_ALBEDO = (0.12, 0.32)
ICE_LATITUDE_DEG = 72.0
WATER_F0 = 0.02
TEXTURE_HEIGHT = 512
COARSE_STEP = 4  # px between exact backdrop evaluations away from its edges (bilinear between)


def sun_radiance(irradiance_w_m2: float) -> float:
    """Radiance of a uniform solar disc that gives ``irradiance_w_m2`` at normal incidence."""
    return irradiance_w_m2 / (2.0 * math.pi * (1.0 - math.cos(SUN_ANGULAR_RADIUS_RAD)))


@dataclass(frozen=True)
class BackdropFrame:
    """One frame's geometry, target frame: Earth centre (m), unit direction to the Sun, the Sun's
    visible fraction (eclipses), and the rotation from the target frame to the texture's frame."""

    earth_centre_t: np.ndarray
    sun_dir_t: np.ndarray
    sun_fraction: float
    R_texture_target: np.ndarray


# ---- the Earth's surface ------------------------------------------------------------------------
def _noise(u: np.ndarray, rng: np.random.Generator, n_waves: int, f_lo: float, f_hi: float) -> np.ndarray:
    """A smooth random field on unit vectors u (N, 3): random plane waves with a 1/f^1.5 spectrum."""
    f = np.exp(rng.uniform(math.log(f_lo), math.log(f_hi), n_waves))
    k = rng.standard_normal((n_waves, 3))
    k *= (f / np.linalg.norm(k, axis=1))[:, None]
    phase = rng.uniform(0, 2 * math.pi, n_waves)
    return (np.cos(u @ k.T * 2 * math.pi + phase) * f**-1.5).sum(axis=1)


def _latlong_units(h: int) -> tuple[np.ndarray, np.ndarray]:
    lat = math.pi / 2 - math.pi * (np.arange(h) + 0.5) / h
    lon = 2 * math.pi * (np.arange(2 * h) + 0.5) / (2 * h) - math.pi
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    u = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1).reshape(-1, 3)
    return u, la


@functools.lru_cache(maxsize=4)
def surface_maps(spec: EarthViewSpec, albedo: float, h: int = TEXTURE_HEIGHT) -> tuple[np.ndarray, np.ndarray]:
    """(albedo, cloud cover) equirectangular maps (h, 2h) float32: row 0 at the north pole,
    column 0 at longitude -180 deg. Seeded by ``texture_seed``; computed once per spec."""
    if spec.texture == "uniform":
        return np.full((h, 2 * h), albedo, np.float32), np.zeros((h, 2 * h), np.float32)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([spec.texture_seed, 0x45415254])))
    u, lat = _latlong_units(h)
    land_f = _noise(u, rng, 48, 1.0, 6.0)
    tone = _noise(u, rng, 24, 2.0, 12.0)
    cloud_f = _noise(u, rng, 64, 2.0, 16.0)
    land = land_f >= np.quantile(land_f, 1.0 - spec.land_fraction) if spec.land_fraction > 0 else np.zeros(len(u), bool)
    t = (tone - tone.min()) / max(np.ptp(tone), 1e-12)
    a = np.where(land, LAND_ALBEDO[0] + (LAND_ALBEDO[1] - LAND_ALBEDO[0]) * t, OCEAN_ALBEDO)
    a = np.where(np.abs(lat.ravel()) > math.radians(ICE_LATITUDE_DEG), ICE_ALBEDO, a)
    cover = np.zeros(len(u))
    if spec.clouds_fraction > 0:
        edge = np.quantile(cloud_f, 1.0 - spec.clouds_fraction)
        cover = np.clip((cloud_f - edge) / (0.15 * np.std(cloud_f)) + 0.5, 0.0, 1.0)
    return a.reshape(h, 2 * h).astype(np.float32), cover.reshape(h, 2 * h).astype(np.float32)


def _lookup(m: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Bilinear value of an equirectangular map (h, 2h) at unit vectors q (N, 3) of its frame
    (longitude wraps, latitude clamps at the poles)."""
    h, w = m.shape
    lat = np.arcsin(np.clip(q[:, 2], -1, 1))
    lon = np.arctan2(q[:, 1], q[:, 0])
    x = (lon + math.pi) / (2 * math.pi) * w - 0.5
    y = np.clip((math.pi / 2 - lat) / math.pi * h - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.minimum(np.floor(y).astype(int), h - 2)
    fx, fy = x - x0, y - y0
    xa, xb = x0 % w, (x0 + 1) % w
    top = m[y0, xa] * (1 - fx) + m[y0, xb] * fx
    bottom = m[y0 + 1, xa] * (1 - fx) + m[y0 + 1, xb] * fx
    return top * (1 - fy) + bottom * fy


def ocean_glint(n: np.ndarray, v: np.ndarray, s: np.ndarray, wind_mps: float) -> np.ndarray:
    """Glint radiance per unit solar irradiance (sr^-1) of a wind-roughened sea, Cox and Munk (1954):
    surface normals n, view directions v (towards the camera) and Sun direction s, unit (N, 3)."""
    sigma2 = 0.003 + 0.00512 * wind_mps
    h = v + s
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    cos_b = np.clip(np.einsum("ij,ij->i", n, h), 1e-6, 1)
    tan2 = (1 - cos_b**2) / cos_b**2
    p = np.exp(-tan2 / sigma2) / (math.pi * sigma2)
    cos_v = np.clip(np.einsum("ij,ij->i", n, v), 1e-6, 1)
    cos_d = np.clip(np.einsum("ij,ij->i", v, h), 0, 1)
    fresnel = WATER_F0 + (1 - WATER_F0) * (1 - cos_d) ** 5
    lit = np.einsum("ij,ij->i", n, s) > 0
    return np.where(lit, fresnel * p / (4 * cos_v * cos_b**4), 0.0)


class Backdrop:
    """The Earth and the Sun behind the target for one scenario's lighting (the geometry of each
    frame, the Earth's distance included, comes in a ``BackdropFrame``)."""

    def __init__(self, lighting: LightingSpec):
        self.earth = lighting.earth_view
        self.sun_disc = lighting.sun_disc
        self.E = lighting.sun_irradiance_w_m2
        if self.earth is not None:
            self.albedo_map, self.cloud_map = surface_maps(self.earth, lighting.earth_albedo)

    @property
    def active(self) -> bool:
        return self.earth is not None or self.sun_disc

    def earth_hit(self, origin_t: np.ndarray, dirs_t: np.ndarray, fr: BackdropFrame) -> tuple[np.ndarray, np.ndarray]:
        """(hit (N,) bool, distance (N,) m) of rays from ``origin_t`` along unit ``dirs_t`` to the Earth."""
        oc = np.asarray(origin_t, float) - fr.earth_centre_t
        b = dirs_t @ oc
        disc = b * b - (oc @ oc - R_EARTH_M**2)
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        hit = (disc > 0) & (t > 0)
        return hit, np.where(hit, t, np.inf)

    def radiance(self, origin_t: np.ndarray, dirs_t: np.ndarray, fr: BackdropFrame) -> np.ndarray:
        """Radiance (N,) along rays from ``origin_t`` in unit directions ``dirs_t`` (N, 3), target frame."""
        out = np.zeros(len(dirs_t))
        hit = np.zeros(len(dirs_t), bool)
        if self.earth is not None:
            hit, t = self.earth_hit(origin_t, dirs_t, fr)
            if hit.any():
                p_t = np.asarray(origin_t, float) + t[hit, None] * dirs_t[hit]
                out[hit] = self._earth_radiance(p_t, dirs_t[hit], fr)
        if self.sun_disc and fr.sun_fraction > 0:
            in_disc = (dirs_t @ fr.sun_dir_t > math.cos(SUN_ANGULAR_RADIUS_RAD)) & ~hit
            out[in_disc] += sun_radiance(self.E) * fr.sun_fraction
        return out

    def _earth_radiance(self, p_t: np.ndarray, dirs_t: np.ndarray, fr: BackdropFrame) -> np.ndarray:
        n = (p_t - fr.earth_centre_t) / R_EARTH_M
        s = fr.sun_dir_t
        cos_i = np.clip(n @ s, 0.0, None)
        q = n @ fr.R_texture_target.T
        albedo = _lookup(self.albedo_map, q).astype(float)
        cloud = _lookup(self.cloud_map, q).astype(float)
        surface = albedo * self.E * cos_i / math.pi
        if self.earth.ocean_glint:
            sea = (albedo <= OCEAN_ALBEDO + 1e-6) * (1 - cloud)
            if sea.any():
                surface += sea * self.E * ocean_glint(n, -dirs_t, np.broadcast_to(s, n.shape), self.earth.wind_mps)
        return (1 - cloud) * surface + cloud * CLOUD_ALBEDO * self.E * cos_i / math.pi

    # ---- pixels ---------------------------------------------------------------------------------
    def image(
        self, intr, T_target_cam: np.ndarray, fr: BackdropFrame, supersample: int = 4, coarse_step: int = 0
    ) -> np.ndarray:
        """Backdrop radiance (H, W) float32 averaged over each pixel of a camera with intrinsics
        ``intr`` (OpenCV) at pose ``T_target_cam``.

        The backdrop is smooth except at the Earth's limb and the Sun's rim, so it is evaluated
        exactly on a grid every ``coarse_step`` pixels (0: ``COARSE_STEP``) and interpolated
        bilinearly between; pixels within ``coarse_step + 2`` px of an edge are evaluated at their
        centres, and those within 2 px with ``supersample``^2 sub-pixel rays. ``coarse_step`` 1
        evaluates every pixel: the reference ``tests/test_backdrop.py`` compares against."""
        import cv2

        W, H = intr.width_px, intr.height_px
        o = T_target_cam[:3, 3]
        step = coarse_step or COARSE_STEP
        gu = np.arange(0, W - 1 + step, step, dtype=float)
        gv = np.arange(0, H - 1 + step, step, dtype=float)
        guv = np.stack(np.meshgrid(gu, gv), axis=-1).reshape(-1, 2)
        gd = self._dirs(intr, T_target_cam, guv)
        coarse = np.stack([self.radiance(o, gd, fr), self._edge_angle(o, gd, fr)], axis=-1)
        coarse = coarse.reshape(len(gv), len(gu), 2).astype(np.float32)
        if step == 1:
            out, edge_ang = coarse[:H, :W, 0].copy(), coarse[:H, :W, 1]
        else:
            mx, my = np.meshgrid(np.arange(W, dtype=np.float32) / step, np.arange(H, dtype=np.float32) / step)
            fine = cv2.remap(coarse, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            out, edge_ang = fine[..., 0], fine[..., 1]
        pixel_rad = 1.0 / max(intr.fx_px, intr.fy_px)
        v, u = np.nonzero(edge_ang < (step + 2.0) * pixel_rad) if step > 1 else ((), ())  # else: exact already
        if len(u):  # near an edge: each pixel's centre
            uv = np.column_stack([u, v]).astype(float)
            out[v, u] = self.radiance(o, self._dirs(intr, T_target_cam, uv), fr)
        near = edge_ang < 2.0 * pixel_rad
        if near.any() and supersample > 1:  # on an edge: the pixel's mean over sub-pixel rays
            v, u = np.nonzero(near)
            k = supersample
            offs = (np.arange(k) + 0.5) / k - 0.5
            ox, oy = np.meshgrid(offs, offs)
            sub = (np.column_stack([u, v])[:, None, :] + np.column_stack([ox.ravel(), oy.ravel()])[None]).reshape(-1, 2)
            rad = self.radiance(o, self._dirs(intr, T_target_cam, sub), fr)
            out[v, u] = rad.reshape(-1, k * k).mean(axis=1)
        return out.astype(np.float32)

    @staticmethod
    def _dirs(intr, T_target_cam: np.ndarray, uv: np.ndarray) -> np.ndarray:
        d = intr.rays(uv) @ T_target_cam[:3, :3].T
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def _edge_angle(self, o: np.ndarray, d: np.ndarray, fr: BackdropFrame) -> np.ndarray:
        """(N,) angle (rad) from each ray to the nearest edge of the backdrop (limb or solar rim)."""
        out = np.full(len(d), 10.0)  # no edge: further than any angle
        if self.earth is not None:
            c = fr.earth_centre_t - o
            dist = np.linalg.norm(c)
            ang = np.arccos(np.clip(d @ (c / dist), -1, 1))
            out = np.minimum(out, np.abs(ang - math.asin(min(R_EARTH_M / dist, 1.0))))
        if self.sun_disc:
            ang = np.arccos(np.clip(d @ fr.sun_dir_t, -1, 1))
            out = np.minimum(out, np.abs(ang - SUN_ANGULAR_RADIUS_RAD))
        return out

    # ---- the target's Earth fill ----------------------------------------------------------------
    def envmap_radiance(self, dirs_t: np.ndarray, fr: BackdropFrame) -> np.ndarray:
        """The Earth's radiance (N,) seen from the target's centre in directions ``dirs_t`` (no Sun:
        the path tracer has it as a directional light)."""
        if self.earth is None:
            return np.zeros(len(dirs_t))
        hit, t = self.earth_hit(np.zeros(3), dirs_t, fr)
        out = np.zeros(len(dirs_t))
        if hit.any():
            out[hit] = self._earth_radiance(t[hit, None] * dirs_t[hit], dirs_t[hit], fr)
        return out


def envmap_directions(h: int) -> np.ndarray:
    """Unit directions (h, 2h, 3) of the texels of a Mitsuba lat-long envmap in its local frame:
    row r at polar angle pi r / (h - 1) from +y (the first and last rows sit on the poles),
    column c at azimuth 2 pi (c + 0.5) / 2h, d = (sin t sin p, cos t, -sin t cos p). Measured
    against ``Emitter.eval`` (mitsuba 3.9, ``tests/test_backdrop.py``)."""
    th = math.pi * np.arange(h) / (h - 1)
    ph = 2 * math.pi * (np.arange(2 * h) + 0.5) / (2 * h)
    t, p = np.meshgrid(th, ph, indexing="ij")
    return np.stack([np.sin(t) * np.sin(p), np.cos(t), -np.sin(t) * np.cos(p)], axis=-1)


def frame_geometry(sc, i: int) -> BackdropFrame:
    """The backdrop geometry of scenario ``sc`` at frame i (see ``BackdropFrame``)."""
    from scenarios import trajectories as tr

    R_wt = sc.T_world_target[i][:3, :3]
    R_tw = R_wt.T
    centre_w = -(R_EARTH_M + sc.spec.orbit.altitude_km * 1e3) * np.asarray(tr.E_X, float)
    n = tr.mean_motion_rad_s(sc.spec.orbit.altitude_km)
    return BackdropFrame(
        earth_centre_t=R_tw @ centre_w,
        sun_dir_t=R_tw @ sc.sun_dir_world[i],
        sun_fraction=float(sc.sun_fraction[i]),
        R_texture_target=tr.rot_z(n * float(sc.t_s[i])) @ R_wt,
    )
