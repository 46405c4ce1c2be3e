"""Drawing of ``forcetrack/TwoLinkWall-v0`` with pygame: the arm, the wall, the contact force, the
target.

Kept out of the env module so that the physics has no pygame import; pygame is the ``render``
extra (``pip install forcetrack[render]``), as in Gymnasium's classic-control envs.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
from gymnasium.error import DependencyNotInstalled

from forcetrack.envs.config import PlantParams
from forcetrack.envs.observation import FORCE, FORCE_DES, TIME, X_DES, Q, X

SCREEN_SIZE = 500
WORLD_HALF_WIDTH = 2.4  # m shown either side of the base
FORCE_ARROW_SCALE = 0.01  # m of arrow per N
MEASURED_COLOUR = (220, 40, 40)  # measured force arrow
DESIRED_COLOUR = (240, 160, 40)  # desired force arrow
TARGET_COLOUR = (40, 170, 60)  # desired position
TEXT_COLOUR = (30, 30, 30)
LEGEND = (
    ("measured force", MEASURED_COLOUR),
    ("desired force", DESIRED_COLOUR),
    ("target X_d", TARGET_COLOUR),
)
# SDL's video drivers that draw nowhere: pygame falls back to them when there is no display.
HEADLESS_DRIVERS = ("offscreen", "dummy")


def _open_window(pygame):
    """A window, or ``None`` (with a warning) if there is no display: drawing then goes nowhere,
    as in Gymnasium's classic-control envs, so headless checkers (``check_env``, rl-zoo's
    ``enjoy``) run. ``render_mode="rgb_array"`` gives the frames as arrays."""
    # Only the display: pygame.init() would also start audio, and print ALSA errors without one.
    pygame.display.init()
    driver = pygame.display.get_driver()
    if driver in HEADLESS_DRIVERS and os.environ.get("SDL_VIDEODRIVER") != driver:
        pygame.display.quit()
        warnings.warn(
            'render_mode="human" found no display (SDL video driver '
            f"{driver!r}; DISPLAY={os.environ.get('DISPLAY')!r}): nothing is shown; use "
            'render_mode="rgb_array" to get frames as arrays',
            RuntimeWarning,
            stacklevel=4,
        )
        return None
    return pygame.display.set_mode((SCREEN_SIZE, SCREEN_SIZE))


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
        self._window = _open_window(pygame) if render_mode == "human" else None
        pygame.font.init()
        self._font = pygame.font.Font(None, 20)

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
        pygame.draw.circle(surface, TARGET_COLOUR, target, 6, 2)

        force_x = float(obs[FORCE][0])
        if force_x > 0.0:
            end = self._to_pixels(obs[X][0] + FORCE_ARROW_SCALE * force_x, obs[X][1])
            pygame.draw.line(surface, MEASURED_COLOUR, tip, end, 4)
        wanted = self._to_pixels(
            obs[X][0] + FORCE_ARROW_SCALE * obs[FORCE_DES][0], obs[X][1] + 0.05
        )
        pygame.draw.line(surface, DESIRED_COLOUR, (tip[0], wanted[1]), wanted, 2)
        self._draw_text(surface, obs)

        if self.render_mode == "human":
            if self._window is not None:
                self._window.blit(surface, (0, 0))
                pygame.event.pump()
                self._clock.tick(self.render_fps)
                pygame.display.flip()
            return None
        return np.transpose(np.array(pygame.surfarray.pixels3d(surface)), axes=(1, 0, 2))

    def _draw_text(self, surface, obs: np.ndarray) -> None:
        """The readout (time, measured and desired force) and the colour legend, top left."""
        pygame = self._pygame
        readout = (
            f"t = {float(obs[TIME]):6.3f} s   F = {float(obs[FORCE][0]):7.2f} N   "
            f"F_d = {float(obs[FORCE_DES][0]):7.2f} N"
        )
        surface.blit(self._font.render(readout, True, TEXT_COLOUR), (8, 8))
        for row, (label, colour) in enumerate(LEGEND):
            y = 30 + 18 * row
            pygame.draw.line(surface, colour, (8, y + 6), (28, y + 6), 4)
            surface.blit(self._font.render(label, True, TEXT_COLOUR), (34, y))

    def close(self) -> None:
        if self._window is not None:
            self._pygame.display.quit()
            self._window = None
