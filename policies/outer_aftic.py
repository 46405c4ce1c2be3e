"""AFTIC's outer loop (Jung, Hsia & Bonitz 2004): adaptive impedance with zero stiffness.

This file holds the loop's equations (``aftic_acceleration``, ``aftic_step``, below), its gains
(``AFTICGains``), the records of those gains and of its state, and its three phases, called
through ``policies.outer_loop``.

AFTIC
-----
Position-based impedance with zero stiffness and an adaptive term (errata D7):

    m ẍ_c + b(ẋ_c − Φ) = u_f,   Φ(t) = Φ(t − T) + η·u_f(t − T)/b.

With k = 0 the steady state has u_f = 0, i.e. F_e = F_d, whatever the wall stiffness: AFTIC needs
no environment model. Sign: the wall is at +x and F_e grows with x, so a force deficit (u > 0)
must drive x_c forward; with ẍ_c ∝ +u_f and Φ̇ ∝ +u_f the loop is stable (the opposite sign is
positive feedback). With an ideal inner loop and F_e = K_e(x_c − x_e), the characteristic
polynomial is m s³ + b s² + K_e s + K_e η/T: Routh gives η < b·T/m (= 0.07 for §5's m = 1,
b = 70, T = 1 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forcetrack.envs.checks import check_non_negative, check_positive
from forcetrack.envs.jit import njit
from forcetrack.policies.impedance import force_error_filter_step
from forcetrack.policies.outer_gains import OuterGains


@njit(cache=True, error_model="numpy", inline="always")
def aftic_acceleration(uf: float, dxc: float, phi: float, mass: float, damping: float) -> float:
    """ẍ_c from m ẍ_c + b(ẋ_c − Φ) = u_f."""
    return (uf - damping * (dxc - phi)) / mass


@njit(cache=True, error_model="numpy")
def aftic_step(
    state: tuple[float, float, float, float],
    u0: float,
    du: float,
    wf: float,
    mass: float,
    damping: float,
    rate: float,
    h: float,
) -> tuple[float, float, float, float]:
    """One sample of AFTIC on ``state`` = (u_f, x_c, ẋ_c, Φ): filter, impedance over h, then the
    adaptive term's update.

    Φ is updated from the error of the previous sample, as in Jung et al.'s Φ(t) = Φ(t − T) +
    η(f_d(t − T) − f_e(t − T))/b, and is held over the step.
    """
    uf, xc, dxc, phi = state
    new_uf = force_error_filter_step(uf, u0, du, wf, h)
    # m ẍ + b ẋ = u_f + bΦ, solved exactly with the step's mean input (trapezoid on u_f).
    terminal = (0.5 * (uf + new_uf) + damping * phi) / damping
    a = damping / mass
    decay = math.exp(-a * h)
    new_dxc = terminal + (dxc - terminal) * decay
    new_xc = xc + terminal * h + (dxc - terminal) * (1.0 - decay) / a
    return new_uf, new_xc, new_dxc, phi + rate * uf / damping


NAME = "aftic"
GAINS = np.dtype([(n, "f8") for n in ("m", "b", "eta")])  # ``AFTICGains``, below
# Its state: the filtered force error u_f, the command x_c, ẋ_c and the adaptive term Φ.
STATE = np.dtype([(n, "f8") for n in ("uf", "xc", "dxc", "phi")])


@dataclass(frozen=True)
class AFTICGains(OuterGains):
    """AFTIC (errata D7): impedance m, b (the paper's M, B, for a fair comparison) and the update
    rate η of Φ, bounded by η < b·T/m = 0.07 for stability; η = 0.02 is *ours* (tuned in that
    range, see docs/errata.md)."""

    m: float = 1.0
    b: float = 70.0
    eta: float = 0.02

    def __post_init__(self) -> None:
        check_positive("aftic.m", self.m)
        check_positive("aftic.b", self.b)
        check_non_negative("aftic.eta", self.eta)


def pack(gains: AFTICGains, record: np.void) -> None:
    """Write an ``AFTICGains`` into its configuration record."""
    for name in GAINS.names:
        record[name] = getattr(gains, name)


@njit(cache=True, error_model="numpy")
def engage(cfg, st, force: float, dforce: float, xc: float, dxc: float) -> None:
    """Start the impedance at the free-space command, with Φ = 0."""
    s = st.outer.aftic
    s.uf = 0.0
    s.xc = xc
    s.dxc = dxc
    s.phi = 0.0


@njit(cache=True, error_model="numpy")
def command(cfg, st, force: float, dforce: float, measured: float) -> tuple[float, float, float]:
    """x_c, ẋ_c and ẍ_c of m ẍ_c + b(ẋ_c − Φ) = u_f."""
    s = st.outer.aftic
    g = cfg.outer.aftic
    return s.xc, s.dxc, aftic_acceleration(s.uf, s.dxc, s.phi, g.m, g.b)


@njit(cache=True, error_model="numpy")
def advance(cfg, st, force: float, dforce: float, measured: float) -> None:
    """One sample of AFTIC with the error u = F_d* − F_e."""
    s = st.outer.aftic
    g = cfg.outer.aftic
    state = (s.uf, s.xc, s.dxc, s.phi)
    s.uf, s.xc, s.dxc, s.phi = aftic_step(
        state, force - measured, dforce, cfg.wf, g.m, g.b, g.eta, cfg.dt
    )
