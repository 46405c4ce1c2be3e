"""One rule and one name per idea across the controllers, the residual policies and the tables."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.policies.reading import starts_episode
from forcetrack.train.locations import RESIDUAL_AGENT


def test_a_clock_that_does_not_advance_starts_an_episode():
    assert starts_episode(0.0, 0.0)  # an episode that ended at its first step, reset
    assert starts_episode(0.0, 3.2)  # an ordinary reset
    assert not starts_episode(0.002, 0.001)
    assert not starts_episode(0.0, -np.inf)  # nothing seen yet: the fresh flag decides
    rows = starts_episode(np.array([0.0, 0.002, 0.001]), np.array([0.0, 0.001, 0.001]))
    assert rows.tolist() == [True, False, True]


def _first_observation() -> np.ndarray:
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    obs, _ = env.reset(seed=0)
    return obs


def test_the_controller_and_both_residual_policies_restart_on_a_repeated_clock():
    from forcetrack.policies import ANNPFTICPolicy
    from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy

    obs = _first_observation()
    controller = ANNPFTICPolicy()
    controller.reset()
    first = controller.predict(obs)[0]
    assert np.array_equal(controller.predict(obs)[0], first)  # the same obs: a new episode

    agent = ResidualANNPFTICPolicy(RESIDUAL_AGENT)
    agent.reset()
    first = agent.predict(obs)[0]
    assert agent.core.steps == 1
    assert np.array_equal(agent.predict(obs)[0], first)
    assert agent.core.steps == 1  # restarted, not a second step

    batch = agent.batch()
    batch.reset(2)
    rows = np.stack([obs, obs])
    first = batch.predict(rows)[0]
    assert np.array_equal(batch.predict(rows)[0], first)
    assert batch.steps.tolist() == [1, 1]


def test_the_residual_agent_follows_the_reset_protocol():
    from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy

    agent = ResidualANNPFTICPolicy(RESIDUAL_AGENT)
    agent.reset()
    agent.reset(n_envs=None)
    agent.reset(1)
    with pytest.raises(ValueError, match=r"one observation at a time.*batch"):
        agent.reset(4)


def test_the_actor_layers_have_one_home():
    from forcetrack.policies.residual.algorithms import ALGORITHMS
    from forcetrack.policies.residual.forward import ACTOR_LAYERS, HIDDEN_ACTIVATION

    for name, entry in ALGORITHMS.items():
        if entry.recurrent:  # no float64 pass: an LSTM comes before the MLP
            assert name not in ACTOR_LAYERS and name not in HIDDEN_ACTIVATION
            continue
        assert ACTOR_LAYERS[name] == (f"{entry.hidden_layers}.", f"{entry.mean_layer}.")
        assert HIDDEN_ACTIVATION[name] == entry.hidden_activation


@pytest.mark.parametrize("folder", ["eval_wide", "eval_dynamic"])
def test_the_committed_tables_and_csvs_mark_the_privileged_oracle(folder):
    from pathlib import Path

    from forcetrack.train.registry import ORACLE

    results = Path(__file__).resolve().parent.parent / "results" / folder
    assert ORACLE in {r["policy"] for r in json.loads((results / "runs.json").read_text())}
    with open(results / "summary.csv") as handle:
        policies = {row["policy"] for row in csv.DictReader(handle)}
    assert f"{ORACLE} (privileged)" in policies and ORACLE not in policies
    for table in ("summary.md", *(["goal.md"] if folder == "eval_dynamic" else [])):
        lines = [line for line in (results / table).read_text().splitlines() if ORACLE in line]
        assert lines and all(f"{ORACLE} (privileged)" in line for line in lines), table


def test_the_summaries_mark_a_privileged_policy_everywhere(tmp_path):
    from forcetrack.train.eval_summary import markdown_summary, summarize, wall_overview
    from forcetrack.train.registry import ORACLE
    from forcetrack.train.scenarios import get_suite

    results = json.loads(
        (RESIDUAL_AGENT.parents[1] / "eval_wide" / "runs.json").read_text()
    )  # committed runs: no rollout needed
    runs = [r for r in results if r["policy"] in (ORACLE, "annpftic")]
    rows = summarize(runs)
    for text in (markdown_summary(rows), wall_overview(runs, get_suite("wide"))):
        marked = [line for line in text.splitlines() if ORACLE in line]
        assert marked and all("(privileged)" in line for line in marked)
        assert not [line for line in text.splitlines() if "| annpftic (privileged)" in line]


def test_the_residual_defaults_agree_between_the_env_the_policy_and_training():
    from forcetrack.policies.residual.controller import (
        AGENT_SCOPES,
        DEFAULT_AGENT_PERIOD,
        DEFAULT_END_ON_RELEASE,
        DEFAULT_SCOPE,
        ResidualController,
    )
    from forcetrack.policies.residual.env import ResidualEnvSettings
    from forcetrack.train.rl.config import EnvConfig

    env, train = ResidualEnvSettings(), EnvConfig()
    assert (env.agent_period, env.scope, env.end_on_release) == (
        DEFAULT_AGENT_PERIOD, DEFAULT_SCOPE, DEFAULT_END_ON_RELEASE
    )  # fmt: skip
    assert (train.agent_period, train.scope, train.end_on_release) == (
        env.agent_period, env.scope, env.end_on_release
    )  # fmt: skip
    assert ResidualController().scope == DEFAULT_SCOPE
    released = json.loads((RESIDUAL_AGENT.parent / "residual_config.json").read_text())
    assert released["scope"] == DEFAULT_SCOPE and DEFAULT_SCOPE in AGENT_SCOPES


@pytest.mark.parametrize(
    ("folder", "suite"),
    [("eval", "default"), ("eval_wide", "wide"), ("eval_dynamic", "dynamic"),
     ("eval_panda", "panda"), ("eval_panda_test", "panda-test")],
)  # fmt: skip
def test_the_committed_summaries_are_what_evaluate_writes_from_their_runs(folder, suite, tmp_path):
    """An evaluation folder's summary.md and summary.csv are exactly what ``forcetrack
    evaluate`` writes from its committed runs.json today (a label or format change in the
    code must come with the folder rewritten by its command)."""
    from pathlib import Path

    from forcetrack.train.eval_summary import write_outputs
    from forcetrack.train.scenarios import get_suite

    results = Path(__file__).resolve().parent.parent / "results" / folder
    runs = json.loads((results / "runs.json").read_text())
    write_outputs(runs, get_suite(suite), tmp_path / folder, plots=False)
    for name in ("runs.json", "summary.md", "summary.csv"):
        assert (tmp_path / folder / name).read_bytes() == (results / name).read_bytes(), name


def test_study_v1s_summaries_are_what_its_report_writes_from_its_runs():
    """results/residual_study (study v1): summary.json and summary.md are exactly what
    ``train.study.report`` writes from the committed test_runs.json (as v2's and v3's are checked
    in their own test files)."""
    from pathlib import Path

    from forcetrack.train.study.report import summarize_study, summary_markdown

    study = Path(__file__).resolve().parent.parent / "results" / "residual_study"
    runs = json.loads((study / "test_runs.json").read_text())
    committed = json.loads((study / "summary.json").read_text())
    # The agents' specs as the study's runs named them: <runs root>/seed_<k>/model.zip.
    roots = {"plain": "runs/ray/study/runs", "tuned": "runs/ray/study_tuned/runs"}
    agents = {
        name: {seed: f"{roots[name]}/seed_{seed}/model.zip" for seed in entry["seeds"]}
        for name, entry in committed["agents"].items()
    }
    assert {spec for group in agents.values() for spec in group.values()} == {
        r["policy"] for r in runs if r["policy"].endswith("model.zip")
    }
    summary = summarize_study(runs, agents)
    payload = {**summary, "released_seed": committed["released_seed"]}
    written = json.dumps(payload, indent=1, allow_nan=True) + "\n"
    assert written == (study / "summary.json").read_text()
    markdown = summary_markdown(summary, committed["released_seed"])
    assert markdown == (study / "summary.md").read_text()
