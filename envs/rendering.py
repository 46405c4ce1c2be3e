"""Drawing of ``TwoLinkWall-v0`` with pygame: the arm, the wall, the contact force, the target.

Kept out of the env module so that the physics has no pygame import; pygame is the ``render``
extra (``pip install forcetrack[render]``), as in Gymnasium's classic-control envs.
"""

from __future__ import annotations

import numpy as np
from gymnasium.error import DependencyNotInstalled

from envs.config import PlantParams
from envs.observation import FORCE, FORCE_DES, X_DES, Q, X

SCREEN_SIZE = 500
WORLD_HALF_WIDTH = 2.4  # m shown either side of the base
FORCE_ARROW_SCALE = 0.01  # m of arrow per N


class ArmRenderer:
    """Renders observations of the arm as RGB frames or in a window."""

    def __init__(self, render_mode: str, render_fps: int) -> None:
        try:
            import pygame
        except ImportError as error:
            raise DependencyNotInstalled(
                'pygame is not installed; run `pip install "forcetrack[render]"`'
            ) from error
        self._pygame = pygame
        self.render_mode = render_mode
        self.render_fps = render_fps
        self._clock = pygame.time.Clock()
        if render_mode == "human":
            pygame.init()
            pygame.display.init()
            self._window = pygame.display.set_mode((SCREEN_SIZE, SCREEN_SIZE))
        else:
            self._window = None

    def _to_pixels(self, x: float, y: float) -> tuple[int, int]:
        scale = SCREEN_SIZE / (2.0 * WORLD_HALF_WIDTH)
        return int(SCREEN_SIZE / 2 + x * scale), int(SCREEN_SIZE / 2 - y * scale)

    def draw(self, obs: np.ndarray, plant: PlantParams) -> np.ndarray | None:
        """Draw one observation; return an (H, W, 3) uint8 frame in ``rgb_array`` mode."""
        pygame = self._pygame
        surface = pygame.Surface((SCREEN_SIZE, SCREEN_SIZE))
        surface.fill((255, 255, 255))
        wall_x, _ = self._to_pixels(plant.wall.position, 0.0)
        pygame.draw.rect(surface, (210, 210, 225), (wall_x, 0, SCREEN_SIZE - wall_x, SCREEN_SIZE))
        pygame.draw.line(surface, (90, 90, 120), (wall_x, 0), (wall_x, SCREEN_SIZE), 3)

        q1 = float(obs[Q][0])
        l1 = plant.arm.l1
        base = self._to_pixels(0.0, 0.0)
        elbow = self._to_pixels(l1 * np.cos(q1), l1 * np.sin(q1))
        tip = self._to_pixels(*obs[X])
        pygame.draw.line(surface, (40, 80, 160), base, elbow, 8)
        pygame.draw.line(surface, (40, 120, 200), elbow, tip, 8)
        for joint in (base, elbow):
            pygame.draw.circle(surface, (30, 30, 30), joint, 7)
        pygame.draw.circle(surface, (200, 60, 40), tip, 6)

        target = self._to_pixels(*obs[X_DES])
        pygame.draw.circle(surface, (40, 170, 60), target, 6, 2)

        force_x = float(obs[FORCE][0])
        if force_x > 0.0:
            end = self._to_pixels(obs[X][0] + FORCE_ARROW_SCALE * force_x, obs[X][1])
            pygame.draw.line(surface, (220, 40, 40), tip, end, 4)
        wanted = self._to_pixels(
            obs[X][0] + FORCE_ARROW_SCALE * obs[FORCE_DES][0], obs[X][1] + 0.05
        )
        pygame.draw.line(surface, (240, 160, 40), (tip[0], wanted[1]), wanted, 2)

        if self._window is not None:
            self._window.blit(surface, (0, 0))
            pygame.event.pump()
            self._clock.tick(self.render_fps)
            pygame.display.flip()
            return None
        return np.transpose(np.array(pygame.surfarray.pixels3d(surface)), axes=(1, 0, 2))

    def close(self) -> None:
        if self._window is not None:
            self._pygame.display.quit()
            self._pygame.quit()
            self._window = None
