"""Residual-RL training with stable-baselines3: everything between an env and a ``model.zip``.

- ``config``: the run's dataclass config (env, algorithm, hyperparameters) and ``--hp`` parsing;
- ``venvs``: the training and validation VecEnvs; ``sb3_vec_env``: the native-env SB3 adapter;
- ``model``: building an SB3 model and loading one to resume;
- ``callbacks``: validation and checkpoint callbacks; ``run_folder``: a run's files and provenance;
- ``training_curve``: the learning-curve plot; ``gain_box``: the stability check of the gain box;
- ``train_residual``: the ``forcetrack train`` job.

Imports: ``envs``, ``policies`` and the shared job helpers of ``train`` (``jobs``, ``scenarios``,
``splits``, ``metrics``, ``evaluate``); never ``train.study``, the layer above it.
"""
