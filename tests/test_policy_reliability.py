"""Controllers' reliability: finite near singularities, no state silently lost, bad configs named.

Each test is a reproducer (it failed before the fix it guards).
"""

from __future__ import annotations

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from forcetrack import envs  # noqa: F401  (registers the env)
from forcetrack.envs.episode import DEFAULT_TORQUE_LIMIT
from forcetrack.policies import (
    AdaptationConfig,
    AFTICPolicy,
    ANNPFTICConfig,
    ANNPFTICEstimatorPolicy,
    ANNPFTICPolicy,
    ContactLogicConfig,
    InnerLoopGains,
    PIDImpedanceGains,
    RBFConfig,
)
from forcetrack.policies.inner_loop import SINGULAR_SIN_Q2

POLICIES = (ANNPFTICPolicy, AFTICPolicy, ANNPFTICEstimatorPolicy)


def first_torque(policy_class, q0) -> np.ndarray:
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", q0=q0)
    obs, _ = env.reset(seed=0)
    return policy_class().predict(obs)[0]


@pytest.mark.parametrize("policy_class", POLICIES)
@pytest.mark.parametrize("q2", [0.0, 1e-12, -1e-9, math.pi])
def test_controllers_stay_finite_and_bounded_at_singular_arms(policy_class, q2):
    # Before: [nan, nan] at q2 = 0 and 7e12 N·m at 1e-12. Bounded here means within the
    # actuator's limit, as the torque from a regular start 1.4 m off the path is (~3000 N·m).
    tau = first_torque(policy_class, (math.pi / 2, q2))
    assert np.all(np.isfinite(tau)) and np.abs(tau).max() < DEFAULT_TORQUE_LIMIT


def test_the_singularity_safeguard_is_continuous_at_its_threshold():
    q2 = math.asin(SINGULAR_SIN_Q2)
    inside = first_torque(ANNPFTICPolicy, (math.pi / 2, q2 * (1 - 1e-12)))
    outside = first_torque(ANNPFTICPolicy, (math.pi / 2, q2 * (1 + 1e-12)))
    np.testing.assert_allclose(inside, outside, rtol=1e-6)


def test_a_singular_episode_runs_without_nan():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", q0=(math.pi / 2, 0.0))
    obs, _ = env.reset(seed=0)
    policy = ANNPFTICPolicy()
    for _ in range(500):
        action, _ = policy.predict(obs)
        assert np.all(np.isfinite(action))
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated


def obs_batch(n: int) -> np.ndarray:
    vec = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=n)
    obs, _ = vec.reset(seed=0)
    return obs


def test_a_single_observation_after_a_batch_does_not_silently_drop_the_batch():
    policy = ANNPFTICPolicy()
    policy.predict(obs_batch(2))
    with pytest.raises(ValueError, match=r"reset\(n_envs=1\)"):
        policy.predict(obs_batch(1)[0])
    with pytest.raises(ValueError, match=r"reset\(n_envs=3\)"):
        policy.predict(obs_batch(3))
    policy.reset(n_envs=1)
    assert np.all(np.isfinite(policy.predict(obs_batch(1)[0])[0]))


def test_a_new_episode_is_detected_after_one_that_ended_at_its_first_step():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")
    fresh_obs, _ = env.reset(seed=0)
    expected = ANNPFTICPolicy().predict(fresh_obs)[0]
    policy = ANNPFTICPolicy()
    policy.predict(fresh_obs)  # an episode of one step whose observation time stayed 0
    np.testing.assert_array_equal(policy.predict(fresh_obs)[0], expected)


def test_an_env_dt_other_than_the_controller_dt_is_refused():
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", dt=0.004)
    obs, _ = env.reset(seed=0)
    policy = ANNPFTICPolicy()
    obs, *_ = env.step(policy.predict(obs)[0])
    with pytest.raises(ValueError, match="dt"):
        policy.predict(obs)
    matched = ANNPFTICPolicy(ANNPFTICConfig(dt=0.004))
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(matched.predict(obs)[0])


def test_episode_start_must_be_bools():
    policy = ANNPFTICPolicy()
    with pytest.raises(ValueError, match="episode_start"):
        policy.predict(obs_batch(1)[0], episode_start="x")
    with pytest.raises(ValueError, match="episode_start"):
        policy.predict(obs_batch(2), episode_start=["a", "b"])


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: PIDImpedanceGains(Kp="8"), "Kp"),
        (lambda: PIDImpedanceGains(B=True), "B"),
        (lambda: ANNPFTICConfig(dt=True), "dt"),
        (lambda: RBFConfig(centre_high=math.inf), "centre_high"),
        (lambda: RBFConfig(centre_low="a"), "centre_low"),
        (lambda: RBFConfig(centre_low=math.nan), r"centre_low must be finite"),
        (lambda: AdaptationConfig(theta_bounds=(1,)), "theta_bounds"),
        (lambda: AdaptationConfig(theta_bounds=(0.5, math.inf)), "theta_bounds"),
        (lambda: ContactLogicConfig(literal="no"), "literal"),
        (lambda: InnerLoopGains(use_nominal_model=1), "use_nominal_model"),
        (lambda: ANNPFTICPolicy(literal="no"), "literal"),
    ],
)
def test_bad_controller_configs_are_refused_by_name(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def test_validated_configs_still_build_the_paper_controller():
    config = ANNPFTICConfig()
    assert replace(config.contact, literal=True).literal is True
    assert config.adaptation.theta_bounds == (0.5, 1.5)
