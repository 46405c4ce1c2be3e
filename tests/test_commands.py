"""The documented commands as a user meets them: every ``python -m forcetrack.train.X`` answers
``--help``, and a job writing into a checkout's ``results/`` leaves ``git status`` clean."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _runnable_modules() -> list[str]:
    """Every module (or package with a ``__main__``) of ``train/`` that ``python -m`` runs."""
    names = []
    for path in sorted((ROOT / "train").rglob("*.py")):
        text = path.read_text()
        if path.name == "__main__.py":
            names.append(".".join(["forcetrack", *path.parent.relative_to(ROOT).parts]))
        elif 'if __name__ == "__main__":' in text:
            names.append(".".join(["forcetrack", *path.relative_to(ROOT).with_suffix("").parts]))
    return names


def test_the_runnable_modules_are_found():
    modules = _runnable_modules()
    assert {"forcetrack.train.dynamic_report", "forcetrack.train.study"} <= set(modules)
    assert len(modules) >= 12


@pytest.mark.parametrize("module", _runnable_modules())
def test_every_python_m_entry_answers_help(module):
    result = subprocess.run(
        [sys.executable, "-m", module, "--help"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.startswith("usage: ")


def _git(cwd: Path, *args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=cwd, capture_output=True, text=True, check=True, timeout=60
    ).stdout


def test_a_job_writing_into_results_leaves_git_status_clean(tmp_path, monkeypatch):
    if shutil.which("git") is None:
        pytest.skip("needs git")
    from forcetrack.train.evaluate import main

    shutil.copy(ROOT / ".gitignore", tmp_path / ".gitignore")
    env = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t"}  # fmt: skip
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    monkeypatch.chdir(tmp_path)
    _git(tmp_path, "init", "-q")
    command = ["--suite", "tiny", "--seeds", "1", "--policy", "annpftic", "--out", "results/eval"]
    assert main(command) == 0  # the committed evaluation's form of the command
    assert (tmp_path / "results" / "eval" / ".forcetrack-outputs.json").is_file()
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-q", "-m", "the committed results")
    assert main(command) == 0  # the same command again: the same files, bit for bit
    assert _git(tmp_path, "status", "--porcelain", "--untracked-files=all") == ""
