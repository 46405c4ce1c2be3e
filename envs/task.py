"""The task: a desired end-effector path X_d(t) and a desired contact force F_d(t) (paper §5).

Paper §5: X_d(t) = [1.4·sin(0.5t − π/4), 1.4·sin(0.5t + π/4)] m, and
Case 1: F_d = [50, 0] N; Case 2: F_d = [50 + 20·sin 2t, 0] N.

Two task types share one small interface (``reference(t)``):

- ``SinusoidalTask``: sinusoidal path per axis and a sinusoidal force along x. The paper's cases
  are instances (``paper_task(case)``), and the simulator evaluates them inside its numba step
  kernel, so they cost nothing per step.
- ``CallableTask``: any user path and force given as Python callables (slower: one Python call
  per step).

The path enters the wall (x_d ≥ 1 m) at t ≈ 3.16 s and leaves at t ≈ 6.26 s (errata D3).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from forcetrack.envs.checks import check_finite, check_non_negative, check_vector
from forcetrack.envs.jit import njit


class Reference(NamedTuple):
    """The task's reference at one instant: path, its two derivatives, force and its derivative."""

    x: np.ndarray
    dx: np.ndarray
    ddx: np.ndarray
    force: np.ndarray
    dforce: np.ndarray


@runtime_checkable
class Task(Protocol):
    """Anything that gives the reference at time ``t`` (seconds)."""

    def reference(self, t: float) -> Reference: ...


# Layout of SinusoidalTask's parameter vector for the kernels.
T_AMP_X, T_AMP_Y, T_CENTER_X, T_CENTER_Y, T_OMEGA, T_PHASE_X, T_PHASE_Y = 0, 1, 2, 3, 4, 5, 6
T_FORCE_MEAN, T_FORCE_AMP, T_FORCE_OMEGA, T_FORCE_PHASE = 7, 8, 9, 10
N_TASK_PARAMS = 11


@njit(cache=True, error_model="numpy")
def write_sinusoidal_reference(p: np.ndarray, t: float, out: np.ndarray, start: int) -> None:
    """Write [x_d, ẋ_d, ẍ_d, F_d, Ḟ_d] (10 floats) of a sinusoidal task at ``t`` into ``out``."""
    w = p[T_OMEGA]
    sx = math.sin(w * t + p[T_PHASE_X])
    cx = math.cos(w * t + p[T_PHASE_X])
    sy = math.sin(w * t + p[T_PHASE_Y])
    cy = math.cos(w * t + p[T_PHASE_Y])
    ax = p[T_AMP_X]
    ay = p[T_AMP_Y]
    out[start + 0] = p[T_CENTER_X] + ax * sx
    out[start + 1] = p[T_CENTER_Y] + ay * sy
    out[start + 2] = ax * w * cx
    out[start + 3] = ay * w * cy
    out[start + 4] = -ax * w * w * sx
    out[start + 5] = -ay * w * w * sy
    wf = p[T_FORCE_OMEGA]
    phase = wf * t + p[T_FORCE_PHASE]
    out[start + 6] = p[T_FORCE_MEAN] + p[T_FORCE_AMP] * math.sin(phase)
    out[start + 7] = 0.0
    out[start + 8] = p[T_FORCE_AMP] * wf * math.cos(phase)
    out[start + 9] = 0.0


