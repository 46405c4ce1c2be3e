"""PPO's update with the critic's half on a second thread: SB3's numbers, bit for bit.

SB3's ``PPO.train`` runs each minibatch's actor pass (forward, loss, backward) and critic pass one
after the other on one core. With ``MlpPolicy``'s separate networks (``net_arch=[64, 64]`` builds
``mlp_extractor.policy_net`` and ``value_net``) and a features extractor without parameters, the
two passes share no parameter and no tensor that needs a gradient, so they can run at the same
time. ``SplitUpdatePPO.train`` runs the critic's pass on a worker thread while the calling thread
runs the actor's (torch releases the GIL inside its operations), on one torch thread each, then
clips the gradients and steps Adam as SB3 does. Every operation is the one SB3 runs, on the same
values in the same order, so the weights, the optimizer's state and the logged losses are SB3's
bit for bit (``tests/test_ppo_update.py``).

- The backward passes: SB3 differentiates ``policy_loss + ent_coef·entropy_loss +
  vf_coef·value_loss``; its gradient reaching the actor's parameters is that of the first two
  terms and the critic's that of the last, each alone (the sum's backward passes 1 to each term).
- The minibatches: the rollout is turned into tensors once per update and indexed with the
  permutation SB3 draws (``np.random.permutation``, once an epoch): the same values as SB3's
  per-minibatch ``_get_samples`` copies.

Anything else (``torch_threads`` > 1, ``target_kl``, gSDE, other distributions, separate or
custom features extractors, policies that override SB3's passes, modules that draw random numbers
or keep state, another device) runs SB3's own ``train``.
"""

from __future__ import annotations

import queue
import threading
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor, MlpExtractor
from stable_baselines3.common.utils import explained_variance
from torch import nn
from torch.nn import functional


class Rollout(NamedTuple):
    """The rollout buffer's flattened arrays as tensors (what ``_get_samples`` copies)."""

    observations: th.Tensor
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor

    @classmethod
    def of(cls, buffer: RolloutBuffer) -> Rollout:
        assert buffer.full, "the rollout buffer is not full"  # as RolloutBuffer.get
        if not buffer.generator_ready:  # as RolloutBuffer.get: flattened once per rollout
            for name in ("observations", "actions", "values", "log_probs", "advantages", "returns"):
                buffer.__dict__[name] = buffer.swap_and_flatten(buffer.__dict__[name])
            buffer.generator_ready = True
        scalars = (buffer.values, buffer.log_probs, buffer.advantages, buffer.returns)
        return cls(
            th.as_tensor(buffer.observations),
            th.as_tensor(buffer.actions.astype(np.float32, copy=False)),
            *(th.as_tensor(a.flatten()) for a in scalars),
        )

    def minibatch(self, indices: th.Tensor) -> Rollout:
        return Rollout(*(t[indices] for t in self))


# Modules whose forward pass draws no random number and holds no state between calls (exact
# types: a subclass may do either). With another module, the two threads' order would matter.
_PLAIN_MODULES = (
    nn.Linear, nn.Sequential, nn.Flatten, nn.Identity, nn.Tanh, nn.ReLU, nn.ELU, nn.LeakyReLU,
    nn.GELU, nn.SiLU, nn.Sigmoid, nn.Softplus, FlattenExtractor, MlpExtractor,
)  # fmt: skip


def two_networks(policy: ActorCriticPolicy) -> bool:
    """Whether ``policy`` is SB3's actor-critic of two plain MLPs whose parameters are the
    actor's and the critic's alone, none shared, and whose passes are SB3's own methods."""
    cls = type(policy)
    if (
        cls.evaluate_actions is not ActorCriticPolicy.evaluate_actions
        or cls.extract_features is not ActorCriticPolicy.extract_features
        or cls._get_action_dist_from_latent is not ActorCriticPolicy._get_action_dist_from_latent
        or any(type(m) not in _PLAIN_MODULES for m in policy.modules() if m is not policy)
        or not isinstance(getattr(policy, "log_std", None), nn.Parameter)
    ):
        return False
    actor = [
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
        policy.log_std,
    ]
    critic = [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]
    return sorted(map(id, policy.parameters())) == sorted(map(id, actor + critic))


def splittable(model: PPO) -> bool:
    """Whether ``model``'s update can run as two passes (else SB3's ``train`` runs)."""
    policy = model.policy
    return (
        isinstance(policy, ActorCriticPolicy)
        and type(policy.action_dist) is DiagGaussianDistribution
        and isinstance(model.action_space, spaces.Box)
        and type(model.rollout_buffer) is RolloutBuffer
        and model.device.type == "cpu"
        and not model.use_sde
        and model.target_kl is None
        and policy.share_features_extractor
        and th.get_num_threads() == 1
        and two_networks(policy)
    )


class Losses(NamedTuple):
    """One minibatch's logged values."""

    policy: float
    clip_fraction: float
    entropy: float
    approx_kl: np.ndarray


