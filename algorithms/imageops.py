"""Small image helpers shared by the stereo and motion modules (numpy + OpenCV)."""

from __future__ import annotations

import cv2
import numpy as np

from harness.core.camera import StereoRig


def to_uint8(img: np.ndarray, scale_dn: float | None = None) -> np.ndarray:
    """Stretch a DN image to 8 bits; ``scale_dn`` maps to 255 (default: the 99.9th percentile)."""
    if scale_dn is None:
        scale_dn = robust_max(img)
    scale_dn = max(float(scale_dn), 1.0)
    return cv2.convertScaleAbs(img.astype(np.float32), alpha=255.0 / scale_dn)


def robust_max(img: np.ndarray) -> float:
    """99.9th percentile of a subsampled image (cheap and robust to hot pixels)."""
    return float(np.percentile(img[::4, ::4], 99.9))


def image_problem(img: np.ndarray, bit_depth: int, min_signal_dn: float = 8.0, max_saturated: float = 0.3) -> str:
    """Why an image cannot be used ("" when it can): blank, or mostly saturated."""
    full = 2**bit_depth - 1
    sub = img[::4, ::4]
    if float(sub.max()) < min_signal_dn:
        return "blank image (no signal above the noise floor)"
    lit = sub > min_signal_dn
    if np.count_nonzero(sub >= full) > max_saturated * max(np.count_nonzero(lit), 1) and np.mean(sub >= full) > 0.05:
        return "image saturated"
    return ""


def is_rectified(rig: StereoRig, tol: float = 1e-9) -> bool:
    """True when the rig is already row-aligned: same K, no distortion, pure x baseline."""
    L, R = rig.left, rig.right
    same_k = np.allclose(L.K, R.K, atol=tol) and not any(L.dist) and not any(R.dist)
    T = rig.T_left_right
    return bool(same_k and np.allclose(T[:3, :3], np.eye(3), atol=tol) and np.allclose(T[1:3, 3], 0, atol=tol))


class Rectifier:
    """Row-aligns a stereo pair (identity when the rig is rectified already).

    After ``rectify``, disparity d at left pixel (u, v) gives depth ``f * B / d`` in the rectified
    left frame; ``R_left_rect`` rotates rectified points back into the left camera frame.
    """

    def __init__(self, rig: StereoRig):
        self.rig = rig
        self.identity = is_rectified(rig)
        L = rig.left
        if self.identity:
            self.K_rect = L.K.copy()
            self.R_left_rect = np.eye(3)
            self.maps = None
        else:
            T_right_left = np.linalg.inv(rig.T_left_right)
            size = (L.width_px, L.height_px)
            R1, R2, P1, P2, *_ = cv2.stereoRectify(
                L.K,
                np.array(L.dist),
                rig.right.K,
                np.array(rig.right.dist),
                size,
                T_right_left[:3, :3],
                T_right_left[:3, 3],
                alpha=0,
            )
            self.K_rect = P1[:3, :3].copy()
            self.R_left_rect = R1.T
            self.maps = (
                cv2.initUndistortRectifyMap(L.K, np.array(L.dist), R1, P1, size, cv2.CV_16SC2),
                cv2.initUndistortRectifyMap(rig.right.K, np.array(rig.right.dist), R2, P2, size, cv2.CV_16SC2),
            )
        self.f_px = float(self.K_rect[0, 0])
        self.cx_px = float(self.K_rect[0, 2])
        self.cy_px = float(self.K_rect[1, 2])
        self.baseline_m = rig.baseline_m

    def rectify(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.maps is None:
            return left, right
        (l1, l2), (r1, r2) = self.maps
        return cv2.remap(left, l1, l2, cv2.INTER_LINEAR), cv2.remap(right, r1, r2, cv2.INTER_LINEAR)

    def triangulate(self, u: np.ndarray, v: np.ndarray, disparity_px: np.ndarray) -> np.ndarray:
        """Rectified left pixels and disparities -> (N, 3) points in the left camera frame."""
        Z = self.f_px * self.baseline_m / disparity_px
        p = np.column_stack([(u - self.cx_px) * Z / self.f_px, (v - self.cy_px) * Z / self.f_px, Z])
        return p @ self.R_left_rect.T


def patches(img: np.ndarray, rows: np.ndarray, cols: np.ndarray, half: int, step: int = 1) -> np.ndarray:
    """Zero-mean, unit-norm (n, k*k) float32 patches centred on integer pixels, sampled every ``step``
    pixels over a (2h+1)-pixel window (k = len(range(-h, h+1, step)) after centring).

    ``img`` must be padded by ``half`` already (pixel (r, c) of the original is at (r+h, c+h)).
    """
    k = np.arange(-half, half + 1, step)
    k = k - (k[0] + k[-1]) // 2 if step > 1 else k
    dr, dc = np.meshgrid(k, k, indexing="ij")
    # one gather on flat indices: the same pixels as img[rows + half + dr, cols + half + dc], 3-4x faster
    W = img.shape[1]
    idx = ((rows + half) * W + (cols + half))[:, None] + (dr * W + dc).ravel()[None, :]
    P = np.take(img.ravel(), idx).astype(np.float32)
    P -= P.mean(axis=1, keepdims=True)
    n = np.linalg.norm(P, axis=1, keepdims=True)
    return P / np.maximum(n, 1e-3)
