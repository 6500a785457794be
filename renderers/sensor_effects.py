"""Flight-camera effects of the sensor step: optics (PSF, stray light), fixed-pattern maps
(PRNU, DSNU, dark current, hot pixels), CCD smear and blooming, and exposure metering.

Every effect is off by default (``SensorSpec``), and then ``renderers.sensor.expose`` takes the
reference path (``sensor-2``) unchanged. The order follows the signal chain (EMVA 1288, release
4.0, section 2; Janesick, *Photon Transfer*, 2007, ch. 5 and 7):

1. optics, on radiance: a Gaussian PSF, then a stray-light halo (``optics``);
2. photo-electrons with the per-pixel gain (PRNU), plus vertical smear during frame transfer;
3. dark charge (dark current x exposure, hot pixels), which has shot noise like the signal;
4. shot and read noise (the reference's draw), the per-pixel offset (DSNU);
5. blooming: charge above full well spills along its column (``bloom_columns``);
6. clipping and quantisation (the reference's).

The fixed-pattern maps belong to the camera, not the frame: they are drawn from
``defect_seed`` and the eye alone, one child stream per map, so turning one effect on does not
change another's map.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from scenarios.spec import SensorSpec

DEFECT_STREAM = 0x44454654  # "DEFT": the camera's fixed-pattern maps


@dataclass(frozen=True)
class DefectMaps:
    """Per-pixel maps (H, W) float32 of one camera; None where the effect is off."""

    gain: np.ndarray | None  # 1 + PRNU, dimensionless
    offset_e: np.ndarray | None  # DSNU, e-
    dark_e_per_s: np.ndarray | None  # dark current with hot pixels, e-/s


@functools.lru_cache(maxsize=8)
def defect_maps(spec: SensorSpec, shape: tuple[int, int], eye: int) -> DefectMaps:
    """The fixed-pattern maps of camera ``eye`` (0 left, 1 right), the same for every frame."""
    g_rng, o_rng, d_rng = (
        np.random.Generator(np.random.PCG64(s))
        for s in np.random.SeedSequence([spec.defect_seed, eye, DEFECT_STREAM]).spawn(3)
    )
    gain = offset = dark = None
    if spec.prnu_pct > 0:
        gain = np.maximum(1.0 + spec.prnu_pct / 100.0 * g_rng.standard_normal(shape, dtype=np.float32), 0.0)
    if spec.dsnu_e > 0:
        offset = np.float32(spec.dsnu_e) * o_rng.standard_normal(shape, dtype=np.float32)
    if spec.dark_current_e_per_s > 0 or spec.hot_pixel_fraction > 0:
        dark = np.full(shape, spec.dark_current_e_per_s, dtype=np.float32)
        hot = d_rng.random(shape) < spec.hot_pixel_fraction
        dark[hot] = spec.hot_pixel_e_per_s
    for a in (gain, offset, dark):
        if a is not None:
            a.setflags(write=False)
    return DefectMaps(gain, offset, dark)


# ---- optics ---------------------------------------------------------------------------------------
def harvey_kernel(shape: tuple[int, int], scale_px: float, slope: float) -> np.ndarray:
    """The stray-light halo (2H-1, 2W-1), summing to 1: ``(1 + (r / scale_px)^2)^(slope / 2)``,
    the Harvey-Shack scatter shape of polished optics (Harvey 1976; Peterson, *Proc. SPIE* 5524,
    2004: slopes -2 to -3), over every offset the image can have."""
    h, w = shape
    y = np.arange(-(h - 1), h, dtype=np.float64)[:, None]
    x = np.arange(-(w - 1), w, dtype=np.float64)[None, :]
    k = (1.0 + (x * x + y * y) / scale_px**2) ** (slope / 2.0)
    return (k / k.sum()).astype(np.float32)


@functools.lru_cache(maxsize=4)
def _halo_fft(shape: tuple[int, int], scale_px: float, slope: float) -> tuple[np.ndarray, tuple[int, int]]:
    from scipy import fft

    k = harvey_kernel(shape, scale_px, slope)
    # a circular convolution of 2n - 1 points: what wraps round lands outside the image's own
    # rows and columns (n - 1 .. 2n - 2 of the linear result), so those are exact
    size = tuple(fft.next_fast_len(2 * n - 1, real=True) for n in shape)
    return fft.rfft2(k, s=size, workers=1).astype(np.complex64), size


def optics(radiance: np.ndarray, spec: SensorSpec) -> np.ndarray:
    """Radiance (H, W) through the lens: a Gaussian PSF of ``psf_sigma_px``, then a share
    ``stray_light_fraction`` spread by the Harvey halo. Light that falls outside the image is lost,
    as in a real focal plane; inside, the total is conserved (tested)."""
    out = np.asarray(radiance, dtype=np.float32)
    if spec.psf_sigma_px > 0:
        import cv2

        out = cv2.GaussianBlur(out, (0, 0), spec.psf_sigma_px, borderType=cv2.BORDER_CONSTANT)
    if spec.stray_light_fraction > 0:
        from scipy import fft

        h, w = out.shape
        kf, size = _halo_fft((h, w), spec.stray_light_scale_px, spec.stray_light_slope)
        full = fft.irfft2(fft.rfft2(out, s=size, workers=1) * kf, s=size, workers=1)  # float32 throughout
        halo = full[h - 1 : 2 * h - 1, w - 1 : 2 * w - 1]
        f = np.float32(spec.stray_light_fraction)
        out = (1 - f) * out + f * halo.astype(np.float32)
    return out


# ---- charge --------------------------------------------------------------------------------------
def smear_e(photo_e: np.ndarray, exposure_ms: float, transfer_ms: float) -> np.ndarray:
    """(W,) e- each pixel of a column collects while the frame is shifted out: every row spends
    ``transfer_ms / H`` under each pixel's light, whose rate is ``photo_e / exposure_ms``."""
    h = photo_e.shape[0]
    return photo_e.sum(axis=0, dtype=np.float64).astype(np.float32) * np.float32(transfer_ms / exposure_ms / h)


