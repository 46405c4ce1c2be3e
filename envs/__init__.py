"""forcetrack's Gymnasium environments.

``import envs`` registers ``TwoLinkWall-v0``; ``gym.make("envs:TwoLinkWall-v0")`` imports this
package by itself, and an installed forcetrack registers it at ``import gymnasium`` too: the
``.pth`` file of the installation loads ``_forcetrack_gymnasium_plugin``, which calls the
``gymnasium.envs`` entry points (``envs.registration.register_envs`` here) when Gymnasium is
first imported. The residual envs are registered by their own package, ``policies.residual``.

Importing this package is cheap, and must stay so, since every ``import gymnasium`` in an
environment where forcetrack is installed imports it: the names below (the env, its
configuration, tasks, wrappers) load their modules, and numba, on first access.

Side effects of ``import envs`` (every package of the project imports it first, and so does
``import gymnasium`` where forcetrack is installed), each on purpose and cheap (~3 ms):

- ``envs.jit_cache.invalidate_stale_caches()`` **deletes numba's cache files** (``*.nbi``,
  ``*.nbc``) under ``envs/`` and ``policies/`` when their sources changed since the caches were
  written (numba would otherwise load kernels compiled from older inlined code), and stamps the
  new digest in ``envs/__pycache__``; nothing happens when the sources are unchanged or the tree
  is read-only;
- nothing is printed: the one-line note that the kernels compile (first run only) comes with
  the first kernel, not the import;
- ``TwoLinkWall-v0`` is registered with Gymnasium (idempotent).

``OMP_WAIT_POLICY=PASSIVE`` (unless set) comes with the modules that define parallel kernels
(``envs.openmp``), not with this import, so ``import gymnasium`` leaves other programs' threading
alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from envs.jit_cache import invalidate_stale_caches
from envs.lazy import lazy_attributes
from envs.registration import MAX_EPISODE_STEPS, register_envs

# Numba loads a kernel's cache at its first call, not at import: this runs before any of that.
invalidate_stale_caches()
register_envs()

# Public name -> the module that defines it (loaded on first access, PEP 562).
_LAZY = {
    "ArmParams": "envs.config",
    "PlantParams": "envs.config",
    "RandomizationConfig": "envs.config",
    "RewardWeights": "envs.config",
    "WallParams": "envs.config",
    "OBS_DIM": "envs.observation",
    "Observation": "envs.observation",
    "unpack_obs": "envs.observation",
    "CallableTask": "envs.task",
    "Reference": "envs.task",
    "SinusoidalTask": "envs.task",
    "Task": "envs.task",
    "paper_task": "envs.task",
    "TwoLinkWallEnv": "envs.two_link_wall",
    "episode_steps": "envs.episode",
    "Float32Observation": "envs.wrappers",
}

if TYPE_CHECKING:
    from envs.config import ArmParams, PlantParams, RandomizationConfig, RewardWeights, WallParams
    from envs.episode import episode_steps
    from envs.observation import OBS_DIM, Observation, unpack_obs
    from envs.task import CallableTask, Reference, SinusoidalTask, Task, paper_task
    from envs.two_link_wall import TwoLinkWallEnv
    from envs.wrappers import Float32Observation


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())


__all__ = [
    "MAX_EPISODE_STEPS",
    "OBS_DIM",
    "ArmParams",
    "CallableTask",
    "Float32Observation",
    "Observation",
    "PlantParams",
    "RandomizationConfig",
    "Reference",
    "RewardWeights",
    "SinusoidalTask",
    "Task",
    "TwoLinkWallEnv",
    "WallParams",
    "episode_steps",
    "paper_task",
    "register_envs",
    "unpack_obs",
]
