"""The committed ``results/metrics.json`` is what a fresh ``forcetrack reproduce`` computes."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from train.reproduce import ReproduceConfig, reproduce

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_committed_metrics_match_a_fresh_reproduction(tmp_path):
    reproduce(ReproduceConfig(out=tmp_path, figures=False))
    for name in ("metrics.json", "metrics.md"):
        fresh = (tmp_path / name).read_text()
        committed = (ROOT / "results" / name).read_text()
        # Text equality: the JSON of the same floats is the same text, NaN included.
        assert fresh == committed, f"results/{name} is stale: run `make reproduce OUT=results`"
    assert json.loads((tmp_path / "metrics.json").read_text()).keys() == {"case1", "case2"}


def test_no_committed_file_is_ignored_by_git():
    """A committed file that .gitignore also matches (results/metrics.* once) is a trap: edits of
    it are easy to miss and a fresh copy of the ignore rules would drop it."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--ignored", "--exclude-standard"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    assert listed == []
