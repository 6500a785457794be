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


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _imported_modules(path: Path, mods) -> set[str]:
    """Like ``_imports``, but ``from pkg import mod`` counts as importing ``pkg.mod``."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            subs = {f"{node.module}.{a.name}" for a in node.names} & set(mods)
            out |= subs or {node.module}
    return {m for m in out if m.split(".")[0] in PROJECT}


def _graph() -> dict[str, set[str]]:
    """Project module -> project modules it imports (top level or inside functions)."""
    mods = {_module_name(p): p for folder in PROJECT for p in (ROOT / folder).rglob("*.py")}
    graph = {}
    for name, path in mods.items():
        deps = set()
        for m in _imported_modules(path, mods):
            while m and m not in mods:
                m = m.rpartition(".")[0]
            if m and m != name:
                deps.add(m)
        graph[name] = deps
    return graph


def test_no_import_circle():
    """Issue 11: base imported components, which imported every component, which imported base."""
    graph = _graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                cycles.append(" -> ".join([*stack[stack.index(dep) :], dep]))
            elif dep not in state:
                visit(dep, [*stack, dep])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, "\n".join(cycles)


def test_scoring_and_results_never_import_renderers():
    """Loop 2 (harness.runner.score_run), metrics and results read sequences through harness.core."""
    graph = _graph()
    bad = [
        f"{m} imports {d}"
        for m, deps in graph.items()
        for d in deps
        if m.split(".")[0] in ("metrics", "results") and d.startswith("renderers")
    ]
    assert not bad, bad
