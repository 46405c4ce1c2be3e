"""Study v3's residual machinery: a residual on annpftic-robust-dynamic, a = 0 reproducing it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from forcetrack.policies.policy import ANNPFTICRobustDynamicConfig, ANNPFTICRobustPolicy
from forcetrack.policies.residual.action import ROBUST_ACTION
from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy
from forcetrack.policies.residual.controller import base_controller_config, base_controller_name
from forcetrack.train.registry import build_policy
from forcetrack.train.rollout import rollout

RESIDUAL_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
# One of the surface tests' own rows (never a test_v3 value): a stiffening along the path, a
# moving wall and friction, on an offset wall in Case 2 with a noisy sensor.
SURFACE = {
    "wall_stiffness": 3000.0, "wall_position": 1.01, "case": 2, "force_noise_std": 0.1,
    "wall_stiffness_profile": ((0.1, 3000.0), (0.3, 9000.0)),
    "wall_motion": (0.003, 1.0, 0.4), "wall_friction": 0.3,
}  # fmt: skip


def zero_agent(obs, deterministic=True):
    return np.zeros(5)


def test_robust_dynamic_is_a_base_controller_with_the_registrys_settings():
    config = base_controller_config("annpftic-robust-dynamic")
    assert config == ANNPFTICRobustDynamicConfig()
    assert base_controller_name(config) == "annpftic-robust-dynamic"
    assert base_controller_name(base_controller_config("annpftic-robust")) == "annpftic-robust"
    assert build_policy("annpftic-robust-dynamic").config == config  # one home for its settings


def test_the_residual_at_zero_is_annpftic_robust_dynamic_bit_for_bit():
    reference = rollout(
        ANNPFTICRobustPolicy(ANNPFTICRobustDynamicConfig()), seed=3, options=SURFACE
    )
    policy = ResidualANNPFTICPolicy(
        zero_agent, agent_period=20, scope="contact", action_config=ROBUST_ACTION,
        controller_config=ANNPFTICRobustDynamicConfig(),
    )  # fmt: skip
    residual = rollout(policy, seed=3, options=SURFACE)
    assert np.array_equal(reference.torque, residual.torque)
    assert np.array_equal(reference.force, residual.force)
    # the surface does change under the tool: the force varies well beyond the noise
    contact = reference.force[reference.force > 1.0]
    assert contact.size > 2000 and np.ptp(contact) > 10.0


def test_the_robust_dynamic_residual_envs_at_zero_step_the_same_bits():
    kwargs = {"scope": "contact", "action_config": ROBUST_ACTION, "randomization": None,
              "controller_config": ANNPFTICRobustDynamicConfig()}  # fmt: skip
    single = gym.make(RESIDUAL_ID, **kwargs)
    vector = gym.make_vec(RESIDUAL_ID, num_envs=2, **kwargs)
    obs, _ = single.reset(seed=3, options=SURFACE)
    obs_v, _ = vector.reset(seed=[3, 4], options=SURFACE)
    assert np.array_equal(obs, obs_v[0])
    for _ in range(60):
        obs, reward, terminated, truncated, info = single.step(np.zeros(5, np.float32))
        obs_v, reward_v, *_ = vector.step(np.zeros((2, 5), np.float32))
        assert np.array_equal(obs, obs_v[0]) and reward == reward_v[0]
        assert not (terminated or truncated)
    reference = rollout(
        ANNPFTICRobustPolicy(ANNPFTICRobustDynamicConfig()), seed=3, options=SURFACE
    )
    assert info["contact_force"][0] == reference.force[info["inner_steps"] - 1]
