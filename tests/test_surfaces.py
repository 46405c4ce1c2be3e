"""Surfaces that change under the tool: stiffness profile, moving wall, friction.

Physics tests that would catch an error in ``envs.wall`` / ``envs.integrator``, the defaults'
bit-identity, and the table/options plumbing. See ``docs/surfaces.md``.
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from forcetrack import envs  # noqa: F401  (registers the env)
from forcetrack.envs.arm import forward_kinematics, jacobian, mechanical_energy
from forcetrack.envs.config import ArmParams, PlantParams, RandomizationConfig, WallParams
from forcetrack.envs.integrator import contact_force, integrate
from forcetrack.envs.observation import DQ, FORCE, TIME, Q
from forcetrack.envs.privileged import PRIVILEGED_OBS_DIM, PrivilegedWall, PrivilegedWallVector
from forcetrack.envs.wall import FRICTION_SPEED

DT = 0.001


def _row(**wall) -> np.ndarray:
    """A frictionless (joints), undisturbed plant row with the given wall."""
    return PlantParams(wall=WallParams(**wall), friction=False, disturbance=False).to_array()


def _expected_force(t, q, dq, wall: WallParams) -> tuple[float, float]:
    """The wall's law written out independently (numpy): docs/surfaces.md, eqs. S1–S4."""
    x, y = forward_kinematics(q[0], q[1], 1.0, 1.0)
    j = np.array(jacobian(q[0], q[1], 1.0, 1.0)).reshape(2, 2)
    vx, vy = j @ dq
    xe, vxe = wall.position, 0.0
    if wall.motion is not None:
        a, f, phi = wall.motion
        xe += a * math.sin(2 * math.pi * f * t + phi)
        vxe = 2 * math.pi * f * a * math.cos(2 * math.pi * f * t + phi)
    k = wall.stiffness
    if wall.stiffness_profile is not None:
        ys, ks = np.array(wall.stiffness_profile).T
        k = float(np.interp(y, ys, ks))  # constant beyond the ends
    if x < xe:
        return 0.0, 0.0
    fx = max(0.0, k * (x - xe) + wall.damping * (vx - vxe))
    return fx, wall.friction * fx * math.tanh(vy / FRICTION_SPEED)


def test_measured_force_matches_its_definition_along_a_driven_motion():
    """Force along the motion a controller drives, on a moving, graded, rough wall: obs == law."""
    from forcetrack.policies import ANNPFTICRobustPolicy

    wall = {
        "wall_stiffness_profile": ((0.1, 3000.0), (0.3, 9000.0)),
        "wall_motion": (0.003, 1.0, 0.4),
        "wall_friction": 0.3,
    }
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", **wall)
    obs, _ = env.reset(seed=0)
    policy = ANNPFTICRobustPolicy()
    touching = 0
    for _ in range(5000):
        obs, *_ = env.step(policy.predict(obs)[0])
        expected = _expected_force(obs[TIME], obs[Q], obs[DQ], env.unwrapped.plant.wall)
        assert obs[FORCE] == pytest.approx(expected, rel=1e-12, abs=1e-9)
        touching += expected[0] > 0.0
    assert touching > 1000  # the check ran in contact


def _sliding_start():
    """Joint state with the tip 2 cm inside the wall at x_e = 1, sliding along +y at 0.5 m/s,
    and the torque pressing it in with 40 N (its spring force there)."""
    q = np.array([0.2, 1.6])
    x, _ = forward_kinematics(*q, 1.0, 1.0)
    j = np.array(jacobian(*q, 1.0, 1.0)).reshape(2, 2)
    dq = np.linalg.solve(j, [0.0, 0.5])
    return q, dq, x - 0.02, j.T @ np.array([40.0, 0.0])


