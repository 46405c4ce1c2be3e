"""The residual agent's action: a ∈ [−1, 1]^k → outer-loop gain factors and a force offset.

Residual RL on top of ANNPFTIC (``policies.residual.controller``): the agent only rescales the
gains of the outer loop (``policies.impedance``: M ξ̈ + B ξ̇ + K ξ = K_d u̇_f + K_p u_f + K_i η)
and, optionally, offsets the force setpoint. This module is the one definition of that map,
used identically by the single env, the vector env and ``ResidualANNPFTICPolicy``:
``parse_residual_action`` (one action) and ``parse_residual_actions`` (a batch) turn a into gain
factors g_i = r_i^{a_i} and an offset, inside the box of ``ResidualActionConfig``.

**a = 0 is the base controller, bit for bit**: every factor is exactly ``center``'s and the
offset exactly 0.0. With the default ``center`` (all 1.0) that is plain ANNPFTIC, which
``ImpedancePolicy.set_gain_factors`` guarantees to leave identical; ``forcetrack train``'s default
base (``--base tuned``, ``train.rl.config``) centres the box on ``annpftic-tuned``'s factors, so
there a = 0 is ``annpftic-tuned``.

Gain bounds
-----------
g_i = r_i^{a_i}, with r_i = ``up[i]`` for a_i ≥ 0 and r_i = ``down[i]`` for a_i < 0, so
g_i ∈ [1/down_i, up_i] (``ResidualActionConfig``). Every corner of the default box, and random
switching between corners, was checked stable by simulation
(``python -m forcetrack.train.rl.gain_box``); why each bound is what it is, the walls it was
checked on and the wider boxes that failed: docs/rl.md, "The gain box".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from forcetrack.policies.model import N_FACTORS

GAIN_NAMES = ("B", "K", "Kp", "Ki", "Kd")  # the factors' order (policies.model.FACTOR_FIELDS)
OBSERVER_RATIOS = ("bandwidth_ratio", "noise_gate_ratio")  # policies.model.OBSERVER_FIELDS' order


# Bounds of a gain factor and of the force offset: far beyond any box checked (up to 400 and
# 4), they keep a corrupted file from multiplying the gains into an overflow (a NaN torque).
MAX_FACTOR = 1e6
MAX_FORCE_OFFSET = 1e4  # N


@dataclass(frozen=True)
class ResidualActionConfig:
    """Bounds of the residual action (see the module docstring for how they were checked).

    ``up[i]`` and ``down[i]`` (≥ 1) bound the factor of gain ``GAIN_NAMES[i]`` to
    [1/down[i], up[i]]; ``force_offset_limit`` (N, ≥ 0) adds a sixth action entry, a force
    setpoint offset of ``force_offset_limit·a_5`` (0 disables it: the action has 5 entries).
    ``center`` (inside the box) is the factor set of a = 0: 1 (plain ANNPFTIC) by default, or a
    tuned constant set (``annpftic-tuned``) so that the agent is a residual on the best fixed
    controller; each half of a_i then spans [center_i, up_i] or [1/down_i, center_i].

    Past the gains, for a base with a motion observer (``annpftic-robust-dynamic``,
    ``policies.wall_update``): ``bandwidth_ratio`` r > 1 adds an entry scaling the observer's
    bandwidth ω_o by r^a ∈ [1/r, r], ``noise_gate_ratio`` r > 1 one scaling its noise gate σ_n
    (the force noise below which it may run) by r^a; 1 (the default) leaves them out. Entries in
    that order after the gains: [force offset], [bandwidth], [noise gate]. a = 0 gives factors of
    exactly 1.0 (ω_o·1 and σ_n·1 are the configured values, bit for bit). These ranges are not
    part of the gain box's stability check (the observer acts on the wall estimate, not on the
    loop's gains); on a base without the observer they do nothing.
    """

    up: tuple[float, ...] = (2.0, 2.0, 1.5, 400.0, 1.0)
    down: tuple[float, ...] = (1.0, 4.0, 4.0, 4.0, 2.0)
    force_offset_limit: float = 0.0
    center: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0)
    bandwidth_ratio: float = 1.0
    noise_gate_ratio: float = 1.0

    def __post_init__(self) -> None:
        for name in ("up", "down", "center"):
            try:
                values = tuple(float(v) for v in getattr(self, name))
            except (TypeError, ValueError):
                raise ValueError(f"action.{name} must be {N_FACTORS} numbers") from None
            if len(values) != N_FACTORS:
                raise ValueError(f"action.{name} must have {N_FACTORS} entries, got {values}")
            if name != "center" and not all(1.0 <= v <= MAX_FACTOR for v in values):
                raise ValueError(f"action.{name} must be in [1, {MAX_FACTOR:g}], got {values}")
            object.__setattr__(self, name, values)
        low, high = self.factor_bounds()
        center = np.array(self.center)
        if not (np.all(np.isfinite(center)) and np.all(center >= low) and np.all(center <= high)):
            raise ValueError(
                f"action.center must lie in the box [1/down, up] = [{low.tolist()}, "
                f"{high.tolist()}], got {list(self.center)}"
            )
        limit = float(self.force_offset_limit)
        if not 0.0 <= limit <= MAX_FORCE_OFFSET:
            raise ValueError(
                f"action.force_offset_limit must be in [0, {MAX_FORCE_OFFSET:g}] N, got {limit}"
            )
        object.__setattr__(self, "force_offset_limit", limit)
        for name in OBSERVER_RATIOS:
            ratio = float(getattr(self, name))
            if not (math.isfinite(ratio) and ratio >= 1.0):
                raise ValueError(f"action.{name} must be finite and >= 1, got {ratio}")
            object.__setattr__(self, name, ratio)

    @property
    def dim(self) -> int:
        """Number of action entries k: 5 gain factors, plus the force offset and the observer's
        factors where enabled."""
        return N_FACTORS + (1 if self.force_offset_limit > 0.0 else 0) + len(self.observer_ratios)

    @property
    def names(self) -> tuple[str, ...]:
        """The action entries' names, in action order (reports of what an agent does)."""
        observer = tuple(name.removesuffix("_ratio") for name in OBSERVER_RATIOS
                         if getattr(self, name) > 1.0)  # fmt: skip
        return (*GAIN_NAMES, *(("force_offset",) if self.force_offset_limit > 0.0 else ()),
                *observer)  # fmt: skip

    @property
    def observer_ratios(self) -> tuple[float, ...]:
        """The enabled observer entries' ratios, in action order (bandwidth, noise gate)."""
        return tuple(r for r in (self.bandwidth_ratio, self.noise_gate_ratio) if r > 1.0)

    def to_dict(self) -> dict[str, Any]:
        """The JSON record (``residual_config.json``'s ``action``): the observer ratios only
        where enabled, so the records of agents without them stay as they were."""
        record = asdict(self)
        for name in OBSERVER_RATIOS:
            if record[name] == 1.0:
                del record[name]
        return record

    def factor_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lowest, highest) reachable factor per gain."""
        return 1.0 / np.array(self.down), np.array(self.up)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ResidualActionConfig:
        if not isinstance(values, dict):
            raise ValueError(f"action must be an object, got {type(values).__name__}")
        for name in ("up", "down", "center"):
            if name in values and not isinstance(values[name], (list, tuple)):
                raise ValueError(f"action.{name} must be {N_FACTORS} numbers")
        for name in ("up", "down", "center", "force_offset_limit"):
            flat = values.get(name, ())
            for v in flat if isinstance(flat, (list, tuple)) else (flat,):
                if isinstance(v, (bool, str)) or not isinstance(v, (int, float)):
                    raise ValueError(f"action.{name} must hold real numbers, got {v!r}")
        return cls(
            up=tuple(values["up"]),
            down=tuple(values["down"]),
            force_offset_limit=values.get("force_offset_limit", 0.0),
            center=tuple(values.get("center", (1.0,) * N_FACTORS)),
            bandwidth_ratio=values.get("bandwidth_ratio", 1.0),
            noise_gate_ratio=values.get("noise_gate_ratio", 1.0),
        )


DEFAULT_ACTION = ResidualActionConfig()

# The box of the residual on ``annpftic-robust`` (``policies.robust``): factors that multiply its
# *scheduled* gains (``policies.outer_pid.pid_gains``: configured × factor × schedule(K̂_e)), so
# a = 0 is annpftic-robust bit for bit and the agent moves its gains around the schedule:
# B and K_d ×/÷ 1.5, K, K_p and K_i ×/÷ 2. Checked like the first box, but on robust's range
# and on walls of the ``wide`` group (``train.rl.gain_box.ROBUST_CHECK``: 300, 3000 and
# 30,000 N/m at ±2 cm in Case 2, F_d = 20 N on 300 N/m, 80 N and σ = 0.5 N on 30,000 N/m), never
# on a test wall: all 32 corners held, without oscillation, worst RMS 0.79 N (K_p×2 with K_i/2
# on 30,000 N/m, −2 cm; a = 0 there: 0.093 N). ×/÷ 3 on K, K_p, K_i failed (38 of 297 runs:
# K_p×3 with K_d/2 diverges from 3000 N/m on).
ROBUST_ACTION = ResidualActionConfig(up=(1.5, 2.0, 2.0, 2.0, 1.5), down=(1.5, 2.0, 2.0, 2.0, 1.5))


def parse_residual_action(
    action: np.ndarray | Sequence[float], config: ResidualActionConfig = DEFAULT_ACTION
) -> tuple[np.ndarray, float]:
    """Gain factors (5,) and force offset (N) of a residual action (g_i = g_i0·r_i^a_i).

    Entries are clipped to [−1, 1] (an agent's float32 output may round past the box; clipping
    keeps every reachable gain set inside the checked box). g_i = exp(a_i·ln r_i) with
    r_i = up[i] for a_i ≥ 0 and r_i = down[i] for a_i < 0: each factor is continuous and
    non-decreasing in a_i (strictly increasing on each half whose bound exceeds 1; a bound of 1
    makes that half inert), and a_i = 0 gives exactly 1.0. The
    offset is ``force_offset_limit·a_5`` (exactly 0.0 when disabled or for a_5 = 0).

    Raises ``ValueError`` (naming ``action``) for a wrong shape or a non-finite entry.
    """
    check_numeric_action("action", action)
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action must be an array of {config.dim} numbers") from None
    if a.shape != (config.dim,):
        raise ValueError(f"action must have shape ({config.dim},), got shape {a.shape}")
    factors, offsets = parse_residual_actions(a[None, :], config)
    return factors[0], float(offsets[0])


def check_numeric_action(name: str, action: Any) -> None:
    """Refuse bool (and other non-number) actions, which ``float64`` would silently read as 0/1."""
    kind = np.asarray(action).dtype.kind
    if kind not in "iuf":
        raise ValueError(
            f"{name} must be numbers (float or int), got dtype {np.asarray(action).dtype}"
        )


def parse_residual_actions(
    actions: np.ndarray, config: ResidualActionConfig = DEFAULT_ACTION
) -> tuple[np.ndarray, np.ndarray]:
    """``parse_residual_action`` for a batch (n, k): factors (n, 5) and offsets (n,).

    The one implementation of the action map: the single env and the vector env both call it,
    and numpy's elementwise ``exp`` gives each row the same bits whatever the batch size.
    """
    a = np.asarray(actions, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != config.dim:
        raise ValueError(f"actions must have shape (n, {config.dim}), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        rows = np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()
        detail = a.tolist() if a.shape[0] == 1 else f"rows {rows}"
        raise ValueError(f"action must be finite, got {detail}")
    a = np.clip(a, -1.0, 1.0)
    gains = a[:, :N_FACTORS]
    # g = c·(up/c)^a for a ≥ 0 and c·(c·down)^a for a < 0 (c = center); with c = 1 these are
    # exactly up^a and down^a (log 1 = 0 and 1·x = x), the first agent's map.
    log_center = np.log(config.center)
    log_up, log_down = np.log(config.up) - log_center, np.log(config.down) + log_center
    log_r = np.where(gains >= 0.0, log_up, log_down)
    factors = np.asarray(config.center) * np.exp(gains * log_r)
    if config.force_offset_limit > 0.0:
        offsets = config.force_offset_limit * a[:, N_FACTORS]
    else:
        offsets = np.zeros(a.shape[0])
    return factors, offsets + 0.0  # + 0.0 turns a −0.0 offset into 0.0


def parse_observer_factors(
    actions: np.ndarray, config: ResidualActionConfig = DEFAULT_ACTION
) -> np.ndarray:
    """The motion observer's factors (n, 2) — bandwidth, noise gate — of a batch of actions
    (n, k) already checked by ``parse_residual_actions``: r^a for an enabled entry (exactly 1.0
    at a = 0), 1.0 for one left out."""
    a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
    factors = np.ones((a.shape[0], len(OBSERVER_RATIOS)))
    column = N_FACTORS + (1 if config.force_offset_limit > 0.0 else 0)
    for k, name in enumerate(OBSERVER_RATIOS):
        ratio = getattr(config, name)
        if ratio > 1.0:
            factors[:, k] = np.exp(a[:, column] * math.log(ratio))
            column += 1
    return factors
