"""A privileged observation channel: the true local wall appended to the observation.

**Privileged: no real controller can have this.** The three extra entries are read from the
simulator's truth, not measured:

| index | field                  | meaning                                            | unit |
|-------|------------------------|----------------------------------------------------|------|
| 19    | `wall_stiffness_local` | K_e(y) at the end-effector's y (``envs.wall``)     | N/m  |
| 20    | `wall_position_now`    | x_e(t), where the wall's surface is now            | m    |
| 21    | `wall_velocity_now`    | ẋ_e(t), its velocity                               | m/s  |

They exist to compute *bounds*: ``annpftic-oracle`` (``train.registry``) is annpftic-robust with
its wall estimate replaced by these, entering the way a perfect estimate would: x_e(t) and ẋ_e(t)
directly, K_e(y) through robust's transfer (a drop at once, a rise low-passed with its
``blend_time``, each change handed over bumplessly, R3; ``policies.wall_update``,
docs/surfaces.md). It tells how much estimation costs on each scenario.

- ``PrivilegedWall``: a ``gym.Wrapper`` around ``forcetrack/TwoLinkWall-v0`` (observation (22,)).
- ``PrivilegedWallVector``: the same around the native vector env (``TwoLinkWallVectorEnv``,
  observation (n, 22)); sub-env ``i`` of it equals ``PrivilegedWall`` around sub-env ``i``.

The entries are a function of the observation (y, t) and of the episode's plant row, so the
wrappers compute them with ``envs.wall``'s kernels (the one home of the wall's law) and change
nothing else: the first 19 entries, rewards and infos are the wrapped env's.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space

from forcetrack.envs.jit import njit
from forcetrack.envs.observation import OBS_DIM, TIME, X
from forcetrack.envs.wall import local_stiffness, wall_motion

PRIVILEGED_FIELDS = ("wall_stiffness_local", "wall_position_now", "wall_velocity_now")
WALL_STIFFNESS_LOCAL = OBS_DIM  # 19
WALL_POSITION_NOW = OBS_DIM + 1  # 20
WALL_VELOCITY_NOW = OBS_DIM + 2  # 21
PRIVILEGED_OBS_DIM = OBS_DIM + len(PRIVILEGED_FIELDS)  # 22
_Y = X.start + 1


@njit(cache=True, error_model="numpy")
def write_privileged_wall(obs: np.ndarray, plant: np.ndarray, out: np.ndarray) -> None:
    """``out`` (n, 22) = each row of ``obs`` (n, 19) followed by its true local wall (K_e(y),
    x_e(t), ẋ_e(t)) from the plant row ``plant[i]`` (``envs.config.P_*``)."""
    for i in range(obs.shape[0]):
        for k in range(OBS_DIM):
            out[i, k] = obs[i, k]
        position, velocity = wall_motion(obs[i, TIME], plant[i])
        out[i, WALL_STIFFNESS_LOCAL] = local_stiffness(obs[i, _Y], plant[i])
        out[i, WALL_POSITION_NOW] = position
        out[i, WALL_VELOCITY_NOW] = velocity


def extended_box(space: spaces.Box, obs_dim: int, privileged_dim: int) -> spaces.Box:
    """A privileged channel's observation space: a plant's (``obs_dim``,) box extended to
    ``privileged_dim`` entries (one home for both plants)."""
    if not isinstance(space, spaces.Box) or space.shape != (obs_dim,):
        raise ValueError(f"the privileged channel needs the ({obs_dim},) observation, got {space}")
    return spaces.Box(-np.inf, np.inf, shape=(privileged_dim,), dtype=np.float64)


def _extended_box(space: spaces.Box) -> spaces.Box:
    return extended_box(space, OBS_DIM, PRIVILEGED_OBS_DIM)


class ExtendedObservation(gym.Wrapper):
    """A single env whose observation is its own with privileged entries appended by
    ``_extend`` (one home for both plants' privileged wrappers; ``reset`` is each plant's: it
    reads that episode's truth)."""

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._extend(obs), reward, terminated, truncated, info

    def _extend(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class PrivilegedWall(ExtendedObservation):
    """``forcetrack/TwoLinkWall-v0`` whose observation also carries the true local wall
    (PRIVILEGED)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = _extended_box(env.observation_space)
        self._plant_row = np.zeros((1, 0))

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._plant_row = self.env.unwrapped.plant.to_array()[None, :]  # this episode's
        return self._extend(obs), info

    def _extend(self, obs: np.ndarray) -> np.ndarray:
        out = np.empty((1, PRIVILEGED_OBS_DIM))
        write_privileged_wall(
            np.ascontiguousarray(obs, dtype=np.float64)[None, :], self._plant_row, out
        )
        return out[0]


class ExtendedObservationVector(VectorWrapper):
    """A vector env whose observations are its own with privileged entries appended by
    ``_extend`` (one home for both plants' privileged vector wrappers)."""

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return self._extend(obs), info

    def step(self, actions: Any) -> tuple[np.ndarray, Any, Any, Any, dict[str, Any]]:
        obs, rewards, terminated, truncated, info = self.env.step(actions)
        return self._extend(obs), rewards, terminated, truncated, info

    def _extend(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class PrivilegedWallVector(ExtendedObservationVector):
    """The native vector env (``gym.make_vec("forcetrack/TwoLinkWall-v0", …)``) whose
    observations also carry each sub-env's true local wall (PRIVILEGED); autoreset rows get
    their new plant's."""

    def __init__(self, env: VectorEnv) -> None:
        super().__init__(env)
        if not hasattr(env.unwrapped, "plant_parameters"):
            raise ValueError("PrivilegedWallVector needs the native TwoLinkWall vector env")
        self.single_observation_space = _extended_box(env.single_observation_space)
        self.observation_space = batch_space(self.single_observation_space, env.num_envs)

    def _extend(self, obs: np.ndarray) -> np.ndarray:
        out = np.empty((obs.shape[0], PRIVILEGED_OBS_DIM))
        write_privileged_wall(obs, self.env.unwrapped.plant_parameters, out)
        return out
