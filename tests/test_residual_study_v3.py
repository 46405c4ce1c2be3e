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
