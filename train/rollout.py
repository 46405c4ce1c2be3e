"""Roll a policy out on ``forcetrack/TwoLinkWall-v0`` and record trajectories.

- ``rollout``: one episode through ``gym.make`` (any ``policies.protocol.Policy``; ``reset``
  and ``trace`` are called when present, so a bare SB3 model runs too).
- ``rollout_batch``: the first episode of many (env keywords, reset options, seed) runs at once,
  in one native vector env (``envs.vector``) with the policy predicting on the whole batch —
  for batched policies (the classical controllers). Each row reproduces ``rollout`` exactly.
  Its loop, ``run_first_episodes``, is the Panda's batch's too (``train.panda_rollout``).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np

from forcetrack import envs  # noqa: F401  (registers the env)
from forcetrack.envs.config import P_XE
from forcetrack.envs.episode import episode_steps
from forcetrack.envs.observation import DX_DES, FORCE, FORCE_DES, TIME, X_DES, Q, X
from forcetrack.envs.privileged import PrivilegedWall, PrivilegedWallVector
from forcetrack.envs.task import paper_task
from forcetrack.envs.two_link_wall import TwoLinkWallEnv
from forcetrack.policies.protocol import Policy
from forcetrack.train.jobs import real_interrupt

N_COLUMNS = 22  # of the per-step record (see _record)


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


def _record(rows: np.ndarray, obs: np.ndarray, info: dict[str, Any]) -> None:
    """Fill one step's record (``rows``: (…, N_COLUMNS)) from an observation and its info; works
    for one env (obs (19,)) and for a batch (obs (n, 19), info of arrays over sub-envs)."""
    rows[..., 0] = obs[..., TIME]
    rows[..., 1:3], rows[..., 3:5] = obs[..., Q], obs[..., X]
    rows[..., 5:7] = info["ee_velocity"]
    rows[..., 7:9], rows[..., 9:11] = obs[..., X_DES], obs[..., DX_DES]
    rows[..., 11] = np.asarray(info["contact_force"])[..., 0]
    rows[..., 12], rows[..., 13] = obs[..., FORCE][..., 0], obs[..., FORCE_DES][..., 0]
    rows[..., 14:16] = info["applied_torque"]


def _record_trace(rows: np.ndarray, trace: Any) -> None:
    """The controller's mode, command, F_d* and θ̂ (one row, or a batch); a plug-in's ``trace``
    of another kind is a ``BadActionError`` (it was an AttributeError traceback)."""
    try:
        rows[..., 16] = trace.mode if rows.ndim > 1 else trace.mode[0]
        rows[..., 17:19] = trace.command if rows.ndim > 1 else trace.command[0]
        rows[..., 19] = trace.force_des if rows.ndim > 1 else trace.force_des[0]
        rows[..., 20:22] = trace.theta if rows.ndim > 1 else trace.theta[0]
    except (AttributeError, TypeError, ValueError, IndexError) as error:
        raise BadActionError(
            f"trace() must return a ControllerTrace (mode, command, force_des, theta), got "
            f"{type(trace).__name__} ({type(error).__name__}: {error})"
        ) from None


def _trajectory(
    rows: np.ndarray, saturated: np.ndarray, terminated: bool, reason: str | None, wall: float
) -> Trajectory:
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
        termination_reason=reason,
        wall_position=float(wall),
    )


class BadActionError(ValueError):
    """A policy's ``predict`` returned no torque, a wrong shape or a non-finite one; ``row`` is
    the batch row (``None`` for a single rollout)."""

    def __init__(self, message: str, row: int | None = None) -> None:
        super().__init__(message)
        self.row = row


def policy_call(what: str, call: Callable[[], Any]) -> Any:
    """``call()`` (a policy's ``reset`` or ``predict``); whatever it raises is a
    ``BadActionError`` saying which method, which the caller names with the policy (one line,
    never a traceback from a plug-in's code). Only a real Ctrl-C or SIGTERM passes through
    (``train.jobs.real_interrupt``): a ``SystemExit(0)``, a ``KeyboardInterrupt`` the plug-in
    raised itself or any other ``BaseException`` would otherwise end the job as a success or
    an interruption, naming no one."""
    try:
        return call()
    except BadActionError:
        raise
    except KeyboardInterrupt as error:
        if real_interrupt():
            raise
        raise BadActionError(f"{what} raised KeyboardInterrupt: {error}") from None
    except BaseException as error:  # SystemExit, GeneratorExit, a custom BaseException
        raise BadActionError(f"{what} raised {type(error).__name__}: {error}") from None


def predicted(policy: Any, obs: np.ndarray, **kwargs: Any) -> Any:
    """The action of ``policy.predict(obs, **kwargs)``, which must return ``(action, state)``
    as SB3's does; else ``BadActionError``."""
    returned = policy_call("predict", lambda: policy.predict(obs, **kwargs))
    if not isinstance(returned, tuple) or len(returned) != 2:
        shown = (
            f"a {len(returned)}-tuple" if isinstance(returned, tuple) else type(returned).__name__
        )
        raise BadActionError(f"predict must return (action, state), got {shown}")
    return returned[0]


def checked_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``action`` as a float array of ``shape``, real and finite; else ``BadActionError``."""
    if action is None:
        raise BadActionError("predict returned None instead of a torque")
    try:
        dtype = np.asarray(action).dtype
    except (TypeError, ValueError):  # e.g. a ragged list
        raise BadActionError(f"predict returned {type(action).__name__}, not a torque") from None
    if dtype.kind == "c" or np.iscomplexobj(action):
        raise BadActionError("predict returned a complex torque; torques are real")
    if dtype.kind in "bSUV":  # booleans and strings are not torques (numpy would cast them)
        raise BadActionError(f"predict returned {dtype} values, not a torque")
    try:
        array = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise BadActionError(f"predict returned {type(action).__name__}, not a torque") from None
    if array.shape != shape:
        raise BadActionError(f"predict returned shape {array.shape}, expected {shape}")
    finite = np.isfinite(array).reshape(array.shape[0], -1).all(axis=1) if array.ndim > 1 else None
    if finite is not None and not finite.all():
        row = int(np.flatnonzero(~finite)[0])
        raise BadActionError(f"predict returned a non-finite torque {array[row].tolist()}", row)
    if finite is None and not np.all(np.isfinite(array)):
        raise BadActionError(f"predict returned a non-finite torque {array.tolist()}")
    return array


def rollout(
    policy: Policy,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    env_id: str = "forcetrack.envs:forcetrack/TwoLinkWall-v0",
) -> Trajectory:
    """Run one episode of ``policy`` from ``env.reset(seed=seed, options=options)``.

    With a ``dt`` in ``env_kwargs`` the episode lasts the paper's 10 s at that ``dt``
    (``envs.episode_steps``), not 10,000 steps.
    """
    env_kwargs = dict(env_kwargs or {})
    if "dt" in env_kwargs:
        env_kwargs.setdefault("max_episode_steps", episode_steps(env_kwargs["dt"]))
    env = gym.make(env_id, **env_kwargs)
    if getattr(policy, "privileged", False):  # a bound that reads the true wall (envs.privileged)
        env = PrivilegedWall(env)
    obs, _ = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy_call("reset", policy.reset)
    has_trace = hasattr(policy, "trace")
    horizon = env.spec.max_episode_steps or 10_000
    rows = np.full((horizon, N_COLUMNS), np.nan)
    saturated = np.zeros(horizon, dtype=bool)
    k = 0
    info: dict[str, Any] = {}
    terminated = truncated = False
    while not (terminated or truncated) and k < horizon:
        action = predicted(policy, obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(checked_action(action, (2,)))
        _record(rows[k], obs, info)
        saturated[k] = info["torque_saturated"]
        if has_trace:
            _record_trace(rows[k], policy_call("trace", policy.trace))
        k += 1
    wall = env.unwrapped.plant.wall.position
    env.close()
    return _trajectory(rows[:k], saturated[:k], terminated, info.get("termination_reason"), wall)


def per_env_keywords(runs: Sequence[tuple[dict[str, Any], dict[str, Any], int]]) -> dict:
    """One constructor keyword list per key for the vector env, from (env_kwargs, options) pairs.

    Reset options and constructor keywords mean the same for a first episode, so both become
    per-env constructor values; ``case``/``task`` become one explicit task per env.
    """
    defaults = {name: p.default for name, p in inspect.signature(TwoLinkWallEnv).parameters.items()}
    merged = [{**kwargs, **options} for kwargs, options, _ in runs]
    keys = {key for values in merged for key in values} - {"case", "task"}
    keywords = {key: [values.get(key, defaults[key]) for values in merged] for key in keys}
    keywords["task"] = [v.get("task") or paper_task(v.get("case", 1)) for v in merged]
    return keywords


@dataclass
class FirstEpisodes:
    """How each row's first episode of a vector run ended: its steps, whether it terminated
    and why (``None`` for a truncation)."""

    length: np.ndarray  # (n,) int
    terminated: np.ndarray  # (n,) bool
    reasons: list[str | None]


def batch_horizon(vector: Any) -> int:
    """The most steps a row's first episode can take (the vector env's ``TimeLimit``)."""
    return vector.unwrapped.max_episode_steps or 10_000


def run_first_episodes(
    policy: Policy,
    vector: Any,
    obs: np.ndarray,
    action_dim: int,
    record: Callable[[int, np.ndarray, dict[str, Any]], None],
) -> FirstEpisodes:
    """Step ``vector`` (just reset, its observations ``obs``) with ``policy`` predicting on the
    whole batch until every row's first episode has ended; ``record(k, obs, info)`` stores
    step ``k`` of all rows. Rows past their first episode (autoreset) are recorded too but
    cut off by ``length``. Serves both plants (``rollout_batch``, ``train.panda_rollout``)."""
    n = vector.num_envs
    if hasattr(policy, "reset"):
        policy_call("reset", lambda: policy.reset(n))
    length = np.zeros(n, dtype=int)
    terminated = np.zeros(n, dtype=bool)
    reasons: list[str | None] = [None] * n
    running = np.ones(n, dtype=bool)
    starts = np.ones(n, dtype=bool)
    for k in range(batch_horizon(vector)):
        actions = predicted(policy, obs, episode_start=starts, deterministic=True)
        starts[:] = False
        obs, _, term, trunc, info = vector.step(checked_action(actions, (n, action_dim)))
        record(k, obs, info)
        length[running] = k + 1
        ended = running & (term | trunc)
        for i in np.flatnonzero(ended & term):
            terminated[i] = True
            reasons[i] = info["termination_reason"][i]
        running &= ~ended
        if not running.any():
            break
    return FirstEpisodes(length, terminated, reasons)


def rollout_batch(
    policy: Policy, runs: Sequence[tuple[dict[str, Any], dict[str, Any], int]]
) -> list[Trajectory]:
    """The first episode of each ``(env_kwargs, options, seed)`` run, all in one vector env.

    ``policy.predict`` gets the whole (n, 19) batch each step (one controller per row).
    """
    n = len(runs)
    vector = gym.make_vec(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0", num_envs=n, **per_env_keywords(runs)
    )
    if getattr(policy, "privileged", False):  # a bound that reads the true wall (envs.privileged)
        vector = PrivilegedWallVector(vector)
    obs, _ = vector.reset(seed=[seed for _, _, seed in runs])
    walls = vector.unwrapped.plant_parameters[:, P_XE]  # this episode's (randomized) walls
    horizon = batch_horizon(vector)
    rows = np.full((horizon, n, N_COLUMNS), np.nan)  # time-major: one contiguous block a step
    saturated = np.zeros((horizon, n), dtype=bool)
    has_trace = hasattr(policy, "trace")

    def record(k: int, obs: np.ndarray, info: dict[str, Any]) -> None:
        _record(rows[k], obs, info)
        saturated[k] = info["torque_saturated"]
        if has_trace:
            _record_trace(rows[k], policy_call("trace", policy.trace))

    ends = run_first_episodes(policy, vector, obs, 2, record)
    vector.close()
    return [
        _trajectory(rows[:steps, i], saturated[:steps, i], ended, reason, walls[i])
        for i, (steps, ended, reason) in enumerate(
            zip(ends.length, ends.terminated, ends.reasons, strict=True)
        )
    ]
