"""Prepare and render one scenario: every check runs before anything is written."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from harness.core.registry import UnknownNameError
from scenarios.library import SpecError, format_errors, load_spec
from scenarios.scenario import Scenario, ScenarioError, build_scenario
from scenarios.spec import ScenarioSpec

DEFAULT_VARIANT = "llvm_ad_rgb"
BACKENDS = ("llvm_ad_rgb", "scalar_rgb", "cuda_ad_rgb")


def check_backend(variant: str, threads: int | None) -> None:
    """The Mitsuba variant and thread count, checked before anything is imported or written."""
    if variant not in BACKENDS:
        raise SpecError([f"backend: unknown Mitsuba variant '{variant}' (known: {', '.join(BACKENDS)})"])
    if threads is not None and not 1 <= threads <= 1024:
        raise SpecError([f"threads: must be between 1 and 1024 (got {threads})"])


def plan_line(sc: Scenario, where: Path) -> str:
    """What a render will write, printed before it starts."""
    from scenarios.spec import estimated_bytes

    s = sc.spec
    return (
        f"render: {s.name}, {sc.n_frames} frames at {s.rig.width_px}x{s.rig.height_px}, {s.render.spp} spp; "
        f"up to {estimated_bytes(s) / 1e6:.0f} MB under {where}"
    )


def default_cache_root() -> Path:
    return Path(os.environ.get("PROXBENCH_CACHE", "cache"))


def cli_overrides(
    frames: int | None, spp: int | None, resolution: str | None, depth: bool = False, mask: bool = False
) -> dict[str, Any]:
    """Nested spec overrides from command-line options (validated with the spec)."""
    over: dict[str, Any] = {}
    if frames is not None:
        over["frames"] = frames
    render: dict[str, Any] = {}
    if spp is not None:
        render["spp"] = spp
    if depth:
        render["depth"] = True
    if mask:
        render["mask"] = True
    if render:
        over["render"] = render
    if resolution is not None:
        try:
            w, h = (int(x) for x in resolution.lower().split("x"))
        except ValueError:
            raise SpecError([f"resolution: expected WIDTHxHEIGHT such as 1024x768 (got '{resolution}')"]) from None
        over["rig"] = {"width_px": w, "height_px": h}
    return over


def build_model(spec: ScenarioSpec, cache_root: Path | None = None, store: bool = True):
    """The spec's target model; with ``cache_root``, from its ``models`` folder when built before
    (``renderers.assets.model_cache``: a run on a cached sequence then never imports trimesh), and
    stored there when built now unless ``store`` is False (``store_model`` does it later)."""
    try:
        if cache_root is not None:
            from renderers.assets.model_cache import cached_target_model

            t = spec.target
            return cached_target_model(t.mockup, t.params, Path(cache_root) / "models", store=store)
        from renderers.assets import build_target_model

        return build_target_model(spec.target.mockup, spec.target.params)
    except UnknownNameError as e:
        raise SpecError([f"target.mockup: {e}"]) from None
    except ValidationError as e:
        raise SpecError([f"target.params.{line}" for line in format_errors(e)]) from None


def store_model(sc: Scenario, cache_root: Path) -> None:
    """Write the scenario's model into the cache (``build_model(..., store=False)`` left it out)."""
    from renderers.assets.model_cache import store_target_model

    t = sc.spec.target
    store_target_model(sc.model, t.mockup, t.params, Path(cache_root) / "models")


def validate_spec(data: dict) -> ScenarioSpec:
    """A spec from its JSON form (a sequence's manifest), validated."""
    from scenarios.library import validate

    return validate(data)


def prepare(
    scenario: str, overrides: dict[str, Any] | None = None, cache_root: Path | None = None, store: bool = True
) -> Scenario:
    """Validated scenario with its truth; raises SpecError (one line per problem). ``cache_root``:
    the model comes from that cache when built before (``build_model``, with ``store``)."""
    return scenario_of(load_spec(scenario, overrides), cache_root, store)


def scenario_of(spec: ScenarioSpec, cache_root: Path | None = None, store: bool = True) -> Scenario:
    """The scenario (model and truth) of a validated spec; SpecError when it cannot be built."""
    model = build_model(spec, cache_root, store)
    import numpy as np

    try:
        with np.errstate(all="ignore"):  # absurd sizes overflow: caught as non-finite geometry, not warned
            return build_scenario(spec, model)
    except ScenarioError as e:
        raise SpecError([str(e)]) from None


@dataclass(frozen=True)
class RenderResult:
    path: Path
    reused: bool
    n_frames: int


def render(
    sc: Scenario,
    cache_root: Path,
    out_dir: Path | None = None,
    variant: str = DEFAULT_VARIANT,
    threads: int | None = None,
    progress: bool = True,
    force: bool = False,
    hooks=None,
) -> RenderResult:
    """Render the scenario's sequence, or re-use it from the cache. ``hooks``:
    ``renderers.sequence.RenderHooks`` (``harness.stream`` follows the render with them)."""
    from renderers.mitsuba.renderer import RENDERER_VERSION, MitsubaStereoRenderer
    from renderers.sequence import render_sequence

    path, reused = render_sequence(
        sc,
        Path(cache_root),
        lambda: MitsubaStereoRenderer(sc, variant, threads),
        RENDERER_VERSION,
        variant,
        progress=progress,
        out_dir=out_dir,
        force=force,
        hooks=hooks,
    )
    return RenderResult(path, reused, sc.n_frames)


def cached(sc: Scenario, cache_root: Path, variant: str = DEFAULT_VARIANT) -> Path | None:
    """The cached sequence of the scenario when one is finished and intact, else None."""
    from renderers.mitsuba.version import RENDERER_VERSION
    from renderers.sequence import cached_sequence

    return cached_sequence(sc, Path(cache_root), RENDERER_VERSION, variant)
