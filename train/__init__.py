"""forcetrack's command-line jobs: reproduction of the paper, evaluation, residual RL."""

from forcetrack.envs.openmp import prefer_passive_wait

# The jobs run the batched kernels on numba's OpenMP layer, whose spinning threads a busy machine
# starves (a 1024-arm batch: 2.6 M -> 0.08 M env-steps/s with one core busy, 1.4 M with passive
# waiting, ~1.5 M instead of 2.6 M when idle): the jobs favour robustness. Set OMP_WAIT_POLICY
# yourself to override (before the first parallel kernel runs).
prefer_passive_wait()
