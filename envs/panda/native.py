"""The vector env's rows stepped in one compiled loop that calls MuJoCo's C step directly.

A Python loop over the rows pays, per row, Python's calls into MuJoCo and into the compiled
kernels, which at N = 64 cost more than MuJoCo's step itself. ``step_rows`` instead loops over
the rows in numba and calls ``mj_step2`` / ``mj_step1`` of MuJoCo's shared library through their
C addresses, reading and writing each row's MuJoCo arrays through their addresses (``RowPointers``).
It runs exactly the single env's sequence (``PandaWallEnv.advance``: ``command``, per physics
step the contact then ``mj_step2``, ``mj_step1``, then ``finish``) with the same compiled
functions, so each row's numbers are the single env's, bit for bit (``tests/test_panda_api.py``).

``available()`` is False where the library or its symbols cannot be found (another platform's
file name, say); the vector env then steps its rows from Python.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os
from typing import Any

import numpy as np
from numba import carray, prange, types
from numba.extending import intrinsic

from forcetrack.envs.jit import njit
from forcetrack.envs.openmp import prefer_passive_wait
from forcetrack.envs.panda.model import N_JOINTS
from forcetrack.envs.panda.step import (
    TORQUE_NOT_FINITE,
    StepBuffers,
    command,
    finish,
)
from forcetrack.envs.panda.surface import apply_contact

prefer_passive_wait()  # the parallel kernel's OpenMP threads (envs.openmp)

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
    """Whether MuJoCo's shared library (and so ``step_rows``) can be used here: the library
    and the bindings' ``_address`` of a model and a data."""
    import mujoco

    return _library() is not None and all(
        hasattr(cls, "_address") for cls in (mujoco.MjModel, mujoco.MjData)
    )


@intrinsic
def _as_pointer(typingctx: Any, address: Any) -> Any:
    """An address (uint64) as a float64 pointer, for ``carray``."""
    signature = types.CPointer(types.float64)(address)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return signature, codegen


@functools.lru_cache(maxsize=2)
def kernel(parallel: bool = False) -> Any:
    """``step_rows`` compiled against this process's MuJoCo (not cached on disk: it embeds the
    library's addresses); ``parallel``: the rows spread over numba's threads (each row's
    (model, data) is its own, so MuJoCo runs them concurrently, and no number changes)."""
    library = _library()
    prototype = ctypes.CFUNCTYPE(None, ctypes.c_size_t, ctypes.c_size_t)
    step1 = prototype(ctypes.cast(library.mj_step1, ctypes.c_void_p).value)
    step2 = prototype(ctypes.cast(library.mj_step2, ctypes.c_void_p).value)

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

    @njit(nogil=True, error_model="numpy", parallel=parallel)
    def step_rows(
        pointers: np.ndarray,
        actions: np.ndarray,
        limits: np.ndarray,
        substeps: np.ndarray,
        time: np.ndarray,
        dt: np.ndarray,
        max_speed: np.ndarray,
        wall: np.ndarray,
        contact: np.ndarray,
        noise: np.ndarray,
        task: np.ndarray,
        obs: np.ndarray,
        torque: np.ndarray,
        weights: np.ndarray,
        terms: np.ndarray,
        active: np.ndarray,
        clipped: np.ndarray,
        status: np.ndarray,
    ) -> None:
        """One control step of every ``active`` row (``PandaWallEnv.advance``'s sequence);
        ``clipped``: ``command``'s code, ``status``: ``finish``'s (``TORQUE_NOT_FINITE`` rows
        are left untouched)."""
        for i in prange(pointers.shape[0]):
            if active[i]:
                clipped[i] = _step_row(
                    i, pointers[i], actions, limits, substeps, time, dt, max_speed, wall,
                    contact, noise, task, obs, torque, weights, terms, status,
                )  # fmt: skip

    return step_rows


def row_pointers(physics: Any) -> np.ndarray:
    """One row of the pointer table for a ``PandaPhysics`` (valid until its data is replaced)."""
    data = physics.data
    return np.array(
        [physics.model._address, data._address, data.qpos.ctypes.data, data.qvel.ctypes.data,
         physics.sensordata.ctypes.data, physics.xfrc.ctypes.data, data.ctrl.ctypes.data],
        dtype=np.uint64,
    )  # fmt: skip
