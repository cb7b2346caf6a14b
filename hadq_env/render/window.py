"""The pygame window of ``render_mode="human"``."""

from __future__ import annotations

import os
from typing import Any

import numpy as np


class Window:
    """A pygame window that shows ``rgb_array`` frames at ``fps`` (``render_mode="human"``).

    pygame is imported here only, so the core and the headless modes never load it. If the
    user closes the window, later frames are dropped and the episode goes on."""

    def __init__(self, width: int, height: int, fps: int) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError as err:
            from gymnasium.error import DependencyNotInstalled

            raise DependencyNotInstalled(
                'render_mode="human" needs pygame, which is not installed: run `pip install pygame` '
                '(or use render_mode="rgb_array" / "ansi", which need no pygame)'
            ) from err
        self._pygame: Any = pygame
        self.size = (int(width), int(height))
        self.fps = int(fps)
        try:
            pygame.display.init()
            pygame.display.set_caption("hadq-env rescue_v0")
            self._screen = pygame.display.set_mode(self.size)
        except pygame.error as err:
            pygame.display.quit()
            raise RuntimeError(
                f'render_mode="human" could not open a pygame window: {err}. Without a display use '
                'render_mode="rgb_array", or set SDL_VIDEODRIVER=dummy'
            ) from err
        self._clock = pygame.time.Clock()
        self.open = True

    def show(self, frame: np.ndarray) -> None:
        """Draw one ``(height, width, 3)`` uint8 frame and wait for the next tick."""
        if not self.open:
            return
        pygame = self._pygame
        if frame.shape != (self.size[1], self.size[0], 3):
            raise ValueError(
                f"Window.show: frame shape {frame.shape} does not match the window "
                f"({self.size[1]}, {self.size[0]}, 3)"
            )
        for event in pygame.event.get():
            if event.type == pygame.QUIT:
                self.close()
                return
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
        self._screen.blit(surface, (0, 0))
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        """Close the window (safe to call twice)."""
        if self.open:
            self._pygame.display.quit()
            self.open = False
