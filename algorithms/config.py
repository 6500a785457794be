"""Variant files: which component runs each stage, and its overrides (validated on load)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field

from algorithms.supervisor import SupervisorConfig

VARIANTS_DIR = Path(__file__).parent / "variants"


class StageChoice(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    name: str
    config: dict[str, Any] = Field(default_factory=dict)


class MediumRangeSettings(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    motion_frames: int = Field(3, ge=2, description="stereo pairs of motion estimation before acquiring")
    max_lost: int = Field(3, ge=1, description="consecutive rejected tracks before re-acquiring")
    max_jump_m: float = Field(0.5, gt=0, description="a track further than this from the prediction is rejected")
    max_jump_deg: float = Field(10.0, gt=0)
    require_safe: bool = Field(True, description="acquire only when the motion is within the limits")


class FaultInjection(BaseModel):
    """Faults for testing that scoring and the gate catch a regression: noise added to every output
    pose, and a per-frame sleep that stretches each frame's time by ``delay_factor``."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    pose_noise_m: float = Field(0.0, ge=0)
    pose_noise_deg: float = Field(0.0, ge=0)
    delay_factor: float = Field(1.0, ge=1, le=100, description="2: each frame sleeps as long as it worked")
    seed: int = 0


class VariantSpec(BaseModel):
    """A pipeline variant: one component per stage of the seed's block diagram."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    name: str
    description: str = ""
    stereo: StageChoice = StageChoice(name="edges")
    motion: StageChoice = StageChoice(name="rigid_3d")
    acquisition: StageChoice = StageChoice(name="pca_voxel")
    tracking: StageChoice = StageChoice(name="grid_icp")
    predictor: StageChoice = StageChoice(name="constant_velocity")
    targets: StageChoice = StageChoice(name="dots")
    medium: MediumRangeSettings = MediumRangeSettings()
    supervisor: SupervisorConfig = SupervisorConfig()
    fault_injection: FaultInjection = FaultInjection()


def variant_names() -> list[str]:
    return sorted(p.stem for p in VARIANTS_DIR.glob("*.yaml"))


def load_variant(name_or_path: str | Path) -> VariantSpec:
    """A variant by name (``algorithms/variants/NAME.yaml``) or path; raises FileNotFoundError
    listing the known names, or pydantic's ValidationError."""
    p = Path(name_or_path)
    if not p.suffix:
        p = VARIANTS_DIR / f"{name_or_path}.yaml"
    if not p.is_file():
        raise FileNotFoundError(f"unknown variant '{name_or_path}' (known: {', '.join(variant_names())})")
    data = yaml.safe_load(p.read_text()) or {}
    data.setdefault("name", p.stem)
    return VariantSpec(**data)
