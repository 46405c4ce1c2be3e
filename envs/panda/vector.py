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

import itertools
import os
import weakref
from concurrent.futures import ThreadPoolExecutor
from typing import Any, ClassVar

import numpy as np
from gymnasium import error
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from forcetrack.envs.checks import check_mapping, check_real_array
from forcetrack.envs.jit import njit
from forcetrack.envs.panda import native
from forcetrack.envs.panda.env import PandaPhysics, PandaWallEnv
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
        threads: int | str = 1,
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
        self._steps = np.zeros(n, dtype=np.int64)  # the rows' step indices (their time / dt)
        self._dt = np.array([env.dt for env in self.envs])
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._active = np.ones(n, dtype=np.bool_)
        self._no_rows = np.zeros(n, dtype=np.bool_)
        self._termination_reward = first._termination_reward
        self.threads = resolve_threads(threads, n)
        self._native = self._native_tables() if native.available() else None
        self._native_data: list[Any] = [None] * n
        self._noisy_rows: list[int] = []  # the rows with sensor noise (``_native_row``)
        self._seen_replacements = -1  # PandaPhysics.replacements when the rows were checked
        self._workers = self._row_workers()
        # Without the compiled loop, rows in contiguous chunks, one per Python thread (MuJoCo's
        # calls and the nogil kernels release the GIL; each row's generator is its own).
        self._pool = self._python_pool()
        bounds = np.linspace(0, n, self.threads + 1).astype(int)
        self._bounds = list(itertools.pairwise(bounds.tolist()))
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
        any_resetting = bool(resetting.any())
        if any_resetting and self.autoreset_mode == AutoresetMode.DISABLED:
            rows = np.flatnonzero(resetting).tolist()
            raise error.ResetNeeded(f"sub-envs {rows} have finished and autoreset is disabled: "
                                    "reset them (options={'reset_mask': ...})")  # fmt: skip
        envs = self.envs
        if self._native is not None and (any_resetting or self._pool is not None):
            self._sync_rows()
        if any_resetting:  # NEXT_STEP: this step resets those rows, as SyncVectorEnv does
            status = [
                self._reset_row(i, None, {}) if resetting[i] else env.advance(action)
                for i, (env, action) in enumerate(zip(envs, actions, strict=True))
            ]
        elif self._native is not None:
            return self._step_native(actions)
        elif self._pool is not None:
            status = [
                s for part in self._pool.map(_advance_rows, self._chunks(actions)) for s in part
            ]
        else:
            status = _advance_rows((envs, actions))
        self._steps[:] = [env._step_index for env in envs]
        self._saturated[:] = [env._saturated for env in envs]
        return self._finish_step(status, resetting)

    def _finish_step(self, status: Any, resetting: np.ndarray, any_failed: bool = True) -> tuple:
        """The batch's rewards, terminations, truncations and infos from the rows' codes (the
        rows' step counts and saturation flags already in ``_steps``, ``_saturated``;
        ``any_failed`` False: no row's code is a termination, so no reason to look up)."""
        self._status[:] = status
        settle(self._status, self._terms, resetting, self._termination_reward,
               self.max_episode_steps, self._elapsed, self._rewards, self._terminated,
               self._truncated, self._autoreset)  # fmt: skip
        if self.autoreset_mode == AutoresetMode.SAME_STEP and self._autoreset.any():
            return self._same_step_autoreset()
        return (
            self._obs.copy(),
            self._rewards.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            self._info(None, self._status if any_failed else None),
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
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        if self._workers is not None:
            self._workers.close()
            self._workers = None

    # ------------------------------------------------------------------ the compiled loop
    def _native_tables(self) -> dict[str, np.ndarray]:
        """The batch's per-row constants and MuJoCo addresses for ``native.step_rows``."""
        n, envs = self.num_envs, self.envs
        return {
            "pointers": np.zeros((n, native.N_POINTERS), dtype=np.uint64),
            "limits": np.array([env.torque_limit for env in envs]),
            "substeps": np.ones(n, dtype=np.int64),
            "dt": np.array([env.dt for env in envs]),
            "max_speed": np.array([env.max_joint_speed for env in envs]),
            "wall": np.zeros((n, envs[0].physics.wall.size)),
            "task": np.zeros((n, envs[0]._task_row.size)),
            "weights": np.array([env._weights for env in envs]),
            "noise": np.zeros((n, 3)),
            "noise_std": np.zeros(n),
            "clipped": np.zeros(n, dtype=np.int64),
            "actions": np.zeros((n, N_JOINTS)),
            "time": np.zeros(n),
        }

    def _kernel_args(self) -> tuple[np.ndarray, ...]:
        """``native.step_rows``' arguments: the tables' and the batch's persistent arrays."""
        t = self._native
        return (
            t["pointers"], t["actions"], t["limits"], t["substeps"], t["time"], t["dt"],
            t["max_speed"], t["wall"], self._contact, t["noise"], t["task"], self._obs,
            self._torque, t["weights"], self._terms, self._active, t["clipped"], self._status,
        )  # fmt: skip

    def _row_workers(self) -> native.RowWorkers | None:
        """With ``threads`` > 1, the compiled loop's other threads (``native.RowWorkers``)."""
        if self._native is None or self.threads == 1:
            return None
        workers = native.RowWorkers(self.threads - 1, self._kernel_args())
        weakref.finalize(self, workers.close)  # an env dropped unclosed stops its threads too
        return workers

    def _check_pointers(self) -> None:
        """Refresh the rows whose MuJoCo data was replaced behind the batch's back (a row env
        reset directly): the table must never address a stale data."""
        self._seen_replacements = PandaPhysics.replacements
        for i, (env, data) in enumerate(zip(self.envs, self._native_data, strict=True)):
            if env.physics.data is not data:
                self._native_row(i)
                self._steps[i] = env._step_index  # its new episode's
                self._elapsed[i] = 0

    def _native_row(self, i: int) -> None:
        """Row ``i``'s entries after its reset (a new MjData, plant and task)."""
        if self._native is None:
            return
        env, tables = self.envs[i], self._native
        tables["pointers"][i] = native.row_pointers(env.physics)
        self._native_data[i] = env.physics.data  # keeps the addressed data alive
        tables["substeps"][i] = env.physics.substeps
        tables["wall"][i] = env.physics.wall
        tables["task"][i] = env._task_row
        tables["noise_std"][i] = env.plant.force_noise_std
        self._noisy_rows = np.flatnonzero(tables["noise_std"]).tolist()

    def _step_native(self, actions: np.ndarray) -> tuple:
        """``step`` for rows that all step (no autoreset due): one pass of the compiled loop
        (``native.kernels``), on this thread or shared with the row workers."""
        envs, tables = self.envs, self._native
        if PandaPhysics.replacements != self._seen_replacements:  # some env got a new data
            self._check_pointers()
        if not np.isfinite(actions).all():
            raise ValueError("actions must be finite")
        noise = tables["noise"]
        for i in self._noisy_rows:  # each row's generator, as the single env
            noise[i] = tables["noise_std"][i] * envs[i].np_random.standard_normal(3)
        np.multiply(self._steps, tables["dt"], out=tables["time"])
        tables["actions"][:] = actions
        if self._workers is not None:
            self._workers.step()
        else:
            native.kernels().serial(*self._kernel_args())
        # The rows' envs get their step counts and flags back in ``_sync_rows`` when needed.
        stepped = count_rows_stepped(self._status, tables["clipped"], self._steps, self._saturated)
        any_failed = stepped < self.num_envs
        if any_failed:
            for i in np.flatnonzero(self._status != STATUS_OK):
                envs[i]._needs_reset = True
        return self._finish_step(self._status, self._no_rows, any_failed)

    def _sync_rows(self) -> None:
        """Hand the batch's step counts and saturation flags back to the rows' envs (the
        compiled loop keeps them in the batch only)."""
        for env, steps, saturated in zip(self.envs, self._steps, self._saturated, strict=True):
            env._step_index = int(steps)
            env._saturated = bool(saturated)

    def _python_pool(self) -> ThreadPoolExecutor | None:
        use = self.threads > 1 and self._native is None
        return ThreadPoolExecutor(self.threads) if use else None

    def _chunks(self, actions: np.ndarray) -> list[tuple[list[PandaWallEnv], np.ndarray]]:
        return [(self.envs[a:b], actions[a:b]) for a, b in self._bounds]

    def __getstate__(self) -> dict[str, Any]:
        if self._native is not None:
            self._sync_rows()
        state = self.__dict__.copy()
        state["_pool"] = None  # a thread pool does not pickle: started again on loading
        state["_workers"] = None
        state["_seen_replacements"] = -1  # another process's count: check the rows again
        state["_native_data"] = [None] * self.num_envs  # the rows' own pickles carry them
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._pool = self._python_pool()
        self._workers = self._row_workers()
        for i, env in enumerate(self.envs):  # the rows' buffers are rows of the batch again
            env._obs, env._torque, env._terms = self._obs[i], self._torque[i], self._terms[i]
            env.physics.contact = self._contact[i]
            env.bundle()
            self._native_row(i)

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        return tuple(env.np_random for env in self.envs)

    # ------------------------------------------------------------------ helpers
    def _reset_row(self, i: int, seed: int | None, options: dict[str, Any]) -> int:
        """Reset row ``i``; ``STATUS_OK`` (the status a reset row reports)."""
        env = self.envs[i]
        env.reset(seed=seed, options=options)  # configure() keeps the rows' buffers
        self._elapsed[i] = 0
        self._steps[i] = 0
        self._saturated[i] = False
        self._status[i] = STATUS_OK
        self._native_row(i)
        return STATUS_OK

    def _info(self, rows: np.ndarray | None, status: np.ndarray | None = None) -> dict[str, Any]:
        """What ``SyncVectorEnv`` builds from the rows' ``PandaWallEnv`` infos (``rows``: those
        that gave one; None: all), with ``termination_reason`` where ``status`` says. Same keys,
        values, shapes and dtypes; to keep a step cheap the arrays are views into blocks
        allocated afresh for each call (as the two-link batch's ``envs.info.batch_info``)."""
        n = self.num_envs
        contact, terms = self._contact.copy(), self._terms.copy()
        flags = np.empty((2, n), dtype=np.bool_)
        np.greater(contact[:, C_IN_CONTACT], 0.5, out=flags[0])
        flags[1] = self._saturated
        masks = np.ones((len(INFO_KEYS), n), dtype=np.bool_)
        columns = (  # in INFO_KEYS' order
            self._steps * self._dt, contact[:, 0:3], flags[0], self._torque.copy(), flags[1],
            terms[:, R_FORCE], terms[:, R_NORMAL], terms[:, R_TANGENT], terms[:, R_EFFORT],
            contact[:, C_STIFFNESS], contact[:, C_HEIGHT], contact[:, C_VELOCITY],
        )  # fmt: skip
        mask = masks[0]
        if rows is not None:
            masks[:] = False
            masks[:, rows] = True
            for values in columns:
                values[~mask] = 0  # SyncVectorEnv leaves zeros where a row gave no info
        info: dict[str, Any] = {}
        for key, mask_key, values, key_mask in zip(
            INFO_KEYS, INFO_MASK_KEYS, columns, masks, strict=True
        ):
            info[key] = values
            info[mask_key] = key_mask
        if status is not None:
            failed = mask & (status != STATUS_OK)
            if failed.any():
                reasons = np.full(n, None, dtype=object)
                for i in np.flatnonzero(failed):
                    reasons[i] = TERMINATION_REASONS[int(status[i])]
                info["termination_reason"] = reasons
                info["_termination_reason"] = failed
        return info


# The infos' keys (``PandaWallEnv``'s, in its order) and the masks' keys.
INFO_KEYS = (
    "time", "contact_force", "in_contact", "applied_torque", "torque_saturated",
    "reward_force", "reward_position_normal", "reward_position_tangent", "reward_effort",
    "surface_stiffness", "surface_height", "surface_velocity",
)  # fmt: skip
INFO_MASK_KEYS = tuple(f"_{key}" for key in INFO_KEYS)


@njit(cache=True, error_model="numpy", nogil=True)
def settle(
    status: np.ndarray,
    terms: np.ndarray,
    resetting: np.ndarray,
    termination_reward: float,
    max_episode_steps: int,
    elapsed: np.ndarray,
    rewards: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    autoreset: np.ndarray,
) -> None:
    """The batch's rewards (the rows' bounded rewards, a termination's ``termination_reward``,
    0 for a row reset this step), terminations, truncations (``TimeLimit``'s, on the rows'
    ``elapsed`` steps, counted here) and the rows due for an autoreset, from the rows' codes."""
    for i in range(status.shape[0]):
        ok = status[i] == STATUS_OK
        stepped = not resetting[i]
        rewards[i] = 0.0 if not stepped else (terms[i, R_TOTAL] if ok else termination_reward)
        terminated[i] = stepped and not ok
        elapsed[i] += stepped
        truncated[i] = stepped and elapsed[i] >= max_episode_steps
        autoreset[i] = terminated[i] or truncated[i]


@njit(cache=True, error_model="numpy", nogil=True)
def count_rows_stepped(
    status: np.ndarray, clipped: np.ndarray, steps: np.ndarray, saturated: np.ndarray
) -> int:
    """After the compiled loop: each row's step count and saturation flag; how many rows
    stepped without a termination."""
    count = 0
    for i in range(status.shape[0]):
        saturated[i] = clipped[i] == 1
        if status[i] == STATUS_OK:
            steps[i] += 1
            count += 1
    return count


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


# Rows per thread below which a thread's hand-over costs more than it saves.
MIN_ROWS_PER_THREAD = 16


def resolve_threads(threads: int | str, n: int) -> int:
    """``threads``, or ("auto") one per ``MIN_ROWS_PER_THREAD`` rows up to the CPU count."""
    if threads == "auto":
        return max(1, min(os.cpu_count() or 1, n // MIN_ROWS_PER_THREAD))
    if not (isinstance(threads, int) and threads >= 1):
        raise ValueError(f"threads must be a positive int or 'auto', got {threads!r}")
    return threads


def _advance_rows(chunk: tuple[list[PandaWallEnv], np.ndarray]) -> list[int]:
    """One step of each row of ``chunk`` (its envs and actions); their status codes."""
    envs, actions = chunk
    return [env.advance(action) for env, action in zip(envs, actions, strict=True)]
