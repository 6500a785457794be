"""Files proxbench writes: atomic writes, file records (size + sha256), content hashes of tables,
a YAML loader that rejects duplicate keys, and strict (finite-only) JSON.

Standard library and numpy at import; pandas only inside the functions that take a DataFrame.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

_UMASK: int | None = None


class DamagedFileError(ValueError):
    """A file proxbench wrote that no longer matches its record (size, sha256, or unreadable)."""

    def __init__(self, path: Path | str, why: str):
        self.path = Path(path)
        self.why = why
        super().__init__(f"{path}: {why}")


def _file_mode() -> int:
    """0666 minus the process umask (what ``open()`` would give; mkstemp alone gives 0600)."""
    global _UMASK
    if _UMASK is None:
        _UMASK = os.umask(0)
        os.umask(_UMASK)
    return 0o666 & ~_UMASK


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file in the same folder, then rename over ``path`` (mode from umask)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def strict_json(obj: object) -> str:
    """Indented, sorted JSON; NaN or infinity anywhere raises ValueError (they are not JSON)."""
    return json.dumps(obj, indent=2, sort_keys=True, allow_nan=False, default=_jsonable) + "\n"


def atomic_write_json(path: Path, obj: object) -> None:
    atomic_write_bytes(path, strict_json(obj).encode())


def _jsonable(o: object) -> object:
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(type(o).__name__)


def atomic_write_parquet(path: Path, df: Any) -> None:
    """A DataFrame to Parquet via a temporary file and a rename."""
    import io

    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    atomic_write_bytes(path, buf.getvalue())


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def file_record(path: Path) -> dict[str, Any]:
    """``{"bytes": size, "sha256": hex}`` of one file."""
    return {"bytes": Path(path).stat().st_size, "sha256": file_sha256(path)}


def record_files(root: Path, exclude: tuple[str, ...] = ()) -> dict[str, dict[str, Any]]:
    """Records of every file under ``root`` (relative POSIX paths), hidden temporaries excluded."""
    root = Path(root)
    paths = [p for p in sorted(root.rglob("*")) if p.is_file() and not p.name.startswith(".")]
    paths = [p for p in paths if p.relative_to(root).as_posix() not in exclude]
    sizes = [p.stat().st_size for p in paths]
    digests = sha256_files(paths)
    return {
        p.relative_to(root).as_posix(): {"bytes": n, "sha256": d} for p, n, d in zip(paths, sizes, digests, strict=True)
    }


HASH_THREADS = 4  # hashlib releases the GIL on large buffers: files are hashed side by side


def sha256_files(paths: list[Path]) -> list[str]:
    """``[file_sha256(p) for p in paths]``, on up to ``HASH_THREADS`` threads (one per core)."""
    from concurrent.futures import ThreadPoolExecutor

    workers = min(HASH_THREADS, os.cpu_count() or 1, len(paths))
    if workers <= 1:
        return [file_sha256(p) for p in paths]
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(file_sha256, paths))


def check_sizes(root: Path, records: dict[str, dict[str, Any]]) -> None:
    """Every recorded file exists with its recorded size (cheap: one stat each)."""
    for rel, rec in records.items():
        p = Path(root) / rel
        try:
            size = p.stat().st_size
        except OSError:
            raise DamagedFileError(p, "missing") from None
        if size != rec["bytes"]:
            raise DamagedFileError(p, f"{size} bytes, the manifest records {rec['bytes']}")


def check_hashes(root: Path, records: dict[str, dict[str, Any]]) -> None:
    """Every recorded file has its recorded size and sha256 (the first bad file in record order is
    the one named)."""
    check_sizes(root, records)
    rels = list(records)
    for rel, digest in zip(rels, sha256_files([Path(root) / rel for rel in rels]), strict=True):
        if digest != records[rel]["sha256"]:
            raise DamagedFileError(Path(root) / rel, "sha256 differs from the manifest")


def check_bytes(path: Path, data: bytes, rec: dict[str, Any] | None) -> None:
    """Bytes just read from ``path`` against its record (no-op when there is none)."""
    if rec is None:
        return
    if len(data) != rec["bytes"] or sha256_bytes(data) != rec["sha256"]:
        raise DamagedFileError(path, "contents differ from the manifest (size or sha256)")


def foreign_files(root: Path, records: dict[str, Any], own: tuple[str, ...] = ()) -> list[str]:
    """Files under ``root`` that proxbench did not record (a user's), hidden temporaries aside."""
    known = set(records) | set(own)
    out = []
    for p in sorted(Path(root).rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_file() and rel not in known and not p.name.startswith("."):
            out.append(rel)
    return out


def table_hash(df: Any) -> str:
    """sha256 of a table's values in a canonical form (column names, then each column's values as
    JSON), so that rewriting the same table with another Parquet writer keeps its hash."""
    import numpy as np

    h = hashlib.sha256()
    for col in df.columns:
        h.update(json.dumps(str(col)).encode())
        vals = [v.tolist() if isinstance(v, np.ndarray) else v for v in df[col].tolist()]
        h.update(json.dumps(vals, default=_jsonable, separators=(",", ":")).encode())
    return h.hexdigest()


TRUTH_DIGEST = "truth"  # the scorecard input that says which truth a run was scored on (truth_digest)
TRUTH_DECIMALS = 6  # truth_digest rounds to 1 um, 1 urad, 1 us: far above the last bits of a 20 m range


def truth_digest(df: Any, decimals: int = TRUTH_DECIMALS) -> str:
    """``table_hash`` of a truth table with every float rounded to ``decimals`` decimal places (and
    -0.0 taken as 0.0).

    The truth is computed from the scenario on the machine that renders it, and numpy's SIMD
    paths for sin, cos and friends differ between CPUs in the last bits (an AMD EPYC with AVX2
    against the Intel Xeon that made the CI baseline: every ci-suite truth.parquet hash differed,
    the same code, and the gate ranked nothing). Runs are ranked against each other when their truths agree to
    this digest; a changed trajectory or truth formula still changes it."""
    import numpy as np

    def rounded(v: Any) -> Any:
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if isinstance(v, list | tuple):
            return [rounded(x) for x in v]
        if isinstance(v, float | np.floating):
            return round(float(v), decimals) + 0.0
        return v

    return table_hash(df.apply(lambda col: col.map(rounded)) if len(df) else df)


def same_truth(a: dict, b: dict) -> bool:
    """Two runs' scorecard inputs were scored on the same truth: by ``truth_digest`` where both
    record it, else by the truth table's exact hash (cards written before the digest)."""
    if TRUTH_DIGEST in a and TRUTH_DIGEST in b:
        return a[TRUTH_DIGEST] == b[TRUTH_DIGEST]
    return a.get("truth.parquet") == b.get("truth.parquet")


def parquet_hash(path: Path) -> str:
    import pandas as pd

    return table_hash(pd.read_parquet(path))


class _UniqueKeyLoader:
    """Built lazily: a yaml SafeLoader whose mappings reject a repeated key."""

    cls = None

    @classmethod
    def get(cls):
        if cls.cls is None:
            import yaml

            class Loader(yaml.SafeLoader):
                pass

            def construct_mapping(loader, node, deep=False):
                seen = set()
                for key_node, _ in node.value:
                    key = loader.construct_object(key_node, deep=deep)
                    try:
                        if key in seen:
                            raise yaml.constructor.ConstructorError(
                                None, None, f"duplicate key '{key}'", key_node.start_mark
                            )
                        seen.add(key)
                    except TypeError:  # an unhashable key (a YAML list): left to the safe loader
                        pass
                return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)

            Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, construct_mapping)
            cls.cls = Loader
        return cls.cls


