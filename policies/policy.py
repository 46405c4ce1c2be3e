"""The classical controllers as policy objects with an SB3-compatible ``predict``.

All share the inner loop (adaptive Jacobian + RBFNN + robust term); they differ only in the
outer loop (``ControllerConfig.outer``'s type, ``policies.outer_loop``), so a comparison
isolates it:

- ``ANNPFTICPolicy``: the paper's PID-like impedance outer loop (eq. 18–33).
- ``AFTICPolicy``: Jung, Hsia & Bonitz's adaptive force-tracking impedance (errata D7).
- ``ImpedancePolicy(ControllerConfig(outer=AdmittanceGains()))``: ``annpftic-admittance``, a PI
  force feedback (``policies.outer_admittance``, errata D9).

They satisfy ``policies.protocol.Policy``; ``train.registry`` names them for the jobs.

Usage::

    policy = ANNPFTICPolicy()                 # §5's parameters; its own nominal model
    obs, _ = env.reset(seed=0)
    policy.reset()
    action, _ = policy.predict(obs)

``predict`` accepts one observation (shape (19,)) or a batch (n, 19) with one independent
controller per row; rows flagged in ``episode_start`` (or whose observed time does not advance)
start afresh; a batch of another size, or one observation after a batch, needs ``reset(n)``
first, and observations whose clock runs at another period than the controller's ``dt`` are
refused. It returns ``(action, None)``: the controller's state is kept inside the object,
as in SB3's non-recurrent policies, so ``stable_baselines3.common.evaluation.evaluate_policy``
and VecEnvs work unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from forcetrack.envs.checks import check_bool, check_positive_int, check_real_array
from forcetrack.envs.jit_cache import KernelEntries, entry_point
from forcetrack.envs.observation import OBS_DIM, TIME
from forcetrack.envs.privileged import PRIVILEGED_OBS_DIM
from forcetrack.policies.batch import BatchKernels
from forcetrack.policies.config import ContactLogicConfig, ControllerConfig, EnvironmentEstimation
from forcetrack.policies.controller import controller_step_unpacked
from forcetrack.policies.model import (
    allocate_data,
    build_model,
    forget_rows,
    set_gain_factors,
)
from forcetrack.policies.outer_aftic import AFTICGains
from forcetrack.policies.outer_pid import PIDImpedanceGains
from forcetrack.policies.robust import RobustConfig
from forcetrack.policies.wall_estimator import WallEstimatorConfig


@dataclass
class ControllerTrace:
    """What a controller did at its last step, per row (for logging and figures)."""

    mode: np.ndarray
    command: np.ndarray
    force_des: np.ndarray
    theta: np.ndarray


@njit(cache=True)
def _first_period_mismatch(t: np.ndarray, last: np.ndarray, dt: float) -> int:
    """The first row whose clock advanced by other than ``dt`` (relative 1e-6), else −1.

    A row whose time did not advance (a new episode) or whose last time is NaN (fresh) is not
    checked. In numba: this runs at every batched ``predict``, where numpy's temporaries cost
    ~10 µs, more than a small batch's controller step.
    """
    for i in range(t.shape[0]):
        if t[i] > last[i] and abs(t[i] - last[i] - dt) > 1e-6 * dt:
            return i
    return -1


class ImpedancePolicy(KernelEntries):
    """A batch of independent two-loop impedance controllers sharing one ``ControllerConfig``."""

    def __init__(self, config: ControllerConfig) -> None:
        if not isinstance(config, ControllerConfig):
            raise ValueError(f"config must be a ControllerConfig, got {config!r}")
        self.config = config
        self.model = build_model(config)
        self._model_arrays = tuple(self.model)  # the kernels' fast argument form
        self._allocate(1)

    # ------------------------------------------------------------------ public API
    @property
    def privileged(self) -> bool:
        """PRIVILEGED: it reads the true wall (``envs.privileged``; ``train.rollout`` wraps the
        env for it). Such a policy is a bound, never a deployable controller."""
        return self.config.environment.privileged

    @property
    def observation_dim(self) -> int:
        """The observation it takes: 19, or 22 with the privileged wall."""
        return PRIVILEGED_OBS_DIM if self.privileged else OBS_DIM

    @property
    def n_envs(self) -> int:
        """Number of independent controllers (rows) currently held."""
        return self._n

    def reset(self, n_envs: int | None = None) -> None:
        """Forget everything: every row starts afresh at its next ``predict``."""
        if n_envs is not None:
            self._allocate(check_positive_int("n_envs", n_envs))
        self._forget(slice(None))

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Torques for one observation (19,) or a batch (n, 19); returns ``(action, None)``.

        ``state`` and ``deterministic`` exist for SB3 compatibility: the controller is
        deterministic and keeps its state internally.
        """
        obs = observation
        if not (isinstance(obs, np.ndarray) and obs.dtype == np.float64):  # fast path: as is
            obs = check_real_array("observation", observation)
        dim = self.observation_dim
        if obs.shape[-1:] != (dim,) or obs.ndim > 2:
            raise ValueError(f"observation must have shape ({dim},) or (n, {dim}), got {obs.shape}")
        if not np.isfinite(obs).all():
            raise ValueError("observation must be finite")
        if obs.ndim == 1:
            return self._predict_one(obs, episode_start), None
        n = obs.shape[0]
        starts = _episode_starts(episode_start, n)
        if n != self._n:
            self._resize(n, single=False)
        if starts is not None:
            self._forget(starts)
        self._check_period(obs[:, TIME])
        actions = np.empty((n, 2))
        # Parallel over rows (serial below a few rows); bit-identical to the serial loop.
        self._batch.run(obs, self._model_arrays, self._data_arrays, actions)
        return actions, None

    def _predict_one(self, obs: np.ndarray, episode_start: Any) -> np.ndarray:
        """``predict`` for one observation, with scalar checks (it runs every control step)."""
        if episode_start is not None and _episode_starts(episode_start, 1)[0]:
            self._forget(0)
        if self._n != 1:
            self._resize(1, single=True)
        t, last = float(obs[TIME]), self._last_time[0]
        if t > last and abs(t - last - self.config.dt) > 1e-6 * self.config.dt:
            self._check_period(obs[TIME : TIME + 1])  # raises, with the message
        self._last_time[0] = t
        if not obs.flags.c_contiguous:
            obs = np.ascontiguousarray(obs)
        tau = self._step_one(obs, self._model_arrays, self._data_arrays, 0)
        return np.array(tau)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """``predict(observation)[0]``: the torque alone."""
        return self.predict(observation)[0]

    def trace(self) -> ControllerTrace:
        """Mode (0 free, 1 contact, 2 release), command X_c, F_d* and θ̂ of the last step."""
        s = self.data.state
        return ControllerTrace(
            s["mode"].copy(), s["xc"].copy(), s["force_des"].copy(), s["theta"].copy()
        )

    def set_gain_factors(
        self, factors: np.ndarray, force_offset: np.ndarray | float = 0.0, rows: slice | None = None
    ) -> None:
        """Multiply the outer loop's (B, K, K_p, K_i, K_d) by ``factors`` from now on.

        ``factors``: shape (5,) or (n, 5), all > 0; ``force_offset`` (N) is added to F_d.
        Factors of exactly 1 and an offset of 0 leave the controller bit-identical to the
        configured one. Used by the residual-RL env; the factors survive ``predict`` calls but
        a row's reset restores 1.
        """
        factors = np.asarray(factors, dtype=np.float64)
        if not np.all(np.isfinite(factors)) or np.any(factors <= 0.0):
            raise ValueError("gain factors must be finite and positive")
        offset = np.asarray(force_offset, dtype=np.float64)
        if not np.all(np.isfinite(offset)):
            raise ValueError("force_offset must be finite")
        set_gain_factors(self.data, rows if rows is not None else slice(None), factors, offset)

    def rbf_weights(self, row: int = 0) -> np.ndarray:
        """A copy of Ŵ (n_neurons, 2) for one row."""
        return self.data.rbf_weights[row].copy()

    # ------------------------------------------------------------------ internals
    def _resize(self, n: int, single: bool) -> None:
        """A new number of rows; refused while controllers are running (their state would go)."""
        if self.data.state["initialized"].any():
            got = "one observation" if single else f"a batch of {n}"
            raise ValueError(
                f"predict got {got} but the policy holds {self._n} running controller(s): call "
                f"reset(n_envs={n}) first to start {n} new one(s)"
            )
        self._allocate(n)

    def _check_period(self, t: np.ndarray) -> None:
        """Refuse observations whose clock runs at another period than the controller's dt.

        A controller built for 1 ms and stepped at 4 ms still runs, badly (its filters and
        integrators assume dt): flag it at the second step of an episode. A time that does not
        advance is a new episode (the kernel resets that row) and is not checked.
        """
        dt = self.config.dt
        bad = _first_period_mismatch(np.ascontiguousarray(t), self._last_time, dt)
        if bad >= 0:
            gap = float(t[bad] - self._last_time[bad])
            raise ValueError(
                f"observations are {gap:g} s apart but the controller's dt is {dt:g} s: build "
                "it with ControllerConfig(dt=...) equal to the env's dt"
            )
        self._last_time[:] = t

    def _allocate(self, n: int) -> None:
        self._n = n
        self.data = allocate_data(self.model, n)
        self._data_arrays = tuple(self.data)
        # The compiled entry for one observation: skips numba's per-call typing of the two
        # argument tuples (~0.5 µs of a ~4 µs predict). Its argument types are fixed here, so
        # ``_predict_one`` passes a C-contiguous float64 observation and these tuples only.
        self._step_one = entry_point(
            controller_step_unpacked, np.zeros(OBS_DIM), self._model_arrays, self._data_arrays, 0
        )
        self._batch = BatchKernels(self._model_arrays, self._data_arrays)
        self._last_time = np.full(n, np.nan)  # observed time of each row's last step

    def _forget(self, rows: int | slice | np.ndarray) -> None:
        """Mark rows fresh (reset at their next step) with unit gain factors and no offset."""
        forget_rows(self.data, rows)
        self._last_time[rows] = np.nan


