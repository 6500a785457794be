"""Pinhole cameras and stereo rigs in the OpenCV convention.

OpenCV camera frame: x right, y down, z forward; pixel (u, v) has its centre at integer
coordinates, (0, 0) being the centre of the top-left pixel. Frames named ``cam``, ``left`` and
``right`` always use this convention; the conversion to Mitsuba's frame lives in
``harness.core.conventions`` and nowhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from harness.core import se3


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics with optional OpenCV distortion (k1, k2, p1, p2, k3)."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    dist: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    @classmethod
    def from_hfov(cls, width_px: int, height_px: int, hfov_deg: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, horizontal fov in degrees."""
        f = (width_px / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width_px, height_px, f, f, (width_px - 1) / 2.0, (height_px - 1) / 2.0)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx_px, 0, self.cx_px], [0, self.fy_px, self.cy_px], [0, 0, 1.0]])

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2 * math.atan((self.width_px / 2.0) / self.fx_px))

    @property
    def distorted(self) -> bool:
        return any(k != 0.0 for k in self.dist)

    def project(self, p_cam: np.ndarray) -> np.ndarray:
        """Project points (N, 3) in this camera's frame to pixels (N, 2), through the lens
        distortion when there is one (OpenCV's Brown-Conrady model, as ``cv2.projectPoints``)."""
        p = np.asarray(p_cam, dtype=float)
        z = p[:, 2]
        x, y = p[:, 0] / z, p[:, 1] / z
        if self.distorted:
            x, y = distort_normalised(x, y, self.dist)
        return np.column_stack([self.fx_px * x + self.cx_px, self.fy_px * y + self.cy_px])

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Unit ray directions (N, 3) in the camera frame through pixels uv (N, 2) (undistorted
        first when the lens distorts: ``cv2.undistortPoints``, iterated to 1e-12)."""
        uv = np.asarray(uv, dtype=float)
        if self.distorted:
            import cv2

            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
            xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), self.K, np.asarray(self.dist), criteria=crit)
            d = xy.reshape(-1, 2)
        else:
            d = np.column_stack([(uv[:, 0] - self.cx_px) / self.fx_px, (uv[:, 1] - self.cy_px) / self.fy_px])
        d = np.column_stack([d, np.ones(len(d))])
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def in_image(self, uv: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
        """True where pixel positions lie inside the image (pixel edges at -0.5 and W - 0.5)."""
        u, v = uv[:, 0], uv[:, 1]
        lo = -0.5 + margin_px
        return (u >= lo) & (v >= lo) & (u <= self.width_px - 0.5 - margin_px) & (v <= self.height_px - 0.5 - margin_px)

    def to_dict(self) -> dict:
        return {
            "width_px": self.width_px,
            "height_px": self.height_px,
            "fx_px": self.fx_px,
            "fy_px": self.fy_px,
            "cx_px": self.cx_px,
            "cy_px": self.cy_px,
            "dist": list(self.dist),
        }

    @classmethod
    def from_dict(cls, d: dict) -> CameraIntrinsics:
        return cls(
            int(d["width_px"]),
            int(d["height_px"]),
            float(d["fx_px"]),
            float(d["fy_px"]),
            float(d["cx_px"]),
            float(d["cy_px"]),
            tuple(float(x) for x in d.get("dist", (0.0,) * 5)),
        )


def distort_normalised(x: np.ndarray, y: np.ndarray, dist: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's distortion of normalised image coordinates (k1, k2, p1, p2, k3)."""
    k1, k2, p1, p2, k3 = (list(dist) + [0.0] * 5)[:5]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


@dataclass(frozen=True)
class StereoRig:
    """Two cameras; ``T_left_right`` maps right-camera points into the left-camera frame."""

    left: CameraIntrinsics
    right: CameraIntrinsics
    T_left_right: np.ndarray

    @classmethod
    def parallel(cls, intrinsics: CameraIntrinsics, baseline_m: float) -> StereoRig:
        """A rectified rig: the right camera sits ``baseline_m`` along the left camera's +x."""
        return cls(intrinsics, intrinsics, se3.make_T(np.eye(3), [baseline_m, 0.0, 0.0]))

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.T_left_right[:3, 3]))

    def to_dict(self) -> dict:
        """OpenCV-style description (K, dist, R and T of the right camera w.r.t. the left)."""
        T_right_left = se3.invert(self.T_left_right)
        return {
            "convention": "opencv (x right, y down, z forward; pixel centres at integers)",
            "left": self.left.to_dict() | {"K": self.left.K.tolist()},
            "right": self.right.to_dict() | {"K": self.right.K.tolist()},
            "T_left_right": self.T_left_right.tolist(),
            # cv2.stereoCalibrate's R, T map left-camera points into the right camera frame.
            "R": T_right_left[:3, :3].tolist(),
            "T": T_right_left[:3, 3].tolist(),
            "baseline_m": self.baseline_m,
        }

    @classmethod
    def from_dict(cls, d: dict) -> StereoRig:
        return cls(
            CameraIntrinsics.from_dict(d["left"]),
            CameraIntrinsics.from_dict(d["right"]),
            np.asarray(d["T_left_right"], dtype=float),
        )
