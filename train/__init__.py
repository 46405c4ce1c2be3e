"""forcetrack's command-line jobs: reproduction of the paper, evaluation, residual RL."""
