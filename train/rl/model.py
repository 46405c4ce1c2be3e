"""The residual agent's SB3 model, built so that training starts exactly at a = 0.

``build_model`` makes the model of a run from its algorithm's entry in the table
(``policies.residual.algorithms.ALGORITHMS``: class, keyword arguments from the hyperparameters)
; ``zero_init_actor_mean`` zeroes the actor's mean layer, so the initial policy's mean action is
a = 0 for every observation: the controller the agent is a residual on (plain ANNPFTIC or
annpftic-tuned), while the hidden layers keep their random initialization and still learn.
``load_for_resume`` loads a checkpoint without unpickling anything (``policies.residual.saved``).
"""

from __future__ import annotations

import operator
from pathlib import Path
from typing import Any

from forcetrack.policies.residual.algorithms import RLAlgorithm, algorithm
from forcetrack.policies.residual.saved import load_model, load_replay_buffer, restore_normalization
from forcetrack.train.rl.config import RunConfig
from forcetrack.train.rl.run_folder import replay_buffer_for, vecnormalize_for


def zero_init_actor_mean(model: Any, entry: RLAlgorithm, log_std_init: float) -> None:
    """Make the initial policy's mean action exactly 0 (= the base controller) everywhere.

    Zero weights and bias in the last (mean) layer; the hidden layers keep their random init so
    gradients still flow into them (∂μ/∂W_last = hidden activations ≠ 0).
    """
    import torch

    with torch.no_grad():
        mean = operator.attrgetter(entry.mean_layer)(model.policy)
        mean.weight.zero_()
        mean.bias.zero_()
        if entry.log_std_layer is not None:
            log_std = operator.attrgetter(entry.log_std_layer)(model.policy)
            if isinstance(log_std, torch.nn.Linear):  # state-dependent log σ: start at σ_0
                log_std.weight.zero_()
                log_std.bias.fill_(log_std_init)


def log_nowhere_else(model: Any, run: RunConfig) -> None:
    """Without TensorBoard, give the model a logger with no outputs. SB3's own logger
    (``configure_logger`` at ``learn``) would make an empty ``$TMPDIR/SB3-<time>`` folder for
    every run even though it writes nothing there: a file of ours outside the run's folder.
    With TensorBoard SB3 logs into ``<out>/tb`` (``tensorboard_log``), inside the run's folder."""
    if not run.tensorboard:
        from stable_baselines3.common.logger import Logger

        model.set_logger(Logger(folder=None, output_formats=[]))


def build_model(run: RunConfig, hp: Any, venv: Any) -> Any:
    """The run's fresh model (its algorithm's class and keyword arguments), actor mean at 0."""
    from forcetrack.train.rl.ppo_update import trainer_class  # torch and SB3: only to train

    entry = algorithm(run.algo)
    tb = str(Path(run.out) / "tb") if run.tensorboard else None
    model = trainer_class(entry.sb3())(
        entry.policy, venv, **entry.model_kwargs(hp),
        tensorboard_log=tb, seed=run.seed, device="cpu", verbose=0,
    )  # fmt: skip
    zero_init_actor_mean(model, entry, hp.log_std_init)
    log_nowhere_else(model, run)
    return model


def load_for_resume(run: RunConfig, hp: Any, checkpoint: Path, venv: Any) -> tuple[Any, Any]:
    """(model, VecNormalize) of ``checkpoint`` on the training envs ``venv`` (its VecNormalize
    wrapper, whose statistics are replaced by the checkpoint's), a replay buffer included."""
    from forcetrack.train.rl.ppo_update import trainer_class

    entry = algorithm(run.algo)
    stats = restore_normalization(vecnormalize_for(checkpoint), venv.venv, training=True)
    model = load_model(
        checkpoint, entry, hyperparameters=hp, env=stats, model_class=trainer_class(entry.sb3())
    )
    if run.tensorboard:
        model.tensorboard_log = str(Path(run.out) / "tb")
    log_nowhere_else(model, run)
    buffer = replay_buffer_for(checkpoint)
    if not entry.on_policy and buffer is not None:
        load_replay_buffer(model.replay_buffer, buffer)
    return model, stats
