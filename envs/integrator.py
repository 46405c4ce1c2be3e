"""Time integration of the arm in contact with the wall: RK4 with contact-event location.

The joint torque τ is held constant over each control period (zero-order hold). Each period is cut
into ``substeps`` classical RK4 steps of eq. (7),

    q̈ = M(q)⁻¹ (τ − Jᵀ(q)F_e − C(q, q̇)q̇ − G(q) − τ_f(q̇) − τ_d(t)).

Contact makes the right-hand side non-smooth twice: the wall force jumps from 0 to B_e·ẋ when
the end-effector reaches x = x_e with speed ẋ, and its clamp max(0, ·) has a kink where the arm
separates from a wall it is still inside (K_e(x − x_e) + B_e·ẋ falls through 0). An RK4 step that
straddles either instant drops to first or second order, and it would decide "in contact" from
trial states at the RK4 stages. So the force is *active* exactly while the contact gap

    γ(q, q̇) = min(x − x_e, (K_e(x − x_e) + B_e·ẋ)/K_e) ≥ 0,

each substep is integrated with the mode fixed at its start (active: F_x = K_e(x − x_e) + B_e·ẋ,
a smooth function; inactive: F_x = 0), and when γ changes sign over the substep its zero is
located by the Illinois (regula-falsi) method to machine precision; the substep is split there
and the rest integrated in the new mode. Nothing is lost at contact: RK4 keeps its fourth order
through impacts and separations, and with B_e = 0 total energy (kinetic + potential + wall
spring) is conserved through repeated impacts (``tests/test_plant.py``).

Surfaces that change under the tool (``envs.wall``, ``docs/surfaces.md``) fit the same scheme:

- a moving wall x_e(t) makes γ a function of time, γ(t, q, q̇) = min(x − x_e(t),
  (K_e(x − x_e(t)) + B_e(ẋ − ẋ_e(t)))/K_e): onset and release are its zeros, located as above;
- a stiffness profile K_e(y) is smooth between its breakpoints only, so in contact the segment is
  fixed with the mode too, and the crossing of a breakpoint y = y_b (event function y − y_b) is
  located and split like a contact event: a step in stiffness costs no accuracy either;
- wall friction F_y = μ·F_x·tanh(ẏ/v_s) is smooth (v_s = ``envs.wall.FRICTION_SPEED``).

Per substep at most one contact event is located (a second one would need a contact shorter than
the substep), and with a profile up to ``_MAX_EVENTS_WITH_PROFILE`` events in all.

State vector layout: ``[q1, q2, q̇1, q̇2]``. Parameter vector: ``envs.config.P_*``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from forcetrack.envs.arm import (
    coriolis_matrix,
    disturbance_torque,
    friction_torque,
    gravity_vector,
    jacobian,
    mass_matrix,
)
from forcetrack.envs.config import (
    P_BE,
    P_DISTURBANCE,
    P_FRICTION,
    P_G,
    P_KE,
    P_L1,
    P_L2,
    P_M1,
    P_M2,
    P_PROFILE,
    PROFILE_MAX,
)
from forcetrack.envs.jit import njit
from forcetrack.envs.wall import (
    NO_SEGMENT,
    friction_force,
    local_stiffness,
    profile_segment,
    profile_size,
    segment_after,
    segment_boundary,
    segment_stiffness,
    wall_force,
    wall_motion,
)

_MAX_EVENT_ITERATIONS = 60
# Events located per RK4 substep: one contact event (as always: a second crossing of x = x_e(t)
# within the same substep would need a contact shorter than the substep), plus, with a stiffness
# profile, the crossings of its breakpoints while in contact.
_MAX_EVENTS_WITH_PROFILE = 4
_CONTACT_EVENT = 0
_BOUNDARY_EVENT = 1
# RK4 substep size, as a fraction of the wall's fastest time scale, that ``auto_substeps`` keeps:
# ω·h ≤ 0.1 gives a passive bouncing arm an energy error below 1e-6 in 10 s at K_e = 1e7 N/m,
# and keeps the default wall (ω·dt ≈ 0.03) and walls up to ~25 kN/m at one substep per 1 ms.
MAX_STEP_PER_TIME_SCALE = 0.1
MAX_AUTO_SUBSTEPS = 1000  # beyond this the wall is too stiff (or the tip too light) to simulate


def auto_substeps(
    stiffness: Any, damping: Any, tip_mass: Any, dt: float, profiled: Any = False
) -> Any:
    """Enough RK4 substeps per control period ``dt`` to resolve the wall's dynamics.

    In contact the end-effector is a mass on the wall's spring-damper. Its effective mass along
    any direction is at least the tip mass m2 (the tip's own kinetic energy alone is ½m2·v²), so
    the contact's eigenvalues satisfy |s| ≤ √(K_e/m2) + B_e/m2: the bound used here. Scalars give
    an int, arrays (one plant per row) an int64 array. Refuses (``ValueError``) a plant that needs
    more than ``MAX_AUTO_SUBSTEPS``: pass ``substeps`` explicitly to simulate it anyway. The
    message names the stiffness's source: ``wall_stiffness_profile`` where ``profiled`` (its
    stiffest breakpoint, ``stiffness_bound``), else ``wall_stiffness``.
    """
    rate = np.sqrt(np.divide(stiffness, tip_mass)) + np.divide(damping, tip_mass)
    needed = np.maximum(1.0, np.ceil(rate * dt / MAX_STEP_PER_TIME_SCALE))
    too_many = ~(needed <= MAX_AUTO_SUBSTEPS)
    if np.any(too_many):
        where = "" if needed.ndim == 0 else f" (sub-envs {np.flatnonzero(too_many).tolist()})"
        from_profile = bool(np.any(np.broadcast_to(profiled, too_many.shape)[too_many]))
        worst = float(np.max(np.broadcast_to(stiffness, too_many.shape)[too_many]))
        source = (
            f"wall_stiffness_profile (its stiffest K_e, {worst:g} N/m)"
            if from_profile
            else f"wall_stiffness ({worst:g} N/m)"
        )
        raise ValueError(
            f"dt={dt:g} s is too long a control step for this wall{where}: {source}, "
            f"wall_damping and m2 would need more than {MAX_AUTO_SUBSTEPS} RK4 substeps per step "
            "to be accurate; use a smaller dt (the paper's is 0.001 s), or pass substeps=... "
            "explicitly to accept that"
        )
    count = needed.astype(np.int64)
    return int(count) if count.ndim == 0 else count


def has_profile(rows: np.ndarray) -> Any:
    """Whether each plant row's wall has a stiffness profile (a row gives a bool)."""
    return np.asarray(rows, dtype=np.float64)[..., P_PROFILE] > 0.0


