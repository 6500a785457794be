"""Stage 0 of the pipeline: undistort and rectify the stereo pair with the calibration it is given.

The edge stereo and the target pose assume an ideal, row-aligned pinhole pair. A calibration
(``rig.json``) with lens distortion or a right camera that is not a pure +x translation of the
left one is rectified first (``cv2.stereoRectify``'s rotations R1, R2, and one pinhole camera of
the left camera's focal length and principal point for both, so the image size and scale stay);
the pipeline then runs on the rectified pair, and its poses are turned back into the left
camera's frame: ``T_left_target = R1^T T_rect_target``. An ideal rig passes through untouched
(the same arrays, bit for bit).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from harness.core import se3
from harness.core.camera import CameraIntrinsics, StereoRig
from harness.core.types import StereoFrame


def is_rectified(rig: StereoRig, tol: float = 1e-12) -> bool:
    """No distortion, one pinhole for both cameras, the right one along the left one's +x."""
    T = rig.T_left_right
    return (
        not rig.left.distorted
        and not rig.right.distorted
        and rig.left == rig.right
        and np.allclose(T[:3, :3], np.eye(3), atol=tol)
        and abs(T[1, 3]) <= tol
        and abs(T[2, 3]) <= tol
        and T[0, 3] > 0
    )


class Rectifier:
    """Rectification maps of a rig, the rectified rig, and the pose's way back."""

    def __init__(self, rig: StereoRig):
        self.given = rig
        self.identity = is_rectified(rig)
        if self.identity:
            self.rig, self.R1 = rig, np.eye(3)
            return
        import cv2

        L, R = rig.left, rig.right
        T_right_left = se3.invert(rig.T_left_right)
        size = (L.width_px, L.height_px)
        R_rl, t_rl = T_right_left[:3, :3], T_right_left[:3, 3].reshape(3, 1)
        R1, R2, _, _, _, _, _ = cv2.stereoRectify(
            L.K, np.asarray(L.dist), R.K, np.asarray(R.dist), size, R_rl, t_rl, flags=cv2.CALIB_ZERO_DISPARITY, alpha=-1
        )
        f = L.fx_px
        ideal = CameraIntrinsics(L.width_px, L.height_px, f, f, L.cx_px, L.cy_px)
        self.R1 = R1
        self.rig = StereoRig.parallel(ideal, rig.baseline_m)
        self._maps = [
            cv2.initUndistortRectifyMap(c.K, np.asarray(c.dist), Ri, ideal.K, size, cv2.CV_32FC1)
            for c, Ri in ((L, R1), (R, R2))
        ]

    def __getstate__(self) -> dict:  # checkpoints hold the rig, not the maps (rebuilt on load)
        return {"given": self.given}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["given"])

    def frame(self, frame: StereoFrame) -> StereoFrame:
        """The pair as the rectified rig sees it."""
        if self.identity:
            return frame
        import cv2

        left, right = (
            cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            for img, (mx, my) in zip((frame.left, frame.right), self._maps, strict=True)
        )
        return dataclasses.replace(frame, left=left, right=right)

    def to_camera(self, T_rect_target: np.ndarray | None) -> np.ndarray | None:
        """A pose in the rectified left frame, in the left camera's own frame."""
        if self.identity or T_rect_target is None:
            return T_rect_target
        return se3.make_T(self.R1.T, np.zeros(3)) @ T_rect_target
