"""forcetrack's command-line jobs: reproduction of the paper, evaluation, residual RL."""

import os

# The batched kernels run on numba's OpenMP layer, whose threads spin while waiting for work. On a
# machine with another busy process that spinning starves them: a 1024-arm batch dropped from
# 2.6 M to 0.08 M env-steps/s here with one core busy, against 1.4 M with passive waiting (and
# ~1.5 M instead of 2.6 M when idle). The jobs favour robustness; set OMP_WAIT_POLICY yourself to
# override (it must be set before the first parallel kernel runs).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
