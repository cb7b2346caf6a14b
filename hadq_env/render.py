"""Drawing: ``ansi`` text and ``rgb_array`` frames in pure numpy; a pygame window for
``human`` (pygame is imported only when a window opens).

The look follows the paper's tkinter scene (section IV): 40 px cells, agent types as
squares (first type yellow, second green), target kinds as triangles in distinct colours,
joint targets (``needs >= 2``) as black circles, obstacles as black blocks and the exit as
a blue circle. The static part of a frame (background, grid, obstacles, exit) is drawn
once per :class:`~hadq_env.core.World` and cached, so a frame costs one copy plus a few
small sprite stamps.
"""

from __future__ import annotations

import os
import weakref
from typing import Any

import numpy as np

from hadq_env.core import State, World

__all__ = [
    "AGENT_COLOURS",
    "BACKGROUND",
    "CELL",
    "EXIT_COLOUR",
    "GRID_COLOUR",
    "JOINT_COLOUR",
    "OBSTACLE_COLOUR",
    "TARGET_COLOURS",
    "Window",
    "agent_colour",
    "ansi",
    "kind_colour",
    "rgb_array",
]

CELL = 40

Colour = tuple[int, int, int]

BACKGROUND: Colour = (255, 255, 255)
GRID_COLOUR: Colour = (200, 200, 200)
OBSTACLE_COLOUR: Colour = (0, 0, 0)
DEBRIS_COLOUR: Colour = (150, 90, 40)  # brown: obstacles that fell during the episode
EXIT_COLOUR: Colour = (0, 0, 255)
JOINT_COLOUR: Colour = (0, 0, 0)
OUTLINE_COLOUR: Colour = (0, 0, 0)
# Agent types in order of first appearance: the paper's yellow H and green M (Tk's colour
# names), then a palette that stays clear of the target colours below.
AGENT_COLOURS: tuple[Colour, ...] = (
    (255, 255, 0),  # yellow
    (0, 255, 0),  # green
    (0, 255, 255),  # cyan
    (255, 0, 255),  # magenta
    (255, 165, 0),  # orange
    (160, 32, 240),  # purple
    (255, 192, 203),  # pink
    (165, 42, 42),  # brown
)
# Single-agent target kinds, in the order of ``world.kinds`` without the joint kinds.
TARGET_COLOURS: tuple[Colour, ...] = (
    (220, 20, 60),  # crimson
    (255, 127, 80),  # coral
    (128, 0, 128),  # dark purple
    (0, 128, 128),  # teal
    (139, 69, 19),  # saddle brown
    (128, 128, 0),  # olive
    (255, 105, 180),  # hot pink
    (112, 128, 144),  # slate grey
)

_SQUARE_INSET = 8  # agent square: 24 px inside a 40 px cell
_OUTLINE = 2  # dark border so yellow stays visible on white
_TRIANGLE_INSET = 5
_EXIT_RADIUS = 16
_JOINT_RADIUS = 14


def ansi(world: World, state: State) -> str:
    """The text map of the current state: removed targets are gone, agents stand where they are."""
    grid = [
        ["#" if state.obstacle[r * world.cols + c] else "." for c in range(world.cols)]
        for r in range(world.rows)
    ]
    er, ec = divmod(world.exit_cell, world.cols)
    grid[er][ec] = "@"
    for j, cell in enumerate(state.target_cell):
        if (state.present >> j) & 1:
            r, c = divmod(cell, world.cols)
            grid[r][c] = world.kinds[world.target_kind[j]]
    for i, cell in enumerate(state.pos):
        if state.on_grid[i]:
            r, c = divmod(cell, world.cols)
            grid[r][c] = world.types[world.agent_type[i]]
    return "\n".join("".join(row) for row in grid)


def agent_colour(type_index: int) -> Colour:
    """The square colour of agent type ``type_index`` (index into ``world.types``)."""
    return AGENT_COLOURS[type_index % len(AGENT_COLOURS)]


def kind_colour(world: World, kind_index: int) -> Colour:
    """The colour of target kind ``kind_index`` (index into ``world.kinds``): black for a
    joint kind, otherwise the next triangle colour among the single-agent kinds."""
    if world.needs[kind_index] >= 2:
        return JOINT_COLOUR
    rank = sum(1 for k in range(kind_index) if world.needs[k] < 2)
    return TARGET_COLOURS[rank % len(TARGET_COLOURS)]


