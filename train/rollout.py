"""Roll a policy out on ``TwoLinkWall-v0`` (through ``gym.make``) and record a trajectory."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the env)
from envs.observation import DX_DES, FORCE, FORCE_DES, TIME, X_DES, Q, X


class Policy(Protocol):
    """What a rollout needs: SB3's ``predict``; ``reset`` and ``trace`` are used when present."""

    def predict(self, observation: np.ndarray, *args: Any, **kwargs: Any) -> tuple: ...


@dataclass
class Trajectory:
    """One episode, one row per control step (the state *after* each step, time ``t``)."""

    t: np.ndarray  # (T,) s
    q: np.ndarray  # (T, 2) rad
    x: np.ndarray  # (T, 2) m, measured end-effector position
    velocity: np.ndarray  # (T, 2) m/s, true end-effector velocity
    x_des: np.ndarray  # (T, 2)
    dx_des: np.ndarray  # (T, 2)
    force: np.ndarray  # (T,) N, true F_x
    force_measured: np.ndarray  # (T,) N
    force_des: np.ndarray  # (T,) N, the task's F_d,x
    torque: np.ndarray  # (T, 2) N·m, applied (after saturation)
    saturated: np.ndarray  # (T,) bool
    mode: np.ndarray  # (T,) controller mode (nan if the policy has no trace)
    command: np.ndarray  # (T, 2) X_c (nan if the policy has no trace)
    force_command: np.ndarray  # (T,) F_d* the controller tracked (nan if no trace)
    theta: np.ndarray  # (T, 2) θ̂ (nan if no trace)
    terminated: bool
    termination_reason: str | None
    wall_position: float  # the true wall of this episode

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def rollout(
    policy: Policy,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    env_id: str = "envs:TwoLinkWall-v0",
) -> Trajectory:
    """Run one episode of ``policy`` from ``env.reset(seed=seed, options=options)``."""
    env = gym.make(env_id, **(env_kwargs or {}))
    obs, _ = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset()
    has_trace = hasattr(policy, "trace")
    horizon = env.spec.max_episode_steps or 10_000
    rows = np.full((horizon, 25), np.nan)
    saturated = np.zeros(horizon, dtype=bool)
    k = 0
    info: dict[str, Any] = {}
    terminated = truncated = False
    while not (terminated or truncated) and k < horizon:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        row = rows[k]
        row[0] = obs[TIME]
        row[1:3], row[3:5] = obs[Q], obs[X]
        row[5:7] = info["ee_velocity"]
        row[7:9], row[9:11] = obs[X_DES], obs[DX_DES]
        row[11], row[12], row[13] = info["contact_force"][0], obs[FORCE][0], obs[FORCE_DES][0]
        row[14:16] = info["applied_torque"]
        saturated[k] = info["torque_saturated"]
        if has_trace:
            trace = policy.trace()
            row[16] = trace.mode[0]
            row[17:19] = trace.command[0]
            row[19] = trace.force_des[0]
            row[20:22] = trace.theta[0]
        k += 1
    rows, saturated = rows[:k], saturated[:k]
    wall = env.unwrapped.plant.wall.position
    env.close()
    return Trajectory(
        t=rows[:, 0],
        q=rows[:, 1:3],
        x=rows[:, 3:5],
        velocity=rows[:, 5:7],
        x_des=rows[:, 7:9],
        dx_des=rows[:, 9:11],
        force=rows[:, 11],
        force_measured=rows[:, 12],
        force_des=rows[:, 13],
        torque=rows[:, 14:16],
        saturated=saturated,
        mode=rows[:, 16],
        command=rows[:, 17:19],
        force_command=rows[:, 19],
        theta=rows[:, 20:22],
        terminated=bool(terminated),
        termination_reason=info.get("termination_reason"),
        wall_position=float(wall),
    )
