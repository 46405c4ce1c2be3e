"""The vector env's rows stepped in one compiled loop that calls MuJoCo's C step directly.

A Python loop over the rows pays, per row, Python's calls into MuJoCo and into the compiled
kernels, which at N = 64 cost more than MuJoCo's step itself. ``step_rows`` instead loops over
the rows in numba and calls ``mj_step2`` / ``mj_step1`` of MuJoCo's shared library through their
C addresses, reading and writing each row's MuJoCo arrays through their addresses (``RowPointers``).
It runs exactly the single env's sequence (``PandaWallEnv.advance``: ``command``, per physics
step the contact then ``mj_step2``, ``mj_step1``, then ``finish``) with the same compiled
functions, so each row's numbers are the single env's, bit for bit (``tests/test_panda_api.py``).

With ``threads`` > 1 the rows are shared by the calling thread and ``RowWorkers``' threads, each
taking the next unclaimed row (an atomic counter) until none is left: no thread waits for
another to start, so a busy machine costs the batch at most the rows a late thread has claimed.
MuJoCo's step and the kernels run without the GIL, and each row's arithmetic is its own, so the
threads change no number.

``available()`` is False where the library or its symbols cannot be found (another platform's
file name, say); the vector env then steps its rows from Python.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os
import threading
from typing import Any, NamedTuple

import numpy as np
from numba import carray, types
from numba.extending import intrinsic

from forcetrack.envs.jit import njit
from forcetrack.envs.panda.model import N_JOINTS
from forcetrack.envs.panda.step import (
    TORQUE_NOT_FINITE,
    StepBuffers,
    command,
    finish,
)
from forcetrack.envs.panda.surface import apply_contact

# Columns of the pointer table: MuJoCo's model and data, and the arrays a step touches.
P_MODEL, P_DATA, P_QPOS, P_QVEL, P_SENSOR, P_XFRC, P_CTRL = range(7)
N_POINTERS = 7
N_SENSOR = 6


@functools.lru_cache(maxsize=1)
def _library() -> Any:
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    for path in sorted(glob.glob(os.path.join(folder, "libmujoco.so*"))):
        try:
            library = ctypes.CDLL(path)
            library.mj_step1, library.mj_step2  # noqa: B018  (both symbols must be there)
            return library
        except (OSError, AttributeError):
            continue
    return None


def available() -> bool:
    """Whether MuJoCo's shared library (and so ``step_rows``) can be used here: the library,
    the bindings' ``_address`` of a model and a data, and the C library's ``sched_yield``."""
    import mujoco

    return (
        _library() is not None
        and _sched_yield() is not None
        and all(hasattr(cls, "_address") for cls in (mujoco.MjModel, mujoco.MjData))
    )


@intrinsic
def _as_pointer(typingctx: Any, address: Any) -> Any:
    """An address (uint64) as a float64 pointer, for ``carray``."""
    signature = types.CPointer(types.float64)(address)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return signature, codegen


def _atomic_rmw(operation: str, name: str) -> Any:
    """An intrinsic ``name(counter, value)``: LLVM's atomic ``operation`` of ``value`` on
    ``counter[0]`` (an int64 array), returning the old value; sequentially consistent, so what
    a thread wrote before it is seen by the thread that reads the new value."""

    def typer(typingctx: Any, counter: Any, value: Any) -> Any:
        if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
            return None
        signature = types.int64(counter, types.int64)

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            array = context.make_array(sig.args[0])(context, builder, args[0])
            return builder.atomic_rmw(operation, array.data, args[1], "seq_cst")

        return signature, codegen

    typer.__name__ = typer.__qualname__ = name
    return intrinsic(typer)


_fetch_add = _atomic_rmw("add", "_fetch_add")  # counter[0] += value; the old value
_store = _atomic_rmw("xchg", "_store")  # counter[0] = value (the step's resets)


@intrinsic
def _load(typingctx: Any, counter: Any) -> Any:
    """``counter[0]`` (an int64 array) read atomically (acquire): a loop that polls it sees
    another thread's writes, which a plain read the compiler may hoist never would."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    signature = types.int64(counter)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        array = context.make_array(sig.args[0])(context, builder, args[0])
        return builder.load_atomic(array.data, "acquire", 8)

    return signature, codegen


# A worker's polls for the next step's rows before it goes back to sleep (``serve_rows``),
# each after a ``sched_yield``: ~1.3 ms on an idle core (a busy core's other threads lengthen
# it), longer than a policy's forward pass between two steps and far shorter than a learner's
# update, during which it sleeps. Waking a sleeping thread costs 10-40 µs, a tenth of a step
# at N = 64. The yield hands the core to any other runnable thread (the caller's, another
# program's), so polling costs only an otherwise idle core.
SPIN_POLLS = 1_000


