"""``gym.make_vec("forcetrack/PandaWall-v0", num_envs=N)``: N Panda arms stepped in one call.

Each row is a ``PandaWallEnv`` (its own MuJoCo model and data, its own generator) whose buffers
(observation, torque, reward terms, contact) are rows of the batch's arrays, so a step is one
loop over the rows' physics (``PandaWallEnv.advance``) with the observations, rewards and infos
already batched: no per-row ``step`` call, wrapper stack or info dict. The result is
``SyncVectorEnv``'s over N ``gym.make`` envs (``TimeLimit`` at 10 s included) bit for bit, with
its three autoreset modes (``tests/test_panda_vector.py``).

Keywords are those of ``PandaWallEnv``: a value is shared by every row, except a ``list`` of
``num_envs`` values, which gives one per row (``wall_stiffness=[300.0, 2000.0, …]``; a vector
value shared by all rows is a tuple or an array, ``q0=(…)``). The batch's spaces are row 0's.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import error
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from forcetrack.envs.checks import check_mapping, check_real_array
from forcetrack.envs.panda.env import PandaWallEnv
from forcetrack.envs.panda.model import N_JOINTS
from forcetrack.envs.panda.observation import OBS_DIM
from forcetrack.envs.panda.step import (
    N_TERMS,
    R_EFFORT,
    R_FORCE,
    R_NORMAL,
    R_TANGENT,
    R_TOTAL,
    STATUS_OK,
    TERMINATION_REASONS,
)
from forcetrack.envs.panda.surface import (
    C_HEIGHT,
    C_IN_CONTACT,
    C_STIFFNESS,
    C_VELOCITY,
    N_CONTACT,
)
from forcetrack.envs.registration import MAX_EPISODE_STEPS
from forcetrack.envs.seeds import seed_list


class PandaWallVectorEnv(VectorEnv):
    """N ``PandaWallEnv`` rows stepped in one call (module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        **kwargs: Any,
    ) -> None:
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            modes = [m.value for m in AutoresetMode]
            raise ValueError(
                f"autoreset_mode must be one of {modes}, got {autoreset_mode!r}"
            ) from None
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = n = num_envs
        self.max_episode_steps = max_episode_steps
        self.envs = [PandaWallEnv(**row) for row in row_keywords(kwargs, n)]
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, n)
        self.action_space = batch_space(first.action_space, n)
        self.render_mode = None
        self._obs = np.zeros((n, OBS_DIM))
        self._torque = np.zeros((n, N_JOINTS))
        self._terms = np.zeros((n, N_TERMS))
        self._contact = np.zeros((n, N_CONTACT))
        self._saturated = np.zeros(n, dtype=np.bool_)
        for i, env in enumerate(self.envs):  # the rows write into the batch's arrays
            env._obs, env._torque, env._terms = self._obs[i], self._torque[i], self._terms[i]
            env.physics.contact = self._contact[i]
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._status = np.zeros(n, dtype=np.int64)
        self._elapsed = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._termination_reward = first._termination_reward
        self._needs_reset = True

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = dict(check_mapping("options", options))
        mask = options.pop("reset_mask", None)
        seeds = seed_list(seed, self.num_envs)
        if mask is None:
            rows = np.arange(self.num_envs)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask'] must be {self.num_envs} bools, "
                                 f"got {mask!r}")  # fmt: skip
            rows = np.flatnonzero(mask)
        for i in rows:
            self._reset_row(i, seeds[i], options)
        self._autoreset[rows] = False
        self._needs_reset = False
        return self._obs.copy(), self._info(rows)

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._needs_reset:
            raise error.ResetNeeded("Cannot call step() before calling reset()")
        n = self.num_envs
        actions = check_real_array("actions", actions)
        if actions.shape != (n, N_JOINTS):
            raise ValueError(f"actions must have shape ({n}, {N_JOINTS}), got {actions.shape}")
        resetting = self._autoreset.copy()
        if resetting.any() and self.autoreset_mode == AutoresetMode.DISABLED:
            rows = np.flatnonzero(resetting).tolist()
            raise error.ResetNeeded(f"sub-envs {rows} have finished and autoreset is disabled: "
                                    "reset them (options={'reset_mask': ...})")  # fmt: skip
        envs = self.envs
        if resetting.any():  # NEXT_STEP: this step resets those rows, as SyncVectorEnv does
            status = [
                self._reset_row(i, None, {}) if resetting[i] else env.advance(action)
                for i, (env, action) in enumerate(zip(envs, actions, strict=True))
            ]
        else:
            status = [env.advance(action) for env, action in zip(envs, actions, strict=True)]
        self._status[:] = status
        stepped = ~resetting
        ok = self._status == STATUS_OK
        # The rows' rewards are in their terms (rows of the batch's), a termination's is −H.
        np.copyto(self._rewards, np.where(ok, self._terms[:, R_TOTAL], self._termination_reward))
        self._rewards[resetting] = 0.0
        np.logical_and(~ok, stepped, out=self._terminated)
        self._elapsed += stepped
        np.logical_and(self._elapsed >= self.max_episode_steps, stepped, out=self._truncated)
        self._saturated[:] = [env._saturated for env in envs]
        np.logical_or(self._terminated, self._truncated, out=self._autoreset)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and self._autoreset.any():
            return self._same_step_autoreset()
        return (
            self._obs.copy(),
            self._rewards.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            self._info(None, self._status),
        )

    def _same_step_autoreset(self) -> tuple:
        """SAME_STEP: the finished rows' last observation and info go to ``final_obs`` /
        ``final_info``, and they are reset within this step, as ``SyncVectorEnv`` does."""
        done = self._autoreset.copy()
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(done):
            final_obs[i] = self._obs[i].copy()
        final_info = self._info(np.flatnonzero(done), self._status)
        for i in np.flatnonzero(done):
            self._reset_row(i, None, {})
        self._autoreset[:] = False
        info = self._info(None, np.where(done, STATUS_OK, self._status))
        extra = {"final_obs": final_obs, "_final_obs": done, "final_info": final_info,
                 "_final_info": done}  # fmt: skip
        # SyncVectorEnv's key order: the first row's keys first.
        info = {**extra, **info} if done[0] else {**info, **extra}
        return (self._obs.copy(), self._rewards.copy(), self._terminated.copy(),
                self._truncated.copy(), info)  # fmt: skip

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        return tuple(env.np_random for env in self.envs)

    # ------------------------------------------------------------------ helpers
    def _reset_row(self, i: int, seed: int | None, options: dict[str, Any]) -> int:
        """Reset row ``i``; ``STATUS_OK`` (the status a reset row reports)."""
        env = self.envs[i]
        env.reset(seed=seed, options=options)  # configure() keeps the rows' buffers
        self._elapsed[i] = 0
        self._saturated[i] = False
        self._status[i] = STATUS_OK
        return STATUS_OK

    def _info(self, rows: np.ndarray | None, status: np.ndarray | None = None) -> dict[str, Any]:
        """What ``SyncVectorEnv`` builds from the rows' ``PandaWallEnv`` infos (``rows``: those
        that gave one; None: all), with ``termination_reason`` where ``status`` says."""
        n = self.num_envs
        mask = np.ones(n, dtype=np.bool_)
        if rows is not None:
            mask[:] = False
            mask[rows] = True

        def masked(values: np.ndarray) -> np.ndarray:
            out = np.zeros_like(values)
            out[mask] = values[mask]
            return out

        contact = self._contact
        time = np.array([env.time for env in self.envs])
        info: dict[str, Any] = {}
        columns = {
            "time": time,
            "contact_force": contact[:, 0:3],
            "in_contact": contact[:, C_IN_CONTACT] > 0.5,
            "applied_torque": self._torque,
            "torque_saturated": self._saturated,
            "reward_force": self._terms[:, R_FORCE],
            "reward_position_normal": self._terms[:, R_NORMAL],
            "reward_position_tangent": self._terms[:, R_TANGENT],
            "reward_effort": self._terms[:, R_EFFORT],
            "surface_stiffness": contact[:, C_STIFFNESS],
            "surface_height": contact[:, C_HEIGHT],
            "surface_velocity": contact[:, C_VELOCITY],
        }
        for key, values in columns.items():
            info[key] = masked(np.ascontiguousarray(values))
            info[f"_{key}"] = mask.copy()
        if status is not None:
            failed = mask & (status != STATUS_OK)
            if failed.any():
                reasons = np.full(n, None, dtype=object)
                for i in np.flatnonzero(failed):
                    reasons[i] = TERMINATION_REASONS[int(status[i])]
                info["termination_reason"] = reasons
                info["_termination_reason"] = failed
        return info


def row_keywords(kwargs: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Each row's keywords: a ``list`` value gives one per row (it must have ``n``), any other
    value is shared."""
    per_row = {key: value for key, value in kwargs.items() if isinstance(value, list)}
    for key, values in per_row.items():
        if len(values) != n:
            raise ValueError(
                f"{key}: a list gives one value per sub-env, so it needs num_envs={n} values, "
                f"got {len(values)} (a value shared by all is a tuple or an array)"
            )
    return [{**kwargs, **{key: values[i] for key, values in per_row.items()}} for i in range(n)]
