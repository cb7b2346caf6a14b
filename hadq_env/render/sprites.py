"""The pictures of one 40 px cell, as :data:`Sprite` layers of masks and colours: the
masks (circles, triangles, boxes) and the sprites of targets, agents, progress pips and the
selection ring."""

from __future__ import annotations

import numpy as np

from hadq_env.core import World
from hadq_env.render.colours import (
    JOINT_COLOUR,
    JOINT_LABEL_COLOUR,
    OUTLINE_COLOUR,
    RUBBLE_COLOUR,
    RUBBLE_HATCH_COLOUR,
    SELECTED_COLOUR,
    Colour,
    _ink,
    agent_colour,
    kind_colour,
)
from hadq_env.render.font import _glyph, text_mask

CELL = 40

# Cell geometry, in px from the cell's top-left corner.
PIP_DIAMETER = 10  # a counted visit: a disc 10 px across, 8 px of colour in a 1 px black ring
_PIP_FIRST = 6.0  # the first pip's centre, px from the cell's top and left edges
_PIP_PITCH = 9  # four pips side by side along the top of the cell, their rings touching
_SQUARE = (10, 36, 7, 33)  # agent square: rows 10..35, columns 7..32 (26 px), below the pips
_OUTLINE = 2  # dark border so yellow stays visible on white
_TRIANGLE_INSET = 5
_EXIT_RADIUS = 16
_JOINT_RADIUS = 14
_RUBBLE_INSET = 3
_SELECTED_WIDTH = 3
_JOINT_GLYPH_SCALE = 3  # a 5 x 7 glyph becomes 15 x 21 px, inside the joint circle
_LABEL_SCALE = 2  # target and agent letters: 10 x 14 px; an agent's index at scale 1

Sprite = list[tuple[np.ndarray, np.ndarray]]  # (mask bool, colour uint8 (3,)) layers, bottom first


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


def glyph_mask(letter: str) -> np.ndarray:
    """Where ``letter`` is drawn on a joint circle or rubble: ``bool (CELL, CELL)``, the 5 x 7
    glyph scaled by 3 and centred."""
    big = text_mask(letter, _JOINT_GLYPH_SCALE) if len(letter) == 1 else _glyph(letter)
    return _place(big, (CELL - big.shape[0]) // 2, (CELL - big.shape[1]) // 2)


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