@functools.lru_cache(maxsize=1)
def _sched_yield() -> Any:
    """The C library's ``sched_yield`` (POSIX), or None where there is none to be found."""
    try:
        function = ctypes.CDLL(None).sched_yield
    except (OSError, AttributeError, TypeError):
        return None
    return ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(function, ctypes.c_void_p).value)


class Kernels(NamedTuple):
    """The compiled loops over the rows (``kernels``); all take ``step_rows``' arguments."""

    serial: Any  # step_rows: every active row, in order, on the calling thread
    claiming: Any  # claim_rows(claims, done, *step_rows' arguments): rows claimed one by one
    leading: Any  # lead_rows(claims, done, *…): a new step's rows, claimed, then all waited for
    serving: Any  # serve_rows(claims, done, stop, *…): a worker's claims, then its polls


@functools.lru_cache(maxsize=1)
def kernels() -> Kernels:
    """The loops compiled against this process's MuJoCo (not cached on disk: they embed the
    library's addresses). Each row's (model, data) and buffers are its own, so any number of
    threads may step different rows at once, and no number changes."""
    library = _library()
    prototype = ctypes.CFUNCTYPE(None, ctypes.c_size_t, ctypes.c_size_t)
    step1 = prototype(ctypes.cast(library.mj_step1, ctypes.c_void_p).value)
    step2 = prototype(ctypes.cast(library.mj_step2, ctypes.c_void_p).value)
    sched_yield = _sched_yield()

    @njit(nogil=True, error_model="numpy", inline="always")
    def _step_row(
        i, p, actions, limits, substeps, time, dt, max_speed, wall, contact, noise, task, obs,
        torque, weights, terms, status,
    ):  # fmt: skip
        """Row ``i``: ``command``, the physics steps, ``finish``; ``command``'s code."""
        ctrl = carray(_as_pointer(p[P_CTRL]), N_JOINTS)
        code = command(actions[i], limits[i], torque[i], ctrl)
        if code != TORQUE_NOT_FINITE:
            sensordata = carray(_as_pointer(p[P_SENSOR]), N_SENSOR)
            xfrc = carray(_as_pointer(p[P_XFRC]), 6)
            h = dt[i] / substeps[i]
            for k in range(substeps[i]):
                if k > 0:
                    apply_contact(time[i] + k * h, sensordata, wall[i], contact[i], xfrc)
                step2(p[P_MODEL], p[P_DATA])
                step1(p[P_MODEL], p[P_DATA])
            buffers = StepBuffers(
                carray(_as_pointer(p[P_QPOS]), N_JOINTS), carray(_as_pointer(p[P_QVEL]), N_JOINTS),
                sensordata, wall[i], contact[i], xfrc, task[i], obs[i], torque[i], weights[i],
                terms[i],
            )  # fmt: skip
            status[i] = finish(buffers, time[i] + dt[i], noise[i], max_speed[i])
        return code

    @njit(nogil=True, error_model="numpy")
    def step_rows(
        pointers, actions, limits, substeps, time, dt, max_speed, wall, contact, noise, task,
        obs, torque, weights, terms, active, clipped, status,
    ):  # fmt: skip
        """One control step of every ``active`` row (``PandaWallEnv.advance``'s sequence);
        ``clipped``: ``command``'s code, ``status``: ``finish``'s (``TORQUE_NOT_FINITE`` rows
        are left untouched)."""
        for i in range(pointers.shape[0]):
            if active[i]:
                clipped[i] = _step_row(
                    i, pointers[i], actions, limits, substeps, time, dt, max_speed, wall,
                    contact, noise, task, obs, torque, weights, terms, status,
                )  # fmt: skip

    @njit(nogil=True, error_model="numpy")
    def claim_rows(
        claims, done, pointers, actions, limits, substeps, time, dt, max_speed, wall, contact,
        noise, task, obs, torque, weights, terms, active, clipped, status,
    ):  # fmt: skip
        """Step rows one at a time, each the next unclaimed one (``claims[0]``, atomically),
        until none is left; ``done[0]`` counts the rows finished. Threads that run it together
        share the rows without waiting for each other: one that starts late, or not at all,
        leaves its share to the others."""
        n = pointers.shape[0]
        while True:
            i = _fetch_add(claims, 1)
            if i >= n:
                return
            if active[i]:
                clipped[i] = _step_row(
                    i, pointers[i], actions, limits, substeps, time, dt, max_speed, wall,
                    contact, noise, task, obs, torque, weights, terms, status,
                )  # fmt: skip
            _fetch_add(done, 1)

    @njit(nogil=True, error_model="numpy")
    def lead_rows(
        claims, done, pointers, actions, limits, substeps, time, dt, max_speed, wall, contact,
        noise, task, obs, torque, weights, terms, active, clipped, status,
    ):  # fmt: skip
        """Open a step (its arguments already in place) to every thread, ``claim_rows``, then
        wait for the rows other threads claimed to finish (only those: never for a thread
        that has not started). ``done`` is reset before ``claims``: a worker that claims a
        row of this step counts it after the reset."""
        _store(done, 0)
        _store(claims, 0)
        claim_rows(
            claims, done, pointers, actions, limits, substeps, time, dt, max_speed, wall,
            contact, noise, task, obs, torque, weights, terms, active, clipped, status,
        )  # fmt: skip
        while _load(done) < pointers.shape[0]:
            sched_yield()  # the rows left are a worker's: let it run if it shares this core

    @njit(nogil=True, error_model="numpy")
    def serve_rows(
        claims, done, stop, pointers, actions, limits, substeps, time, dt, max_speed, wall,
        contact, noise, task, obs, torque, weights, terms, active, clipped, status,
    ):  # fmt: skip
        """A worker's turn: claim rows whenever a step has some left, and between steps poll
        for the next one, up to ``SPIN_POLLS`` polls without work (or until ``stop[0]``)."""
        n = pointers.shape[0]
        polls = 0
        while polls < SPIN_POLLS and _load(stop) == 0:
            if _load(claims) < n:
                claim_rows(
                    claims, done, pointers, actions, limits, substeps, time, dt, max_speed,
                    wall, contact, noise, task, obs, torque, weights, terms, active, clipped,
                    status,
                )  # fmt: skip
                polls = 0
            else:
                polls += 1
                sched_yield()

    return Kernels(step_rows, claim_rows, lead_rows, serve_rows)


