"""Drawing: ``ansi`` text and ``rgb_array`` frames in pure numpy; a pygame window for
``human`` (pygame is imported only when a window opens).

The look follows the paper's tkinter scene (section IV): 40 px cells, agent types as
squares (first type yellow, second green), target kinds as triangles, joint targets
(``needs >= 2``) as black circles, obstacles as black blocks and the exit as a blue circle.
So that a picture reads without a legend, colours say who does what: a kind cleared by one
type alone is a triangle in a shade of that type's colour (distinct shades when the type
clears several kinds), a kind any of several types clears alone a grey triangle; every
agent carries its type letter and index (``H0``), every target its kind letter. Letters
come from a 5 x 7 pixel font in this module, so frames are the same pixels everywhere.

A frame is drawn in layers, bottom to top: the static background (grid, walls, exit; drawn
once per :class:`~hadq_env.core.World` and cached with the world's sprites in ``_Art``),
then :data:`LAYERS`: obstacles changed during the episode, targets, agents, the ring of the
selected agent, the progress pips of counted visits. A layer is a function of a
:class:`Scene` (world, state, art, the map part of the frame) that paints cells with
``Scene.stamp``; add one by writing it and putting it in :data:`LAYERS` at its height (a
static one belongs in ``_background``). Terrain is coloured by what it means
(:data:`TERRAIN_MEANINGS`, :func:`terrain_colours`). With ``legend=True`` a strip of
:data:`LEGEND_HEIGHT` px below the map names every type and kind and who clears it, and
every terrain and who passes it (see :func:`legend_items`).
"""

from __future__ import annotations

import os
import string
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np

from hadq_env.core import State, World

__all__ = [
    "AGENT_COLOURS",
    "BACKGROUND",
    "CELL",
    "DEBRIS_COLOUR",
    "EXIT_COLOUR",
    "GRID_COLOUR",
    "JOINT_COLOUR",
    "JOINT_LABEL_COLOUR",
    "LAYERS",
    "LEGEND_HEIGHT",
    "OBSTACLE_COLOUR",
    "PIP_DIAMETER",
    "SELECTED_COLOUR",
    "SHARED_COLOUR",
    "TERRAIN_MEANINGS",
    "TERRAIN_PALETTE",
    "TERRAIN_WORDS",
    "UNDISCOVERED",
    "Scene",
    "Window",
    "agent_colour",
    "ansi",
    "clearing_types",
    "glyph_mask",
    "kind_colour",
    "legend_items",
    "rgb_array",
    "shade",
    "terrain_colour",
    "terrain_colours",
    "text_mask",
]

CELL = 40
LEGEND_HEIGHT = 64  # px below the map with ``legend=True``: three lines of 20 px and a margin

Colour = tuple[int, int, int]

BACKGROUND: Colour = (255, 255, 255)
GRID_COLOUR: Colour = (200, 200, 200)
OBSTACLE_COLOUR: Colour = (0, 0, 0)
DEBRIS_COLOUR: Colour = (150, 90, 40)  # brown: obstacles that fell during the episode
EXIT_COLOUR: Colour = (0, 0, 255)
JOINT_COLOUR: Colour = (0, 0, 0)
JOINT_LABEL_COLOUR: Colour = (255, 255, 255)
SHARED_COLOUR: Colour = (150, 150, 150)  # grey: a kind that any of several types clears alone
RUBBLE_COLOUR: Colour = (205, 133, 63)  # peru: rubble, a blocking target, hatched
RUBBLE_HATCH_COLOUR: Colour = (101, 67, 33)
OUTLINE_COLOUR: Colour = (0, 0, 0)
SELECTED_COLOUR: Colour = (255, 0, 0)  # the ring around the agent a player controls
INK: Colour = (0, 0, 0)
# Agent types in order of first appearance: the paper's yellow H and green M (Tk's colour
# names), then a palette.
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
_DARKEST_SHADE = 0.5  # the last of a type's kinds gets half its colour's brightness