def rgb_array(world: World, state: State) -> np.ndarray:
    """The current state as an RGB frame, ``uint8 (rows*40, cols*40, 3)``."""
    art = _art(world)
    frame = art.background.copy()
    cols = world.cols
    if state.obstacle is not world.obstacle:  # debris fell or an obstacle opened
        _draw_changed_obstacles(world, state, frame)
    for j, cell in enumerate(state.target_cell):
        if (state.present >> j) & 1:
            _stamp(frame, cell, cols, art.target_sprites[world.target_kind[j]])
    for i, cell in enumerate(state.pos):
        if state.on_grid[i]:
            _stamp(frame, cell, cols, art.agent_sprites[world.agent_type[i]])
    return frame


def _draw_changed_obstacles(world: World, state: State, frame: np.ndarray) -> None:
    """Debris in brown (so a person tells it from the map's black walls), opened cells free."""
    for cell in range(world.n_cells):
        if state.obstacle[cell] != world.obstacle[cell]:
            r, c = divmod(cell, world.cols)
            block = frame[r * CELL + 1 : (r + 1) * CELL, c * CELL + 1 : (c + 1) * CELL]
            block[:] = DEBRIS_COLOUR if state.obstacle[cell] else BACKGROUND


# ---------------------------------------------------------------------- sprites and cache

Sprite = list[tuple[np.ndarray, np.ndarray]]  # (mask (CELL, CELL) bool, colour uint8 (3,)) layers


class _Art:
    """What one world looks like: the static background and one sprite per type and kind."""

    def __init__(self, world: World) -> None:
        self.background = _background(world)
        self.agent_sprites = [_square(agent_colour(t)) for t in range(len(world.types))]
        self.target_sprites = [
            _layer(_circle_mask(_JOINT_RADIUS), JOINT_COLOUR)
            if world.needs[k] >= 2
            else _layer(_triangle_mask(), kind_colour(world, k))
            for k in range(len(world.kinds))
        ]


_ART_CACHE: weakref.WeakKeyDictionary[World, _Art] = weakref.WeakKeyDictionary()


def _art(world: World) -> _Art:
    art = _ART_CACHE.get(world)
    if art is None:
        art = _ART_CACHE[world] = _Art(world)
    return art


def _stamp(frame: np.ndarray, cell: int, cols: int, sprite: Sprite) -> None:
    r, c = divmod(cell, cols)
    view = frame[r * CELL : (r + 1) * CELL, c * CELL : (c + 1) * CELL]
    for mask, colour in sprite:
        view[mask] = colour


def _layer(mask: np.ndarray, colour: Colour) -> Sprite:
    return [(mask, np.array(colour, np.uint8))]


def _centres() -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre coordinates of one cell, relative to the cell's top-left corner."""
    y, x = np.mgrid[0:CELL, 0:CELL]
    return y + 0.5, x + 0.5


def _circle_mask(radius: float) -> np.ndarray:
    y, x = _centres()
    return np.asarray((y - CELL / 2) ** 2 + (x - CELL / 2) ** 2 <= radius**2)


def _triangle_mask() -> np.ndarray:
    """An upward triangle: apex at the top centre, base along the bottom."""
    y, x = _centres()
    top, bottom = _TRIANGLE_INSET, CELL - _TRIANGLE_INSET
    half_width = (CELL / 2 - _TRIANGLE_INSET) * (y - top) / (bottom - top)
    return np.asarray((y >= top) & (y <= bottom) & (np.abs(x - CELL / 2) <= half_width))


def _square(colour: Colour) -> Sprite:
    outer = np.zeros((CELL, CELL), bool)
    outer[_SQUARE_INSET : CELL - _SQUARE_INSET, _SQUARE_INSET : CELL - _SQUARE_INSET] = True
    inner = np.zeros((CELL, CELL), bool)
    lo, hi = _SQUARE_INSET + _OUTLINE, CELL - _SQUARE_INSET - _OUTLINE
    inner[lo:hi, lo:hi] = True
    return [*_layer(outer, OUTLINE_COLOUR), *_layer(inner, colour)]


def _background(world: World) -> np.ndarray:
    height, width = world.rows * CELL, world.cols * CELL
    frame = np.empty((height, width, 3), np.uint8)
    frame[:] = BACKGROUND
    frame[::CELL, :] = GRID_COLOUR
    frame[:, ::CELL] = GRID_COLOUR
    frame[-1, :] = GRID_COLOUR
    frame[:, -1] = GRID_COLOUR
    obstacle = np.asarray(world.obstacle, bool).reshape(world.rows, world.cols)
    blocks = np.repeat(np.repeat(obstacle, CELL, axis=0), CELL, axis=1)
    frame[blocks] = OBSTACLE_COLOUR
    _stamp(frame, world.exit_cell, world.cols, _layer(_circle_mask(_EXIT_RADIUS), EXIT_COLOUR))
    frame.setflags(write=False)
    return frame


# ---------------------------------------------------------------------- human window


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
