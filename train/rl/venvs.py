"""The residual agent's training and validation environments, as SB3 VecEnvs.

- ``make_training_venv``: the training distribution (``RunConfig.env``) as one native
  ``TwoLinkWallResidualVectorEnv`` behind ``train.rl.sb3_vec_env.NativeVecEnv`` (or SB3's
  ``DummyVecEnv``/``SubprocVecEnv`` of single Python envs), seeded from the run's seed and
  monitored per episode;
- ``make_validation_venv``: the validation set (``validation_set``: ``train.splits.VALIDATION``,
  or ``train.splits_v3.VALIDATION_V3`` for ``--distribution v3``), one sub-env per scenario,
  re-seeded before every evaluation so that each sees the same episodes;
- ``make_envs``: both, wrapped as the training loop needs them (``VecNormalize``).

Nothing here looks at the test set.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from forcetrack.train.rl.config import RunConfig
from forcetrack.train.scenarios import Scenario
from forcetrack.train.splits import TRAIN_SEED_BASE, VALIDATION, VALIDATION_SEED_BASE

ENV_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"


def make_envs(run: RunConfig, n_envs: int, norm_reward: bool, gamma: float):
    """Training VecEnv (→ VecMonitor/Monitor → VecNormalize) and the validation VecEnv."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = make_training_venv(run, n_envs)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=norm_reward, clip_obs=10.0, gamma=gamma)
    # The same wrapper chain as training (VecNormalize → VecMonitor → envs): SB3 syncs the
    # normalization by walking both chains in step.
    eval_env = VecMonitor(make_validation_venv(run))
    eval_env = VecNormalize(eval_env, training=False, norm_obs=True, norm_reward=False)
    return venv, eval_env


def validation_set(run: RunConfig) -> tuple[tuple[Scenario, ...], int]:
    """The run's validation scenarios and their seed base (scenario k runs seed base + k)."""
    if run.env.distribution == "v3":
        from forcetrack.train.splits_v3 import VALIDATION_V3, VALIDATION_V3_SEED_BASE

        return VALIDATION_V3, VALIDATION_V3_SEED_BASE
    return VALIDATION, VALIDATION_SEED_BASE


def make_validation_venv(run: RunConfig, scenarios: Sequence[Scenario] | None = None) -> Any:
    """The validation set as one native vector env: sub-env k runs scenario k, seed base + k
    (``validation_set``'s unless ``scenarios`` are given).

    EvalCallback runs one episode per sub-env (``n_eval_episodes = len(scenarios)``) and the
    callback re-seeds it before each evaluation, so every evaluation sees the same episodes.
    """
    from gymnasium.vector import AutoresetMode

    from forcetrack.train.rl.sb3_vec_env import NativeVecEnv
    from forcetrack.train.rollout import per_env_keywords

    default, base = validation_set(run)
    scenarios = default if scenarios is None else scenarios
    runs = [(s.env_kwargs, s.options, base + k) for k, s in enumerate(scenarios)]
    kwargs = {
        **run.env.env_kwargs(),
        "randomization": None,
        "force_mean_range": None,
        "force_amplitude_range": None,
        "episode_sampler": None,  # each sub-env its scenario
    }
    vector = gym.make_vec(
        ENV_ID, num_envs=len(scenarios), autoreset_mode=AutoresetMode.SAME_STEP,
        **kwargs, **per_env_keywords(runs),
    )  # fmt: skip
    venv = NativeVecEnv(vector, info_keys=("failure_reason",))
    venv.seed(base)
    return venv


def make_training_venv(run: RunConfig, n_envs: int) -> Any:
    """The training envs as an SB3 VecEnv with episode monitoring, seeded from ``run.seed``.

    ``native`` (default): one ``TwoLinkWallResidualVectorEnv`` (all sub-envs in one numba call)
    behind ``train.rl.sb3_vec_env.NativeVecEnv``; ``dummy``/``subproc``: SB3's
    ``DummyVecEnv``/``SubprocVecEnv`` of single Python envs (the same episodes: sub-env ``i`` is
    seeded ``TRAIN_SEED_BASE + 100·seed + i`` either way). Then one ``VecMonitor``
    (``monitor/part<k>/train.monitor.csv``).
    """
    from gymnasium.vector import AutoresetMode
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    from forcetrack.train.rl.sb3_vec_env import NativeVecEnv

    monitor = _new_monitor_folder(Path(run.out) / "monitor")
    seed = TRAIN_SEED_BASE + 100 * run.seed
    kwargs = run.env.env_kwargs()
    if run.vec_env == "native":
        vector = gym.make_vec(
            ENV_ID, num_envs=n_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs
        )
        venv = NativeVecEnv(vector, info_keys=("failure_reason",))
        venv.seed(seed)
    else:
        cls = SubprocVecEnv if run.vec_env == "subproc" and n_envs > 1 else DummyVecEnv
        venv = make_vec_env(ENV_ID, n_envs=n_envs, seed=seed, env_kwargs=kwargs, vec_env_cls=cls)
    monitor.mkdir(parents=True, exist_ok=True)
    return VecMonitor(venv, filename=str(monitor / "train"), info_keywords=("failure_reason",))


def _new_monitor_folder(root: Path) -> Path:
    """``root/part<k>``, a fresh folder per (resumed) run: Monitor would overwrite its files."""
    k = len(list(root.glob("part*"))) if root.is_dir() else 0
    return root / f"part{k}"
