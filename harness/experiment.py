"""One experiment path: prepare an entry (everything validated before anything is written), then
render (cached), run, score and write. ``proxbench run``, ``proxbench gate`` and sweeps call this.

The pipeline is built from the rig and the model only; the runner hands it frames (images), never
a reader that could reach the truth.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
from pydantic import ValidationError

from harness import render_job
from harness.core.fileio import YamlError
from harness.core.rundir import RunPaths
from scenarios.library import SpecError, format_errors


def load_variant_or_fail(name: str):
    """The variant, its components' names and configs checked (SpecError, one line per problem)."""
    return load_variant_and_faults(name)[0]


def load_variant_and_faults(name: str):
    """(VariantSpec, FaultInjection) from a variant file: the harness's ``fault_injection`` section
    is taken out before the rest is validated as the pipeline's variant."""
    from algorithms.config import VariantSpec, check_components, load_variant_document
    from harness.core.registry import UnknownNameError
    from harness.faults import FaultInjection

    try:
        doc = load_variant_document(name)
        faults = FaultInjection.model_validate(doc.pop("fault_injection", None) or {})
        variant = VariantSpec.model_validate(doc)
        check_components(variant)
        return variant, faults
    except (FileNotFoundError, YamlError, UnknownNameError) as e:
        raise SpecError([f"variant: {e}"]) from None
    except ValidationError as e:
        raise SpecError([f"variant.{line}" for line in format_errors(e)]) from None


def build_pipeline(variant, model, rig, cache_root: Path):
    """The pipeline for this rig and model, built before any rendering so that a bad component name
    or key fails first (SpecError, exit 2); its off-line structures come from the model cache."""
    from algorithms.pipeline import Pipeline
    from harness.core.registry import UnknownNameError

    try:
        return Pipeline(variant, rig, model, cache_dir=Path(cache_root) / "models")
    except UnknownNameError as e:
        raise SpecError([f"variant: {e}"]) from None
    except ValidationError as e:
        raise SpecError([f"variant.{line}" for line in format_errors(e)]) from None


@dataclass(frozen=True)
class Entry:
    """A validated scenario (with its truth, for rendering), a variant and its built pipeline."""

    scenario: Any  # scenarios.scenario.Scenario
    variant: Any  # algorithms.config.VariantSpec
    pipeline: Any  # algorithms.pipeline.Pipeline, or harness.faults.FaultyPipeline around it
    faults: Any = None  # harness.faults.FaultInjection
    cache_check: Any = None  # concurrent Future of render_job.cached(scenario, cache), begun beside the build


@dataclass(frozen=True)
class Result:
    run: RunPaths
    sequence: render_job.RenderResult | None
    frames: pd.DataFrame
    bands: pd.DataFrame
    pipeline_s: float
    extra: dict = field(default_factory=dict)


def prepare_entry(scenario: str, overrides: dict, variant: str, cache: Path, prepared=None) -> Entry:
    """Validate the scenario and the variant and build the pipeline (SpecError, exit 2, on bad
    input; the model's off-line structures come from ``cache/models``). ``prepared``: the
    scenario's ``render_job.prepare(scenario, overrides)`` when the caller has it already."""
    v, faults = load_variant_and_faults(variant)
    sc = prepared if prepared is not None else render_job.prepare(scenario, overrides, cache)
    check = _begin_cache_check(sc, cache)  # hashing the cached sequence's files, beside the pipeline's build
    # the system under test gets the calibration it is told (rig.json), not the rendering rig
    return Entry(sc, v, with_faults(build_pipeline(v, sc.model, sc.rig_given, cache), faults), faults, check)


def _begin_cache_check(sc, cache: Path):
    """``render_job.cached(sc, cache)`` on a thread of its own (a Future): the check hashes every
    file of a cached sequence (189 MB for make demo's), which releases the GIL, while this thread
    builds the pipeline (make demo: the two took 0.41 and 0.32 s one after the other)."""
    from concurrent.futures import Future

    out: Future = Future()

    def check() -> None:
        try:
            out.set_result(render_job.cached(sc, cache))
        except BaseException as e:  # raised where the result is taken
            out.set_exception(e)

    threading.Thread(target=check, name="proxbench-cache-check", daemon=True).start()
    return out


def with_faults(pipeline, faults):
    from harness.faults import FaultyPipeline

    return FaultyPipeline(pipeline, faults) if faults is not None and faults.active else pipeline


def prepare_external(scenario: str, overrides: dict, command: str, timeout_s: float, prepared=None) -> Entry:
    """An entry whose pipeline is another process (``harness.interop.protocol``)."""
    from harness.interop.protocol import ExternalProcessPipeline

    sc = prepared if prepared is not None else render_job.prepare(scenario, overrides)
    return Entry(sc, None, ExternalProcessPipeline(command, timeout_s))


