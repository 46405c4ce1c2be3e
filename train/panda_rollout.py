"""One episode of a policy on ``forcetrack/PandaWall-v0``, as the metrics' ``Trajectory``.

The metrics (``train.metrics``) and the failure monitor (``envs.failure``) are stated along a
wall normal x, the task's wall at ``TASK_WALL``, and a tangent y. The Panda's trajectory is
written in those terms so one definition scores both arms: x = ``TASK_WALL`` + the depth below
the task's nominal table (−n·(X − X_table)), y = the slide's coordinate (world y); the force is
the true normal force n·F, the measured and desired ones their n components; the torques are all
seven. Its files are the two-link arm's (``runs.json``, the summaries)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from forcetrack.envs.failure import TASK_WALL
from forcetrack.envs.panda.observation import DX, DX_DES, FORCE, FORCE_DES, TIME, X_DES, X
from forcetrack.policies.protocol import Policy
from forcetrack.train.rollout import N_COLUMNS, Trajectory, _trajectory, checked_action

PANDA_ENV = "forcetrack/PandaWall-v0"
N_TORQUES = 7


def _normal_coordinates(values: np.ndarray, height: float) -> tuple[float, float]:
    """(x, y) of a world point in the metrics' frame: depth below the nominal table + TASK_WALL,
    and the slide's coordinate."""
    return TASK_WALL + (height - values[2]), values[1]


def rollout_panda(
    policy: Policy,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    env_id: str = PANDA_ENV,
) -> Trajectory:
    """Run one episode from ``env.reset(seed=seed, options=options)``."""
    env = gym.make(env_id, **dict(env_kwargs or {}))
    if getattr(policy, "privileged", False):  # a bound that reads the true table and plant
        from forcetrack.envs.panda.privileged import PrivilegedPandaWall

        env = PrivilegedPandaWall(env)
    obs, _ = env.reset(seed=seed, options=options)
    policy.reset()
    height = env.unwrapped.task.surface_height
    horizon = env.spec.max_episode_steps or 10_000
    rows = np.full((horizon, N_COLUMNS), np.nan)
    torques = np.full((horizon, N_TORQUES), np.nan)
    saturated = np.zeros(horizon, dtype=bool)
    info: dict[str, Any] = {}
    terminated = truncated = False
    k = 0
    while not (terminated or truncated) and k < horizon:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(checked_action(action, (N_TORQUES,)))
        r = rows[k]
        r[0] = obs[TIME]
        r[3:5] = _normal_coordinates(obs[X], height)
        r[5], r[6] = -obs[DX][2], obs[DX][1]
        r[7:9] = _normal_coordinates(obs[X_DES], height)
        r[9], r[10] = -obs[DX_DES][2], obs[DX_DES][1]
        r[11] = info["contact_force"][2]
        r[12], r[13] = obs[FORCE][2], obs[FORCE_DES][2]
        torques[k] = info["applied_torque"]
        saturated[k] = info["torque_saturated"]
        k += 1
    true_height = env.unwrapped.plant.wall.position
    env.close()
    wall = TASK_WALL + (height - true_height)
    reason = info.get("termination_reason")
    trajectory = _trajectory(rows[:k], saturated[:k], terminated, reason, wall)
    trajectory.torque = torques[:k]  # all seven (the metrics take the largest per step)
    return trajectory
