"""The outer loops' registry and the one place the controller kernel dispatches to them.

An outer loop is a module with ``NAME``, ``GAINS`` (its gains' record dtype), ``STATE`` (its
state's record dtype), ``pack(gains, record)`` and three njit phases with fixed signatures:

- ``engage(cfg, st, force, dforce, xc, dxc)``: contact begins; (xc, ẋc) is the free-space command;
- ``command(cfg, st, force, dforce, measured) -> (X_c, Ẋ_c, Ẍ_c)`` along the wall normal;
- ``advance(cfg, st, force, dforce, measured)``: its state one period on.

``force``, ``dforce`` are F_d* and its rate, ``measured`` the measured F_e; ``cfg`` is the
configuration record (its gains at ``cfg.outer.<NAME>``), ``st`` the row's state record (its
state at ``st.outer.<NAME>``). To add one: write the module, import it here and add its entry
(gains class, module) to ``OUTER_LOOPS``; nothing else here changes.

The three dispatchers are derived from ``OUTER_LOOPS``: numba has no dynamic dispatch that works
under ``prange``, so each one ``literal_unroll``s a module-level tuple of ``(kind, phase)``
pairs and calls the phase whose kind is ``cfg.outer_kind``. Every call is typed statically (no
function pointers), the kernels stay cacheable, and the results are those of a hand-written
``if kind == …`` chain (``tests/test_outer_loop.py``).
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
from numba import literal_unroll
from numba.core.errors import NumbaExperimentalFeatureWarning

from forcetrack.envs.jit import njit
from forcetrack.policies import outer_admittance, outer_aftic, outer_pid
from forcetrack.policies.outer_admittance import AdmittanceGains
from forcetrack.policies.outer_aftic import AFTICGains
from forcetrack.policies.outer_gains import OuterGains
from forcetrack.policies.outer_pid import PIDImpedanceGains


class OuterLoop(NamedTuple):
    gains: type  # the gains dataclass that selects it in ``ControllerConfig.outer``
    module: object  # NAME, GAINS, STATE, pack, engage, command, advance


# The registry: an outer loop's kind is its position here.
OUTER_LOOPS = (
    OuterLoop(PIDImpedanceGains, outer_pid),
    OuterLoop(AFTICGains, outer_aftic),
    OuterLoop(AdmittanceGains, outer_admittance),
)

# Every loop's gains and state side by side in the configuration and row records.
OUTER_GAINS_DTYPE = np.dtype([(o.module.NAME, o.module.GAINS) for o in OUTER_LOOPS], align=True)
OUTER_STATE_DTYPE = np.dtype([(o.module.NAME, o.module.STATE) for o in OUTER_LOOPS], align=True)

# Each phase of every loop with its kind, the tuples the dispatchers unroll (frozen at compile
# time as constants, so a new entry in OUTER_LOOPS is picked up when the kernels recompile; the
# source stamp of ``envs.jit_cache`` drops the caches when this file changes).
ENGAGES = tuple((kind, o.module.engage) for kind, o in enumerate(OUTER_LOOPS))
COMMANDS = tuple((kind, o.module.command) for kind, o in enumerate(OUTER_LOOPS))
ADVANCES = tuple((kind, o.module.advance) for kind, o in enumerate(OUTER_LOOPS))

# Lowering ``literal_unroll`` over tuples that hold dispatchers makes numba try (and fail) to
# unify them into a first-class function type, which warns at every compilation although each
# call here is resolved statically. Silenced for that message at this package's call sites only
# (numba reports it at the caller's line: controller, batch or residual kernel); pytest, which
# resets the filters per test, has the same filter in pyproject.toml.
warnings.filterwarnings(
    "ignore",
    "First-class function type feature is experimental",
    NumbaExperimentalFeatureWarning,
    r".*[/\\]policies[/\\]",
)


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
    """The selected loop's ``engage``."""
    for entry in literal_unroll(ENGAGES):
        if cfg.outer_kind == entry[0]:
            entry[1](cfg, st, force, dforce, xc, dxc)


@njit(cache=True, error_model="numpy")
def outer_command(cfg, st, force: float, dforce: float, measured: float):
    """The selected loop's ``command``: (X_c, Ẋ_c, Ẍ_c)."""
    # outer_kind() admits registered kinds only; NaN would make an unknown one plain to see.
    command = (np.nan, np.nan, np.nan)
    for entry in literal_unroll(COMMANDS):
        if cfg.outer_kind == entry[0]:
            command = entry[1](cfg, st, force, dforce, measured)
    return command


@njit(cache=True, error_model="numpy")
def advance_outer(cfg, st, force: float, dforce: float, measured: float) -> None:
    """The selected loop's ``advance``."""
    for entry in literal_unroll(ADVANCES):
        if cfg.outer_kind == entry[0]:
            entry[1](cfg, st, force, dforce, measured)