def stiffness_bound(rows: np.ndarray) -> Any:
    """The stiffest K_e each plant row's wall has anywhere (its profile's largest, else the
    uniform K_e): what ``auto_substeps`` must resolve. A row gives a float, rows an array."""
    rows = np.asarray(rows, dtype=np.float64)
    profile = rows[..., P_PROFILE + 1 + PROFILE_MAX : P_PROFILE + 1 + 2 * PROFILE_MAX]
    largest = np.max(profile, axis=-1)  # zero padding: never above a positive K_e
    bound = np.where(rows[..., P_PROFILE] > 0.0, largest, rows[..., P_KE])
    return float(bound) if bound.ndim == 0 else bound


@njit(cache=True, error_model="numpy", inline="always")
def tip_y(q1: float, q2: float, p: np.ndarray) -> float:
    """The end-effector's y (where along the surface it touches)."""
    return p[P_L1] * math.sin(q1) + p[P_L2] * math.sin(q1 + q2)


@njit(cache=True, error_model="numpy", inline="always")
def contact_gap(
    t: float, q1: float, q2: float, dq1: float, dq2: float, p: np.ndarray, segment: int
) -> float:
    """γ = min(x − x_e(t), F_raw/K_e): the wall force is active exactly while γ ≥ 0 (metres);
    K_e is the stiffness of profile ``segment`` at the tip (``NO_SEGMENT``: the uniform K_e)."""
    l1 = p[P_L1]
    l2 = p[P_L2]
    position, velocity = wall_motion(t, p)
    penetration = l1 * math.cos(q1) + l2 * math.cos(q1 + q2) - position
    stiffness = (
        p[P_KE] if segment == NO_SEGMENT else segment_stiffness(tip_y(q1, q2, p), segment, p)
    )
    j11, j12, _, _ = jacobian(q1, q2, l1, l2)
    separation = penetration + p[P_BE] / stiffness * (j11 * dq1 + j12 * dq2 - velocity)
    return min(penetration, separation)


@njit(cache=True, error_model="numpy", inline="always")
def contact_force(
    t: float, q1: float, q2: float, dq1: float, dq2: float, p: np.ndarray
) -> tuple[float, float]:
    """Wall force (F_x, F_y) on the true plant at time ``t`` if the end-effector is at or beyond
    the wall x_e(t), else (0, 0): the clamped law with the local K_e(y) and the friction."""
    l1 = p[P_L1]
    l2 = p[P_L2]
    x = l1 * math.cos(q1) + l2 * math.cos(q1 + q2)
    position, velocity = wall_motion(t, p)
    if x < position:
        return 0.0, 0.0
    j11, j12, j21, j22 = jacobian(q1, q2, l1, l2)
    stiffness = p[P_KE] if profile_size(p) == 0 else local_stiffness(tip_y(q1, q2, p), p)
    fx = wall_force(x, j11 * dq1 + j12 * dq2 - velocity, stiffness, p[P_BE], position)
    return fx, friction_force(fx, j21 * dq1 + j22 * dq2, p)


