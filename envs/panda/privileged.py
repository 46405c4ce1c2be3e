"""A privileged observation channel for the Panda: the true local table and plant appended.

**Privileged: no real controller can have this.** For bounds only (the oracle that builds its
own MuJoCo model from ``envs.panda.model.load_panda_model`` with these parameters):

| index | field                  | meaning                                             | unit |
|-------|------------------------|-----------------------------------------------------|------|
| 39    | `wall_stiffness_local` | K_e(y) at the tool tip's y (``envs.wall``)          | N/m  |
| 40    | `wall_position_now`    | z_e(t), where the table's surface is now            | m    |
| 41    | `wall_velocity_now`    | ż_e(t), its velocity                                | m/s  |
| 42    | `payload_mass`         | the payload at the tool tip                         | kg   |
| 43–49 | `link_mass_scale`      | the factors on links 1–7's masses and inertias      |      |
| 50    | `joint_friction`       | Coulomb friction on every joint                     | N·m  |

The table's entries are computed from the observation (y, t) and the episode's wall row with
``envs.wall``'s kernels (the law's one home); the first 39 entries, rewards and infos are the
wrapped env's. ``PrivilegedPandaWall`` wraps the single env, ``PrivilegedPandaWallVector`` the
native vector env (row ``i`` equals the single wrapper around sub-env ``i``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from forcetrack.envs.jit import njit
from forcetrack.envs.panda.model import N_JOINTS
from forcetrack.envs.panda.observation import OBS_DIM, TIME, X
from forcetrack.envs.panda.plant import PandaPlant
from forcetrack.envs.privileged import (
    ExtendedObservation,
    ExtendedObservationVector,
    extended_box,
)
from forcetrack.envs.wall import local_stiffness, wall_motion

PRIVILEGED_FIELDS = (
    "wall_stiffness_local",
    "wall_position_now",
    "wall_velocity_now",
    "payload_mass",
    "link_mass_scale",
    "joint_friction",
)
N_PLANT_TRUTH = 2 + N_JOINTS  # payload, 7 scales, joint friction
PRIVILEGED_OBS_DIM = OBS_DIM + 3 + N_PLANT_TRUTH  # 51
_Y = X.start + 1


def plant_truth(plant: PandaPlant) -> np.ndarray:
    """[payload_mass, link_mass_scale × 7, joint_friction] of ``plant``."""
    scale = plant.link_mass_scale or (1.0,) * N_JOINTS
    return np.array([plant.payload_mass, *scale, plant.joint_friction])


@njit(cache=True, error_model="numpy")
def write_privileged(obs: np.ndarray, wall: np.ndarray, truth: np.ndarray, out: np.ndarray) -> None:
    """``out`` (n, 51) = each row of ``obs`` (n, 39), its true local table (K_e(y), z_e(t),
    ż_e(t)) from ``wall[i]`` and the plant's truth ``truth[i]``."""
    for i in range(obs.shape[0]):
        for k in range(OBS_DIM):
            out[i, k] = obs[i, k]
        height, velocity = wall_motion(obs[i, TIME], wall[i])
        out[i, OBS_DIM] = local_stiffness(obs[i, _Y], wall[i])
        out[i, OBS_DIM + 1] = height
        out[i, OBS_DIM + 2] = velocity
        for k in range(truth.shape[1]):
            out[i, OBS_DIM + 3 + k] = truth[i, k]


def _extended_box(space: spaces.Box) -> spaces.Box:
    return extended_box(space, OBS_DIM, PRIVILEGED_OBS_DIM)


class PrivilegedPandaWall(ExtendedObservation):
    """``forcetrack/PandaWall-v0`` whose observation also carries the true table and plant
    (PRIVILEGED)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = _extended_box(env.observation_space)
        self._wall = self._truth = np.zeros((1, 0))

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        plant = self.env.unwrapped.plant  # this episode's
        self._wall, self._truth = plant.wall_row()[None, :], plant_truth(plant)[None, :]
        return self._extend(obs), info

    def _extend(self, obs: np.ndarray) -> np.ndarray:
        out = np.empty((1, PRIVILEGED_OBS_DIM))
        write_privileged(np.ascontiguousarray(obs)[None, :], self._wall, self._truth, out)
        return out[0]


class PrivilegedPandaWallVector(ExtendedObservationVector):
    """The native vector env with each row's true table and plant appended (PRIVILEGED);
    autoreset rows get their new plant's."""

    def __init__(self, env: VectorEnv) -> None:
        super().__init__(env)
        if not hasattr(env.unwrapped, "envs"):
            raise ValueError("PrivilegedPandaWallVector needs the native PandaWall vector env")
        self.single_observation_space = _extended_box(env.single_observation_space)
        self.observation_space = batch_space(self.single_observation_space, env.num_envs)

    def _extend(self, obs: np.ndarray) -> np.ndarray:
        rows = self.env.unwrapped.envs
        wall = np.stack([row.physics.wall for row in rows])  # the episode's, kept by the row
        truth = np.stack([plant_truth(row.plant) for row in rows])
        out = np.empty((obs.shape[0], PRIVILEGED_OBS_DIM))
        write_privileged(np.ascontiguousarray(obs), wall, truth, out)
        return out
