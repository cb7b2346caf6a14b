"""Drawing: ``ansi`` text and ``rgb_array`` frames in pure numpy; a pygame window for
``human`` (pygame is imported only when a window opens).

The look follows the paper's tkinter scene (section IV): 40 px cells, agent types as
squares (first type yellow, second green), target kinds as triangles in distinct colours,
joint targets (``needs >= 2``) as black circles, obstacles as black blocks and the exit as
a blue circle. So that several joint kinds can be told apart, each joint circle carries its
kind's letter in white (a 5 x 7 pixel font drawn three times its size). The static part of a
frame (background, grid, obstacles, exit) is drawn once per :class:`~hadq_env.core.World`
and cached, so a frame costs one copy plus a few small sprite stamps.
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
    "JOINT_LABEL_COLOUR",
    "OBSTACLE_COLOUR",
    "TARGET_COLOURS",
    "TERRAIN_COLOURS",
    "UNDISCOVERED",
    "Window",
    "agent_colour",
    "ansi",
    "glyph_mask",
    "kind_colour",
    "rgb_array",
    "terrain_colour",
]

CELL = 40

Colour = tuple[int, int, int]

BACKGROUND: Colour = (255, 255, 255)
GRID_COLOUR: Colour = (200, 200, 200)
OBSTACLE_COLOUR: Colour = (0, 0, 0)
DEBRIS_COLOUR: Colour = (150, 90, 40)  # brown: obstacles that fell during the episode
EXIT_COLOUR: Colour = (0, 0, 255)
JOINT_COLOUR: Colour = (0, 0, 0)
JOINT_LABEL_COLOUR: Colour = (255, 255, 255)
RUBBLE_COLOUR: Colour = (205, 133, 63)  # peru: rubble, a blocking target, hatched
RUBBLE_HATCH_COLOUR: Colour = (101, 67, 33)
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

# Terrain characters in sorted order (``world.terrain_chars``), drawn under everything else.
TERRAIN_COLOURS: tuple[Colour, ...] = (
    (150, 200, 255),  # light blue (water, say)
    (230, 210, 150),  # sand
    (170, 220, 150),  # pale green
    (210, 180, 220),  # lilac
    (200, 200, 200),  # light grey
    (255, 220, 180),  # peach
)
UNDISCOVERED = 0.3  # hidden targets not yet discovered: their sprite at this opacity over the cell
UNDISCOVERED_CHAR = "?"  # and this character in ``ansi``

_SQUARE_INSET = 8  # agent square: 24 px inside a 40 px cell
_OUTLINE = 2  # dark border so yellow stays visible on white
_TRIANGLE_INSET = 5
_EXIT_RADIUS = 16
_JOINT_RADIUS = 14
_RUBBLE_INSET = 3
_GLYPH_SCALE = 3  # a 5 x 7 glyph becomes 15 x 21 px, inside the joint circle

# Lowercase letters (the target kinds' alphabet) in a 5 x 7 pixel font, one string per row.
_FONT: dict[str, tuple[str, ...]] = {
    "a": (".....", ".....", ".###.", "....#", ".####", "#...#", ".####"),
    "b": ("#....", "#....", "#.##.", "##..#", "#...#", "#...#", "####."),
    "c": (".....", ".....", ".###.", "#....", "#....", "#...#", ".###."),
    "d": ("....#", "....#", ".##.#", "#..##", "#...#", "#...#", ".####"),
    "e": (".....", ".....", ".###.", "#...#", "#####", "#....", ".###."),
    "f": ("..##.", ".#..#", ".#...", "###..", ".#...", ".#...", ".#..."),
    "g": (".....", ".####", "#...#", "#...#", ".####", "....#", ".###."),
    "h": ("#....", "#....", "#.##.", "##..#", "#...#", "#...#", "#...#"),
    "i": ("..#..", ".....", ".##..", "..#..", "..#..", "..#..", ".###."),
    "j": ("...#.", ".....", "..##.", "...#.", "...#.", "#..#.", ".##.."),
    "k": ("#....", "#....", "#..#.", "#.#..", "##...", "#.#..", "#..#."),
    "l": (".##..", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."),
    "m": (".....", ".....", "##.#.", "#.#.#", "#.#.#", "#...#", "#...#"),
    "n": (".....", ".....", "#.##.", "##..#", "#...#", "#...#", "#...#"),
    "o": (".....", ".....", ".###.", "#...#", "#...#", "#...#", ".###."),
    "p": (".....", ".....", "####.", "#...#", "####.", "#....", "#...."),
    "q": (".....", ".....", ".####", "#...#", ".####", "....#", "....#"),
    "r": (".....", ".....", "#.##.", "##..#", "#....", "#....", "#...."),
    "s": (".....", ".....", ".####", "#....", ".###.", "....#", "####."),
    "t": (".#...", ".#...", "###..", ".#...", ".#...", ".#..#", "..##."),
    "u": (".....", ".....", "#...#", "#...#", "#...#", "#..##", ".##.#"),
    "v": (".....", ".....", "#...#", "#...#", "#...#", ".#.#.", "..#.."),
    "w": (".....", ".....", "#...#", "#...#", "#.#.#", "#.#.#", ".#.#."),
    "x": (".....", ".....", "#...#", ".#.#.", "..#..", ".#.#.", "#...#"),
    "y": (".....", ".....", "#...#", "#...#", ".####", "....#", ".###."),
    "z": (".....", ".....", "#####", "...#.", "..#..", ".#...", "#####"),
}


def ansi(world: World, state: State) -> str:
    """The text map of the current state: removed targets are gone, agents stand where they are,
    terrain shows its character and a hidden target not yet discovered shows ``?``."""
    grid = [
        ["#" if state.obstacle[r * world.cols + c] else "." for c in range(world.cols)]
        for r in range(world.rows)
    ]
    for cell, k in enumerate(world.terrain):
        if k:
            r, c = divmod(cell, world.cols)
            grid[r][c] = world.terrain_chars[k - 1]
    er, ec = divmod(world.exit_cell, world.cols)
    grid[er][ec] = "@"
    for j, cell in enumerate(state.target_cell):
        if (state.present >> j) & 1:
            r, c = divmod(cell, world.cols)
            found = (state.discovered >> j) & 1
            grid[r][c] = world.kinds[world.target_kind[j]] if found else UNDISCOVERED_CHAR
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
    joint kind (its letter is drawn on it in white), otherwise the next triangle colour among
    the single-agent kinds."""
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
            if not (state.discovered >> j) & 1:  # hidden and not yet discovered: faint
                _stamp_faint(frame, cell, cols, art.target_sprites[world.target_kind[j]])
                continue
            _stamp(frame, cell, cols, art.target_sprites[world.target_kind[j]])
            if state.visitors[j]:
                _draw_progress(world, state.visitors[j], cell, frame)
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
        self.target_sprites = [_target_sprite(world, k) for k in range(len(world.kinds))]


