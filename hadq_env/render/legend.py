"""The legend strip below the map (``legend=True``): every type and kind and who clears
it, every terrain and who passes it (see :func:`legend_items`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from hadq_env.core import World
from hadq_env.render.colours import (
    BACKGROUND,
    DEBRIS_COLOUR,
    EXIT_COLOUR,
    GRID_COLOUR,
    INK,
    OBSTACLE_COLOUR,
    OUTLINE_COLOUR,
    RUBBLE_HATCH_COLOUR,
    Colour,
    agent_colour,
    clearing_types,
    kind_colour,
    terrain_colours,
)
from hadq_env.render.font import _FONT, text_mask
from hadq_env.render.sprites import (
    _OUTLINE,
    CELL,
    Sprite,
    _box_mask,
    _circle_mask,
    _erode,
    _layer,
    _triangle_mask,
)

LEGEND_HEIGHT = 64  # px below the map with ``legend=True``: three lines of 20 px and a margin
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
