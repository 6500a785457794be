"""The satellite mockups. Target frame: origin at the bus centre, metres; the face carrying the
grapple fixture and the visual target looks along +y (towards a chaser on +V-bar when the
target holds its LVLH attitude).

Each mockup declares its parameters as a frozen pydantic model (unknown keys rejected) and
registers by name in ``MOCKUPS``.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import permutations, product

import numpy as np
import trimesh
from pydantic import BaseModel, ConfigDict, Field

from harness.core import se3
from harness.core.geometry import distance_to_mesh
from harness.core.registry import Registry
from harness.core.types import TargetModel, VisualTargetLayout
from renderers.assets.parts import Part, box, cylinder, dish

MOCKUPS: Registry[tuple[type[BaseModel], Callable[..., list[Part]]]] = Registry("mockup")

# Dot layout in units of the plate size: no rotation or reflection of the plate maps it onto
# itself (checked by a test), so every dot can be identified from any view.
DOT_LAYOUT_UNIT = np.array(
    [
        [-0.36, -0.36],
        [0.36, -0.36],
        [0.36, 0.30],
        [-0.36, 0.36],
        [0.0, -0.14],
        [0.16, 0.08],
        [-0.18, 0.04],
        [0.06, 0.36],
    ]
)
DOT_RADIUS_UNIT = 0.05
PLATE_THICKNESS_M = 0.004
DOT_HEIGHT_M = 0.0005

MATERIALS = ("mli_gold", "mli_silver", "beta_cloth", "solar_cell", "aluminium", "target_plate", "target_dot")


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    scale: float = Field(1.0, gt=0.05, le=10)


class RadarsatParams(_Params):
    sar_length_m: float = Field(6.0, gt=0)
    plate_m: float = Field(0.12, gt=0.02, le=0.5)


class CommsParams(_Params):
    wing_length_m: float = Field(3.2, gt=0)
    plate_m: float = Field(0.12, gt=0.02, le=0.5)


class CubesatParams(_Params):
    plate_m: float = Field(0.07, gt=0.02, le=0.09)


def register(name: str, params: type[BaseModel]) -> Callable:
    def deco(fn: Callable[..., list[Part]]) -> Callable[..., list[Part]]:
        MOCKUPS.register(name)((params, fn))
        return fn

    return deco


def visual_target_parts(T_target_mount: np.ndarray, plate_m: float) -> tuple[list[Part], VisualTargetLayout]:
    """A black plate mounted on a surface at ``T_target_mount`` (z out of the surface), with white
    dots on it. The visual-target frame sits on the plate's front face (z = 0 plane)."""
    R = T_target_mount[:3, :3]
    normal = R[:, 2]
    t = T_target_mount[:3, 3] + normal * PLATE_THICKNESS_M
    T_target_vt = se3.make_T(R, t)
    plate_centre = t - normal * PLATE_THICKNESS_M / 2
    plate = trimesh.creation.box(extents=(plate_m, plate_m, PLATE_THICKNESS_M))
    plate.apply_transform(se3.make_T(R, plate_centre))
    parts = [Part("target_plate", "target_plate", plate)]
    dots_vt = np.column_stack([DOT_LAYOUT_UNIT * plate_m, np.full(len(DOT_LAYOUT_UNIT), DOT_HEIGHT_M)])
    radius = DOT_RADIUS_UNIT * plate_m
    for k, d in enumerate(dots_vt):
        m = disc(radius, sections=64)  # a flat disc floating DOT_HEIGHT_M above the plate
        m.apply_transform(se3.make_T(R, t + R @ d))
        parts.append(Part(f"target_dot_{k}", "target_dot", m))
    layout = VisualTargetLayout(T_target_vt, dots_vt, np.full(len(dots_vt), radius), (plate_m, plate_m))
    return parts, layout


def disc(radius: float, sections: int) -> trimesh.Trimesh:
    """A flat disc in the z = 0 plane, normal +z: a fan of well-shaped triangles about its centre.

    (trimesh's cylinder caps come out of polygon triangulation as slivers that let pixel rays
    slip through near their shared vertices.)"""
    a = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    V = np.vstack([[0.0, 0.0, 0.0], np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros(sections)])])
    k = np.arange(sections)
    F = np.column_stack([np.zeros(sections, dtype=int), 1 + k, 1 + (k + 1) % sections])
    return trimesh.Trimesh(V, F, process=False)


def grapple_fixture(base_centre: np.ndarray, s: float) -> list[Part]:
    """A small base plate and a shaft with a cross bar along +y."""
    x, y, z = base_centre
    return [
        box("fixture_base", "aluminium", (0.12 * s, 0.02 * s, 0.12 * s), (x, y + 0.01 * s, z)),
        cylinder("fixture_shaft", "aluminium", 0.018 * s, 0.12 * s, (x, y + 0.08 * s, z), axis=(0, 1, 0)),
        box("fixture_bar", "aluminium", (0.10 * s, 0.02 * s, 0.02 * s), (x, y + 0.13 * s, z)),
    ]