def row_pointers(physics: Any) -> np.ndarray:
    """One row of the pointer table for a ``PandaPhysics`` (valid until its data is replaced)."""
    data = physics.data
    return np.array(
        [physics.model._address, data._address, data.qpos.ctypes.data, data.qvel.ctypes.data,
         physics.sensordata.ctypes.data, physics.xfrc.ctypes.data, data.ctrl.ctypes.data],
        dtype=np.uint64,
    )  # fmt: skip


class RowWorkers:
    """``count`` threads that step rows beside the calling thread, all through ``claim_rows``
    on the same arguments ``args`` (the batch's persistent arrays, refilled before each step).

    ``step`` opens a step and steps rows itself (``lead_rows``): the caller waits only for rows
    a worker has claimed, never for a worker the system has not scheduled yet, which on a
    machine whose other cores are busy is what a fork–join (numba's ``prange``) waits for. A
    worker polls for the next step for ``SPIN_POLLS`` polls after its last row (a policy's
    forward pass comes between two steps), then sleeps until ``step`` wakes it: a worker that
    wakes late finds the rows claimed, or claims rows of the next step, whose arguments are
    then in place, so each row is stepped once per step, by whichever thread.
    """

    def __init__(self, count: int, args: tuple[np.ndarray, ...]) -> None:
        rows = args[0].shape[0]  # the pointer table's
        self.claims = np.full(1, rows, dtype=np.int64)  # no row to claim before a step
        self.done = np.zeros(1, dtype=np.int64)
        self.stop = np.zeros(1, dtype=np.int64)
        self.args = args
        self._go = [threading.Event() for _ in range(count)]
        shared = (self.claims, self.done, self.stop, args)
        self._threads = [
            threading.Thread(target=_serve, args=(go, *shared), daemon=True) for go in self._go
        ]
        for thread in self._threads:
            thread.start()

    def step(self) -> None:
        """One step of every row (the arguments already filled in)."""
        for go in self._go:  # a polling worker finds it set later and polls once more
            go.set()
        kernels().leading(self.claims, self.done, *self.args)

    def close(self) -> None:
        self.stop[0] = 1
        for go in self._go:
            go.set()
        for thread in self._threads:
            thread.join()


def _serve(
    go: threading.Event,
    claims: np.ndarray,
    done: np.ndarray,
    stop: np.ndarray,
    args: tuple[np.ndarray, ...],
) -> None:
    """A worker's loop (``RowWorkers``): sleep until a step, then serve rows until it polls
    ``SPIN_POLLS`` times without work."""
    serve = kernels().serving
    while True:
        go.wait()
        go.clear()
        if stop[0]:
            return
        serve(claims, done, stop, *args)
