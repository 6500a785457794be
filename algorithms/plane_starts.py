"""Acquisition starts for close, partial views: the data's dominant plane laid on a model face.

Close in, the camera sees one face of the bus and parts of what stands on it. The data's principal
axes then say nothing of the model's (the face's in-plane spread is whatever part of it is in view),
so the PCA starts of ``algorithms.acquisition`` miss: on mv_comms_interface_lowsun at 2-10 m the
stereo points' dominant plane (RANSAC, 1 % of range) held 0.89-0.99 of them and lay within 0.1-1.8 deg
of a model face (issue 9's note). Here the plane's normal, turned towards the camera, is laid on each
of the model's largest flat-face orientations (outward normals, area-weighted); the roll about that
normal and the translation in the plane come from a 2D correlation (FFT) of the plane's points with
the model's faces of that orientation, projected on the plane and turned through every roll; the
height along the normal from the face's plane.

Why 2D: the 3D voxel templates of the PCA starts have a voxel of a tenth of the model's bounding
radius (47 cm on the comms mockup, whose wings make it 4.75 m), so a bus face seen at 6 m covers a
few voxels and the correlation barely changes with the roll (28-40 over all rolls, 31 at the truth's,
in a scratch check); projected on the plane, 40 pixels per radius (12 cm) are cheap (6 orientations x
36 rolls of 176 x 176 pixels, 70-80 ms for the plane and the starts on a 2000-point cloud in a scratch
timing beside another job; the whole attempt's median stayed 0.17 s in ``benchmarks/acquisition_frames.py``)
and put a start within 10 deg / 30 cm of the truth on 10 of 12 face-on views at 5 m where the PCA starts
reach 1 (``tests/test_plane_starts.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

from harness.core.types import TargetModel


def _unit_normals_areas(model: TargetModel) -> tuple[np.ndarray, np.ndarray]:
    """Per triangle: its outward unit normal (F, 3) (``model_index.face_normals``) and area (F,), m^2."""
    from algorithms.model_index import face_normals

    tri = model.triangles_m
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return face_normals(model), area


def face_orientations(model: TargetModel, k: int, tol_deg: float = 10.0, min_share: float = 0.02) -> np.ndarray:
    """The model's ``k`` largest flat-face orientations (K <= k, 3), target frame, largest first.

    Triangles are clustered greedily by outward normal (largest area first, every triangle within
    ``tol_deg`` joins); a cluster's normal is the area-weighted mean of its triangles'. Clusters
    under ``min_share`` of the model's area (a dish's facets) are dropped."""
    unit, area = _unit_normals_areas(model)
    free = area > 0
    cos_tol = np.cos(np.radians(tol_deg))
    out, shares = [], []
    while free.any() and len(out) < k:
        seed = int(np.argmax(np.where(free, area, -1.0)))
        member = free & (unit @ unit[seed] >= cos_tol)
        free &= ~member
        share = area[member].sum() / area.sum()
        if share < min_share:
            continue
        mean = (unit[member] * area[member, None]).sum(axis=0)
        out.append(mean / np.linalg.norm(mean))
        shares.append(share)
    order = np.argsort(shares, kind="stable")[::-1]
    return np.asarray(out, float).reshape(-1, 3)[order]


def dominant_plane(
    points: np.ndarray, tol_m: float, rng: np.random.Generator, iterations: int = 200
) -> tuple[np.ndarray, float, np.ndarray]:
    """RANSAC plane of the points (N, 3), camera frame: its unit normal (3,) turned towards the
    camera (the origin), the fraction of points within ``tol_m`` of it, and the inliers' centroid (3,).
    The normal is refitted (least squares) on the best sample's inliers."""
    p = np.asarray(points, float)
    idx = rng.integers(0, len(p), size=(iterations, 3))
    a, b, c = p[idx[:, 0]], p[idx[:, 1]], p[idx[:, 2]]
    nrm = np.cross(b - a, c - a)
    length = np.linalg.norm(nrm, axis=1)
    ok = length > 1e-12
    nrm, a = nrm[ok] / length[ok, None], a[ok]
    if len(nrm) == 0:
        return np.array([0.0, 0.0, -1.0]), 0.0, p.mean(axis=0)
    dist = np.abs((p[None] - a[:, None]) @ nrm[..., None])[..., 0]  # (I, N)
    best = int(np.argmax((dist < tol_m).sum(axis=1)))
    inl = p[dist[best] < tol_m]
    centre = inl.mean(axis=0)
    _, V = np.linalg.eigh(np.cov((inl - centre).T)) if len(inl) >= 3 else (None, nrm[best][:, None])
    normal = V[:, 0]
    if normal @ centre > 0:  # towards the camera: the face's outward normal
        normal = -normal
    fraction = float(np.mean(np.abs((p - centre) @ normal) < tol_m))
    return normal, fraction, centre


