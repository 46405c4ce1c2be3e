"""The controllers' nominal rigid-body model of the Panda: Ĥ_0 = M̂(q)q̈ + ĉ(q, q̇) + ĝ(q).

The inertial parameters are those published with the model the env simulates (gymnasium-robotics'
Franka MJCF, see ``docs/panda.md``): each link's mass, centre of mass and inertia about it in the
link's frame (the DH frames of ``policies.panda.kinematics``), the hand and the welded fingers
lumped into link 7, rounded to six digits. They are copied here as constants
(``tests/test_panda_controllers.py`` compares them with the env's model): the controllers never
read the simulator. The plant differs from them by the nominal errors of
``docs/panda-controllers.md`` (link masses and inertias ±20 %, an unknown payload, joint
friction), which the RBF network, the robust term and the outer loop's integral absorb.

``inverse_dynamics`` is the recursive Newton–Euler algorithm in the link frames, with each link's
inertia about its frame's origin (I_o = I_c + m(|c|²1 − ccᵀ)), the base accelerated upward by g
in place of gravity, and the velocity terms evaluated at q̇ (ĉ = Ĉ(q, q̇)q̇).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.policies.panda.kinematics import DH_ALPHA, N_JOINTS

# Links 1–7: (mass kg, centre of mass in the link frame m, inertia about it kg·m² as
# (I_xx, I_yy, I_zz, I_xy, I_xz, I_yz)).
LINK_INERTIALS = (
    (
        2.7063,
        (1.13988e-05, -0.0312655, -0.0693733),
        (0.0160285, 0.0138828, 0.00647658, 3.85952e-07, 1.04313e-06, 0.0031287),
    ),
    (
        2.73046,
        (-1.31766e-05, -0.0703216, 0.0311782),
        (0.0163724, 0.00653901, 0.0142075, -1.8456e-06, -6.40252e-07, -0.00317719),
    ),
    (
        2.04104,
        (0.0443483, 0.0249283, -0.03813),
        (0.00649323, 0.00783323, 0.00656373, -0.00126429, -0.00216029, -0.00116718),
    ),
    (
        2.08129,
        (-0.0385503, 0.0395256, 0.0247162),
        (0.00677046, 0.00670113, 0.00814043, 0.00224533, -0.00128868, 0.00121395),
    ),
    (
        3.00049,
        (-6.36778e-05, 0.0384124, -0.10997),
        (0.0261857, 0.0238065, 0.00678393, -8.14097e-06, -3.49411e-05, -0.00514784),
    ),
    (
        1.3235,
        (0.0510023, 0.00693267, 0.00616899),
        (0.0021383, 0.00326553, 0.0039789, -0.000150371, 0.000271447, 2.68863e-05),
    ),
    (
        1.2045,
        (0.00142316, 0.00142553, 0.134313),
        (0.00366895, 0.00366977, 0.00290765, -0.00119763, 7.11279e-05, 7.09417e-05),
    ),
)


class RigidBodyModel(NamedTuple):
    """The nominal chain as arrays for the kernels: per link its DH origin offset in the parent
    frame, mass, first moment m·c and inertia about the frame origin; and g."""

    origin: np.ndarray  # (7, 3)
    mass: np.ndarray  # (7,)
    moment: np.ndarray  # (7, 3)
    inertia: np.ndarray  # (7, 3, 3)
    gravity: float


def _inertia_matrix(xx: float, yy: float, zz: float, xy: float, xz: float, yz: float) -> np.ndarray:
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def nominal_rigid_body_model(lengths: np.ndarray, gravity: float = 9.81) -> RigidBodyModel:
    """The nominal chain with DH lengths ``lengths`` (``kinematics.nominal_theta``; the first six
    entries place the links) and ``LINK_INERTIALS``."""
    d1, d3, a4, a5, d5, a7 = (float(v) for v in lengths[:6])
    d = (d1, 0.0, d3, 0.0, d5, 0.0, 0.0)
    a = (0.0, 0.0, 0.0, a4, a5, 0.0, a7)
    origin = np.array(
        [[a[i], -math.sin(DH_ALPHA[i]) * d[i], math.cos(DH_ALPHA[i]) * d[i]] for i in range(7)]
    )
    mass = np.empty(N_JOINTS)
    moment = np.empty((N_JOINTS, 3))
    inertia = np.empty((N_JOINTS, 3, 3))
    for i, (m, com, tensor) in enumerate(LINK_INERTIALS):
        c = np.array(com)
        mass[i], moment[i] = m, m * c
        inertia[i] = _inertia_matrix(*tensor) + m * (c @ c * np.eye(3) - np.outer(c, c))
    return RigidBodyModel(origin, mass, moment, inertia, gravity)


@njit(cache=True, error_model="numpy", inline="always")
def _mv(a, x):
    """a·x for a 3×3 matrix (numba's ``@`` needs SciPy's BLAS)."""
    return np.array([a[r, 0] * x[0] + a[r, 1] * x[1] + a[r, 2] * x[2] for r in range(3)])


@njit(cache=True, error_model="numpy", inline="always")
def _mtv(a, x):
    """aᵀ·x for a 3×3 matrix."""
    return np.array([a[0, c] * x[0] + a[1, c] * x[1] + a[2, c] * x[2] for c in range(3)])


@njit(cache=True, error_model="numpy", inline="always")
def _cross3(a, b):
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


@njit(cache=True, error_model="numpy")
def inverse_dynamics(
    q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, origin, mass, moment, inertia, gravity: float
) -> np.ndarray:
    """τ = M̂(q)q̈ + Ĉ(q, q̇)q̇ + ĝ(q) by recursive Newton–Euler (the base upright, z up)."""
    n = N_JOINTS
    rots = np.empty((n, 3, 3))  # R_{i-1,i}
    w = np.zeros((n + 1, 3))
    dw = np.zeros((n + 1, 3))
    acc = np.zeros((n + 1, 3))
    acc[0, 2] = gravity
    force = np.zeros((n + 1, 3))
    torque_n = np.zeros((n + 1, 3))
    for i in range(n):
        ca, sa = math.cos(DH_ALPHA[i]), math.sin(DH_ALPHA[i])
        cq, sq = math.cos(q[i]), math.sin(q[i])
        r = np.array([[cq, -sq, 0.0], [ca * sq, ca * cq, -sa], [sa * sq, sa * cq, ca]])
        rots[i] = r
        wp = _mtv(r, w[i])
        w[i + 1] = wp
        w[i + 1, 2] += dq[i]
        dwp = _mtv(r, dw[i])
        dw[i + 1] = dwp + _cross3(wp, np.array([0.0, 0.0, dq[i]]))
        dw[i + 1, 2] += ddq[i]
        p = origin[i]
        acc[i + 1] = _mtv(r, acc[i] + _cross3(dw[i], p) + _cross3(w[i], _cross3(w[i], p)))
    tau = np.empty(n)
    for i in range(n - 1, -1, -1):
        k = i + 1
        mc = moment[i]
        f = mass[i] * acc[k] + _cross3(dw[k], mc) + _cross3(w[k], _cross3(w[k], mc))
        iw = _mv(inertia[i], w[k])
        t = _mv(inertia[i], dw[k]) + _cross3(w[k], iw) + _cross3(mc, acc[k])
        if i < n - 1:
            r = rots[i + 1]
            fc = _mv(r, force[k + 1])
            f += fc
            t += _mv(r, torque_n[k + 1]) + _cross3(origin[i + 1], fc)
        force[k] = f
        torque_n[k] = t
        tau[i] = t[2]
    return tau
