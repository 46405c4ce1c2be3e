"""forcetrack's Gymnasium environments.

``import envs`` registers ``TwoLinkWall-v0``; ``gym.make("envs:TwoLinkWall-v0")`` imports this
package by itself.
"""

from gymnasium.envs.registration import register, registry

from envs.config import ArmParams, PlantParams, RandomizationConfig, RewardWeights, WallParams
from envs.episode import episode_steps
from envs.jit_cache import announce_compilation, invalidate_stale_caches
from envs.observation import OBS_DIM, Observation, unpack_obs
from envs.task import CallableTask, Reference, SinusoidalTask, Task, paper_task
from envs.two_link_wall import TwoLinkWallEnv
from envs.wrappers import Float32Observation

# Numba loads a kernel's cache at its first call, not at import: this runs before any of that.
invalidate_stale_caches()
announce_compilation()  # the first run compiles the kernels for ~10 s: say so rather than hang

MAX_EPISODE_STEPS = episode_steps()  # 10 s at the default dt of 1 ms

if "TwoLinkWall-v0" not in registry:
    register(
        id="TwoLinkWall-v0",
        entry_point="envs.two_link_wall:TwoLinkWallEnv",
        vector_entry_point="envs.vector:TwoLinkWallVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )

__all__ = [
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
    "unpack_obs",
]

if "TwoLinkWallResidual-v0" not in registry:
    # Residual RL of ANNPFTIC's outer-loop gains. The env composes this package's plant with the
    # controller of ``policies``, the layer above, so it lives there; entry points are strings,
    # imported only by ``gym.make``. It truncates itself at 10 s, so no TimeLimit is needed.
    register(
        id="TwoLinkWallResidual-v0",
        entry_point="policies.residual.env:TwoLinkWallResidualEnv",
        vector_entry_point="policies.residual.vector_env:TwoLinkWallResidualVectorEnv",
    )
