"""The Panda's classical controllers as policy objects (``predict``/``reset`` as the two-link's).

- ``PandaImpedancePolicy(config)``: any ``PandaControllerConfig``; the outer loop is the type of
  ``config.normal.outer`` (PID-like impedance: ANNPFTIC; AFTIC's gains: AFTIC), and
  ``config.normal.robust`` switches ``annpftic-robust``'s components on.
- ``panda_controller_config(kind, task, ...)``: the configuration of ``annpftic``, ``aftic`` or
  ``annpftic-robust`` for a ``PandaTask``, with the gains of ``docs/panda-controllers.md``.

``predict`` takes one observation (39,) or a batch (n, 39) and returns 7 torques per row; rows
flagged in ``episode_start`` (or whose clock does not advance) start afresh.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from forcetrack.envs.checks import check_positive_int, check_real_array
from forcetrack.envs.panda.observation import OBS_DIM
from forcetrack.policies.config import ContactLogicConfig, ControllerConfig, EnvironmentModel
from forcetrack.policies.model import forget_rows
from forcetrack.policies.outer_aftic import AFTICGains
from forcetrack.policies.outer_pid import PIDImpedanceGains
from forcetrack.policies.panda.config import PandaControllerConfig, PandaGeometry
from forcetrack.policies.panda.controller import panda_step, panda_step_batch
from forcetrack.policies.panda.kinematics import N_JOINTS
from forcetrack.policies.panda.model import allocate_panda_data, build_panda_model
from forcetrack.policies.policy import RETUNED_GAINS, ControllerTrace, robust_dynamic_settings
from forcetrack.policies.robust import RobustConfig

KINDS = ("annpftic", "aftic", "annpftic-robust", "annpftic-robust-dynamic")
# The outer loops' gains on the Panda (*ours*, docs/panda-controllers.md): the impedance in
# metres per newton along the normal.
PANDA_PID_GAINS = PIDImpedanceGains(M=1.0, B=70.0, K=330.0, Kp=8.0, Ki=0.025, Kd=0.5)
PANDA_AFTIC_GAINS = AFTICGains(m=1.0, b=70.0, eta=0.02)
# The surface the controllers assume (the task's nominal table; K_e and B_e nominal).
ASSUMED_STIFFNESS = 2000.0
ASSUMED_DAMPING = 5.0


def panda_controller_config(
    kind: str, geometry: PandaGeometry, surface_height: float, **normal_changes: Any
) -> PandaControllerConfig:
    """``annpftic``, ``aftic`` or ``annpftic-robust`` for a task: ``geometry`` from the task,
    ``surface_height`` the table's assumed z (m)."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    depth = -float(np.dot(geometry.normal, (0.0, 0.0, surface_height)))
    environment = EnvironmentModel(
        stiffness=ASSUMED_STIFFNESS, damping=ASSUMED_DAMPING, position=depth
    )
    normal = ControllerConfig(outer=PANDA_PID_GAINS, environment=environment)
    if kind == "aftic":
        normal = normal.replace(
            outer=PANDA_AFTIC_GAINS, contact=ContactLogicConfig(force_filter_frequency=400.0)
        )
    elif kind == "annpftic-robust":
        normal = normal.replace(outer=RETUNED_GAINS, robust=RobustConfig())
    elif kind == "annpftic-robust-dynamic":
        normal = normal.replace(outer=RETUNED_GAINS, robust=robust_dynamic_settings())
    if normal_changes:
        normal = normal.replace(**normal_changes)
    return PandaControllerConfig(normal=normal, geometry=geometry)


class PandaImpedancePolicy:
    """A batch of independent n-joint impedance controllers sharing one configuration."""

    privileged = False
    observation_dim = OBS_DIM

    def __init__(self, config: PandaControllerConfig) -> None:
        if not isinstance(config, PandaControllerConfig):
            raise ValueError(f"config must be a PandaControllerConfig, got {config!r}")
        self.config = config
        self.model = build_panda_model(config)
        self._allocate(1)

    @property
    def n_envs(self) -> int:
        return self._n

    def reset(self, n_envs: int | None = None) -> None:
        """Forget everything: every row starts afresh at its next ``predict``."""
        if n_envs is not None:
            self._allocate(check_positive_int("n_envs", n_envs))
        forget_rows(self.data.normal, slice(None))

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Torques for one observation (39,) or a batch (n, 39); returns ``(action, None)``."""
        obs = observation
        if not (isinstance(obs, np.ndarray) and obs.dtype == np.float64):
            obs = check_real_array("observation", observation)
        if obs.shape[-1:] != (OBS_DIM,) or obs.ndim > 2:
            raise ValueError(
                f"observation must have shape ({OBS_DIM},) or (n, {OBS_DIM}), got {obs.shape}"
            )
        if not np.isfinite(obs).all():
            raise ValueError("observation must be finite")
        if obs.ndim == 1:
            if self._n != 1:
                self._allocate(1)
            if episode_start is not None and np.asarray(episode_start).reshape(-1)[0]:
                forget_rows(self.data.normal, 0)
            return panda_step(np.ascontiguousarray(obs), self.model, self.data, 0), None
        n = obs.shape[0]
        if n != self._n:
            self._allocate(n)
        if episode_start is not None:
            forget_rows(self.data.normal, np.asarray(episode_start, dtype=bool).reshape(n))
        actions = np.empty((n, N_JOINTS))
        panda_step_batch(np.ascontiguousarray(obs), self.model, self.data, actions)
        return actions, None

    def trace(self) -> ControllerTrace:
        """Per row, of the last step: the mode (0 free, 1 contact, 2 release), the command X_c
        (world, m), F_d* and θ̂ (the kinematic parameters), as the two-link policies'."""
        normal, state = self.data.normal.state, self.data.state
        return ControllerTrace(
            normal["mode"].copy(), state["xc"].copy(), normal["force_des"].copy(),
            state["theta"].copy(),
        )  # fmt: skip

    def _allocate(self, n: int) -> None:
        self._n = n
        self.data = allocate_panda_data(self.model, n)
