"""The residual observation's memory: a window of the force and y errors at past agent steps,
the same in the single env, the vector env and the evaluation policy; off by default."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy
from forcetrack.policies.residual.controller import ResidualController
from forcetrack.policies.residual.observation import (
    MAX_ERROR_WINDOW,
    N_BASE_FEATURES,
    O_ERROR_Y,
    O_FORCE_ERROR,
    observation_fields,
)
from forcetrack.train.rollout import rollout

ENV_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
W = 4
KW = {"randomization": None, "wall_stiffness": 5000.0, "force_noise_std": 0.2,
      "wall_motion": (0.003, 1.5, 0.0), "episode_time": 4.0}  # fmt: skip


def test_window_holds_the_errors_of_the_last_agent_steps():
    env = gym.make(ENV_ID, scope="always", error_window=W, **KW).unwrapped
    fields = env.observation_fields
    assert len(fields) == N_BASE_FEATURES + 2 * W + 5 == env.observation_space.shape[0]
    assert fields[N_BASE_FEATURES] == "force_error_lag_1" and fields[-6] == f"error_y_lag_{W}"
    f_lag = [fields.index(f"force_error_lag_{j}") for j in range(1, W + 1)]
    y_lag = [fields.index(f"error_y_lag_{j}") for j in range(1, W + 1)]
    prev = [fields.index(f"prev_action_{i}") for i in range(5)]
    obs, _ = env.reset(seed=2)
    history = [obs]
    rng = np.random.default_rng(0)
    for _ in range(190):  # contact from ~3.1 s
        action = (0.3 * rng.standard_normal(5)).astype(np.float32)
        obs, *_ = env.step(action)
        history.append(obs)
        assert np.array_equal(obs[prev], np.clip(action, -1, 1))
    history = np.array(history)
    assert np.count_nonzero(history[:, O_FORCE_ERROR]) > 25  # in contact, errors that vary
    for t in range(len(history)):
        for j in range(1, W + 1):
            expected_f = history[t - j, O_FORCE_ERROR] if t >= j else 0.0
            expected_y = history[t - j, O_ERROR_Y] if t >= j else 0.0
            assert history[t, f_lag[j - 1]] == expected_f, (t, j)
            assert history[t, y_lag[j - 1]] == expected_y, (t, j)


def test_window_off_by_default_keeps_the_layout():
    env = gym.make(ENV_ID, **KW).unwrapped
    assert env.observation_fields == observation_fields(5)
    assert env.observation_space.shape == (N_BASE_FEATURES + 5,)
    assert "error_window" not in ResidualController().to_dict()
    with pytest.raises(ValueError, match="error_window"):
        gym.make(ENV_ID, error_window=MAX_ERROR_WINDOW + 1)


def test_vector_and_policy_see_the_single_envs_window():
    kwargs = {"scope": "contact", "error_window": W, **KW}
    single = gym.make(ENV_ID, **kwargs).unwrapped
    vector = gym.make_vec(ENV_ID, num_envs=2, **kwargs)
    obs, _ = single.reset(seed=5)
    obs_v, _ = vector.reset(seed=[5, 6])
    seen = [obs]
    rng = np.random.default_rng(1)
    actions = []
    done = False
    while not done:
        a = (0.3 * rng.standard_normal(5)).astype(np.float32)
        actions.append(a)
        obs, _, term, trunc, _ = single.step(a)
        obs_v, *_ = vector.step(np.stack([a, a]))
        assert np.array_equal(obs, obs_v[0])
        seen.append(obs)
        done = term or trunc
    # The evaluation policy on the plain env computes the same features at its decisions.
    features = []

    def agent(x, deterministic=True):
        features.append(x[0].copy())
        return actions[len(features) - 1] if len(features) <= len(actions) else np.zeros(5)

    policy = ResidualANNPFTICPolicy(
        agent, agent_period=20, scope="contact", action_config=single.settings.action_config,
        controller_config=single.core.controller.config,
    )  # fmt: skip
    policy.core = ResidualController(20, single.settings.action_config, "contact",
                                     single.core.controller.config, W)  # fmt: skip
    plant = {k: v for k, v in KW.items() if k not in ("episode_time", "randomization")}
    rollout(policy, seed=5, options=plant)
    assert len(features) >= len(actions)
    for k in range(len(actions)):
        assert np.array_equal(features[k], seen[k]), k
