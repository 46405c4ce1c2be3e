"""The ``info`` dict of both envs: its keys defined once, the single env's and the batch's.

``step_info`` is the single env's (one dict per step, written out as a literal: it is on the
hot path of ``env.step``); ``INFO_KEYS`` is its keys in its order, and ``batch_info`` builds
what ``SyncVectorEnv`` would from ``num_envs`` such dicts, in that order
(``tests/test_vector.py`` compares the two).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from forcetrack.envs.simulation import (
    A_FX,
    A_FY,
    A_IN_CONTACT,
    A_R_EFFORT,
    A_R_FORCE,
    A_R_X,
    A_R_Y,
    A_SATURATED,
    A_TAU1,
    A_TAU2,
    A_VX,
    A_VY,
    N_AUX,
    N_INFO_AUX,
    STATUS_OK,
    TERMINATION_REASONS,
)


def step_info(aux: np.ndarray, time: float) -> dict[str, Any]:
    """The single env's ``info`` at simulation time ``time`` from its aux buffer (``A_*``)."""
    return {
        "time": time,
        "ee_velocity": aux[A_VX : A_VY + 1].copy(),
        "contact_force": aux[A_FX : A_FY + 1].copy(),
        "in_contact": bool(aux[A_IN_CONTACT]),
        "applied_torque": aux[A_TAU1 : A_TAU2 + 1].copy(),
        "torque_saturated": bool(aux[A_SATURATED]),
        "reward_force": float(aux[A_R_FORCE]),
        "reward_position_x": float(aux[A_R_X]),
        "reward_position_y": float(aux[A_R_Y]),
        "reward_effort": float(aux[A_R_EFFORT]),
    }


INFO_KEYS = tuple(step_info(np.zeros(N_AUX), 0.0))  # the single env's keys, in its order


def batch_info(
    aux: np.ndarray,
    time: np.ndarray,
    mask: np.ndarray | None = None,
    status: np.ndarray | None = None,
) -> dict[str, Any]:
    """The info dict ``SyncVectorEnv`` would build from the sub-envs' ``step_info``.

    ``aux``: (n, N_AUX) rows; ``time``: (n,); ``mask``: the rows that gave an info (None: all);
    ``status``: the step's ``STATUS_*`` per row (adds ``termination_reason`` where any is not
    OK). Same keys, values, shapes and dtypes; but to keep a step cheap the arrays are views into
    three blocks allocated afresh for each call (one copy of the aux buffer, one bool block, one
    block of masks) rather than twenty separate arrays.
    """
    n = len(aux)
    aux = aux[:, :N_INFO_AUX].copy()
    flags = aux[:, [A_IN_CONTACT, A_SATURATED]] != 0.0
    masks = np.ones((len(INFO_KEYS), n), dtype=np.bool_)
    if mask is not None:
        masks[:] = mask
    values = {
        "time": time,
        "ee_velocity": aux[:, A_VX : A_VY + 1],
        "contact_force": aux[:, A_FX : A_FY + 1],
        "in_contact": flags[:, 0],
        "applied_torque": aux[:, A_TAU1 : A_TAU2 + 1],
        "torque_saturated": flags[:, 1],
        "reward_force": aux[:, A_R_FORCE],
        "reward_position_x": aux[:, A_R_X],
        "reward_position_y": aux[:, A_R_Y],
        "reward_effort": aux[:, A_R_EFFORT],
    }
    info: dict[str, Any] = {}
    for k, key in enumerate(INFO_KEYS):
        value = values[key]
        if mask is not None:
            value[~mask] = 0  # SyncVectorEnv leaves zeros where a sub-env gave no info
        info[key] = value
        info["_" + key] = masks[k]
    if status is not None and status.any():
        terminated = status != STATUS_OK
        reasons = np.full(n, None, dtype=object)
        for i in np.flatnonzero(terminated):
            reasons[i] = TERMINATION_REASONS[int(status[i])]
        info["termination_reason"] = reasons
        info["_termination_reason"] = terminated
    return info


assert set(batch_info(np.zeros((1, N_AUX)), np.zeros(1))) == {
    name for key in INFO_KEYS for name in (key, "_" + key)
}, "batch_info and step_info must name the same keys"
