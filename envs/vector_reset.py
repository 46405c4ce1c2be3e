"""The native vector envs' reset rules, as ``SyncVectorEnv`` has them: ``options["reset_mask"]``,
the autoreset mode, ``DISABLED``'s refusal, and which rows' actions a step reads.

Shared by ``envs.vector.TwoLinkWallVectorEnv`` and the residual vector env, which follow
``SyncVectorEnv`` in each of Gymnasium's three autoreset modes.
"""

from __future__ import annotations

import numpy as np
from gymnasium import error
from gymnasium.vector import AutoresetMode

__all__ = [
    "AutoresetDisabledError",
    "check_autoreset_mode",
    "check_finite_actions",
    "refuse_finished_rows",
    "reset_mask_rows",
]


class AutoresetDisabledError(error.ResetNeeded, AssertionError):
    """A finished sub-env was stepped with ``autoreset_mode=DISABLED`` (``SyncVectorEnv``
    asserts there, hence also an ``AssertionError``)."""


def check_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """``mode`` as an ``AutoresetMode`` (the enum or its value), else ``ValueError``."""
    try:
        return AutoresetMode(mode)
    except ValueError:
        modes = [m.value for m in AutoresetMode]
        raise ValueError(f"autoreset_mode must be one of {modes}, got {mode!r}") from None


def refuse_finished_rows(finished: np.ndarray) -> None:
    """Raise ``AutoresetDisabledError`` if any sub-env in the bool mask ``finished`` has ended
    its episode and not been reset since: ``autoreset_mode=DISABLED``'s rule, shared by both
    native vector envs. Called before a step changes anything, so a refused step changes
    nothing (``SyncVectorEnv`` steps the rows before the first finished one, then asserts)."""
    if finished.any():
        rows = np.flatnonzero(finished).tolist()
        raise AutoresetDisabledError(
            f"sub-envs {rows} have finished their episodes and autoreset is disabled: "
            'reset them first (reset(options={"reset_mask": ...}))'
        )


def reset_mask_rows(mask: object, n: int) -> np.ndarray:
    """The rows ``options["reset_mask"]`` selects (all ``n`` for ``None``), with
    ``SyncVectorEnv``'s checks: a bool array of shape ``(n,)`` with at least one ``True``."""
    if mask is None:
        return np.arange(n)
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"`options['reset_mask']` must be a numpy array, got {type(mask)}")
    if mask.shape != (n,):
        raise ValueError(f"`options['reset_mask']` must have shape `({n},)`, got {mask.shape}")
    if mask.dtype != np.bool_:
        raise TypeError(f"`options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
    if not np.any(mask):
        raise ValueError(
            "`options['reset_mask']` must contain a boolean array with at least one "
            f"True value, got reset_mask={mask}"
        )
    return np.flatnonzero(mask)


def check_finite_actions(actions: np.ndarray, active: np.ndarray) -> None:
    """``ValueError`` unless ``actions`` (a real array) is finite in every ``active`` row (rows
    autoresetting this step are ignored, as in ``SyncVectorEnv``)."""
    if not np.isfinite(actions).all():
        bad = ~np.isfinite(actions).all(axis=1) & active
        if bad.any():
            rows = np.flatnonzero(bad).tolist()
            raise ValueError(f"actions must be finite; non-finite rows {rows}")
