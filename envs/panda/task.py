"""The Panda's task: press on a table with a desired force while sliding along a line.

``PandaTask`` is configuration a controller may know (not privileged): the home joint
configuration, the surface's normal and nominal height, the desired tool rotation, and the
reference ``reference(t)`` (``envs.task.Reference`` with 3-vectors in the world frame). The
*true* surface (its height ``wall_position``, stiffness, motion) is the env's plant and may differ.

The path (world frame, z up; all segments minimum-jerk, so X_d, Ẋ_d, Ẍ_d are continuous):

| t (s)     | what                                                                        |
|-----------|-----------------------------------------------------------------------------|
| 0 – 0.5   | hold at the start, ``APPROACH_HEIGHT`` (5 cm) above the nominal surface      |
| 0.5 – 2.5 | descend to ``DEPTH`` (3 cm) *below* the nominal surface (as the paper's path |
|           | enters its wall: contact is made even on a surface 2 cm lower than assumed)  |
| 2.5 – 3   | dwell                                                                        |
| 3 – 8     | slide ``SLIDE_LENGTH`` (0.15 m) along +y (peak speed 5.6 cm/s)                |
| 8 – 8.5   | dwell                                                                        |
| 8.5 – 10  | leave upward, back to 5 cm above the nominal surface                         |

The desired force is F_d(t)·n with n = +z (the force the surface exerts on the tool; the tool
presses down): Case 1 F_d = 20 N; Case 2 F_d = 20 + 8·sin 2t N (the paper's Case 2 shape at
the scale a Panda's 87 N·m / 12 N·m joints hold with margin). It is given for all t, as in the
paper; a controller engages force control on contact.

Fields and names are stable (another module's controllers read them); a change is written here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from forcetrack.envs.task import Reference

SQRT_HALF = math.sqrt(0.5)
# Nominal surface: the table's height assumed by the task (the env's default wall_position).
SURFACE_HEIGHT = 0.30  # m
PATH_X = 0.50  # m: the slide's line x = 0.5, along y
PATH_Y_START = -0.075  # m
SLIDE_LENGTH = 0.15  # m
APPROACH_HEIGHT = 0.05  # m above the nominal surface
DEPTH = 0.03  # m below the nominal surface while sliding
# Home: the tool tip at (PATH_X, PATH_Y_START, SURFACE_HEIGHT + APPROACH_HEIGHT), the tool's z
# axis along −z and its x axis at R_des (Franka's "ready" orientation); ≥ 0.75 rad from every
# joint limit along the whole path (solved once by damped least squares with a null-space pull
# to Franka's ready pose; tests/test_panda_env.py checks it against the model).
Q_HOME = (
    -0.0598562197,
    -0.1396628467,
    -0.0856405965,
    -2.1800038012,
    -0.0133560531,
    2.040810196,
    0.6467804427,
)
# The tool's desired rotation (columns: its x, y, z axes in the world): z down.
R_DES = ((SQRT_HALF, -SQRT_HALF, 0.0), (-SQRT_HALF, -SQRT_HALF, 0.0), (0.0, 0.0, -1.0))
NORMAL = (0.0, 0.0, 1.0)
# (t_start, t_end) of the segments; between them the path holds still.
DESCENT = (0.5, 2.5)
SLIDE = (3.0, 8.0)
ASCENT = (8.5, 10.0)
CASE_FORCES = {1: (20.0, 0.0, 2.0), 2: (20.0, 8.0, 2.0)}  # (mean N, amplitude N, ω rad/s)


@njit(cache=True, error_model="numpy", inline="always")
def minimum_jerk(t: float, t0: float, t1: float) -> tuple[float, float, float]:
    """s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ of τ = (t − t0)/(t1 − t0) clamped to [0, 1], and its first two
    time derivatives: a rest-to-rest blend from 0 to 1 with zero velocity and acceleration at
    both ends (Flash & Hogan's minimum-jerk profile)."""
    duration = t1 - t0
    tau = (t - t0) / duration
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / duration
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / duration**2
    return s, ds, dds


# Layout of ``PandaTask.to_array``, the row ``write_panda_reference`` reads.
(K_MEAN, K_AMPLITUDE, K_OMEGA, K_SURFACE, K_X, K_Y0, K_LENGTH, K_APPROACH, K_DEPTH,
 K_NORMAL) = range(10)  # fmt: skip
N_TASK_ROW = K_NORMAL + 3


@njit(cache=True, error_model="numpy")
def write_panda_reference(row: np.ndarray, t: float, out: np.ndarray, start: int) -> None:
    """Write X_d, Ẋ_d, Ẍ_d, F_d·n, Ḟ_d·n (15 floats, the observation's order) of the task row
    ``row`` at ``t`` into ``out[start:]``."""
    top = row[K_SURFACE] + row[K_APPROACH]
    drop = top - (row[K_SURFACE] - row[K_DEPTH])
    down, ddown, dddown = minimum_jerk(t, DESCENT[0], DESCENT[1])
    up, dup, ddup = minimum_jerk(t, ASCENT[0], ASCENT[1])
    slide, dslide, ddslide = minimum_jerk(t, SLIDE[0], SLIDE[1])
    length = row[K_LENGTH]
    out[start], out[start + 1], out[start + 2] = (
        row[K_X],
        row[K_Y0] + length * slide,
        top - drop * (down - up),
    )
    out[start + 3], out[start + 4], out[start + 5] = 0.0, length * dslide, -drop * (ddown - dup)
    out[start + 6], out[start + 7], out[start + 8] = 0.0, length * ddslide, -drop * (dddown - ddup)
    phase = row[K_OMEGA] * t
    magnitude = row[K_MEAN] + row[K_AMPLITUDE] * math.sin(phase)
    rate = row[K_AMPLITUDE] * row[K_OMEGA] * math.cos(phase)
    for i in range(3):
        out[start + 9 + i] = magnitude * row[K_NORMAL + i]
        out[start + 12 + i] = rate * row[K_NORMAL + i]


@dataclass(frozen=True)
class PandaTask:
    """The table task: path and force reference (module docstring), home pose, surface normal.

    ``force_mean``, ``force_amplitude`` (N), ``force_omega`` (rad/s): F_d(t) = mean +
    amplitude·sin(ω t). ``surface_height`` (m): the nominal table height the path is built on.
    """

    force_mean: float = 20.0
    force_amplitude: float = 0.0
    force_omega: float = 2.0
    surface_height: float = SURFACE_HEIGHT
    path_x: float = PATH_X
    path_y_start: float = PATH_Y_START
    slide_length: float = SLIDE_LENGTH
    approach_height: float = APPROACH_HEIGHT
    depth: float = DEPTH
    q_home: tuple[float, ...] = Q_HOME
    R_des: tuple[tuple[float, float, float], ...] = R_DES
    normal: tuple[float, float, float] = NORMAL

    @property
    def start(self) -> np.ndarray:
        """X_d(0): the tool tip at home."""
        z = self.surface_height + self.approach_height
        return np.array([self.path_x, self.path_y_start, z])

    def to_array(self) -> np.ndarray:
        """The task's row for ``write_panda_reference`` (layout ``K_*``)."""
        return np.array(
            [self.force_mean, self.force_amplitude, self.force_omega, self.surface_height,
             self.path_x, self.path_y_start, self.slide_length, self.approach_height,
             self.depth, *self.normal]
        )  # fmt: skip

    def reference(self, t: float) -> Reference:
        """X_d, Ẋ_d, Ẍ_d, F_d·n and its derivative at ``t`` (world 3-vectors)."""
        out = np.empty(15)
        write_panda_reference(self.to_array(), float(t), out, 0)
        return Reference(out[0:3], out[3:6], out[6:9], out[9:12], out[12:15])

    def path_in_surface(self, t: float) -> bool:
        """Whether X_d(t) lies below the nominal surface (the contact window's path test)."""
        return bool(self.reference(t).x[2] < self.surface_height)


def panda_task(case: int = 1) -> PandaTask:
    """Case 1 (F_d = 20 N) or Case 2 (F_d = 20 + 8·sin 2t N) of the Panda's table task."""
    if case not in CASE_FORCES:
        raise ValueError(f"case must be 1 or 2, got {case!r}")
    mean, amplitude, omega = CASE_FORCES[case]
    return PandaTask(force_mean=mean, force_amplitude=amplitude, force_omega=omega)
