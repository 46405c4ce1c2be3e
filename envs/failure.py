"""The failure monitor: one definition of a failed contact task, per step, for every caller.

``train.metrics`` runs it over a recorded trajectory (``watch_trajectory``); the residual-RL envs
(``policies.residual.env`` through an ``EpisodeMonitor``, the batched
``policies.residual.kernel`` in numba) run it step by step and end the episode on what it
reports, so an episode the agent trains on ends exactly where the evaluation would call the run
failed.

The *contact window* opens at the first step with a true contact force > 0 (t_on) and closes
at the release: the first step after the path x_d has entered the task's wall (x_d ≥
``TASK_WALL``, the wall §5's path is designed for; errata D3) at which it leaves it again. An
arm that touches early, while the path is still outside, is not released by that.

Failures, in the order they are reported:

- ``DIVERGED``: the plant's step failed (a runaway or non-finite state; ``envs.simulation``).
- ``FORCE_LIMIT``: the true force exceeds F_d + a margin. A safety stop for training episodes;
  the evaluation has none (its margin is infinite) and reports the overshoot instead.
- ``LOST_CONTACT``: inside the window, after its first ``ONSET_GRACE`` (impacts may bounce),
  steps with zero contact force add up to more than ``LOST_CONTACT_TOLERANCE``.
- ``TORQUE_SATURATED``: any step's commanded torque was clipped at the limit.

``no_contact`` (the window never opened) is known only when the episode is over; it is a
failure of the evaluation (``train.metrics``) and not an early stop.

A window is a record of per-row arrays (``ContactWindow``; all zeros is a fresh window), so one
call watches one row of a batch. The njit functions read it by field name: any NamedTuple with
these fields works (the residual kernel's ``EpisodeBatch`` carries them among its own).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.envs.jit_cache import KernelEntries, entry_point

LOST_CONTACT_TOLERANCE = 0.010  # s of zero true force (cumulated) inside the contact window
ONSET_GRACE = 0.1  # s after the first contact during which impacts may bounce
TASK_WALL = 1.0  # m: the wall §5's path is designed for (x_d ≥ 1 m while in contact)
NO_FORCE_LIMIT = math.inf  # the evaluation's force margin: no force limit

# What ``failure`` returns; every code but OK is a failure.
OK, DIVERGED, FORCE_LIMIT, LOST_CONTACT, TORQUE_SATURATED = range(5)
FAILURE_NAMES = {
    DIVERGED: "diverged",
    FORCE_LIMIT: "force_limit",
    LOST_CONTACT: "lost_contact",
    TORQUE_SATURATED: "torque_saturated",
}


class ContactWindow(NamedTuple):
    """Per-row state of the monitor (arrays of one entry per row; zeros: a fresh window)."""

    touched: np.ndarray  # bool: the window has opened (a true contact force > 0)
    t_on: np.ndarray  # s: when it opened
    entered: np.ndarray  # bool: the path has entered the task's wall since
    left: np.ndarray  # bool: ... and left it again: the window is closed (the release)
    lost_steps: np.ndarray  # int64: steps inside the window, after the grace, with zero force
    saturated: np.ndarray  # bool: a torque was clipped at the limit


def allocate_windows(n: int) -> ContactWindow:
    """``n`` fresh windows."""
    return ContactWindow(
        touched=np.zeros(n, np.bool_),
        t_on=np.zeros(n),
        entered=np.zeros(n, np.bool_),
        left=np.zeros(n, np.bool_),
        lost_steps=np.zeros(n, np.int64),
        saturated=np.zeros(n, np.bool_),
    )


@njit(cache=True, error_model="numpy")
def watch_contact(
    w: ContactWindow, i: int, t: float, force: float, x_des: float, saturated: bool
) -> None:
    """Row ``i``'s window after one step: at time ``t`` the true contact force ``force``, the
    path's x_d ``x_des``, and whether the torque was clipped."""
    if not w.touched[i] and force > 0.0:
        w.touched[i] = True
        w.t_on[i] = t
    if w.touched[i] and not w.entered[i] and x_des >= TASK_WALL:
        w.entered[i] = True
    if w.entered[i] and not w.left[i] and x_des < TASK_WALL:
        w.left[i] = True
    # The step that closes the window is outside it.
    if w.touched[i] and not w.left[i] and t >= w.t_on[i] + ONSET_GRACE and force == 0.0:
        w.lost_steps[i] += 1
    w.saturated[i] = w.saturated[i] or saturated


@njit(cache=True, error_model="numpy")
def contact_lost(w: ContactWindow, i: int, dt: float) -> bool:
    """Row ``i`` has lost contact: too long without force inside its window."""
    return w.lost_steps[i] * dt > LOST_CONTACT_TOLERANCE


