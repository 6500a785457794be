"""Sparse stereo (paper section 4.1): rectify, Canny edges in both images, match along epipolar
rows, left-right check, sub-pixel disparity, triangulate; thresholds adapt to give about N points.

The alternative ``sgbm`` runs OpenCV's semi-global matcher and subsamples its valid pixels to N.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field

from algorithms.base import STEREO, ComponentConfig, StageTimer
from algorithms.imageops import Rectifier, image_problem, patches, robust_max, to_uint8
from harness.core.camera import StereoRig
from harness.core.estimates import SparseCloud, Status
from harness.core.types import StereoFrame

MIN_POINTS = 10


def _empty(reason: str, ms: dict[str, float]) -> SparseCloud:
    return SparseCloud(status=Status.NO_ESTIMATE, reason=reason, stage_ms=ms)


class EdgeStereoConfig(ComponentConfig):
    n_points: int = Field(2000, ge=10, description="points wanted per pair (the seed's D)")
    canny_high: float = Field(80.0, gt=0, description="initial Canny high threshold (adapted)")
    canny_low_ratio: float = Field(0.5, gt=0, le=1)
    window_px: int = Field(11, ge=3, le=21, description="correlation window side (odd)")
    window_step: int = Field(2, ge=1, le=4, description="sample every k-th pixel of the window")
    min_zncc: float = Field(0.85, ge=-1, le=1)
    uniqueness: float = Field(0.1, ge=0, description="best ZNCC must beat the runner-up by this")
    lr_tolerance_px: int = Field(1, ge=0)
    min_edge_angle_deg: float = Field(20.0, ge=0, le=90, description="drop edges closer than this to horizontal")
    range_min_m: float = Field(0.5, gt=0)
    range_max_m: float = Field(60.0, gt=0)
    adapt_gain: float = Field(0.6, ge=0, le=2, description="exponent of the threshold control law")
    oversample: float = Field(1.3, ge=1, description="valid matches wanted per output point")
    max_retries: int = Field(2, ge=0, description="re-runs with lower thresholds when far too few points")
    disparity_margin: float = Field(0.25, ge=0, description="relative margin around last frame's disparities")
    canny_min: float = Field(8.0, gt=0, description="the control law never goes below this threshold")
    max_edges_factor: float = Field(4.0, ge=1, description="left edges matched per wanted point, at most")
    depth_gate_m: float = Field(10.0, gt=0, description="drop points farther than this from the median depth")
    drop_saturated: bool = Field(False, description="drop edges whose window touches a saturated pixel (glints)")
    min_texture: float = Field(
        0.0, ge=0, description="drop left edges whose window's intensity std (8-bit) is below this (no signal); 0: none"
    )
    blur_sigma_px: float = Field(
        0.0, ge=0, description="Gaussian smoothing (px) of both rectified images before edges and matching; 0: none"
    )


@STEREO.register("edges")
class EdgeStereo:
    """The seed's edge-based sparse stereo (Jasiobedzki et al. [8])."""

    Config = EdgeStereoConfig
    shallow_copy_state = True  # compute() rebinds its state, never mutates it: it can run ahead on a copy

    def __init__(self, config: EdgeStereoConfig, rig: StereoRig):
        if config.window_px % 2 == 0:
            raise ValueError(f"window_px must be odd (got {config.window_px})")
        self.cfg = config
        self.rect = Rectifier(rig)
        self.rig = rig
        self.high = config.canny_high
        self._last_disp: tuple[float, float] | None = None
        f, B = self.rect.f_px, self.rect.baseline_m
        self.d_full = (max(1.0, f * B / config.range_max_m), f * B / config.range_min_m)

    def reset(self) -> None:
        self.high, self._last_disp = self.cfg.canny_high, None

    def compute(self, frame: StereoFrame) -> SparseCloud:
        t = StageTimer()
        with t("check"):
            problem = image_problem(frame.left, frame.bit_depth) or image_problem(frame.right, frame.bit_depth)
        if problem:
            return _empty(problem, t.ms)
        with t("rectify"):
            scale = robust_max(frame.left)
            L8 = to_uint8(frame.left, scale)
            R8 = to_uint8(frame.right, scale)
            L8, R8 = self.rect.rectify(L8, R8)
            if self.cfg.blur_sigma_px > 0:  # Canny's own first step (cv2.Canny has none)
                L8, R8 = (cv2.GaussianBlur(x, (0, 0), self.cfg.blur_sigma_px) for x in (L8, R8))
            self._sat = self._saturation_mask(frame) if self.cfg.drop_saturated else None
            self._texture = _window_std(L8, self.cfg.window_px) if self.cfg.min_texture > 0 else None
        # 1. edges matched along epipolar rows; the thresholds adapt towards about N points
        cold = self._last_disp is None
        for attempt in range(self.cfg.max_retries + 1):
            m = self._depth_gate(self._match(L8, R8, t))
            if cold and len(m[0]) >= MIN_POINTS:  # no prior: narrow the search to what was found, match again
                d = m[1] - m[2]
                self._last_disp, cold = (float(np.percentile(d, 2)), float(np.percentile(d, 98))), False
                m = self._depth_gate(self._match(L8, R8, t))
            n_want = self.cfg.oversample * self.cfg.n_points
            ratio = max(len(m[0]), 1) / n_want
            self.high = float(np.clip(self.high * ratio**self.cfg.adapt_gain, self.cfg.canny_min, 1000.0))
            if len(m[0]) >= 0.5 * n_want or attempt == self.cfg.max_retries or self.high <= self.cfg.canny_min:
                break
        if len(m[0]) < MIN_POINTS:
            self._last_disp = None
            return _empty(f"only {len(m[0])} stereo matches (need {MIN_POINTS})", t.ms)
        # 2. about N of them, spread over the image, refined to sub-pixel disparity
        with t("subpixel"):
            r, c, cR, q = (x[_spread(len(m[0]), self.cfg.n_points)] for x in m)
            h = self.cfg.window_px // 2
            Lp, Rp = self._padded
            d = c - (cR + _subpixel(Lp, Rp, r, c, cR, h, patches(Lp, r, c, h)))
            ok = d > 0.5
            r, c, d, q = r[ok], c[ok], d[ok], q[ok]
        # 3. triangulation into the left camera frame
        with t("triangulate"):
            self._last_disp = (float(np.percentile(d, 1)), float(np.percentile(d, 99)))
            p_left = self.rect.triangulate(c.astype(float), r.astype(float), d)
            uv_l, uv_r = _project_both(self.rig, p_left)
        conf = min(1.0, len(d) / self.cfg.n_points)
        return SparseCloud(Status.OK, "", conf, t.ms, p_left, uv_l, uv_r, q.astype(float))

    def _saturation_mask(self, frame: StereoFrame) -> np.ndarray | None:
        full = 2**frame.bit_depth - 1
        sat = (frame.left >= 0.98 * full).astype(np.uint8)
        if not sat.any():
            return None
        sat = self.rect.rectify(sat, sat)[0]
        k = self.cfg.window_px
        return cv2.dilate(sat, np.ones((k, k), np.uint8)).astype(bool)

    def _depth_gate(self, m):
        r, c, cR, q = m
        if len(r) < MIN_POINTS:
            return m
        Z = self.rect.f_px * self.rect.baseline_m / np.maximum(c - cR, 0.5)
        keep = np.abs(Z - np.median(Z)) < self.cfg.depth_gate_m
        return r[keep], c[keep], cR[keep], q[keep]

    def _disparity_range(self) -> tuple[float, float]:
        if self._last_disp is None:
            return self.d_full
        lo, hi = self._last_disp
        m = self.cfg.disparity_margin
        return max(self.d_full[0], lo * (1 - m) - 3), min(self.d_full[1], hi * (1 + m) + 3)

    def _match(self, L8: np.ndarray, R8: np.ndarray, t: StageTimer):
        cfg = self.cfg
        h = cfg.window_px // 2
        W = L8.shape[1]
        with t("edges"):
            lo_thr = self.high * cfg.canny_low_ratio
            EL = cv2.Canny(L8, lo_thr, self.high, L2gradient=True)
            ER = cv2.Canny(R8, lo_thr, self.high, L2gradient=True)
            rl, cl, gl = _edge_pixels(EL, L8, cfg.min_edge_angle_deg)
            if self._sat is not None:  # specular glints move with the viewpoint: no stable depth
                ok = ~self._sat[rl, cl]
                rl, cl, gl = rl[ok], cl[ok], gl[ok]
            if self._texture is not None:  # windows of (dark) noise: their ZNCC matches anything
                ok = self._texture[rl, cl] >= cfg.min_texture
                rl, cl, gl = rl[ok], cl[ok], gl[ok]
            keep = _spread(len(rl), int(cfg.max_edges_factor * cfg.n_points))
            rl, cl, gl = rl[keep], cl[keep], gl[keep]
            rr, cr, gr = _edge_pixels(ER, R8, cfg.min_edge_angle_deg)
        if len(rl) < MIN_POINTS or len(rr) < MIN_POINTS:
            e = np.zeros(0, dtype=int)
            return e, e, e, np.zeros(0, dtype=np.float32)
        with t("match"):
            Lp = cv2.copyMakeBorder(L8, h, h, h, h, cv2.BORDER_REFLECT)
            Rp = cv2.copyMakeBorder(R8, h, h, h, h, cv2.BORDER_REFLECT)
            self._padded = (Lp, Rp)
            step = cfg.window_step
            PL, PR = patches(Lp, rl, cl, h, step), patches(Rp, rr, cr, h, step)
            d_lo, d_hi = self._disparity_range()
            best_r, best_s = _best_matches(rl, cl, gl, rr, cr, gr, PL, PR, W, -d_hi, -d_lo, cfg.uniqueness)
            ok = best_s >= cfg.min_zncc
            # left-right check: the right pixel's best left match must come back to this pixel
            br = best_r[ok]
            back_l, _ = _best_matches(rr[br], cr[br], gr[br], rl, cl, gl, PR[br], PL, W, d_lo, d_hi, 0.0)
            idx = np.flatnonzero(ok)
            good = back_l >= 0
            good[good] = np.abs(cl[back_l[good]] - cl[idx[good]]) <= cfg.lr_tolerance_px
            good &= rl[np.maximum(back_l, 0)] == rl[idx]
            idx = idx[good]
        return rl[idx], cl[idx], cr[best_r[idx]], best_s[idx]