def _episode_starts(episode_start: Any, n: int) -> np.ndarray | None:
    """``episode_start`` as ``n`` bools (``None`` stays ``None``); ``ValueError`` otherwise."""
    if episode_start is None:
        return None
    starts = np.asarray(episode_start)
    if starts.dtype.kind not in "biu":
        raise ValueError(f"episode_start must be bools, got {episode_start!r}")
    starts = starts.astype(bool).reshape(-1)
    if starts.shape != (n,):
        raise ValueError(f"episode_start must have {n} entries, got {starts.shape}")
    return starts


@dataclass(frozen=True)
class ANNPFTICConfig(ControllerConfig):
    """ANNPFTIC with §5's parameters (see ``ControllerConfig`` for the fields)."""

    outer: PIDImpedanceGains = field(default_factory=PIDImpedanceGains)


def _aftic_contact_logic() -> ContactLogicConfig:
    # AFTIC's loop rolls off by itself (its impedance has relative degree 2), so it needs no
    # strong force filter; 400 rad/s was its best in the tuning sweep (docs/errata.md).
    return ContactLogicConfig(force_filter_frequency=400.0)


@dataclass(frozen=True)
class AFTICConfig(ControllerConfig):
    """AFTIC on the same inner loop, with the paper's M and B as its m and b."""

    outer: AFTICGains = field(default_factory=AFTICGains)
    contact: ContactLogicConfig = field(default_factory=_aftic_contact_logic)


