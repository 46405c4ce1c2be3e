"""The README's Python examples run, and print exactly what the README shows under them."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# A ```python block directly followed by a plain ``` block: the code and its printed output.
EXAMPLE = re.compile(r"```python\n(.*?)```\s*\n```\n(.*?)```", re.DOTALL)


def examples() -> list[tuple[str, str]]:
    return EXAMPLE.findall((ROOT / "README.md").read_text())


def test_the_readme_has_its_examples():
    assert len(examples()) >= 2


@pytest.mark.slow
@pytest.mark.parametrize(("code", "expected"), examples(), ids=lambda v: v.split("\n")[0][:30])
def test_readme_example_prints_what_the_readme_says(code, expected):
    if "stable_baselines3" in code:
        pytest.importorskip("stable_baselines3")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_WAIT_POLICY": "PASSIVE"}
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout == expected
