"""``Policy``: what the jobs may call on a controller (rollouts, ``evaluate``, ``reproduce``).

Any object with these methods runs through ``train.rollout``, ``forcetrack evaluate --policy
package.module:Class`` and the study; it need not derive from anything here.

- ``predict(observation, state=None, episode_start=None, deterministic=True)`` — SB3's
  signature. ``observation`` is one observation, shape (19,) (``envs.observation``), or a batch
  (n, 19) with one independent controller per row; returns ``(action, state)`` with ``action``
  of shape (2,) or (n, 2) (joint torques, N·m). A row flagged in ``episode_start`` starts a new
  episode. Batched rollouts (``train.rollout.rollout_batch``, evaluate's ``vector`` backend)
  need the batch form; single rollouts (the ``processes`` backend) only the single form.
- ``reset(n_envs=None)`` — forget everything; with ``n_envs``, hold that many rows from now on.
  Called before each episode (single) or batch (``n_envs = n``).
- ``trace()`` — optional: a ``policies.policy.ControllerTrace`` of the last step (mode, command
  X_c, F_d*, θ̂ per row), recorded into the trajectory; without it those columns are NaN.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """A controller the jobs can run (see the module docstring); ``trace`` is optional."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...

    def reset(self, n_envs: int | None = None) -> None: ...
