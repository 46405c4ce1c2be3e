"""Episodes of a policy on ``forcetrack/PandaWall-v0``, as the metrics' ``Trajectory``.

- ``rollout_panda``: one episode through ``gym.make`` (any policy, the privileged bound too).
- ``rollout_panda_batch``: the first episode of many (env keywords, reset options, seed) runs at
  once, in one native vector env (``envs.panda.vector``) with the policy predicting on the whole
  (n, 39) batch (``train.rollout.run_first_episodes``, the two-link batch's loop) — for the
  batched n-joint controllers. Each row reproduces ``rollout_panda`` bit for bit.

The metrics (``train.metrics``) and the failure monitor (``envs.failure``) are stated along a
wall normal x, the task's wall at ``TASK_WALL``, and a tangent y. The Panda's trajectory is
written in those terms so one definition scores both arms: x = ``TASK_WALL`` + the depth below
the task's nominal table (−n·(X − X_table)), y = the slide's coordinate (world y); the force is
the true normal force n·F, the measured and desired ones their n components; the torques are all
seven. Its files are the two-link arm's (``runs.json``, the summaries)."""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from forcetrack.envs.failure import TASK_WALL
from forcetrack.envs.panda.observation import DX, DX_DES, FORCE, FORCE_DES, TIME, X_DES, X
from forcetrack.policies.protocol import Policy
from forcetrack.train.rollout import (
    N_COLUMNS,
    Trajectory,
    _trajectory,
    batch_horizon,
    checked_action,
    run_first_episodes,
)

PANDA_ENV = "forcetrack/PandaWall-v0"
N_TORQUES = 7
Run = tuple[dict[str, Any], dict[str, Any], int]  # (env keywords, reset options, seed)


def _normal_coordinates(values: np.ndarray, height: float | np.ndarray) -> np.ndarray:
    """(x, y) of world points (…, 3) in the metrics' frame: depth below the nominal table
    ``height`` + TASK_WALL, and the slide's coordinate."""
    out = np.empty((*values.shape[:-1], 2))
    out[..., 0] = TASK_WALL + (height - values[..., 2])
    out[..., 1] = values[..., 1]
    return out


@dataclass
class _Recorder:
    """The recorded steps of one episode (``rows`` (T, N_COLUMNS)) or of a batch's rows
    (time-major: (T, n, N_COLUMNS)); ``height``: the nominal table of each (a float or (n,))."""

    rows: np.ndarray
    torques: np.ndarray
    saturated: np.ndarray
    height: float | np.ndarray

    @classmethod
    def allocate(cls, horizon: int, height: float | np.ndarray) -> _Recorder:
        batch = np.shape(height)  # () for one episode, (n,) for a batch
        return cls(
            np.full((horizon, *batch, N_COLUMNS), np.nan),
            np.full((horizon, *batch, N_TORQUES), np.nan),
            np.zeros((horizon, *batch), dtype=bool),
            height,
        )

    def record(self, k: int, obs: np.ndarray, info: dict[str, Any]) -> None:
        """Step ``k`` from the observation(s) after it and its info (arrays over rows)."""
        r, height = self.rows[k], self.height
        r[..., 0] = obs[..., TIME]
        r[..., 3:5] = _normal_coordinates(obs[..., X], height)
        r[..., 5], r[..., 6] = -obs[..., DX][..., 2], obs[..., DX][..., 1]
        r[..., 7:9] = _normal_coordinates(obs[..., X_DES], height)
        r[..., 9], r[..., 10] = -obs[..., DX_DES][..., 2], obs[..., DX_DES][..., 1]
        r[..., 11] = np.asarray(info["contact_force"])[..., 2]
        r[..., 12], r[..., 13] = obs[..., FORCE][..., 2], obs[..., FORCE_DES][..., 2]
        self.torques[k] = info["applied_torque"]
        self.saturated[k] = info["torque_saturated"]

    def trajectory(
        self, steps: int, terminated: bool, reason: str | None, true_height: float,
        row: int | None = None,
    ) -> Trajectory:  # fmt: skip
        """The first ``steps`` of the episode (of batch row ``row``), its true table at
        ``true_height``."""
        at = slice(None, steps) if row is None else (slice(None, steps), row)
        height = self.height if row is None else self.height[row]
        wall = TASK_WALL + (height - true_height)
        trajectory = _trajectory(self.rows[at], self.saturated[at], terminated, reason, wall)
        trajectory.torque = self.torques[at]  # all seven (the metrics take the largest per step)
        return trajectory