class SplitUpdatePPO(PPO):
    """SB3's ``PPO`` whose update runs the critic's pass beside the actor's (same numbers)."""

    def train(self) -> None:
        if not splittable(self):
            super().train()
            return
        policy = self.policy
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = (
            None if self.clip_range_vf is None
            else self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        )  # fmt: skip
        rollout = Rollout.of(self.rollout_buffer)
        inbox: queue.SimpleQueue[Rollout | None] = queue.SimpleQueue()
        outbox: queue.SimpleQueue[th.Tensor | BaseException] = queue.SimpleQueue()
        # A thread of this update's own (a daemon): nothing outlives the update or waits on it,
        # neither a forked child, an interpreter at exit nor the next update after an interrupt.
        critic = threading.Thread(
            target=self._critic_half, args=(clip_range_vf, inbox, outbox),
            name="forcetrack-critic", daemon=True,
        )  # fmt: skip
        logged: list[Losses] = []
        value_losses: list[th.Tensor] = []
        approx_kl_divs: list[np.ndarray] = []
        try:
            critic.start()
            for _ in range(self.n_epochs):
                approx_kl_divs = []
                indices = th.from_numpy(np.random.permutation(len(rollout.advantages)))
                for start in range(0, len(indices), self.batch_size):
                    batch = rollout.minibatch(indices[start : start + self.batch_size])
                    policy.optimizer.zero_grad()
                    inbox.put(batch)
                    losses, actor_loss = self._actor_pass(batch, clip_range)
                    value_loss = outbox.get()
                    if isinstance(value_loss, BaseException):
                        raise value_loss
                    logged.append(losses)
                    value_losses.append(value_loss)
                    approx_kl_divs.append(losses.approx_kl)
                    th.nn.utils.clip_grad_norm_(policy.parameters(), self.max_grad_norm)
                    policy.optimizer.step()
                self._n_updates += 1
        finally:
            inbox.put(None)  # the update is over (or failed): the critic's thread returns
            if critic.ident is not None:  # started: at most its current pass to wait for
                critic.join()
        loss = actor_loss + self.vf_coef * value_losses[-1]  # SB3's sum, in the same order
        self._record(logged, value_losses, approx_kl_divs, clip_range, clip_range_vf, loss)

    def _critic_half(
        self,
        clip_range_vf: float | None,
        inbox: queue.SimpleQueue[Rollout | None],
        outbox: queue.SimpleQueue[th.Tensor | BaseException],
    ) -> None:
        """The critic's thread for one update: its pass on each minibatch of ``inbox``."""
        while (batch := inbox.get()) is not None:
            try:
                if th.get_num_threads() != 1:  # its own OpenMP setting: not SB3's reduction order
                    raise RuntimeError(f"the critic's thread runs {th.get_num_threads()} threads")
                outbox.put(self._critic_pass(batch, clip_range_vf))
            except BaseException as error:  # the calling thread raises it
                outbox.put(error)

    def _actor_pass(self, batch: Rollout, clip_range: float) -> tuple[Losses, th.Tensor]:
        """SB3's policy loss and entropy term on ``batch``, differentiated (calling thread): the
        logged values and the (detached) loss."""
        policy = self.policy
        features = policy.extract_features(batch.observations)
        distribution = policy._get_action_dist_from_latent(
            policy.mlp_extractor.forward_actor(features)
        )
        log_prob = distribution.log_prob(batch.actions)
        entropy = distribution.entropy()
        advantages = batch.advantages
        if self.normalize_advantage and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        ratio = th.exp(log_prob - batch.old_log_prob)
        policy_loss_1 = advantages * ratio
        policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
        policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
        clip_fraction = th.mean((th.abs(ratio - 1) > clip_range).float()).item()
        entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
        actor_loss = policy_loss + self.ent_coef * entropy_loss
        with th.no_grad():
            log_ratio = log_prob - batch.old_log_prob
            approx_kl = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
        actor_loss.backward()
        losses = Losses(policy_loss.item(), clip_fraction, entropy_loss.item(), approx_kl)
        return losses, actor_loss.detach()

    def _critic_pass(self, batch: Rollout, clip_range_vf: float | None) -> th.Tensor:
        """SB3's value loss on ``batch``, differentiated (worker thread); returns the loss."""
        policy = self.policy
        features = policy.extract_features(batch.observations)
        values = policy.value_net(policy.mlp_extractor.forward_critic(features)).flatten()
        if clip_range_vf is not None:
            values = batch.old_values + th.clamp(
                values - batch.old_values, -clip_range_vf, clip_range_vf
            )
        value_loss = functional.mse_loss(batch.returns, values)
        (self.vf_coef * value_loss).backward()
        return value_loss.detach()

    def _record(self, logged: list[Losses], value_losses: list[th.Tensor],
                approx_kl_divs: list[np.ndarray], clip_range: float,
                clip_range_vf: float | None, loss: th.Tensor) -> None:  # fmt: skip
        """SB3's ``train/…`` entries, from the same values."""
        record = self.logger.record
        buffer = self.rollout_buffer
        record("train/entropy_loss", np.mean([x.entropy for x in logged]))
        record("train/policy_gradient_loss", np.mean([x.policy for x in logged]))
        record("train/value_loss", np.mean([v.item() for v in value_losses]))
        record("train/approx_kl", np.mean(approx_kl_divs))
        record("train/clip_fraction", np.mean([x.clip_fraction for x in logged]))
        record("train/loss", loss.item())
        record(
            "train/explained_variance",
            explained_variance(buffer.values.flatten(), buffer.returns.flatten()),
        )
        record("train/std", th.exp(self.policy.log_std).mean().item())
        record("train/n_updates", self._n_updates, exclude="tensorboard")
        record("train/clip_range", clip_range)
        if clip_range_vf is not None:
            record("train/clip_range_vf", clip_range_vf)


def trainer_class(sb3_class: type[Any]) -> type[Any]:
    """The class ``forcetrack train`` trains ``sb3_class``'s models with."""
    return SplitUpdatePPO if sb3_class is PPO else sb3_class