def test_work_of_friction_equals_the_energy_dissipated():
    """B_e = 0, no joint friction, no gravity, a constant torque holding the tool on the wall
    while it slides: E(T) − E(0) = τ·Δq + ∫ F_friction·ẏ dt, the friction's work < 0."""
    q, dq, xe, torque = _sliding_start()
    p = PlantParams(
        arm=ArmParams(g=0.0),
        wall=WallParams(damping=0.0, position=xe, friction=0.2),
        friction=False,
        disturbance=False,
    ).to_array()

    def energy(s):
        x, _ = forward_kinematics(s[0], s[1], 1.0, 1.0)
        return mechanical_energy(*s, *p[:5]) + 0.5 * p[5] * max(0.0, x - xe) ** 2

    def friction_power(s):
        fx, fy = contact_force(0.0, *s, p)
        assert fx > 0.0  # in contact throughout: the power is smooth
        vy = np.array(jacobian(s[0], s[1], 1.0, 1.0)).reshape(2, 2)[1] @ s[2:]
        return -fy * vy  # the wall's friction on the tool, −F_y, times the sliding speed

    for step, tolerance in ((1e-4, 1e-7), (DT, 1e-5)):
        state = np.array([*q, *dq])
        e0, work, power = energy(state), 0.0, friction_power(state)
        for k in range(round(0.1 / step)):
            integrate(state, k * step, *torque, p, step, 1)
            new_power = friction_power(state)
            work += 0.5 * (power + new_power) * step  # trapezoid: O(step²)
            power = new_power
        dissipated = energy(state) - e0 - torque @ (state[:2] - q)
        assert work < -0.2  # friction did take energy out (≈ μ·F·distance)
        assert dissipated == pytest.approx(work, rel=tolerance)


def test_friction_opposes_sliding_and_is_smoothed_at_rest():
    q, dq, xe, _ = _sliding_start()
    p = _row(position=xe, friction=0.5)
    fx, fy = contact_force(0.0, *q, *dq, p)
    assert fx > 0.0 and fy == pytest.approx(0.5 * fx, rel=1e-8)  # tool slides +y: drags the wall
    fx0, fy0 = contact_force(0.0, *q, 0.0, 0.0, p)
    assert fy0 == 0.0 and fx0 > 0.0  # no sliding, no friction (the smoothing's zero)


def _approach(p, substeps, seconds=0.25):
    """A passive arm thrown at the wall: impact, bounce, impacts again (q, q̇ at the end)."""
    q = np.array([0.2, 1.6])
    j = np.array(jacobian(*q, 1.0, 1.0)).reshape(2, 2)
    state = np.array([*q, *np.linalg.solve(j, [0.3, 0.0])])  # 0.3 m/s towards the wall
    events = 0
    for k in range(round(seconds / DT)):
        events += integrate(state, k * DT, 0.0, 0.0, p, DT, substeps)
    return state, events


def test_contact_events_are_located_against_the_moving_wall():
    """Impacts on an oscillating wall keep RK4's fourth order: halving the step divides the error
    by ~16. Locating the crossing of the still x_e instead would leave an O(h) force jump."""
    x0, _ = forward_kinematics(0.2, 1.6, 1.0, 1.0)
    p = _row(position=x0 + 0.01, stiffness=20000.0, motion=(0.005, 2.0, 1.0))
    reference, events = _approach(p, 64)
    assert events >= 2
    errors = [np.abs(_approach(p, n)[0] - reference).max() for n in (4, 8)]
    assert errors[0] / errors[1] > 10.0
    assert errors[0] < 1e-7


def test_moving_wall_energy_balance_locates_contact_at_the_moving_surface():
    """B_e = 0: E_arm + ½K_e·δ² + ∫ F_x·ẋ_e dt is constant (δ = x − x_e(t) in contact): the wall
    does work −F_x·ẋ_e on the spring. A contact switched anywhere but at δ = 0 (say, at the still
    x_e) makes ½K_e·δ² jump at each impact and breaks the balance."""
    x0, _ = forward_kinematics(0.2, 1.6, 1.0, 1.0)
    p = _row(position=x0 + 0.01, stiffness=20000.0, damping=0.0, motion=(0.005, 2.0, 1.0))
    q = np.array([0.2, 1.6])
    j = np.array(jacobian(*q, 1.0, 1.0)).reshape(2, 2)
    state = np.array([*q, *np.linalg.solve(j, [0.3, 0.0])])
    step = 1e-4

    def balance_terms(s, t):
        x, _ = forward_kinematics(s[0], s[1], 1.0, 1.0)
        a, f, phi = 0.005, 2.0, 1.0
        xe = p[7] + a * math.sin(2 * math.pi * f * t + phi)
        vxe = 2 * math.pi * f * a * math.cos(2 * math.pi * f * t + phi)
        fx, _ = contact_force(t, *s, p)
        stored = mechanical_energy(*s, *p[:5]) + 0.5 * p[5] * max(0.0, x - xe) ** 2
        return stored, fx * vxe

    stored0, power = balance_terms(state, 0.0)
    work, events, worst = 0.0, 0, 0.0
    for k in range(round(0.25 / step)):
        events += integrate(state, k * step, 0.0, 0.0, p, step, 1)
        stored, new_power = balance_terms(state, (k + 1) * step)
        work += 0.5 * (power + new_power) * step
        power = new_power
        worst = max(worst, abs(stored + work - stored0))
    assert events >= 2
    assert worst < 1e-6  # J; the kinetic energy exchanged is ~0.1 J