class YamlError(ValueError):
    """A YAML file that cannot be read: not text, a syntax error, or a duplicate key (one line)."""


def load_yaml_file(path: Path) -> Any:
    """Parse a YAML file strictly: UTF-8 text, no duplicate keys. Raises YamlError with one line."""
    import yaml

    try:
        text = Path(path).read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise YamlError(f"{path} is not UTF-8 text") from None
    if "\x00" in text:
        raise YamlError(f"{path} is not text (it holds NUL bytes)")
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader.get())
    except yaml.YAMLError as e:
        problem, mark = getattr(e, "problem", None), getattr(e, "problem_mark", None)
        if problem:
            why = problem + (f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "")
        else:
            why = " ".join(str(e).split())
        raise YamlError(f"{path} is not valid YAML ({why[:200]})") from None
    except RecursionError:
        raise YamlError(f"{path} is nested too deeply") from None


SAFE_NAME = r"^[A-Za-z0-9][A-Za-z0-9._+-]*$"
SAFE_NAME_MAX = 100


def check_safe_name(name: str, what: str) -> str:
    """A name that becomes one path component: letters, digits, ``. _ + -``, not starting with a
    dot (so no ``/``, no ``..``, nothing hidden). Raises ValueError naming ``what``."""
    import re

    if not isinstance(name, str) or len(name) > SAFE_NAME_MAX or not re.match(SAFE_NAME, name):
        raise ValueError(
            f"{what}: {name!r} cannot be a folder name (letters, digits and . _ + - only, "
            f"not starting with a dot, at most {SAFE_NAME_MAX} characters)"
        )
    return name


def read_parquet(path: Path) -> Any:
    """A Parquet table; DamagedFileError (naming the file) when it is missing or unreadable."""
    import pandas as pd

    try:
        return pd.read_parquet(path)
    except FileNotFoundError:
        raise DamagedFileError(path, "missing") from None
    except Exception as e:  # pyarrow raises several kinds (ArrowInvalid, OSError, ...) for a bad file
        raise DamagedFileError(path, f"not a readable Parquet table ({type(e).__name__})") from None
