"""What the vision system produces: sparse clouds, module outcomes and pose estimates.

Every module returns an ``Outcome`` subclass: a ``status`` (ok, no estimate, lost, rejected), a
``reason`` when it is not ok, a ``confidence`` in [0, 1] and its per-stage times. A degenerate input
gives a "no estimate" outcome with its reason, never an exception.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import Enum

import numpy as np


class Status(str, Enum):
    OK = "ok"
    NO_ESTIMATE = "no_estimate"  # the module could not produce an estimate (reason says why)
    LOST = "lost"  # a tracker lost its target
    REJECTED = "rejected"  # an estimate was produced but failed its own checks
    NOT_APPLICABLE = "not_applicable"  # the module was not asked to run on this frame


class Mode(str, Enum):
    """The supervisor's states (paper Figure 5); a ``str`` so that tables and JSON hold the value."""

    MR_ACQUIRE = "mr_acquire"  # medium range: motion estimation and acquisition, no pose yet
    HOLD = "hold"  # motion beyond the limits: wait
    MR_TRACK = "mr_track"  # medium range tracks
    OVERLAP = "overlap"  # medium tracks while short range starts beside it
    SR_TRACK = "sr_track"  # short range alone
    CONTACT = "contact"  # below SRmin

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


SHORT_RANGE_MODES = (Mode.SR_TRACK, Mode.CONTACT)


@dataclass(frozen=True)
class Outcome:
    """Common fields of every module result."""

    status: Status
    reason: str = ""
    confidence: float = 0.0
    stage_ms: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status is Status.OK


@dataclass(frozen=True)
class SparseCloud(Outcome):
    """Sparse 3D points from one stereo pair.

    ``points_cam_m`` (N, 3) in the left camera frame (OpenCV), metres; ``uv_left`` and ``uv_right``
    (N, 2) their pixels in the (unrectified) left and right images; ``quality`` (N,) the matching
    score in [0, 1].
    """

    points_cam_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    uv_left: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    uv_right: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    quality: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.points_cam_m)

    def subset(self, keep: np.ndarray) -> SparseCloud:
        """The same cloud with only the points ``keep`` selects (a boolean mask or indices)."""
        quality = self.quality[keep] if len(self.quality) == len(self) else self.quality
        return dataclasses.replace(
            self, points_cam_m=self.points_cam_m[keep], uv_left=self.uv_left[keep], uv_right=self.uv_right[keep],
            quality=quality,
        )  # fmt: skip


@dataclass(frozen=True)
class PoseResult(Outcome):
    """A pose from one module: ``T_cam_target`` maps target-frame points into the camera frame;
    ``alternatives`` are rival poses (4, 4) that the module could not rule out (acquisition's
    runner-up hypotheses), best first."""

    T_cam_target: np.ndarray | None = None
    rms_m: float = float("nan")
    inlier_fraction: float = float("nan")
    iterations: int = 0
    alternatives: tuple = ()


@dataclass(frozen=True)
class TargetResult(Outcome):
    """A pose from the visual targets: ``T_cam_target`` as above, ``reproj_rms_px`` the dots'
    reprojection RMS in pixels, ``n_dots`` the dots used, ``inlier_fraction`` of those detected,
    ``rot_sd_deg`` the pose's rotation standard deviation (deg) that the left camera's dots imply."""

    T_cam_target: np.ndarray | None = None
    reproj_rms_px: float = float("nan")
    inlier_fraction: float = float("nan")
    n_dots: int = 0
    rot_sd_deg: float = float("nan")


@dataclass(frozen=True)
class PoseEstimate:
    """The pipeline's answer for one frame (ARCHITECTURE section 3).

    ``mode`` names the supervisor's state; ``T_cam_target`` is None unless status is ok.
    ``stage_ms`` holds the time of every stage that ran, in milliseconds.
    """

    index: int
    t_s: float
    status: Status
    mode: Mode | str
    T_cam_target: np.ndarray | None = None
    confidence: float = 0.0
    reason: str = ""
    source: str = ""
    stage_ms: dict[str, float] = field(default_factory=dict)
    covariance: np.ndarray | None = None
    extras: dict[str, float] = field(default_factory=dict)
