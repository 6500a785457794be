"""``ScenarioSpec``: everything that defines a rendered sequence (frozen, unknown keys rejected).

Frames and units: the world frame is the target's local-vertical-local-horizontal (Hill) frame:
x radial (away from the Earth), y along-track (V-bar), z orbit normal (H-bar). Angles are
degrees, distances metres, times seconds, unless a name says otherwise.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from harness.core.fileio import check_safe_name

Vec3 = tuple[float, float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class TargetSpec(_Strict):
    """Which mockup to render and its parameters (mockup-specific, e.g. ``scale``)."""

    mockup: str = "radarsat"
    params: dict[str, float] = Field(default_factory=dict)
    texture_seed: int = Field(0, ge=0, lt=2**63, description="seed of the procedural foil crinkle")


class ApproachTrajectory(_Strict):
    """Straight-line approach (or departure) along an axis, camera aimed at a point.

    ``axis``: vbar / rbar approach along the LVLH axis towards the target's centre (``rbar``
    from below, between the Earth and the target; ``rbar_above`` from above, looking down at the
    target with the Earth behind it);
    ``interface``: along the grapple fixture's approach axis (target frame). ``aim``: the point
    the camera looks at and the range is measured to (target centre or interface).
    ``profile``: ``geometric`` closes at a speed proportional to range (constant time to go per
    range decade, as approaches are flown), ``linear`` at constant speed.
    """

    kind: Literal["approach"] = "approach"
    axis: Literal["vbar", "rbar", "rbar_above", "interface"] = "vbar"
    aim: Literal["centre", "interface"] = "centre"
    range_start_m: float = Field(gt=0)
    range_end_m: float = Field(gt=0)
    profile: Literal["geometric", "linear"] = "geometric"
    lateral_offset_m: tuple[float, float] = (0.0, 0.0)

    @model_validator(mode="after")
    def _distinct(self) -> ApproachTrajectory:
        if self.range_start_m == self.range_end_m:
            raise ValueError("range_start_m equals range_end_m; use kind 'hold' to stay put")
        return self


class FlyAroundTrajectory(_Strict):
    """Circle at constant range about the target centre in an LVLH plane."""

    kind: Literal["fly_around"] = "fly_around"
    range_m: float = Field(gt=0)
    rate_dps: float = 3.0
    plane: Literal["vbar_rbar", "vbar_hbar"] = "vbar_rbar"
    start_angle_deg: float = 0.0


class HoldTrajectory(_Strict):
    """Station keeping at a fixed LVLH offset (direction ``axis``) looking at the target."""

    kind: Literal["hold"] = "hold"
    range_m: float = Field(gt=0)
    axis: Literal["vbar", "rbar", "hbar", "interface"] = "vbar"


class DriftTrajectory(_Strict):
    """Natural relative motion (Clohessy-Wiltshire) from an LVLH position and velocity."""

    kind: Literal["cw_drift"] = "cw_drift"
    position_m: Vec3
    velocity_mps: Vec3 = (0.0, 0.0, 0.0)

    @model_validator(mode="after")
    def _off_origin(self) -> DriftTrajectory:
        if math.hypot(*self.position_m) <= 0:
            raise ValueError("position_m is the target's centre")
        return self


Trajectory = Annotated[
    ApproachTrajectory | FlyAroundTrajectory | HoldTrajectory | DriftTrajectory,
    Field(discriminator="kind"),
]


class AttitudeSpec(_Strict):
    """Target attitude motion. ``initial_rpy_deg`` orients the target frame in LVLH
    (R = Rz(yaw) Ry(pitch) Rx(roll)). ``lvlh_hold`` keeps it fixed in LVLH, ``inertial_hold``
    fixed in inertial space; ``spin``/``tumble`` rotate at body rates ``omega_dps``; ``tumble``
    integrates Euler's torque-free equations with ``inertia_kgm2`` (principal moments)."""

    mode: Literal["lvlh_hold", "inertial_hold", "spin", "tumble"] = "lvlh_hold"
    initial_rpy_deg: Vec3 = (0.0, 0.0, 0.0)
    omega_dps: Vec3 = (0.0, 0.0, 0.0)
    inertia_kgm2: Vec3 = (400.0, 900.0, 1000.0)

    @model_validator(mode="after")
    def _positive_inertia(self) -> AttitudeSpec:
        if min(self.inertia_kgm2) <= 0:
            raise ValueError("inertia_kgm2 must be positive")
        return self