# Cell geometry, in px from the cell's top-left corner.
PIP_DIAMETER = 10  # a counted visit: a disc 10 px across, 8 px of colour in a 1 px black ring
_PIP_FIRST = 6.0  # the first pip's centre, px from the cell's top and left edges
_PIP_PITCH = 9  # four pips side by side along the top of the cell, their rings touching
_SQUARE = (10, 36, 7, 33)  # agent square: rows 10..35, columns 7..32 (26 px), below the pips
_OUTLINE = 2  # dark border so yellow stays visible on white
# Terrain, drawn under everything else, is coloured by what it means, so that water is blue
# whatever else the map has: by the name the scenario gives it when that is one of
# TERRAIN_WORDS, else by its character; any other character gets the TERRAIN_PALETTE colour
# of its own place in _OTHER_TERRAIN (the next free one when a terrain of the same map
# already has it).
TERRAIN_MEANINGS: dict[str, tuple[str, Colour]] = {
    "~": ("water", (150, 200, 255)),  # light blue
    "%": ("collapsed floor", (215, 190, 160)),  # dusty tan
    "^": ("rock", (180, 170, 165)),  # warm grey
    '"': ("grass", (170, 220, 150)),  # pale green
    ",": ("mud", (185, 155, 115)),  # mud brown
    ":": ("sand", (235, 215, 155)),  # sand
    "*": ("fire", (255, 170, 130)),  # salmon
}
"""The terrain characters that mean something: character -> (meaning, colour)."""
TERRAIN_WORDS: dict[str, str] = {
    **dict.fromkeys(("water", "river", "flood", "lake", "sea", "pond", "canal"), "~"),
    **dict.fromkeys(("collapsed floor", "collapsed", "rubble", "ruins", "debris"), "%"),
    **dict.fromkeys(("rock", "rocks", "mountain", "cliff", "stone"), "^"),
    **dict.fromkeys(("grass", "field", "meadow", "lawn"), '"'),
    **dict.fromkeys(("mud", "swamp", "marsh", "bog"), ","),
    **dict.fromkeys(("sand", "beach", "desert", "dune"), ":"),
    **dict.fromkeys(("fire", "lava", "flames", "burning"), "*"),
}
"""Terrain names (lowercase) that give a terrain the colour of a meaning, whatever its
character: ``{"=" = "river"}`` is drawn as water."""
TERRAIN_PALETTE: tuple[Colour, ...] = (
    (210, 180, 220),  # lilac
    (255, 220, 180),  # peach
    (190, 230, 225),  # pale teal
    (245, 195, 215),  # pink
    (220, 220, 150),  # pale olive
    (185, 195, 245),  # periwinkle
    (200, 245, 200),  # mint
    (245, 235, 195),  # cream
    (225, 170, 190),  # rose
    (160, 215, 200),  # sea green
)
"""Colours of the other terrain characters, distinct from the meanings' and each other."""
_OTHER_TERRAIN = "".join(ch for ch in string.punctuation if ch not in ".#@" and ch not in TERRAIN_MEANINGS)
UNDISCOVERED = 0.3  # hidden targets not yet discovered: their sprite at this opacity over the cell
UNDISCOVERED_CHAR = "?"  # and this character in ``ansi``
_TRIANGLE_INSET = 5
_EXIT_RADIUS = 16
_JOINT_RADIUS = 14
_RUBBLE_INSET = 3
_SELECTED_WIDTH = 3
_GLYPH = (7, 5)  # font rows, columns
_JOINT_GLYPH_SCALE = 3  # a 5 x 7 glyph becomes 15 x 21 px, inside the joint circle
_LABEL_SCALE = 2  # target and agent letters: 10 x 14 px; an agent's index at scale 1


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


# ---------------------------------------------------------------------- colours


def agent_colour(type_index: int) -> Colour:
    """The square colour of agent type ``type_index`` (index into ``world.types``)."""
    return AGENT_COLOURS[type_index % len(AGENT_COLOURS)]


def shade(colour: Colour, rank: int, count: int) -> Colour:
    """The ``rank``-th of ``count`` shades of ``colour``: the colour itself first, then evenly
    darker down to half its brightness, so one type's kinds differ and still look like it."""
    if count <= 1:
        return colour
    factor = 1.0 - (1.0 - _DARKEST_SHADE) * rank / (count - 1)
    r, g, b = (round(v * factor) for v in colour)
    return (r, g, b)


def clearing_types(world: World, kind_index: int) -> tuple[int, ...]:
    """The indices into ``world.types`` of the types whose visits count for ``kind_index``."""
    return tuple(t for t in range(len(world.types)) if world.counts_for[t][kind_index])


