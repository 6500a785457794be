"""Variant files: which component runs each stage, and its overrides (validated on load)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from algorithms.supervisor import SupervisorConfig
from harness.core.fileio import SAFE_NAME, SAFE_NAME_MAX, YamlError, load_yaml_file

VARIANTS_DIR = Path(__file__).parent / "variants"


class StageChoice(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    name: str
    config: dict[str, Any] = Field(default_factory=dict)


class MediumRangeSettings(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    motion_frames: int = Field(3, ge=2, description="stereo pairs of motion estimation before acquiring")
    max_lost: int = Field(3, ge=1, description="consecutive rejected tracks before re-acquiring")
    max_jump_m: float = Field(0.5, gt=0, description="a track further than this from the prediction is rejected")
    max_jump_deg: float = Field(10.0, gt=0)
    require_safe: bool = Field(True, description="acquire only when the motion is within the limits")
    rival_frames: int = Field(
        0,
        ge=0,
        description="frames over which acquisition's rival hypotheses are tracked beside the winner and scored "
        "against the image before one is output (0: the winner at once, as the seed)",
    )
    rival_margin: float = Field(
        0.05, gt=0, description="a hypothesis whose mean score leads every rival by this is output early"
    )
    confirm_inliers: float = Field(
        0.0,
        ge=0,
        le=1,
        description="an acquired pose (found on the accumulated points) is output only where at least this "
        "fraction of the current frame's points lies within the acquisition's shared gate of the model at it, "
        "after the polish ICP on them; otherwise the attempt counts as rejected (0: no check)",
    )
    rival_runout: Literal["leader", "reacquire"] = Field(
        "leader",
        description="when rival_frames run out with no hypothesis ahead by rival_margin: output the leader, or "
        "output none and acquire again from fresh motion (the image could not tell the hypotheses apart)",
    )
    rival_provisional: float = Field(
        0.0,
        ge=0,
        description="while rival hypotheses are being decided, the leader's pose is output (marked by the "
        "estimate's extra 'provisional') once it leads every rival by this, short of rival_margin (0: no pose "
        "until decided)",
    )
    rival_statistic: Literal["mean", "paired_median"] = Field(
        "mean", description="the lead: mean score over the window, or the median of per-frame score differences"
    )
    rival_window: int = Field(
        0, ge=0, description="the lead is judged on the mean of the last this many frames (0: all)"
    )
    lateral_starts: int = Field(
        0,
        ge=0,
        le=8,
        description="tracking: extra ICP starts offset across the line of sight (4: +-x, +-y; 8: and the "
        "diagonals), the best fit kept (0: the prediction only, as the seed)",
    )
    lateral_step_frac: float = Field(0.004, gt=0, description="those starts' offset, as a fraction of the range")
    rotation_starts: int = Field(
        0,
        ge=0,
        le=6,
        description="tracking: extra ICP starts turned about the stereo points' centroid (2: +-camera y; 4: and "
        "+-x; 6: and +-z), the best fit kept (0: none)",
    )
    rotation_step_deg: float = Field(2.0, gt=0, le=20, description="those starts' turn")
    start_points: int = Field(
        500, ge=10, description="the extra starts run and are compared on this many of the points, spread evenly"
    )
    starts_every: int = Field(1, ge=1, description="the extra starts run on every this many tracked frames")
    start_margin: float = Field(
        0.05,
        ge=0,
        lt=1,
        description="an extra start's fit replaces the prediction's only when its cost is lower by this fraction",
    )
    start_edges: bool = Field(
        False,
        description="tracking: a start that fits the points better replaces the prediction's pose only where its "
        "visible creases lie no farther from the left image's edges (EdgeScorer.score): on a few dozen points a "
        "start 8 deg off can fit 5 % better",
    )
    start_tol_factor: float = Field(
        0.0,
        ge=0,
        description="the extra starts' ICP stops its grid phase at steps below this times the tracker's tol_m / "
        "tol_deg (0: the tracker's own grid_tol_factor); the winner is then tracked afresh from its pose",
    )
    flip_check_every: int = Field(
        0,
        ge=0,
        description="tracking: every this many tracked frames, and on the frame rival hypotheses are decided, "
        "the pose is compared with its half turns (each refined by ICP) by inliers x crease score; a half turn "
        "that scores flip_margin better takes over the track, with the reason recorded (0: never)",
    )
    flip_margin: float = Field(0.05, gt=0, description="how much better a half turn must score to take over")
    flip_margin_points: int = Field(
        0,
        ge=0,
        description="below this many points in the frame's cloud the flip margin grows as sqrt(this / points): "
        "the scores' sampling noise grows so (0: the same margin at any count)",
    )
    flip_refine: int = Field(
        0,
        ge=0,
        description="the flip check also refines this many of the best half turns on the image's edges "
        "(edge_refine's refinement) and scores them again before it decides (0: ICP only)",
    )
    flip_tol_factor: float = Field(
        0.0,
        ge=0,
        description="the flip check's ICP of the half turns stops its grid phase at steps below this times the "
        "tracker's tol_m / tol_deg (0: the tracker's own); the best flip_refine of them (at least one) are then "
        "tracked afresh at the tracker's own stop before they are compared with the pose",
    )
    flip_points: int = Field(
        0,
        ge=0,
        description="the flip check's first ICP of the half turns runs on this many of the points, spread evenly "
        "(0: all); the best flip_refine of them (at least one) are then tracked afresh on all the points",
    )
    flip_polish_window: float = Field(
        1.0,
        ge=0,
        description="only half turns whose first score is within this of the pose's are tracked afresh and refined "
        "(flip_points, flip_tol_factor, flip_refine): one farther below cannot come out flip_margin above it",
    )
    flip_turn_back: bool = Field(
        False,
        description="a half turn that wins the flip check is turned back (its own half turn nearest the pose, "
        "tracked and polished as it was) and takes over only if it also beats that by flip_margin; otherwise "
        "the turned-back pose, where it scores above the pose, replaces it (the estimate's flip_refused extra)",
    )
    flip_evidence_frames: int = Field(
        0,
        ge=0,
        description="with flip_turn_back: a refused flip is checked again on up to this many next tracked frames, "
        "and taken once the winners' leads over the turned-back pose, summed, reach flip_margin (0: one frame decides)",
    )
    flip_watch_lead: float = Field(
        0.0,
        ge=0,
        description="with flip_evidence_frames: a half turn that leads by at least this, short of flip_margin, "
        "starts the watch as a refused flip does, its lead summed (0: only a refused flip starts one)",
    )
    flip_watch_holds: bool = Field(
        False,
        description="a track's first pose (hypotheses just decided) is held back while the flip check watches a "
        "half turn that leads it short of the margin; the next tracked frames' checks decide (off: output at once)",
    )
    flip_view_fraction: float = Field(
        1.0,
        gt=0,
        le=1,
        description="the flip check runs only where at least this fraction of the model's silhouette at the pose "
        "lies inside the left image (1: the whole model in view)",
    )
    slide_ratio: float = Field(
        0.0,
        ge=0,
        lt=1,
        description="tracking: when the points' normals constrain one translation direction less than this "
        "fraction of the best-constrained one (a flat face, edges along one direction), the pose is slid "
        "along it to where the model's creases best meet the image's edges (0: never)",
    )
    slide_px: int = Field(16, ge=1, description="that search's reach either way, in pixels of image motion")
    hold_weak: float = Field(
        0.0,
        ge=0,
        lt=1,
        description="tracking: a prior at the prediction, ``hold_weak`` x the best-pinned twist's point-to-plane "
        "information: the tracked pose's move from the prediction shrunk along each eigen-twist by "
        "lambda / (lambda + hold_weak lambda_max), so that the twists the points leave free (a flat face's slides "
        "and turn) keep the prediction's value; not where the slide moved the pose (0: never)",
    )
    hold_weak_within_m: float = Field(10.0, gt=0, description="that prior only at ranges below this")
    capped_alternative: float = Field(
        0.0,
        ge=0,
        description="tracking: below capped_within_m, ICP from the prediction also runs with its outlier gate "
        "capped at this fraction of the points' depth, and the pose whose visible creases meet the left "
        "image's edges better is kept (the edges do not see the stereo's off-surface points; 0: never)",
    )
    capped_within_m: float = Field(10.0, gt=0, description="that alternative only at ranges below this")
    slide_learnt_within_m: float = Field(
        0.0,
        ge=0,
        description="tracking: below this range the slide's correction is learnt by the predictor's velocity; "
        "beyond it (and everywhere at 0) it moves the predictor's last pose with it and no velocity is learnt "
        "from it, so that a prediction once off along the slide stays off by as much and the slide must find "
        "it again every frame",
    )
    visibility_gate: float = Field(
        0.0,
        ge=0,
        lt=1,
        description="tracking: only the stereo points within this fraction of the range (at least "
        "visibility_gate_min_m) of the model's visible surface at the predicted pose go to ICP, its starts, the "
        "slide and the edge refinement (the flip check sees them all): reflections in a specular face and "
        "mismatches lie off every surface the camera could see (0: all points, as the seed)",
    )
    visibility_gate_min_m: float = Field(0.05, gt=0, description="the visibility gate's floor")
    odometry_predict: bool = Field(
        False,
        description="tracking: the prediction is the last frame's pose moved by the target's motion between the "
        "two stereo pairs (their points followed by Lucas-Kanade in both eyes and triangulated again: "
        "algorithms.motion.StereoOdometry), where that motion is found, instead of the constant-velocity "
        "extrapolation (a face that fills the view leaves its in-plane translation to the prediction)",
    )
    odometry_points: int = Field(
        0,
        ge=0,
        description="the stereo odometry follows at most this many of the previous pair's points, spread evenly "
        "through the cloud (0: all of them)",
    )
    edge_refine: bool = Field(
        False,
        description="tracking: the tracked pose refined by a few Gauss-Newton steps on its points' point-to-plane "
        "residuals and its visible creases' distances to the left image's edges together "
        "(algorithms/edge_refine.py), kept when it lowers that joint cost",
    )
    edge_sigma_px: float = Field(2.0, gt=0, description="edge_refine: the standard deviation of one crease sample (px)")
    edge_tau_px: float = Field(
        4.0, gt=0, description="edge_refine: crease samples further than this from an edge are left out"
    )
    edge_iterations: int = Field(5, ge=1, description="edge_refine: Gauss-Newton steps")
    track_alpha: float = Field(
        1.0,
        gt=0,
        le=1,
        description="tracked poses pulled towards their constant-velocity prediction by this alpha filter "
        "(1: raw; an innovation beyond track_gate of the range or 5 deg passes raw)",
    )
    track_gate: float = Field(0.02, gt=0, description="the track_alpha filter's gate, a fraction of the range")
    track_alpha_from_m: float = Field(
        0.0, ge=0, description="the track_alpha filter acts at ranges beyond this only (0: at every range)"
    )
    rival_score: Literal["inliers", "inliers_x_silhouette", "inliers_x_edges"] = Field(
        "inliers",
        description="what rivals are scored by each frame: the shared-gate inlier fraction, that times the "
        "silhouette IoU (acquisition's own ranking), or that times the crease score (the model's visible "
        "creases against the image's edges, algorithms/edge_verification.py)",
    )
    rival_refine: bool = Field(
        False,
        description="every hypothesis' pose slid along the translation its points leave free (slide_ratio) and "
        "refined on its points and the image's edges (edge_refine) before it is scored each frame: the crease score "
        "falls steeply with small pose errors, so an unrefined right pose can score below a refinable half turn",
    )


class VariantSpec(BaseModel):
    """A pipeline variant: one component per stage of the seed's block diagram."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    name: str = Field(pattern=SAFE_NAME, max_length=SAFE_NAME_MAX, description="becomes part of a run's folder name")
    description: str = ""
    stereo: StageChoice = StageChoice(name="edges")
    motion: StageChoice = StageChoice(name="rigid_3d")
    acquisition: StageChoice = StageChoice(name="pca_voxel")
    tracking: StageChoice = StageChoice(name="grid_icp")
    predictor: StageChoice = StageChoice(name="constant_velocity")
    targets: StageChoice = StageChoice(name="dots")
    medium: MediumRangeSettings = MediumRangeSettings()
    supervisor: SupervisorConfig = SupervisorConfig()


