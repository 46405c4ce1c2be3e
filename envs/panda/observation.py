"""The observation layout of ``forcetrack/PandaWall-v0`` and ``unpack_panda_obs``.

One flat float64 vector of ``OBS_DIM = 39`` entries (world frame: z up, the table's normal +z):

| index | field        | size | meaning                                                  | unit  |
|-------|--------------|------|----------------------------------------------------------|-------|
| 0–6   | `q`          | 7    | joint angles (Franka's convention and DH table)          | rad   |
| 7–13  | `dq`         | 7    | joint velocities                                         | rad/s |
| 14–16 | `x`          | 3    | tool-tip position (a task-space sensor)                  | m     |
| 17–19 | `dx`         | 3    | tool-tip linear velocity                                 | m/s   |
| 20–22 | `force`      | 3    | measured contact force on the tool (+z while pressing)   | N     |
| 23–25 | `x_des`      | 3    | desired tip position X_d(t)                              | m     |
| 26–28 | `dx_des`     | 3    | its velocity                                             | m/s   |
| 29–31 | `ddx_des`    | 3    | its acceleration                                         | m/s²  |
| 32–34 | `force_des`  | 3    | desired contact force as a world vector, F_d(t)·n        | N     |
| 35–37 | `dforce_des` | 3    | its time derivative                                      | N/s   |
| 38    | `time`       | 1    | simulation time t                                        | s     |

``force`` is what a force/torque sensor at the flange gives once the tool's weight is
compensated: the force the surface exerts on the tool (normal + friction), plus Gaussian noise
``force_noise_std`` per component. The desired tool orientation is constant (the tool's z axis
along −z) and part of the task (``envs.panda.task.PandaTask.R_des``), not of the observation.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from forcetrack.envs.observation import split_observation

N_JOINTS = 7
Q = slice(0, 7)
DQ = slice(7, 14)
X = slice(14, 17)
DX = slice(17, 20)
FORCE = slice(20, 23)
X_DES = slice(23, 26)
DX_DES = slice(26, 29)
DDX_DES = slice(29, 32)
FORCE_DES = slice(32, 35)
DFORCE_DES = slice(35, 38)
TIME = 38
OBS_DIM = 39
REFERENCE_START = X_DES.start  # the task reference block (x_des … dforce_des), 15 floats
REFERENCE_SIZE = DFORCE_DES.stop - X_DES.start
assert DFORCE_DES.stop == TIME and TIME + 1 == OBS_DIM

FIELDS = (
    "q",
    "dq",
    "x",
    "dx",
    "force",
    "x_des",
    "dx_des",
    "ddx_des",
    "force_des",
    "dforce_des",
    "time",
)
_SLICES = (Q, DQ, X, DX, FORCE, X_DES, DX_DES, DDX_DES, FORCE_DES, DFORCE_DES, TIME)
# The observation field of each index (for error messages).
FIELD_OF_INDEX = tuple(
    name
    for name, part in zip(FIELDS, _SLICES, strict=True)
    for _ in range(1 if isinstance(part, int) else part.stop - part.start)
)


class PandaObservation(NamedTuple):
    """Named views into one observation (shape (..., 7) or (..., 3) per field, time (...))."""

    q: np.ndarray
    dq: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    force: np.ndarray
    x_des: np.ndarray
    dx_des: np.ndarray
    ddx_des: np.ndarray
    force_des: np.ndarray
    dforce_des: np.ndarray
    time: np.ndarray


def unpack_panda_obs(obs: np.ndarray) -> PandaObservation:
    """Split an observation (shape (39,)) or a batch (shape (..., 39)) into named fields.

    The fields are views of ``obs`` (no copy). Raises ``ValueError`` on a wrong last dimension.
    """
    return split_observation(obs, _SLICES, PandaObservation, OBS_DIM)
