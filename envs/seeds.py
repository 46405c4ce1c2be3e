"""A vector env's ``reset(seed=...)`` as each sub-env's seed, by ``SyncVectorEnv``'s rules."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import error


def seed_list(seed: Any, n: int) -> list[int | None]:
    """Each sub-env's seed from ``reset(seed=...)`` (``SyncVectorEnv``'s rules), validated."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
        seeds: list[Any] = [int(seed) + i for i in range(n)]
    elif isinstance(seed, (list, tuple, np.ndarray)):
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(
                "If seeds are passed as a list the length must match "
                f"num_envs={n} but got length={len(seeds)}."
            )
    else:
        raise error.Error(
            f"seed must be None, an int or a list of num_envs={n} ints/None, got {seed!r}"
        )
    for s in seeds:
        check_seed(s)
    return [None if s is None else int(s) for s in seeds]


def check_seed(seed: Any) -> None:
    """``gymnasium.utils.seeding.np_random``'s checks of ``seed``, without making a generator:
    the vector env makes a row's generator only when it first draws."""
    integer = isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_))
    if seed is not None and not (integer and seed >= 0):
        if integer:
            raise error.Error(f"Seed must be greater or equal to zero, actual value: {seed}")
        raise error.Error(f"Seed must be a python integer, actual type: {type(seed)}")


def single_seed(seed: Any) -> int | None:
    """A single env's ``reset(seed=...)`` by the vector env's rule: numpy integers are ints,
    bools are refused (gymnasium alone takes ``True`` and refuses ``np.int64``)."""
    check_seed(seed)
    return None if seed is None else int(seed)