def variant_names() -> list[str]:
    return sorted(p.stem for p in VARIANTS_DIR.glob("*.yaml"))


def load_variant(name_or_path: str | Path) -> VariantSpec:
    """A variant by name (``algorithms/variants/NAME.yaml``) or path; raises FileNotFoundError
    listing the known names, YamlError (not YAML, duplicate keys, not a mapping), or pydantic's
    ValidationError."""
    return VariantSpec.model_validate(load_variant_document(name_or_path))


def load_variant_document(name_or_path: str | Path, _seen: tuple[str, ...] = ()) -> dict:
    """The variant file as a mapping with its ``name`` (the harness takes its own sections, such as
    ``fault_injection``, out of it before validating the rest as a ``VariantSpec``). A file with
    ``base: OTHER`` is OTHER's document with this one's fields merged over it, mapping by mapping
    (``tracking: {config: {near_m: 5}}`` changes one setting and keeps the rest); its own
    ``name`` and ``description`` stay its own."""
    data = _variant_file(name_or_path)
    base = data.pop("base", None)
    if base is None:
        return data
    chain = (*_seen, data["name"])
    if base in chain:
        raise YamlError(f"variant '{data['name']}': its bases form a cycle ({' -> '.join((*chain, base))})")
    merged = _merged(load_variant_document(base, chain), data)
    merged["description"] = data.get("description", "")
    return merged


