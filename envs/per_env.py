"""A vector env keyword or reset option as one shared value or one value per sub-env.

``TwoLinkWallVectorEnv`` takes each of the single env's keywords either once for all sub-envs or
as a sequence of ``num_envs`` values; this module tells which, by the keyword's kind (a pair such
as ``q0``, an object such as ``task``, or a scalar), and refuses a sequence of the wrong length.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from forcetrack.envs.checks import check_vector
from forcetrack.envs.config import PLANT_PARAMETERS


def _per_env_scalar(name: str, value: Any, n: int) -> list[Any] | None:
    """``None`` for one shared scalar, else the ``n`` per-env values of a sequence."""
    if np.ndim(value) == 0:
        return None
    values = list(value) if np.ndim(value) == 1 else None
    if values is None or len(values) != n:
        raise ValueError(
            f"{name} must be a scalar or a sequence of num_envs={n} values, "
            f"got shape {np.shape(value)}"
        )
    return values


def _per_env_pair(name: str, value: Any, n: int) -> list[Any] | None:
    """``None`` for one shared pair (shape (2,)), else the rows of an (n, 2) array."""
    try:
        shape = np.shape(value)
    except ValueError:  # ragged
        raise ValueError(f"{name} must have shape (2,) or ({n}, 2), got {value!r}") from None
    if len(shape) <= 1:
        return None
    if shape != (n, 2):
        raise ValueError(f"{name} must have shape (2,) or ({n}, 2), got shape {shape}")
    return list(np.asarray(value))


def _per_env_object(name: str, value: Any, n: int) -> list[Any] | None:
    """``None`` for one shared object (a task, a config), else a list/tuple of ``n`` of them."""
    if not isinstance(value, (list, tuple, np.ndarray)):
        return None
    if len(value) != n:
        raise ValueError(
            f"{name} must be one value or a sequence of num_envs={n}, got {len(value)} values"
        )
    return list(value)


def _per_env_tuple(name: str, value: Any, n: int, depth: int) -> list[Any] | None:
    """``None`` for one shared tuple-valued plant parameter (``None``, or nested ``depth`` deep:
    (A, f, φ) is 1, a profile's pairs 2), else the ``n`` per-env values of a sequence of them."""
    if value is None or _numeric_depth(value) == depth:
        return None
    return _per_env_object(name, value, n)


def _numeric_depth(value: Any) -> int:
    """The nesting depth of a regular array of numbers; −1 for anything else (None, ragged)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):  # ragged
        return -1
    return array.ndim if array.dtype.kind in "iuf" else -1


# Tuple-valued plant parameters (``PlantParameter.size`` > 1): the nesting of one value.
_TUPLE_DEPTH = {"wall_motion": 1, "wall_stiffness_profile": 2}
assert set(_TUPLE_DEPTH) == {p.name for p in PLANT_PARAMETERS if p.size > 1}


def per_env_values(name: str, value: Any, n: int) -> list[Any] | None:
    """``None`` for one value shared by the ``n`` sub-envs, else the list of their own values."""
    if name in _TUPLE_DEPTH:
        return _per_env_tuple(name, value, n, _TUPLE_DEPTH[name])
    if name in ("q0", "dq0"):
        return _per_env_pair(name, value, n)
    if name in ("task", "randomization", "reward_weights"):
        return _per_env_object(name, value, n)
    return _per_env_scalar(name, value, n)


def per_env_pairs(name: str, value: Any, n: int) -> np.ndarray:
    """An (n, 2) array of checked pairs from one shared pair or ``n`` of them (``q0``, ``dq0``)."""
    rows = per_env_values(name, value, n)
    if rows is None:
        return np.tile(check_vector(name, value), (n, 1))
    return np.array([check_vector(name, row) for row in rows])
