"""Residual RL on top of ANNPFTIC: the one code path shared by the training env and evaluation.

The classical controller stays in charge of every 1 ms step; an agent acting every
``agent_period`` steps (20, i.e. 50 Hz) only rescales the gains of its outer loop
(``policies.impedance``: M ξ̈ + B ξ̇ + K ξ = K_d u̇_f + K_p u_f + K_i η) and, optionally, offsets
the force setpoint. Three pieces, used identically by the training envs
(``policies.residual_env``, ``policies.residual_vector_env``) and ``ResidualANNPFTICPolicy``
(evaluation on raw ``TwoLinkWall-v0`` observations):

- ``parse_residual_action``: action a ∈ [−1, 1]^k → gain factors g_i = r_i^{a_i} and offset;
- ``ResidualObservationBuilder``: the agent's normalized observation and its small state
  (filtered force-error rate, integral, stiffness estimate, …);
- ``ResidualController``: ANNPFTIC + the builder + the agent schedule (when the agent decides,
  when it is switched off).

**a = 0 is plain ANNPFTIC, bit for bit**: every factor is exactly 1.0 and the offset exactly
0.0, which ``ImpedancePolicy.set_gain_factors`` guarantees to leave the controller identical.

Gain bounds (``ResidualActionConfig``) and how they were checked
-----------------------------------------------------------------
g_i = r_i^{a_i}, with r_i = ``up[i]`` for a_i ≥ 0 and r_i = ``down[i]`` for a_i < 0, so
g_i ∈ [1/down_i, up_i]:

| gain | factor range | why                                                                   |
|------|--------------|-----------------------------------------------------------------------|
| B    | [1, 2]       | more damping restores stability on very stiff walls; any less (even   |
|      |              | B/1.25) destabilizes K_e = 16,000 N/m, where ANNPFTIC is marginal     |
| K    | [1/4, 2]     | a softer impedance raises the static loop gain (soft or shifted wall) |
| K_p  | [1/4, 1.5]   | with K_d/2, K_p×2 oscillates at K_e ≥ 10,000 N/m                      |
| K_i  | [1/4, 400]   | the paper's K_i = 0.025 barely integrates; ×400 removes the offsets   |
| K_d  | [1/2, 1]     | K_d·ω_f·B_e/M sets the high-frequency loop gain (``policies.impedance``)|
|      |              | any increase destabilizes 16,000 N/m; K_d/2 helps very stiff walls    |

A bound of 1 makes that half of a_i inert (B for a_B < 0, K_d for a_Kd > 0): the box is the
largest one found whose every corner passed the check below, not a symmetric one.

Stability was checked by simulation (``python -m train.train_residual --check-gains``, 2 minutes):
each of the 2⁵ corners of the box held for a whole episode, and random switching between corners
every 20 ms, on walls with K_e ∈ {500, 1000, 2000, 5000, 10000, 16000} N/m, ±2 cm offsets,
Case 2, an 80 N task and 16,000 N/m at −2 cm — the range on which plain ANNPFTIC itself is
stable (it goes unstable between 16,000 and 18,000 N/m). Passing means no ``train.metrics``
failure flag (divergence, saturation, contact loss), peak force ≤ 2·F_d and, for the constant
corners, no sustained oscillation (RMS of F about its 100 ms moving average < 1 N). Wider boxes
failed: with B ∈ [1/2, 2] and K_p, K_d ∈ [1/4, 4] the corner (B/2, K_p×4, K_d/4) oscillates
even on the nominal wall (a large K_p/K_d ratio removes the phase lead of the K_d term near the
crossover). On K_e = 20,000 N/m plain ANNPFTIC (a = 0) is unstable, so no box containing a = 0 is
stable there; the box contains gain sets that are (B×2 alone, or K_d/2 alone: 0.9 N RMS).
"""

from __future__ import annotations

import json
import math
import pickle
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from envs.config import check_positive_int
from envs.observation import OBS_DIM
from policies.config import ControllerConfig
from policies.model import N_FACTORS
from policies.modes import CONTACT, FREE
from policies.policy import ANNPFTICConfig, ANNPFTICPolicy, ControllerTrace
from policies.reading import I_FD, I_FX, I_T, I_X

