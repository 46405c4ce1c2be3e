"""The controllers' building blocks against independent derivations (and the paper's errata)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forcetrack.envs.arm import jacobian
from forcetrack.policies.adaptive_jacobian import force_regressor, update_theta, velocity_regressor
from forcetrack.policies.config import EnvironmentModel
from forcetrack.policies.modes import min_jerk_decay, onset_initial_slope, onset_transient
from forcetrack.policies.outer_aftic import aftic_step
from forcetrack.policies.outer_pid import PIDImpedanceGains, PIDLoop, pid_impedance_step
from forcetrack.policies.rbf import RBFConfig, rbf_features, rbf_output, rbf_update
from forcetrack.policies.wall_inverse import (
    environment_inverse_quasi_steady,
    environment_inverse_rates,
    environment_inverse_step,
)

RNG = np.random.default_rng(2024)
PAPER = dict(M=1.0, B=70.0, K=330.0, Kp=8.0, Ki=0.025, Kd=0.5, Ke=2000.0, Be=5.0)


# ------------------------------------------------------------------ adaptive Jacobian (eq. 34–39)
def test_regressors_are_linear_in_the_link_lengths():
    for _ in range(50):
        q1, q2, dq1, dq2, fx, fy = RNG.normal(size=6) * [3, 3, 2, 2, 50, 50]
        theta = RNG.uniform(0.5, 1.5, 2)
        j = np.array(jacobian(q1, q2, *theta)).reshape(2, 2)
        y = np.array(velocity_regressor(q1, q2, dq1, dq2)).reshape(2, 2)
        yf = np.array(force_regressor(q1, q2, fx, fy)).reshape(2, 2)
        np.testing.assert_allclose(y @ theta, j @ [dq1, dq2], atol=1e-12)
        np.testing.assert_allclose(yf @ theta, j.T @ [fx, fy], atol=1e-12)


def test_theta_update_is_eq64_and_projects_onto_the_box():
    theta = np.array([1.0, 1.0])
    q1, q2, dq1, dq2, fx, fy, ex1, ex2, r1, r2 = (
        0.3,
        1.2,
        0.4,
        -0.7,
        30.0,
        0.0,
        1e-3,
        -2e-3,
        0.05,
        -0.02,
    )
    weight, gain, dt = 3600.0, 0.01, 1e-3
    y = np.array(velocity_regressor(q1, q2, dq1, dq2)).reshape(2, 2)
    yf = np.array(force_regressor(q1, q2, fx, fy)).reshape(2, 2)
    expected = theta - gain * dt * (y.T @ (weight * np.array([ex1, ex2])) - yf.T @ [r1, r2])
    joints, errors = (q1, q2, dq1, dq2), (ex1, ex2, r1, r2)
    update_theta(theta, joints, (fx, fy), errors, weight, gain, (0.5, 1.5), dt)
    np.testing.assert_allclose(theta, expected, rtol=1e-14)
    # A huge error would push θ̂ far away; the projection keeps it in the box.
    for _ in range(100):
        big = (10.0, 10.0, r1, r2)
        update_theta(theta, (q1, q2, 5.0, 5.0), (fx, fy), big, weight, 1.0, (0.5, 1.5), dt)
    assert np.all(theta >= 0.5) and np.all(theta <= 1.5)
    assert np.any(theta == 0.5) or np.any(theta == 1.5)


# ------------------------------------------------------------------ RBFNN (eq. 1–4, 65)
def test_rbf_features_are_gaussians_on_the_diagonal_centres():
    config = RBFConfig()
    centres = config.centres()
    assert centres.shape == (20, 10)
    np.testing.assert_allclose(centres[:, 0], np.linspace(-5, 5, 20))
    chi = RNG.normal(size=10)
    phi = np.empty(20)
    rbf_features(chi, centres, config.inverse_width_squared(), phi)
    expected = np.exp(-np.sum((chi - centres) ** 2, axis=1) / 25.0)
    np.testing.assert_allclose(phi, expected, rtol=1e-14)


def _learn_constant_bias(sign: float) -> float:
    """r' = −k·r + (h − Ŵᵀφ): the network must learn the constant h (a scalar toy of eq. 61)."""
    config = RBFConfig()
    centres, iw2 = config.centres(), config.inverse_width_squared()
    weights, phi = np.zeros((20, 2)), np.empty(20)
    rbf_features(np.full(10, 0.3), centres, iw2, phi)
    r, h, k, dt = np.zeros(2), np.array([5.0, -3.0]), 1.0, 1e-3
    for _ in range(20000):
        out = np.array(rbf_output(weights, phi))
        r += dt * (-k * r + h - out)
        rbf_update(weights, phi, sign * r[0], sign * r[1], 20.0, dt)
    return float(np.abs(r).max())


