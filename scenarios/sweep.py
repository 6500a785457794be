"""Monte-Carlo sweep specs and their sample plan (``scenarios/sweeps/*.yaml``).

A sweep is base scenario(s) x variant(s) x dispersions. A dispersion names a scenario field by its
dotted path (``lighting.sun_phase_deg``, ``target.mockup``) and a distribution. The design draws N
points of the unit hypercube by Latin hypercube or scrambled Sobol (``scipy.stats.qmc``), or takes
the full factorial of listed values; each point is mapped through the distributions' inverse CDFs.
Every sample gets its own scenario seed from ``numpy.random.SeedSequence(seed).spawn``. A sample
whose scenario fails validation is kept in the plan as ``invalid`` with the reason.
"""

from __future__ import annotations

import itertools
import json
import re
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from harness.core.fileio import SAFE_NAME, SAFE_NAME_MAX, YamlError, load_yaml_file
from harness.core.provenance import content_hash
from scenarios.library import SpecError, deep_merge, format_errors, load_spec
from scenarios.spec import ScenarioSpec

SWEEP_PLAN_VERSION = 1


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class _Bounded(_Strict):
    low: float
    high: float

    @model_validator(mode="after")
    def _order(self):
        if not self.high > self.low:
            raise ValueError("high must exceed low")
        return self


class Uniform(_Bounded):
    kind: Literal["uniform"] = "uniform"

    def ppf(self, u: np.ndarray) -> list:
        return (self.low + u * (self.high - self.low)).tolist()


class Normal(_Strict):
    kind: Literal["normal"] = "normal"
    mean: float
    std: float = Field(gt=0)

    def ppf(self, u: np.ndarray) -> list:
        from scipy.stats import norm

        return norm.ppf(np.clip(u, 1e-12, 1 - 1e-12), self.mean, self.std).tolist()


class TruncNormal(_Bounded):
    kind: Literal["truncnormal"] = "truncnormal"
    mean: float
    std: float = Field(gt=0)

    def ppf(self, u: np.ndarray) -> list:
        from scipy.stats import truncnorm

        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return truncnorm.ppf(u, a, b, loc=self.mean, scale=self.std).tolist()


class Choice(_Strict):
    """One of ``values`` with equal probability (names such as mockups or approach axes)."""

    kind: Literal["choice"] = "choice"
    values: list[Any] = Field(min_length=1)

    def ppf(self, u: np.ndarray) -> list:
        k = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
        return [self.values[i] for i in k]


class Values(_Strict):
    """A fixed list: every value once in a factorial design, cycled in a sampled one."""

    kind: Literal["values"] = "values"
    values: list[Any] = Field(min_length=1)

    def ppf(self, u: np.ndarray) -> list:
        return Choice(values=self.values).ppf(u)


Distribution = Annotated[Uniform | Normal | TruncNormal | Choice | Values, Field(discriminator="kind")]


INDEX = re.compile(r"^(?P<field>[^\[\]]+)\[(?P<index>[0-9]+)\]$")


class Dispersion(_Strict):
    path: str = Field(description="dotted scenario field, e.g. lighting.sun_phase_deg; attitude.omega_dps[2]")
    dist: Distribution

    @field_validator("path")
    @classmethod
    def _known(cls, v: str) -> str:
        m = INDEX.match(v)
        if not field_exists(ScenarioSpec, (m["field"] if m else v).split(".")):
            raise ValueError(f"no scenario field '{v}'")
        return v


class SweepSpec(_Strict):
    """A sweep: every scenario x every variant x ``samples`` dispersed samples (or the factorial)."""

    name: str = Field(pattern=SAFE_NAME, max_length=SAFE_NAME_MAX)
    description: str = ""
    scenarios: list[str] = Field(min_length=1)
    variants: list[str] = Field(default_factory=lambda: ["default"], min_length=1)
    overrides: dict[str, Any] = Field(default_factory=dict, description="applied to every sample first")
    dispersions: list[Dispersion] = Field(default_factory=list)
    design: Literal["lhs", "sobol", "saltelli", "factorial"] = "lhs"
    samples: int = Field(
        1, ge=1, le=100_000, description="per scenario and variant (lhs, sobol); saltelli: N base samples, N*(d+2) rows"
    )
    seed: int = Field(0, ge=0, lt=2**63)

    @model_validator(mode="after")
    def _factorial(self) -> SweepSpec:
        if self.design == "factorial":
            bad = [d.path for d in self.dispersions if not isinstance(d.dist, Values | Choice)]
            if bad:
                raise ValueError(f"a factorial design needs 'values' or 'choice' dispersions (not {', '.join(bad)})")
        return self


def field_exists(model: type[BaseModel], parts: list[str]) -> bool:
    """Whether a dotted path names a field of the spec (any member of a union counts)."""
    if not parts:
        return True
    if parts[0] == "params" and model.__name__ == "TargetSpec":
        return len(parts) == 2  # mockup parameters: checked when the mockup is built
    info = model.model_fields.get(parts[0])
    if info is None:
        return False
    if len(parts) == 1:
        return True
    return any(field_exists(m, parts[1:]) for m in _models_in(info.annotation))


def _models_in(annotation) -> list[type[BaseModel]]:
    from typing import get_args

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in get_args(annotation) for m in _models_in(a)]


