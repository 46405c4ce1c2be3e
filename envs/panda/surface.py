"""The table's contact force on the Panda's tool: the two-link wall's law, applied explicitly.

The table is the half-space z ≤ z_e(t) with its normal n = +z. With the tool tip at p, moving
at v, the penetration is δ = z_e(t) − p_z and, while δ > 0,

    F_n = max(0, K_e(p_y)·δ + B_e·(ż_e − v_z))            (the wall law, ``envs.wall.wall_force``)
    F_t = −μ·F_n·tanh(|v_t|/v_s)·v_t/|v_t|,  v_t = (v_x, v_y)  (``envs.wall.coulomb_friction``)

on the tool, F = (F_t, F_n). K_e(y) is the stiffness profile along the path (world y, the slide's
direction; ``envs.wall.local_stiffness``), z_e(t) = z_e + A·sin(2πft + φ) the surface's motion
along its normal (``envs.wall.wall_motion``): the same functions, and the same parameter row
(``envs.config.PlantParams.to_array``, the ``wall_*`` slots), as the two-link wall, whose x is
here −z. MuJoCo's own contacts are off; the force goes into ``xfrc_applied`` of the ``payload``
body, whose centre of mass is the tip, so MuJoCo applies it at the tip (no torque about it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forcetrack.envs.config import P_BE, P_MU
from forcetrack.envs.wall import coulomb_friction, local_stiffness, wall_force, wall_motion

# ``contact`` output layout (per row): the force on the tool, its normal part and the surface.
C_FORCE = slice(0, 3)
C_NORMAL, C_IN_CONTACT, C_STIFFNESS, C_HEIGHT, C_VELOCITY = 3, 4, 5, 6, 7
N_CONTACT = 8
# ``sensordata`` layout of the model (envs.panda.model): tip position, tip linear velocity.
S_TIP, S_TIP_VEL = 0, 3


@njit(cache=True, error_model="numpy")
def table_contact(t: float, sensordata: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    """The surface's force on the tool at time ``t`` for the tip state in ``sensordata``
    (written into ``out``, ``C_*`` layout), from the wall row ``p``."""
    y, z = sensordata[S_TIP + 1], sensordata[S_TIP + 2]
    vx, vy, vz = sensordata[S_TIP_VEL], sensordata[S_TIP_VEL + 1], sensordata[S_TIP_VEL + 2]
    height, velocity = wall_motion(t, p)
    stiffness = local_stiffness(y, p)
    normal = 0.0
    if z < height:  # in the table (δ > 0): the wall law with x ↦ −z
        normal = wall_force(-z, velocity - vz, stiffness, p[P_BE], -height)
    fx = 0.0
    fy = 0.0
    speed = math.sqrt(vx * vx + vy * vy)
    if normal > 0.0 and p[P_MU] != 0.0 and speed > 0.0:
        magnitude = coulomb_friction(p[P_MU], normal, speed)
        fx = -magnitude * vx / speed
        fy = -magnitude * vy / speed
    out[0], out[1], out[2] = fx, fy, normal
    out[C_NORMAL] = normal
    out[C_IN_CONTACT] = 1.0 if z < height else 0.0
    out[C_STIFFNESS] = stiffness
    out[C_HEIGHT] = height
    out[C_VELOCITY] = velocity


@njit(cache=True, error_model="numpy")
def apply_contact(
    t: float, sensordata: np.ndarray, p: np.ndarray, out: np.ndarray, xfrc: np.ndarray
) -> None:
    """``table_contact`` and its force into the payload body's ``xfrc_applied`` row ``xfrc``."""
    table_contact(t, sensordata, p, out)
    xfrc[0], xfrc[1], xfrc[2] = out[0], out[1], out[2]
    xfrc[3], xfrc[4], xfrc[5] = 0.0, 0.0, 0.0