def kind_colour(world: World, kind_index: int) -> Colour:
    """The colour of target kind ``kind_index`` (index into ``world.kinds``): the rubble colour
    for a blocking kind, black for a joint kind (``needs >= 2``), a shade of the clearing
    type's colour for a kind one type clears (its own letter first: ``h`` gets ``H``'s colour
    itself, then the others in letter order), else a shade of grey (any of several types)."""
    if world.blocking[kind_index]:
        return RUBBLE_COLOUR
    if world.needs[kind_index] >= 2:
        return JOINT_COLOUR
    group = _colour_group(world, kind_index)
    own = world.types[group].lower() if group >= 0 else ""
    peers = sorted(
        (k for k in range(len(world.kinds)) if _colour_group(world, k) == group),
        key=lambda k: (world.kinds[k] != own, world.kinds[k]),
    )
    base = SHARED_COLOUR if group == _SHARED else agent_colour(group)
    return shade(base, peers.index(kind_index), len(peers))


_SHARED, _OWN = -1, -2  # colour families besides a type's: grey, and rubble's or black (own colour)


def _colour_group(world: World, kind: int) -> int:
    """Which kinds share a colour family: the one clearing type's index, :data:`_SHARED`
    (several types or none) or :data:`_OWN` (rubble and joint kinds)."""
    if world.blocking[kind] or world.needs[kind] >= 2:
        return _OWN
    types = clearing_types(world, kind)
    return types[0] if len(types) == 1 else _SHARED


def _ink(colour: Colour) -> Colour:
    """Black or white, whichever reads on ``colour``."""
    r, g, b = colour
    return (0, 0, 0) if 0.299 * r + 0.587 * g + 0.114 * b >= 128 else (255, 255, 255)


# ---------------------------------------------------------------------- the frame and its layers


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


# ---------------------------------------------------------------------- sprites and cache

Sprite = list[tuple[np.ndarray, np.ndarray]]  # (mask bool, colour uint8 (3,)) layers, bottom first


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


def _paint_cell(view: np.ndarray, sprite: Sprite) -> None:
    for mask, colour in sprite:
        view[mask] = colour


def _layer(mask: np.ndarray, colour: Colour) -> Sprite:
    return [(mask, np.array(colour, np.uint8))]