class CameraLightSpec(_Strict):
    """A spot light beside the left camera (short-range illumination)."""

    intensity_w_sr: float = Field(2.0, ge=0)
    cutoff_deg: float = Field(35.0, gt=0, lt=90)
    offset_m: Vec3 = (0.0, -0.05, 0.0)


class EarthViewSpec(_Strict):
    """The Earth drawn as a sphere at its true distance and size (``renderers.backdrop``).

    Lit by the geometric Sun: a Lambertian day side with a terminator, a dark night side and,
    with ``ocean_glint``, the Sun's glint on the sea (Cox and Munk 1954, wind ``wind_mps``).
    ``texture`` ``procedural``: seeded continents covering ``land_fraction`` of the sphere
    (albedo 0.12-0.32), ocean 0.06, polar ice 0.6 and a cloud layer over ``clouds_fraction``
    (albedo 0.65); ``uniform``: ``LightingSpec.earth_albedo`` everywhere, no clouds.
    The target's Earth fill (the envmap) is painted every frame from the same radiance function,
    seen from the target's centre, so what lights the target is what is drawn.
    """

    texture: Literal["procedural", "uniform"] = "procedural"
    texture_seed: int = Field(0, ge=0, lt=2**63)
    land_fraction: float = Field(0.3, ge=0, le=1)
    clouds_fraction: float = Field(0.3, ge=0, le=1)
    ocean_glint: bool = True
    wind_mps: float = Field(7.0, ge=0, le=30)


class LightingSpec(_Strict):
    """Sun, Earth albedo, eclipse and the optional camera light.

    The Sun's direction at t = 0 is set relative to the line of sight from the target to the
    camera: ``sun_phase_deg`` rotates it away from the line of sight in the plane normal to the
    orbit normal, ``sun_elevation_deg`` lifts it towards the orbit normal. The Sun is fixed in
    inertial space, so it turns in LVLH at the orbital rate. ``eclipse_s`` lists umbra intervals
    [start, end]; the Sun fades linearly over ``penumbra_s`` at each edge.
    """

    sun_phase_deg: float = Field(40.0, ge=0, le=180)
    sun_elevation_deg: float = Field(20.0, ge=-90, le=90)
    sun_irradiance_w_m2: float = Field(1361.0, ge=0)
    earth_albedo: float = Field(0.3, ge=0, le=1)
    earth_phase_deg: float = Field(60.0, ge=0, le=180)
    eclipse_s: list[tuple[float, float]] = Field(default_factory=list)
    penumbra_s: float = Field(4.0, ge=0)
    camera_light: CameraLightSpec | None = None
    earth_view: EarthViewSpec | None = Field(None, description="draw the Earth behind the target (off: black sky)")
    sun_disc: bool = Field(False, description="draw the solar disc at its true angular size and radiance")

    @model_validator(mode="after")
    def _ordered_eclipses(self) -> LightingSpec:
        for a, b in self.eclipse_s:
            if b <= a:
                raise ValueError(f"eclipse_s interval [{a}, {b}] ends before it starts")
        return self


Dist5 = tuple[float, float, float, float, float]
NO_DISTORTION: Dist5 = (0.0, 0.0, 0.0, 0.0, 0.0)


class CalibrationErrorSpec(_Strict):
    """How the calibration the system under test is given (``rig.json``) differs from the rig that
    rendered the images (``rig_true.json``): focal lengths scaled by ``focal_pct`` (both cameras,
    both axes), principal points moved by ``principal_point_px`` (u, v), the baseline scaled by
    ``baseline_pct``, the right camera turned by ``right_rotation_deg`` (rotation vector about
    the left camera's x, y, z) and ``k1`` of both cameras moved by ``k1_error``. Typical residuals
    of a good calibration: 0.05-0.2 %, 0.2-1 px, 0.1 %, 0.01-0.05 deg."""

    focal_pct: float = Field(0.0, ge=-10, le=10)
    principal_point_px: tuple[float, float] = (0.0, 0.0)
    baseline_pct: float = Field(0.0, ge=-20, le=20)
    right_rotation_deg: Vec3 = (0.0, 0.0, 0.0)
    k1_error: float = Field(0.0, ge=-0.5, le=0.5)