def _slide_across(p, substeps, seconds=0.2):
    """The tip pressed into the wall by a constant torque, sliding along +y at 0.4 m/s."""
    q = np.array([0.0, 1.2])
    _, y_start = forward_kinematics(*q, 1.0, 1.0)
    j = np.array(jacobian(*q, 1.0, 1.0)).reshape(2, 2)
    dq = np.linalg.solve(j, [0.0, 0.4])
    state = np.array([*q, *dq])
    torque = j.T @ np.array([60.0, 0.0])  # push along +x (no gravity in this plant)
    events = 0
    for k in range(round(seconds / DT)):
        events += integrate(state, k * DT, *torque, p, DT, substeps)
    return state, events, y_start


def test_stiffness_step_is_located_as_an_event_and_keeps_fourth_order():
    """Crossing a 10× stiffness step in contact: the breakpoint is an event, the error at the
    default single substep is < 1e-6 rad and falls ~16× per halving (without the event it
    would be first order: a force jump of ~50 N inside an RK4 step)."""
    q = (0.0, 1.2)
    x, y = forward_kinematics(*q, 1.0, 1.0)
    profile = ((y + 0.02, 2000.0), (y + 0.02, 20000.0))
    p = PlantParams(
        arm=ArmParams(g=0.0),
        wall=WallParams(position=x - 0.02, stiffness_profile=profile),
        friction=False,
        disturbance=False,
    ).to_array()
    reference, events, _ = _slide_across(p, 64)
    assert events >= 1
    errors = [np.abs(_slide_across(p, n)[0] - reference).max() for n in (1, 2)]
    assert errors[0] < 1e-6
    assert errors[0] / errors[1] > 10.0


@pytest.mark.parametrize(
    "surface",
    [
        {},
        {"wall_friction": 0.0, "wall_motion": None, "wall_stiffness_profile": None},
        {"wall_motion": (0.0, 1.0, 0.3)},  # no amplitude: a still wall
    ],
)
def test_defaults_reproduce_todays_trajectory_bit_for_bit(surface):
    """The last observation of 4.5 s of Case 2 under annpftic-robust on a stiff, offset, noisy
    wall, as computed before the surface options existed (main 7771308)."""
    from forcetrack.policies import ANNPFTICRobustPolicy

    env = gym.make(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0", case=2, wall_stiffness=15000.0,
        wall_position=1.01,
        force_noise_std=0.5, **surface,
    )  # fmt: skip
    obs, _ = env.reset(seed=3)
    policy = ANNPFTICRobustPolicy()
    for _ in range(4500):
        obs, *_ = env.step(policy.predict(obs)[0])
    assert obs.tolist() == BEFORE


BEFORE = [
    -0.8876150942595478, 2.0657878184856355, -0.7298622717674849, 0.11598083650261967,
    1.013877175363846, 0.14833996380127068, 57.76926268554513, -0.2765877736856873,
    1.392113327036199, 0.14839300754484658, 0.07419650377242325, -0.6960566635180995,
    -0.34802833175904974, -0.037098251886211644, 58.242369704835134, 0.0, -36.44521047538708,
    0.0, 4.5,
]  # fmt: skip


def test_surface_options_validate_and_round_trip_through_the_row():
    wall = WallParams(
        stiffness_profile=((0.0, 1000.0), (0.0, 3000.0), (0.2, 500.0)),
        motion=(0.002, 0.5, 1.0),
        friction=0.2,
    )
    plant = PlantParams(wall=wall)
    assert PlantParams.from_array(plant.to_array()) == plant
    for bad in (
        {"stiffness_profile": ((0.2, 1000.0), (0.1, 3000.0))},  # y decreasing
        {"stiffness_profile": ((0.0, 1.0), (0.0, 2.0), (0.0, 3.0))},  # three at one y
        {"stiffness_profile": ((0.0, -5.0),)},
        {"stiffness_profile": tuple((0.1 * i, 1e3) for i in range(9))},  # > 8 breakpoints
        {"motion": (-0.001, 1.0, 0.0)},
        {"friction": -0.1},
    ):
        with pytest.raises(ValueError, match="wall_" + next(iter(bad))):
            WallParams(**bad)


