"""``train.study.report``: the statistics over seeds and the checks made before the long
evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from forcetrack.train.splits import TEST_GROUPS
from forcetrack.train.study import report as study


def _runs(policy: str, rms: float, failed_scenario: str | None = None) -> list[dict]:
    runs = []
    for group in TEST_GROUPS.values():
        for scenario in group:
            bad = scenario.name == failed_scenario
            runs.append({
                "policy": policy, "scenario": scenario.name, "seed": 1000,
                "rms_force_error_N": 50.0 if bad else rms, "diverged": bad,
                "no_contact": False, "lost_contact": False, "torque_saturated": False,
            })  # fmt: skip
    return runs


def test_statistics_over_seeds_and_the_headline_ratio():
    agents = {s: f"agent{s}" for s in range(5)}
    runs = _runs("annpftic-tuned", 0.2)
    for s in agents:
        runs += _runs(f"agent{s}", 0.1 + 0.01 * s)
    summary = study.summarize_study(runs, {"residual": agents})
    grid = summary["agents"]["residual"]["grid"]
    assert grid["mean_over_seeds"] == pytest.approx(0.12)
    assert grid["std_over_seeds"] == pytest.approx(np.std([0.10, 0.11, 0.12, 0.13, 0.14], ddof=1))
    low, high = grid["ci95"]
    assert 0.10 <= low <= 0.12 <= high <= 0.14
    assert summary["headline_ratio_over_tuned"]["residual"] == pytest.approx(0.6)
    assert "**0.60**" in study.summary_markdown(summary, {"residual": 0})


def test_failures_are_counted_per_seed_and_group():
    bad = TEST_GROUPS["extrapolation"][0].name
    runs = _runs("a", 0.1, failed_scenario=bad) + _runs("b", 0.1)
    stats = study.agent_statistics(runs, {0: "a", 1: "b"})
    assert stats["extrapolation"]["failures_per_seed"] == [1, 0]
    assert stats["grid"]["failures_per_seed"] == [0, 0]


def test_release_goes_to_the_best_validation_seed(tmp_path):
    folders = {}
    for seed, (fails, rms) in enumerate([(1, 0.05), (0, 0.2), (0, 0.1)]):
        folder = tmp_path / f"seed_{seed}"
        folder.mkdir()
        (folder / "validation.json").write_text(
            json.dumps({"failures": fails, "mean_rms_force_error_N": rms})
        )
        (folder / "model.zip").write_bytes(b"zip")
        folders[seed] = folder
    assert study.seed_folders(tmp_path) == folders
    assert study.choose_release(folders) == 2  # no failure first, then the lowest error


def test_bad_arguments_are_refused_before_any_evaluation(tmp_path):
    with pytest.raises(SystemExit) as no_runs:
        study.main(["--runs", f"x={tmp_path}", "--out", str(tmp_path / "out")])
    assert no_runs.value.code == 2
    (tmp_path / "seed_0").mkdir()
    (tmp_path / "seed_0" / "validation.json").write_text("{}")
    (tmp_path / "seed_0" / "model.zip").write_bytes(b"zip")
    with pytest.raises(SystemExit) as bad_release:
        study.main(["--runs", f"x={tmp_path}", "--release", "y:somewhere"])
    assert bad_release.value.code == 2
    assert not (tmp_path / "out").exists()
