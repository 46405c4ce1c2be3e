"""Study v2's residual machinery: the residual on annpftic-robust, the float64 forward pass and
the batched agent scoring (docs/study-v2.md)."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.policies.policy import ANNPFTICRobustConfig, ANNPFTICRobustPolicy
from forcetrack.policies.residual.action import ROBUST_ACTION
from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy
from forcetrack.policies.residual.forward import load_network, network_from_state_dict
from forcetrack.train.rollout import rollout, rollout_batch

ROOT = Path(__file__).resolve().parent.parent
V1_AGENT = ROOT / "results" / "residual" / "model.zip"
# A stiff, offset, noisy wall in Case 2: where the robust schedule and its estimator both act.
WALL = {"wall_stiffness": 15000.0, "wall_position": 0.985, "case": 2, "force_noise_std": 0.3}


def zero_agent(obs, deterministic=True):
    return np.zeros(5)


def random_state_dict(seed: int, obs_dim: int = 18, width: int = 16, scale: float = 0.5) -> dict:
    """An SB3 PPO actor's state dict with random weights (a stand-in for a trained agent)."""
    rng = np.random.default_rng(seed)
    shapes = {
        "mlp_extractor.policy_net.0": (width, obs_dim),
        "mlp_extractor.policy_net.2": (width, width),
        "action_net": (5, width),
    }
    state = {}
    for name, shape in shapes.items():
        state[f"{name}.weight"] = rng.normal(0.0, scale, shape).astype(np.float32)
        state[f"{name}.bias"] = rng.normal(0.0, scale, shape[0]).astype(np.float32)
    return state


def save_run(folder: Path, state: dict, controller: str | None = "annpftic-robust") -> Path:
    """A run folder the agent loader accepts: an SB3 PPO model.zip whose actor has ``state``'s
    weights, and its residual_config.json."""
    import torch
    from stable_baselines3 import PPO

    from forcetrack.policies.residual.controller import ResidualController, base_controller_config

    folder.mkdir(parents=True, exist_ok=True)
    config = base_controller_config(controller or "annpftic")
    env = gym.make(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
        scope="contact",
        action_config=ROBUST_ACTION,
        controller_config=config,
    )
    width = state["action_net.weight"].shape[1]
    model = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [width, width]}, device="cpu")
    with torch.no_grad():
        for key, value in state.items():
            model.policy.state_dict()[key].copy_(torch.from_numpy(value))
    model.save(str(folder / "model.zip"))
    record = ResidualController(20, ROBUST_ACTION, "contact", config).to_dict()
    (folder / "residual_config.json").write_text(json.dumps({**record, "algo": "ppo"}))
    return folder / "model.zip"


# ------------------------------------------------------------------- a = 0 is annpftic-robust
def test_the_residual_at_zero_is_annpftic_robust_bit_for_bit(tmp_path):
    robust = rollout(ANNPFTICRobustPolicy(), seed=3, options=WALL)
    policy = ResidualANNPFTICPolicy(
        zero_agent, agent_period=20, scope="contact", action_config=ROBUST_ACTION,
        controller_config=ANNPFTICRobustConfig(),
    )  # fmt: skip
    residual = rollout(policy, seed=3, options=WALL)
    assert np.array_equal(robust.torque, residual.torque)
    assert np.array_equal(robust.force, residual.force)
    # The same through a saved run folder: its residual_config.json names the controller.
    state = random_state_dict(0)
    for key in ("action_net.weight", "action_net.bias"):
        state[key][:] = 0.0  # the initial actor (train.rl.model.zero_init_actor_mean)
    model = save_run(tmp_path / "run", state)
    assert json.loads((model.parent / "residual_config.json").read_text())["controller"] == (
        "annpftic-robust"
    )
    loaded = ResidualANNPFTICPolicy(model, unnormalized=True)
    assert np.array_equal(robust.torque, rollout(loaded, seed=3, options=WALL).torque)