class RigSpec(_Strict):
    """Stereo rig: two pinhole cameras of the same focal length, right one ``baseline_m`` along
    left +x, each with an optional lens distortion (OpenCV's Brown-Conrady order: k1, k2, p1, p2,
    k3), rendered exactly (an ideal wider image, remapped: ``renderers.distortion``).

    Give exactly one of ``hfov_deg`` and ``focal_px``. ``boresight_yaw_deg`` and
    ``boresight_pitch_deg`` turn the rig away from the aim point (target off-centre).
    ``calibration_error``: the rig the system under test is told about differs from this one."""

    width_px: int = Field(1024, gt=0, le=8192)
    height_px: int = Field(768, gt=0, le=8192)
    hfov_deg: float | None = Field(40.0, gt=0, lt=180)
    focal_px: float | None = Field(None, gt=0)
    baseline_m: float = Field(0.3, gt=0)
    boresight_yaw_deg: float = Field(0.0, ge=-60, le=60)
    boresight_pitch_deg: float = Field(0.0, ge=-60, le=60)
    distortion_left: Dist5 = NO_DISTORTION
    distortion_right: Dist5 = NO_DISTORTION
    calibration_error: CalibrationErrorSpec | None = None

    @model_validator(mode="after")
    def _moderate_distortion(self) -> RigSpec:
        for name in ("distortion_left", "distortion_right"):
            k1, k2, p1, p2, k3 = getattr(self, name)
            if abs(k1) > 1 or abs(k2) > 1 or abs(k3) > 1 or abs(p1) > 0.05 or abs(p2) > 0.05:
                raise ValueError(f"{name}: |k1|, |k2|, |k3| <= 1 and |p1|, |p2| <= 0.05 (a machine-vision lens)")
        return self

    @model_validator(mode="after")
    def _one_focal(self) -> RigSpec:
        if (self.hfov_deg is None) == (self.focal_px is None):
            raise ValueError("give exactly one of hfov_deg and focal_px")
        return self


class SensorSpec(_Strict):
    """Sensor model applied to the radiance image (see ``renderers.sensor``).

    Signal electrons = radiance [W m^-2 sr^-1] * exposure [ms] * ``responsivity``; Poisson shot
    noise, Gaussian read noise, clipping at ``full_well_e``, quantisation to ``bit_depth``.
    ``auto`` exposure puts the ``auto_percentile`` of the metered pixels at ``auto_target`` of
    full well.

    Flight-camera effects (``renderers.sensor_effects``), each off at its default; typical values
    of a space-qualified CMOS/CCD camera in brackets:

    - ``prnu_pct``: photo-response non-uniformity, the standard deviation of the per-pixel gain in
      % [0.5-1 %]; ``dsnu_e``: dark-signal non-uniformity, the standard deviation of the per-pixel
      offset in e- [1-3 e-]. Both maps are fixed per camera: drawn from ``defect_seed`` and the eye.
    - ``dark_current_e_per_s``: mean dark current, e-/s at the operating temperature [5-50];
      ``hot_pixel_fraction`` of pixels [1e-4] have ``hot_pixel_e_per_s`` instead [1000-10000].
      Dark charge carries shot noise and grows with the exposure.
    - ``psf_sigma_px``: a Gaussian optical PSF or defocus, sigma in pixels [0.5-1.5].
    - ``stray_light_fraction``: the share of the light scattered into a Harvey-Shack halo
      ``(1 + (r / stray_light_scale_px)^2)^(stray_light_slope / 2)`` over the image [1e-4-1e-2;
      slope -2 to -3, the range measured on polished optics].
    - ``blooming``: charge above full well spills up and down its column into the next pixels that
      have room (a CCD without anti-blooming drain); charge is conserved until it leaves the array.
    - ``smear_transfer_ms``: frame-transfer time of a CCD; each pixel collects its column's light
      for ``smear_transfer_ms / height`` per row during readout (vertical smear) [0.5-2 ms].
    - Metering: ``auto_metering`` ``lit`` takes the percentile over lit pixels (radiance above
      1e-3 of the peak: the reference); ``histogram`` over every pixel of ``auto_region``
      (``full`` frame or a ``centre`` window of ``auto_region_fraction`` of each side), as flight
      cameras do. ``auto_lag_frames`` >= 1 meters on the image of that many frames before (the
      control loop a flight camera runs), starting from ``exposure_ms``.
    """

    exposure: Literal["auto", "fixed"] = "auto"
    exposure_ms: float = Field(2.0, gt=0)
    exposure_min_ms: float = Field(0.01, gt=0)
    exposure_max_ms: float = Field(50.0, gt=0)
    auto_target: float = Field(0.7, gt=0, le=1)
    auto_percentile: float = Field(99.0, gt=0, le=100)
    responsivity_e_per_radiance_ms: float = Field(60.0, gt=0)
    full_well_e: float = Field(20000.0, gt=0)
    read_noise_e: float = Field(5.0, ge=0)
    bit_depth: int = Field(12, ge=8, le=16)
    shot_noise: bool = True
    # flight-camera effects: every one off by default (then the images are those of sensor-2)
    auto_metering: Literal["lit", "histogram"] = "lit"
    auto_region: Literal["full", "centre"] = "full"
    auto_region_fraction: float = Field(0.5, gt=0, le=1)
    auto_lag_frames: int = Field(0, ge=0, le=100)
    prnu_pct: float = Field(0.0, ge=0, le=20)
    dsnu_e: float = Field(0.0, ge=0)
    dark_current_e_per_s: float = Field(0.0, ge=0)
    hot_pixel_fraction: float = Field(0.0, ge=0, le=0.1)
    hot_pixel_e_per_s: float = Field(3000.0, ge=0)
    psf_sigma_px: float = Field(0.0, ge=0, le=20)
    stray_light_fraction: float = Field(0.0, ge=0, le=0.5)
    stray_light_scale_px: float = Field(2.0, gt=0)
    stray_light_slope: float = Field(-2.5, ge=-4, le=-1)
    blooming: bool = False
    smear_transfer_ms: float = Field(0.0, ge=0)
    defect_seed: int = Field(0, ge=0, lt=2**63)

    @model_validator(mode="after")
    def _exposure_range(self) -> SensorSpec:
        if self.exposure_min_ms > self.exposure_max_ms:
            raise ValueError("exposure_min_ms exceeds exposure_max_ms")
        return self

    @property
    def has_effects(self) -> bool:
        """Any flight-camera effect or metering other than the reference's is on."""
        return not all(_at_default(self, f) for f in SENSOR_EFFECT_FIELDS)