@njit(cache=True, error_model="numpy")
def failure(
    w: ContactWindow, i: int, dt: float, diverged: bool, force: float, force_des: float,
    force_margin: float,
) -> int:  # fmt: skip
    """Row ``i``'s failure after its latest ``watch_contact`` (``OK`` if none): ``diverged`` says
    the plant's step failed; ``force_margin`` (N above F_d) is the force limit."""
    if diverged:
        return DIVERGED
    if force > force_des + force_margin:
        return FORCE_LIMIT
    if contact_lost(w, i, dt):
        return LOST_CONTACT
    if w.saturated[i]:
        return TORQUE_SATURATED
    return OK


@njit(cache=True, error_model="numpy")
def _watch_all(
    w: ContactWindow, t: np.ndarray, force: np.ndarray, x_des: np.ndarray, saturated: np.ndarray
) -> tuple[int, int]:
    k_on = k_rel = -1
    for k in range(t.shape[0]):
        watch_contact(w, 0, t[k], force[k], x_des[k], saturated[k])
        if k_on < 0 and w.touched[0]:
            k_on = k
        if k_rel < 0 and w.left[0]:
            k_rel = k
    return k_on, k_rel


@njit(cache=True, error_model="numpy", inline="always")
def watch_step(
    w: ContactWindow, i: int, t: float, force: float, x_des: float, saturated: bool,
    diverged: bool, force_des: float, dt: float, force_margin: float,
) -> int:  # fmt: skip
    """One step of an episode that ends on failure: ``watch_contact``, then ``failure``."""
    watch_contact(w, i, t, force, x_des, saturated)
    return failure(w, i, dt, diverged, force, force_des, force_margin)


class EpisodeMonitor(KernelEntries):
    """The monitor of one env's episode, stepped from Python (``policies.residual.env``).

    It calls the njit functions' compiled entries (``envs.jit_cache.entry_point``): a dispatcher
    call would type the window's NamedTuple on every 1 ms step.

    :param dt: the step (s), which counts the zero-force steps in seconds
    :param force_margin: the force limit, N above F_d (``NO_FORCE_LIMIT``: none)
    """

    def __init__(self, dt: float, force_margin: float = NO_FORCE_LIMIT) -> None:
        self.dt, self.force_margin = float(dt), float(force_margin)
        self.window = allocate_windows(1)
        example = (0, 0.0, 0.0, 0.0, False, False, 0.0, 0.0, 0.0)  # the argument types
        self._step = entry_point(watch_step, self.window, *example)

    def reset(self) -> None:
        """A fresh window (a new episode)."""
        for field in self.window:
            field[:] = 0

    def step(
        self, t: float, force: float, x_des: float, saturated: bool, diverged: bool,
        force_des: float,
    ) -> int:  # fmt: skip
        """``watch_contact`` then ``failure`` for one step: ``OK`` or the failure's code."""
        return self._step(
            self.window, 0, float(t), float(force), float(x_des), bool(saturated),
            bool(diverged), float(force_des), self.dt, self.force_margin,
        )  # fmt: skip


class TrajectoryWindow(NamedTuple):
    """The monitor's verdict on a whole trajectory (``watch_trajectory``)."""

    t_on: float  # s; nan: never touched
    # s; one step past the end if the path never left the wall, or never entered it after t_on
    # (an early touch that ends the episode: the window then runs to the end)
    t_release: float
    lost_contact_s: float  # zero-force time inside the window, after the grace
    lost_contact: bool
    saturated: bool


def watch_trajectory(
    t: np.ndarray, force: np.ndarray, x_des: np.ndarray, saturated: np.ndarray
) -> TrajectoryWindow:
    """Run the monitor over a recorded episode: one row per step (the state after it)."""
    w = allocate_windows(1)
    k_on, k_rel = _watch_all(
        w, np.ascontiguousarray(t, np.float64), np.ascontiguousarray(force, np.float64),
        np.ascontiguousarray(x_des, np.float64), np.ascontiguousarray(saturated, np.bool_),
    )  # fmt: skip
    dt = float(t[1] - t[0]) if t.size > 1 else 0.001
    verdict = (float(w.lost_steps[0] * dt), bool(contact_lost(w, 0, dt)), bool(w.saturated[0]))
    if k_on < 0:
        return TrajectoryWindow(math.nan, math.nan, *verdict)
    t_release = float(t[k_rel]) if k_rel >= 0 else float(t[-1] + dt)
    return TrajectoryWindow(float(t[k_on]), t_release, *verdict)
