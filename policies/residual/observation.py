"""The residual agent's observation: its features' equations, once, in numba, for one row or N.

The agent sees 13 normalized features of what the controller measures (``OBS_FIELDS``: force
error, its filtered rate and integral since engagement, contact flag, force, penetration,
velocity, y error, a stiffness estimate, path depth and speed, F_d, time in contact), optionally
(memory, ``error_window`` W > 0) the force and y errors of its last W decisions, and its previous
action. They need a small state per episode (filters, integral, the engagement
point): ``FEATURE_DTYPE``, one record per row. Two njit functions are the only definition of the
equations:

- ``observe_row(state, i, obs, mode, dt, lag_gain)``: advance row ``i`` with one 1 ms raw
  observation and the controller's mode (filtered rates, integral, engagement);
- ``write_features(state, i, obs, prev_action, assumed_wall, out)``: the normalized float32
  vector of row ``i`` (fixed physical scales, every entry clipped to ±``OBS_CLIP``).

The batched residual kernel (``policies.residual.kernel``, behind the vector env) calls them
per row; ``ResidualObservationBuilder`` calls them on a one-row record for the single env and
``ResidualANNPFTICPolicy``. So the single and the vector env compute the same bits by
construction (``tests/test_residual_vector.py`` checks the whole env on top).
"""

from __future__ import annotations

import math

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.envs.jit_cache import KernelEntries, entry_point
from forcetrack.envs.observation import OBS_DIM
from forcetrack.policies.modes import CONTACT
from forcetrack.policies.reading import read_observation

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
# Each feature's index in the agent's observation, by name (``write_features`` writes by these).
(
    O_FORCE_ERROR, O_FORCE_ERROR_RATE, O_FORCE_ERROR_INTEGRAL, O_IN_CONTACT, O_FORCE,
    O_PENETRATION, O_VELOCITY_X, O_ERROR_Y, O_STIFFNESS, O_PATH_DEPTH, O_PATH_VELOCITY,
    O_FORCE_DES, O_TIME_IN_CONTACT,
) = range(N_BASE_FEATURES)  # fmt: skip
assert OBS_FIELDS[O_STIFFNESS] == "stiffness_estimate" and OBS_FIELDS[O_TIME_IN_CONTACT] == (
    "time_in_contact"
)
OBS_CLIP = 10.0
SLOG_NORM = 7.0  # ln(1 + 100 N / 0.1 N) ≈ 6.9: errors up to ~100 N map into [−1, 1]
DERIVATIVE_FREQUENCY = 50.0  # rad/s, the dirty-derivative filters (as the controller's ω_f)
STIFFNESS_MIN_FORCE = 5.0  # N of force rise since engagement before K̂_e is trusted
REFERENCE_STIFFNESS = 2000.0  # N/m, the controller's assumed K_e (features are relative to it)


def derivative_lag_gain(dt: float) -> float:
    """1 − exp(−ω·dt): the per-step gain of the features' first-order lags (ω = 50 rad/s)."""
    return 1.0 - math.exp(-DERIVATIVE_FREQUENCY * dt)


# The memory option: a window of the force and y errors at the last ``error_window`` agent
# steps (sampled every ``agent_period`` observations, from the episode's first; 0 before it).
MAX_ERROR_WINDOW = 16
_RING = MAX_ERROR_WINDOW + 1  # the samples kept: the current one and the window behind it


def check_error_window(value: object) -> int:
    """An ``error_window`` (agent steps of memory, 0: none) in [0, ``MAX_ERROR_WINDOW``]."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"error_window must be an integer, got {value!r}")
    if not 0 <= value <= MAX_ERROR_WINDOW:
        raise ValueError(f"error_window must be in [0, {MAX_ERROR_WINDOW}], got {value}")
    return int(value)


def observation_dim(action_dim: int, error_window: int = 0) -> int:
    """The length of the agent's observation (layout ``observation_fields``)."""
    return N_BASE_FEATURES + 2 * error_window + action_dim


def observation_fields(action_dim: int, error_window: int = 0) -> tuple[str, ...]:
    """Names of the agent's observation entries: ``OBS_FIELDS``, then (memory) the force errors
    ``force_error_lag_1..W`` and y errors ``error_y_lag_1..W`` of the last W agent steps (as
    ``force_error`` and ``error_y``), then ``prev_action_0..k-1``."""
    window = tuple(f"force_error_lag_{j}" for j in range(1, error_window + 1)) + tuple(
        f"error_y_lag_{j}" for j in range(1, error_window + 1)
    )
    return OBS_FIELDS + window + tuple(f"prev_action_{i}" for i in range(action_dim))


