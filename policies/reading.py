"""The controller's reading of one observation: its fields by name (layout: ``envs.observation``).

``read_observation`` is inlined into the kernels, so a field nobody reads costs nothing; the
indices come from ``envs.observation``, the one home of the layout.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.envs.observation import (
    DDX_DES,
    DFORCE_DES,
    DQ,
    DX_DES,
    FORCE,
    FORCE_DES,
    I_FD,
    I_FX,
    I_T,
    I_X,
    I_XD,
    I_Y,
    I_YD,
    TIME,
    X_DES,
    Q,
    X,
)

_Q, _DQ, _X, _F = Q.start, DQ.start, X.start, FORCE.start
_XD, _DXD, _DDXD = X_DES.start, DX_DES.start, DDX_DES.start
_FD, _DFD = FORCE_DES.start, DFORCE_DES.start
# Scalar indices for Python code on the hot path (one observation per 1 ms step), where building
# a ``Reading`` would cost more than the step: x, y, F_x, x_d, y_d, F_d,x and t (defined in
# ``envs.observation``; re-exported here for the controllers).
__all__ = ["I_FD", "I_FX", "I_T", "I_X", "I_XD", "I_Y", "I_YD", "Reading", "read_observation"]


class Reading(NamedTuple):
    """One observation's scalars: measurements, then the task reference along x and y."""

    q1: float
    q2: float
    dq1: float
    dq2: float
    x: float  # end-effector position (task-space sensor), m
    y: float
    fx: float  # measured contact force, N
    fy: float
    xd: float  # desired position, velocity, acceleration
    yd: float
    dxd: float
    dyd: float
    ddxd: float
    ddyd: float
    fd: float  # desired normal force F_d,x and its rate
    dfd: float
    t: float


@njit(cache=True, error_model="numpy", inline="always")
def read_observation(obs: np.ndarray) -> Reading:
    """``obs`` (19,) as a ``Reading``."""
    return Reading(
        obs[_Q], obs[_Q + 1], obs[_DQ], obs[_DQ + 1], obs[_X], obs[_X + 1], obs[_F], obs[_F + 1],
        obs[_XD], obs[_XD + 1], obs[_DXD], obs[_DXD + 1], obs[_DDXD], obs[_DDXD + 1], obs[_FD],
        obs[_DFD], obs[TIME],
    )  # fmt: skip


def starts_episode(t: Any, t_last: Any) -> Any:
    """Whether an observation at time ``t`` starts a new episode after one at ``t_last``: the
    observed clock did not advance (``t <= t_last``; floats or arrays of them). Every controller
    and residual policy uses this one rule: a reset's first observation has t = 0, so a clock
    equal to the last one seen is an episode that ended at its first step, reset and seen again
    (or the same observation predicted twice, which a stateful controller cannot take as a
    step)."""
    return t <= t_last


# The kernels' form of the same rule (inlined into the controller kernel).
starts_episode_kernel = njit(cache=True, inline="always")(starts_episode)


@njit(cache=True, error_model="numpy", inline="always")
def with_force(r: Reading, fx: float, fy: float) -> Reading:
    """``r`` with the measured force replaced (annpftic-robust's filtered feed-through, R6)."""
    return Reading(
        r.q1, r.q2, r.dq1, r.dq2, r.x, r.y, fx, fy, r.xd, r.yd, r.dxd, r.dyd, r.ddxd, r.ddyd,
        r.fd, r.dfd, r.t,
    )  # fmt: skip
