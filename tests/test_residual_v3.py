"""Study v3's residual machinery: a residual on annpftic-robust-dynamic, a = 0 reproducing it."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np

from forcetrack.policies.policy import ANNPFTICRobustDynamicConfig, ANNPFTICRobustPolicy
from forcetrack.policies.residual.action import (
    ROBUST_ACTION,
    ResidualActionConfig,
    parse_observer_factors,
)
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


# ---------------------------------------------------------------- the action past the gains
OBSERVER_ACTION = dataclasses.replace(ROBUST_ACTION, bandwidth_ratio=2.0, noise_gate_ratio=3.0)
MOVING = {"wall_stiffness": 3000.0, "wall_position": 1.01, "case": 1, "force_noise_std": 0.05,
          "wall_motion": (0.003, 1.0, 0.4)}  # fmt: skip


def test_observer_entries_parse_to_exact_ones_at_zero_and_span_their_ratios():
    assert OBSERVER_ACTION.dim == 7 and OBSERVER_ACTION.observer_ratios == (2.0, 3.0)
    a = np.zeros((3, 7))
    a[1, 5:] = 1.0
    a[2, 5:] = -1.0
    factors = parse_observer_factors(a, OBSERVER_ACTION)
    assert np.array_equal(factors[0], [1.0, 1.0])  # exactly: ω_o·1, σ_n·1
    assert np.allclose(factors[1], [2.0, 3.0]) and np.allclose(factors[2], [0.5, 1 / 3])
    assert np.array_equal(parse_observer_factors(np.zeros((1, 5)), ROBUST_ACTION), [[1.0, 1.0]])
    assert "bandwidth_ratio" not in ROBUST_ACTION.to_dict()  # old agents' records unchanged
    assert ResidualActionConfig.from_dict(OBSERVER_ACTION.to_dict()) == OBSERVER_ACTION


def _observer_policy(action):
    return ResidualANNPFTICPolicy(
        lambda obs, deterministic=True: action, agent_period=20, scope="contact",
        action_config=OBSERVER_ACTION, controller_config=ANNPFTICRobustDynamicConfig(),
    )  # fmt: skip


def test_observer_action_at_zero_is_robust_dynamic_and_elsewhere_changes_the_observer():
    reference = rollout(ANNPFTICRobustPolicy(ANNPFTICRobustDynamicConfig()), seed=3, options=MOVING)
    zero = rollout(_observer_policy(np.zeros(7)), seed=3, options=MOVING)
    assert np.array_equal(reference.torque, zero.torque)
    for entry in (5, 6):  # the bandwidth alone, the noise gate alone: each is live
        action = np.zeros(7)
        action[entry] = -1.0 if entry == 6 else 1.0  # a wider ω_o; a gate 3x tighter
        moved = rollout(_observer_policy(action), seed=3, options=MOVING)
        assert not np.array_equal(reference.force, moved.force), entry


def test_observer_action_single_and_vector_envs_step_the_same_bits():
    kwargs = {"scope": "contact", "action_config": OBSERVER_ACTION, "randomization": None,
              "controller_config": ANNPFTICRobustDynamicConfig(), "episode_time": 4.0}  # fmt: skip
    single = gym.make(RESIDUAL_ID, **kwargs).unwrapped
    vector = gym.make_vec(RESIDUAL_ID, num_envs=2, **kwargs)
    obs, _ = single.reset(seed=3, options=MOVING)
    obs_v, _ = vector.reset(seed=[3, 4], options=MOVING)
    rng = np.random.default_rng(2)
    for _ in range(60):
        a = rng.uniform(-1, 1, 7).astype(np.float32)
        obs, reward, terminated, truncated, _ = single.step(a)
        obs_v, reward_v, *_ = vector.step(np.stack([a, a]))
        assert np.array_equal(obs, obs_v[0]) and reward == reward_v[0]
        if terminated or truncated:
            break
    state = single.core.controller.data.state[0]
    assert state["factor_bandwidth"] == vector.unwrapped._controllers.state[0]["factor_bandwidth"]
    assert state["factor_bandwidth"] != 1.0


def test_forcetrack_train_options_reach_the_action_and_its_record():
    from forcetrack.policies.residual.controller import ResidualController
    from forcetrack.train.rl.config import EnvConfig

    kwargs = EnvConfig(base="robust-dynamic", bandwidth_ratio=2.0, noise_gate_ratio=3.0,
                       error_window=3).env_kwargs()  # fmt: skip
    action = kwargs["action_config"]
    assert action.dim == 7 and action.observer_ratios == (2.0, 3.0) and kwargs["error_window"] == 3
    record = ResidualController(20, action, "contact", kwargs["controller_config"], 3).to_dict()
    assert ResidualActionConfig.from_dict(record["action"]) == action
    assert record["error_window"] == 3 and len(record["observation_fields"]) == 13 + 6 + 7
    assert "error_window" not in EnvConfig(base="robust").env_kwargs()