@dataclass(frozen=True)
class SinusoidalTask:
    """X_d,i(t) = center_i + amplitude_i·sin(ω·t + phase_i);  F_d,x = mean + amp·sin(ω_f·t + φ_f).

    The defaults are the paper's Case 1; ``paper_task(2)`` gives Case 2. F_d,y is always 0.
    """

    amplitude: tuple[float, float] = (1.4, 1.4)
    center: tuple[float, float] = (0.0, 0.0)
    omega: float = 0.5
    phase: tuple[float, float] = (-math.pi / 4, math.pi / 4)
    force_mean: float = 50.0
    force_amplitude: float = 0.0
    force_omega: float = 2.0
    force_phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "center", "phase"):
            object.__setattr__(self, name, tuple(check_vector(f"task.{name}", getattr(self, name))))
        object.__setattr__(self, "omega", check_non_negative("task.omega", self.omega))
        object.__setattr__(self, "force_mean", check_finite("task.force_mean", self.force_mean))
        for name in ("force_amplitude", "force_omega", "force_phase"):
            object.__setattr__(self, name, check_finite(f"task.{name}", getattr(self, name)))
        self._check_reference_bounds()

    def _check_reference_bounds(self) -> None:
        """Refuse finite values whose reference overflows (e.g. ``omega=1e300``: ẍ_d = −inf)."""
        amp = np.abs(self.amplitude)
        bounds = {
            "x_des (task.center, task.amplitude)": np.abs(self.center) + amp,
            "dx_des (task.amplitude·task.omega)": amp * self.omega,
            "ddx_des (task.amplitude·task.omega²)": amp * self.omega * self.omega,
            "force_des (task.force_mean, task.force_amplitude)": abs(self.force_mean)
            + abs(self.force_amplitude),
            "dforce_des (task.force_amplitude·task.force_omega)": abs(
                self.force_amplitude * self.force_omega
            ),
        }
        for name, bound in bounds.items():
            if not np.all(np.isfinite(bound)):
                raise ValueError(f"task reference {name} overflows: the values are too large")

    def to_array(self) -> np.ndarray:
        """Parameter vector for ``write_sinusoidal_reference`` (layout: the ``T_*`` constants)."""
        return np.array(
            [
                *self.amplitude,
                *self.center,
                self.omega,
                *self.phase,
                self.force_mean,
                self.force_amplitude,
                self.force_omega,
                self.force_phase,
            ]
        )

    def reference(self, t: float) -> Reference:
        out = np.empty(10)
        write_sinusoidal_reference(self.to_array(), float(t), out, 0)
        return Reference(out[0:2], out[2:4], out[4:6], out[6:8], out[8:10])


@dataclass(frozen=True)
class CallableTask:
    """A task from two callables.

    - ``path(t) -> (x, dx, ddx)``: desired position, velocity and acceleration, each of shape (2,);
    - ``force(t) -> (f, df)``: desired contact force and its time derivative, each of shape (2,).
    """

    path: Callable[[float], tuple[object, object, object]]
    force: Callable[[float], tuple[object, object]]

    def __post_init__(self) -> None:
        for name in ("path", "force"):
            function = getattr(self, name)
            if not callable(function):
                raise ValueError(f"task.{name} must be callable, got {function!r}")
            try:
                inspect.signature(function).bind(0.0)
            except TypeError:
                raise ValueError(
                    f"task.{name} must take one argument, the time t, got {function!r} with "
                    f"signature {inspect.signature(function)}"
                ) from None
            except ValueError:  # no signature (some builtins): checked at the first call
                pass

    def reference(self, t: float) -> Reference:
        x, dx, ddx = _unpack("task.path(t)", self.path(t), ("x", "dx", "ddx"))
        f, df = _unpack("task.force(t)", self.force(t), ("f", "df"))
        return Reference(
            check_vector("task.path x", x),
            check_vector("task.path dx", dx),
            check_vector("task.path ddx", ddx),
            check_vector("task.force f", f),
            check_vector("task.force df", df),
        )


def _unpack(name: str, value: object, parts: tuple[str, ...]) -> tuple:
    """``value`` as a tuple of ``len(parts)`` items, or ``ValueError`` naming the callable."""
    try:
        items = tuple(value)  # type: ignore[arg-type]
    except TypeError:
        items = ()
    if len(items) != len(parts):
        raise ValueError(f"{name} must return ({', '.join(parts)}), got {value!r}")
    return items


PAPER_CASES = (1, 2)


def paper_task(case: int) -> SinusoidalTask:
    """The paper's §5 task: Case 1 (constant 50 N) or Case 2 (50 + 20·sin 2t N)."""
    if not isinstance(case, (int, np.integer)) or isinstance(case, bool) or case not in PAPER_CASES:
        raise ValueError(f"case must be 1 or 2, got {case!r}")
    return SinusoidalTask(force_amplitude=0.0 if case == 1 else 20.0)
