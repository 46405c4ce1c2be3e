"""The Panda plant (``forcetrack/PandaWall-v0``): model against its sources, the table's force
law, energy, and the task's home pose. Needs the ``panda`` extra (skipped without it)."""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("numba")
from forcetrack.envs.panda import model as panda_model  # noqa: E402

try:
    panda_model.asset_dir()
except ModuleNotFoundError:
    pytest.skip(
        "the Panda's assets (gymnasium-robotics) are not installed", allow_module_level=True
    )

from forcetrack.envs.panda.env import PandaWallEnv, effective_mass  # noqa: E402
from forcetrack.envs.panda.model import (  # noqa: E402
    TIP_SITE,
    TORQUE_LIMITS,
    load_panda_model,
)
from forcetrack.envs.panda.observation import unpack_panda_obs  # noqa: E402
from forcetrack.envs.panda.task import Q_HOME, R_DES, panda_task  # noqa: E402
from forcetrack.envs.wall import FRICTION_SPEED  # noqa: E402

# Franka's DH table (Craig's modified convention): (a, d, α) per joint, then the flange.
FRANKA_DH = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
)
FLANGE = 0.107


def dh_transform(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array(
        [[ct, -st, 0, a], [st * ca, ct * ca, -sa, -d * sa], [st * sa, ct * sa, ca, d * ca],
         [0, 0, 0, 1.0]]
    )  # fmt: skip


def franka_tool_pose(q: np.ndarray) -> np.ndarray:
    """The tool tip's pose from Franka's published DH table, the flange and TOOL_LENGTH."""
    pose = np.eye(4)
    for (a, d, alpha), theta in zip(FRANKA_DH, q, strict=True):
        pose = pose @ dh_transform(a, d, alpha, theta)
    return pose @ dh_transform(0.0, FLANGE + panda_model.TOOL_LENGTH, 0.0, 0.0)


def test_kinematics_are_frankas_dh_table():
    """The tip's pose over random joint angles in the Panda's ranges: Franka's DH table to
    rounding (1e-12 m / 1e-12): the loader's exact link-6/7 frames give Franka's convention."""
    model = load_panda_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pose = franka_tool_pose(q)
        np.testing.assert_allclose(data.site(TIP_SITE).xpos, pose[:3, 3], atol=1e-12)
        np.testing.assert_allclose(data.site(TIP_SITE).xmat.reshape(3, 3), pose[:3, :3], atol=1e-12)


def test_masses_are_the_assets_and_inertias_the_meshes():
    """Link masses are the MJCF's geom masses (links 1–7; link 7 carries the hand, the welded
    fingers their own inertial), 18.0 kg in all; the mesh-free physics model keeps exactly the
    inertia MuJoCo computed from the meshes."""
    chain = ET.parse(os.path.join(panda_model.asset_dir(), "chain.xml")).getroot()
    bodies = {b.get("name"): b for b in chain.iter("body")}
    model = load_panda_model()
    for i, name in enumerate(panda_model.LINK_BODIES):
        expected = sum(float(g.get("mass", 0)) for g in bodies[name].findall("geom"))
        assert model.body(name).mass[0] == pytest.approx(expected, rel=1e-12), (i, name)
    assert model.body("panda0_link7").mass[0] == pytest.approx(0.2 + 0.81909, rel=1e-12)
    assert model.body_mass.sum() == pytest.approx(18.0, abs=1e-5)
    visual = load_panda_model(visual=True)
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat"):
        np.testing.assert_array_equal(getattr(model, field), getattr(visual, field))


def test_motors_limits_timestep_and_no_contacts():
    env = PandaWallEnv()
    model = env.physics.model
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 1], TORQUE_LIMITS)
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 0], -np.array(TORQUE_LIMITS))
    assert model.nu == model.nq == 7
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.opt.timestep == 0.001 / env.physics.substeps
    np.testing.assert_array_equal(model.dof_damping, 0.0)


def test_substeps_follow_the_two_link_rule_with_the_tip_effective_mass():
    """(√(K_e/m) + B_e/m)·h ≤ 0.1 per physics step: 1 to 30 kN/m at m ≈ 3.5 kg, more above."""
    mass = effective_mass(load_panda_model(), np.array(Q_HOME))
    assert 2.0 < mass < 6.0
    for stiffness in (300.0, 2000.0, 30_000.0, 300_000.0):
        env = PandaWallEnv(wall_stiffness=stiffness)
        env.reset(seed=0)
        n = env.physics.substeps
        rate = math.sqrt(stiffness / mass) + 5.0 / mass
        assert rate * 0.001 / n <= 0.1 < rate * 0.001 / max(n - 1, 1e-9) or n == 1