def _target_sprite(world: World, kind: int) -> Sprite:
    """Rubble (a blocking kind) as a hatched brown block with its letter, a joint kind as the
    paper's black circle with its letter, any other kind as a triangle in its colour."""
    if world.blocking[kind]:
        return _rubble(world.kinds[kind])
    if world.needs[kind] >= 2:
        return _joint_circle(world.kinds[kind])
    return _layer(_triangle_mask(), kind_colour(world, kind))


def _rubble(kind: str) -> Sprite:
    """Rubble: an orange-brown block with dark diagonal hatching, told apart from the black
    walls, the solid brown debris and the triangles of victims; its kind letter in white."""
    block = np.zeros((CELL, CELL), bool)
    block[_RUBBLE_INSET : CELL - _RUBBLE_INSET, _RUBBLE_INSET : CELL - _RUBBLE_INSET] = True
    y, x = np.mgrid[0:CELL, 0:CELL]
    hatch = block & ((x + y) % 8 < 2)
    return [
        *_layer(block, RUBBLE_COLOUR),
        *_layer(hatch, RUBBLE_HATCH_COLOUR),
        *_layer(glyph_mask(kind), JOINT_LABEL_COLOUR),
    ]


def _draw_progress(world: World, visitors: int, cell: int, frame: np.ndarray) -> None:
    """One pip per counted visit along the top of the target's cell, in the colour of the
    visiting agent's type, so the progress of a joint, ordered or timed target shows."""
    r, c = divmod(cell, world.cols)
    view = frame[r * CELL : (r + 1) * CELL, c * CELL : (c + 1) * CELL]
    k = 0
    for i in range(len(world.agent_type)):
        if (visitors >> i) & 1:
            for mask, colour in _pip(k, agent_colour(world.agent_type[i])):
                view[mask] = colour
            k += 1


def _pip(k: int, colour: Colour) -> Sprite:
    """The ``k``-th progress pip: a small outlined disc in the cell's top row."""
    y, x = _centres()
    cy, cx = 4.0, 4.0 + 7.0 * (k % 5)
    d2 = (y - cy) ** 2 + (x - cx) ** 2
    return [*_layer(np.asarray(d2 <= 3.6**2), OUTLINE_COLOUR), *_layer(np.asarray(d2 <= 2.4**2), colour)]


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


def _stamp_faint(frame: np.ndarray, cell: int, cols: int, sprite: Sprite) -> None:
    """A sprite at ``UNDISCOVERED`` opacity over what the cell shows (an undiscovered target)."""
    r, c = divmod(cell, cols)
    view = frame[r * CELL : (r + 1) * CELL, c * CELL : (c + 1) * CELL]
    for mask, colour in sprite:
        mixed = UNDISCOVERED * colour.astype(np.float32) + (1 - UNDISCOVERED) * view[mask].astype(np.float32)
        view[mask] = np.rint(mixed).astype(np.uint8)


def terrain_colour(index: int) -> Colour:
    """The colour of terrain character ``index`` (index into ``world.terrain_chars``)."""
    return TERRAIN_COLOURS[index % len(TERRAIN_COLOURS)]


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


def glyph_mask(letter: str) -> np.ndarray:
    """Where ``letter`` (a lowercase kind letter) is drawn in a cell: ``bool (CELL, CELL)``,
    the 5 x 7 glyph scaled by 3 and centred."""
    rows = _FONT.get(letter)
    if rows is None:
        raise ValueError(f"glyph_mask: no glyph for {letter!r}; target kinds are the letters a..z")
    small = np.array([[ch == "#" for ch in row] for row in rows], bool)
    big = np.repeat(np.repeat(small, _GLYPH_SCALE, axis=0), _GLYPH_SCALE, axis=1)
    mask = np.zeros((CELL, CELL), bool)
    top, left = (CELL - big.shape[0]) // 2, (CELL - big.shape[1]) // 2
    mask[top : top + big.shape[0], left : left + big.shape[1]] = big
    return mask


def _joint_circle(kind: str) -> Sprite:
    """The paper's black circle, with the kind's letter in white so joint kinds differ."""
    return [*_layer(_circle_mask(_JOINT_RADIUS), JOINT_COLOUR), *_layer(glyph_mask(kind), JOINT_LABEL_COLOUR)]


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
    for cell, k in enumerate(world.terrain):  # under everything else
        if k:
            r, c = divmod(cell, world.cols)
            frame[r * CELL + 1 : (r + 1) * CELL, c * CELL + 1 : (c + 1) * CELL] = terrain_colour(k - 1)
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