SENSOR_V2_FIELDS = (
    "exposure",
    "exposure_ms",
    "exposure_min_ms",
    "exposure_max_ms",
    "auto_target",
    "auto_percentile",
    "responsivity_e_per_radiance_ms",
    "full_well_e",
    "read_noise_e",
    "bit_depth",
    "shot_noise",
)
SENSOR_EFFECT_FIELDS = tuple(f for f in SensorSpec.model_fields if f not in SENSOR_V2_FIELDS)


def _at_default(model: BaseModel, field: str) -> bool:
    return getattr(model, field) == type(model).model_fields[field].default


def key_dump(sensor: SensorSpec) -> dict:
    """The sensor's fields as content keys see them: an effect field at its default is left out, so
    that a sequence without effects keeps the key (and the cache entry) it had before they existed."""
    return _without_defaults(sensor, SENSOR_EFFECT_FIELDS)


def _without_defaults(model: BaseModel, fields: tuple[str, ...]) -> dict:
    d = model.model_dump(mode="json")
    return {k: v for k, v in d.items() if k not in fields or not _at_default(model, k)}


# the fields that effects added, per part of the scenario (besides the sensor's)
EFFECT_FIELDS = {
    "lighting": ("earth_view", "sun_disc"),
    "render": ("motion_blur_subframes", "exposure_window_ms"),
    "rig": ("distortion_left", "distortion_right", "calibration_error"),
}


def spec_key_dump(spec: ScenarioSpec) -> dict:
    """The scenario as content keys see it: ``model_dump`` less every effect field still at its
    default (sensor effects, the Earth and the Sun in view, motion blur, lenses, calibration
    error), so that adding an effect re-keys no sequence rendered without it."""
    d = spec.model_dump(mode="json")
    d["sensor"] = key_dump(spec.sensor)
    for part, fields in EFFECT_FIELDS.items():
        d[part] = _without_defaults(getattr(spec, part), fields)
    return d


class RenderSpec(_Strict):
    """Path-tracer settings and the optional outputs.

    ``motion_blur_subframes`` K > 1 integrates each frame over an exposure window of
    ``exposure_window_ms`` (default: ``sensor.exposure_ms``, which needs a fixed exposure: an auto
    exposure is set after the render) centred on the frame's time, as K renders at evenly spaced
    times with the samples split between them (``spp`` of them in all). The truth is the pose at
    the window's centre. K = 1: an instant, as before.
    """

    spp: int = Field(16, ge=1, le=4096)
    max_depth: int = Field(3, ge=1, le=16)
    depth: bool = False
    mask: bool = False
    motion_blur_subframes: int = Field(1, ge=1, le=64)
    exposure_window_ms: float | None = Field(None, gt=0, le=10000)

    @model_validator(mode="after")
    def _samples_per_subframe(self) -> RenderSpec:
        if self.motion_blur_subframes > self.spp:
            raise ValueError(f"motion_blur_subframes ({self.motion_blur_subframes}) exceeds spp ({self.spp})")
        return self


