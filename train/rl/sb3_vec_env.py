"""An SB3 ``VecEnv`` over a native Gymnasium ``VectorEnv`` (SB3 ships none for Gymnasium 1.x).

SB3's contract differs from Gymnasium's vector API in three ways, which this adapter bridges:

- **reset inside step**: SB3 expects a finished sub-env to be reset within the same ``step``,
  its last observation in ``infos[i]["terminal_observation"]``; the vector env is run with
  ``AutoresetMode.SAME_STEP``, which does exactly that (``info["final_obs"]``).
- **done = terminated or truncated**, with ``infos[i]["TimeLimit.truncated"]`` for a truncation
  that is not also a termination (PPO/SAC bootstrap the value there).
- **a list of per-env info dicts**: built per step, with only what SB3 and its wrappers read
  (``terminal_observation``, ``TimeLimit.truncated``, the keys named in ``info_keys`` on the
  final step, e.g. ``failure_reason`` for ``VecMonitor(info_keywords=...)``), so a step stays
  cheap.

Seeds follow SB3: ``seed(s)`` makes the next ``reset()`` seed sub-env ``i`` with ``s + i``.
``get_attr``/``set_attr``/``env_method`` act on the vector env itself (its attributes are the
batch's) and return one value per requested index, as SB3's wrappers expect.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)


class NativeVecEnv(VecEnv):
    """SB3 ``VecEnv`` view of a Gymnasium ``VectorEnv`` built with ``AutoresetMode.SAME_STEP``.

    :param venv: the vector env (its ``metadata["autoreset_mode"]`` must be ``SAME_STEP``)
    :param info_keys: info keys copied into the per-env dict of a sub-env's final step
    """

    def __init__(self, venv: VectorEnv, info_keys: Sequence[str] = ("failure_reason",)) -> None:
        mode = venv.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"venv must use AutoresetMode.SAME_STEP (SB3 resets inside step), got {mode}"
            )
        self.venv = venv
        self.info_keys = tuple(info_keys)
        self.render_mode = getattr(venv, "render_mode", None)
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> VecEnvObs:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options and self._options[0] else None
        obs, _ = self.venv.reset(seed=seeds, options=options)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final_obs, final_info = info["final_obs"], info["final_info"]
            for i in np.flatnonzero(dones):
                entry = infos[i]
                entry["terminal_observation"] = final_obs[i]
                entry["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                for key in self.info_keys:
                    if key in final_info:
                        entry[key] = final_info[key][i]
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._seeds = [seed + i for i in range(self.num_envs)]
        return self._seeds

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    # ------------------------------------------------------------------ helpers
    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