@njit(cache=True, error_model="numpy", inline="always")
def accelerations(
    t: float,
    q1: float,
    q2: float,
    dq1: float,
    dq2: float,
    tau1: float,
    tau2: float,
    p: np.ndarray,
    in_contact: bool,
    segment: int,
) -> tuple[float, float]:
    """Joint accelerations q̈ from eq. (7) with the contact mode fixed to ``in_contact`` (and the
    stiffness profile to ``segment``)."""
    m1 = p[P_M1]
    m2 = p[P_M2]
    l1 = p[P_L1]
    l2 = p[P_L2]
    m11, m12, m22 = mass_matrix(q2, m1, m2, l1, l2)
    c11, c12, c21, _ = coriolis_matrix(q2, dq1, dq2, m2, l1, l2)
    g1, g2 = gravity_vector(q1, q2, m1, m2, l1, l2, p[P_G])
    f1, f2 = friction_torque(dq1, dq2, p[P_FRICTION])
    d1, d2 = disturbance_torque(t, p[P_DISTURBANCE])
    rhs1 = tau1 - c11 * dq1 - c12 * dq2 - g1 - f1 - d1
    rhs2 = tau2 - c21 * dq1 - g2 - f2 - d2
    if in_contact:
        x = l1 * math.cos(q1) + l2 * math.cos(q1 + q2)
        j11, j12, j21, j22 = jacobian(q1, q2, l1, l2)
        position, velocity = wall_motion(t, p)
        stiffness = p[P_KE]
        if segment != NO_SEGMENT:
            stiffness = segment_stiffness(tip_y(q1, q2, p), segment, p)
        # The unclamped spring-damper (on the velocity relative to the wall): smooth, and equal
        # to the clamped force wherever the mode is right; the clamp is enforced by the mode
        # switch at γ = 0.
        fx = stiffness * (x - position) + p[P_BE] * (j11 * dq1 + j12 * dq2 - velocity)
        # τ_e = Jᵀ F_e with F_e = (F_x, F_y), eq. (8).
        rhs1 -= j11 * fx
        rhs2 -= j12 * fx
        fy = friction_force(fx, j21 * dq1 + j22 * dq2, p)
        if fy != 0.0:
            rhs1 -= j21 * fy
            rhs2 -= j22 * fy
    det = m11 * m22 - m12 * m12
    return (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det


@njit(cache=True, error_model="numpy")
def rk4_step(
    t: float,
    q1: float,
    q2: float,
    dq1: float,
    dq2: float,
    tau1: float,
    tau2: float,
    p: np.ndarray,
    mode: tuple[bool, int],
    h: float,
) -> tuple[float, float, float, float]:
    """One classical RK4 step of length ``h`` with the contact mode and profile segment
    ``mode`` = (in_contact, segment) held fixed."""
    c, s = mode
    a1, a2 = accelerations(t, q1, q2, dq1, dq2, tau1, tau2, p, c, s)
    hh = 0.5 * h
    b1, b2 = accelerations(
        t + hh,
        q1 + hh * dq1,
        q2 + hh * dq2,
        dq1 + hh * a1,
        dq2 + hh * a2,
        tau1,
        tau2,
        p,
        c,
        s,
    )
    v1 = dq1 + hh * a1
    v2 = dq2 + hh * a2
    c1, c2 = accelerations(
        t + hh, q1 + hh * v1, q2 + hh * v2, dq1 + hh * b1, dq2 + hh * b2, tau1, tau2, p, c, s
    )
    w1 = dq1 + hh * b1
    w2 = dq2 + hh * b2
    u1 = dq1 + h * c1
    u2 = dq2 + h * c2
    e1, e2 = accelerations(t + h, q1 + h * w1, q2 + h * w2, u1, u2, tau1, tau2, p, c, s)
    k = h / 6.0
    return (
        q1 + k * (dq1 + 2.0 * v1 + 2.0 * w1 + u1),
        q2 + k * (dq2 + 2.0 * v2 + 2.0 * w2 + u2),
        dq1 + k * (a1 + 2.0 * b1 + 2.0 * c1 + e1),
        dq2 + k * (a2 + 2.0 * b2 + 2.0 * c2 + e2),
    )


@njit(cache=True, error_model="numpy", inline="always")
def _event_value(
    kind: int,
    t: float,
    state: tuple[float, float, float, float],
    p: np.ndarray,
    segment: int,
    boundary: float,
) -> float:
    """The event function: γ (contact) or y − y_b (a profile breakpoint at ``boundary``)."""
    q1, q2, dq1, dq2 = state
    if kind == _CONTACT_EVENT:
        return contact_gap(t, q1, q2, dq1, dq2, p, segment)
    return tip_y(q1, q2, p) - boundary


@njit(cache=True, error_model="numpy")
def _crossing_time(
    t: float,
    start: tuple[float, float, float, float],
    torque: tuple[float, float],
    p: np.ndarray,
    mode: tuple[bool, int],
    h: float,
    ends: tuple[float, float],
    event: tuple[int, float],
) -> float:
    """Time in [0, h] at which the RK4 solution from ``start`` (q1, q2, q̇1, q̇2) under ``torque``
    reaches the zero of the event function (Illinois method); ``ends``: its values at both ends
    of the step; ``event``: (kind, breakpoint y) as in ``_event_value``."""
    q1, q2, dq1, dq2 = start
    tau1, tau2 = torque
    kind, boundary = event
    a, fa, b, fb = 0.0, ends[0], h, ends[1]
    side = 0
    c = h
    for _ in range(_MAX_EVENT_ITERATIONS):
        if fb == fa:
            break
        c = (a * fb - b * fa) / (fb - fa)
        trial = rk4_step(t, q1, q2, dq1, dq2, tau1, tau2, p, mode, c)
        fc = _event_value(kind, t + c, trial, p, mode[1], boundary)
        if fc == 0.0 or abs(b - a) < 1e-15 * h:
            break
        if (fc > 0.0) == (fb > 0.0):
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
        if abs(fc) < 1e-14:
            break
    return min(max(c, 0.0), h)


@njit(cache=True, error_model="numpy")
def integrate(
    state: np.ndarray, t: float, tau1: float, tau2: float, p: np.ndarray, dt: float, substeps: int
) -> int:
    """Advance ``state`` in place over one held-torque period ``dt``; return the events located
    (contact onsets and releases, and crossings of the stiffness profile's breakpoints)."""
    h = dt / substeps
    q1, q2, dq1, dq2 = state[0], state[1], state[2], state[3]
    profiled = profile_size(p) > 0
    max_events = _MAX_EVENTS_WITH_PROFILE if profiled else 1
    torque = (tau1, tau2)
    events = 0
    for k in range(substeps):
        tk = t + k * h
        segment = profile_segment(tip_y(q1, q2, p), p) if profiled else NO_SEGMENT
        g_start = contact_gap(tk, q1, q2, dq1, dq2, p, segment)
        in_contact = g_start >= 0.0
        now, rest = tk, h
        contact_located = False
        n1, n2, n3, n4 = rk4_step(now, q1, q2, dq1, dq2, tau1, tau2, p, (in_contact, segment), h)
        for _ in range(max_events):
            g_end = contact_gap(now + rest, n1, n2, n3, n4, p, segment)
            contact_event = not contact_located and (g_end >= 0.0) != in_contact
            crossed = False
            upward = False
            boundary = 0.0
            if profiled and in_contact:
                entered = profile_segment(tip_y(n1, n2, p), p)
                if entered != segment:
                    crossed, upward = True, entered > segment
                    boundary = segment_boundary(segment, upward, p)
            if not (contact_event or crossed):
                break
            start = (q1, q2, dq1, dq2)
            mode = (in_contact, segment)
            when = rest
            if contact_event:
                ends = (g_start, g_end)
                when = _crossing_time(
                    now, start, torque, p, mode, rest, ends, (_CONTACT_EVENT, 0.0)
                )
            if crossed:
                ends = (tip_y(q1, q2, p) - boundary, tip_y(n1, n2, p) - boundary)
                at = _crossing_time(
                    now, start, torque, p, mode, rest, ends, (_BOUNDARY_EVENT, boundary)
                )
                crossed = not contact_event or at < when
                when = at if crossed else when
            q1, q2, dq1, dq2 = rk4_step(now, q1, q2, dq1, dq2, tau1, tau2, p, mode, when)
            now = now + when
            rest = rest - when
            if crossed:
                segment = segment_after(boundary, upward, p)
            else:
                in_contact = not in_contact
                contact_located = True
                if profiled:
                    segment = profile_segment(tip_y(q1, q2, p), p)
            g_start = contact_gap(now, q1, q2, dq1, dq2, p, segment)
            n1, n2, n3, n4 = rk4_step(
                now, q1, q2, dq1, dq2, tau1, tau2, p, (in_contact, segment), rest
            )
            events += 1
        q1, q2, dq1, dq2 = n1, n2, n3, n4
    state[0], state[1], state[2], state[3] = q1, q2, dq1, dq2
    return events
