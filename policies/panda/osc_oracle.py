"""``panda-osc-oracle`` (PRIVILEGED): an operational-space force/impedance bound for the Panda.

A bound, never a deployable controller: it builds its own MuJoCo model of the *true* plant
(``envs.panda.model.load_panda_model`` with the payload, link-mass factors and joint friction of
the privileged observation) and reads the *true* local surface (K_e, z_e(t), ż_e(t)). Each step,
with MuJoCo's exact mass matrix M, bias forces b and the tool tip's Jacobian J (6×7):

    Λ = (J M⁻¹ Jᵀ)⁻¹,  τ = Jᵀ[Λ(a − J̇q̇) − F_c] + b,

so the tool's acceleration is a whatever the contact force, F_c being the true wall's force at
the tip's state (privileged, noise-free; the tangential part from the sensor). The task
acceleration a holds the tool's orientation and tracks X_d in the tangent directions
(critically damped, ω_t), and along the normal tracks the depth at which the true wall gives
F_d: z*(t) = z_e(t) − F_d(t)/K_e (B_e's term vanishes at rest), with its rate from Ḟ_d and ż_e,
blended in (critically damped, ``BLEND_FREQUENCY``) while the path is below the task's table.
Null-space:
a posture pull to q_home with M-weighted damping.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from forcetrack.envs.panda.observation import (
    DDX_DES,
    DFORCE_DES,
    DQ,
    DX,
    DX_DES,
    FORCE,
    FORCE_DES,
    OBS_DIM,
    TIME,
    X_DES,
    Q,
    X,
)
from forcetrack.envs.panda.privileged import PRIVILEGED_OBS_DIM
from forcetrack.policies.panda.inner_loop import orientation_error
from forcetrack.policies.panda.kinematics import (
    N_JOINTS,
    arm_kinematics,
    jacobian_dot_times,
    nominal_theta,
)

# The privileged entries after the observation (``envs.panda.privileged``).
PRIV_STIFFNESS, PRIV_HEIGHT, PRIV_VELOCITY = OBS_DIM, OBS_DIM + 1, OBS_DIM + 2
PRIV_PAYLOAD = OBS_DIM + 3
PRIV_SCALES = slice(OBS_DIM + 4, OBS_DIM + 4 + N_JOINTS)
PRIV_FRICTION = OBS_DIM + 4 + N_JOINTS
assert PRIV_FRICTION + 1 == PRIVILEGED_OBS_DIM
PANDA_PRIVILEGED_DIM = PRIVILEGED_OBS_DIM
BLEND_FREQUENCY = 15.0  # rad/s: the force reference's entry and exit


class PandaOSCOracle:
    """PRIVILEGED operational-space bound (module docstring); one observation at a time."""

    privileged = True
    observation_dim = PANDA_PRIVILEGED_DIM

    def __init__(
        self,
        q_home: Any,
        r_des: Any,
        *,
        damping: float = 5.0,
        tangent_frequency: float = 60.0,
        normal_frequency: float = 60.0,
        orientation_frequency: float = 60.0,
        posture_gain: float = 25.0,
        tool_length: float = 0.1,
        surface_height: float = 0.3,
        dt: float = 0.001,
    ) -> None:
        self.q_home = np.asarray(q_home, dtype=float)
        self.r_des = np.asarray(r_des, dtype=float)
        self.damping = float(damping)
        self.wt, self.wn, self.wo = tangent_frequency, normal_frequency, orientation_frequency
        self.posture_gain = float(posture_gain)
        self._plant: tuple | None = None
        self.surface_height = float(surface_height)
        self.dt = float(dt)
        self._share = np.zeros(2)
        self._t_last = -np.inf
        self._k_last: float | None = None
        self.theta = nominal_theta(tool_length)
        self.reset()

    def reset(self, n_envs: int | None = None) -> None:
        if n_envs not in (None, 1):
            raise ValueError("panda-osc-oracle runs one episode at a time (n_envs = 1)")
        self._share = np.zeros(2)
        self._t_last = -np.inf

    def _model(self, obs: np.ndarray):
        import mujoco

        from forcetrack.envs.panda.model import TIP_SITE, load_panda_model

        plant = (float(obs[PRIV_PAYLOAD]), tuple(obs[PRIV_SCALES]), float(obs[PRIV_FRICTION]))
        if plant != self._plant:
            self._plant = plant
            self.m = load_panda_model(
                payload_mass=plant[0], link_mass_scale=plant[1], joint_friction=0.0
            )
            self.d = mujoco.MjData(self.m)
            self.site = self.m.site(TIP_SITE).id
            self.jac = np.zeros((6, self.m.nv))
            self.mass = np.zeros((self.m.nv, self.m.nv))
        return mujoco

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape != (PANDA_PRIVILEGED_DIM,):
            raise ValueError(
                f"panda-osc-oracle needs the privileged observation ({PANDA_PRIVILEGED_DIM},), "
                f"got {obs.shape}"
            )
        mujoco = self._model(obs)
        m, d = self.m, self.d
        q, dq = obs[Q], obs[DQ]
        d.qpos[:] = q
        d.qvel[:] = dq
        mujoco.mj_forward(m, d)
        mujoco.mj_jacSite(m, d, self.jac[:3], self.jac[3:], self.site)
        mujoco.mj_fullM(m, d, self.mass)
        jac = self.jac
        minv_jt = np.linalg.solve(self.mass, jac.T)
        lam = np.linalg.inv(jac @ minv_jt)
        x, dx = obs[X], obs[DX]
        omega = jac[3:] @ dq
        xd, dxd, ddxd = obs[X_DES].copy(), obs[DX_DES].copy(), obs[DDX_DES].copy()
        ke = obs[PRIV_STIFFNESS]
        ze, dze = obs[PRIV_HEIGHT], obs[PRIV_VELOCITY]
        fd, dfd = obs[FORCE_DES][2], obs[DFORCE_DES][2]
        # The depth at which the true wall gives F_d, blended in while the path is below the
        # task's table (the contact window the metrics and the controllers use), by a critically
        # damped share (BLEND_FREQUENCY) so the reference stays smooth.
        t = obs[TIME]
        if t <= self._t_last:
            self._share = np.zeros(2)
            self._k_last = None
        self._t_last = t
        target_share = 1.0 if xd[2] < self.surface_height else 0.0
        share, dshare = self._share
        w = BLEND_FREQUENCY
        ddshare = w * w * (target_share - share) - 2.0 * w * dshare
        self._share = np.array([share + self.dt * dshare, dshare + self.dt * ddshare])
        # K_e(y) changes along a stiffness profile: its rate, from the last step's (privileged).
        dke = 0.0 if self._k_last is None else (ke - self._k_last) / self.dt
        self._k_last = ke
        depth = ze - fd / ke
        ddepth = dze - dfd / ke + fd * dke / (ke * ke)
        xd[2], dxd[2], ddxd[2] = (
            xd[2] + share * (depth - xd[2]),
            dxd[2] + share * (ddepth - dxd[2]) + dshare * (depth - xd[2]),
            (1.0 - share) * ddxd[2] + 2.0 * dshare * (ddepth - dxd[2]) + ddshare * (depth - xd[2]),
        )
        if xd[2] < depth:  # never deeper than where the true wall gives F_d (a stiff wall's impact)
            xd[2], dxd[2], ddxd[2] = depth, ddepth, 0.0
        a = np.empty(6)
        wt, wn = self.wt, self.wn
        gains = np.array([wt, wt, wn])
        a[:3] = ddxd + 2.0 * gains * (dxd - dx) + gains**2 * (xd - x)
        rot = d.site_xmat[self.site].reshape(3, 3)
        a[3:] = self.wo**2 * orientation_error(rot, self.r_des) - 2.0 * self.wo * omega
        # J̇q̇ from the DH kinematics (exactly the model's: tests/test_panda_controllers.py).
        _, axes, om, u = arm_kinematics(q, dq)
        jdq = jacobian_dot_times(axes, om, u, self.theta, dq)
        penetration = ze - x[2]
        contact = np.zeros(6)
        contact[:2] = obs[FORCE][:2]
        if penetration > 0.0:
            contact[2] = max(0.0, ke * penetration + self.damping * (dze - dx[2]))
        force = lam @ (a - jdq) - contact
        tau = jac.T @ force + d.qfrc_bias
        null = np.eye(m.nv) - jac.T @ lam @ minv_jt.T  # Nᵀ, dynamically consistent
        posture = self.mass @ (
            self.posture_gain * (self.q_home - q) - 2.0 * np.sqrt(self.posture_gain) * dq
        )
        tau += null @ posture
        return tau, None
