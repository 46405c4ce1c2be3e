"""The vector env's constructor arguments as per-env defaults: what a reset without options uses.

``TwoLinkWallVectorEnv`` takes each of the single env's keywords once for all sub-envs or once per
sub-env (``envs.per_env``); these functions turn them into the row arrays its kernels read, kept
across autoresets (which is how a sweep persists). Each is validated as the single env validates it.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from forcetrack.envs.checks import check_positive
from forcetrack.envs.config import N_PLANT_PARAMS, P_BE, P_M2, RandomizationConfig, RewardWeights
from forcetrack.envs.episode import (
    build_plant,
    check_randomization,
    check_reward_weights,
    resolve_task,
)
from forcetrack.envs.integrator import auto_substeps, has_profile, stiffness_bound
from forcetrack.envs.per_env import per_env_values
from forcetrack.envs.task import N_TASK_PARAMS, SinusoidalTask, Task

__all__ = [
    "PlantDefaults",
    "RandomizationDefaults",
    "TaskDefaults",
    "check_max_episode_steps",
    "default_plants",
    "default_randomization",
    "default_speeds",
    "default_tasks",
    "default_weights",
    "row_substeps",
    "write_task_rows",
]


class PlantDefaults(NamedTuple):
    """Each plant keyword's ``n`` values (for rebuilding one row's plant) and the ``P_*`` rows."""

    values: dict[str, list[Any]]
    rows: np.ndarray


class TaskDefaults(NamedTuple):
    """Each sub-env's task, its kernel row (``SinusoidalTask``) and whether it has one."""

    tasks: np.ndarray  # object array of Task
    rows: np.ndarray
    has_task: np.ndarray


class RandomizationDefaults(NamedTuple):
    """Each sub-env's randomization (``None``: none) and the mask of randomized sub-envs."""

    configs: list[RandomizationConfig | None]
    randomized: np.ndarray


def check_max_episode_steps(value: Any) -> int | None:
    """``max_episode_steps`` as a positive int, or ``None`` for no limit (``None`` or -1)."""
    if value is None or (not isinstance(value, bool) and value == -1):
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"max_episode_steps must be a positive integer, None or -1, got {value!r}")
    return int(value)


def default_plants(plant_kwargs: dict[str, Any], n: int) -> PlantDefaults:
    """The plant of each of ``n`` sub-envs from checked plant keywords (shared or per env)."""
    per_env = {k: per_env_values(k, v, n) for k, v in plant_kwargs.items()}
    values = {k: per_env[k] or [v] * n for k, v in plant_kwargs.items()}
    rows = np.empty((n, N_PLANT_PARAMS))
    if not any(per_env.values()):
        rows[:] = build_plant(plant_kwargs).to_array()
    else:
        for i in range(n):
            build_plant({k: v[i] for k, v in values.items()}).to_array(rows[i])
    return PlantDefaults(values, rows)


def write_task_rows(
    rows: np.ndarray, tasks: list[Task], task_rows: np.ndarray, has_task: np.ndarray
) -> None:
    """Write the kernel row of each ``SinusoidalTask`` of ``rows`` (others: ``has_task`` False)."""
    converted: dict[int, np.ndarray] = {}  # a task shared by many rows is converted once
    for i, task in zip(rows, tasks, strict=True):
        has_task[i] = isinstance(task, SinusoidalTask)
        if has_task[i]:
            if id(task) not in converted:
                converted[id(task)] = task.to_array()
            task_rows[i] = converted[id(task)]


def default_tasks(case: Any, task: Any, n: int) -> TaskDefaults:
    """The task of each of ``n`` sub-envs from ``case`` and ``task`` (shared or per env)."""
    cases, tasks = per_env_values("case", case, n), per_env_values("task", task, n)
    if cases is None and tasks is None:
        resolved = [resolve_task(case, task)] * n
    else:
        pairs = zip(cases or [case] * n, tasks or [task] * n, strict=True)
        resolved = [resolve_task(c, t) for c, t in pairs]
    objects = np.empty(n, dtype=object)
    objects[:] = resolved
    task_rows = np.zeros((n, N_TASK_PARAMS))
    has_task = np.zeros(n, dtype=np.bool_)
    write_task_rows(np.arange(n), resolved, task_rows, has_task)
    return TaskDefaults(objects, task_rows, has_task)


def row_substeps(setting: int | None, plant_rows: np.ndarray, dt: float) -> np.ndarray:
    """``resolve_substeps`` of each parameter row (one value when set explicitly)."""
    if setting is not None:
        return np.full(len(plant_rows), setting, dtype=np.int64)
    stiffness = stiffness_bound(plant_rows)  # a profile's stiffest part counts
    return auto_substeps(
        stiffness, plant_rows[:, P_BE], plant_rows[:, P_M2], dt, has_profile(plant_rows)
    )


def default_speeds(max_joint_speed: Any, n: int) -> np.ndarray:
    """Each sub-env's joint-speed limit (rad/s)."""
    speeds = per_env_values("max_joint_speed", max_joint_speed, n) or [max_joint_speed] * n
    return np.array([check_positive("max_joint_speed", s) for s in speeds])


def default_randomization(randomization: Any, n: int) -> RandomizationDefaults:
    """Each sub-env's randomization config (mappings become configs)."""
    configs = per_env_values("randomization", randomization, n) or [randomization] * n
    configs = [check_randomization(c) for c in configs]
    randomized = np.array([c is not None for c in configs], dtype=np.bool_)
    return RandomizationDefaults(configs, randomized)


def default_weights(reward_weights: Any, n: int) -> np.ndarray:
    """Each sub-env's reward weights as an (n, 3) array."""
    rewards = per_env_values("reward_weights", reward_weights, n) or [reward_weights] * n
    weights = np.empty((n, 3))
    for i, w in enumerate(rewards):
        if i > 0 and w is rewards[i - 1]:  # a shared object: one conversion
            weights[i] = weights[i - 1]
        else:
            weights[i] = (check_reward_weights(w) or RewardWeights()).to_array()
    return weights
