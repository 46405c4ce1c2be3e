"""Registration of forcetrack's envs with Gymnasium: string entry points only.

``register_envs`` is what ``import forcetrack.envs`` calls. It imports only Gymnasium's registry:
the env's modules (numba kernels) load when ``gym.make`` builds an env.
"""

from __future__ import annotations

# The paper's horizon: 10 s of 1 ms control steps (``envs.episode_steps(dt)`` for another dt).
MAX_EPISODE_STEPS = 10_000
ENV_ID = "forcetrack/TwoLinkWall-v0"
# The Panda on MuJoCo (the ``panda`` extra): registered here too, but its modules, and MuJoCo,
# load only when ``gym.make`` builds one.
PANDA_ENV_ID = "forcetrack/PandaWall-v0"


def register_envs() -> None:
    """Register ``forcetrack/TwoLinkWall-v0`` and ``forcetrack/PandaWall-v0`` (single and native
    vector entry points); idempotent."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(
            id=ENV_ID,
            entry_point="forcetrack.envs.two_link_wall:TwoLinkWallEnv",
            vector_entry_point="forcetrack.envs.vector:TwoLinkWallVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
        )
    if PANDA_ENV_ID not in registry:
        register(
            id=PANDA_ENV_ID,
            entry_point="forcetrack.envs.panda.env:PandaWallEnv",
            vector_entry_point="forcetrack.envs.panda.vector:PandaWallVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
        )