def run_entry(
    entry: Entry,
    run_root: Path,
    cache: Path,
    *,
    progress: bool = True,
    calibration: bool = False,
    config_extra: dict | None = None,
    on_sequence=None,
    threads: int | None = None,
    stream: bool = False,
) -> Result:
    """Render the entry's sequence (cached), run the pipeline into ``run_root``, copy the model,
    score. ``on_sequence(RenderResult)`` is called once the sequence is ready.

    ``stream``: a sequence that is not cached yet is run as it renders (``harness.stream``), the
    pipeline beside the render; a cached one, a timed run (``calibration``) or an external
    estimator (which is sent the finished sequence's paths) is rendered first, as without it."""
    from harness.calibration import CalibrationWorkload
    from harness.core.seqlayout import SequenceReader
    from harness.runner import copy_model, run_sequence, score_run

    seq, live = _sequence(entry, cache, progress, threads, stream and not calibration)
    if seq is not None and on_sequence is not None:
        on_sequence(seq)
    root = seq.path if seq is not None else live.root
    config = {
        "scenario": entry.scenario.spec.name,
        "variant": None if entry.variant is None else entry.variant.model_dump(mode="json"),
        "sequence": str(root),
    } | (config_extra or {})
    if hasattr(entry.pipeline, "bind"):  # an external estimator: it is sent the sequence's paths
        entry.pipeline.bind(seq.path, entry.scenario.spec.target.model_dump(mode="json"))
        config["estimator"] = {"kind": "external process", "command": entry.pipeline.command}
    if entry.faults is not None and entry.faults.active:
        config["fault_injection"] = entry.faults.model_dump(mode="json")
    t0 = time.perf_counter()
    cal = CalibrationWorkload() if calibration else None
    try:
        # a ready sequence was hashed whole just now (cache check) or written by this render
        paths = run_sequence(
            root, entry.pipeline, run_root, config, progress, calibration=cal, live=live, verified=True
        )
        if live is not None:
            seq = live.finish()
    except BaseException:
        if live is not None:
            live.cancel()
        raise
    finally:
        if hasattr(entry.pipeline, "close"):
            entry.pipeline.close()
    dt = time.perf_counter() - t0
    if live is not None:
        _record_sequence(paths.root, seq.path)
        if on_sequence is not None:
            on_sequence(seq)
    copy_model(paths.root, SequenceReader(seq.path))
    frames, bands = score_run(paths.root)
    return Result(paths, seq, frames, bands, dt)


def _sequence(entry: Entry, cache: Path, progress: bool, threads: int | None, stream: bool):
    """(RenderResult, None) for a sequence that is ready (cached, or rendered now), or (None,
    LiveSequence) for one that renders while the pipeline runs."""
    check = entry.cache_check
    cached = check.result() if check is not None else render_job.cached(entry.scenario, cache)
    if cached is not None:
        return render_job.RenderResult(cached, True, entry.scenario.n_frames), None
    if stream and not hasattr(entry.pipeline, "bind"):
        from harness.stream import LiveSequence

        print(
            f"{render_job.plan_line(entry.scenario, cache)}; the pipeline runs on each frame as it renders",
            file=sys.stderr,
        )
        return None, LiveSequence(entry.scenario, cache, threads)
    return render_job.render(entry.scenario, cache, None, progress=progress, threads=threads), None


def _record_sequence(run_root: Path, sequence: Path) -> None:
    """A streamed run's record of its sequence once the render has ended: where it is and its
    manifest's hash (the manifest did not exist when the run started)."""
    from harness.core.fileio import file_sha256
    from harness.core.rundir import read_run_info, write_run_info

    info = read_run_info(run_root)
    info["sequence"] = str(Path(sequence).resolve())
    info["inputs"] = dict(info.get("inputs") or {}, **{"manifest.json": file_sha256(Path(sequence) / "manifest.json")})
    write_run_info(run_root, info)


def _finished_sequence(info: dict, cache: Path, progress: bool) -> Path:
    """The run's sequence; a streamed run stopped before its render ended renders it first (from
    the spec it recorded; the radiance rendered so far comes from the cache)."""
    path = Path(info["sequence"])
    if (path / "manifest.json").exists() or not info.get("scenario_spec"):
        return path
    sc = render_job.scenario_of(render_job.validate_spec(info["scenario_spec"]), cache)
    return render_job.render(sc, cache, None, progress=progress).path


def resume_entry(run_root: Path, cache: Path, *, progress: bool = True) -> Result:
    """Continue a killed run from its last checkpoint (same variant, same sequence, same calibration)."""
    import yaml

    from algorithms.config import VariantSpec
    from harness.calibration import CalibrationWorkload
    from harness.core.errors import UsageError
    from harness.core.rundir import CONFIG, read_run_info
    from harness.core.seqlayout import SequenceReader
    from harness.runner import copy_model, run_sequence, score_run

    root = Path(run_root)
    info = read_run_info(root)
    cfg = yaml.safe_load((root / CONFIG).read_text())
    if isinstance(cfg, dict) and cfg.get("estimator"):
        raise UsageError(f"{root}: a run of an external estimator cannot be resumed (its state is its own)")
    seq_path = _finished_sequence(info, cache, progress)
    if info.get("scenario_spec") and info.get("inputs", {}).get("manifest.json") is None:
        _record_sequence(root, seq_path)
    seq = SequenceReader(seq_path)
    try:
        variant = VariantSpec.model_validate(cfg["variant"])
    except (ValidationError, KeyError, TypeError):
        raise UsageError(f"{root / CONFIG}: not a run config this version can resume") from None
    model = render_job.build_model(render_job.validate_spec(seq.manifest["spec"]), cache)
    from harness.faults import FaultInjection

    faults = FaultInjection.model_validate(cfg.get("fault_injection") or {})
    pipeline = with_faults(build_pipeline(variant, model, seq.rig, cache), faults)
    cal = info.get("calibration")
    calibration = CalibrationWorkload(seed=cal["seed"], repeats=cal["repeats"]) if cal else None
    t0 = time.perf_counter()
    run_sequence(seq.root, pipeline, root, cfg, progress, info.get("frame_list"), calibration, resume=True)
    dt = time.perf_counter() - t0
    copy_model(root, seq)
    frames, bands = score_run(root)
    return Result(RunPaths(root), None, frames, bands, dt)
