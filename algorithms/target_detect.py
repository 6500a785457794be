"""Visual-target dot detection (paper section 4.5): adaptive segmentation, blob/ellipse tests,
sub-pixel centroids, identification against the known asymmetric layout.

All pixels are (u, v) in the OpenCV convention of the camera that took the image.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np


def blobs(
    img8: np.ndarray,
    offset: tuple[int, int] = (0, 0),
    min_area: int = 4,
    max_area: int = 40000,
    min_fill: float = 0.75,
    max_aspect: float = 4.0,
    level: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Bright elliptical blobs of an 8-bit image (Otsu threshold): centroids (K, 2), radii (K,).

    A blob is kept when its area is close to that of the ellipse with its second moments
    (``min_fill``) and its axis ratio is at most ``max_aspect``: dots pass, irregular glints do not.
    The centroid is intensity-weighted above the threshold (sub-pixel).
    """
    if int(img8.max()) < 24:  # nothing but noise in this window
        return np.zeros((0, 2)), np.zeros(0)
    if level is None:
        thr, mask = cv2.threshold(img8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    else:
        thr, mask = cv2.threshold(img8, level, 255, cv2.THRESH_BINARY)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return np.zeros((0, 2)), np.zeros(0)
    area = stats[1:, cv2.CC_STAT_AREA].astype(float)
    keep = np.flatnonzero((area >= min_area) & (area <= max_area)) + 1
    if len(keep) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    v, u = np.nonzero(lab)
    L = lab[v, u]
    w = img8[v, u].astype(float) - thr + 1.0
    sw = np.bincount(L, w, n)
    cu, cv_ = np.bincount(L, w * u, n) / np.maximum(sw, 1e-9), np.bincount(L, w * v, n) / np.maximum(sw, 1e-9)
    # unweighted second moments for the shape test
    cnt = np.bincount(L, None, n).astype(float)
    mu, mv = np.bincount(L, u, n) / np.maximum(cnt, 1), np.bincount(L, v, n) / np.maximum(cnt, 1)
    suu = np.bincount(L, u * u, n) / np.maximum(cnt, 1) - mu**2 + 1 / 12
    svv = np.bincount(L, v * v, n) / np.maximum(cnt, 1) - mv**2 + 1 / 12
    suv = np.bincount(L, u * v, n) / np.maximum(cnt, 1) - mu * mv
    tr, det = suu + svv, suu * svv - suv**2
    disc = np.sqrt(np.maximum(tr**2 / 4 - det, 0))
    l1, l2 = tr / 2 + disc, np.maximum(tr / 2 - disc, 1e-9)
    fill = cnt / (4 * np.pi * np.sqrt(l1 * l2))
    ok = keep[(fill[keep] > min_fill) & (fill[keep] < 1.3) & (np.sqrt(l1[keep] / l2[keep]) <= max_aspect)]
    ok = np.array([k for k in ok if _circular(lab, stats[k], k)], dtype=int)
    uv = np.column_stack([cu[ok] + offset[0], cv_[ok] + offset[1]])
    return uv, np.sqrt(cnt[ok] / np.pi)


def blobs_multilevel(img8: np.ndarray, min_area: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Blobs of a whole image at several thresholds (Otsu, then lower), merged: dim dots beside
    bright glints survive. The image should be background-subtracted (``highpass``)."""
    if int(img8.max()) < 24:
        return np.zeros((0, 2)), np.zeros(0)
    otsu, _ = cv2.threshold(img8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    uv, rad = [], []
    for level in (otsu, otsu / 2, otsu / 4):
        if level < 24:  # the noise floor of the 8-bit view
            break
        u, r = blobs(img8, min_area=min_area, level=level)
        for p, q in zip(u, r, strict=True):
            if all(np.hypot(*(p - o)) > max(q, ro) for o, ro in zip(uv, rad, strict=True)):
                uv.append(p)
                rad.append(q)
    return np.array(uv).reshape(-1, 2), np.array(rad)


def highpass(img8: np.ndarray, size: int) -> np.ndarray:
    """The image minus its local mean (a box of ``size`` pixels): small bright things stand out."""
    return cv2.subtract(img8, cv2.blur(img8, (size, size)))


def _circular(lab: np.ndarray, stat: np.ndarray, k: int, min_circularity: float = 0.8) -> bool:
    """4 pi area / perimeter^2 of the blob's contour: a digitised disc scores 0.83-0.93, a square
    0.785. Blobs under 40 pixels are too coarse for the test and pass (the fill test still applies)."""
    if stat[cv2.CC_STAT_AREA] < 40:
        return True
    x, y, w, h = (int(stat[i]) for i in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
    sub = np.pad((lab[y : y + h, x : x + w] == k).astype(np.uint8), 1)
    contours, _ = cv2.findContours(sub, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c = max(contours, key=cv2.contourArea)
    P = cv2.arcLength(c, True)
    return P > 0 and 4 * np.pi * cv2.contourArea(c) / P**2 >= min_circularity


def identify(
    uv: np.ndarray,
    layout_xy: np.ndarray,
    tol_rel: float = 0.08,
    min_hits: int = 5,
) -> tuple[np.ndarray, np.ndarray]:
    """Match detected blobs to the layout's dots with no prior.

    Hypotheses map 4 vertices of the blobs' convex hull onto 4 vertices of the layout's hull, both
    in hull order (either sense, any rotation), by a homography; the hypothesis that lands the most
    layout dots on distinct blobs wins. Four points always fit a homography, so a hypothesis must
    land at least ``min_hits`` (> 4) dots. Returns (dot index (M,), blob index (M,)), or empty.
    """
    empty = (np.zeros(0, int), np.zeros(0, int))
    if len(uv) < 4:
        return empty
    hull_b = cv2.convexHull(uv.astype(np.float32), returnPoints=False).ravel()
    hull_m = cv2.convexHull(layout_xy.astype(np.float32), returnPoints=False).ravel()
    if len(hull_b) < 4 or len(hull_b) > 10:
        return empty
    scale = np.ptp(uv[hull_b], axis=0).max()
    model = layout_xy.astype(np.float32)
    best, best_pairs = 0, empty
    quads_m = [model[hull_m[list(c)]] for c in itertools.combinations(range(len(hull_m)), 4)]
    for combo in itertools.combinations(range(len(hull_b)), 4):
        src = uv[hull_b[list(combo)]].astype(np.float32)
        for quad, shift, flip in itertools.product(quads_m, range(4), (False, True)):
            corners = np.roll(quad[::-1] if flip else quad, shift, axis=0)
            H = cv2.getPerspectiveTransform(corners, src)
            proj = cv2.perspectiveTransform(model[None], H)[0]
            d = np.linalg.norm(proj[:, None, :] - uv[None, :, :], axis=2)
            j = np.argmin(d, axis=1)
            hit = d[np.arange(len(model)), j] < tol_rel * scale
            if hit.sum() > best and len(set(j[hit])) == hit.sum():
                best, best_pairs = int(hit.sum()), (np.flatnonzero(hit), j[hit])
                if best == len(model):
                    return best_pairs
    return best_pairs if best >= min_hits else empty


def identify_in_clutter(
    uv: np.ndarray, rad: np.ndarray, layout_xy: np.ndarray, dot_radius_m: float, max_groups: int = 40
) -> tuple[np.ndarray, np.ndarray]:
    """``identify`` among many blobs: candidate groups are a blob and its nearest neighbours of
    similar radius, no farther apart than the layout's extent in dot radii allows."""
    n_dots = len(layout_xy)
    if len(uv) < 4:
        return np.zeros(0, int), np.zeros(0, int)
    extent = np.ptp(layout_xy, axis=0).max() / dot_radius_m  # layout size in dot radii
    d = np.linalg.norm(uv[:, None] - uv[None], axis=2)
    groups = []
    for i in np.argsort(-rad):
        similar = np.flatnonzero((rad > 0.6 * rad[i]) & (rad < 1.6 * rad[i]) & (d[i] < 1.6 * extent * rad[i]))
        if len(similar) < 4:
            continue
        g = similar[np.argsort(d[i, similar])][:n_dots]
        key = frozenset(g.tolist())
        if key not in groups:
            groups.append(key)
        if len(groups) >= max_groups:
            break
    best = (np.zeros(0, int), np.zeros(0, int))
    for key in groups:
        g = np.array(sorted(key))
        dot, blob = identify(uv[g], layout_xy)
        if len(dot) > len(best[0]):
            best = (dot, g[blob])
            if len(dot) == n_dots:
                break
    return best