def _centres(size: int = CELL) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre coordinates of a ``size`` x ``size`` box, from its top-left corner."""
    y, x = np.mgrid[0:size, 0:size]
    return y + 0.5, x + 0.5


def _circle_mask(radius: float, size: int = CELL) -> np.ndarray:
    y, x = _centres(size)
    return np.asarray((y - size / 2) ** 2 + (x - size / 2) ** 2 <= radius**2)


def _triangle_mask(inset: float = _TRIANGLE_INSET, size: int = CELL) -> np.ndarray:
    """An upward triangle: apex at the top centre, base along the bottom."""
    y, x = _centres(size)
    top, bottom = inset, size - inset
    half_width = (size / 2 - inset) * (y - top) / (bottom - top)
    return np.asarray((y >= top) & (y <= bottom) & (np.abs(x - size / 2) <= half_width))


def _box_mask(top: int, bottom: int, left: int, right: int, size: int = CELL) -> np.ndarray:
    mask = np.zeros((size, size), bool)
    mask[top:bottom, left:right] = True
    return mask


def _erode(mask: np.ndarray) -> np.ndarray:
    """``mask`` without its edge pixels (those with a 4-neighbour outside it)."""
    inner = mask.copy()
    inner[1:] &= mask[:-1]
    inner[:-1] &= mask[1:]
    inner[:, 1:] &= mask[:, :-1]
    inner[:, :-1] &= mask[:, 1:]
    inner[0, :] = inner[-1, :] = inner[:, 0] = inner[:, -1] = False
    return inner


def _place(small: np.ndarray, top: int, left: int, size: int = CELL) -> np.ndarray:
    """``small`` (a bool mask) put at (``top``, ``left``) of a ``size`` x ``size`` mask."""
    mask = np.zeros((size, size), bool)
    h, w = small.shape
    mask[top : top + h, left : left + w] = small
    return mask


def _target_sprite(world: World, kind: int) -> Sprite:
    """Rubble (a blocking kind) as a hatched brown block with its letter, a joint kind as the
    paper's black circle with its letter, any other kind as an outlined triangle in its
    colour with its letter."""
    letter = world.kinds[kind]
    if world.blocking[kind]:
        return _rubble(letter)
    if world.needs[kind] >= 2:
        return _joint_circle(letter)
    colour = kind_colour(world, kind)
    outer = _triangle_mask()
    label = text_mask(letter, _LABEL_SCALE)
    top = CELL - _TRIANGLE_INSET - 2 - label.shape[0]  # low in the triangle, where it is wide
    return [
        *_layer(outer, OUTLINE_COLOUR),
        *_layer(_erode(outer), colour),
        *_layer(_place(label, top, (CELL - label.shape[1]) // 2), _ink(colour)),
    ]


def _rubble(kind: str) -> Sprite:
    """Rubble: an orange-brown block with dark diagonal hatching, told apart from the black
    walls, the solid brown debris and the triangles of victims; its kind letter in white."""
    block = _box_mask(_RUBBLE_INSET, CELL - _RUBBLE_INSET, _RUBBLE_INSET, CELL - _RUBBLE_INSET)
    y, x = np.mgrid[0:CELL, 0:CELL]
    hatch = block & ((x + y) % 8 < 2)
    return [
        *_layer(block, RUBBLE_COLOUR),
        *_layer(hatch, RUBBLE_HATCH_COLOUR),
        *_layer(glyph_mask(kind), JOINT_LABEL_COLOUR),
    ]


def _joint_circle(kind: str) -> Sprite:
    """The paper's black circle, with the kind's letter in white so joint kinds differ."""
    return [*_layer(_circle_mask(_JOINT_RADIUS), JOINT_COLOUR), *_layer(glyph_mask(kind), JOINT_LABEL_COLOUR)]


def _agent_sprite(type_index: int, letter: str, number: int) -> Sprite:
    """The type's outlined square, with the type letter and the agent's number (``H0``)."""
    top, bottom, left, right = _SQUARE
    colour = agent_colour(type_index)
    outer = _box_mask(top, bottom, left, right)
    inner = _box_mask(top + _OUTLINE, bottom - _OUTLINE, left + _OUTLINE, right - _OUTLINE)
    big, small = text_mask(letter, _LABEL_SCALE), text_mask(str(number), 1)
    label = np.zeros((big.shape[0], big.shape[1] + 1 + small.shape[1]), bool)
    label[:, : big.shape[1]] = big
    label[-small.shape[0] :, big.shape[1] + 1 :] = small  # the number as a subscript
    label_top = top + (bottom - top - label.shape[0]) // 2
    label_left = left + (right - left - label.shape[1]) // 2
    return [
        *_layer(outer, OUTLINE_COLOUR),
        *_layer(inner, colour),
        *_layer(_place(label, label_top, label_left), _ink(colour)),
    ]


def _pip(k: int, colour: Colour) -> Sprite:
    """The ``k``-th progress pip: a disc :data:`PIP_DIAMETER` px across in the cell's top strip."""
    ring, disc = _PIP_MASKS[k % len(_PIP_MASKS)]
    return [*_layer(ring, OUTLINE_COLOUR), *_layer(disc, colour)]