def interface_frame(centre: np.ndarray) -> np.ndarray:
    """Interface / visual-target frame on a +y face: x = target x, y = -target z, z = +y."""
    R = np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    return se3.make_T(R, centre)


@register("radarsat", RadarsatParams)
def radarsat(p: RadarsatParams) -> tuple[list[Part], np.ndarray, float]:
    """Elongated Earth-observation satellite: long bus (x), SAR antenna panel behind it, two
    solar wings at the +x end, fixture and visual target on the +y face."""
    s = p.scale
    L = p.sar_length_m * s
    parts = [
        box("bus", "mli_gold", (3.0 * s, 1.2 * s, 1.2 * s), (0, 0, 0)),
        box("bus_radiator", "beta_cloth", (1.0 * s, 0.01 * s, 0.8 * s), (-0.9 * s, 0.605 * s, 0)),
        box("sar_panel", "mli_silver", (L, 0.08 * s, 1.0 * s), (0, -0.95 * s, 0)),
        box("sar_strut", "aluminium", (0.15 * s, 0.3 * s, 0.15 * s), (0, -0.7 * s, 0)),
    ]
    for sgn in (1, -1):
        parts.append(cylinder(f"yoke_{sgn}", "aluminium", 0.03 * s, 0.3 * s, (0.9 * s, 0, sgn * 0.75 * s)))
        parts.append(box(f"wing_{sgn}", "solar_cell", (1.1 * s, 0.03 * s, 1.1 * s), (0.9 * s, 0, sgn * 1.45 * s)))
    fixture_at = np.array([0.5 * s, 0.6 * s, 0.0])
    parts += grapple_fixture(fixture_at, s)
    return parts, interface_frame(np.array([0.15 * s, 0.6 * s, 0.0])), p.plate_m * s


@register("comms", CommsParams)
def comms(p: CommsParams) -> tuple[list[Part], np.ndarray, float]:
    """Box-shaped communications satellite: cubic bus, long solar wings along z, a dish on +x."""
    s = p.scale
    W = p.wing_length_m * s
    parts = [
        box("bus", "mli_gold", (1.8 * s, 1.8 * s, 1.8 * s), (0, 0, 0)),
        box("bus_radiator", "beta_cloth", (1.2 * s, 0.01 * s, 1.2 * s), (0, -0.905 * s, 0)),
        dish("dish", "beta_cloth", 0.7 * s, 0.22 * s, (0.95 * s, 0, 0), axis=(1, 0, 0)),
        cylinder("dish_feed", "aluminium", 0.03 * s, 0.5 * s, (1.15 * s, 0, 0), axis=(1, 0, 0)),
    ]
    for sgn in (1, -1):
        parts.append(cylinder(f"yoke_{sgn}", "aluminium", 0.03 * s, 0.6 * s, (0, 0, sgn * 1.2 * s)))
        parts.append(box(f"wing_{sgn}", "solar_cell", (1.4 * s, 0.03 * s, W), (0, 0, sgn * (1.5 * s + W / 2))))
    parts += grapple_fixture(np.array([0.35 * s, 0.9 * s, 0.3 * s]), s)
    return parts, interface_frame(np.array([0.1 * s, 0.9 * s, 0.3 * s])), p.plate_m * s


@register("cubesat", CubesatParams)
def cubesat(p: CubesatParams) -> tuple[list[Part], np.ndarray, float]:
    """3U CubeSat (long axis x) with two deployed panels; a small knob as grapple fixture."""
    s = p.scale
    parts = [
        box("bus", "aluminium", (0.34 * s, 0.1 * s, 0.1 * s), (0, 0, 0)),
        box("bus_cells", "solar_cell", (0.3 * s, 0.004 * s, 0.08 * s), (0.0, -0.052 * s, 0)),
    ]
    for sgn in (1, -1):
        parts.append(box(f"wing_{sgn}", "solar_cell", (0.3 * s, 0.004 * s, 0.2 * s), (0, -0.05 * s, sgn * 0.15 * s)))
    parts.append(cylinder("fixture_shaft", "aluminium", 0.008 * s, 0.03 * s, (0.13 * s, 0.065 * s, 0), axis=(0, 1, 0)))
    return parts, interface_frame(np.array([-0.05 * s, 0.05 * s, 0.0])), p.plate_m * s


class CalboardParams(_Params):
    squares: tuple[int, int] = (8, 6)
    square_m: float = Field(0.1, gt=0.005, le=0.5)


