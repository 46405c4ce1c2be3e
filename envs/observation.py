"""The observation layout of ``forcetrack/TwoLinkWall-v0`` and ``unpack_obs``.

One flat float64 vector of ``OBS_DIM = 19`` entries:

| index | field        | meaning                                              | unit  |
|-------|--------------|------------------------------------------------------|-------|
| 0–1   | `q`          | joint angles q1, q2                                  | rad   |
| 2–3   | `dq`         | joint velocities                                     | rad/s |
| 4–5   | `x`          | end-effector position (task-space sensor)            | m     |
| 6–7   | `force`      | measured contact force on the wall (F_x, F_y)        | N     |
| 8–9   | `x_des`      | desired position X_d(t)                              | m     |
| 10–11 | `dx_des`     | desired velocity                                     | m/s   |
| 12–13 | `ddx_des`    | desired acceleration                                 | m/s²  |
| 14–15 | `force_des`  | desired contact force F_d(t)                         | N     |
| 16–17 | `dforce_des` | its time derivative                                  | N/s   |
| 18    | `time`       | simulation time t                                    | s     |

These are what a real controller measures (as the paper assumes, position comes from a task-space
sensor, so the true link lengths are never needed), plus the task reference at the current time.
The end-effector *velocity* is deliberately absent: the paper estimates it as Ĵ(q, θ̂)q̇ (eq. 36).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

Q = slice(0, 2)
DQ = slice(2, 4)
X = slice(4, 6)
FORCE = slice(6, 8)
X_DES = slice(8, 10)
DX_DES = slice(10, 12)
DDX_DES = slice(12, 14)
FORCE_DES = slice(14, 16)
DFORCE_DES = slice(16, 18)
TIME = 18
OBS_DIM = 19
REFERENCE_START = 8  # first index of the task reference block (x_des … dforce_des)
# Scalar indices, for kernels that read and write entry by entry (numba compiles them in).
I_Q1, I_Q2, I_DQ1, I_DQ2 = Q.start, Q.start + 1, DQ.start, DQ.start + 1
I_X, I_Y, I_FX, I_FY = X.start, X.start + 1, FORCE.start, FORCE.start + 1
I_XD, I_YD, I_FD, I_T = X_DES.start, X_DES.start + 1, FORCE_DES.start, TIME
assert X_DES.start == REFERENCE_START and DFORCE_DES.stop == TIME

FIELDS = (
    "q",
    "dq",
    "x",
    "force",
    "x_des",
    "dx_des",
    "ddx_des",
    "force_des",
    "dforce_des",
    "time",
)


class Observation(NamedTuple):
    """Named views into one observation (shape (..., 2) per field, time shape (...))."""

    q: np.ndarray
    dq: np.ndarray
    x: np.ndarray
    force: np.ndarray
    x_des: np.ndarray
    dx_des: np.ndarray
    ddx_des: np.ndarray
    force_des: np.ndarray
    dforce_des: np.ndarray
    time: np.ndarray


def split_observation(
    obs: np.ndarray, parts: tuple[slice | int, ...], record: type[Any], dim: int
) -> Any:
    """One home for both plants' unpacking: ``record`` (a NamedTuple of views, no copy) of the
    observation ``obs`` (shape (dim,)) or batch (shape (..., dim)) cut into ``parts`` in order.
    Raises ``ValueError`` on a wrong last dimension."""
    array = np.asarray(obs)
    if array.ndim == 0 or array.shape[-1] != dim:
        raise ValueError(f"obs must have last dimension {dim}, got shape {array.shape}")
    return record(*(array[..., part] for part in parts))


PARTS = (Q, DQ, X, FORCE, X_DES, DX_DES, DDX_DES, FORCE_DES, DFORCE_DES, TIME)  # FIELDS' order


def unpack_obs(obs: np.ndarray) -> Observation:
    """Split an observation (shape (19,)) or a batch (shape (..., 19)) into named fields.

    The fields are views of ``obs`` (no copy). Raises ``ValueError`` on a wrong last dimension.
    """
    return split_observation(obs, PARTS, Observation, OBS_DIM)
