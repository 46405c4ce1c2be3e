"""The residual agent's SB3 model, built so that training starts exactly at a = 0.

``build_model`` makes the PPO or SAC model of a run from its hyperparameters
(``train.rl.config``); ``zero_init_actor_mean`` zeroes the actor's mean layer, so the
initial policy's mean action is a = 0 for every observation: the controller the agent is a
residual on (plain ANNPFTIC or annpftic-tuned), while the hidden layers keep their random
initialization and still learn.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from train.rl.config import PPOConfig, RunConfig, SACConfig
from train.rl.run_folder import vecnormalize_for


def zero_init_actor_mean(model: Any, algo: str, log_std_init: float) -> None:
    """Make the initial policy's mean action exactly 0 (= plain ANNPFTIC) for every observation.

    Zero weights and bias in the last (mean) layer; the hidden layers keep their random init so
    gradients still flow into them (∂μ/∂W_last = hidden activations ≠ 0).
    """
    import torch

    with torch.no_grad():
        if algo == "ppo":
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
        else:
            model.actor.mu.weight.zero_()
            model.actor.mu.bias.zero_()
            log_std = model.actor.log_std
            if isinstance(log_std, torch.nn.Linear):  # state-dependent log σ: start at σ_0
                log_std.weight.zero_()
                log_std.bias.fill_(log_std_init)


def _linear(initial: float) -> Any:
    def schedule(progress_remaining: float) -> float:
        return initial * progress_remaining

    return schedule


def build_model(run: RunConfig, hp: PPOConfig | SACConfig, venv: Any) -> Any:
    from stable_baselines3 import PPO, SAC

    tb = str(Path(run.out) / "tb") if run.tensorboard else None
    if isinstance(hp, PPOConfig):
        model = PPO(
            "MlpPolicy",
            venv,
            n_steps=hp.n_steps,
            batch_size=hp.batch_size,
            n_epochs=hp.n_epochs,
            learning_rate=_linear(hp.learning_rate) if hp.linear_lr else hp.learning_rate,
            gamma=hp.gamma,
            gae_lambda=hp.gae_lambda,
            clip_range=hp.clip_range,
            ent_coef=hp.ent_coef,
            vf_coef=hp.vf_coef,
            max_grad_norm=hp.max_grad_norm,
            policy_kwargs={"log_std_init": hp.log_std_init, "net_arch": list(hp.net_arch)},
            tensorboard_log=tb,
            seed=run.seed,
            device="cpu",
            verbose=0,
        )
    else:
        model = SAC(
            "MlpPolicy",
            venv,
            learning_rate=hp.learning_rate,
            buffer_size=hp.buffer_size,
            batch_size=hp.batch_size,
            learning_starts=hp.learning_starts,
            gamma=hp.gamma,
            tau=hp.tau,
            train_freq=hp.train_freq,
            gradient_steps=hp.gradient_steps,
            ent_coef=hp.ent_coef,
            policy_kwargs={"net_arch": list(hp.net_arch)},
            tensorboard_log=tb,
            seed=run.seed,
            device="cpu",
            verbose=0,
        )
    zero_init_actor_mean(model, run.algo, hp.log_std_init)
    return model


def load_for_resume(run: RunConfig, checkpoint: Path, venv: Any) -> tuple[Any, Any]:
    """(model, VecNormalize) of ``checkpoint`` on the training envs ``venv`` (its VecNormalize
    wrapper, whose statistics are replaced by the checkpoint's), SAC's replay buffer included."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecNormalize

    stats = VecNormalize.load(str(vecnormalize_for(checkpoint)), venv.venv)
    stats.training = True
    cls = PPO if run.algo == "ppo" else SAC
    model = cls.load(str(checkpoint), env=stats, device="cpu")
    if run.tensorboard:
        model.tensorboard_log = str(Path(run.out) / "tb")
    if run.algo == "sac":
        # CheckpointCallback's names: sac_<n>_steps.zip and sac_replay_buffer_<n>_steps.pkl.
        name = checkpoint.stem.replace("sac_", "sac_replay_buffer_", 1)
        buffer = checkpoint.with_name(f"{name}.pkl")
        if buffer.is_file():
            model.load_replay_buffer(str(buffer))
    return model, stats
