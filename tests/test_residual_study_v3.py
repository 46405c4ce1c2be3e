"""Study v3's job (``train.study.v3``): its episodes, its statistics and its committed result
(docs/study-v3.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from forcetrack.train.splits_v3 import TEST_V3, TEST_V3_SEED_BASE
from forcetrack.train.study import v3

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / "results" / "residual_study_v3"


def test_every_test_v3_episode_is_its_own_variation():
    runs = v3.test_v3_runs(5)
    assert len(runs) == 5 * len(TEST_V3) == 190
    assert {seed for *_, seed in runs} == {TEST_V3_SEED_BASE + k for k in range(5)}
    # Each (scenario, seed) draws its own initial joints: no two episodes share them.
    starts = {tuple(options["q0"]) for _, _, options, _ in runs}
    assert len(starts) == len(runs)


def test_compare_is_the_ratio_of_sums_with_the_best_scenarios_share():
    agent = {"a": 1.0, "b": 2.0, "c": 4.0}
    reference = {"a": 2.0, "b": 2.0, "c": 3.0}  # gains +1, 0, -1: the total gain is 0
    result = v3.compare(agent, reference, ["a", "b", "c"])
    assert result["ratio"] == pytest.approx(7.0 / 7.0)
    assert result["better_in"] == 1 and result["best_scenario"] == "a"
    assert np.isnan(result["best_scenario_share_of_gain"])  # no net gain to share
    result = v3.compare(agent, {"a": 3.0, "b": 2.5, "c": 4.0}, ["a", "b", "c"])
    assert result["ratio"] == pytest.approx(7.0 / 9.5)
    assert result["best_scenario_share_of_gain"] == pytest.approx(2.0 / 2.5)
    low, high = result["scenario_ci95"]
    assert low <= result["ratio"] <= high


def test_the_action_recorder_passes_actions_through_and_counts_the_edge():
    actions = np.array([[0.5, -1.0], [-0.2, 3.0], [0.995, 0.0]])
    recorder = v3.ActionRecorder(lambda features, rows: actions, 2)
    out = recorder(np.zeros((3, 4), dtype=np.float32), np.arange(3))
    assert out is actions
    assert recorder.decisions == 3
    assert recorder.at_edge.tolist() == [1, 2]  # 0.995 ≥ EDGE; −1 and 3 (clipped to 1)
    assert recorder.abs_sum == pytest.approx([1.695, 2.0])


def test_the_goal_verdict_needs_ratio_interval_and_no_failure():
    good = {"ratio": 0.7, "scenario_ci95": [0.6, 0.9], "failed_episodes": 0}
    assert v3.verdict(good, v3.GOAL) == "reached"
    assert v3.verdict({**good, "scenario_ci95": [0.6, 1.01]}, v3.GOAL) == "not reached"
    assert v3.verdict({**good, "failed_episodes": 1}, v3.GOAL) == "not reached"
    assert v3.verdict({**good, "ratio": 0.81}, v3.GOAL) == "not reached"


def test_the_committed_tables_follow_from_the_committed_runs():
    """summary.json and summary.md are what ``train.study.v3`` computes from its run files."""
    summary = json.loads((STUDY / "summary.json").read_text())
    test_rows = json.loads((STUDY / "test_runs.json").read_text())
    static_rows = json.loads((STUDY / "test_v2_runs.json").read_text())
    variants = v3.summarize_variants(test_rows, static_rows, v3.agent_specs(STUDY))
    assert json.loads(json.dumps(variants)) == summary["variants"]
    assert v3.summary_markdown(summary) == (STUDY / "summary.md").read_text()
    # Every agent seed and method scored every episode once.
    runs = v3.test_v3_runs(summary["episodes"])
    methods = {r["policy"] for r in test_rows}
    assert len(test_rows) == len(methods) * len(runs)
    assert len(methods) == 3 + sum(len(s) for s in v3.agent_specs(STUDY).values()) == 13


def test_the_committed_agent_rows_rescore_bit_for_bit():
    """Re-scoring the released seed and the reference on two committed test_v3 episodes gives
    the committed numbers exactly (the float64 pass: machine-independent)."""
    from forcetrack.train.agent_scoring import score_runs

    summary = json.loads((STUDY / "summary.json").read_text())
    rows = json.loads((STUDY / "test_runs.json").read_text())
    runs = {(name, seed): (kw, options, seed)
            for name, kw, options, seed in v3.test_v3_runs(summary["episodes"])}  # fmt: skip
    label = summary["released"]
    spec = str(STUDY / "seeds" / label / "model.zip")
    for policy, model in ((label, spec), (v3.REFERENCE, v3.REFERENCE)):
        mine = [r for r in rows if r["policy"] == policy]
        picked = [mine[0], max(mine, key=lambda r: r["rms_force_error_N"])]
        fresh = score_runs(model, [runs[(r["scenario"], r["seed"])] for r in picked])
        for committed, metrics in zip(picked, fresh, strict=True):
            assert metrics["rms_force_error_N"] == committed["rms_force_error_N"], policy


def test_the_released_dynamic_agent_is_the_chosen_seed_and_loads_through_the_registry():
    from forcetrack.policies.policy import ANNPFTICRobustDynamicConfig
    from forcetrack.train.registry import build_policy

    release = ROOT / "results" / "residual_dynamic"
    summary = json.loads((STUDY / "summary.json").read_text())
    chosen = STUDY / "seeds" / summary["released"]
    for name in ("model.zip", "vecnormalize.npz", "residual_config.json", "validation.json"):
        assert (release / name).read_bytes() == (chosen / name).read_bytes(), name
    policy = build_policy(str(release / "model.zip"))
    assert policy.core.controller.config == ANNPFTICRobustDynamicConfig()
    assert summary["released"].startswith(summary["variant"] + "/")
