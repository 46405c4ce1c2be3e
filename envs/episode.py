"""What both envs (``TwoLinkWallEnv`` and ``TwoLinkWallVectorEnv``) share about an episode.

The defaults and horizon, the reset options, and the checks and resolutions of a constructor's
or a reset's arguments (plant, task, substeps, start, randomization, reward weights): written
once here, so the single env and each row of the vector env build an episode by the same rules
(the vector env's bit-for-bit contract with the single env rests on it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from forcetrack.envs.checks import check_positive, check_positive_int, dataclass_from
from forcetrack.envs.config import PLANT_KEYS, PlantParams, RandomizationConfig, RewardWeights
from forcetrack.envs.integrator import auto_substeps, has_profile, stiffness_bound
from forcetrack.envs.observation import FIELDS
from forcetrack.envs.task import Task, paper_task

DEFAULT_Q0 = (math.pi / 2, math.pi / 3)
EPISODE_SECONDS = 10.0  # the paper's horizon
DEFAULT_TORQUE_LIMIT = 5000.0

# Keywords accepted by reset(options): the plant's (``envs.config.PLANT_PARAMETERS``) and these.
RESET_KEYS = frozenset(PLANT_KEYS) | {"q0", "dq0", "case", "task"}


def episode_steps(dt: float = 0.001) -> int:
    """Control steps in the paper's 10 s horizon at control period ``dt`` (10,000 at 1 ms)."""
    return round(EPISODE_SECONDS / check_positive("dt", dt))


def termination_reward(dt: float = 0.001) -> float:
    """The reward of a terminating step: −H, H = ``episode_steps(dt)``, the 10 s horizon's steps.

    Every other step's reward lies in (−1, 0] (``envs.simulation.reward``), so any episode that
    lasts the 10 s returns more than −H and any episode that ends by a termination returns at
    most −H: crashing the arm early (e.g. into the joint-speed limit) can never pay. It is what
    the remaining steps would cost at the worst, plus what the steps already taken could have.
    """
    return -float(episode_steps(dt))


DEFAULT_MAX_EPISODE_STEPS = episode_steps()  # 10 s at the default dt of 1 ms


def check_reset_options(options: Mapping[str, Any]) -> None:
    """``ValueError`` listing the keys of a reset's ``options`` that ``RESET_KEYS`` lacks."""
    unknown = set(options) - RESET_KEYS
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: {sorted(RESET_KEYS)}")


def check_render_mode(render_mode: str | None, metadata: Mapping[str, Any]) -> str | None:
    """``render_mode`` if ``None`` or one of ``metadata["render_modes"]``, else ``ValueError``."""
    if render_mode is not None and render_mode not in metadata["render_modes"]:
        raise ValueError(f"render_mode must be one of {metadata['render_modes']}")
    return render_mode


def check_randomization(config: object) -> RandomizationConfig | None:
    """``config`` as a ``RandomizationConfig`` (or ``None``): one, or a mapping of its fields
    (``EnvSpec.to_json`` writes it as a dict of lists), else ``ValueError``."""
    return dataclass_from(RandomizationConfig, "randomization", config)  # type: ignore[return-value]


def check_reward_weights(weights: object) -> RewardWeights | None:
    """``weights`` as a ``RewardWeights`` (or ``None``): one or a mapping of its fields."""
    return dataclass_from(RewardWeights, "reward_weights", weights)  # type: ignore[return-value]


def build_plant(values: Mapping[str, Any]) -> PlantParams:
    """A validated ``PlantParams`` from flat keywords (the names in ``PLANT_KEYS``)."""
    return PlantParams.from_keywords(values)


def resolve_task(case: int, task: Task | None) -> Task:
    """``task`` if given (validated), else the paper's task for ``case`` (1 or 2)."""
    if task is None:
        return paper_task(case)
    if not isinstance(task, Task):
        raise ValueError(f"task must have a reference(t) method, got {task!r}")
    return task


def episode_task(options: dict[str, Any], default: Task) -> Task:
    """The task a reset's ``options`` ask for (``task`` wins over ``case``), else ``default``."""
    if options.get("task") is not None:
        return resolve_task(1, options["task"])
    if "case" in options:
        return paper_task(options["case"])
    return default


def check_substeps(value: int | str | None) -> int | None:
    """An explicit substep count, or ``None`` for "auto" (``resolve_substeps``)."""
    if value is None or (isinstance(value, str) and value == "auto"):
        return None
    return check_positive_int("substeps", value)


def resolve_substeps(setting: int | None, plant: PlantParams, dt: float) -> int:
    """``setting``, or (auto) enough substeps for this plant's wall (``envs.integrator``)."""
    if setting is not None:
        return setting
    rows = plant.to_array()
    stiffness = stiffness_bound(rows)  # a profile's stiffest part counts
    return auto_substeps(stiffness, plant.wall.damping, plant.arm.m2, dt, has_profile(rows))


def check_initial_outputs(obs: np.ndarray, reward_value: float) -> None:
    """``ValueError`` naming the fields if a reset's observation or reward is not finite."""
    fields = zip(_OBS_FIELD_OF_INDEX, obs, strict=True)
    bad = [name for name, value in fields if not np.isfinite(value)]
    if bad or not math.isfinite(reward_value):
        raise ValueError(
            "the plant and task give a non-finite "
            + (f"observation ({', '.join(dict.fromkeys(bad))})" if bad else "reward")
            + " at reset: some plant or task value is too extreme"
        )


# The observation field of each index (for error messages).
_OBS_FIELD_OF_INDEX = tuple(name for name in FIELDS for _ in range(1 if name == "time" else 2))
