"""The layers ``envs`` ← ``policies`` ← ``train``: no import runs back up, lazy ones included."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"envs": {"policies", "train"}, "policies": {"train"}}


def _layer(module: str) -> str:
    """The layer a dotted module name belongs to: ``forcetrack.policies.x`` -> ``policies``;
    any other module -> its top-level package (the old bare ``envs`` included)."""
    parts = module.split(".")
    return parts[1] if parts[0] == "forcetrack" and len(parts) > 1 else parts[0]


def _imported_packages(path: Path) -> set[tuple[str, int]]:
    """Layers (or other top-level packages) imported anywhere in a module (inside functions
    too), with lines; ``from forcetrack import train`` counts as ``train``."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {(_layer(alias.name), node.lineno) for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "forcetrack":
                found |= {(alias.name, node.lineno) for alias in node.names}
            else:
                found.add((_layer(node.module), node.lineno))
    return found


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_no_upward_import(layer):
    offences = [
        f"{path.relative_to(ROOT)}:{line} imports {package}"
        for path in sorted((ROOT / layer).rglob("*.py"))
        for package, line in _imported_packages(path)
        if package in FORBIDDEN[layer]
    ]
    assert not offences, "\n".join(offences)


def test_the_check_catches_an_upward_import(tmp_path):
    module = tmp_path / "bad.py"
    module.write_text(
        "def f():\n    from forcetrack.train.metrics import failed\n    return failed\n"
        "from forcetrack import train\n"
    )
    assert {("train", 2), ("train", 4)} <= _imported_packages(module)


SOURCES = ("envs", "policies", "train", "tests", "bench", "docs")


def test_nothing_imports_the_old_bare_packages():
    """The packages install as ``forcetrack.envs``, ``forcetrack.policies``, ``forcetrack.train``:
    a bare ``import envs`` would work from a checkout (its root on ``sys.path``) and fail from a
    wheel, or load a user's own ``envs``."""
    offences = [
        f"{path.relative_to(ROOT)}:{line} imports {package}"
        for folder in SOURCES
        for path in sorted((ROOT / folder).rglob("*.py"))
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path)))
        if isinstance(node, (ast.Import, ast.ImportFrom))
        for package, line in _bare_imports(node)
    ]
    assert not offences, "\n".join(offences)


def _bare_imports(node: ast.Import | ast.ImportFrom) -> list[tuple[str, int]]:
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        names = [node.module] if node.module and node.level == 0 else []
    return [(n, node.lineno) for n in names if n.split(".")[0] in PACKAGES]


PACKAGES = ("envs", "policies", "train")


def _module_name(path: Path) -> str:
    parts = ["forcetrack", *path.relative_to(ROOT).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _project_imports(path: Path, modules: set[str]) -> set[str]:
    """The project modules a module imports anywhere (``from pkg import submodule`` counts as
    the submodule, not the package's ``__init__``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            submodules = {f"{node.module}.{alias.name}" for alias in node.names}
            found |= (submodules & modules) or {node.module}
    return found & modules


def _import_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the import graph as a path of modules, or None (depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        path.append(module)
        for dep in sorted(graph[module]):
            if state.get(dep) == 1:
                return [*path[path.index(dep) :], dep]
            if dep not in state and (cycle := visit(dep)):
                return cycle
        path.pop()
        state[module] = 2
        return None

    for module in sorted(graph):
        if module not in state and (cycle := visit(module)):
            return cycle
    return None


def _import_graph() -> dict[str, set[str]]:
    paths = {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}
    return {m: _project_imports(p, set(paths)) - {m} for m, p in paths.items()}


def test_no_import_cycle():
    """No module imports itself back through others, lazy imports included (the evaluate ↔
    sweep circle over TRIAL_ENV was the last one)."""
    cycle = _import_cycle(_import_graph())
    assert cycle is None, " -> ".join(cycle)


def test_the_cycle_check_finds_a_cycle():
    assert _import_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