# One row's state (what ``observe_row`` carries from one observation to the next).
FEATURE_DTYPE = np.dtype(
    [
        ("started", np.bool_),  # the first observation of the episode has been seen
        ("in_contact", np.bool_),  # the controller was in contact mode at the last observation
        ("x_lag", np.float64),  # first-order lag of x (the dirty derivative's)
        ("velocity", np.float64),  # ẋ, dirty derivative
        ("error", np.float64),  # F_d − F at the last observation (0 outside contact mode)
        ("error_lag", np.float64),  # first-order lag of the error
        ("error_rate", np.float64),  # its dirty derivative
        ("integral", np.float64),  # ∫(F_d − F) dt since engagement
        ("t_engage", np.float64),  # t, x and F at engagement
        ("x_engage", np.float64),
        ("force_engage", np.float64),
        ("observed", np.int64),  # observations seen this episode
        ("head", np.int64),  # the window's next slot
        ("window_force", np.float64, (_RING,)),  # F_d − F at each agent step (ring)
        ("window_y", np.float64, (_RING,)),  # y − y_d at each agent step (ring)
    ],
    align=True,
)


def allocate_features(n: int) -> np.ndarray:
    """``n`` fresh rows (all zero: not started, out of contact) of ``FEATURE_DTYPE``."""
    return np.zeros(n, FEATURE_DTYPE)


@njit(cache=True, error_model="numpy", inline="always")
def _slog(value: float, scale: float) -> float:
    """sign(v)·ln(1 + |v|/scale): resolves 0.01 N and 100 N errors alike (multi-scale signals)."""
    return math.copysign(math.log1p(abs(value) / scale), value)


@njit(cache=True, error_model="numpy", inline="always")
def observe_row(
    state: np.ndarray, i: int, obs: np.ndarray, mode: float, dt: float, lag_gain: float,
    stride: int,
) -> bool:  # fmt: skip
    """Advance row ``i`` of ``state`` with one raw observation and the controller's mode; returns
    its ``in_contact`` (what the single env tests at every step, cheaper returned than read).

    ``lag_gain`` is ``derivative_lag_gain(dt)`` (computed once by the caller); ``stride`` the
    agent period: every ``stride``-th observation from the episode's first (the agent's decision
    points) is also kept in the error window.
    """
    s = state[i]
    r = read_observation(obs)
    x, force, fd, t = r.x, r.fx, r.fd, r.t
    if not s.started:
        s.started = True
        s.x_lag = x
    # Dirty derivative v = ω(x − x_lag), x_lag a first-order lag of x: exact on ramps.
    s.x_lag += lag_gain * (x - s.x_lag)
    s.velocity = DERIVATIVE_FREQUENCY * (x - s.x_lag)
    contact = mode == CONTACT
    if contact:
        error = fd - force
        if not s.in_contact:  # engagement: restart the integral and the rate filter
            s.t_engage, s.x_engage, s.force_engage = t, x, force
            s.integral = 0.0
            s.error_lag = error
        s.integral += error * dt
        s.error_lag += lag_gain * (error - s.error_lag)
        s.error_rate = DERIVATIVE_FREQUENCY * (error - s.error_lag)
        s.error = error
    else:
        s.error = 0.0
        s.error_rate = 0.0
        s.integral = 0.0
    s.in_contact = contact
    if s.observed % stride == 0:
        s.window_force[s.head] = s.error
        s.window_y[s.head] = r.y - r.yd
        s.head = (s.head + 1) % _RING
    s.observed += 1
    return contact


