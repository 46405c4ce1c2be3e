"""AFTIC's outer loop (Jung, Hsia & Bonitz 2004): adaptive impedance with zero stiffness.

The equations are in ``policies.impedance`` (``aftic_acceleration``, ``aftic_step``); this file
holds the loop's state record and its three phases, called through ``policies.outer_loop``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from policies.impedance import aftic_acceleration, aftic_step

NAME = "aftic"
GAINS = np.dtype([(n, "f8") for n in ("m", "b", "eta")])  # ``policies.config.AFTICGains``
# Its state: the filtered force error u_f, the command x_c, ẋ_c and the adaptive term Φ.
STATE = np.dtype([(n, "f8") for n in ("uf", "xc", "dxc", "phi")])


def pack(gains, record: np.void) -> None:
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
