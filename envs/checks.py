"""Argument validators shared by all three packages (``envs``, ``policies``, ``train``).

Each returns the value converted (a float, an int, an array…) or raises ``ValueError`` naming the
field, so a bad keyword fails at construction with the name the user typed. They know nothing of
the plant: the plant's table and records are ``envs.config``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np


def _is_real_scalar(value: object) -> bool:
    # A bool is an int to Python and a string converts with float(): both are almost always a
    # mistake (dt=True is 1 s, m1='2' a typo), so only genuine numbers pass.
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def check_finite(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming ``name`` if it is not a finite
    real number (bools, strings and complex numbers are refused, not converted)."""
    if not _is_real_scalar(value):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:  # an int beyond float's range (10**400)
        number = math.inf
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {_shown(value)}")
    return number


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:40]}… ({len(text)} characters)"


def check_positive(name: str, value: float) -> float:
    """``value`` as a float; ``ValueError`` naming ``name`` unless it is finite and > 0."""
    number = check_finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return number


def check_non_negative(name: str, value: float) -> float:
    """``value`` as a float; ``ValueError`` naming ``name`` unless it is finite and ≥ 0."""
    number = check_finite(name, value)
    if number < 0.0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return number


def check_positive_int(name: str, value: object) -> int:
    """``value`` as an int; ``ValueError`` naming ``name`` unless an integer ≥ 1 (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_real_array(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 array; ``ValueError`` naming ``name`` unless its entries are real
    numbers (ints or floats: strings, bools, complex and objects are refused, not converted)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):  # ragged
        raise ValueError(f"{name} must be an array of real numbers, got {value!r}") from None
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers, got dtype {array.dtype}: {value!r}")
    return array.astype(np.float64, copy=False)


def check_vector(name: str, value: object, size: int = 2) -> np.ndarray:
    """Return ``value`` as a finite float64 vector of ``size`` entries, or raise ``ValueError``."""
    array = check_real_array(name, value)
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array.copy()


def check_mapping(name: str, value: object) -> dict:
    """``None`` as ``{}``, a mapping as a new dict; ``ValueError`` naming ``name`` otherwise."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a dict or None, got {value!r}")
    return dict(value)


def check_bool(name: str, value: object) -> bool:
    """Return ``value`` if it is a bool (numpy bools included), else raise ``ValueError``."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def check_range(name: str, value: object, positive: bool = False) -> tuple[float, float] | None:
    """``None``, or ``value`` as a finite ``(low, high)`` pair with low ≤ high (> 0 if positive)."""
    if value is None:
        return None
    try:
        low, high = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be None or a (low, high) pair, got {value!r}") from None
    check = check_positive if positive else check_finite
    low, high = check(f"{name}[0]", low), check(f"{name}[1]", high)
    if low > high:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return low, high


def dataclass_from(cls: type, name: str, value: object) -> object:
    """``value`` if it is a ``cls`` (or ``None``); a plain mapping of its fields (a JSON spec's or
    a YAML ``env_kwargs``'s form, lists for tuples) is built into one; else ``ValueError``."""
    import dataclasses

    if value is None or isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(value) - set(known))
        if unknown:
            raise ValueError(f"{name}: unknown field(s) {unknown}; known: {known}")
        return cls(**value)
    raise ValueError(f"{name} must be a {cls.__name__} or a mapping of its fields, got {value!r}")
