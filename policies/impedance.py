"""The force-error filter every outer loop shares (``outer_pid``, ``outer_aftic``, admittance).

Each loop acts along the wall normal x only; y keeps tracking y_d. Each is an explicit
discrete-time state machine advanced once per 1 ms control step; nothing differentiates the
measured force.

**Force-error filter.** Both loops see the force error u = F_d* − F_e through the same
first-order low-pass filter, u̇_f = ω_f(u − u_f). It is required, not cosmetic: with §5's gains the
PID-like loop G(s)(K_e + B_e s) keeps a gain of K_d·B_e/M = 2.5 up to arbitrarily high
frequencies (G has relative degree 1, the environment's damping adds a derivative), so with any
sampling delay the unfiltered loop is unstable (``docs/errata.md``; ω_f = 50 rad/s gives about
35° of phase margin at 1 kHz with up to 1.5 ms of delay). With the filter,
K_d·u̇_f = K_d·ω_f(u − u_f) is exact, so the derivative of the force error is never formed
numerically. F_d* is the desired force with the smooth contact onset of ``onset_transient``.

Each loop's own equations are in its module: the PID-like impedance and the environment
inverse in ``policies.outer_pid``, AFTIC in ``policies.outer_aftic``; the contact onset and
the release with the mode logic (``policies.modes``).
"""

from __future__ import annotations

import math

from forcetrack.envs.jit import njit


@njit(cache=True, error_model="numpy", inline="always")
def force_error_filter_step(uf: float, u0: float, du: float, wf: float, h: float) -> float:
    """Exact step of u̇_f = ω_f(u − u_f) for an input linear over the step."""
    decay = math.exp(-wf * h)
    return u0 + du * (h - 1.0 / wf) + (uf - u0 + du / wf) * decay