def load_sweep(path) -> SweepSpec:
    """A sweep spec from YAML; SpecError (one line per problem) when it is not valid."""
    try:
        data = load_yaml_file(path)
    except (YamlError, OSError) as e:
        raise SpecError([f"sweep: {e}"]) from None
    if not isinstance(data, dict):
        raise SpecError([f"sweep: {path} must hold a mapping of fields"])
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as e:
        raise SpecError([f"sweep.{line}" for line in format_errors(e)]) from None


def saltelli_problem(spec: SweepSpec) -> dict:
    """SALib's problem of a sweep: one unit interval per dispersion (mapped by its inverse CDF);
    ``metrics.sensitivity.saltelli_problem`` makes the same from the names (scoring does not import
    scenarios)."""
    names = [d.path for d in spec.dispersions]
    return {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}


def unit_points(spec: SweepSpec, n: int, rng: np.random.Generator) -> np.ndarray:
    """(rows, d) points of [0, 1)^d by the spec's design: n rows for lhs and sobol; for saltelli
    the n * (d + 2) rows of SALib's Saltelli design without second-order terms, in its order."""
    from scipy.stats import qmc

    d = len(spec.dispersions)
    if d == 0:
        return np.zeros((n, 0))
    if spec.design == "saltelli":
        from SALib.sample import sobol as saltelli

        seed = int(rng.integers(0, 2**31))
        return saltelli.sample(saltelli_problem(spec), n, calc_second_order=False, seed=seed)
    if spec.design == "sobol":
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # balance properties need n = 2^m; any n is allowed
            return qmc.Sobol(d, scramble=True, seed=rng).random(n)
    return qmc.LatinHypercube(d, seed=rng).random(n)


def _set_path(over: dict, path: str, value, base: dict) -> dict:
    """``over`` with the field at ``path`` set; ``field[k]`` sets element k of a vector field, the
    other elements taken from ``over`` or else from the resolved ``base`` scenario."""
    m = INDEX.match(path)
    if m is None:
        return deep_merge(over, _nested(path, value))
    parts = m["field"].split(".")
    current = _get(over, parts)
    vec = list(current if current is not None else _get(base, parts))
    vec[int(m["index"])] = value
    return deep_merge(over, _nested(m["field"], vec))


def _check_indices(paths: list[str], bases: dict[str, dict]) -> None:
    """An indexed path must name an element of a vector field (SpecError otherwise)."""
    for p in paths:
        m = INDEX.match(p)
        for scenario, base in bases.items() if m else ():
            vec = _get(base, m["field"].split("."))
            if not isinstance(vec, list) or int(m["index"]) >= len(vec):
                n = f"has {len(vec)} elements" if isinstance(vec, list) else "is not a vector"
                raise SpecError([f"sweep.dispersions: {p}: no such element ({m['field']} of {scenario} {n})"])


def _get(d: dict, parts: list[str]):
    for k in parts:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _nested(path: str, value) -> dict:
    out: dict = {}
    node = out
    parts = path.split(".")
    for k in parts[:-1]:
        node = node.setdefault(k, {})
    node[parts[-1]] = value
    return out


def plan(spec: SweepSpec, validate=load_spec):
    """The sample table: one row per (scenario, variant, sample) with its id, seed, dispersed values
    (one column per path), ``status`` (valid or invalid) and ``reason``. Nothing is rendered.
    ``validate(scenario, overrides)`` raises SpecError for an invalid sample (the command line
    passes one that also checks the geometry against the mockup)."""
    import pandas as pd

    paths = [d.path for d in spec.dispersions]
    if spec.design == "factorial":
        combos = list(itertools.product(*[d.dist.values for d in spec.dispersions]))
        values = [list(c) for c in combos]
    else:
        u = unit_points(spec, spec.samples, np.random.default_rng(spec.seed))
        cols = [d.dist.ppf(u[:, j]) for j, d in enumerate(spec.dispersions)]
        values = [[c[i] for c in cols] for i in range(len(u))]
    blocks = [(s, v) for s in spec.scenarios for v in spec.variants]
    indexed = any(INDEX.match(p) for p in paths)
    bases = {s: load_spec(s, dict(spec.overrides)).model_dump(mode="json") if indexed else {} for s in spec.scenarios}
    _check_indices(paths, bases)
    children = np.random.SeedSequence(spec.seed).spawn(len(blocks) * len(values))
    rows = []
    for b, (scenario, variant) in enumerate(blocks):
        for i, vals in enumerate(values):
            seed = int(children[b * len(values) + i].generate_state(1, np.uint64)[0] % 2**63)
            over = deep_merge(dict(spec.overrides), {"seed": seed})
            for p, v in zip(paths, vals, strict=True):
                over = _set_path(over, p, v, bases[scenario])
            row = {"scenario": scenario, "variant": variant, "index": i, "seed": seed}
            row |= dict(zip(paths, vals, strict=True))
            row["sample_id"] = content_hash({"scenario": scenario, "variant": variant, "overrides": over})
            row["overrides"] = json.dumps(over, sort_keys=True)
            try:
                validate(scenario, over)
                row |= {"status": "valid", "reason": ""}
            except SpecError as e:
                row |= {"status": "invalid", "reason": "; ".join(e.problems)}
            rows.append(row)
    cols = ["sample_id", "scenario", "variant", "index", "seed", *paths, "status", "reason", "overrides"]
    return pd.DataFrame(rows, columns=cols)
