"""Build the Mitsuba scene of one sequence, once. The world frame is the target frame, so the
satellite never moves: per frame only the sensors, the Sun, the Earth and the lamp are updated."""

from __future__ import annotations

import math

import numpy as np

from harness.core.camera import StereoRig
from harness.core.conventions import mitsuba_pinhole
from harness.core.types import TargetModel
from renderers.mitsuba.materials import DEFAULT_TILE_M, TILE_M, bsdf_for
from scenarios.spec import ScenarioSpec
from scenarios.trajectories import R_EARTH_M

EARTH_MAP_HEIGHT = 256


def triplanar_uv(vertices: np.ndarray, faces: np.ndarray, tile_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unshare vertices per face and give each face planar UVs (metres / tile_m) along the two
    world axes most parallel to it. Returns (vertices, faces, uv)."""
    tri = vertices[faces]  # (F, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    dominant = np.argmax(np.abs(n), axis=1)
    axes = np.array([[1, 2], [2, 0], [0, 1]])[dominant]  # (F, 2) right-handed pairs
    uv = np.take_along_axis(tri, axes[:, None, :].repeat(3, axis=1), axis=2) / tile_m
    sign = np.sign(n[np.arange(len(n)), dominant])
    uv[..., 0] *= np.where(sign < 0, -1.0, 1.0)[:, None]  # keep UV handedness with the normal
    V = tri.reshape(-1, 3)
    F = np.arange(len(V)).reshape(-1, 3)
    return V, F, uv.reshape(-1, 2)


def material_meshes(mi, model: TargetModel, texture_seed: int) -> dict[str, object]:
    """One mi.Mesh per material label, with per-face planar UVs and its BSDF attached."""
    out = {}
    mat_of_face = np.array([model.part_materials[model.part_names[k]] for k in model.part_of_face])
    for material in sorted(set(mat_of_face)):
        faces = model.faces[mat_of_face == material]
        V, F, UV = triplanar_uv(model.vertices_m, faces, TILE_M.get(material, DEFAULT_TILE_M))
        props = mi.Properties()
        props["bsdf"] = mi.load_dict(bsdf_for(mi, material, texture_seed))
        mesh = mi.Mesh(material, len(V), len(F), props, has_vertex_normals=False, has_vertex_texcoords=True)
        p = mi.traverse(mesh)
        # build each buffer with the parameter's own type (JIT arrays, or dynamic arrays in scalar_rgb)
        for key, arr in (
            ("vertex_positions", V.astype(np.float32)),
            ("faces", F.astype(np.uint32)),
            ("vertex_texcoords", UV.astype(np.float32)),
        ):
            p[key] = type(p[key])(arr.ravel())
        p.update()
        out[material] = mesh
    return out


def earth_envmap(altitude_km: float, height: int = EARTH_MAP_HEIGHT) -> np.ndarray:
    """Lat-long map (H, 2H, 3) of unit radiance inside the Earth's disc around local +y.

    Mitsuba's envmap maps row v to the polar angle theta = pi (v + 0.5) / H from +y, so the disc
    is a polar cap of angular radius asin(Re / (Re + h)); the edge row is anti-aliased.
    """
    radius = math.asin(R_EARTH_M / (R_EARTH_M + altitude_km * 1e3))
    theta_edges = np.linspace(0.0, math.pi, height + 1)
    cover = np.clip((radius - theta_edges[:-1]) / (theta_edges[1] - theta_edges[0]), 0.0, 1.0)
    img = np.repeat(cover[:, None], 2 * height, axis=1)
    return np.repeat(img[..., None], 3, axis=2).astype(np.float32)


def earth_radiance(spec: ScenarioSpec) -> float:
    """Mean radiance of the Earth's disc, W m^-2 sr^-1: albedo * E_sun * max(cos(phase), 0) / pi."""
    L = spec.lighting
    return L.earth_albedo * L.sun_irradiance_w_m2 * max(math.cos(math.radians(L.earth_phase_deg)), 0.0) / math.pi


def sensor_dict(mi, rig_intr, spp: int, eye: str, alpha: bool = False) -> dict:
    pin = mitsuba_pinhole(rig_intr)
    return {
        "type": "perspective",
        # placeholder pose, distinct per eye so the renderer can tell the sensors apart
        "to_world": mi.ScalarTransform4f().translate([0.0 if eye == "left" else 1.0, 0.0, 0.0]),
        "fov_axis": "x",
        "fov": pin.x_fov_deg,
        "principal_point_offset_x": pin.principal_point_offset_x,
        "principal_point_offset_y": pin.principal_point_offset_y,
        "near_clip": 0.01,
        "far_clip": 1000.0,
        "sampler": {"type": "independent", "sample_count": spp},
        "film": {
            "type": "hdrfilm",
            "width": pin.width_px,
            "height": pin.height_px,
            "rfilter": {"type": "box"},
            "pixel_format": "rgba" if alpha else "rgb",  # alpha: the geometry's cover, for a backdrop
        },
    }


def scene_dict(mi, spec: ScenarioSpec, model: TargetModel, rig: StereoRig) -> dict:
    """The whole scene; poses and light levels are placeholders set per frame by the renderer.
    With the Earth or the Sun in view the film keeps alpha, the share of each pixel the target
    covers, and the renderer adds the backdrop behind it (``renderers.backdrop``)."""
    alpha = spec.lighting.earth_view is not None or spec.lighting.sun_disc
    d = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": spec.render.max_depth, "hide_emitters": True},
        "left": sensor_dict(mi, rig.left, spec.render.spp, "left", alpha),
        "right": sensor_dict(mi, rig.right, spec.render.spp, "right", alpha),
        # Emitter sampling picks one emitter per shading point: the Earth (a large, smooth source)
        # is left to BSDF sampling (weight 0), so the Sun's direct light carries no pick noise.
        "sun": {
            "type": "directional",
            "direction": [0.0, 0.0, 1.0],
            "sampling_weight": 1.0,
            "irradiance": {"type": "rgb", "value": spec.lighting.sun_irradiance_w_m2},
        },
        "earth": {
            "type": "envmap",
            "bitmap": mi.Bitmap(earth_envmap(spec.orbit.altitude_km)),
            "scale": earth_radiance(spec),
            "sampling_weight": 0.0,
        },
    }
    cl = spec.lighting.camera_light
    if cl is not None:
        d["lamp"] = {
            "type": "spot",
            "cutoff_angle": cl.cutoff_deg,
            "beam_width": 0.8 * cl.cutoff_deg,
            "intensity": {"type": "rgb", "value": cl.intensity_w_sr},
        }
    d.update(material_meshes(mi, model, spec.target.texture_seed))
    return d
