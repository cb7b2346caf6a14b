"""The ``rgb_array`` frame, drawn in layers.

A frame is drawn in layers, bottom to top: the static background (grid, terrain, walls,
exit; drawn once per :class:`~hadq_env.core.World` and cached with the world's sprites and
legend strip in ``_Art``), then :data:`LAYERS`: obstacles changed during the episode,
targets, agents, the ring of the selected agent, the progress pips of counted visits. A
layer is a function of a :class:`Scene` (world, state, art, the map part of the frame) that
paints cells with ``Scene.stamp``; add one by writing it here (its sprite in
:mod:`~hadq_env.render.sprites`) and putting it in :data:`LAYERS` at its height (a static
one belongs in ``_background``). With ``legend=True`` the strip of
:mod:`~hadq_env.render.legend` goes below the map.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

import numpy as np

from hadq_env.core import State, World
from hadq_env.render.colours import (
    BACKGROUND,
    DEBRIS_COLOUR,
    EXIT_COLOUR,
    GRID_COLOUR,
    OBSTACLE_COLOUR,
    agent_colour,
    terrain_colours,
)
from hadq_env.render.legend import LEGEND_HEIGHT, _legend_strip
from hadq_env.render.sprites import (
    _EXIT_RADIUS,
    _SELECTED_RING,
    CELL,
    Sprite,
    _agent_sprite,
    _circle_mask,
    _layer,
    _paint_cell,
    _pip,
    _target_sprite,
)

UNDISCOVERED = 0.3  # hidden targets not yet discovered: their sprite at this opacity over the cell


class Scene:
    """What the layers of one frame read and paint: the world, the state, the world's cached
    art, the map part of the frame (``rows*40, cols*40, 3``) and the agent a player controls."""

    __slots__ = ("art", "selected", "state", "view", "world")

    def __init__(self, world: World, state: State, art: _Art, view: np.ndarray, selected: int | None) -> None:
        self.world, self.state, self.art, self.view, self.selected = world, state, art, view, selected

    def stamp(self, cell: int, sprite: Sprite) -> None:
        """Paint ``sprite`` (a 40 x 40 cell's layers) on ``cell``."""
        r, c = divmod(cell, self.world.cols)
        _paint_cell(self.view[r * CELL : (r + 1) * CELL, c * CELL : (c + 1) * CELL], sprite)

    def stamp_faint(self, cell: int, sprite: Sprite) -> None:
        """``sprite`` as :meth:`stamp` paints it, at :data:`UNDISCOVERED` opacity over what
        ``cell`` shows."""
        r, c = divmod(cell, self.world.cols)
        view = self.view[r * CELL : (r + 1) * CELL, c * CELL : (c + 1) * CELL]
        drawn = view.copy()
        _paint_cell(drawn, sprite)
        covered = np.logical_or.reduce([mask for mask, _ in sprite])
        mixed = UNDISCOVERED * drawn[covered].astype(np.float32)
        mixed += (1 - UNDISCOVERED) * view[covered].astype(np.float32)
        view[covered] = np.rint(mixed).astype(np.uint8)


def rgb_array(world: World, state: State, *, legend: bool = False, selected: int | None = None) -> np.ndarray:
    """The current state as an RGB frame, ``uint8 (rows*40, cols*40, 3)``; with ``legend``,
    :data:`LEGEND_HEIGHT` px taller (the legend strip below the map). ``selected`` (an agent
    index) rings that agent's cell in red, as ``play`` shows the agent the keys move."""
    art = _art(world)
    height = world.rows * CELL
    if legend:
        frame = np.empty((height + LEGEND_HEIGHT, world.cols * CELL, 3), np.uint8)
        frame[:height] = art.background
        frame[height:] = art.legend
    else:
        frame = art.background.copy()
    if selected is not None and not 0 <= selected < len(world.agent_type):
        raise ValueError(f"rgb_array: selected={selected} is no agent index (0..{len(world.agent_type) - 1})")
    scene = Scene(world, state, art, frame[:height], selected)
    for layer in LAYERS:
        layer(scene)
    return frame


def _changed_obstacles(scene: Scene) -> None:
    """Debris in brown (so a person tells it from the map's black walls), opened cells free."""
    world, state = scene.world, scene.state
    if state.obstacle is world.obstacle:  # speed trick: the core shares the tuple until one changes
        return
    for cell in range(world.n_cells):
        if state.obstacle[cell] != world.obstacle[cell]:
            r, c = divmod(cell, world.cols)
            block = scene.view[r * CELL + 1 : (r + 1) * CELL, c * CELL + 1 : (c + 1) * CELL]
            block[:] = DEBRIS_COLOUR if state.obstacle[cell] else BACKGROUND


def _targets(scene: Scene) -> None:
    """Every target not yet removed, in its kind's sprite; a hidden target not yet discovered
    faint (its sprite at :data:`UNDISCOVERED` opacity over the cell)."""
    state, sprites, kind = scene.state, scene.art.target_sprites, scene.world.target_kind
    for j, cell in enumerate(state.target_cell):
        if (state.present >> j) & 1:
            if (state.discovered >> j) & 1:
                scene.stamp(cell, sprites[kind[j]])
            else:
                scene.stamp_faint(cell, sprites[kind[j]])


def _agents(scene: Scene) -> None:
    """Every agent on the grid, over the target it stands on."""
    state, sprites = scene.state, scene.art.agent_sprites
    for i, cell in enumerate(state.pos):
        if state.on_grid[i]:
            scene.stamp(cell, sprites[i])


def _selection(scene: Scene) -> None:
    """The red ring along the inside of the selected agent's cell (when it is on the grid)."""
    i = scene.selected
    if i is not None and scene.state.on_grid[i]:
        scene.stamp(scene.state.pos[i], _SELECTED_RING)


def _progress(scene: Scene) -> None:
    """One pip per counted visit along the top of the target's cell, in the colour of the
    visiting agent's type, so the progress of a joint, ordered or timed target shows (drawn
    last: an agent on the target does not hide them)."""
    world, state = scene.world, scene.state
    for j, cell in enumerate(state.target_cell):
        visitors = state.visitors[j]
        if visitors and (state.present >> j) & 1:
            k = 0
            for i in range(len(world.agent_type)):
                if (visitors >> i) & 1:
                    scene.stamp(cell, _pip(k, agent_colour(world.agent_type[i])))
                    k += 1


Layer = Callable[[Scene], None]
LAYERS: tuple[Layer, ...] = (_changed_obstacles, _targets, _agents, _selection, _progress)


class _Art:
    """What one world looks like: the static background, one sprite per kind and per agent
    (agents carry their own label), and the legend strip (drawn on first use)."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.background = _background(world)
        self.target_sprites = [_target_sprite(world, k) for k in range(len(world.kinds))]
        self.agent_sprites = [
            _agent_sprite(t, world.types[t], n)
            for t, n in zip(world.agent_type, _type_numbers(world), strict=True)
        ]
        self._legend: np.ndarray | None = None

    @property
    def legend(self) -> np.ndarray:
        if self._legend is None:
            self._legend = _legend_strip(self.world)
        return self._legend


_ART_CACHE: weakref.WeakKeyDictionary[World, _Art] = weakref.WeakKeyDictionary()


def _art(world: World) -> _Art:
    art = _ART_CACHE.get(world)
    if art is None:
        art = _ART_CACHE[world] = _Art(world)
    return art


def _type_numbers(world: World) -> list[int]:
    """Each agent's index among its type's agents, the number in its id (``H_1`` -> 1)."""
    seen: dict[int, int] = {}
    numbers = []
    for t in world.agent_type:
        numbers.append(seen.get(t, 0))
        seen[t] = numbers[-1] + 1
    return numbers


def _background(world: World) -> np.ndarray:
    height, width = world.rows * CELL, world.cols * CELL
    frame = np.empty((height, width, 3), np.uint8)
    frame[:] = BACKGROUND
    frame[::CELL, :] = GRID_COLOUR
    frame[:, ::CELL] = GRID_COLOUR
    frame[-1, :] = GRID_COLOUR
    frame[:, -1] = GRID_COLOUR
    colours = [terrain_colours(world)[ch] for ch in world.terrain_chars]
    for cell, k in enumerate(world.terrain):  # under everything else
        if k:
            r, c = divmod(cell, world.cols)
            frame[r * CELL + 1 : (r + 1) * CELL, c * CELL + 1 : (c + 1) * CELL] = colours[k - 1]
    obstacle = np.asarray(world.obstacle, bool).reshape(world.rows, world.cols)
    blocks = np.repeat(np.repeat(obstacle, CELL, axis=0), CELL, axis=1)
    frame[blocks] = OBSTACLE_COLOUR
    er, ec = divmod(world.exit_cell, world.cols)
    _paint_cell(
        frame[er * CELL : (er + 1) * CELL, ec * CELL : (ec + 1) * CELL],
        _layer(_circle_mask(_EXIT_RADIUS), EXIT_COLOUR),
    )
    frame.setflags(write=False)
    return frame
