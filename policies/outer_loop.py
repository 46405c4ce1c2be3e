"""The outer loops' registry and the one place the controller kernel dispatches to them.

An outer loop is a module with ``NAME``, ``GAINS`` (its gains' record dtype), ``STATE`` (its
state's record dtype), ``pack(gains, record)`` and three njit phases with fixed signatures:

- ``engage(cfg, st, force, dforce, xc, dxc)``: contact begins; (xc, ẋc) is the free-space command;
- ``command(cfg, st, force, dforce, measured) -> (X_c, Ẋ_c, Ẍ_c)`` along the wall normal;
- ``advance(cfg, st, force, dforce, measured)``: its state one period on.

``force``, ``dforce`` are F_d* and its rate, ``measured`` the measured F_e; ``cfg`` is the
configuration record (its gains at ``cfg.outer.<NAME>``), ``st`` the row's state record (its
state at ``st.outer.<NAME>``). To add one: write the module, add it to ``OUTER_LOOPS`` with its
gains class, and add its line to each of the three dispatchers below (numba has no dynamic
dispatch that works under ``prange``, so the branches are written out, here only).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from policies import outer_admittance, outer_aftic, outer_pid
from policies.config import AFTICGains, OuterGains, PIDImpedanceGains
from policies.outer_admittance import AdmittanceGains


class OuterLoop(NamedTuple):
    gains: type  # the gains dataclass that selects it in ``ControllerConfig.outer``
    module: object  # NAME, GAINS, STATE, pack, engage, command, advance


# The registry: an outer loop's kind is its position here.
OUTER_LOOPS = (
    OuterLoop(PIDImpedanceGains, outer_pid),
    OuterLoop(AFTICGains, outer_aftic),
    OuterLoop(AdmittanceGains, outer_admittance),
)
PID_IMPEDANCE, AFTIC, ADMITTANCE = range(3)

# Every loop's gains and state side by side in the configuration and row records.
OUTER_GAINS_DTYPE = np.dtype([(o.module.NAME, o.module.GAINS) for o in OUTER_LOOPS], align=True)
OUTER_STATE_DTYPE = np.dtype([(o.module.NAME, o.module.STATE) for o in OUTER_LOOPS], align=True)


def outer_kind(gains: OuterGains) -> int:
    """The kind of the outer loop these gains configure."""
    for kind, loop in enumerate(OUTER_LOOPS):
        if type(gains) is loop.gains:
            return kind
    raise ValueError(f"outer has no registered outer loop: {type(gains).__name__}")


def pack_gains(gains: OuterGains, record: np.void) -> None:
    """Write ``gains`` into the configuration record's ``outer`` field."""
    module = OUTER_LOOPS[outer_kind(gains)].module
    module.pack(gains, record[module.NAME])


@njit(cache=True, error_model="numpy")
def engage_outer(cfg, st, force: float, dforce: float, xc: float, dxc: float) -> None:
    kind = cfg.outer_kind
    if kind == PID_IMPEDANCE:
        outer_pid.engage(cfg, st, force, dforce, xc, dxc)
    elif kind == AFTIC:
        outer_aftic.engage(cfg, st, force, dforce, xc, dxc)
    else:
        outer_admittance.engage(cfg, st, force, dforce, xc, dxc)


@njit(cache=True, error_model="numpy")
def outer_command(cfg, st, force: float, dforce: float, measured: float):
    kind = cfg.outer_kind
    if kind == PID_IMPEDANCE:
        return outer_pid.command(cfg, st, force, dforce, measured)
    if kind == AFTIC:
        return outer_aftic.command(cfg, st, force, dforce, measured)
    return outer_admittance.command(cfg, st, force, dforce, measured)


@njit(cache=True, error_model="numpy")
def advance_outer(cfg, st, force: float, dforce: float, measured: float) -> None:
    kind = cfg.outer_kind
    if kind == PID_IMPEDANCE:
        outer_pid.advance(cfg, st, force, dforce, measured)
    elif kind == AFTIC:
        outer_aftic.advance(cfg, st, force, dforce, measured)
    else:
        outer_admittance.advance(cfg, st, force, dforce, measured)