def _pip_masks(k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k``-th pip's black ring (the whole disc) and its coloured inside."""
    y, x = _centres()
    d2 = (y - _PIP_FIRST) ** 2 + (x - (_PIP_FIRST + _PIP_PITCH * k)) ** 2
    return np.asarray(d2 <= (PIP_DIAMETER / 2) ** 2), np.asarray(d2 <= (PIP_DIAMETER / 2 - 1) ** 2)


_PIP_MASKS = [_pip_masks(k) for k in range(4)]
_RING_IN = 1 + _SELECTED_WIDTH
_SELECTED_RING = _layer(
    _box_mask(1, CELL - 1, 1, CELL - 1) & ~_box_mask(_RING_IN, CELL - _RING_IN, _RING_IN, CELL - _RING_IN),
    SELECTED_COLOUR,
)


def terrain_colour(char: str, name: str = "") -> Colour:
    """The colour of terrain ``char`` named ``name``: the meaning of the name (one of
    :data:`TERRAIN_WORDS`), else of the character (:data:`TERRAIN_MEANINGS`), else the
    character's own :data:`TERRAIN_PALETTE` colour. The same for every map; see
    :func:`terrain_colours` for the colours of one map's terrains."""
    meaning = TERRAIN_WORDS.get(name.strip().lower(), char)
    if meaning in TERRAIN_MEANINGS:
        return TERRAIN_MEANINGS[meaning][1]
    return TERRAIN_PALETTE[_palette_slot(char)]


def _palette_slot(char: str) -> int:
    place = _OTHER_TERRAIN.find(char)
    return (place if place >= 0 else ord(char)) % len(TERRAIN_PALETTE)


def terrain_colours(world: World) -> dict[str, Colour]:
    """Each terrain character of ``world`` -> its colour (:func:`terrain_colour`), except
    that a palette colour already taken by another of the map's terrains moves on to the
    next free palette colour, so different terrains look different (up to ten of them)."""
    names = world.scenario.terrain
    colours: dict[str, Colour] = {}
    for ch in world.terrain_chars:  # meanings first: they never move
        colour = terrain_colour(ch, names.get(ch, ""))
        if colour not in TERRAIN_PALETTE:
            colours[ch] = colour
    for ch in world.terrain_chars:
        if ch in colours:
            continue
        slot = _palette_slot(ch)
        for step in range(len(TERRAIN_PALETTE)):
            colour = TERRAIN_PALETTE[(slot + step) % len(TERRAIN_PALETTE)]
            if colour not in colours.values():
                break
        else:
            colour = TERRAIN_PALETTE[slot]
        colours[ch] = colour
    return {ch: colours[ch] for ch in world.terrain_chars}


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


# ---------------------------------------------------------------------- letters


def text_mask(text: str, scale: int = 1) -> np.ndarray:
    """Where ``text`` is drawn in the 5 x 7 font: ``bool (7*scale, (6*len(text) - 1)*scale)``,
    one blank column between characters."""
    rows, cols = _GLYPH
    mask = np.zeros((rows, max(6 * len(text) - 1, 0)), bool)
    for i, ch in enumerate(text):
        mask[:, 6 * i : 6 * i + cols] = _glyph(ch)
    return np.repeat(np.repeat(mask, scale, axis=0), scale, axis=1)


def glyph_mask(letter: str) -> np.ndarray:
    """Where ``letter`` is drawn on a joint circle or rubble: ``bool (CELL, CELL)``, the 5 x 7
    glyph scaled by 3 and centred."""
    big = text_mask(letter, _JOINT_GLYPH_SCALE) if len(letter) == 1 else _glyph(letter)
    return _place(big, (CELL - big.shape[0]) // 2, (CELL - big.shape[1]) // 2)


def _glyph(ch: str) -> np.ndarray:
    rows = _FONT.get(ch)
    if rows is None:
        raise ValueError(f"no glyph for {ch!r}: the font has the letters, digits and {_PUNCTUATION!r}")
    return np.array([[c == "#" for c in row] for row in rows], bool)


# Letters, digits and a little punctuation in a 5 x 7 pixel font, one string per row.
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
    "A": (".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"),
    "B": ("####.", "#...#", "#...#", "####.", "#...#", "#...#", "####."),
    "C": (".###.", "#...#", "#....", "#....", "#....", "#...#", ".###."),
    "D": ("###..", "#..#.", "#...#", "#...#", "#...#", "#..#.", "###.."),
    "E": ("#####", "#....", "#....", "####.", "#....", "#....", "#####"),
    "F": ("#####", "#....", "#....", "####.", "#....", "#....", "#...."),
    "G": (".###.", "#...#", "#....", "#.###", "#...#", "#...#", ".####"),
    "H": ("#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"),
    "I": (".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."),
    "J": ("..###", "...#.", "...#.", "...#.", "...#.", "#..#.", ".##.."),
    "K": ("#...#", "#..#.", "#.#..", "##...", "#.#..", "#..#.", "#...#"),
    "L": ("#....", "#....", "#....", "#....", "#....", "#....", "#####"),
    "M": ("#...#", "##.##", "#.#.#", "#.#.#", "#...#", "#...#", "#...#"),
    "N": ("#...#", "#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#"),
    "O": (".###.", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."),
    "P": ("####.", "#...#", "#...#", "####.", "#....", "#....", "#...."),
    "Q": (".###.", "#...#", "#...#", "#...#", "#.#.#", "#..#.", ".##.#"),
    "R": ("####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#"),
    "S": (".####", "#....", "#....", ".###.", "....#", "....#", "####."),
    "T": ("#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."),
    "U": ("#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."),
    "V": ("#...#", "#...#", "#...#", "#...#", "#...#", ".#.#.", "..#.."),
    "W": ("#...#", "#...#", "#...#", "#.#.#", "#.#.#", "#.#.#", ".#.#."),
    "X": ("#...#", "#...#", ".#.#.", "..#..", ".#.#.", "#...#", "#...#"),
    "Y": ("#...#", "#...#", ".#.#.", "..#..", "..#..", "..#..", "..#.."),
    "Z": ("#####", "....#", "...#.", "..#..", ".#...", "#....", "#####"),
    "0": (".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."),
    "1": ("..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."),
    "2": (".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"),
    "3": ("#####", "...#.", "..#..", "...#.", "....#", "#...#", ".###."),
    "4": ("...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."),
    "5": ("#####", "#....", "####.", "....#", "....#", "#...#", ".###."),
    "6": ("..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###."),
    "7": ("#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."),
    "8": (".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."),
    "9": (".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.."),
    " ": (".....", ".....", ".....", ".....", ".....", ".....", "....."),
    ":": (".....", ".##..", ".##..", ".....", ".##..", ".##..", "....."),
    "+": (".....", "..#..", "..#..", "#####", "..#..", "..#..", "....."),
    "/": (".....", "....#", "...#.", "..#..", ".#...", "#....", "....."),
    ">": ("#....", ".#...", "..#..", "...#.", "..#..", ".#...", "#...."),
    "-": (".....", ".....", ".....", "#####", ".....", ".....", "....."),
    ".": (".....", ".....", ".....", ".....", ".....", ".##..", ".##.."),
    ",": (".....", ".....", ".....", ".....", ".##..", "..#..", ".#..."),
    "(": ("...#.", "..#..", ".#...", ".#...", ".#...", "..#..", "...#."),
    ")": (".#...", "..#..", "...#.", "...#.", "...#.", "..#..", ".#..."),
}
_PUNCTUATION = "".join(ch for ch in _FONT if not ch.isalnum())


# ---------------------------------------------------------------------- legend

_LEGEND_LINES = 3
_LEGEND_LINE = 20  # px per line
_LEGEND_MARGIN = 6  # px left of the first entry
_LEGEND_GAP = 14  # px between entries
_SWATCH = 16  # px: the small picture of an entry
_LEGEND_SCALE = 2  # legend text: 10 x 14 px letters


def legend_items(world: World) -> list[str]:
    """The legend's entries in order: each type (its letter), each kind and who clears it
    (``h: H`` one type, ``e: H/M`` any of them alone, ``x: H+M`` together, ``o: M>H`` in
    that order, ``2 of H`` two agents of one type, `` in 3`` within 3 steps), each terrain
    by its name and the types that pass it (``water: B/D``, ``nobody`` when no type does),
    the exit, the walls if the map has any, debris if the scenario lets it fall."""
    return [text for _, text in _legend_entries(world)]


def _legend_entries(world: World) -> list[tuple[Sprite, str]]:
    entries: list[tuple[Sprite, str]] = []
    for t, letter in enumerate(world.types):
        colour = agent_colour(t)
        entries.append((_swatch_square(colour), letter))
    for k, letter in enumerate(world.kinds):
        entries.append((_kind_swatch(world, k), f"{letter}: {_who_clears(world, k)}"))
    block = np.ones((_SWATCH, _SWATCH), bool)
    inner = _box_mask(1, _SWATCH - 1, 1, _SWATCH - 1, _SWATCH)
    for ch, colour in terrain_colours(world).items():
        passers = (
            [t for i, t in enumerate(world.types) if ch in world.type_passes[i]] if world.type_passes else []
        )
        name = "".join(c if c in _FONT else "-" for c in world.scenario.terrain.get(ch, ch))
        swatch = [*_layer(block, GRID_COLOUR), *_layer(inner, colour)]
        entries.append((swatch, f"{name}: {'/'.join(passers) or 'nobody'}"))
    entries.append((_layer(_circle_mask(_SWATCH / 2, _SWATCH), EXIT_COLOUR), "exit"))
    if any(world.obstacle):
        entries.append((_layer(block, OBSTACLE_COLOUR), "wall"))
    if any(ev.kind == "debris" for ev in world.scenario.events):
        entries.append((_layer(block, DEBRIS_COLOUR), "debris"))
    return entries


def _who_clears(world: World, kind: int) -> str:
    types = [world.types[t] for t in clearing_types(world, kind)]
    needs, order, within = world.needs[kind], world.order[kind], world.within[kind]
    if not types:
        who = "nobody"
    elif needs == 1:
        who = "/".join(types)
    elif order:
        who = ">".join(world.types[t] for t in order)
    elif needs == len(types):
        who = "+".join(types)
    else:
        who = f"{needs} of {'/'.join(types)}"
    return f"{who} in {within}" if within else who


def _swatch_square(colour: Colour) -> Sprite:
    return [
        *_layer(np.ones((_SWATCH, _SWATCH), bool), OUTLINE_COLOUR),
        *_layer(_box_mask(_OUTLINE, _SWATCH - _OUTLINE, _OUTLINE, _SWATCH - _OUTLINE, _SWATCH), colour),
    ]


def _kind_swatch(world: World, kind: int) -> Sprite:
    """A kind's shape in small: hatched rubble, a black circle, or an outlined triangle."""
    colour = kind_colour(world, kind)
    if world.blocking[kind]:
        y, x = np.mgrid[0:_SWATCH, 0:_SWATCH]
        block = np.ones((_SWATCH, _SWATCH), bool)
        return [*_layer(block, colour), *_layer((x + y) % 6 < 2, RUBBLE_HATCH_COLOUR)]
    if world.needs[kind] >= 2:
        return _layer(_circle_mask(_SWATCH / 2, _SWATCH), colour)
    triangle = _triangle_mask(0, _SWATCH)
    return [*_layer(triangle, OUTLINE_COLOUR), *_layer(_erode(triangle), colour)]


def _legend_strip(world: World) -> np.ndarray:
    """The strip below the map: entries left to right, wrapped onto three lines; entries that
    do not fit are left out, and ``...`` ends the last line."""
    width = world.cols * CELL
    placed: list[tuple[Sprite, np.ndarray, int, int]] = []  # sprite, label, line, x
    line, x = 0, _LEGEND_MARGIN
    for sprite, text in _legend_entries(world):
        label = text_mask(text, _LEGEND_SCALE)
        size = _SWATCH + 4 + label.shape[1]
        if x > _LEGEND_MARGIN and x + size > width - _LEGEND_MARGIN:
            line, x = line + 1, _LEGEND_MARGIN
        placed.append((sprite, label, line, x))
        x += size + _LEGEND_GAP
    shown = [p for p in placed if p[2] < _LEGEND_LINES]
    more = text_mask("...", _LEGEND_SCALE)
    last = _LEGEND_LINES - 1
    if len(shown) < len(placed):
        while shown and shown[-1][2] == last and _end(shown[-1]) + _LEGEND_GAP + more.shape[1] > width:
            shown.pop()
    strip = np.empty((LEGEND_HEIGHT, width, 3), np.uint8)
    strip[:] = BACKGROUND
    strip[0, :] = GRID_COLOUR
    for sprite, label, line, x in shown:
        top = _line_top(line)
        for mask, colour in sprite:
            _paint_clipped(strip, top + 2, x, mask, colour)
        _paint_clipped(strip, top + 3, x + _SWATCH + 4, label, INK)
    if len(shown) < len(placed):
        x = _end(shown[-1]) + _LEGEND_GAP if shown and shown[-1][2] == last else _LEGEND_MARGIN
        _paint_clipped(strip, _line_top(last) + 3, x, more, INK)
    strip.setflags(write=False)
    return strip


def _line_top(line: int) -> int:
    return 1 + (LEGEND_HEIGHT - 1 - _LEGEND_LINES * _LEGEND_LINE) // 2 + line * _LEGEND_LINE


def _end(placed: tuple[Sprite, np.ndarray, int, int]) -> int:
    return placed[3] + _SWATCH + 4 + placed[1].shape[1]


def _paint_clipped(image: np.ndarray, top: int, left: int, mask: np.ndarray, colour: Any) -> None:
    """Paint ``mask`` at (``top``, ``left``) of ``image``, cut at its edges."""
    h = min(mask.shape[0], image.shape[0] - top)
    w = min(mask.shape[1], image.shape[1] - left)
    if h > 0 and w > 0:
        image[top : top + h, left : left + w][mask[:h, :w]] = colour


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
