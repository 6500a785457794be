"""Named scenarios (``scenarios/library/*.yaml``), loading with overrides, readable errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from harness.core.errors import UsageError
from harness.core.fileio import YamlError, load_yaml_file
from scenarios.spec import ScenarioSpec

LIBRARY_DIR = Path(__file__).parent / "library"
UNION_TAGS = {"approach", "fly_around", "hold", "cw_drift"}


class SpecError(UsageError):
    """Bad input with one or more named problems (a spec, a variant, a suite, an option):
    ``problems`` holds one 'field: problem' line each. The one user-error type of proxbench, beside
    its one-line form ``UsageError``."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("; ".join(problems))


def library_names() -> list[str]:
    return sorted(p.stem for p in LIBRARY_DIR.glob("*.yaml"))


def resolve_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists() or "/" in name_or_path:
        if not p.is_file():
            raise SpecError([f"scenario: no such file {p}"])
        return p
    lib = LIBRARY_DIR / f"{name_or_path}.yaml"
    if not lib.is_file():
        raise SpecError([f"scenario: unknown scenario '{name_or_path}' (known: {', '.join(library_names())})"])
    return lib


def read_yaml(path: Path, what: str = "scenario") -> dict[str, Any]:
    """A YAML mapping from a file (UTF-8, no duplicate keys); SpecError naming ``what`` otherwise."""
    try:
        data = load_yaml_file(path)
    except YamlError as e:
        raise SpecError([f"{what}: {e}"]) from None
    except OSError as e:
        raise SpecError([f"{what}: cannot read {path} ({e.strerror or e})"]) from None
    if not isinstance(data, dict):
        raise SpecError([f"{what}: {path} must hold a mapping of fields (got {type(data).__name__})"])
    return data


def deep_merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_spec(name_or_path: str, overrides: dict[str, Any] | None = None) -> ScenarioSpec:
    """Load a library scenario or YAML file, apply nested overrides, validate."""
    data = read_yaml(resolve_path(name_or_path))
    data.setdefault("name", Path(name_or_path).stem)
    return validate(deep_merge(data, overrides or {}))


def validate(data: dict[str, Any]) -> ScenarioSpec:
    try:
        return ScenarioSpec.model_validate(data)
    except ValidationError as e:
        raise SpecError(format_errors(e)) from None


def format_errors(e: ValidationError) -> list[str]:
    """One 'field.path: problem' line per pydantic error (discriminator tags dropped)."""
    lines = []
    for err in e.errors(include_url=False):
        loc = [str(x) for x in err["loc"] if str(x) not in UNION_TAGS and not str(x).startswith("function-")]
        field = ".".join(loc) or "scenario"
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        elif err["type"] == "missing":
            msg = "required field is missing"
        else:
            msg = err["msg"].removeprefix("Value error, ")
            if "input" in err and not isinstance(err["input"], dict | list):
                msg += f" (got {err['input']!r})"
        lines.append(f"{field}: {msg}")
    return lines