class ANNPFTICPolicy(ImpedancePolicy):
    """The paper's controller: PID-like impedance outer loop + adaptive-Jacobian/RBFNN inner loop.

    ``literal=True`` reproduces the paper as printed in the outer loop (F_d stepped at contact,
    outer-loop states starting at zero), with the sign errata fixed.
    """

    def __init__(self, config: ControllerConfig | None = None, *, literal: bool = False) -> None:
        config = ANNPFTICConfig() if config is None else config  # {} is not "the default"
        if not isinstance(config, ControllerConfig):
            raise ValueError(f"config must be a ControllerConfig, got {config!r}")
        if not isinstance(config.outer, PIDImpedanceGains):
            raise ValueError("ANNPFTICPolicy needs config.outer to be PIDImpedanceGains")
        if check_bool("literal", literal):
            from dataclasses import replace

            config = config.replace(contact=replace(config.contact, literal=True))
        super().__init__(config)


class ANNPFTICEstimatorPolicy(ANNPFTICPolicy):
    """``annpftic-ee``: ANNPFTIC whose environment inverse uses an online wall estimate.

    Beyond the paper: see ``policies.config.EnvironmentEstimation``. Everything else (gains,
    inner loop, onset, modes) is ANNPFTIC's; before the estimator is ready (30–50 ms after the
    first contact) it behaves exactly like ANNPFTIC.
    """

    def __init__(
        self,
        config: ControllerConfig | None = None,
        estimation: EnvironmentEstimation | None = None,
    ) -> None:
        config = config or ANNPFTICConfig()
        super().__init__(config.replace(estimation=estimation or EnvironmentEstimation()))


