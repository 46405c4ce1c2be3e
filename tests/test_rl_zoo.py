"""``hyperparams/ppo.yml``: rl-baselines3-zoo trains what ``forcetrack train`` trains."""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from train.rl.config import EnvConfig, PPOConfig, RunConfig

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "TwoLinkWallResidual-v0"


@pytest.fixture(scope="module")
def zoo() -> dict:
    yaml = pytest.importorskip("yaml")
    return yaml.safe_load((ROOT / "hyperparams" / "ppo.yml").read_text())[ENV_ID]


def plain(value):
    """``value`` as YAML writes it: dataclasses as mappings, tuples as lists."""
    if dataclasses.is_dataclass(value):
        return {k: plain(v) for k, v in dataclasses.asdict(value).items()}
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [plain(v) for v in value]
    return value


def test_the_zoo_hyperparameters_are_the_projects_ppo_settings(zoo):
    hp, run = PPOConfig(), RunConfig()
    for name in ("n_envs", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda"):
        assert zoo[name] == getattr(hp, name), name
    for name in ("clip_range", "ent_coef", "vf_coef", "max_grad_norm"):
        assert zoo[name] == getattr(hp, name), name
    assert zoo["n_timesteps"] == run.timesteps
    assert zoo["learning_rate"] == (
        f"lin_{hp.learning_rate:g}" if hp.linear_lr else hp.learning_rate
    )
    assert eval(zoo["normalize"]) == {
        "norm_obs": True,
        "norm_reward": hp.norm_reward,
        "clip_obs": 10.0,
    }
    assert eval(zoo["policy_kwargs"]) == {
        "log_std_init": hp.log_std_init,
        "net_arch": list(hp.net_arch),
    }
    assert zoo["env_kwargs"] == plain(EnvConfig().env_kwargs())


def test_the_zoo_env_kwargs_build_the_training_env(zoo):
    import policies.residual  # noqa: F401  (registers the id, as --gym-packages does)

    from_yaml = gym.make(ENV_ID, **zoo["env_kwargs"])
    from_config = gym.make(ENV_ID, **EnvConfig().env_kwargs())
    assert from_yaml.unwrapped.settings == from_config.unwrapped.settings
    assert from_yaml.unwrapped.inner.randomization == from_config.unwrapped.inner.randomization
    for env in (from_yaml, from_config):
        env.reset(seed=100_000)
    action = np.full(5, 0.3, np.float32)
    for _ in range(5):
        a, b = from_yaml.step(action), from_config.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="rl-zoo3 not installed")
def test_a_tiny_rl_zoo_training_runs(tmp_path):
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID,
        "-conf", str(ROOT / "hyperparams" / "ppo.yml"), "--gym-packages", "policies.residual",
        "-n", "256", "-params", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1",
        "--eval-freq", "-1", "-f", str(tmp_path), "--seed", "0", "--device", "cpu",
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run(
        command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert list(tmp_path.glob(f"ppo/{ENV_ID}_1/{ENV_ID}.zip"))
    assert list(tmp_path.glob(f"ppo/{ENV_ID}_1/{ENV_ID}/vecnormalize.pkl"))
