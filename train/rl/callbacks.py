"""Training callbacks of ``forcetrack train`` (stable-baselines3), one class per concern.

- ``ValidationEvalCallback``: SB3's ``EvalCallback`` on the validation set, re-seeded before every
  evaluation (the same episodes each time) and continuing its history when a run is resumed;
- ``FailureRateLogger``: the fraction of training episodes that ended in each failure;
- ``SaveBestWithStatistics``: a new best model and the ``VecNormalize`` statistics that go with
  it, statistics first, each file atomic (``best/best_model.zip`` + ``best/vecnormalize.npz``);
- ``AtomicCheckpointCallback``: checkpoints every ``save_freq`` calls, written atomically with their
  statistics (and replay buffer) as plain arrays (``train.rl.run_folder.save_checkpoint``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback


class ValidationEvalCallback(EvalCallback):
    """``EvalCallback`` that re-seeds its env before every evaluation.

    :param eval_env: the validation env (one episode per sub-env)
    :param seed: the seed given to ``eval_env.seed`` before each evaluation
    :param resume_from: ``evaluations.npz`` of the run being resumed, or ``None``; its history up
        to ``start_steps`` is kept, and so is the best mean reward so far (a resumed run must not
        release a worse model than the one it already had)
    :param start_steps: the agent steps of the checkpoint the run resumes from
    :param kwargs: passed to ``EvalCallback``
    """

    def __init__(
        self,
        eval_env: Any,
        seed: int,
        resume_from: Path | None = None,
        start_steps: int = 0,
        **kwargs: Any,
    ) -> None:
        super().__init__(eval_env, **kwargs)
        self.seed = seed
        self.resume_from = resume_from
        self.start_steps = start_steps

    def _init_callback(self) -> None:
        super()._init_callback()
        if self.resume_from is None or not self.resume_from.is_file():
            return
        data = np.load(self.resume_from)
        keep = data["timesteps"] <= self.start_steps
        self.evaluations_timesteps = data["timesteps"][keep].tolist()
        self.evaluations_results = data["results"][keep].tolist()
        self.evaluations_length = data["ep_lengths"][keep].tolist()
        if keep.any():
            self.best_mean_reward = float(np.max(data["results"][keep].mean(axis=1)))

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.seed)
        return super()._on_step()


class FailureRateLogger(BaseCallback):
    """Logs ``rollout/failure_rate`` and ``rollout/failures_<reason>`` after each rollout.

    Reads ``infos[i]["failure_reason"]`` of the finished episodes (the residual env's
    ``failure_reason``, copied by the VecEnv adapter or ``VecMonitor`` on the final step).
    """

    def __init__(self) -> None:
        super().__init__()
        self.episodes = 0
        self.failures: dict[str, int] = {}

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done:
                self.episodes += 1
                reason = info.get("failure_reason")
                if reason:
                    self.failures[reason] = self.failures.get(reason, 0) + 1
        return True

    def _on_rollout_end(self) -> None:
        if self.episodes:
            total = sum(self.failures.values())
            self.logger.record("rollout/failure_rate", total / self.episodes)
            for reason, count in self.failures.items():
                self.logger.record(f"rollout/failures_{reason}", count / self.episodes)
        self.episodes, self.failures = 0, {}


class SaveBestWithStatistics(BaseCallback):
    """Saves ``EvalCallback``'s new best model with the training ``VecNormalize``'s statistics.

    Used as ``callback_on_new_best`` with ``best_model_save_path=None``: SB3 would save the model
    non-atomically and before the statistics, so a kill in between paired them wrongly.

    :param venv: the training ``VecNormalize``
    :param path: the model's path (``best/best_model.zip``)
    """

    def __init__(self, venv: Any, path: Path) -> None:
        super().__init__()
        self.venv = venv
        self.path = Path(path)

    def _on_step(self) -> bool:
        from forcetrack.train.rl.run_folder import save_model

        save_model(self.model, self.venv, self.path)
        return True


class AtomicCheckpointCallback(BaseCallback):
    """A checkpoint every ``save_freq`` calls (SB3's ``CheckpointCallback``'s names, ``.npz``
    statistics), each file written through a rename: a kill never leaves a half checkpoint."""

    def __init__(self, save_freq: int, folder: Path, prefix: str) -> None:
        super().__init__()
        self.save_freq = save_freq
        self.folder = Path(folder)
        self.prefix = prefix

    def _on_step(self) -> bool:
        from forcetrack.train.rl.run_folder import save_checkpoint

        if self.n_calls % self.save_freq == 0:
            save_checkpoint(
                self.model, self.model.get_vec_normalize_env(), self.folder, self.prefix
            )
        return True
