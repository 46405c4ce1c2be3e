"""The Panda's n-joint controllers: nominal kinematics and dynamics against MuJoCo's model of the
same arm, the θ-linear identities of the adaptive Jacobian, and closed loops on the nominal table
(``docs/panda-controllers.md``)."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from forcetrack.policies.panda.kinematics import (
    arm_kinematics,
    force_regressor,
    jacobian_dot_times,
    nominal_theta,
    position_jacobian,
    tip_position,
    velocity_regressor,
)

RNG = np.random.default_rng(25)
Q_SAMPLES = [RNG.uniform(-1.5, 1.5, 7) + np.array([0, 0, 0, -1.6, 0, 1.6, 0]) for _ in range(5)]


def _full_jacobian(q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> np.ndarray:
    _, axes, _, u = arm_kinematics(q, dq)
    return np.vstack([position_jacobian(axes, u, theta), axes.T])


@pytest.mark.parametrize("q", Q_SAMPLES)
def test_jacobian_and_its_rate_match_finite_differences(q: np.ndarray) -> None:
    theta = nominal_theta(0.1) * RNG.uniform(0.9, 1.1, 7)  # any θ: the identities are exact
    dq = RNG.normal(size=7)
    base = np.zeros(3)
    h = 1e-6
    numeric = np.stack(
        [(tip_position(q + h * e, theta, base) - tip_position(q - h * e, theta, base)) / (2 * h)
         for e in np.eye(7)], axis=1,
    )  # fmt: skip
    _, axes, omega, u = arm_kinematics(q, dq)
    assert np.abs(position_jacobian(axes, u, theta) - numeric).max() < 1e-8
    rate = (_full_jacobian(q + h * dq, dq, theta) - _full_jacobian(q - h * dq, dq, theta)) / (2 * h)
    v = RNG.normal(size=7)
    assert np.abs(jacobian_dot_times(axes, omega, u, theta, v) - rate @ v).max() < 1e-7


@pytest.mark.parametrize("q", Q_SAMPLES)
def test_regressors_are_linear_in_the_lengths(q: np.ndarray) -> None:
    """Ĵ(q, θ)q̇ = Y(q, q̇)θ and Ĵᵀ(q, θ)F = Y_f(q, F)θ (eq. 34, 35) for any θ."""
    dq, force = RNG.normal(size=7), RNG.normal(size=3) * 20.0
    _, axes, omega, u = arm_kinematics(q, dq)
    for theta in (nominal_theta(0.1), RNG.normal(size=7)):
        jac = position_jacobian(axes, u, theta)
        assert np.abs(velocity_regressor(omega, u) @ theta - jac @ dq).max() < 1e-12
        assert np.abs(force_regressor(axes, u, force) @ theta - jac.T @ force).max() < 1e-11
    # d1 lifts the whole arm: it never enters the Jacobian, so eq. (64) leaves it alone.
    assert np.all(velocity_regressor(omega, u)[:, 0] == 0.0)


# ----------------------------------------------------------------- against the simulated model
# The rest needs the ``panda`` extra (MuJoCo and the Franka assets).
HAVE_PANDA = all(importlib.util.find_spec(p) for p in ("mujoco", "gymnasium_robotics"))
needs_panda = pytest.mark.skipif(not HAVE_PANDA, reason="needs the panda extra")
if HAVE_PANDA:
    import mujoco

    from forcetrack.envs.panda.model import LINK_BODIES, TIP_SITE, TOOL_LENGTH, load_panda_model
    from forcetrack.envs.panda.task import panda_task
    from forcetrack.policies.panda.dynamics import (
        LINK_INERTIALS,
        inverse_dynamics,
        nominal_rigid_body_model,
    )


@needs_panda
@pytest.mark.parametrize("q", Q_SAMPLES)
def test_dh_kinematics_match_the_mjcf(q: np.ndarray) -> None:
    """Franka's DH table with the tool gives MuJoCo's tool tip and flange rotation."""
    model = load_panda_model()
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    rot, *_ = arm_kinematics(q, np.zeros(7))
    tip = tip_position(q, nominal_theta(TOOL_LENGTH), np.zeros(3))
    assert np.abs(tip - data.site(TIP_SITE).xpos).max() < 1e-9
    flange = data.body(LINK_BODIES[-1]).xmat.reshape(3, 3)
    assert np.abs(rot[7] - flange).max() < 1e-9


@needs_panda
def test_nominal_inertials_are_the_models_to_six_digits() -> None:
    model = load_panda_model()
    for i, (mass, com, _) in enumerate(LINK_INERTIALS[:6]):
        body = model.body(LINK_BODIES[i])
        assert mass == pytest.approx(float(body.mass[0]), rel=1e-5)
        assert np.allclose(com, body.ipos, rtol=1e-5, atol=1e-9)


@needs_panda
@pytest.mark.parametrize("q", Q_SAMPLES)
def test_nominal_inverse_dynamics_match_mujoco(q: np.ndarray) -> None:
    """RNEA on the nominal table = MuJoCo's M q̈ + c + g of the unperturbed plant, to the table's
    six-digit rounding (≤ 1e-4 N·m against torques of tens of N·m)."""
    model = load_panda_model()
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    data = mujoco.MjData(model)
    dq, ddq = RNG.normal(size=7), RNG.normal(size=7)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, dq, ddq
    mujoco.mj_inverse(model, data)
    tau = inverse_dynamics(q, dq, ddq, *nominal_rigid_body_model(nominal_theta(TOOL_LENGTH)))
    assert np.abs(tau - data.qfrc_inverse).max() < 1e-4


def _closed_loop(policy, stiffness: float, seconds: float, extra=None) -> np.ndarray:
    """Own small closed loop (the wall law at the tip, applied as joint torques): |F − F_d| over
    the first second of the slide (3–4 s), Case 1 on the nominal table."""
    task = panda_task(1)
    model = load_panda_model()
    data = mujoco.MjData(model)
    data.qpos[:] = task.q_home
    site = model.site(TIP_SITE).id
    jacp, jacr = np.zeros((3, 7)), np.zeros((3, 7))
    limits = np.array([87.0] * 4 + [12.0] * 3)
    policy.reset()
    errors = []
    for k in range(int(seconds * 1000)):
        t = k * 0.001
        mujoco.mj_forward(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        x, dx = data.site_xpos[site].copy(), jacp @ data.qvel
        depth = task.surface_height - x[2]
        force = np.array([0.0, 0.0, max(0.0, stiffness * depth - 5.0 * dx[2]) if depth > 0 else 0])
        ref = task.reference(t)
        obs = np.concatenate(
            [data.qpos, data.qvel, x, dx, force, ref.x, ref.dx, ref.ddx, ref.force, ref.dforce, [t]]
        )
        if extra is not None:
            obs = np.concatenate([obs, extra])
        tau, _ = policy.predict(obs)
        data.ctrl[:] = np.clip(tau, -limits, limits)
        data.qfrc_applied[:] = jacp.T @ force
        mujoco.mj_step(model, data)
        if t >= 3.0:
            errors.append(force[2] - ref.force[2])
    return np.abs(errors)


@needs_panda
@pytest.mark.slow
@pytest.mark.parametrize(
    "kind", ["annpftic", "aftic", "annpftic-robust", "annpftic-robust-dynamic"]
)
def test_controllers_hold_the_force_on_the_nominal_table(kind: str) -> None:
    """On the assumed table (2000 N/m, 0.30 m) the environment inverse is exact, so the steady
    force error vanishes; what remains is the slide's start. Bound: 2.5 % of F_d = 20 N."""
    from forcetrack.policies.panda.config import PandaGeometry
    from forcetrack.policies.panda.policy import PandaImpedancePolicy, panda_controller_config

    task = panda_task(1)
    geometry = PandaGeometry(q_home=task.q_home, r_des=task.R_des)
    policy = PandaImpedancePolicy(panda_controller_config(kind, geometry, task.surface_height))
    errors = _closed_loop(policy, 2000.0, 4.0)
    assert errors.max() < 0.5