@register("calboard", CalboardParams)
def calboard(p: CalboardParams) -> tuple[list[Part], np.ndarray, float]:
    """A calibration target: a black board with white squares on its +y face in a checker pattern
    of ``squares`` (nx, nz), so (nx - 1) x (nz - 1) inner corners (``cv2.findChessboardCorners``)
    in the plane y = BOARD_FACE_M; the visual target sits on the back. The inner corner (i, j)
    is at x = (i + 1 - nx / 2) * square, z = (j + 1 - nz / 2) * square (target frame, metres)."""
    s = p.scale
    nx, nz = p.squares
    q = p.square_m * s
    parts = [box("board", "target_plate", (nx * q, 2 * BOARD_FACE_M, nz * q), (0, 0, 0))]
    for i, j in product(range(nx), range(nz)):
        if (i + j) % 2 == 0:
            x, z = (i + 0.5 - nx / 2) * q, (j + 0.5 - nz / 2) * q
            parts.append(box(f"square_{i}_{j}", "target_dot", (q, SQUARE_THICKNESS_M, q), (x, BOARD_FACE_M, z)))
    back = se3.make_T(np.column_stack([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]), np.array([0.0, -BOARD_FACE_M, 0]))
    return parts, back, min(0.12, 0.8 * nz * q)


BOARD_FACE_M = 0.005
SQUARE_THICKNESS_M = 0.0002  # the squares' faces lie 0.1 mm in front of the board face


def calboard_corners(params: dict | None = None) -> np.ndarray:
    """The board's inner corners (M, 3) in the target frame, metres: rows of constant z, x
    increasing along a row."""
    p = CalboardParams(**(params or {}))
    nx, nz = p.squares
    q = p.square_m * p.scale
    y = BOARD_FACE_M + SQUARE_THICKNESS_M / 2
    return np.array([[(i + 1 - nx / 2) * q, y, (j + 1 - nz / 2) * q] for j in range(nz - 1) for i in range(nx - 1)])


def build_target_model(mockup: str, params: dict | None = None, n_surface_points: int = 20000) -> TargetModel:
    """Build the named mockup's TargetModel; raises UnknownNameError / pydantic ValidationError."""
    param_cls, fn = MOCKUPS.get(mockup)
    p = param_cls(**(params or {}))
    parts, T_target_mount, plate_m = fn(p)
    vt_parts, layout = visual_target_parts(T_target_mount, plate_m)
    parts = parts + vt_parts
    V, F, part_of_face = [], [], []
    offset = 0
    for k, part in enumerate(parts):
        V.append(np.asarray(part.mesh.vertices, dtype=float))
        F.append(np.asarray(part.mesh.faces, dtype=np.int64) + offset)
        part_of_face.append(np.full(len(part.mesh.faces), k))
        offset += len(part.mesh.vertices)
    V, F, part_of_face = np.vstack(V), np.vstack(F), np.concatenate(part_of_face)
    mesh = trimesh.Trimesh(V, F, process=False)
    pts, fidx = trimesh.sample.sample_surface(mesh, n_surface_points, seed=0)
    normals = np.asarray(mesh.face_normals)[fidx]
    return TargetModel(
        name=mockup,
        vertices_m=V,
        faces=F,
        part_of_face=part_of_face,
        part_names=tuple(p.name for p in parts),
        surface_points_m=np.asarray(pts),
        surface_normals=normals,
        visual_target=layout,
        T_target_interface=layout.T_target_vt.copy(),
        symmetries=find_symmetries(np.asarray(pts), V[F]),
        part_materials={p.name: p.material for p in parts},
    )


def cube_group() -> list[np.ndarray]:
    """The 24 proper rotations that map the coordinate axes onto themselves."""
    out = []
    for perm in permutations(range(3)):
        for signs in product((1, -1), repeat=3):
            R = np.zeros((3, 3))
            R[np.arange(3), perm] = signs
            if np.linalg.det(R) > 0:
                out.append(R)
    return out


def find_symmetries(points: np.ndarray, triangles: np.ndarray, tol_m: float = 1e-3) -> np.ndarray:
    """Axis-aligned rotations about the origin that map the surface onto itself: every rotated
    sample lies within ``tol_m`` of the mesh (exact point-triangle distances). Identity first."""
    rng = np.random.default_rng(0)
    probe = points[rng.choice(len(points), size=min(400, len(points)), replace=False)]
    lo, hi = triangles.reshape(-1, 3).min(axis=0) - tol_m, triangles.reshape(-1, 3).max(axis=0) + tol_m
    syms = [np.eye(4)]
    for R in cube_group():
        if np.allclose(R, np.eye(3)):
            continue
        rotated = probe @ R.T
        if np.any(rotated < lo) or np.any(rotated > hi):
            continue  # a point outside the mesh's box, grown by tol_m, is farther than tol_m from it
        if distance_to_mesh(rotated[:16], triangles).max() > tol_m:
            continue  # most rotations fail on the first few points
        if distance_to_mesh(rotated, triangles).max() <= tol_m:
            syms.append(se3.make_T(R, np.zeros(3)))
    return np.stack(syms)