def test_corrected_weight_law_learns_and_printed_sign_diverges():
    """Erratum E3: Ŵ̇ = +Γφr_qᵀ drives r_q to 0; the printed minus sign makes it grow."""
    assert _learn_constant_bias(+1.0) < 1e-3
    assert _learn_constant_bias(-1.0) > 1e3


# ------------------------------------------------------------------ outer loop (eq. 18–33)
def _g(s: complex, p=PAPER) -> complex:
    return (p["Kd"] * s**2 + p["Kp"] * s + p["Ki"]) / (s * (p["M"] * s**2 + p["B"] * s + p["K"]))


def test_x_c_equals_x_f_plus_g_times_force_error():
    """Errata E5: X_r (30) − Z (33) = X_f + G(s)(F_d − F_e), B_e·Ẋ_f + K_e·X_f = K_e·x_e + F_d."""
    p, xe = PAPER, 1.0
    for s in [0.3 + 2j, 5j, -0.1 + 40j, 300 + 10j]:
        fd, fe = complex(*RNG.normal(size=2)), complex(*RNG.normal(size=2))
        impedance = p["M"] * s**2 + p["B"] * s + p["K"]
        t_s = (p["Kd"] * s**2 + p["Kp"] * s + p["Ki"]) * (p["Be"] * s + p["Ke"]) + s * impedance
        x_r = (
            p["Ke"] * xe / (s * (p["Be"] * s + p["Ke"]))
            + t_s / (s * (p["Be"] * s + p["Ke"]) * impedance) * fd
        )  # eq. (30)
        z = (p["Kd"] * s**2 + p["Kp"] * s + p["Ki"]) / (s * impedance) * fe  # eq. (33)
        x_f = (p["Ke"] * xe / s + fd) / (p["Be"] * s + p["Ke"])
        assert x_r - z == pytest.approx(x_f + _g(s) * (fd - fe), rel=1e-12)


def test_state_space_realization_has_the_transfer_function_g_times_filter():
    """ξ = G(s)·ω_f/(s + ω_f)·u: measured by driving the kernel with a sinusoid."""
    p, wf, h = PAPER, 50.0, 1e-3
    for omega in (1.0, 20.0, 150.0):
        state = (0.0, 0.0, 0.0, 0.0)
        steps = round(40 * 2 * math.pi / omega / h) if omega > 2 else 60_000
        xs, ts = [], []
        for k in range(steps):
            t = k * h
            u, du = math.sin(omega * t), omega * math.cos(omega * t)
            loop = PIDLoop(wf, p["M"], p["B"], p["K"], p["Kp"], p["Ki"], p["Kd"])
            state = pid_impedance_step(tuple(state), u, du, loop, h)
            ts.append(t + h)
            xs.append(state[1])
        ts, xs = np.array(ts), np.array(xs)
        last = ts > ts[-1] - 4 * 2 * math.pi / omega
        basis = np.c_[np.sin(omega * ts[last]), np.cos(omega * ts[last]), np.ones(last.sum())]
        a, b, _ = np.linalg.lstsq(basis, xs[last], rcond=None)[0]
        expected = _g(1j * omega) * wf / (1j * omega + wf)
        # The kernel holds du over the step: the error is O((ωh)²) (0.4 % at 150 rad/s).
        assert complex(a, b) == pytest.approx(complex(expected.real, expected.imag), rel=5e-3)


def test_unfiltered_pid_impedance_loop_has_no_gain_margin():
    """Erratum: |G(jω)(K_e + B_e jω)| → K_d·B_e/M = 2.5 > 1 as ω → ∞: any delay destabilizes it.

    The gains are the package's defaults (what the controller runs), not constants of this test.
    """
    gains, wall = PIDImpedanceGains(), EnvironmentModel()
    p = dict(M=gains.M, B=gains.B, K=gains.K, Kp=gains.Kp, Ki=gains.Ki, Kd=gains.Kd)
    assert p == {k: PAPER[k] for k in p}  # §5's values
    limit = gains.Kd * wall.damping / gains.M
    loop = [abs(_g(1j * w, p) * (wall.stiffness + wall.damping * 1j * w)) for w in (1e3, 1e5, 1e7)]
    assert all(gain > 2.4 for gain in loop)
    assert loop[-1] == pytest.approx(limit, rel=1e-4) and limit > 1.0  # the asymptote is K_d·B_e/M