def test_the_robust_residual_envs_at_zero_run_annpftic_robust():
    """Single and native vector env (both with the robust base) step the same bits at a = 0, and
    their controller is annpftic-robust's: the forces are the robust policy's."""
    kwargs = {"scope": "contact", "action_config": ROBUST_ACTION, "randomization": None,
              "controller_config": ANNPFTICRobustConfig(), **WALL}  # fmt: skip
    single = gym.make("forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", **kwargs)
    vector = gym.make_vec(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", num_envs=2, **kwargs
    )
    obs, _ = single.reset(seed=3)
    obs_v, _ = vector.reset(seed=[3, 4])
    assert np.array_equal(obs, obs_v[0])
    for _ in range(40):
        obs, reward, terminated, truncated, info = single.step(np.zeros(5, np.float32))
        obs_v, reward_v, *_ = vector.step(np.zeros((2, 5), np.float32))
        assert np.array_equal(obs, obs_v[0]) and reward == reward_v[0]
        assert not (terminated or truncated)
    steps = info["inner_steps"]
    robust = rollout(ANNPFTICRobustPolicy(), seed=3, options=WALL)
    assert info["contact_force"][0] == robust.force[steps - 1]


def test_the_robust_base_records_its_controller_and_box():
    from forcetrack.train.rl.config import EnvConfig, RunConfig
    from forcetrack.train.rl.run_folder import schedule_record

    kwargs = EnvConfig(base="robust").env_kwargs()
    assert kwargs["controller_config"] == ANNPFTICRobustConfig()
    assert kwargs["action_config"] == ROBUST_ACTION
    record = schedule_record(RunConfig(env=EnvConfig(base="robust")))
    assert record["controller"] == "annpftic-robust" and record["action"]["up"][2] == 2.0
    assert "controller" not in schedule_record(RunConfig(env=EnvConfig(base="plain")))


# ------------------------------------------------------------------- the float64 forward pass
def test_the_float64_pass_matches_torch_on_the_committed_agent():
    """Within 1e-5 (relative, 1e-6 absolute near 0) of SB3's float32 torch predict, and within
    1e-12 of the same network evaluated by torch in float64."""
    import torch

    float64 = ResidualANNPFTICPolicy(V1_AGENT)
    sb3 = ResidualANNPFTICPolicy(V1_AGENT, forward="torch")
    rng = np.random.default_rng(0)
    features = rng.normal(0.0, 1.0, (256, 18)).astype(np.float32)
    ours = float64.network(features)
    theirs = sb3._agent(sb3.normalize(features), True)
    np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-6)
    net = float64.network
    x = torch.from_numpy(
        np.clip((features - net.obs_mean) / np.sqrt(net.obs_var + net.epsilon), -10, 10)
    )
    with torch.no_grad():
        for layer, (w, b) in enumerate(zip(net.weights, net.biases, strict=True)):
            x = x @ torch.from_numpy(w).T + torch.from_numpy(b)
            x = torch.tanh(x) if layer < len(net.weights) - 1 else x.clamp(-1, 1)
    np.testing.assert_allclose(ours, x.numpy(), rtol=1e-12, atol=1e-14)


def test_the_float64_pass_is_batch_independent_and_reads_weights_only(tmp_path):
    network = network_from_state_dict(random_state_dict(1), "ppo")
    features = np.random.default_rng(1).normal(size=(9, 18)).astype(np.float32)
    batch = network(features)
    assert all(np.array_equal(batch[i], network(features[i])) for i in range(9))
    assert np.all(np.abs(batch) <= 1.0)
    model = save_run(tmp_path / "run", random_state_dict(1))
    assert np.array_equal(load_network(model, "ppo")(features), batch)
    (tmp_path / "bad.zip").write_bytes(b"PK not a zip")
    with pytest.raises(ValueError, match="could not load an SB3 model"):
        load_network(tmp_path / "bad.zip", "ppo")
    loaded = ResidualANNPFTICPolicy(model, unnormalized=True)
    assert np.array_equal(loaded.network(features), batch)


# ------------------------------------------------------------------- batched scoring
def test_batched_scoring_reproduces_single_rollouts_bit_for_bit(tmp_path):
    """An agent on the robust base (random weights, so that it acts) and the committed v1 agent:
    each row of one vector run is the single-env rollout, for a test_v2 episode too."""
    from forcetrack.train.splits import EPISODE_VARIATION, TEST_V2, TEST_V2_SEED_BASE

    scenario = TEST_V2[-5]
    runs = [({}, WALL, 7), ({}, EPISODE_VARIATION.options(scenario, TEST_V2_SEED_BASE),
                            TEST_V2_SEED_BASE)]  # fmt: skip
    robust_agent = save_run(tmp_path / "run", random_state_dict(2, scale=0.3))
    for model in (robust_agent, V1_AGENT):
        unnormalized = model != V1_AGENT
        single_policy = ResidualANNPFTICPolicy(model, unnormalized=unnormalized)
        batch = rollout_batch(single_policy.batch(), runs)
        for (kwargs, options, seed), row in zip(runs, batch, strict=True):
            alone = rollout(single_policy, kwargs, seed=seed, options=options)
            assert np.array_equal(alone.force, row.force)
            assert np.array_equal(alone.torque, row.torque)
        assert not np.array_equal(batch[0].force, rollout(ANNPFTICRobustPolicy(), seed=7,
                                                          options=WALL).force)  # fmt: skip


