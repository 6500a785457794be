"""Central data types shared by every layer (see ARCHITECTURE section 3)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class VisualTargetLayout:
    """A planar visual target of circular dots.

    ``T_target_vt`` maps the visual-target frame (origin at the plate centre, z along the plate
    normal, towards the approaching camera) into the satellite's target frame.
    ``dots_vt_m`` (N, 3) are dot centres in the visual-target frame (z = height above the plate),
    ``dot_radii_m`` (N,) their radii. The layout is asymmetric so each dot can be identified.
    """

    T_target_vt: np.ndarray
    dots_vt_m: np.ndarray
    dot_radii_m: np.ndarray
    plate_size_m: tuple[float, float]

    @property
    def dots_target_m(self) -> np.ndarray:
        """Dot centres (N, 3) in the target frame, metres."""
        R, t = self.T_target_vt[:3, :3], self.T_target_vt[:3, 3]
        return self.dots_vt_m @ R.T + t

    @property
    def normal_target(self) -> np.ndarray:
        """Plate normal (3,) in the target frame."""
        return self.T_target_vt[:3, 2].copy()


@dataclass(frozen=True)
class TargetModel:
    """What the vision system may know about the target satellite (prior knowledge).

    All arrays are in the target frame, metres. ``part_of_face`` (F,) indexes ``part_names``
    (the renderer assigns materials by part). ``symmetries`` (S, 4, 4) are the rigid motions that
    map the shape onto itself (identity first), used by symmetric metrics such as ADI.
    ``T_target_interface`` is the grapple fixture's approach frame: z points out of the fixture
    along the approach axis, its origin is where the end-effector camera aims at contact.
    """

    name: str
    vertices_m: np.ndarray
    faces: np.ndarray
    part_of_face: np.ndarray
    part_names: tuple[str, ...]
    surface_points_m: np.ndarray
    surface_normals: np.ndarray
    visual_target: VisualTargetLayout
    T_target_interface: np.ndarray
    symmetries: np.ndarray
    part_materials: dict[str, str] = field(default_factory=dict)

    @property
    def bounding_radius_m(self) -> float:
        return float(np.max(np.linalg.norm(self.vertices_m, axis=1)))

    @property
    def triangles_m(self) -> np.ndarray:
        """Triangles (F, 3, 3) in the target frame."""
        return self.vertices_m[self.faces]


@dataclass(frozen=True)
class StereoFrame:
    """One synchronised stereo pair as the vision system sees it: images and timing, no truth.

    ``left``/``right`` are (H, W) uint16 digital numbers in [0, 2**bit_depth - 1].
    """

    index: int
    t_s: float
    left: np.ndarray
    right: np.ndarray
    exposure_ms: float
    bit_depth: int


@dataclass(frozen=True)
class FrameTruth:
    """Ground truth of one frame (from the scenario, never from the images).

    Directions are unit vectors in the left-camera frame pointing from the target towards the
    Sun and towards the Earth's centre. ``sun_fraction`` is 1 in sunlight, 0 in umbra.
    """

    index: int
    t_s: float
    T_left_target: np.ndarray
    T_right_target: np.ndarray
    range_m: float
    range_centre_m: float
    range_interface_m: float
    sun_dir_left: np.ndarray
    earth_dir_left: np.ndarray
    sun_fraction: float
    sun_phase_deg: float
    dots_visible_left: np.ndarray
    dots_visible_right: np.ndarray

    @property
    def eclipse(self) -> bool:
        return self.sun_fraction <= 0.0