class OrbitSpec(_Strict):
    altitude_km: float = Field(500.0, gt=100, lt=40000)


MAX_FRAMES = 100_000
MAX_SEQUENCE_BYTES = 500e9
MAX_SAMPLES = 1e13  # ~5 days here: 2.5e7 samples/s (benchmarks/render.py --quick: 1024x768 spp 16, 993 ms a pair)


def estimated_bytes(spec: ScenarioSpec) -> float:
    """Disk a sequence and its radiance cache take, before rendering: per eye and frame float32
    radiance, a 16-bit PNG (0.27-0.51 of raw measured over this machine's cached sequences at
    compression level 1; 0.7 taken as a margin) and the optional depth
    (float32) and mask (about 0.1 byte a pixel)."""
    n = spec.frames if spec.frames is not None else spec.duration_s * spec.frame_rate_hz + 1
    px = spec.rig.width_px * spec.rig.height_px
    per_eye = px * (4 + 2 * 0.7 + 4 * spec.render.depth + 0.1 * spec.render.mask)
    return float(n) * 2 * per_eye


class ScenarioSpec(_Strict):
    """A complete, validated scenario.

    Frames are at t = i / frame_rate_hz over [0, duration_s]; ``frames``, when given, instead
    spreads exactly that many frames evenly over [0, duration_s] (the frame rate follows).
    """

    name: str = Field(min_length=1, description="becomes part of a folder name: letters, digits, . _ + -")
    description: str = Field("", max_length=2000)
    seed: int = Field(0, ge=0, lt=2**63)
    frame_rate_hz: float = Field(2.0, gt=0, le=1000)
    duration_s: float = Field(gt=0)
    frames: int | None = Field(None, ge=1, le=100000)
    orbit: OrbitSpec = OrbitSpec()
    target: TargetSpec = TargetSpec()
    trajectory: Trajectory
    attitude: AttitudeSpec = AttitudeSpec()
    lighting: LightingSpec = LightingSpec()
    rig: RigSpec = RigSpec()
    sensor: SensorSpec = SensorSpec()
    render: RenderSpec = RenderSpec()

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str) -> str:
        return check_safe_name(v, "scenario name")

    @model_validator(mode="after")
    def _blur_window(self) -> ScenarioSpec:
        r = self.render
        if r.motion_blur_subframes > 1 and r.exposure_window_ms is None and self.sensor.exposure == "auto":
            raise ValueError(
                "render.motion_blur_subframes > 1 with an auto exposure needs render.exposure_window_ms "
                "(the exposure is metered after the render)"
            )
        return self

    @property
    def blur_window_ms(self) -> float:
        """The exposure window the render integrates over (0: an instant)."""
        r = self.render
        if r.motion_blur_subframes == 1:
            return 0.0
        return r.exposure_window_ms if r.exposure_window_ms is not None else self.sensor.exposure_ms

    @model_validator(mode="after")
    def _size_limits(self) -> ScenarioSpec:
        n = self.frames if self.frames is not None else self.duration_s * self.frame_rate_hz + 1
        if n > MAX_FRAMES:
            raise ValueError(f"duration_s x frame_rate_hz gives {n:.4g} frames, more than {MAX_FRAMES} (set 'frames')")
        samples = 2 * n * self.rig.width_px * self.rig.height_px * self.render.spp
        if samples > MAX_SAMPLES:
            raise ValueError(
                f"frames x resolution x spp x 2 eyes gives {samples:.3g} samples, more than "
                f"{MAX_SAMPLES:.0e} (days of rendering); lower one of them"
            )
        size = estimated_bytes(self)
        if size > MAX_SEQUENCE_BYTES:
            raise ValueError(
                f"this sequence would take about {size / 1e9:.0f} GB on disk, more than "
                f"{MAX_SEQUENCE_BYTES / 1e9:.0f} GB (fewer frames or a smaller resolution)"
            )
        return self

    @property
    def n_frames(self) -> int:
        if self.frames is not None:
            return self.frames
        return math.floor(self.duration_s * self.frame_rate_hz + 1e-9) + 1

    def times_s(self) -> list[float]:
        n = self.n_frames
        if self.frames is not None:
            return [0.0] if n == 1 else [i * self.duration_s / (n - 1) for i in range(n)]
        return [i / self.frame_rate_hz for i in range(n)]