def test_reset_options_randomization_and_the_vector_env_agree():
    """Per-env surfaces in the native vector env equal the single env with the same options,
    and randomization (phase, step position, μ) draws from the env's generator."""
    randomization = RandomizationConfig(
        wall_friction=(0.1, 0.3),
        wall_motion=((0.002, 1.0, 0.0), (0.002, 1.0, 2 * math.pi)),
        wall_stiffness_profile=(((0.0, 2000.0), (0.0, 6000.0)), ((0.05, 2000.0), (0.05, 6000.0))),
    )
    single = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", randomization=randomization)
    vector = gym.make_vec(
        "forcetrack.envs:forcetrack/TwoLinkWall-v0", num_envs=2, randomization=randomization
    )
    vector.reset(seed=[5, 6])
    obs_vector = None
    for i, seed in enumerate((5, 6)):
        single.reset(seed=seed)
        assert vector.unwrapped.plants()[i] == single.unwrapped.plant
    plants = vector.unwrapped.plants()
    assert plants[0].wall.motion != plants[1].wall.motion  # the seed changes the episode
    actions = np.zeros((2, 2))
    for _ in range(50):
        obs_vector, *_ = vector.step(actions)
    single.reset(seed=6)
    for _ in range(50):
        obs_single, *_ = single.step(actions[1])
    assert obs_vector[1].tolist() == obs_single.tolist()
    options = {"wall_motion": (0.004, 2.0, 0.0), "wall_friction": 0.5}
    single.reset(seed=0, options=options)
    assert single.unwrapped.plant.wall.motion == (0.004, 2.0, 0.0)