def hold_torque(env: PandaWallEnv, q: np.ndarray) -> np.ndarray:
    """Gravity compensation at ``q`` (the test's own use of the model)."""
    data = mujoco.MjData(env.physics.model)
    data.qpos[:] = q
    mujoco.mj_forward(env.physics.model, data)
    return data.qfrc_bias.copy()


def tip_push(env: PandaWallEnv, force: np.ndarray) -> np.ndarray:
    """Jᵀ·force: the torques that push the tip with ``force`` (N, world)."""
    model, data = env.physics.model, env.physics.data
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, model.site(TIP_SITE).id)
    return jacp.T @ force


@pytest.mark.parametrize("stiffness", [300.0, 2000.0, 30_000.0])
def test_sensed_force_is_the_wall_law_of_the_tool_state(stiffness):
    """Every step of a pressing, sliding rollout: the sensed force (no noise) is
    F_n = max(0, K_e·δ + B_e·δ̇), δ = z_e − z, from the observed tip state, and the friction
    −μ·F_n·tanh(|v_t|/v_s)·v_t/|v_t|; to 1e-9 (both are evaluated at the same state)."""
    mu, damping, z_e = 0.3, 20.0, 0.355  # the table 5 mm above the home tip
    env = PandaWallEnv(wall_stiffness=stiffness, wall_damping=damping, wall_position=z_e,
                       wall_friction=mu)  # fmt: skip
    obs, _ = env.reset(seed=0)
    hold = hold_torque(env, np.array(Q_HOME))
    pressed = 0
    for k in range(400):
        o = unpack_panda_obs(obs)
        push = tip_push(
            env, np.array([3.0 * math.sin(0.02 * k), 5.0, -10.0 - 5.0 * math.sin(0.01 * k)])
        )
        pd = 30.0 * (np.array(Q_HOME) - o.q) - 3.0 * o.dq
        obs, _, terminated, _, info = env.step(hold + pd + push)
        assert not terminated
        o = unpack_panda_obs(obs)
        delta, rate = z_e - o.x[2], -o.dx[2]
        normal = max(0.0, stiffness * delta + damping * rate) if delta > 0 else 0.0
        assert o.force[2] == pytest.approx(normal, rel=1e-9, abs=1e-9)
        speed = math.hypot(o.dx[0], o.dx[1])
        friction = mu * normal * math.tanh(speed / FRICTION_SPEED)
        expected = -friction * o.dx[:2] / speed if speed > 0 else np.zeros(2)
        np.testing.assert_allclose(o.force[:2], expected, rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(info["contact_force"], o.force)
        pressed += normal > 1.0
    assert pressed > 50  # the law is exercised in contact (and out of it at the bounces)


def test_the_force_acts_at_the_tip():
    """Zero gravity, zero torque, the tip at rest 1 mm in a 20 kN/m table: after one step the
    tip moves up at v_z = h·F_n/m_eff (m_eff the effective mass along the normal), to 2 %
    (the force and J change within the step)."""
    env = PandaWallEnv(wall_stiffness=20_000.0, wall_damping=0.0, wall_position=0.351)
    env.physics.model.opt.gravity[:] = 0.0
    obs, _ = env.reset(seed=0)
    force = unpack_panda_obs(obs).force[2]
    assert force == pytest.approx(20.0, rel=1e-6)
    obs, *_ = env.step(np.zeros(7))
    mass = effective_mass(env.physics.model, np.array(Q_HOME))
    assert unpack_panda_obs(obs).dx[2] == pytest.approx(0.001 * force / mass, rel=0.02)


def test_energy_is_conserved_to_the_integrators_first_order():
    """No table, no damping, no friction, zero torque, gravity on: the arm falls from home with
    a push. Semi-implicit Euler's energy error is bounded and first order in h: over 0.3 s it is
    below 0.1 J at 1 ms (the arm gains ~J of kinetic energy) and halves with h (ratio 2 ± 0.2)."""
    errors = []
    for dt in (0.001, 0.0005):
        env = PandaWallEnv(wall_position=-10.0, dt=dt, dq0=(0.3, -0.2, 0.3, 0.2, -0.3, 0.3, 0.5))
        env.reset(seed=0)
        model, data = env.physics.model, env.physics.data
        model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
        mujoco.mj_forward(model, data)
        start = data.energy.sum()
        worst = 0.0
        for _ in range(round(0.3 / dt)):
            env.step(np.zeros(7))
            mujoco.mj_energyPos(model, data)
            mujoco.mj_energyVel(model, data)
            worst = max(worst, abs(data.energy.sum() - start))
            assert data.nefc == 0  # no joint limit reached: nothing dissipates
        errors.append(worst)
    assert errors[0] < 0.1
    assert errors[0] / errors[1] == pytest.approx(2.0, abs=0.2)


def test_home_pose_is_the_tasks_start_with_the_tool_down():
    model = load_panda_model()
    data = mujoco.MjData(model)
    data.qpos[:] = Q_HOME
    mujoco.mj_kinematics(model, data)
    task = panda_task(1)
    np.testing.assert_allclose(data.site(TIP_SITE).xpos, task.start, atol=1e-9)
    np.testing.assert_allclose(data.site(TIP_SITE).xmat.reshape(3, 3), R_DES, atol=1e-9)
    margin = np.minimum(Q_HOME - model.jnt_range[:, 0], model.jnt_range[:, 1] - Q_HOME)
    assert margin.min() > 0.75


def test_payload_link_masses_and_joint_friction_reach_the_model():
    env = PandaWallEnv(payload_mass=0.7, link_mass_scale=(1.2,) * 7, joint_friction=0.5)
    model = env.physics.model
    base = load_panda_model()
    assert model.body("payload").mass[0] == 0.7
    ids = panda_model.link_body_ids(model)
    np.testing.assert_allclose(model.body_mass[ids], 1.2 * base.body_mass[ids], rtol=1e-15)
    np.testing.assert_allclose(model.body_inertia[ids], 1.2 * base.body_inertia[ids], rtol=1e-15)
    np.testing.assert_array_equal(model.dof_frictionloss, 0.5)
    env.reset(seed=0, options={"payload_mass": 0.0})
    assert env.physics.model.body("payload").mass[0] == 0.0


def test_stiffness_profile_and_surface_motion_are_the_two_link_functions():
    """K_e at the tip's y is the profile's interpolation, z_e(t) = z_e + A·sin(2πft + φ): the
    info's truth and the sensed force follow them (noise-free)."""
    profile = ((-0.1, 1000.0), (0.0, 5000.0))
    motion = (0.002, 1.5, 0.3)
    env = PandaWallEnv(wall_stiffness_profile=profile, wall_motion=motion, wall_position=0.354,
                       wall_damping=0.0)  # fmt: skip
    obs, info = env.reset(seed=0)
    hold = hold_torque(env, np.array(Q_HOME))
    for k in range(300):
        o = unpack_panda_obs(obs)
        push = tip_push(env, np.array([0.0, 20.0, -5.0]))  # slide towards +y through the ramp
        obs, _, terminated, _, info = env.step(hold + 30.0 * (np.array(Q_HOME) - o.q) + push)
        assert not terminated
        o = unpack_panda_obs(obs)
        t = float(o.time)
        height = 0.354 + motion[0] * math.sin(2 * math.pi * motion[1] * t + motion[2])
        y = o.x[1]
        stiffness = float(np.interp(y, [-0.1, 0.0], [1000.0, 5000.0]))
        assert info["surface_height"] == pytest.approx(height, abs=1e-15)
        assert info["surface_stiffness"] == pytest.approx(stiffness, rel=1e-12)
        expected = max(0.0, stiffness * (height - o.x[2])) if o.x[2] < height else 0.0
        assert o.force[2] == pytest.approx(expected, rel=1e-9, abs=1e-9), k


def test_privileged_channel_is_the_true_table_and_plant():
    from forcetrack.envs.panda.privileged import PRIVILEGED_OBS_DIM, PrivilegedPandaWall

    env = PrivilegedPandaWall(
        PandaWallEnv(
            wall_motion=(0.01, 1.0, 0.0),
            payload_mass=0.4,
            joint_friction=0.1,
            link_mass_scale=(1.1,) * 7,
        )
    )
    obs, info = env.reset(seed=0)
    for _ in range(3):
        obs, _, _, _, info = env.step(np.zeros(7))
    assert obs.shape == (PRIVILEGED_OBS_DIM,)
    np.testing.assert_array_equal(
        obs[39:42], [info["surface_stiffness"], info["surface_height"], info["surface_velocity"]]
    )
    np.testing.assert_array_equal(obs[42:], [0.4, *(1.1,) * 7, 0.1])


def test_joint_friction_is_coulomb():
    """Zero gravity, a torque on the wrist (joint 7) alone for 50 ms: with 0.5 N·m of friction,
    0.3 N·m barely moves it (MuJoCo's dry friction is a soft constraint: it creeps at < 5 % of
    the frictionless speed), and 0.8 N·m accelerates it as 0.3 N·m does without friction (the
    0.5 N·m subtracted; to 5 %)."""

    def wrist_speed(friction: float, torque: float) -> float:
        env = PandaWallEnv(joint_friction=friction, wall_position=-10.0)
        env.physics.model.opt.gravity[:] = 0.0
        env.reset(seed=0)
        action = np.zeros(7)
        action[6] = torque
        for _ in range(50):
            obs, _, terminated, _, _ = env.step(action)
            assert not terminated
        return float(unpack_panda_obs(obs).dq[6])

    free = wrist_speed(0.0, 0.3)
    assert abs(wrist_speed(0.5, 0.3)) < 0.05 * free
    assert wrist_speed(0.5, 0.8) == pytest.approx(free, rel=0.05)
