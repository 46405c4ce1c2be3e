"""forcetrack's Gymnasium environments.

``import forcetrack.envs`` (or ``gym.register_envs(forcetrack.envs)``) registers
``forcetrack/TwoLinkWall-v0``; ``gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")`` imports
this package by itself. ``import gymnasium`` imports nothing of forcetrack. The residual envs are
registered by their own package, ``forcetrack.policies.residual``.

Importing this package is cheap: the names below (the env, its configuration, tasks, wrappers)
load their modules, and numba, on first access. Its side effects, each on purpose (~3 ms):

- ``jit_cache.invalidate_stale_caches()`` **deletes numba's cache files** (``*.nbi``, ``*.nbc``)
  of ``forcetrack.envs`` and ``forcetrack.policies`` in their cache folder
  (``jit_cache.cache_folder()``, in the user cache folder, never site-packages) when their
  sources changed since the caches were written (numba would otherwise load kernels compiled
  from older inlined code), and stamps the new digest; nothing happens when the sources are
  unchanged or the cache folder is not writable;
- nothing is printed: the one-line note that the kernels compile (first run only) comes with
  the first kernel, not the import;
- ``forcetrack/TwoLinkWall-v0`` is registered with Gymnasium (idempotent).

``OMP_WAIT_POLICY=PASSIVE`` (unless set) comes with the modules that define parallel kernels
(``envs.openmp``), not with this import.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from forcetrack.envs.jit_cache import invalidate_stale_caches
from forcetrack.envs.lazy import lazy_attributes
from forcetrack.envs.registration import MAX_EPISODE_STEPS, register_envs

# Numba loads a kernel's cache at its first call, not at import: this runs before any of that.
invalidate_stale_caches()
register_envs()

# Public name -> the module that defines it (loaded on first access, PEP 562).
_LAZY = {
    "ArmParams": "forcetrack.envs.config",
    "PlantParams": "forcetrack.envs.config",
    "RandomizationConfig": "forcetrack.envs.config",
    "RewardWeights": "forcetrack.envs.config",
    "WallParams": "forcetrack.envs.config",
    "OBS_DIM": "forcetrack.envs.observation",
    "Observation": "forcetrack.envs.observation",
    "unpack_obs": "forcetrack.envs.observation",
    "CallableTask": "forcetrack.envs.task",
    "Reference": "forcetrack.envs.task",
    "SinusoidalTask": "forcetrack.envs.task",
    "Task": "forcetrack.envs.task",
    "paper_task": "forcetrack.envs.task",
    "TwoLinkWallEnv": "forcetrack.envs.two_link_wall",
    "episode_steps": "forcetrack.envs.episode",
    "Float32Observation": "forcetrack.envs.wrappers",
}

if TYPE_CHECKING:
    from forcetrack.envs.config import (
        ArmParams,
        PlantParams,
        RandomizationConfig,
        RewardWeights,
        WallParams,
    )
    from forcetrack.envs.episode import episode_steps
    from forcetrack.envs.observation import OBS_DIM, Observation, unpack_obs
    from forcetrack.envs.task import CallableTask, Reference, SinusoidalTask, Task, paper_task
    from forcetrack.envs.two_link_wall import TwoLinkWallEnv
    from forcetrack.envs.wrappers import Float32Observation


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