@needs_panda
@pytest.mark.slow
def test_osc_oracle_holds_the_force_with_the_true_model() -> None:
    """With MuJoCo's exact model and the true wall the bound's force error is the integration's
    (≤ 0.05 N, 0.25 % of F_d)."""
    from forcetrack.policies.panda.osc_oracle import PandaOSCOracle

    task = panda_task(1)
    oracle = PandaOSCOracle(task.q_home, task.R_des)
    extra = np.array([2000.0, task.surface_height, 0.0, 0.0, *([1.0] * 7), 0.0])
    assert oracle.privileged
    assert _closed_loop(oracle, 2000.0, 4.0, extra).max() < 0.05


@needs_panda
@pytest.mark.slow
def test_trace_reports_the_last_steps_mode_command_force_and_theta() -> None:
    """After 3.5 s of Case 1 on the nominal table the controller is in contact, its F_d* is the
    task's 20 N, its command X_c follows the path tangentially (position control there: X_c's
    x and y are the reference's) and θ̂ stays inside its bounds; the trace holds copies."""
    from forcetrack.policies.modes import CONTACT
    from forcetrack.policies.panda.config import PandaGeometry
    from forcetrack.policies.panda.policy import PandaImpedancePolicy, panda_controller_config

    task = panda_task(1)
    geometry = PandaGeometry(q_home=task.q_home, r_des=task.R_des)
    policy = PandaImpedancePolicy(
        panda_controller_config("annpftic", geometry, task.surface_height)
    )
    _closed_loop(policy, 2000.0, 3.5)
    trace = policy.trace()
    assert trace.mode.tolist() == [CONTACT]
    assert trace.force_des[0] == pytest.approx(20.0)
    reference = task.reference(3.499)  # the last step's
    np.testing.assert_allclose(trace.command[0, :2], reference.x[:2], atol=1e-12)
    config = policy.model.config[0]
    assert np.all(trace.theta[0] >= config["theta_lo"]) and np.all(
        trace.theta[0] <= config["theta_hi"]
    )
    trace.theta[0] += 1.0
    assert not np.array_equal(policy.trace().theta, trace.theta)
