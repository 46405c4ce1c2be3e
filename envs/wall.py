"""The wall: a unilateral, frictionless spring-damper (paper eq. 16, 17, 20).

The wall is the half-plane x ≥ x_e with its normal along +x. While the end-effector is in it,

    F_x = max(0, K_e·(x − x_e) + B_e·ẋ),   F_y = 0,

is the force the arm exerts on the wall (and the wall on the arm, with the opposite sign); the
reaction enters the joint dynamics as τ_e = Jᵀ F_e (eq. 8).

**Deviation from the paper.** Eq. (20) is a plain spring-damper. A spring-damper pulls on the arm
when it retracts faster than K_e(x − x_e)/B_e; a wall cannot pull, so the force is clamped at zero
(errata E6). The wall is frictionless, so F_y = 0 and y is free to track y_d in contact.

The integrator (``envs.integrator``) decides *whether* the arm is in the wall for a whole RK4
segment and locates the crossings of x = x_e, so this kernel takes the contact mode as an argument
instead of testing x ≥ x_e itself: inside one segment the right-hand side stays smooth.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def wall_force(x: float, dx: float, stiffness: float, damping: float, position: float) -> float:
    """Normal force F_x ≥ 0 of a wall the end-effector is in contact with (clamped eq. 20)."""
    force = stiffness * (x - position) + damping * dx
    return force if force > 0.0 else 0.0
