"""The colours of a frame: who does what reads from them without a legend.

Agent types are coloured in order of first appearance (the paper's yellow ``H`` and green
``M``, then a palette); a target kind cleared by one type alone is a shade of that type's
colour, a kind any of several types clears alone grey, a joint kind black and rubble
orange-brown. Terrain is coloured by what it means (:data:`TERRAIN_MEANINGS`,
:func:`terrain_colours`).
"""

from __future__ import annotations

import string

from hadq_env.core import World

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
