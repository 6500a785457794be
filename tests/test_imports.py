"""The layering of ARCHITECTURE section 2, checked on the source."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROJECT = {"harness", "renderers", "scenarios", "algorithms", "metrics", "results"}
ALLOWED = {
    "harness/core": {"harness.core"},
    "algorithms": {"harness.core", "algorithms"},
    "scenarios": {"harness.core", "scenarios"},
    "metrics": {"harness.core", "metrics"},
    "renderers": {"harness.core", "scenarios", "renderers"},
    "results": {"harness.core", "metrics", "results"},
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return {m for m in out if m.split(".")[0] in PROJECT}


def _allowed(module: str, allowed: set[str]) -> bool:
    return any(module == a or module.startswith(a + ".") for a in allowed)


def test_layering():
    bad = []
    for folder, allowed in ALLOWED.items():
        for path in (ROOT / folder).rglob("*.py"):
            bad += [f"{path.relative_to(ROOT)} imports {m}" for m in _imports(path) if not _allowed(m, allowed)]
    assert not bad, "\n".join(bad)


def test_core_import_stays_light():
    code = (
        "import sys, harness.core, harness.core.se3, harness.core.geometry, harness.core.conventions;"
        "heavy = {'mitsuba', 'drjit', 'pydantic', 'cv2', 'trimesh', 'pandas', 'scipy'} & set(sys.modules);"
        "print(sorted(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_cli_import_does_not_load_mitsuba():
    code = "import sys, harness.cli, renderers.mitsuba; print('drjit' in sys.modules or 'mitsuba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"