@njit(cache=True, error_model="numpy")
def write_features(
    state: np.ndarray, i: int, obs: np.ndarray, prev_action: np.ndarray, assumed_wall: float,
    out: np.ndarray,
) -> None:  # fmt: skip
    """Row ``i``'s normalized observation (layout ``observation_fields``) into ``out`` (float32).

    ``obs`` is the observation last given to ``observe_row``; ``assumed_wall`` the controller's
    x_e (m). The error window's length W follows from ``out``'s (13 + 2W + k). Each entry is
    computed in float64 and rounded once, on its store into ``out``.
    """
    s = state[i]
    r = read_observation(obs)
    x, y, force = r.x, r.y, r.fx
    contact = s.in_contact
    stiffness = 0.0
    if contact:
        rise, depth = force - s.force_engage, x - s.x_engage
        if rise > STIFFNESS_MIN_FORCE and depth > 1e-6:
            stiffness = max(-2.0, min(2.0, math.log10(rise / depth / REFERENCE_STIFFNESS)))
    wall = s.x_engage if contact else assumed_wall
    out[O_FORCE_ERROR] = _slog(s.error, 0.1) / SLOG_NORM
    out[O_FORCE_ERROR_RATE] = _slog(s.error_rate, 1.0) / SLOG_NORM
    out[O_FORCE_ERROR_INTEGRAL] = _slog(s.integral, 0.01) / SLOG_NORM
    out[O_IN_CONTACT] = 1.0 if contact else 0.0
    out[O_FORCE] = force / 50.0
    out[O_PENETRATION] = (x - wall) / 0.05
    out[O_VELOCITY_X] = s.velocity / 0.5
    out[O_ERROR_Y] = (y - r.yd) / 1e-3
    out[O_STIFFNESS] = stiffness
    out[O_PATH_DEPTH] = (r.xd - assumed_wall) / 0.1
    out[O_PATH_VELOCITY] = r.dxd / 0.7
    out[O_FORCE_DES] = r.fd / 50.0
    out[O_TIME_IN_CONTACT] = min(r.t - s.t_engage, 3.0) / 3.0 if contact else 0.0
    window = (out.shape[0] - N_BASE_FEATURES - prev_action.shape[0]) // 2
    for j in range(1, window + 1):  # lag j: j agent steps before the current sample
        slot = (s.head - 1 - j) % _RING
        out[N_BASE_FEATURES + j - 1] = _slog(s.window_force[slot], 0.1) / SLOG_NORM
        out[N_BASE_FEATURES + window + j - 1] = s.window_y[slot] / 1e-3
    for k in range(prev_action.shape[0]):
        out[N_BASE_FEATURES + 2 * window + k] = prev_action[k]
    for k in range(out.shape[0]):
        out[k] = min(max(out[k], -OBS_CLIP), OBS_CLIP)


class ResidualObservationBuilder(KernelEntries):
    """The agent's observation of one episode (layout ``observation_fields``), from raw env
    observations: ``observe_row`` and ``write_features`` on a one-row ``FEATURE_DTYPE`` record.

    ``observe`` is called once per 1 ms observation with the controller's mode; ``features``
    assembles the normalized float32 vector with the previous action.
    """

    def __init__(
        self, dt: float = 0.001, assumed_wall: float = 1.0, agent_period: int = 20,
        error_window: int = 0,
    ) -> None:  # fmt: skip
        self.dt = float(dt)
        self.assumed_wall = float(assumed_wall)
        self.lag_gain = derivative_lag_gain(self.dt)
        self.agent_period = int(agent_period)
        self.error_window = check_error_window(error_window)
        self.state = allocate_features(1)
        # Compiled entries for these argument types: ``observe`` runs at every 1 ms step, and a
        # dispatcher call would type its arguments each time. Hence the dtype and layout checks
        # in ``observe`` and ``features``: an entry takes exactly these types.
        obs = np.zeros(OBS_DIM)
        self._observe = entry_point(
            observe_row, self.state, 0, obs, 0.0, self.dt, self.lag_gain, self.agent_period
        )
        self._write = entry_point(
            write_features, self.state, 0, obs, np.zeros(1, np.float32), self.assumed_wall,
            np.zeros(1, np.float32),
        )  # fmt: skip
        self.reset()

    def reset(self) -> None:
        self.state[:] = 0  # every field: not started, out of contact, filters at 0
        self._obs = np.zeros(OBS_DIM)
        self._in_contact = False

    @property
    def in_contact(self) -> bool:
        """The controller was in contact mode at the last observation."""
        return self._in_contact

    def observe(self, obs: np.ndarray, mode: float) -> None:
        """Advance the builder's state with one raw observation and the controller's mode."""
        if obs.dtype != np.float64 or not obs.flags.c_contiguous:
            obs = np.ascontiguousarray(obs, dtype=np.float64)
        self._in_contact = self._observe(
            self.state, 0, obs, float(mode), self.dt, self.lag_gain, self.agent_period
        )
        self._obs = obs

    def adopt(self, obs: np.ndarray) -> None:
        """A kernel advanced ``state`` itself (``observe_row`` per step): take ``obs``, the raw
        observation it last observed, and the contact flag it left in the record."""
        self._obs = obs
        self._in_contact = bool(self.state["in_contact"][0])

    def features(self, prev_action: np.ndarray) -> np.ndarray:
        """The normalized observation (float32, ``observation_dim(len(prev_action), W)``)."""
        prev = np.ascontiguousarray(prev_action, dtype=np.float32).reshape(-1)
        out = np.empty(observation_dim(prev.shape[0], self.error_window), dtype=np.float32)
        self._write(self.state, 0, self._obs, prev, self.assumed_wall, out)
        return out