def _window_std(img: np.ndarray, k: int) -> np.ndarray:
    """Per pixel the intensity std over the k x k window centred on it (float32; cv2.blur's
    reflected border)."""
    f = img.astype(np.float32)
    m = cv2.blur(f, (k, k))
    return np.sqrt(np.maximum(cv2.blur(f * f, (k, k)) - m * m, 0.0))


def _edge_pixels(E: np.ndarray, img: np.ndarray, min_angle_deg: float):
    """Edge pixels (rows, cols, sign of the x gradient), dropping edges too close to horizontal."""
    r, c = nonzero_pixels(E)
    gx, gy = sobel_at(img, r, c)
    keep = np.abs(gx) >= np.sin(np.radians(min_angle_deg)) * np.hypot(gx, gy)
    return r[keep], c[keep], np.sign(gx[keep]).astype(np.int8)


def sobel_at(img: np.ndarray, r: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.Sobel(img, CV_32F, 1, 0, ksize=3)[r, c]`` and its y twin (default border, reflect-101),
    computed at the given pixels only: the same float32 values (integer sums), without filtering
    the whole image twice."""
    P = cv2.copyMakeBorder(img, 1, 1, 1, 1, cv2.BORDER_REFLECT_101)
    W = P.shape[1]
    flat, base = P.ravel(), (r + 1) * W + (c + 1)

    def at(dr: int, dc: int) -> np.ndarray:
        return flat[base + (dr * W + dc)].astype(np.int32)

    nw, ne, sw, se = at(-1, -1), at(-1, 1), at(1, -1), at(1, 1)
    gx = (ne + 2 * at(0, 1) + se) - (nw + 2 * at(0, -1) + sw)
    gy = (sw + 2 * at(1, 0) + se) - (nw + 2 * at(-1, 0) + ne)
    return gx.astype(np.float32), gy.astype(np.float32)


def nonzero_pixels(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero(mask)`` of a 2-D uint8 image (rows, cols in row-major order, intp), by OpenCV's
    scan: the same arrays, about 5x faster on a 1024x768 edge map."""
    p = cv2.findNonZero(mask)
    if p is None:
        e = np.zeros(0, dtype=np.intp)
        return e, e.copy()
    p = p.reshape(-1, 2)
    return p[:, 1].astype(np.intp), p[:, 0].astype(np.intp)


def _best_matches(r1, c1, g1, r2, c2, g2, P1, P2, W, off_lo, off_hi, uniqueness):
    """For each pixel of set 1, the best set-2 pixel on its row with c2 - c1 in [off_lo, off_hi]
    and the same gradient polarity.

    Set 2 must be sorted by (row, col) (np.nonzero order). Returns (index into set 2 or -1, ZNCC);
    a best score that does not beat the runner-up by ``uniqueness`` counts as no match.
    """
    key2 = r2.astype(np.int64) * W + c2
    row1 = r1.astype(np.int64) * W
    lo = np.searchsorted(key2, row1 + np.clip(c1 + np.ceil(off_lo), 0, W - 1))
    hi = np.searchsorted(key2, row1 + np.clip(c1 + np.floor(off_hi), -1, W - 1), side="right")
    counts = np.maximum(hi - lo, 0)
    n = len(r1)
    best = np.full(n, -1)
    score = np.full(n, -np.inf, dtype=np.float32)
    total = int(counts.sum())
    if total == 0:
        return best, score
    owner = np.repeat(np.arange(n), counts)
    starts = np.cumsum(counts) - counts
    cand = lo[owner] + (np.arange(total) - starts[owner])
    same = g1[owner] == g2[cand]
    owner, cand = owner[same], cand[same]
    if len(owner) == 0:
        return best, score
    s = np.einsum("ij,ij->i", P1[owner], P2[cand])
    seg = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])  # owner is sorted
    o = owner[seg]
    top = np.maximum.reduceat(s, seg)
    is_top = s == np.repeat(top, np.diff(np.r_[seg, len(s)]))
    first_top = np.flatnonzero(is_top)
    first_top = first_top[np.r_[True, owner[first_top[1:]] != owner[first_top[:-1]]]]
    s2 = s.copy()
    s2[first_top] = -np.inf
    runner = np.maximum.reduceat(s2, seg)
    unique = (top - runner) >= uniqueness  # runner is -inf when there was one candidate
    best[o[unique]] = cand[first_top[unique]]
    score[o[unique]] = top[unique]
    return best, score


