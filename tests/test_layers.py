"""The layers ``envs`` ← ``policies`` ← ``train``: no import runs back up, lazy ones included."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"envs": {"policies", "train"}, "policies": {"train"}}


def _imported_packages(path: Path) -> set[tuple[str, int]]:
    """Top-level packages imported anywhere in a module (inside functions too), with lines."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {(alias.name.split(".")[0], node.lineno) for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add((node.module.split(".")[0], node.lineno))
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
    module.write_text("def f():\n    from train.metrics import failed\n    return failed\n")
    assert ("train", 2) in _imported_packages(module)