GAIN_NAMES = ("B", "K", "Kp", "Ki", "Kd")
AGENT_SCOPES = ("always", "contact")

# Failure thresholds: what the residual env terminates on is what ``train.metrics`` (which
# imports them from here, the lowest layer that needs them) calls a failure.
LOST_CONTACT_TOLERANCE = 0.010  # s of zero true force (cumulated) in contact mode
ONSET_GRACE = 0.1  # s after engagement during which impacts may bounce


# ---------------------------------------------------------------------------------------- action
@dataclass(frozen=True)
class ResidualActionConfig:
    """Bounds of the residual action (see the module docstring for how they were checked).

    ``up[i]`` and ``down[i]`` (≥ 1) bound the factor of gain ``GAIN_NAMES[i]`` to
    [1/down[i], up[i]]; ``force_offset_limit`` (N, ≥ 0) adds a sixth action entry, a force
    setpoint offset of ``force_offset_limit·a_5`` (0 disables it: the action has 5 entries).
    ``center`` (inside the box) is the factor set of a = 0: 1 (plain ANNPFTIC) by default, or a
    tuned constant set (``annpftic-tuned``) so that the agent is a residual on the best fixed
    controller; each half of a_i then spans [center_i, up_i] or [1/down_i, center_i].
    """

    up: tuple[float, ...] = (2.0, 2.0, 1.5, 400.0, 1.0)
    down: tuple[float, ...] = (1.0, 4.0, 4.0, 4.0, 2.0)
    force_offset_limit: float = 0.0
    center: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("up", "down", "center"):
            try:
                values = tuple(float(v) for v in getattr(self, name))
            except (TypeError, ValueError):
                raise ValueError(f"action.{name} must be {N_FACTORS} numbers") from None
            if len(values) != N_FACTORS:
                raise ValueError(f"action.{name} must have {N_FACTORS} entries, got {values}")
            if name != "center" and not all(math.isfinite(v) and v >= 1.0 for v in values):
                raise ValueError(f"action.{name} must be finite and >= 1, got {values}")
            object.__setattr__(self, name, values)
        low, high = self.factor_bounds()
        center = np.array(self.center)
        if not (np.all(np.isfinite(center)) and np.all(center >= low) and np.all(center <= high)):
            raise ValueError(
                f"action.center must lie in the box [1/down, up] = [{low.tolist()}, "
                f"{high.tolist()}], got {list(self.center)}"
            )
        limit = float(self.force_offset_limit)
        if not (math.isfinite(limit) and limit >= 0.0):
            raise ValueError(f"action.force_offset_limit must be finite and >= 0, got {limit}")
        object.__setattr__(self, "force_offset_limit", limit)

    @property
    def dim(self) -> int:
        """Number of action entries k: 5 gain factors, plus the force offset if enabled."""
        return N_FACTORS + (1 if self.force_offset_limit > 0.0 else 0)

    def factor_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lowest, highest) reachable factor per gain."""
        return 1.0 / np.array(self.down), np.array(self.up)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ResidualActionConfig:
        return cls(
            up=tuple(values["up"]),
            down=tuple(values["down"]),
            force_offset_limit=values.get("force_offset_limit", 0.0),
            center=tuple(values.get("center", (1.0,) * N_FACTORS)),
        )


DEFAULT_ACTION = ResidualActionConfig()


def parse_residual_action(
    action: np.ndarray | Sequence[float], config: ResidualActionConfig = DEFAULT_ACTION
) -> tuple[np.ndarray, float]:
    """Gain factors (5,) and force offset (N) of a residual action (the issue's g_i = g_i0·r_i^a_i).

    Entries are clipped to [−1, 1] (an agent's float32 output may round past the box; clipping
    keeps every reachable gain set inside the checked box). g_i = exp(a_i·ln r_i) with
    r_i = up[i] for a_i ≥ 0 and r_i = down[i] for a_i < 0: each factor is continuous and
    non-decreasing in a_i (strictly increasing on each half whose bound exceeds 1; a bound of 1
    makes that half inert), and a_i = 0 gives exactly 1.0. The
    offset is ``force_offset_limit·a_5`` (exactly 0.0 when disabled or for a_5 = 0).

    Raises ``ValueError`` (naming ``action``) for a wrong shape or a non-finite entry.
    """
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action must be an array of {config.dim} numbers") from None
    if a.shape != (config.dim,):
        raise ValueError(f"action must have shape ({config.dim},), got shape {a.shape}")
    factors, offsets = parse_residual_actions(a[None, :], config)
    return factors[0], float(offsets[0])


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
    if config.dim > N_FACTORS:
        offsets = config.force_offset_limit * a[:, N_FACTORS]
    else:
        offsets = np.zeros(a.shape[0])
    return factors, offsets + 0.0  # + 0.0 turns a −0.0 offset into 0.0


# ----------------------------------------------------------------------------------- observation
def _slog(value: float, scale: float) -> float:
    """sign(v)·ln(1 + |v|/scale): resolves 0.01 N and 100 N errors alike (multi-scale signals)."""
    return math.copysign(math.log1p(abs(value) / scale), value)


OBS_FIELDS = (
    "force_error",  # slog(F_d − F, 0.1 N)/7, 0 outside contact mode
    "force_error_rate",  # slog(filtered d/dt (F_d − F), 1 N/s)/7
    "force_error_integral",  # slog(∫(F_d − F) dt since engagement, 0.01 N·s)/7
    "in_contact",  # 1 while the controller is in contact mode, else 0
    "force",  # measured F_x / 50 N
    "penetration",  # (x − x̂_e)/5 cm, x̂_e = x at engagement (else the assumed 1 m)
    "velocity_x",  # filtered dx/dt / 0.5 m/s
    "error_y",  # (y − y_d)/1 mm
    "stiffness_estimate",  # log10(K̂_e/2000 N/m), K̂_e = ΔF/Δx since engagement; 0 until known
    "path_depth",  # (x_d − assumed x_e)/10 cm: > 0 while the path is inside the assumed wall
    "path_velocity",  # ẋ_d / 0.7 m/s: with path_depth, says when the path leaves the wall
    "force_des",  # F_d / 50 N
    "time_in_contact",  # min(t − t_engage, 3 s)/3 s, 0 outside contact mode
)
N_BASE_FEATURES = len(OBS_FIELDS)
OBS_CLIP = 10.0
SLOG_NORM = 7.0  # ln(1 + 100 N / 0.1 N) ≈ 6.9: errors up to ~100 N map into [−1, 1]
DERIVATIVE_FREQUENCY = 50.0  # rad/s, the dirty-derivative filters (as the controller's ω_f)
STIFFNESS_MIN_FORCE = 5.0  # N of force rise since engagement before K̂_e is trusted
REFERENCE_STIFFNESS = 2000.0  # N/m, the controller's assumed K_e (features are relative to it)


def derivative_lag_gain(dt: float) -> float:
    """1 − exp(−ω·dt): the per-step gain of the features' first-order lags (ω = 50 rad/s)."""
    return 1.0 - math.exp(-DERIVATIVE_FREQUENCY * dt)


def observation_fields(action_dim: int) -> tuple[str, ...]:
    """Names of the agent's observation entries: ``OBS_FIELDS`` then ``prev_action_0..k-1``."""
    return OBS_FIELDS + tuple(f"prev_action_{i}" for i in range(action_dim))


class ResidualObservationBuilder:
    """The agent's observation (layout ``observation_fields``) from raw env observations.

    ``observe`` is called once per 1 ms observation with the controller's mode; it advances the
    filtered rates and the integral. ``features`` assembles the normalized float32 vector (fixed
    physical scales, see ``OBS_FIELDS``; every entry clipped to ±10).
    """

    def __init__(self, dt: float = 0.001, assumed_wall: float = 1.0) -> None:
        self.dt = dt
        self.assumed_wall = assumed_wall
        self._alpha = derivative_lag_gain(dt)
        self.reset()

    def reset(self) -> None:
        self._started = False
        self._in_contact = False
        self._error = self._error_lag = self._error_rate = self._integral = 0.0
        self._x_lag = self._velocity = 0.0
        self._t_engage = 0.0
        self._x0 = self._f0 = 0.0
        self._obs = np.zeros(OBS_DIM)

    @property
    def in_contact(self) -> bool:
        return self._in_contact

    @property
    def t_engage(self) -> float:
        return self._t_engage

    def observe(self, obs: np.ndarray, mode: float) -> None:
        """Advance the builder's state with one raw observation and the controller's mode."""
        x, force, fd, t = float(obs[I_X]), float(obs[I_FX]), float(obs[I_FD]), float(obs[I_T])
        if not self._started:
            self._started = True
            self._x_lag = x
        # Dirty derivative v = ω(x − x_lag), x_lag a first-order lag of x: exact on ramps.
        self._x_lag += self._alpha * (x - self._x_lag)
        self._velocity = DERIVATIVE_FREQUENCY * (x - self._x_lag)
        contact = mode == CONTACT
        if contact:
            error = fd - force
            if not self._in_contact:  # engagement: restart the integral and the rate filter
                self._t_engage, self._x0, self._f0 = t, x, force
                self._integral = 0.0
                self._error_lag = error
            self._integral += error * self.dt
            self._error_lag += self._alpha * (error - self._error_lag)
            self._error_rate = DERIVATIVE_FREQUENCY * (error - self._error_lag)
            self._error = error
        else:
            self._error = self._error_rate = self._integral = 0.0
        self._in_contact = contact
        self._obs = obs

    def features(self, prev_action: np.ndarray) -> np.ndarray:
        """The normalized observation (float32, ``N_BASE_FEATURES + len(prev_action)``)."""
        o = self._obs
        x, y, force = float(o[4]), float(o[5]), float(o[6])
        contact = self._in_contact
        stiffness = 0.0
        if contact:
            rise, depth = force - self._f0, x - self._x0
            if rise > STIFFNESS_MIN_FORCE and depth > 1e-6:
                stiffness = max(-2.0, min(2.0, math.log10(rise / depth / REFERENCE_STIFFNESS)))
        wall = self._x0 if contact else self.assumed_wall
        values = (
            _slog(self._error, 0.1) / SLOG_NORM,
            _slog(self._error_rate, 1.0) / SLOG_NORM,
            _slog(self._integral, 0.01) / SLOG_NORM,
            1.0 if contact else 0.0,
            force / 50.0,
            (x - wall) / 0.05,
            self._velocity / 0.5,
            (y - float(o[9])) / 1e-3,
            stiffness,
            (float(o[8]) - self.assumed_wall) / 0.1,
            float(o[10]) / 0.7,
            float(o[14]) / 50.0,
            min(float(o[18]) - self._t_engage, 3.0) / 3.0 if contact else 0.0,
        )
        out = np.empty(N_BASE_FEATURES + len(prev_action), dtype=np.float32)
        out[:N_BASE_FEATURES] = values
        out[N_BASE_FEATURES:] = prev_action
        np.clip(out, -OBS_CLIP, OBS_CLIP, out=out)
        return out


# ------------------------------------------------------------------------------------ controller
class ResidualController:
    """ANNPFTIC whose outer-loop gains an agent rescales every ``agent_period`` steps.

    The call sequence, identical in the training env and in ``ResidualANNPFTICPolicy``:

    1. ``reset(obs0)`` at an episode's first observation (it is observed);
    2. at every step k: if ``decision_due`` (k a multiple of ``agent_period``), the agent's
       action is applied with ``apply_action`` (or a = 0 if ``agent_active`` is False); then
       ``torque = control(obs_k)``; the env steps; ``observe(obs_{k+1})``.

    ``scope``: ``"always"`` lets the agent act at every decision point; ``"contact"`` only while
    the controller is in contact mode (the only time the outer-loop gains matter) — elsewhere
    a = 0 is applied, so the gains are the paper's when contact starts.
    """

    def __init__(
        self,
        agent_period: int = 20,
        action_config: ResidualActionConfig = DEFAULT_ACTION,
        scope: str = "always",
        controller_config: ControllerConfig | None = None,
    ) -> None:
        check_positive_int("agent_period", agent_period)
        if not isinstance(action_config, ResidualActionConfig):
            raise ValueError(f"action_config must be a ResidualActionConfig, got {action_config!r}")
        if scope not in AGENT_SCOPES:
            raise ValueError(f"scope must be one of {AGENT_SCOPES}, got {scope!r}")
        self.agent_period = int(agent_period)
        self.action_config = action_config
        self.scope = scope
        self.controller = ANNPFTICPolicy(controller_config or ANNPFTICConfig())
        config = self.controller.config
        self.builder = ResidualObservationBuilder(config.dt, config.environment.position)
        self.prev_action = np.zeros(action_config.dim, dtype=np.float32)
        self.factors = np.ones(N_FACTORS)
        self.force_offset = 0.0
        self.steps = 0

    @property
    def action_dim(self) -> int:
        return self.action_config.dim

    @property
    def observation_dim(self) -> int:
        return N_BASE_FEATURES + self.action_config.dim

    @property
    def mode(self) -> float:
        """The controller's mode after its last step (0 free, 1 contact, 2 release)."""
        # Read in place: ``trace()`` copies four arrays, too slow for every 1 ms step.
        return float(self.controller.data.state[0]["mode"])

    @property
    def decision_due(self) -> bool:
        return self.steps % self.agent_period == 0

    @property
    def agent_active(self) -> bool:
        return self.scope == "always" or self.builder.in_contact

    def reset(self, obs: np.ndarray) -> None:
        """Start an episode at its first observation ``obs`` (factors 1, previous action 0)."""
        self.controller.reset()
        self.builder.reset()
        self.prev_action[:] = 0.0
        self.factors = np.ones(N_FACTORS)
        self.force_offset = 0.0
        self.steps = 0
        # FREE, not ``self.mode``: the controller has not stepped yet, and its state row still
        # holds the previous episode's mode until its first step resets it.
        self.builder.observe(obs, FREE)

    def apply_action(self, action: np.ndarray | Sequence[float]) -> tuple[np.ndarray, float]:
        """Parse ``action`` and hand its factors and offset to the controller; returns them."""
        factors, offset = parse_residual_action(action, self.action_config)
        self.controller.set_gain_factors(factors, offset)
        self.factors, self.force_offset = factors, offset
        self.prev_action[:] = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return factors, offset

    def apply_neutral(self) -> None:
        """a = 0: the paper's gains (used while the agent is not active)."""
        self.apply_action(np.zeros(self.action_dim))

    def control(self, obs: np.ndarray) -> np.ndarray:
        """The torque for ``obs`` from ANNPFTIC with the current factors; advances one step."""
        torque, _ = self.controller.predict(obs)
        self.steps += 1
        return torque

    def observe(self, obs: np.ndarray) -> None:
        """Feed the next raw observation (after the env stepped) to the observation builder."""
        self.builder.observe(obs, self.mode)

    def features(self) -> np.ndarray:
        """The agent's observation now (float32, layout ``observation_fields``)."""
        return self.builder.features(self.prev_action)

    def trace(self) -> ControllerTrace:
        return self.controller.trace()

    def to_dict(self) -> dict[str, Any]:
        """What ``ResidualANNPFTICPolicy`` needs to rebuild this schedule (saved with a model)."""
        return {
            "agent_period": self.agent_period,
            "scope": self.scope,
            "action": asdict(self.action_config),
            "observation_fields": list(observation_fields(self.action_dim)),
        }


# ------------------------------------------------------------------------------ evaluation policy
CONFIG_FILE = "residual_config.json"
VECNORMALIZE_FILE = "vecnormalize.pkl"

Agent = Callable[[np.ndarray, bool], np.ndarray]


@dataclass
class _Normalizer:
    """VecNormalize's observation transform, (obs − mean)/sqrt(var + ε) clipped (SB3's)."""

    mean: np.ndarray
    var: np.ndarray
    epsilon: float
    clip: float
    enabled: bool = True

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if not self.enabled:
            return obs
        normalized = (obs - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(normalized, -self.clip, self.clip).astype(np.float32)


def load_vecnormalize(path: str | Path) -> _Normalizer:
    """The observation normalization of a pickled SB3 ``VecNormalize`` (no env needed).

    Raises ``ValueError`` naming the file if it is missing, not a pickle, or not a VecNormalize.
    """
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            stats = pickle.load(handle)
    except FileNotFoundError:
        raise ValueError(f"vecnormalize file {path} does not exist") from None
    except Exception as error:  # a corrupt pickle raises anything from EOFError to TypeError
        raise ValueError(f"vecnormalize file {path} is not a readable pickle: {error!r}") from None
    for name in ("obs_rms", "epsilon", "clip_obs", "norm_obs"):
        if not hasattr(stats, name):
            raise ValueError(f"vecnormalize file {path} has no {name}: not an SB3 VecNormalize")
    return _Normalizer(
        np.asarray(stats.obs_rms.mean, dtype=np.float64),
        np.asarray(stats.obs_rms.var, dtype=np.float64),
        float(stats.epsilon),
        float(stats.clip_obs),
        bool(stats.norm_obs),
    )


def load_sb3_model(path: str | Path, algo: str | None = None) -> Any:
    """An SB3 PPO or SAC model from ``path`` (the algorithm from ``algo`` or tried in turn).

    Raises ``ValueError`` naming the file if it is missing, truncated or not an SB3 model.
    """
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    if algo is not None and algo not in classes:
        raise ValueError(f"algo must be one of {sorted(classes)}, got {algo!r}")
    if not Path(path).is_file():
        raise ValueError(f"model file {path} does not exist")
    errors = []
    for name in [algo] if algo else list(classes):
        try:
            return classes[name].load(str(path), device="cpu")
        except Exception as error:  # zipfile.BadZipFile, KeyError, pickle errors, …
            errors.append(f"{name}: {error!r}")
    raise ValueError(f"could not load an SB3 model from {path}: {errors}")


@dataclass
class _RunFiles:
    model: Path
    vecnormalize: Path | None
    config: dict[str, Any] = field(default_factory=dict)


def _locate(
    model_path: str | Path, vecnormalize_path: str | Path | None, unnormalized: bool
) -> _RunFiles:
    """The run's files next to ``model_path``; every missing or unreadable one is an error.

    The agent was trained on normalized observations and with a saved schedule: running it
    without either would silently run another policy (2–3× worse in a measurement).
    """
    model = Path(model_path)
    if not model.is_file():
        raise ValueError(f"model_path {model} does not exist")
    stats: Path | None = None
    if not unnormalized:
        stats = Path(vecnormalize_path) if vecnormalize_path else model.parent / VECNORMALIZE_FILE
        if not stats.is_file():
            raise ValueError(
                f"vecnormalize file {stats} does not exist: the agent needs the observation "
                "statistics it was trained with (pass vecnormalize_path, or unnormalized=True to "
                "run it on raw observations on purpose)"
            )
    config_file = model.parent / CONFIG_FILE
    try:
        config = json.loads(config_file.read_text())
    except FileNotFoundError:
        raise ValueError(
            f"{config_file} does not exist: the agent's schedule (agent period, scope, gain box) "
            "is unknown; pass agent_period, scope and action_config to give it"
        ) from None
    except json.JSONDecodeError as error:
        raise ValueError(f"{config_file} is not valid JSON: {error}") from None
    if not isinstance(config, dict):
        raise ValueError(f"{config_file} must hold a JSON object, got {type(config).__name__}")
    return _RunFiles(model, stats, config)


def _schedule_given(agent_period: Any, scope: Any, action_config: Any) -> bool:
    return None not in (agent_period, scope, action_config)


class ResidualANNPFTICPolicy:
    """ANNPFTIC + a trained residual agent, with the classical policies' API on raw observations.

    ``predict(obs)`` takes one raw ``TwoLinkWall-v0`` observation (19,) and returns
    ``(torque, None)``; every ``agent_period`` steps it asks the agent for new gain factors,
    exactly as ``TwoLinkWallResidualEnv`` does during training (``ResidualController``).
    ``reset()`` and ``trace()`` behave as for ``ANNPFTICPolicy``.

    ``agent`` is either the path of a ``model.zip`` written by ``train.train_residual`` (its
    ``vecnormalize.pkl`` and ``residual_config.json`` are read from the same folder unless given)
    or a callable ``agent(normalized_obs, deterministic) -> action`` (tests, hand-made agents,
    the training script's evaluation), with ``normalize`` applied to the observation first.
    """

    def __init__(
        self,
        agent: str | Path | Agent,
        vecnormalize_path: str | Path | None = None,
        *,
        algo: str | None = None,
        agent_period: int | None = None,
        action_config: ResidualActionConfig | None = None,
        scope: str | None = None,
        controller_config: ControllerConfig | None = None,
        normalize: Callable[[np.ndarray], np.ndarray] | None = None,
        unnormalized: bool = False,
    ) -> None:
        saved: dict[str, Any] = {}
        self.normalize: Callable[[np.ndarray], np.ndarray] = normalize or (lambda obs: obs)
        model = None
        if callable(agent):
            self._agent = agent
        else:
            given = _schedule_given(agent_period, scope, action_config)
            try:
                files = _locate(agent, vecnormalize_path, unnormalized)
            except ValueError:
                if not given:
                    raise
                files = _RunFiles(Path(agent), None)  # a schedule given in full needs no file
            saved = files.config
            model = load_sb3_model(files.model, algo or saved.get("algo"))
            if files.vecnormalize is not None:
                self.normalize = load_vecnormalize(files.vecnormalize)
            self._agent = lambda obs, deterministic: model.predict(
                obs, deterministic=deterministic
            )[0]
        if action_config is None:
            action_config = (
                ResidualActionConfig.from_dict(saved["action"]) if "action" in saved else None
            ) or DEFAULT_ACTION
        self.core = ResidualController(
            agent_period if agent_period is not None else saved.get("agent_period", 20),
            action_config,
            scope if scope is not None else saved.get("scope", "always"),
            controller_config,
        )
        if model is not None:
            self._check_model(model, agent)
        self._t_last = -math.inf
        self._fresh = True

    def _check_model(self, model: Any, path: str | Path) -> None:
        """The model and its statistics must fit this schedule's observation and action."""
        obs_dim, action_dim = self.core.observation_dim, self.core.action_dim
        obs_shape = getattr(model.observation_space, "shape", None)
        action_shape = getattr(model.action_space, "shape", None)
        if obs_shape != (obs_dim,) or action_shape != (action_dim,):
            raise ValueError(
                f"model {path} maps observations {obs_shape} to actions {action_shape}; this "
                f"residual schedule needs ({obs_dim},) to ({action_dim},)"
            )
        mean = getattr(self.normalize, "mean", None)
        if mean is not None and mean.shape != (obs_dim,):
            raise ValueError(
                f"the vecnormalize statistics of {path} are for observations of shape "
                f"{mean.shape}, not ({obs_dim},): a VecNormalize of another env"
            )

    def reset(self) -> None:
        """Forget the episode: the next ``predict`` starts a new one."""
        self._fresh = True

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """The torque for one raw observation; returns ``(torque, None)`` like SB3."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape != (OBS_DIM,):
            raise ValueError(f"observation must have shape ({OBS_DIM},), got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            raise ValueError("observation must be finite")
        t = float(obs[I_T])
        core = self.core
        if self._fresh or t < self._t_last or (episode_start is not None and np.any(episode_start)):
            core.reset(obs)
            self._fresh = False
        else:
            core.observe(obs)
        self._t_last = t
        if core.decision_due:
            if core.agent_active:
                features = self.normalize(core.features()[None, :])
                action = np.asarray(self._agent(features, deterministic)).reshape(-1)
                core.apply_action(action)
            else:
                core.apply_neutral()
        return core.control(obs), None

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return self.predict(observation)[0]

    def trace(self) -> ControllerTrace:
        """Mode, command X_c, F_d* and θ̂ of the last step (as ``ANNPFTICPolicy.trace``)."""
        return self.core.trace()

    @property
    def gain_factors(self) -> np.ndarray:
        """The factors (B, K, K_p, K_i, K_d) in effect."""
        return self.core.factors.copy()
