"""sb3-contrib's RecurrentPPO in the RL table: trained by ``forcetrack train`` (on study v3's
surfaces, with memory, on annpftic-robust-dynamic) and run by ``ResidualANNPFTICPolicy``, whose
agent carries the LSTM's state from one decision to the next and restarts it each episode."""

from __future__ import annotations

import json

import numpy as np
import pytest

from forcetrack.policies.residual.agent import RecurrentAgent, ResidualANNPFTICPolicy
from forcetrack.policies.residual.algorithms import RecurrentPPOConfig, algorithm

pytest.importorskip("sb3_contrib")


class FakeRecurrentModel:
    """Records the state and episode_start it is given; its state counts its calls."""

    def __init__(self):
        self.calls = []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.calls.append((state, bool(episode_start[0])))
        return np.zeros((1, 5)), (0 if state is None else state) + 1


def test_recurrent_agent_carries_its_state_and_restarts_it():
    model = FakeRecurrentModel()
    agent = RecurrentAgent(model)
    for _ in range(3):
        agent(np.zeros((1, 18)))
    agent.reset()
    agent(np.zeros((1, 18)))
    assert model.calls == [(None, True), (1, False), (2, False), (None, True)]


def test_the_table_entry_and_its_checks():
    entry = algorithm("recurrent-ppo")
    assert entry.recurrent and entry.on_policy and entry.policy == "MlpLstmPolicy"
    kwargs = entry.model_kwargs(RecurrentPPOConfig())
    assert kwargs["policy_kwargs"]["lstm_hidden_size"] == 64
    with pytest.raises(ValueError, match="shared_lstm"):
        RecurrentPPOConfig(shared_lstm=True, enable_critic_lstm=True)


def test_forcetrack_train_recurrent_ppo_on_v3_with_memory_loads_and_runs(tmp_path):
    from forcetrack.train.rl import train_residual
    from forcetrack.train.rollout import rollout
    from forcetrack.train.splits_v3 import VALIDATION_V3, VALIDATION_V3_SEED_BASE

    out = tmp_path / "run"
    argv = [
        "--out", str(out), "--algo", "recurrent-ppo", "--timesteps", "128", "--base",
        "robust-dynamic", "--distribution", "v3", "--error-window", "4", "--no-progress-bar",
        "--eval-freq", "128", "--hp", "n_envs=2", "--hp", "n_steps=64", "--hp",
        "batch_size=64", "--hp", "n_epochs=1", "--hp", "lstm_hidden_size=8",
    ]  # fmt: skip
    assert train_residual.main(argv) == 0
    schedule = json.loads((out / "residual_config.json").read_text())
    assert schedule["algo"] == "recurrent-ppo" and schedule["error_window"] == 4
    assert schedule["controller"] == "annpftic-robust-dynamic"
    assert json.loads((out / "episode_sampler.json").read_text())["kind"] == "surface"
    policy = ResidualANNPFTICPolicy(str(out / "model.zip"))
    assert isinstance(policy._agent, RecurrentAgent)
    scenario = VALIDATION_V3[0]
    first = rollout(policy, seed=VALIDATION_V3_SEED_BASE, options=scenario.options)
    assert policy._agent.state is not None  # the LSTM ran
    again = rollout(policy, seed=VALIDATION_V3_SEED_BASE, options=scenario.options)
    assert np.array_equal(first.torque, again.torque)  # a new episode restarts the state
    assert np.all(np.isfinite(first.force))