def _subpixel(Lp, Rp, r, c, cR, h, PLk):
    """Parabola through the ZNCC at right columns cR-1, cR, cR+1 -> offset in (-1, 1)."""
    s = [np.einsum("ij,ij->i", PLk, patches(Rp, r, np.clip(cR + k, 0, Rp.shape[1] - 2 * h - 1), h)) for k in (-1, 0, 1)]
    den = s[0] - 2 * s[1] + s[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(den < -1e-6, 0.5 * (s[0] - s[2]) / den, 0.0)
    return np.clip(delta, -0.5, 0.5)


def _project_both(rig: StereoRig, p_left: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    T_right_left = np.linalg.inv(rig.T_left_right)
    p_right = p_left @ T_right_left[:3, :3].T + T_right_left[:3, 3]
    return rig.left.project(p_left), rig.right.project(p_right)


def _spread(n: int, k: int) -> np.ndarray:
    """k indices spread evenly over range(n) (all of them when n <= k); deterministic."""
    if n <= k:
        return np.arange(n)
    x = np.linspace(0, n - 1, k).round().astype(int)  # non-decreasing: np.unique's result, without its sort
    return x[np.r_[True, x[1:] != x[:-1]]]


class SGBMConfig(ComponentConfig):
    n_points: int = Field(2000, ge=10)
    block_size: int = Field(5, ge=1, le=11)
    range_min_m: float = Field(1.5, gt=0)
    range_max_m: float = Field(60.0, gt=0)
    min_signal: int = Field(12, ge=0, description="8-bit level below which a pixel is background")
    uniqueness_ratio: int = Field(10, ge=0)


@STEREO.register("sgbm")
class SGBMStereo:
    """OpenCV semi-global block matching, valid target pixels subsampled to N points."""

    Config = SGBMConfig

    def __init__(self, config: SGBMConfig, rig: StereoRig):
        self.cfg = config
        self.rig = rig
        self.rect = Rectifier(rig)
        f, B = self.rect.f_px, self.rect.baseline_m
        dmin = int(np.floor(f * B / config.range_max_m))
        ndisp = int(np.ceil((f * B / config.range_min_m - dmin) / 16.0)) * 16
        bs = config.block_size
        self.sgbm = cv2.StereoSGBM_create(
            minDisparity=dmin,
            numDisparities=max(16, ndisp),
            blockSize=bs,
            P1=8 * bs * bs,
            P2=32 * bs * bs,
            uniquenessRatio=config.uniqueness_ratio,
            disp12MaxDiff=1,
            mode=cv2.STEREO_SGBM_MODE_SGBM,
        )
        self.dmin = dmin

    def reset(self) -> None:
        pass

    def compute(self, frame: StereoFrame) -> SparseCloud:
        t = StageTimer()
        problem = image_problem(frame.left, frame.bit_depth) or image_problem(frame.right, frame.bit_depth)
        if problem:
            return _empty(problem, t.ms)
        with t("rectify"):
            scale = robust_max(frame.left)
            L8, R8 = self.rect.rectify(to_uint8(frame.left, scale), to_uint8(frame.right, scale))
        with t("match"):
            disp = self.sgbm.compute(L8, R8).astype(np.float32) / 16.0
            v, u = np.nonzero((disp > self.dmin + 0.5) & (self.cfg.min_signal <= L8))
        if len(u) < MIN_POINTS:
            return _empty(f"only {len(u)} stereo matches (need {MIN_POINTS})", t.ms)
        with t("triangulate"):
            keep = _spread(len(u), self.cfg.n_points)
            u, v = u[keep].astype(float), v[keep].astype(float)
            d = disp[v.astype(int), u.astype(int)].astype(float)
            p_left = self.rect.triangulate(u, v, d)
            uv_l, uv_r = _project_both(self.rig, p_left)
        conf = min(1.0, len(u) / self.cfg.n_points)
        return SparseCloud(Status.OK, "", conf, t.ms, p_left, uv_l, uv_r, np.ones(len(u)))
