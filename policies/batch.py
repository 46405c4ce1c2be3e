"""A batch of independent controllers in parallel: ``controller_step`` per row under ``prange``.

Rows share nothing but the read-only model (configuration, RBF centres), so they can run on all
cores with no synchronization, and each row computes exactly what ``controller_step`` computes
alone: the results are bit-identical to the serial ``controller_step_batch``
(``tests/test_vector.py``). Numba uses as many threads as there are cores unless
``NUMBA_NUM_THREADS`` says otherwise.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from forcetrack.envs.jit import njit
from forcetrack.envs.jit_cache import KernelEntries
from forcetrack.envs.observation import OBS_DIM
from forcetrack.envs.openmp import prefer_passive_wait
from forcetrack.policies.controller import controller_step, controller_step_batch
from forcetrack.policies.model import ControllerData, ControllerModel

# Its parallel kernels start numba's OpenMP pool: passive waiting first (envs.openmp).
prefer_passive_wait()

# Below this many rows the thread pool's wake-up costs more than it saves (a controller step is
# ~0.5 µs; waking the pool ~2 µs on an idle machine, up to a scheduler time slice on a busy one),
# so small batches stay serial.
PARALLEL_MIN_ROWS = 16


@njit(parallel=True, cache=True, error_model="numpy")
def controller_step_parallel(
    obs: np.ndarray, model: tuple, data: tuple, actions: np.ndarray
) -> None:
    """``controller_step`` for every row of a batch, rows spread over the cores; ``model`` and
    ``data`` may be plain tuples of their arrays (``controller.controller_step_unpacked``)."""
    m, d = ControllerModel(*model), ControllerData(*data)
    for i in prange(obs.shape[0]):
        tau1, tau2 = controller_step(obs[i], m, d, i)
        actions[i, 0] = tau1
        actions[i, 1] = tau2


class BatchKernels(KernelEntries):
    """The two batch kernels' compiled entries for one policy's argument tuples.

    Calling a numba dispatcher types every argument on each call; for the policy's two tuples
    of arrays that is a few µs, as much as a small batch's whole step. The entries are compiled
    (or loaded) once for the argument types of ``model``/``data`` and a C-contiguous float64
    batch; ``run`` picks the serial kernel below ``PARALLEL_MIN_ROWS`` rows, the parallel one above
    (the same results).
    """

    def __init__(self, model: tuple, data: tuple) -> None:
        from forcetrack.envs.jit_cache import entry_point

        obs, actions = np.zeros((1, OBS_DIM)), np.zeros((1, 2))
        self.serial = entry_point(controller_step_batch, obs, model, data, actions)
        self.parallel = entry_point(controller_step_parallel, obs, model, data, actions)

    def run(self, obs: np.ndarray, model: tuple, data: tuple, actions: np.ndarray) -> None:
        kernel = self.parallel if obs.shape[0] >= PARALLEL_MIN_ROWS else self.serial
        kernel(np.ascontiguousarray(obs), model, data, actions)
