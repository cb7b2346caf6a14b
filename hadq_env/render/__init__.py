"""Drawing: ``ansi`` text and ``rgb_array`` frames in pure numpy; a pygame window for
``human`` (pygame is imported only when a window opens).

The look follows the paper's tkinter scene (section IV): 40 px cells, agent types as
squares (first type yellow, second green), target kinds as triangles, joint targets
(``needs >= 2``) as black circles, obstacles as black blocks and the exit as a blue circle.
So that a picture reads without a legend, colours say who does what: a kind cleared by one
type alone is a triangle in a shade of that type's colour (distinct shades when the type
clears several kinds), a kind any of several types clears alone a grey triangle; every
agent carries its type letter and index (``H0``), every target its kind letter. Letters
come from a 5 x 7 pixel font of this package, so frames are the same pixels everywhere.

A frame is drawn in layers, bottom to top: the static background (grid, terrain, walls,
exit), then :data:`LAYERS` (changed obstacles, targets, agents, the selection ring, the
progress pips), each a function of a :class:`Scene`; :mod:`~hadq_env.render.frame` tells
how to add one. Terrain is coloured by what it means (:data:`TERRAIN_MEANINGS`,
:func:`terrain_colours`). With ``legend=True`` a strip of :data:`LEGEND_HEIGHT` px below
the map names every type and kind and who clears it, and every terrain and who passes it
(see :func:`legend_items`).

The modules, bottom up (each imports only modules above it here):

- :mod:`~hadq_env.render.colours`: the palette, agent, kind and terrain colours;
- :mod:`~hadq_env.render.font`: the 5 x 7 font (:func:`text_mask`);
- :mod:`~hadq_env.render.sprites`: the masks and sprites of one cell (:func:`glyph_mask`);
- :mod:`~hadq_env.render.legend`: the legend strip (:func:`legend_items`);
- :mod:`~hadq_env.render.frame`: :class:`Scene`, the layers and :func:`rgb_array`;
- :mod:`~hadq_env.render.text_map`: the ``ansi`` text map (:func:`ansi`), on the core alone;
- :mod:`~hadq_env.render.window`: the pygame :class:`Window`, on nothing of the package.
"""

from __future__ import annotations

# The public names (``__all__``), and beside them the other public names of the package.
from hadq_env.render.colours import (  # noqa: F401
    AGENT_COLOURS,
    BACKGROUND,
    DEBRIS_COLOUR,
    EXIT_COLOUR,
    GRID_COLOUR,
    INK,
    JOINT_COLOUR,
    JOINT_LABEL_COLOUR,
    OBSTACLE_COLOUR,
    OUTLINE_COLOUR,
    RUBBLE_COLOUR,
    RUBBLE_HATCH_COLOUR,
    SELECTED_COLOUR,
    SHARED_COLOUR,
    TERRAIN_MEANINGS,
    TERRAIN_PALETTE,
    TERRAIN_WORDS,
    Colour,
    agent_colour,
    clearing_types,
    kind_colour,
    shade,
    terrain_colour,
    terrain_colours,
)
from hadq_env.render.font import text_mask
from hadq_env.render.frame import LAYERS, UNDISCOVERED, Layer, Scene, rgb_array  # noqa: F401
from hadq_env.render.legend import LEGEND_HEIGHT, legend_items
from hadq_env.render.sprites import CELL, PIP_DIAMETER, Sprite, glyph_mask  # noqa: F401
from hadq_env.render.text_map import UNDISCOVERED_CHAR, ansi  # noqa: F401
from hadq_env.render.window import Window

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
