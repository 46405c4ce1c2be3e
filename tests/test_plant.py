"""Integrator accuracy, energy conservation, and the wall's contact law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forcetrack.envs.arm import forward_kinematics, jacobian, mechanical_energy
from forcetrack.envs.config import P_BE, P_KE, P_XE, ArmParams, PlantParams, WallParams
from forcetrack.envs.integrator import contact_force, integrate

DT = 0.001


def plant(g: float = 9.8, **wall) -> np.ndarray:
    """A frictionless, undisturbed plant with the given gravity and wall."""
    arm = ArmParams(g=g)
    return PlantParams(
        arm=arm, wall=WallParams(**wall), friction=False, disturbance=False
    ).to_array()


def simulate(p, q0, dq0, seconds=10.0, substeps=1):
    state = np.array([*q0, *dq0], dtype=float)
    states = [state.copy()]
    events = 0
    for k in range(round(seconds / DT)):
        events += integrate(state, k * DT, 0.0, 0.0, p, DT, substeps)
        states.append(state.copy())
    return np.array(states), events


def total_energy(states, p):
    m1, m2, l1, l2, g = p[:5]
    energy = np.array([mechanical_energy(*s, m1, m2, l1, l2, g) for s in states])
    kinetic = np.array([mechanical_energy(*s, m1, m2, l1, l2, 0.0) for s in states])
    x = np.array([forward_kinematics(s[0], s[1], l1, l2)[0] for s in states])
    penetration = np.clip(x - p[P_XE], 0.0, None)
    return energy + 0.5 * p[P_KE] * penetration**2, kinetic


@pytest.mark.parametrize(("g", "dq0"), [(0.0, (1.0, -2.0)), (9.8, (0.0, 0.0))])
def test_passive_frictionless_arm_conserves_energy_at_the_default_step(g, dq0):
    """Relative drift < 1e-7 over 10 s at 1 ms, one RK4 substep (the default)."""
    p = plant(g=g, position=10.0)  # wall out of reach
    states, events = simulate(p, (math.pi / 2, math.pi / 3), dq0)
    energy, kinetic = total_energy(states, p)
    assert events == 0
    drift = np.abs(energy - energy[0]).max() / kinetic.max()  # relative to the energy exchanged
    assert drift < 1e-7


def _printed_coriolis_rk4(q0, seconds=10.0):
    """The passive arm integrated with eq. (77)'s printed C (for the erratum test)."""
    m1, m2, l1, l2 = 2.0, 3.0, 1.0, 1.0

    def rhs(s):
        _, q2, v1, v2 = s
        c2, h = math.cos(q2), m2 * l1 * l2 * math.sin(q2)
        m = np.array(
            [
                [
                    (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2,
                    m2 * (l2**2 + l1 * l2 * c2),
                ],
                [m2 * (l2**2 + l1 * l2 * c2), m2 * l2**2],
            ]
        )
        c = np.array([[-2 * h * v2, h * v2], [h * v2, 0.0]])
        return np.array([v1, v2, *np.linalg.solve(m, -c @ np.array([v1, v2]))])

    s = np.array([*q0, 1.0, -2.0])
    for _ in range(round(seconds / DT)):
        k1 = rhs(s)
        k2 = rhs(s + DT / 2 * k1)
        k3 = rhs(s + DT / 2 * k2)
        k4 = rhs(s + DT * k3)
        s = s + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def test_printed_coriolis_does_not_conserve_energy():
    """Erratum E1: with eq. (77)'s C the passive arm's energy is far from conserved."""
    q0 = (math.pi / 2, math.pi / 3)
    final = _printed_coriolis_rk4(q0)
    e0 = mechanical_energy(*q0, 1.0, -2.0, 2.0, 3.0, 1.0, 1.0, 0.0)
    e1 = mechanical_energy(*final, 2.0, 3.0, 1.0, 1.0, 0.0)
    assert abs(e1 - e0) / e0 > 0.1


BOUNCE = dict(q0=(-0.2, 1.2), dq0=(2.0, 0.5))  # starts outside the wall, hits it repeatedly


def test_conservative_wall_conserves_energy_through_impacts():
    p = plant(g=0.0, position=1.2, damping=0.0)
    states, events = simulate(p, BOUNCE["q0"], BOUNCE["dq0"], seconds=10.0)
    energy, kinetic = total_energy(states, p)
    assert events >= 10  # really bouncing
    assert np.abs(energy - energy[0]).max() / kinetic.max() < 1e-6


def test_rk4_keeps_fourth_order_through_contact_events():
    """Halving the step divides the error by about 16 even across impacts."""
    p = plant(g=0.0, position=1.2, damping=5.0, stiffness=5000.0)

    def final(substeps):
        states, events = simulate(p, BOUNCE["q0"], BOUNCE["dq0"], seconds=1.0, substeps=substeps)
        assert events >= 2
        return states[-1]

    reference = final(32)
    error1 = np.abs(final(1) - reference).max()
    error2 = np.abs(final(2) - reference).max()
    assert error1 < 1e-5  # the default step's error after impact, separation and re-impact
    assert error1 / error2 > 12.0  # 2⁴ = 16 for 4th order; ≤ 4 if an event were not located


def test_damped_wall_only_dissipates():
    p = plant(position=1.2, damping=20.0)
    states, events = simulate(p, BOUNCE["q0"], BOUNCE["dq0"], seconds=3.0)
    energy, _ = total_energy(states, p)
    assert events >= 2
    assert np.diff(energy).max() < 1e-8 * energy[0]  # never gains more than integrator noise
    assert energy[-1] < 0.999 * energy[0]


def test_contact_force_is_zero_in_free_space_and_never_negative():
    p = plant()
    rng = np.random.default_rng(7)
    inside = 0
    for _ in range(5000):
        q1, q2 = rng.uniform(-np.pi, np.pi, 2)
        dq1, dq2 = rng.uniform(-20.0, 20.0, 2)
        force = contact_force(0.0, q1, q2, dq1, dq2, p)[0]
        x = forward_kinematics(q1, q2, 1.0, 1.0)[0]
        assert force >= 0.0
        if x < p[P_XE]:
            assert force == 0.0
        else:
            inside += 1
    assert inside > 100


def test_wall_pushes_but_never_pulls():
    q1, q2 = -0.8, 1.0
    p = plant()
    p[P_XE] = forward_kinematics(q1, q2, 1.0, 1.0)[0] - 0.01  # 1 cm into the wall
    assert contact_force(0.0, q1, q2, 0.0, 0.0, p)[0] == pytest.approx(p[P_KE] * 0.01)
    # Retracting fast: the spring-damper formula would pull (negative); the wall gives zero.
    j11 = jacobian(q1, q2, 1.0, 1.0)[0]
    dq1 = -2.0 * p[P_KE] * 0.01 / p[P_BE] / j11
    assert p[P_KE] * 0.01 + p[P_BE] * j11 * dq1 < 0.0
    assert contact_force(0.0, q1, q2, dq1, 0.0, p)[0] == 0.0