def bloom_columns(e: np.ndarray, full_well_e: float) -> tuple[np.ndarray, float]:
    """Charge above full well spilled along its column (H, W) e-; returns (charge, e- lost).

    Each full pixel's excess goes half up, half down the column, into the next pixels with room;
    what passes the top or bottom row is drained (lost). Charge is conserved:
    ``sum(out) + lost == sum(e)`` (``tests/test_sensor_effects.py``). Columns without an overfull
    pixel are untouched; the others are walked row by row, in float64."""
    over = e > full_well_e
    cols = np.flatnonzero(over.any(axis=0))
    if cols.size == 0:
        return e, 0.0
    sub = e[:, cols].astype(np.float64)
    half = np.maximum(sub - full_well_e, 0.0) / 2.0
    np.minimum(sub, full_well_e, out=sub)
    lost = 0.0
    for rows in (range(sub.shape[0]), range(sub.shape[0] - 1, -1, -1)):  # down, then up
        carry = np.zeros(cols.size)
        for r in rows:
            v = sub[r] + carry
            sub[r] = np.minimum(v, full_well_e)
            carry = v - sub[r] + half[r]
        lost += float(carry.sum())
    out = e.copy()
    out[:, cols] = sub.astype(e.dtype)
    return out, lost


# ---- metering ------------------------------------------------------------------------------------
def metering_region(a: np.ndarray, spec: SensorSpec) -> np.ndarray:
    """The pixels the meter reads: the whole frame, or the centre window of
    ``auto_region_fraction`` of each side."""
    if spec.auto_region == "full":
        return a
    h, w = a.shape[:2]
    dh, dw = max(1, round(h * spec.auto_region_fraction)), max(1, round(w * spec.auto_region_fraction))
    y0, x0 = (h - dh) // 2, (w - dw) // 2
    return a[y0 : y0 + dh, x0 : x0 + dw]
