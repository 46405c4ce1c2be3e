"""``policies.residual.env``: ``forcetrack/TwoLinkWallResidual-v0``, a = 0 ≡ its base, rewards,
ends."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import wobbly_agent, zero_agent

from forcetrack import envs
from forcetrack.policies import ANNPFTICPolicy
from forcetrack.policies.residual.action import (
    DEFAULT_ACTION,
    ResidualActionConfig,
)
from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy
from forcetrack.policies.residual.observation import observation_fields
from forcetrack.train.rollout import rollout
from forcetrack.train.scenarios import RANDOMIZED

ENV_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
# The agent acts at every agent step of a whole 10 s episode (500 of them), not only in contact.
WHOLE_EPISODE = {"scope": "always", "end_on_release": False}
RANDOM_WALL_SEED = 7  # a randomized wall far from the nominal one (checked below)


# ---------------------------------------------------------------------------------- the env
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"scope": "contact", "end_on_release": True},
        {"action_config": ResidualActionConfig(force_offset_limit=5.0)},
    ],
)
def test_stable_baselines3_env_checker_passes(kwargs):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(ENV_ID, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    assert [str(w.message) for w in caught if "render" not in str(w.message)] == []
    k = DEFAULT_ACTION.dim + ("action_config" in kwargs)
    assert env.action_space == gym.spaces.Box(-1, 1, (k,), np.float32)
    assert env.observation_space.shape == (len(env.unwrapped.observation_fields),)


def test_spaces_layout_and_defaults():
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=0)
    assert env.unwrapped.observation_fields == observation_fields(5)
    assert obs.dtype == np.float32 and obs.shape == (18,)
    assert env.unwrapped.inner.randomization == RANDOMIZED  # the suite's ranges by default
    # The released agents' schedule: the agent acts in contact, an episode ends at release;
    # reset runs the approach (a = 0) up to contact, whose force error it already counts.
    settings = env.unwrapped.settings
    assert (settings.scope, settings.end_on_release) == ("contact", True)
    assert info["reward_force"] < 0.0
    _, info = gym.make(ENV_ID, **WHOLE_EPISODE).reset(seed=0)
    assert info["reward_force"] == 0.0  # acting from the first step: nothing counted yet


def test_force_profile_randomization_is_seeded_and_leaves_the_wall_draws_alone():
    env = gym.make(ENV_ID, force_mean_range=(20.0, 80.0), force_amplitude_range=(0.0, 20.0))
    plain = gym.make(ENV_ID)
    means = []
    for seed in range(5):
        env.reset(seed=seed)
        plain.reset(seed=seed)
        task = env.unwrapped.inner.task
        assert 20.0 <= task.force_mean <= 80.0
        assert 0.0 <= task.force_amplitude <= min(20.0, task.force_mean / 2)
        assert env.unwrapped.inner.plant.wall == plain.unwrapped.inner.plant.wall
        means.append(task.force_mean)
    env.reset(seed=4)
    assert env.unwrapped.inner.task.force_mean == means[-1] and len(set(means)) == 5
    env.reset(seed=0, options={"case": 2})  # an explicit task wins
    assert env.unwrapped.inner.task == envs.paper_task(2)
    assert plain.unwrapped.inner.task == envs.paper_task(1)  # off by default


def plain_annpftic_observations(seed: int, **env_kwargs) -> list[np.ndarray]:
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", **env_kwargs)
    obs, _ = env.reset(seed=seed)
    policy = ANNPFTICPolicy()
    observations = [obs]
    done = False
    while not done:
        torque, _ = policy.predict(obs)
        obs, _, terminated, truncated, _ = env.step(torque)
        observations.append(obs)
        done = terminated or truncated
    return observations


@pytest.mark.parametrize("scope", ["always", "contact"])
def test_zero_action_reproduces_plain_annpftic_bit_for_bit(scope):
    plain = plain_annpftic_observations(RANDOM_WALL_SEED, randomization=RANDOMIZED)
    env = gym.make(ENV_ID, scope=scope, end_on_release=False)
    env.reset(seed=RANDOM_WALL_SEED)
    wall = env.unwrapped.inner.plant.wall
    assert abs(wall.position - 1.0) > 0.005 or abs(math.log(wall.stiffness / 2000.0)) > 0.5
    inner = env.unwrapped
    assert np.array_equal(inner.plant_observation, plain[inner.core.steps])
    done, steps = False, 0
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        assert np.array_equal(inner.plant_observation, plain[info["inner_steps"]])  # each step
        done, steps = terminated or truncated, steps + 1
    assert info["inner_steps"] == len(plain) - 1 == 10_000 and truncated and not terminated
    if scope == "always":
        assert steps == 500
    else:  # the agent acts only in contact mode (≈ 3.1 s = 155 agent steps), plus the tail
        assert 150 <= steps <= 165


def test_zero_agent_policy_reproduces_the_annpftic_trajectory_bit_for_bit():
    for options in ({"case": 2}, {"wall_stiffness": 5000.0, "wall_position": 1.01}):
        a = rollout(ANNPFTICPolicy(), seed=0, options=options).to_dict()
        b = rollout(ResidualANNPFTICPolicy(zero_agent), seed=0, options=options).to_dict()
        for key, value in a.items():
            if isinstance(value, np.ndarray):
                assert np.array_equal(value, b[key], equal_nan=True), key
            else:
                assert value == b[key], key


def test_env_and_evaluation_policy_share_one_code_path():
    """A non-trivial agent gives the same inner trajectory in the env and through the policy."""
    options = {"wall_stiffness": 800.0, "wall_position": 1.01}
    env = gym.make(ENV_ID, randomization=None, **WHOLE_EPISODE)
    obs, _ = env.reset(seed=0, options=options)
    inner_obs, done = {}, False
    while not done:
        obs, _, terminated, truncated, info = env.step(wobbly_agent(obs)[0])
        inner_obs[info["inner_steps"]] = env.unwrapped.plant_observation
        done = terminated or truncated
    traj = rollout(ResidualANNPFTICPolicy(wobbly_agent, scope="always"), seed=0, options=options)
    for k, obs_k in inner_obs.items():
        assert np.array_equal(obs_k[4:6], traj.x[k - 1]) and obs_k[6] == traj.force_measured[k - 1]
    assert len(inner_obs) == 500


def test_determinism_and_reward_terms():
    def episode(seed: int) -> tuple[list[np.ndarray], list[float], dict]:
        env = gym.make(ENV_ID, **WHOLE_EPISODE)
        env.action_space.seed(1)
        obs, _ = env.reset(seed=seed)
        observations, rewards, done = [obs], [], False
        while not done:
            obs, r, terminated, truncated, info = env.step(0.3 * env.action_space.sample())
            terms = sum(info[f"reward_{k}"] for k in ("force", "y", "action_rate", "failure"))
            assert r == pytest.approx(terms, abs=1e-12)
            observations.append(obs)
            rewards.append(r)
            done = terminated or truncated
        return observations, rewards, info

    a, b = episode(3), episode(3)
    assert all(np.array_equal(x, y) for x, y in zip(a[0], b[0], strict=True)) and a[1] == b[1]
    info = a[2]
    keys = ("contact_force", "in_contact", "time", "gain_factors", "failure_reason", "reward_y")
    assert all(key in info for key in keys)
    c = episode(4)
    assert not np.array_equal(a[0][200], c[0][200])  # another wall


def test_failure_terminates_with_a_large_penalty():
    # Plain ANNPFTIC (a = 0) goes unstable on a wall 10x stiffer than it assumes.
    env = gym.make(ENV_ID)
    env.reset(seed=0, options={"wall_stiffness": 20000.0})
    done = False
    while not done:
        _, r, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        done = terminated or truncated
    assert terminated and not truncated
    reason = info["failure_reason"]
    assert reason in ("force_limit", "lost_contact") or reason.startswith("diverged")
    assert info["reward_failure"] < -100.0 and r < -100.0


def test_end_on_release_truncates_at_release():
    env = gym.make(ENV_ID, scope="contact", end_on_release=True, randomization=None)
    obs, info = env.reset(seed=0)
    assert obs[3] == 1.0 and 3.1 < info["time"] < 3.2  # reset skipped to contact
    done, steps = False, 0
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        done, steps = terminated or truncated, steps + 1
    assert truncated and 6.2 < info["time"] < 6.4 and 150 <= steps <= 160
