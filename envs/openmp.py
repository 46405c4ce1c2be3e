"""numba's OpenMP threads wait passively unless the user chose otherwise (one home for it).

numba's OpenMP threads spin while they wait for work (GNU libgomp's default): beside other busy
jobs on a shared machine that starved the native vector env below Gymnasium's sync one (N = 16:
2k against 25k env-steps/s). Passive waiting costs ~35 % on an idle machine and holds under load
(``bench/bench_make_vec_threads.py``). libgomp reads ``OMP_WAIT_POLICY`` once, when numba first
starts its pool at the first parallel kernel call; numba's libgomp is not torch's, so importing
torch first does not matter. A value the user set wins.

Every module that defines a ``parallel=True`` kernel calls ``prefer_passive_wait`` at import,
and ``train`` does (its jobs run those kernels), so the setting comes with the code that needs
it. ``import forcetrack.envs`` does not set it: registering the envs must not change the
threading of a program that never runs a forcetrack kernel.
"""

from __future__ import annotations

import os

WAIT_POLICY = "PASSIVE"


def prefer_passive_wait() -> str:
    """Set ``OMP_WAIT_POLICY=PASSIVE`` unless it is set; return the value in force."""
    return os.environ.setdefault("OMP_WAIT_POLICY", WAIT_POLICY)
