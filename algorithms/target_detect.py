"""Visual-target dot detection (paper section 4.5): adaptive segmentation, blob/ellipse tests,
sub-pixel centroids, identification against the known asymmetric layout.

All pixels are (u, v) in the OpenCV convention of the camera that took the image.
"""

from __future__ import annotations

import functools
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


NOISE_FLOOR_8BIT = 16  # DN 3-4 of read noise in the log view (knee 8 DN): below it, noise blobs


def blobs_multilevel(img8: np.ndarray, min_area: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Blobs of a whole image at several thresholds (Otsu, then lower, never under the noise
    floor), merged: dim dots beside bright glints survive, and a dark image whose Otsu level falls
    under the floor is searched at the floor. The image should be background-subtracted
    (``highpass``)."""
    if int(img8.max()) < 24:
        return np.zeros((0, 2)), np.zeros(0)
    otsu, _ = cv2.threshold(img8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    levels = [lv for lv in (otsu, otsu / 2, otsu / 4) if lv >= NOISE_FLOOR_8BIT] or [NOISE_FLOOR_8BIT]
    uv, rad = np.zeros((0, 2)), np.zeros(0)
    for level in levels:  # a blob is new unless one found at a higher level lies within either radius
        u, r = blobs(img8, min_area=min_area, level=level)
        d = np.linalg.norm(u[:, None] - uv[None], axis=2)
        new = np.all(d > np.maximum(r[:, None], rad[None]), axis=1)
        uv, rad = np.vstack([uv, u[new]]), np.concatenate([rad, r[new]])
    return uv, rad


def highpass(img8: np.ndarray, size: int) -> np.ndarray:
    """The image minus its local mean (a box of ``size`` pixels): small bright things stand out."""
    return cv2.subtract(img8, cv2.blur(img8, (size, size)))


def _circular(
    lab: np.ndarray, stat: np.ndarray, k: int, min_circularity: float = 0.85, min_solidity: float = 0.85
) -> bool:
    """Whether a blob of 40 pixels or more is an ellipse (smaller ones are too coarse for a shape
    test and pass; the fill test still applies): the roundness of its convex hull, 4 pi area /
    perimeter^2, once the blob is whitened by its own second moments, and its solidity (contour
    area / hull area). The mask is opened with a 3x3 cross first, which removes one-pixel noise
    spurs.

    Whitening maps an ellipse, a disc seen at a slant, onto a disc. Roundness alone, used before,
    is 0.84 for a 2:1 ellipse: it rejected the dots the right camera saw 58-61 deg off their normal
    on mv_cubesat_rbar_backlit (the left camera, at 50 deg, saw them), so the pose was refused at
    1.5-1.0 m. Polygons keep their shape class under it: a triangle becomes an equilateral one
    (0.60), a rectangle a square. Measured on digitised discs of radius 3.6-14 px at any sub-pixel
    centre, with or without two noise pixels on the rim: hull roundness 0.886-0.992. Triangles,
    streaks and concave glints fail; a square at this pixel scale gives 0.79-0.94 and cannot be
    told from a disc by shape (identification and the size check handle it)."""
    if stat[cv2.CC_STAT_AREA] < 40:
        return True
    x, y, w, h = (int(stat[i]) for i in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
    sub = np.pad((lab[y : y + h, x : x + w] == k).astype(np.uint8), 1)
    sub = cv2.morphologyEx(sub, cv2.MORPH_OPEN, _CROSS)
    contours, _ = cv2.findContours(sub, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return False
    c = max(contours, key=cv2.contourArea)
    hull = cv2.convexHull(c)
    A_contour, A_hull = cv2.contourArea(c), cv2.contourArea(hull)
    if A_hull <= 0 or A_contour / A_hull < min_solidity:  # solidity: an area ratio, the same whitened
        return False
    white = _whitened(sub, c.reshape(-1, 2).astype(np.float64))
    if white is None:
        return False
    hull_w = cv2.convexHull(white.astype(np.float32))
    P, A = cv2.arcLength(hull_w, True), cv2.contourArea(hull_w)
    return P > 0 and 4 * np.pi * A / P**2 >= min_circularity


def _whitened(mask: np.ndarray, points: np.ndarray) -> np.ndarray | None:
    """``points`` (N, 2) about the centroid of the binary ``mask``, in the frame where its second
    moments are the identity (None for a mask with no extent in some direction)."""
    m = cv2.moments(mask, binaryImage=True)
    if m["m00"] <= 0:
        return None
    cov = np.array([[m["mu20"], m["mu11"]], [m["mu11"], m["mu02"]]]) / m["m00"]
    evals, evecs = np.linalg.eigh(cov)
    if evals[0] <= 1e-9 * max(evals[1], 1e-12):
        return None
    centre = np.array([m["m10"], m["m01"]]) / m["m00"]
    return ((points - centre) @ evecs) / np.sqrt(evals)


_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


TOL_REL = 0.08  # a dot lands on a blob within this fraction of the blobs' extent
MIN_HITS = 5  # four points always fit a homography: an identification lands more


def identify(
    uv: np.ndarray,
    layout_xy: np.ndarray,
    tol_rel: float = TOL_REL,
    min_hits: int = MIN_HITS,
    rad: np.ndarray | None = None,
    dot_radius_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Match detected blobs to the layout's dots with no prior.

    Hypotheses map 4 vertices of the blobs' convex hull onto 4 vertices of the layout's hull, both
    in hull order (either sense, any rotation), by a homography; the hypothesis that lands the most
    layout dots on distinct blobs wins, ties to the smaller mean distance. Four points always fit a
    homography, so a hypothesis must land at least ``min_hits`` (> 4) dots. Two physical tests:
    the dots are seen from the plate's front (+z of the layout frame, towards the camera), so a
    mirrored mapping (Jacobian determinant > 0 from layout xy to image uv) is no hypothesis; with
    ``rad`` (blob radii, px) and ``dot_radius_m``, a dot lands only on a blob whose radius is within
    0.6-1.6x of the dot's radius under the homography's local scale. Returns (dot index (M,), blob
    index (M,)), or empty.
    """
    empty = (np.zeros(0, int), np.zeros(0, int))
    score, pairs = _identify_scored(uv, layout_xy, tol_rel, rad, dot_radius_m)
    return pairs if score[0] >= min_hits else empty


EXACT_FIT = 0.01  # mean distance / layout size in the image: a hypothesis that needs no rival


def _identify_scored(uv, layout_xy, tol_rel, rad, dot_radius_m) -> tuple[tuple[int, float], tuple]:
    """``identify``'s best hypothesis and its score (hits, -mean distance / scale): the hypotheses
    of ``_identify_scored_reference`` in its order, each blob quadruple's layout quadruples (every
    rotation and sense) solved and scored in one batch, and the same choice: the first best, or the
    first that lands every dot within ``EXACT_FIT``."""
    empty = (np.zeros(0, int), np.zeros(0, int))
    hulls = _hulls(uv, layout_xy)
    if hulls is None:
        return (0, 0.0), empty
    hull_b, hull_m, scale, model = hulls
    corners = _layout_corners(model[hull_m].astype(np.float32).tobytes())  # (K, 4, 2), the reference's order
    combos = [hull_b[list(c)] for c in itertools.combinations(range(len(hull_b)), 4)]
    H = np.concatenate([_homographies(corners, uv[c].astype(np.float32).astype(np.float64)) for c in combos])
    best, best_pairs = (0, -np.inf), empty
    for n, mean, pairs in _scored_batch(H, model, uv, tol_rel * scale, rad, dot_radius_m):
        sc = (n, -mean / scale)
        if sc > best:
            best, best_pairs = sc, pairs
            if n == len(model) and -sc[1] < EXACT_FIT:
                return best, best_pairs
    return best, best_pairs


def _hulls(uv: np.ndarray, layout_xy: np.ndarray):
    """(blob hull indices, layout hull indices, the blob hull's extent px, the layout as float64),
    or None where the blobs give no hull of 4 to 10 vertices to map."""
    if len(uv) < 4:
        return None
    hull_b = cv2.convexHull(uv.astype(np.float32), returnPoints=False).ravel()
    hull_m = cv2.convexHull(layout_xy.astype(np.float32), returnPoints=False).ravel()
    if len(hull_b) < 4 or len(hull_b) > 10:
        return None
    return hull_b, hull_m, np.ptp(uv[hull_b], axis=0).max(), layout_xy.astype(np.float64)


@functools.lru_cache(maxsize=8)
def _layout_corners(hull_bytes: bytes) -> np.ndarray:
    """(K, 4, 2) float64: every 4 of the layout hull's vertices (float32 (H, 2), as bytes: one
    layout's are built once), in hull order, each rolled 0-3 and either sense, in the order
    ``_identify_scored_reference`` tries them."""
    hull_pts = np.frombuffer(hull_bytes, np.float32).reshape(-1, 2)
    out = []
    for c in itertools.combinations(range(len(hull_pts)), 4):
        quad = hull_pts[list(c)]
        for shift, flip in itertools.product(range(4), (False, True)):
            out.append(np.roll(quad[::-1] if flip else quad, shift, axis=0))
    return np.stack(out).astype(np.float64)


def _homographies(corners: np.ndarray, src: np.ndarray) -> np.ndarray:
    """(K, 3, 3) homographies taking each ``corners[k]`` (K, 4, 2) onto ``src`` (4, 2), h33 = 1:
    the 8 x 8 linear system that ``cv2.getPerspectiveTransform`` solves, batched."""
    K = len(corners)
    x, y = corners[..., 0], corners[..., 1]
    u, v = np.broadcast_to(src[:, 0], (K, 4)), np.broadcast_to(src[:, 1], (K, 4))
    one, zero = np.ones_like(x), np.zeros_like(x)
    rows_u = np.stack([x, y, one, zero, zero, zero, -x * u, -y * u], axis=-1)
    rows_v = np.stack([zero, zero, zero, x, y, one, -x * v, -y * v], axis=-1)
    A = np.concatenate([rows_u, rows_v], axis=1)  # (K, 8, 8)
    b = np.concatenate([u, v], axis=1)  # (K, 8)
    try:
        h = np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:  # a degenerate quadruple: each on its own, as OpenCV solves it
        return np.stack([cv2.getPerspectiveTransform(c.astype(np.float32), src.astype(np.float32)) for c in corners])
    return np.concatenate([h, np.ones((K, 1))], axis=1).reshape(K, 3, 3)


def _scored_batch(H, model, uv, tol_px, rad, dot_radius_m):
    """Per homography (K, 3, 3), in order, those that qualify as in ``_identify_scored_reference``
    (the plate's front, >= 4 dots landed on distinct blobs): (hits, mean distance px, pairs)."""
    w = np.einsum("nj,kj->kn", model, H[:, 2, :2]) + H[:, 2, 2][:, None]  # (K, N)
    p = (np.einsum("nj,kij->kni", model, H[:, :2, :2]) + H[:, None, :2, 2]) / w[..., None]  # (K, N, 2)
    J = (H[:, None, :2, :2] - p[..., None] * H[:, None, None, 2, :2]) / w[..., None, None]  # (K, N, 2, 2)
    det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    front = np.all(det < 0, axis=1)
    d = np.linalg.norm(p[:, :, None, :] - uv[None, None, :, :], axis=3)  # (K, N, B)
    j = np.argmin(d, axis=2)
    dmin = np.take_along_axis(d, j[..., None], axis=2)[..., 0]
    hit = dmin < tol_px
    if rad is not None and dot_radius_m is not None:
        ratio = rad[j] / (dot_radius_m * np.sqrt(np.abs(det)))
        hit &= (ratio > 0.6) & (ratio < 1.6)
    n = hit.sum(axis=1)
    for k in np.flatnonzero(front & (n >= 4)):
        jk = j[k, hit[k]]
        if len(set(jk.tolist())) == n[k]:
            yield int(n[k]), float(dmin[k, hit[k]].mean()), (np.flatnonzero(hit[k]), jk)


def _identify_scored_reference(uv, layout_xy, tol_rel, rad, dot_radius_m) -> tuple[tuple[int, float], tuple]:
    """``identify``'s best hypothesis and its score, one homography at a time (the slow, plain form
    that ``_identify_scored`` is tested against)."""
    empty = (np.zeros(0, int), np.zeros(0, int))
    hulls = _hulls(uv, layout_xy)
    if hulls is None:
        return (0, 0.0), empty
    hull_b, hull_m, scale, model = hulls
    best, best_pairs = (0, -np.inf), empty
    quads_m = [model[hull_m[list(c)]].astype(np.float32) for c in itertools.combinations(range(len(hull_m)), 4)]
    for combo in itertools.combinations(range(len(hull_b)), 4):
        src = uv[hull_b[list(combo)]].astype(np.float32)
        for quad, shift, flip in itertools.product(quads_m, range(4), (False, True)):
            corners = np.roll(quad[::-1] if flip else quad, shift, axis=0)
            H = cv2.getPerspectiveTransform(corners, src)
            proj, det = _apply_homography(H, model)
            if not np.all(det < 0):  # seen from behind, or folded: not a view of the plate's front
                continue
            d = np.linalg.norm(proj[:, None, :] - uv[None, :, :], axis=2)
            j = np.argmin(d, axis=1)
            dmin = d[np.arange(len(model)), j]
            hit = dmin < tol_rel * scale
            if rad is not None and dot_radius_m is not None:
                ratio = rad[j] / (dot_radius_m * np.sqrt(np.abs(det)))
                hit &= (ratio > 0.6) & (ratio < 1.6)
            n = int(hit.sum())
            if n < 4 or len(set(j[hit])) != n:
                continue
            sc = (n, -float(dmin[hit].mean()) / scale)
            if sc > best:
                best, best_pairs = sc, (np.flatnonzero(hit), j[hit])
                if n == len(model) and -sc[1] < EXACT_FIT:
                    return best, best_pairs  # every dot, each within 1 % of the layout's size
    return best, best_pairs


def _apply_homography(H: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 2) mapped by H and the determinant (N,) of the mapping's Jacobian at each."""
    w = xy @ H[2, :2] + H[2, 2]
    p = (xy @ H[:2, :2].T + H[:2, 2]) / w[:, None]
    # d(p)/d(xy) = (A - p h^T) / w with A = H[:2, :2], h = H[2, :2]
    A, h = H[:2, :2], H[2, :2]
    J = (A[None] - p[:, :, None] * h[None, None, :]) / w[:, None, None]
    return p, np.linalg.det(J)


def identify_in_clutter(
    uv: np.ndarray, rad: np.ndarray, layout_xy: np.ndarray, dot_radius_m: float, max_groups: int = 40
) -> tuple[np.ndarray, np.ndarray]:
    """``identify`` among many blobs: candidate groups are a blob and its nearest neighbours of
    similar radius, no farther apart than the layout's extent in dot radii allows. Every group is
    tried; the most dots landed wins, ties to the smaller mean distance (a group of clutter that
    lands as many dots as the target fits worse). A group that lands every dot fits at once."""
    n_dots = len(layout_xy)
    empty = (np.zeros(0, int), np.zeros(0, int))
    if len(uv) < 4:
        return empty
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
    best, best_pairs = (0, -np.inf), empty
    for key in groups:
        g = np.array(sorted(key))
        sc, (dot, blob) = _identify_scored(uv[g], layout_xy, TOL_REL, rad[g], dot_radius_m)
        if sc > best:
            best, best_pairs = sc, (dot, g[blob])
            if sc[0] == n_dots and -sc[1] < EXACT_FIT:
                break
    return best_pairs if best[0] >= MIN_HITS else empty