def _merged(base: dict, over: dict) -> dict:
    """``base`` with ``over``'s fields laid over it: mappings merged key by key, anything else
    replaced; a mapping that names another component (``name``) replaces the base's whole."""
    if "name" in over and "name" in base and over["name"] != base["name"] and "config" in base:
        return dict(over)
    out = dict(base)
    for k, v in over.items():
        out[k] = _merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _variant_file(name_or_path: str | Path) -> dict:
    p = Path(name_or_path)
    if not p.suffix:
        p = VARIANTS_DIR / f"{name_or_path}.yaml"
    if not p.is_file():
        raise FileNotFoundError(f"unknown variant '{name_or_path}' (known: {', '.join(variant_names())})")
    data = load_yaml_file(p)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise YamlError(f"{p} must hold a mapping of fields (got {type(data).__name__})")
    data.setdefault("name", p.stem)
    return data


STAGE_REGISTRIES = ("stereo", "motion", "acquisition", "tracking", "predictor", "targets")


def check_components(variant: VariantSpec) -> None:
    """Every stage's component exists and its config validates (UnknownNameError or
    ValidationError), without building anything."""
    from algorithms.components import REGISTRIES, check_config

    for stage in STAGE_REGISTRIES:
        choice = getattr(variant, stage)
        check_config(REGISTRIES[stage], choice.name, choice.config)
