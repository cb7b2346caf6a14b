"""The static side of the rules: the constants of moves and events, and the :class:`World`
of tables compiled once from one layout of a :class:`~hadq_env.scenario.Scenario`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np

from hadq_env.scenario import Layout, Scenario

UP, DOWN, LEFT, RIGHT, STAY = 0, 1, 2, 3, 4
MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1), (0, 0))
NO_CELL = -1


class Event(IntEnum):
    """What happened to one agent in one step; each event pays one row of the reward table."""

    NONE = 0  # after reset
    MOVE = 1  # moved, nothing else happened (includes repeated visits)
    STAY = 2  # chose to stay
    BUMP = 3  # moved into a wall, an obstacle or the boundary
    COLLISION = 4  # blocked by, or run into by, another agent
    CLEAR = 5  # counted visit that removed a target
    PARTIAL = 6  # paid partial help to a target of a kind it cannot clear
    VISIT = 7  # counted visit to a needs>=2 target that did not remove it yet
    EXIT = 8  # reached the exit and left the grid
    JOIN = 9  # entered the grid at the end of this step (reward 0)
    LEAVE = 10  # recalled at the end of this step: left the grid, keeps this step's reward
    INACTIVE = 11  # not on the grid in this step (fixed roster: not joined yet, exited or recalled)


Outcome = tuple[Event, int, float]
_INACTIVE = Event.INACTIVE  # speed trick: an enum attribute lookup costs more than the list it fills


@dataclass(frozen=True)
class WorldEventSpec:
    """One world event compiled against a world: cells as indices, kinds and types as
    indices, and the agent slots of a ``join`` (one per possible firing)."""

    kind: str  # "spawn", "debris", "open", "join" or "leave"
    at: int | None
    rate: float | None
    count: int  # how many times it may apply (1 for ``at``)
    until: int | None
    cell: int  # NO_CELL: a random eligible cell (join: its entry cell is always fixed)
    target_kind: int  # spawn: kind index, else -1
    slots: tuple[int, ...]  # spawn: target slots; join: agent indices, in firing order
    leave_agent: int  # leave by id: agent index, else -1
    leave_type: int  # leave by type: type index, else -1


@dataclass(frozen=True, eq=False)
class World:
    """Static tables compiled once from one layout. Cells are numbered ``row * cols + col``.
    Agents are the map's agents in reading order, then one per possible ``join`` (event
    order); targets ("slots") are the layout's targets in reading order, then one per
    possible ``spawn`` (event order, cell ``NO_CELL`` until it spawns)."""

    scenario: Scenario
    rows: int
    cols: int
    n_actions: int
    types: tuple[str, ...]
    kinds: tuple[str, ...]
    agent_type: tuple[int, ...]
    starts: tuple[int, ...]  # per agent: start cell (joiners: entry cell)
    n_map_agents: int
    exit_cell: int
    target_cell: tuple[int, ...]  # per slot: cell at reset (NO_CELL for spawn slots)
    target_kind: tuple[int, ...]  # per slot
    n_fixed_targets: int
    target_at: tuple[int, ...]  # per cell: fixed target index or NO_CELL
    next_cell: tuple[tuple[int, ...], ...]  # per cell, per action: destination or NO_CELL (bump)
    obstacle: tuple[bool, ...]  # per cell, the layout's obstacles
    counts_for: tuple[tuple[bool, ...], ...]  # [type][kind]: visit counts towards clearing
    needs: tuple[int, ...]  # per kind
    order: tuple[tuple[int, ...], ...]  # per kind: the type indices of its order (empty: any order)
    within: tuple[int, ...]  # per kind: the window of its counted visits in steps (0: none)
    blocking: tuple[bool, ...]  # per kind: rubble, impassable while present
    find: tuple[tuple[float, ...], ...]  # [type][kind]
    distance: tuple[float, ...]  # per cell: Euclidean distance to the exit
    outcome: tuple[tuple[Outcome, ...], ...]  # per cell, per action (stay always last)
    """Speed trick: ``(event, destination, reward)`` if no agent, target or exit interferes,
    shaping included, so that the common step (a plain move, stay or bump) is one lookup."""
    rule_cells: frozenset[int]
    """The fixed target cells and the exit: a step whose movers reach none skips the rule phases."""
    world_events: tuple[WorldEventSpec, ...] = ()  # the scenario's ``events``, compiled
    layout_index: int = -1  # the layout played (-1: the scenario's fixed layout)
    entry_cells: frozenset[int] = field(default=frozenset())  # map starts and joiners' entry cells
    terrain: tuple[int, ...] = ()  # per cell: 0 plain, else 1 + index into ``terrain_chars`` (empty: none)
    terrain_chars: tuple[str, ...] = ()  # the scenario's terrain characters, sorted
    typed: bool = False
    """Some type passes terrain or obstacles: moves read the per-type tables below."""
    type_next_cell: tuple[tuple[tuple[int, ...], ...], ...] = ()  # [type][cell][action], when typed
    type_outcome: tuple[tuple[tuple[Outcome, ...], ...], ...] = ()  # [type][cell][action], when typed
    type_passes: tuple[frozenset[str], ...] = ()  # per type: the characters of its ``passes``
    hidden: bool = False  # ``hidden_targets``: observations show discovered targets only
    sense: tuple[int, ...] = ()  # per type: its sensing radius (Chebyshev; the whole grid for None)
    sensed: tuple[tuple[int, ...], ...] = ()
    """With hidden targets, [type][cell]: bitmask of the cells an agent of that type on that
    cell senses (bit ``c`` for cell ``c``), so discovery is one ``&`` per agent."""
    type_needs: tuple[tuple[int, ...], ...] = ()
    """Per kind: per type the count of a ``needs`` mapping (empty for a number)."""
    type_agents: tuple[int, ...] = ()  # per type: bitmask of its agents (joiners included)
    team: bool = False  # ``reward_mode="team"``

    @classmethod
    def from_scenario(cls, scenario: Scenario, layout: Layout | None = None, layout_index: int = -1) -> World:
        """The world of ``layout`` (default: the scenario's fixed layout, ``scenario.parsed``),
        compiled in steps: the moves, the agents and targets (world events add slots to
        both), the kinds, then what agents sense."""
        p = layout if layout is not None else scenario.parsed
        moves = _compile_moves(scenario, p)
        fixed_cells = [r * p.cols + c for r, c in p.targets]
        agent_type = [p.types.index(t) for t in p.agent_types]
        starts = [r * p.cols + c for r, c in p.agent_starts]
        target_kind = [scenario.kinds.index(k) for k in p.target_kinds]
        specs = _compile_events(scenario, p, agent_type, starts, target_kind)
        target_at = [NO_CELL] * (p.rows * p.cols)
        for j, cell in enumerate(fixed_cells):
            target_at[cell] = j
        return cls(
            scenario=scenario,
            rows=p.rows,
            cols=p.cols,
            types=p.types,
            kinds=scenario.kinds,
            agent_type=tuple(agent_type),
            starts=tuple(starts),
            n_map_agents=len(p.agent_starts),
            target_cell=tuple(fixed_cells + [NO_CELL] * (len(target_kind) - len(fixed_cells))),
            target_kind=tuple(target_kind),
            n_fixed_targets=len(fixed_cells),
            target_at=tuple(target_at),
            rule_cells=frozenset((*fixed_cells, moves["exit_cell"])),
            world_events=tuple(specs),
            layout_index=layout_index,
            entry_cells=frozenset(starts),
            type_agents=tuple(
                sum(1 << i for i, ty in enumerate(agent_type) if ty == t) for t in range(len(p.types))
            ),
            team=scenario.reward_mode == "team",
            **moves,
            **_compile_kinds(scenario, p.types),
            **_compile_sensing(scenario, p),
        )

    @property
    def n_agents(self) -> int:
        return len(self.starts)

    @property
    def n_targets(self) -> int:
        """Target slots: the layout's targets, then one per possible spawn."""
        return len(self.target_kind)

    @property
    def n_cells(self) -> int:
        return self.rows * self.cols

    def action_mask(self, cell: int, type_index: int | None = None) -> tuple[int, ...]:
        """:func:`moves_mask` of ``cell``'s row of the move table (of ``type_index``'s, when
        types pass different cells), as a tuple: 1 for each action that is not a bump."""
        table = self.next_cell if type_index is None or not self.typed else self.type_next_cell[type_index]
        return tuple(moves_mask(table[cell]).tolist())


def _compile_moves(scenario: Scenario, p: Layout) -> dict[str, Any]:
    """The move tables of a layout: per cell and action the destination and the outcome if
    nothing interferes, per type too when some type passes terrain or obstacles."""
    rows, cols = p.rows, p.cols
    n_actions = 5 if scenario.allow_stay else 4
    obstacle = tuple(bool(p.obstacles[r, c]) for r in range(rows) for c in range(cols))
    terrain_chars = tuple(sorted(scenario.terrain))
    terrain: tuple[int, ...] = ()
    if p.terrain is not None:
        terrain = tuple(terrain_chars.index(str(ch)) + 1 if ch else 0 for ch in p.terrain.ravel().tolist())
    type_passes = tuple(frozenset(scenario.passes(t)) for t in p.types)
    blocked = _blocked(obstacle, terrain, terrain_chars, frozenset())  # terrain: nobody's by default
    next_cell = tuple(_next_cells(rows, cols, blocked, cell, n_actions) for cell in range(rows * cols))
    er, ec = p.exit
    distance = tuple(math.hypot(r - er, c - ec) for r in range(rows) for c in range(cols))
    rewards = scenario.rewards
    outcome = tuple(
        _cell_outcomes(next_cell[cell], cell, distance, rewards.step, rewards.bump, scenario.shaping)
        for cell in range(rows * cols)
    )
    typed = any(type_passes)
    type_next_cell = tuple(
        tuple(
            _next_cells(rows, cols, _blocked(obstacle, terrain, terrain_chars, passes), cell, n_actions)
            for cell in range(rows * cols)
        )
        for passes in (type_passes if typed else ())
    )
    type_outcome = tuple(
        tuple(
            _cell_outcomes(table[cell], cell, distance, rewards.step, rewards.bump, scenario.shaping)
            for cell in range(rows * cols)
        )
        for table in type_next_cell
    )
    return {
        "n_actions": n_actions,
        "exit_cell": er * cols + ec,
        "next_cell": next_cell,
        "obstacle": obstacle,
        "distance": distance,
        "outcome": outcome,
        "terrain": terrain,
        "terrain_chars": terrain_chars,
        "typed": typed,
        "type_next_cell": type_next_cell,
        "type_outcome": type_outcome,
        "type_passes": type_passes,
    }


def _compile_events(
    scenario: Scenario, p: Layout, agent_type: list[int], starts: list[int], target_kind: list[int]
) -> list[WorldEventSpec]:
    """The scenario's world events against a layout, in order; each ``spawn`` adds its target
    slots to ``target_kind`` and each ``join`` its agents to ``agent_type`` and ``starts``."""
    types, kinds, cols = p.types, scenario.kinds, p.cols
    specs = []
    for ev in scenario.events:
        cell = NO_CELL if ev.cell is None else ev.cell[0] * cols + ev.cell[1]
        count = 1 if ev.at is not None else int(ev.count or 0)
        slots: tuple[int, ...] = ()
        kind_index = leave_agent = leave_type = -1
        if ev.kind == "spawn":
            kind_index = kinds.index(str(ev.target))
            slots = tuple(range(len(target_kind), len(target_kind) + count))
            target_kind.extend([kind_index] * count)
        elif ev.kind == "join":
            type_index = types.index(str(ev.agent_type))
            if cell == NO_CELL:
                cell = starts[agent_type.index(type_index)]
            slots = tuple(range(len(starts), len(starts) + count))
            agent_type.extend([type_index] * count)
            starts.extend([cell] * count)
        elif ev.kind == "leave":
            assert ev.agent is not None
            if ev.agent in types:
                leave_type = types.index(ev.agent)
            else:
                leave_agent = scenario.agent_ids.index(ev.agent)
        specs.append(
            WorldEventSpec(
                ev.kind, ev.at, ev.rate, count, ev.until, cell, kind_index, slots, leave_agent, leave_type
            )
        )
    return specs


def _compile_kinds(scenario: Scenario, types: tuple[str, ...]) -> dict[str, Any]:
    """Per target kind (and per type): who clears it, how many visits, in which order and
    window, whether it blocks, and what a visit pays."""
    kinds, specs, find = scenario.kinds, scenario.target_kinds, scenario.rewards.find
    return {
        "counts_for": tuple(tuple(t in specs[k].clear_by for k in kinds) for t in types),
        "needs": tuple(specs[k].total_needs for k in kinds),
        "order": tuple(tuple(types.index(t) for t in specs[k].order) for k in kinds),
        "within": tuple(specs[k].within or 0 for k in kinds),
        "blocking": tuple(specs[k].blocking for k in kinds),
        "find": tuple(tuple(find.get(t, {}).get(k, 0.0) for k in kinds) for t in types),
        "type_needs": tuple(
            () if isinstance(n, int) else tuple(int(n.get(t, 0)) for t in types)
            for n in (specs[k].needs for k in kinds)
        ),
    }


def _compile_sensing(scenario: Scenario, p: Layout) -> dict[str, Any]:
    """Hidden targets: per type its sensing radius and, per cell, the cells it senses."""
    big = p.rows + p.cols  # a Chebyshev radius that covers the grid
    radii = [scenario.sense_radius(t) for t in p.types]
    sense = tuple(big if radius is None else int(radius or 0) for radius in radii)
    hidden = scenario.hidden_targets
    sensed = tuple(_sensed(p.rows, p.cols, radius) for radius in sense) if hidden else ()
    return {"hidden": hidden, "sense": sense, "sensed": sensed}


WORLD_CACHE = 256  # layouts kept built per scenario (a level set of 200 fits)
_WORLDS = "_core_worlds"
"""The key, in a scenario's instance dict, of the worlds :func:`world_at` built from it. They are
kept with the scenario, as a cached property is, rather than in a table of the core keyed by
scenario: every world refers to its scenario, so such a table (a ``WeakKeyDictionary`` too)
would keep each scenario alive for good; kept with it, they go when it goes."""


def world_at(scenario: Scenario, index: int) -> World:
    """The world of layout ``index`` of ``scenario`` (``-1``: its fixed layout), built once
    and shared by every env of the process (the last :data:`WORLD_CACHE` layouts are kept)."""
    cache: dict[int, World] = vars(scenario).setdefault(_WORLDS, {})
    world = cache.get(index)
    if world is None:
        if len(cache) >= WORLD_CACHE:
            cache.pop(next(iter(cache)))
        layout = None if index < 0 else scenario.layout_at(index)
        world = cache[index] = World.from_scenario(scenario, layout, index)
    return world


def _sensed(rows: int, cols: int, radius: int) -> tuple[int, ...]:
    """Per cell, the bitmask of the cells within Chebyshev ``radius`` of it."""
    masks = []
    for cell in range(rows * cols):
        r, c = divmod(cell, cols)
        mask = 0
        for nr in range(max(0, r - radius), min(rows, r + radius + 1)):
            for nc in range(max(0, c - radius), min(cols, c + radius + 1)):
                mask |= 1 << (nr * cols + nc)
        masks.append(mask)
    return tuple(masks)


def moves_mask(next_cells: Any, blocked: Any = None) -> np.ndarray:
    """The one definition of an action mask: int8, 1 for each action whose move-table entry
    leads to a cell (``NO_CELL`` is a bump; ``stay`` leads to the agent's own cell), 0 where
    ``blocked`` (a move into present rubble the agent cannot clear). ``next_cells`` is one
    row of a move table or a whole batch of rows (any shape), ``blocked`` the same shape."""
    allowed = np.asarray(next_cells) != NO_CELL
    if blocked is not None:
        allowed &= ~np.asarray(blocked, bool)
    return allowed.astype(np.int8)


def _unshaped(base: float) -> float:
    """A reward without a move: ``base`` added to 0.0 as every reward is (``-0.0`` pays ``0.0``)."""
    return 0.0 + base


def _shaped(base: float, d0: float, d1: float, shaping: float) -> float:
    """``base`` plus the distance shaping of a move from distance ``d0`` to ``d1``, added to
    0.0 as every reward is (so a ``-0.0`` base pays ``0.0``)."""
    r = base
    if shaping:
        if d1 < d0:
            r += shaping
        elif d1 > d0:
            r -= shaping
    return 0.0 + r


def _blocked(obstacle: Any, terrain: Sequence[int], chars: Sequence[str], passes: frozenset[str]) -> Any:
    """Per cell, whether a type that passes ``passes`` cannot enter it: obstacles (unless it
    passes ``"#"``) and terrain it does not pass. Without terrain or passes: ``obstacle``."""
    if not terrain and "#" not in passes:
        return obstacle
    over = "#" in passes
    cannot = [not (k and chars[k - 1] in passes) for k in terrain] if terrain else None
    return [
        (bool(obstacle[c]) and not over) or (cannot is not None and terrain[c] != 0 and cannot[c])
        for c in range(len(obstacle))
    ]


def _next_cells(rows: int, cols: int, obstacle: Any, cell: int, n_actions: int) -> tuple[int, ...]:
    r, c = divmod(cell, cols)
    row = []
    for dr, dc in MOVES[:n_actions]:
        nr, nc = r + dr, c + dc
        inside = 0 <= nr < rows and 0 <= nc < cols
        row.append(nr * cols + nc if inside and not obstacle[nr * cols + nc] else NO_CELL)
    return tuple(row)


def _cell_outcomes(
    dests: tuple[int, ...], cell: int, distance: tuple[float, ...], step: float, bump: float, shaping: float
) -> tuple[Outcome, ...]:
    plain: list[Outcome] = []
    for dest in dests[:STAY]:
        if dest == NO_CELL:
            plain.append((Event.BUMP, cell, _unshaped(bump)))
        else:
            plain.append((Event.MOVE, dest, _shaped(step, distance[cell], distance[dest], shaping)))
    plain.append((Event.STAY, cell, _unshaped(step)))  # also without allow_stay
    return tuple(plain)
