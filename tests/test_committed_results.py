"""The committed ``results/metrics.json`` is what a fresh ``forcetrack reproduce`` computes."""

from __future__ import annotations

import json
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