def test_privileged_channel_reports_the_true_local_wall():
    profile = ((-5.0, 1000.0), (5.0, 11000.0))  # K_e = 6000 + 1000·y
    kwargs = {"wall_stiffness_profile": profile, "wall_motion": (0.003, 0.5, 0.0)}
    env = PrivilegedWall(gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", **kwargs))
    vector = PrivilegedWallVector(
        gym.make_vec("forcetrack.envs:forcetrack/TwoLinkWall-v0", num_envs=3, **kwargs)
    )
    obs, _ = env.reset(seed=0)
    batch, _ = vector.reset(seed=0)
    for _ in range(100):
        obs, *_ = env.step(np.zeros(2))
        batch, *_ = vector.step(np.zeros((3, 2)))
    assert obs.shape == (PRIVILEGED_OBS_DIM,) and batch.shape == (3, PRIVILEGED_OBS_DIM)
    t, y = obs[TIME], obs[5]
    assert obs[19] == pytest.approx(6000.0 + 1000.0 * y)
    assert obs[20] == pytest.approx(1.0 + 0.003 * math.sin(math.pi * t))
    assert obs[21] == pytest.approx(0.003 * math.pi * math.cos(math.pi * t))
    assert batch[0].tolist() == obs.tolist()


def test_the_residual_envs_take_the_surface_options():
    surface = {"wall_motion": (0.002, 1.0, 0.0), "wall_friction": 0.2}
    profile = {"wall_stiffness_profile": ((0.0, 2000.0), (0.0, 6000.0))}
    env = gym.make(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
        randomization=None,
        **surface,
    )
    env.reset(seed=0, options=profile)
    env.step(env.action_space.sample())
    vector = gym.make_vec(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
        num_envs=2,
        randomization=None,
        **surface,
    )
    vector.reset(seed=0, options=profile)
    vector.step(vector.action_space.sample())


def test_the_oracle_is_privileged_and_scores_alike_on_both_backends():
    from forcetrack.policies import ANNPFTICRobustPolicy
    from forcetrack.train.evaluate import evaluate
    from forcetrack.train.registry import build_policy
    from forcetrack.train.scenarios import DYNAMIC_SUITE

    oracle = build_policy("annpftic-oracle")
    assert oracle.privileged and not ANNPFTICRobustPolicy().privileged
    with pytest.raises(ValueError, match=r"\(22,\)"):
        oracle.predict(np.zeros(19))
    suite = [s for s in DYNAMIC_SUITE if s.name == "dynamic_k15000to1500_w1cm_+1.5cm_case1"]
    vector = evaluate(["annpftic-oracle"], suite, seeds=1, progress=False, backend="vector")
    single = evaluate(["annpftic-oracle"], suite, seeds=1, progress=False, backend="processes")
    assert json.dumps(vector) == json.dumps(single)
    (run,) = vector
    assert not run["lost_contact"] and run["peak_force_error_after_change_N"] > 1.0


def _oracle_row():
    """The oracle's configuration record and one fresh state row, in contact."""
    from conftest import contact_row

    from forcetrack.policies import ANNPFTICRobustConfig, EnvironmentModel

    config = ANNPFTICRobustConfig(environment=EnvironmentModel(privileged=True))
    return contact_row(config, wall=(2000.0, 5.0, 1.0), pid=(0.003, 0.2))


def _oracle_command(cfg, state, force: float, dforce: float) -> float:
    """X_c = X_f + ξ of the row (R2)."""
    from forcetrack.policies.robust import wall_target

    st = state[0]
    xf, _ = wall_target(force, dforce, st["wall_k"], st["wall_b"], st["wall_x"])
    return xf + st["outer"]["pid"]["xi"]


def _privileged_obs(stiffness: float, position: float, velocity: float) -> np.ndarray:
    obs = np.zeros(PRIVILEGED_OBS_DIM)
    obs[19:22] = stiffness, position, velocity
    return obs


def test_the_oracle_hands_a_stiffness_step_bumplessly_but_follows_the_wall():
    from forcetrack.policies.outer_pid import pid_gains
    from forcetrack.policies.wall_update import read_wall, transfer_privileged_stiffness

    cfg, state = _oracle_row()
    assert cfg["privileged_transfer"]
    force, dforce = 50.0, 3.0

    def equilibrium() -> float:  # X_f + ξ's equilibrium (K_p·u_f + K_i·η)/K, u_f = 0 here
        _, _, k, _, ki, _ = pid_gains(cfg, state[0])
        xf = _oracle_command(cfg, state, force, dforce) - state[0]["outer"]["pid"]["xi"]
        return xf + ki * state[0]["outer"]["pid"]["eta"] / k

    for stiffness in (20000.0, 20000.0, 1500.0, 1500.0):  # a 10x rise, then a drop below
        before, rest = _oracle_command(cfg, state, force, dforce), equilibrium()
        read_wall(cfg, state[0], _privileged_obs(stiffness, 1.0, 0.0))
        transfer_privileged_stiffness(cfg, state[0], force, dforce)
        assert _oracle_command(cfg, state, force, dforce) == pytest.approx(before, abs=1e-12)
        assert equilibrium() == pytest.approx(rest, abs=1e-12)  # R3 moves the integral too
    assert state[0]["wall_k"] == 1500.0  # a drop is taken at once
    # the wall's own motion is not cancelled: X_c moves with x_e(t) exactly
    before = _oracle_command(cfg, state, force, dforce)
    read_wall(cfg, state[0], _privileged_obs(1500.0, 1.002, 0.1))
    transfer_privileged_stiffness(cfg, state[0], force, dforce)
    assert _oracle_command(cfg, state, force, dforce) - before == pytest.approx(0.002, abs=1e-12)
    assert state[0]["wall_v"] == 0.1


def test_the_oracles_stiffness_rises_with_robusts_blend_and_drops_at_once():
    from forcetrack.policies.wall_update import privileged_stiffness_estimate

    dt, blend = 0.001, 0.03
    k = 2000.0
    for _ in range(30):  # one time constant of the discrete low-pass
        k = privileged_stiffness_estimate(k, 20000.0, blend, dt)
    alpha = dt / (blend + dt)
    assert k == pytest.approx(20000.0 - 18000.0 * (1.0 - alpha) ** 30, rel=1e-12)
    assert 2000.0 + 0.6 * 18000.0 < k < 2000.0 + 0.7 * 18000.0
    assert privileged_stiffness_estimate(k, 1500.0, blend, dt) == 1500.0