def frame_with_x(axis: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose first row is the unit ``axis`` (the rest completes it right-handed)."""
    x = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.eye(3)[int(np.argmin(np.abs(x)))]
    y = np.cross(x, helper)
    y /= np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)])


@dataclass(frozen=True)
class FaceTemplates:
    """2D occupancy templates of the model's largest face orientations, rolled about each normal.

    Per orientation j: ``frames[j]`` (3, 3), rows the outward normal then two in-plane axes (target
    frame); ``heights_m[j]`` (H,) the heights above the model's centroid, along the normal, of its
    largest parallel planes (nan-padded); ``spectra[j, r]`` the conjugated 2D FFT of the samples on
    faces of that orientation, projected on the plane about the centroid and turned by
    ``angles_rad[r]``, on ``size`` x ``size`` pixels of ``pixel_m``."""

    c_model: np.ndarray
    frames: np.ndarray
    heights_m: np.ndarray
    pixel_m: float
    size: int
    angles_rad: np.ndarray
    spectra: np.ndarray


def _rasterise(yz: np.ndarray, pixel_m: float, size: int) -> np.ndarray:
    """Binary occupancy (size, size) float32 of 2D points (N, 2) about the grid's centre."""
    ij = np.floor(yz / pixel_m).astype(np.int64) + size // 2
    ok = np.all((ij >= 0) & (ij < size), axis=1)
    g = np.zeros((size, size), np.float32)
    g[ij[ok, 0], ij[ok, 1]] = 1.0
    return g


def _plane_heights(h: np.ndarray, area: np.ndarray, bin_m: float, n: int, min_share: float = 0.15) -> np.ndarray:
    """Up to ``n`` heights (m) holding the most area (each at least ``min_share`` of it), largest first."""
    bins = np.round(h / bin_m).astype(np.int64)
    _, inv = np.unique(bins, return_inverse=True)
    per = np.bincount(inv, weights=area)
    order = np.argsort(per)[::-1]
    keep = [k for k in order[:n] if per[k] >= min_share * per.sum()]
    return np.array([np.average(h[inv == k], weights=area[inv == k]) for k in keep])


def build_face_templates(
    model: TargetModel, k: int, n_rotations: int, pixels_per_radius: float, n_heights: int = 2, tol_deg: float = 10.0
) -> FaceTemplates:
    from algorithms.model_index import sample_surface

    radius = model.bounding_radius_m
    pixel = radius / pixels_per_radius
    size = int(2 * np.ceil(2.2 * pixels_per_radius))
    pts, face = sample_surface(model, pixel / 2.0)
    tri = model.triangles_m
    unit, area = _unit_normals_areas(model)
    c = pts.mean(axis=0)
    angles = 2 * np.pi * np.arange(n_rotations) / n_rotations
    frames, heights, spectra = [], [], []
    for normal in face_orientations(model, k, tol_deg):
        R = frame_with_x(normal)
        member = unit[face] @ normal >= np.cos(np.radians(tol_deg))
        canon = (pts[member] - c) @ R.T
        tri_in = unit @ normal >= np.cos(np.radians(tol_deg))
        h_tri = (tri[tri_in].mean(axis=1) - c) @ normal
        hs = _plane_heights(h_tri, area[tri_in], pixel, n_heights)
        heights.append(np.pad(hs, (0, n_heights - len(hs)), constant_values=np.nan))
        frames.append(R)
        rolled = []
        for a in angles:
            ca, sa = np.cos(a), np.sin(a)
            yz = canon[:, 1:] @ np.array([[ca, sa], [-sa, ca]])  # (y, z) turned by a, as rot_x(a)
            rolled.append(np.conj(np.fft.rfft2(_rasterise(yz, pixel, size))))
        spectra.append(np.stack(rolled))
    return FaceTemplates(
        c,
        np.asarray(frames).reshape(-1, 3, 3),
        np.asarray(heights).reshape(-1, n_heights),
        pixel,
        size,
        angles,
        np.asarray(spectra, np.complex64).reshape(-1, n_rotations, size, size // 2 + 1),
    )


def face_hypotheses(
    points: np.ndarray,
    normal: np.ndarray,
    centre: np.ndarray,
    tol_m: float,
    tp: FaceTemplates,
    per_face: int,
    workers: int = 1,
) -> list[tuple[np.ndarray, float, int]]:
    """Poses (4, 4) T_cam_target from the points' plane (camera frame; ``normal`` towards the
    camera, through ``centre``, inliers within ``tol_m``) laid on each face orientation: for each,
    the ``per_face`` best rolls (at least 2 template steps apart) by 2D correlation of the plane's inliers with the
    templates, each at every listed height. Each comes with its correlation and orientation index."""
    from harness.core import se3

    inl = points[np.abs((points - centre) @ normal) < tol_m]
    if len(inl) < 3:
        return []
    c_in = inl.mean(axis=0)
    R_cd = frame_with_x(normal)
    yz = (inl - c_in) @ R_cd[1:].T
    D = sfft.rfft2(_rasterise(yz, tp.pixel_m, tp.size)).astype(np.complex64)
    corr = sfft.irfft2(tp.spectra * D, s=(tp.size, tp.size), axes=(2, 3), workers=workers)  # (K, n_rot, size, size)
    K, n_rot = corr.shape[:2]
    flat = corr.reshape(K, n_rot, -1)
    j_best = flat.argmax(axis=2)
    score = np.take_along_axis(flat, j_best[..., None], axis=2)[..., 0]
    out = []
    for f in range(K):
        chosen: list[int] = []
        for r in np.argsort(-score[f], kind="stable"):
            if all(min(abs(r - q), n_rot - abs(r - q)) >= 2 for q in chosen):
                chosen.append(int(r))
            if len(chosen) == per_face:
                break
        for r in chosen:
            s = (np.array(np.unravel_index(j_best[f, r], (tp.size, tp.size))) + tp.size // 2) % tp.size - tp.size // 2
            R = R_cd.T @ se3.rot_x(tp.angles_rad[r]) @ tp.frames[f]
            for h in tp.heights_m[f][np.isfinite(tp.heights_m[f])]:
                t_dc = np.array([-h, *(s * tp.pixel_m)])
                t = c_in + R_cd.T @ t_dc - R @ tp.c_model
                out.append((se3.make_T(R, t), float(score[f, r]), f))
    return out
