"""Building blocks of the mockups: named parts with a material label, merged into one model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from harness.core import se3


@dataclass(frozen=True)
class Part:
    name: str
    material: str
    mesh: trimesh.Trimesh


def box(name: str, material: str, extents: tuple[float, float, float], centre: tuple[float, float, float]) -> Part:
    return Part(name, material, trimesh.creation.box(extents=extents, transform=se3.make_T(np.eye(3), centre)))


def cylinder(
    name: str,
    material: str,
    radius: float,
    height: float,
    centre: tuple[float, float, float],
    axis: tuple[float, float, float] = (0, 0, 1),
    sections: int = 32,
) -> Part:
    """Closed cylinder with its axis along ``axis`` through ``centre``."""
    R = _rotation_z_to(np.asarray(axis, dtype=float))
    T = se3.make_T(R, centre)
    return Part(name, material, trimesh.creation.cylinder(radius=radius, height=height, sections=sections, transform=T))


def dish(
    name: str,
    material: str,
    radius: float,
    depth: float,
    centre: tuple[float, float, float],
    axis: tuple[float, float, float],
    sections: int = 48,
) -> Part:
    """A paraboloid reflector (a thin shell) opening along ``axis``; vertex at ``centre``."""
    r = np.linspace(0.0, radius, 10)
    z = depth * (r / radius) ** 2
    profile = np.column_stack([r, z])
    inner = profile[::-1] + np.array([0.0, -0.01])
    line = np.vstack([profile, inner])
    mesh = trimesh.creation.revolve(line, sections=sections)
    mesh.apply_transform(se3.make_T(_rotation_z_to(np.asarray(axis, dtype=float)), centre))
    return Part(name, material, mesh)


def _rotation_z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation taking +z onto ``axis``."""
    a = axis / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, a)
    s, c = np.linalg.norm(v), float(np.dot(z, a))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return se3.so3_exp(v / s * np.arctan2(s, c))