def test_annpftic_tuned_validation_in_batch_matches_its_report():
    from forcetrack.train.splits import VALIDATION
    from forcetrack.train.study.tune_baseline import validation_report, validation_scores

    action = [0.5, -0.4, 0.1, 0.8, -0.9]
    batched = validation_scores([action, [0.0] * 5], VALIDATION[:2])
    alone = validation_report(action, VALIDATION[:2])
    assert batched[0]["mean_rms_force_error_N"] == alone["mean_rms_force_error_N"]
    assert batched[0]["failures"] == alone["failures"]


# ------------------------------------------------------------------- the committed study
STUDY = ROOT / "results" / "residual_study_v2"


def test_the_committed_tables_follow_from_the_committed_runs():
    """summary.json and summary.md are what ``train.study.v2`` computes from its run files."""
    from forcetrack.train.splits import (
        DEVELOPMENT_GROUPS,
        HEADLINE_GROUPS,
        HEADLINE_V2_GROUPS,
        TEST_V2_GROUPS,
    )
    from forcetrack.train.study import v2

    summary = json.loads((STUDY / "summary.json").read_text())
    _, groups = v2.agent_specs(STUDY)
    test = v2.summarize(json.loads((STUDY / "test_runs.json").read_text()), TEST_V2_GROUPS,
                        HEADLINE_V2_GROUPS, groups)  # fmt: skip
    development = v2.summarize(json.loads((STUDY / "development_runs.json").read_text()),
                               DEVELOPMENT_GROUPS, HEADLINE_GROUPS, groups)  # fmt: skip
    assert json.loads(json.dumps(test)) == summary["test_v2"]
    assert json.loads(json.dumps(development)) == summary["development"]
    meta = {k: summary[k] for k in ("episodes", "development_episodes", "released", "selection")}
    assert v2.summary_markdown(test, development, meta) == (STUDY / "summary.md").read_text()


def test_the_committed_agent_rows_rescore_bit_for_bit():
    """Re-scoring the released agent (and annpftic-robust) on two committed test_v2 episodes
    gives the committed numbers exactly: the float64 pass makes them machine-independent."""
    from forcetrack.train.agent_scoring import score_runs
    from forcetrack.train.study import v2

    summary = json.loads((STUDY / "summary.json").read_text())
    rows = json.loads((STUDY / "test_runs.json").read_text())
    runs = {(name, seed): (kw, options, seed) for name, kw, options, seed in v2.test_v2_runs(
        summary["episodes"])}  # fmt: skip
    label = f"robust/{summary['released']}"
    spec = str(STUDY / "seeds" / summary["released"] / "model.zip")
    for policy, model in ((label, spec), ("annpftic-robust", "annpftic-robust")):
        mine = [r for r in rows if r["policy"] == policy]
        picked = [mine[0], max(mine, key=lambda r: r["rms_force_error_N"])]
        fresh = score_runs(model, [runs[(r["scenario"], r["seed"])] for r in picked])
        for committed, metrics in zip(picked, fresh, strict=True):
            assert metrics["rms_force_error_N"] == committed["rms_force_error_N"], policy


def test_the_released_robust_agent_loads_through_the_registry():
    from forcetrack.train.registry import build_policy

    release = ROOT / "results" / "residual_robust"
    policy = build_policy(str(release / "model.zip"))
    assert policy.core.controller.config == ANNPFTICRobustConfig()
    assert policy.core.action_config == ROBUST_ACTION
    assert policy.network.obs_dim == 18 and policy.network.action_dim == 5
    chosen = json.loads((release / "validation.json").read_text())
    summary = json.loads((STUDY / "summary.json").read_text())
    assert chosen == json.loads(
        (STUDY / "seeds" / summary["released"] / "validation.json").read_text()
    )