def test_environment_inverse_filter_is_exact_and_quasi_steady_starts_without_transient():
    ke, be, xe, h = 2000.0, 5.0, 1.0, 1e-3
    force, dforce = 10.0, 400.0  # a force ramp
    xf = environment_inverse_quasi_steady(force, dforce, ke, be, xe)
    dxf, ddxf = environment_inverse_rates(xf, force, dforce, ke, be, xe)
    assert dxf == pytest.approx(dforce / ke) and ddxf == pytest.approx(0.0, abs=1e-9)

    # Exact step vs a fine RK4 integration of B_e·Ẋ_f + K_e·X_f = K_e·x_e + F(t).
    def rate(t, x):
        return (ke * xe + force + dforce * t - ke * x) / be

    x, n = 0.99, 1000
    for k in range(n):
        t, dt = k * h / n, h / n
        k1 = rate(t, x)
        k2 = rate(t + dt / 2, x + dt / 2 * k1)
        k3 = rate(t + dt / 2, x + dt / 2 * k2)
        x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + rate(t + dt, x + dt * k3))
    assert environment_inverse_step(0.99, force, dforce, ke, be, xe, h) == pytest.approx(
        x, abs=1e-13
    )


def test_onset_transient_is_smooth_and_never_overshoots():
    rate = 30.0
    for e0, slope in [(-48.0, 980.0), (-48.0, 5000.0), (-48.0, -200.0), (20.0, -3000.0)]:
        de0 = onset_initial_slope(e0, slope, rate)
        e, de = onset_transient(e0, de0, rate, 0.0)
        assert e == e0 and de == de0  # starts at the measured force, with the clipped slope
        values = np.array(
            [onset_transient(e0, de0, rate, tau)[0] for tau in np.linspace(0, 1, 2001)]
        )
        assert np.all(np.sign(values[values != 0]) == np.sign(e0))  # never crosses F_d
        assert np.all(np.diff(np.abs(values)) <= 1e-12)  # monotone towards F_d
        assert abs(values[-1]) < 1e-9
    assert onset_initial_slope(-48.0, 980.0, rate) == 980.0  # an in-range slope is kept


def test_min_jerk_release_meets_its_boundary_conditions():
    d0, v0, a0, duration = 0.025, 0.49, -3.0, 0.3
    assert min_jerk_decay(d0, v0, a0, duration, 0.0) == pytest.approx((d0, v0, a0))
    assert min_jerk_decay(d0, v0, a0, duration, duration - 1e-12) == pytest.approx(
        (0, 0, 0), abs=1e-8
    )
    assert min_jerk_decay(d0, v0, a0, duration, 1.0) == (0.0, 0.0, 0.0)
    eps = 1e-6

    def at(tau: float) -> np.ndarray:
        return np.array(min_jerk_decay(d0, v0, a0, duration, tau))

    for tau in (0.05, 0.15, 0.25):
        _, v, a = at(tau)
        numeric = (at(tau + eps) - at(tau - eps)) / (2 * eps)
        assert v == pytest.approx(numeric[0], rel=1e-5)
        assert a == pytest.approx(numeric[1], rel=1e-4)


def _aftic_ideal_loop(eta: float, seconds: float = 3.0) -> float:
    """AFTIC with a perfect inner loop on a K_e = 2000 N/m wall: max |force error| at the end."""
    ke, xe, h, fd = 2000.0, 1.0, 1e-3, 50.0
    uf, xc, dxc, phi = 0.0, xe, 0.0, 0.0
    errors = []
    for _ in range(round(seconds / h)):
        u = fd - ke * max(xc - xe, 0.0)
        uf, xc, dxc, phi = aftic_step((uf, xc, dxc, phi), u, 0.0, 1e4, 1.0, 70.0, eta, h)
        errors.append(u)
    return float(np.abs(errors[-200:]).max())


def test_aftic_converges_below_the_routh_bound_and_diverges_above():
    """Errata D7: with m = 1, b = 70, T = 1 ms, stability needs η < b·T/m = 0.07 (continuous
    analysis); sampled at 1 kHz the boundary is a little lower, between 0.05 and 0.06."""
    assert _aftic_ideal_loop(0.02) < 1e-6
    assert _aftic_ideal_loop(0.05, seconds=10.0) < 1e-3
    assert _aftic_ideal_loop(0.06) > 1.0
    assert _aftic_ideal_loop(0.08) > 1.0
