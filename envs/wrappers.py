"""Wrappers for libraries that want float32: stable-baselines3's networks and its ``check_env``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Float32Observation(gym.ObservationWrapper):
    """Cast observations to float32 and declare a float32 ``Box`` (same bounds and layout).

    The simulation stays in float64; only what the agent sees is cast. Classical policies accept
    either dtype.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box):
            raise ValueError(f"Float32Observation needs a Box observation space, got {space}")
        self.observation_space = spaces.Box(
            space.low.astype(np.float32), space.high.astype(np.float32), dtype=np.float32
        )

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return observation.astype(np.float32)
