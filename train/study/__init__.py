"""The residual-RL study: many runs and their report, on top of ``train.rl``.

- ``sweep``: ``forcetrack sweep seeds|baseline``, the study's runs as Ray Tune trials;
- ``tune_baseline``: the tuned-gain baseline ``annpftic-tuned`` (Optuna through Ray Tune);
- ``report``: the held-out test set scored once, statistics over seeds, the release
  (``python -m forcetrack.train.study``).

Imports: everything below it (``envs``, ``policies``, ``train``, ``train.rl``); nothing imports
this package but the CLI.
"""