# ``annpftic-retuned``'s gains: the residual box's corner a = (+1, −1, +1, +1, −1) of §5's,
# B×2, K/4, K_p×1.5, K_i×400, K_d/2 (``train.registry``). Also annpftic-robust's at the nominal
# wall, from where its stiffness schedule (R1) moves K_p, K_i, K_d. Defined once, here.
RETUNED_GAINS = PIDImpedanceGains(B=140.0, K=82.5, Kp=12.0, Ki=10.0, Kd=0.25)


def _robust_gains() -> PIDImpedanceGains:
    return RETUNED_GAINS


@dataclass(frozen=True)
class ANNPFTICRobustConfig(ControllerConfig):
    """``annpftic-robust``: ANNPFTIC with the retuned gains and ``RobustConfig`` (see
    ``policies.robust``). Its prior is §5's nominal arm and the nominal wall (2000 N/m at 1 m)."""

    outer: PIDImpedanceGains = field(default_factory=_robust_gains)
    robust: RobustConfig | None = field(default_factory=RobustConfig)


def robust_dynamic_settings() -> RobustConfig:
    """``annpftic-robust-dynamic``'s additions to robust (tuned on ``dynamic-tuning`` and own rows
    only; docs/surfaces.md): the estimator restarts when its wall model stops fitting
    (``change_threshold``, ``change_time``), a moving wall's x_e(t), ẋ_e(t) are observed from the
    force (``motion_*``, ``policies.wall_motion``), a wall found softer is followed at once
    (``change_softer``) and a stiffer one taken at once (``change_surge``)."""
    estimator = WallEstimatorConfig(min_force_spread=10.0, stiffness_bounds=(300.0, 30000.0))
    return RobustConfig(
        estimator=estimator,
        change_threshold=20.0,
        motion_bandwidth=250.0,
        motion_delay=0.3,
        motion_noise_scale=0.15,
        motion_start_force=2.0,
        change_time=0.001,
        change_softer=True,
        change_surge=True,
    )


@dataclass(frozen=True)
class ANNPFTICRobustDynamicConfig(ANNPFTICRobustConfig):
    """``annpftic-robust-dynamic``: ``annpftic-robust`` for surfaces that change under the tool
    (``robust_dynamic_settings``)."""

    robust: RobustConfig | None = field(default_factory=robust_dynamic_settings)


class ANNPFTICRobustPolicy(ANNPFTICPolicy):
    """``annpftic-robust``: force tracking on walls it does not know (``policies.robust``).

    ANNPFTIC's structure and inner loop; the outer loop inverts an online wall estimate with
    bumpless transfer, schedules its gains on K̂_e, protects θ̂ and the estimator from the impact,
    and bounds the approach speed near the expected wall.
    """

    def __init__(self, config: ControllerConfig | None = None) -> None:
        config = config or ANNPFTICRobustConfig()
        if config.robust is None:
            raise ValueError("ANNPFTICRobustPolicy needs config.robust (a RobustConfig)")
        super().__init__(config)


class AFTICPolicy(ImpedancePolicy):
    """The baseline: AFTIC's adaptive impedance outer loop on the same inner loop."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        config = config or AFTICConfig()
        if not isinstance(config.outer, AFTICGains):
            raise ValueError("AFTICPolicy needs config.outer to be AFTICGains")
        super().__init__(config)
