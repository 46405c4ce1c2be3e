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

from forcetrack.train.rl.config import EnvConfig, PPOConfig, RunConfig

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "forcetrack/TwoLinkWallResidual-v0"
SAVED_NAME = ENV_ID.replace("/", "-")  # rl-zoo's folder and file name for a namespaced id
# The module whose import registers the id: rl-zoo's own flag for it, as Gymnasium 1.x intends.
GYM_PACKAGE = "forcetrack.policies.residual"
# record_video has no --gym-packages: import the package, then run the script as rl-zoo would.
RECORD_VIDEO = (
    "import runpy, sys, forcetrack.policies.residual; sys.argv[0] = 'record_video'; "
    "runpy.run_module('rl_zoo3.record_video', run_name='__main__')"
)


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
    import forcetrack.policies.residual  # noqa: F401  (registers the id)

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


def rl_zoo(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    """rl-zoo's ``script`` with ``--algo ppo --env forcetrack/TwoLinkWallResidual-v0 ARGS``, as
    the docs give it: ``--gym-packages forcetrack.policies.residual`` for train and enjoy, the
    documented one-liner for record_video (which lacks the flag)."""
    if script == "record_video":
        command = [sys.executable, "-c", RECORD_VIDEO]
    else:
        command = [sys.executable, "-m", f"rl_zoo3.{script}", "--gym-packages", GYM_PACKAGE]
    command += ["--algo", "ppo", "--env", ENV_ID, *args]
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    return result


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """A tiny rl-zoo training (256 steps): its log folder."""
    if importlib.util.find_spec("rl_zoo3") is None:
        pytest.skip("rl-zoo3 not installed")
    logs = tmp_path_factory.mktemp("zoo")
    rl_zoo(
        "train", "-conf", str(ROOT / "hyperparams" / "ppo.yml"),
        "-n", "256", "-params", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1",
        "--eval-freq", "-1", "-f", str(logs), "--seed", "0", "--device", "cpu",
        cwd=logs,
    )  # fmt: skip
    return logs


@pytest.mark.slow
def test_a_tiny_rl_zoo_training_runs(trained):
    assert list(trained.glob(f"ppo/{SAVED_NAME}_1/{SAVED_NAME}.zip"))
    assert list(trained.glob(f"ppo/{SAVED_NAME}_1/{SAVED_NAME}/vecnormalize.pkl"))


@pytest.mark.slow
def test_rl_zoo_enjoy_with_gym_packages(trained):
    result = rl_zoo("enjoy", "-f", str(trained), "--exp-id", "1", "--no-render", "-n", "20",
                    cwd=trained)  # fmt: skip
    assert f"{SAVED_NAME}.zip" in result.stdout


@pytest.mark.slow
def test_rl_zoo_record_video_with_the_one_liner(trained):
    pytest.importorskip("moviepy")
    pytest.importorskip("pygame")
    videos = trained / "videos"
    rl_zoo("record_video", "-f", str(trained), "--exp-id", "1", "-n", "20", "-o", str(videos),
           cwd=trained)  # fmt: skip
    assert [p.suffix for p in videos.rglob("*.mp4")] == [".mp4"]