def _episode_env(env: Any, policy: Policy, privileged_wrapper: Any) -> Any:
    """``env`` wrapped for a bound that reads the true table and plant."""
    return privileged_wrapper(env) if getattr(policy, "privileged", False) else env


def rollout_panda(
    policy: Policy,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    env_id: str = PANDA_ENV,
) -> Trajectory:
    """Run one episode from ``env.reset(seed=seed, options=options)``."""
    from forcetrack.envs.panda.privileged import PrivilegedPandaWall

    env = _episode_env(gym.make(env_id, **dict(env_kwargs or {})), policy, PrivilegedPandaWall)
    obs, _ = env.reset(seed=seed, options=options)
    policy.reset()
    height = env.unwrapped.task.surface_height
    recorder = _Recorder.allocate(env.spec.max_episode_steps or 10_000, height)
    info: dict[str, Any] = {}
    terminated = truncated = False
    k = 0
    while not (terminated or truncated) and k < len(recorder.rows):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(checked_action(action, (N_TORQUES,)))
        recorder.record(k, obs, info)
        k += 1
    true_height = env.unwrapped.plant.wall.position
    env.close()
    return recorder.trajectory(k, terminated, info.get("termination_reason"), true_height)


def vector_keywords(runs: Sequence[Run]) -> dict[str, Any]:
    """The vector env's keywords for the runs' env keywords: one list of per-row values for each
    key any run sets (a row that does not set it gets ``PandaWallEnv``'s default), and the one
    ``max_episode_steps`` they share (``ValueError`` if they differ: one ``TimeLimit`` a batch)."""
    from forcetrack.envs.panda.env import PandaWallEnv
    from forcetrack.envs.panda.plant import PLANT_DEFAULTS

    parameters = inspect.signature(PandaWallEnv).parameters.items()
    defaults = {name: p.default for name, p in parameters if p.kind != p.VAR_KEYWORD}
    defaults.update(PLANT_DEFAULTS)
    rows = [dict(kwargs or {}) for kwargs, _, _ in runs]
    limits = {row.pop("max_episode_steps", None) for row in rows}
    if len(limits) > 1:
        raise ValueError(f"max_episode_steps: the runs of one batch share one, got {limits}")
    keys = dict.fromkeys(key for row in rows for key in row)
    keywords: dict[str, Any] = {k: [row.get(k, defaults.get(k)) for row in rows] for k in keys}
    limit = limits.pop()
    if limit is not None:
        keywords["max_episode_steps"] = limit
    return keywords


def _reset_runs(vector: Any, runs: Sequence[Run]) -> np.ndarray:
    """Reset row i as ``rollout_panda`` resets its env: ``seed`` i with run i's options (the rows
    sharing an options object in one masked reset); the batch's observations."""
    n = len(runs)
    seeds = [seed for _, _, seed in runs]
    groups: dict[int, list[int]] = {}
    for i, (_, options, _) in enumerate(runs):
        groups.setdefault(id(options), []).append(i)
    obs = np.empty(0)
    for rows in groups.values():
        mask = np.zeros(n, dtype=bool)
        mask[rows] = True
        options = dict(runs[rows[0]][1] or {})
        obs, _ = vector.reset(seed=seeds, options={**options, "reset_mask": mask})
    return obs


def rollout_panda_batch(policy: Policy, runs: Sequence[Run], threads: int = 1) -> list[Trajectory]:
    """The first episode of each ``(env_kwargs, options, seed)`` run, all in one vector env of
    ``threads`` row threads; ``policy.predict`` gets the whole (n, 39) batch each step."""
    from forcetrack.envs.panda.privileged import PrivilegedPandaWallVector

    n = len(runs)
    vector = gym.make_vec(PANDA_ENV, num_envs=n, threads=threads, **vector_keywords(runs))
    vector = _episode_env(vector, policy, PrivilegedPandaWallVector)
    obs = _reset_runs(vector, runs)
    envs = vector.unwrapped.envs
    heights = np.array([env.task.surface_height for env in envs])
    true_heights = [env.plant.wall.position for env in envs]  # before any autoreset replaces it
    recorder = _Recorder.allocate(batch_horizon(vector), heights)
    try:
        ends = run_first_episodes(policy, vector, obs, N_TORQUES, recorder.record)
    finally:  # a policy's bad action too: the rows' MuJoCo models and any row threads go
        vector.close()
    return [
        recorder.trajectory(int(steps), bool(ended), reason, true_height, i)
        for i, (steps, ended, reason, true_height) in enumerate(
            zip(ends.length, ends.terminated, ends.reasons, true_heights, strict=True)
        )
    ]
