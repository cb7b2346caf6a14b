"""The rules of the rescue world (docs/rules.md), in one place.

Pure Python (plus NumPy for the event stream) with no PettingZoo, Gymnasium or pygame: a
:class:`World` holds the static tables compiled from one layout of a
:class:`~hadq_env.scenario.Scenario`, a :class:`State` everything that changes during an
episode, and :func:`step` advances every agent at once as a sequence of named phases that
read top to bottom like docs/rules.md. Every front (ParallelEnv, AEC, the batched env's
reference, the renderer, the baselines) reads the world through this module.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np

from hadq_env.scenario import Layout, Scenario

__all__ = [
    "MOVES",
    "NO_CELL",
    "STAY",
    "Event",
    "State",
    "World",
    "WorldEventSpec",
    "action_mask",
    "cut_cells",
    "debris_eligible",
    "draw_episode",
    "join_eligible",
    "moves_mask",
    "open_eligible",
    "reset",
    "spawn_eligible",
    "step",
    "world_at",
    "world_event_stream",
    "world_event_uniforms",
]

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
    quiet: bool = False
    """No world events and no timed kinds: a step that reaches no rule cell only counts the
    step, discovers and sums the team's rewards (:func:`quiet_end`)."""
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
        """The world of ``layout`` (default: the scenario's fixed layout, ``scenario.parsed``)."""
        p = layout if layout is not None else scenario.parsed
        rows, cols = p.rows, p.cols
        types = p.types
        kinds = scenario.kinds
        n_actions = 5 if scenario.allow_stay else 4
        obstacle = tuple(bool(p.obstacles[r, c]) for r in range(rows) for c in range(cols))
        terrain_chars = tuple(sorted(scenario.terrain))
        terrain: tuple[int, ...] = ()
        if p.terrain is not None:
            terrain = tuple(
                terrain_chars.index(str(ch)) + 1 if ch else 0 for ch in p.terrain.ravel().tolist()
            )
        type_passes = tuple(frozenset(scenario.passes(t)) for t in types)
        blocked = _blocked(obstacle, terrain, terrain_chars, frozenset())  # terrain: nobody's by default
        next_cell = tuple(_next_cells(rows, cols, blocked, cell, n_actions) for cell in range(rows * cols))
        fixed_cells = [r * cols + c for r, c in p.targets]
        target_at = [NO_CELL] * (rows * cols)
        for j, cell in enumerate(fixed_cells):
            target_at[cell] = j
        er, ec = p.exit
        exit_cell = er * cols + ec
        distance = tuple(math.hypot(r - er, c - ec) for r in range(rows) for c in range(cols))
        rewards = scenario.rewards
        outcome = tuple(
            _cell_outcomes(next_cell[cell], cell, distance, rewards.step, rewards.bump, scenario.shaping)
            for cell in range(rows * cols)
        )
        agent_type = [types.index(t) for t in p.agent_types]
        starts = [r * cols + c for r, c in p.agent_starts]
        target_kind = [kinds.index(k) for k in p.target_kinds]
        n_map_agents = len(starts)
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
        n_slots = len(target_kind)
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
        big = rows + cols  # a Chebyshev radius that covers the grid
        sense = tuple(
            big if scenario.sense_radius(t) is None else int(scenario.sense_radius(t) or 0) for t in types
        )
        spec_needs = [scenario.target_kinds[k].needs for k in kinds]
        type_needs = tuple(
            tuple(int(n.get(t, 0)) for t in types) if not isinstance(n, int) else () for n in spec_needs
        )
        type_agents = tuple(
            sum(1 << i for i, ty in enumerate(agent_type) if ty == t) for t in range(len(types))
        )
        return cls(
            scenario=scenario,
            rows=rows,
            cols=cols,
            n_actions=n_actions,
            types=types,
            kinds=kinds,
            agent_type=tuple(agent_type),
            starts=tuple(starts),
            n_map_agents=n_map_agents,
            exit_cell=exit_cell,
            target_cell=tuple(fixed_cells + [NO_CELL] * (n_slots - len(fixed_cells))),
            target_kind=tuple(target_kind),
            n_fixed_targets=len(fixed_cells),
            target_at=tuple(target_at),
            next_cell=next_cell,
            obstacle=obstacle,
            counts_for=tuple(tuple(t in scenario.target_kinds[k].clear_by for k in kinds) for t in types),
            needs=tuple(scenario.target_kinds[k].total_needs for k in kinds),
            order=tuple(tuple(types.index(t) for t in scenario.target_kinds[k].order) for k in kinds),
            within=tuple(scenario.target_kinds[k].within or 0 for k in kinds),
            blocking=tuple(scenario.target_kinds[k].blocking for k in kinds),
            find=tuple(tuple(rewards.find.get(t, {}).get(k, 0.0) for k in kinds) for t in types),
            distance=distance,
            outcome=outcome,
            rule_cells=frozenset((*fixed_cells, exit_cell)),
            world_events=tuple(specs),
            layout_index=layout_index,
            entry_cells=frozenset(starts),
            quiet=not specs and not any(scenario.target_kinds[k].within for k in kinds),
            terrain=terrain,
            terrain_chars=terrain_chars,
            typed=typed,
            type_next_cell=type_next_cell,
            type_outcome=type_outcome,
            type_passes=type_passes,
            hidden=scenario.hidden_targets,
            sense=sense,
            sensed=tuple(_sensed(rows, cols, radius) for radius in sense) if scenario.hidden_targets else (),
            type_needs=type_needs,
            type_agents=type_agents,
            team=scenario.reward_mode == "team",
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
        """1 for each action that is not a bump from ``cell`` (``stay`` is always 1), for an
        agent of ``type_index`` when types pass different cells."""
        table = self.next_cell if type_index is None or not self.typed else self.type_next_cell[type_index]
        return tuple(int(dest != NO_CELL) for dest in table[cell])


@dataclass
class State:
    """Everything that changes during an episode. ``present`` and the per-target ``visitors``
    / ``helpers`` are bitmasks (bit ``j`` = target slot ``j``; bit ``i`` = agent ``i``).
    ``obstacle``, ``next_cell`` and ``outcome`` start as the world's tables and are copied
    on the first ``debris`` or ``open``; ``version`` counts changes of obstacles, target
    cells and (in a step) discovered targets, so observation caches know when to rebuild."""

    t: int
    pos: list[int]
    active: list[bool]  # on the grid and in the episode: acts in the next step
    on_grid: list[bool]  # what observations and renders show (truncated agents stay drawn)
    present: int
    visitors: list[int]  # per target: agents whose visit counted towards clearing it
    helpers: list[int]  # per target: agents already paid for partial help
    events: list[Event]
    exited: list[bool] = field(default_factory=list)  # left through the exit
    left: list[bool] = field(default_factory=list)  # recalled by a ``leave`` event
    joined: list[bool] = field(default_factory=list)  # has entered the grid (map agents: at reset)
    fixed_roster: bool = False
    over: bool = False  # the episode has ended
    target_cell: list[int] = field(default_factory=list)  # per slot (NO_CELL: not spawned)
    target_at: list[int] = field(default_factory=list)  # per cell: the slot on it or NO_CELL
    rule_cells: set[int] = field(default_factory=set)  # the cells of present targets, and the exit
    rubble: dict[int, int] = field(default_factory=dict)  # cell -> slot of a present blocking target
    deadline: dict[int, int] = field(default_factory=dict)  # slot -> last step of its open window
    obstacle: Any = ()  # per cell (the world's tuple until changed, then a list)
    next_cell: Any = ()
    outcome: Any = ()
    type_next_cell: Any = ()  # per type, when typed (the world's until changed, then a list of tables)
    type_outcome: Any = ()
    discovered: int = -1  # bitmask of discovered slots (every bit, -1, without hidden targets)
    found: list[int] = field(default_factory=list)  # per agent: targets it discovered in this step
    hidden_cells: tuple[int, int, int] = (0, -1, 0)  # (hidden slots, version, their cells): a cache
    version: int = 0
    walls: int = 0  # counts changes of obstacles only (``version`` also counts spawns)
    wall_cells: list[int] = field(default_factory=list)  # the cells that changed, in order
    fired: list[int] = field(default_factory=list)  # per event: times it applied
    waiting: list[bool] = field(default_factory=list)  # per event: fired on a cell not yet eligible
    uniforms: list[list[list[float]]] = field(default_factory=list)  # [event][t][0: fire, 1: cell]

    def copy(self) -> State:
        new = State(**{f: getattr(self, f) for f in self.__dataclass_fields__})
        for name in ("pos", "active", "on_grid", "visitors", "helpers", "events", "exited", "left"):
            setattr(new, name, getattr(self, name).copy())
        for name in ("joined", "target_cell", "target_at", "fired", "waiting", "wall_cells"):
            setattr(new, name, getattr(self, name).copy())
        new.rule_cells = set(self.rule_cells)
        new.rubble = dict(self.rubble)
        new.deadline = dict(self.deadline)
        if isinstance(self.obstacle, list):
            new.obstacle, new.next_cell, new.outcome = (
                self.obstacle.copy(),
                self.next_cell.copy(),
                self.outcome.copy(),
            )
        if isinstance(self.type_next_cell, list):
            new.type_next_cell = [table.copy() for table in self.type_next_cell]
            new.type_outcome = [table.copy() for table in self.type_outcome]
        new.found = self.found.copy()
        return new


# ---------------------------------------------------------------------- reset


def world_event_stream(world: World, entropy: int) -> np.ndarray:
    """The event stream of one episode: ``u[k, t] = [fire, cell]``, uniforms in [0, 1) for
    event ``k`` at the end of step ``t`` (``t = 0``: at reset), drawn at once from
    ``default_rng(SeedSequence(entropy))`` as ``random((len(events), max_cycles + 1, 2))``."""
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    return rng.random((len(world.world_events), world.scenario.max_cycles + 1, 2))


def world_event_uniforms(world: World, entropy: int) -> list[list[list[float]]]:
    """:func:`world_event_stream` as nested lists (what :func:`step` reads); empty without events."""
    if not world.world_events:
        return []
    return world_event_stream(world, entropy).tolist()


def draw_episode(scenario: Scenario, rng: np.random.Generator, layout: int | None = None) -> tuple[int, int]:
    """The randomness contract of one episode, for every front: from the episode generator
    ``rng``, the layout index (``"per_episode"`` mode only; ``layout`` overrides it, the draw
    still happens; ``-1``: the fixed layout), then the event-stream entropy."""
    index = -1
    if scenario.layout_mode == "per_episode":
        if scenario.num_layouts is None:
            index = int(rng.integers(2**24))
        else:
            index = scenario.start_layout + int(rng.integers(scenario.num_layouts))
        if layout is not None:
            index = layout
    elif layout is not None:
        raise ValueError(
            "reset(options={'layout': ...}) needs layout_mode='per_episode'; this scenario's layout is fixed"
        )
    return index, int(rng.integers(2**63))


WORLD_CACHE = 256  # layouts kept built per scenario (a level set of 200 fits)


def world_at(scenario: Scenario, index: int) -> World:
    """The world of layout ``index`` of ``scenario`` (``-1``: its fixed layout), built once
    and shared by every env of the process (the last :data:`WORLD_CACHE` layouts are kept)."""
    cache = scenario._worlds
    world = cache.get(index)
    if world is None:
        if len(cache) >= WORLD_CACHE:
            cache.pop(next(iter(cache)))
        layout = None if index < 0 else scenario.layout_at(index)
        world = cache[index] = World.from_scenario(scenario, layout, index)
    return world


def reset(world: World, entropy: int = 0, *, fixed_roster: bool = False) -> State:
    """The first state of an episode: map agents on their starts, every layout target
    present, then the events with ``at=0`` (``entropy`` seeds the event stream)."""
    n = world.n_agents
    n_map = world.n_map_agents
    n_fixed = world.n_fixed_targets
    n_slots = world.n_targets
    on_map = [True] * n_map + [False] * (n - n_map)  # the map's agents, not the joiners
    state = State(
        t=0,
        pos=list(world.starts),
        active=on_map,
        on_grid=on_map.copy(),
        present=(1 << n_fixed) - 1,
        visitors=[0] * n_slots,
        helpers=[0] * n_slots,
        events=[Event.NONE] * n_map + [Event.INACTIVE] * (n - n_map),
        exited=[False] * n,
        left=[False] * n,
        joined=on_map.copy(),
        fixed_roster=fixed_roster,
        target_cell=list(world.target_cell),
        target_at=list(world.target_at),
        rule_cells=set(world.rule_cells),
        rubble=_fixed_rubble(world) if True in world.blocking else {},  # speed trick: most worlds have none
        obstacle=world.obstacle,
        next_cell=world.next_cell,
        outcome=world.outcome,
        type_next_cell=world.type_next_cell,
        type_outcome=world.type_outcome,
        discovered=0 if world.hidden else -1,
        found=[0] * n,
        fired=[0] * len(world.world_events),
        waiting=[False] * len(world.world_events),
        uniforms=world_event_uniforms(world, entropy),
    )
    if world.world_events:
        rewards = [0.0] * n
        apply_world_events(world, state, rewards, join_event=Event.NONE)
    if world.hidden:
        discover(world, state, None)  # reset pays nothing
    return state


def _fixed_rubble(world: World) -> dict[int, int]:
    """Cell -> slot of the layout's blocking targets."""
    fixed = world.target_cell[: world.n_fixed_targets]
    return {cell: j for j, cell in enumerate(fixed) if world.blocking[world.target_kind[j]]}


# ---------------------------------------------------------------------- one step


def step(world: World, state: State, actions: list[int]) -> tuple[list[float], list[bool], list[bool]]:
    """Advance every active agent at once, in place. ``actions[i]`` is agent ``i``'s action
    (ignored for inactive agents). Returns per-agent ``(rewards, terminated, truncated)``;
    the outcome of each agent is left in ``state.events``.

    The phases, in order: 1 intents (bumps, stays, work on rubble), 2 collisions, 3 moves,
    4 targets and 5 exit (only when a mover reached a rule cell or worked on rubble), then
    6 payouts, 7 world events and 8 the end of the step. The common step of a quiet world
    (nobody reached a rule cell) ends in :func:`quiet_end`, the one fast path."""
    exit_open = state.present == 0 or not world.scenario.exit_requires_clear  # at the start of the step
    events, rewards, dest, movers, crowded = intents(world, state, actions, exit_open)
    # Speed trick: rubble is rare, so ``intents`` does not look for it; this pass does.
    workers = work_on_rubble(world, state, events, rewards, dest, movers) if state.rubble else _NO_WORKERS
    if crowded and (movers or workers):
        movers = resolve_collisions(world, state, actions, events, rewards, dest, movers, exit_open)
    pos = state.pos
    # Speed trick: most steps reach no rule cell and work on no rubble (no ``before``, no phases 4-5).
    rule_step = bool(workers) or not state.rule_cells.isdisjoint(dest)
    before = pos.copy() if rule_step else pos
    for i in movers:  # phase 3: unblocked agents move
        pos[i] = dest[i]
    if not rule_step:
        if world.quiet:
            return quiet_end(world, state, events, rewards, movers)
        return finish_step(world, state, events, rewards, None, ())
    bonus = visit_targets(world, state, events, rewards, movers, workers, before)
    exiting = reach_exit(world, state, events, rewards, movers, before)
    return finish_step(world, state, events, rewards, bonus, exiting)


def intents(
    world: World, state: State, actions: list[int], exit_open: bool
) -> tuple[list[Event], list[float], list[int], list[int], bool]:
    """Phase 1. Each active agent's event, wanted cell and reward as if nothing else
    interfered (one lookup in the outcome tables, per type when typed); an agent whose wanted
    cell is not its own is a mover. Returns ``(events, rewards, dest, movers, crowded)``:
    ``dest`` the wanted cells (``NO_CELL`` for none), ``crowded`` False when no conflict is
    possible (the wanted cells but the open exit are distinct and hold no agent), so that
    the common step skips phase 2."""
    pos, active = state.pos, state.active
    n = len(pos)
    events = [_INACTIVE] * n
    rewards = [0.0] * n
    dest = [NO_CELL] * n
    movers = []
    free_cell = world.exit_cell if exit_open else NO_CELL
    wanted = set()
    crowded = False  # two movers want one cell
    outcome = state.outcome
    tables, agent_type = state.type_outcome, world.agent_type
    typed = world.typed
    for i in range(n):
        if active[i]:
            table = tables[agent_type[i]] if typed else outcome
            events[i], cell, rewards[i] = table[pos[i]][actions[i]]
            if cell != pos[i]:
                dest[i] = cell
                movers.append(i)
                if cell != free_cell:
                    crowded = crowded or cell in wanted
                    wanted.add(cell)
    return events, rewards, dest, movers, crowded or not wanted.isdisjoint(pos)


def quiet_end(
    world: World, state: State, events: list[Event], rewards: list[float], movers: list[int]
) -> tuple[list[float], list[bool], list[bool]]:
    """Phases 6-8 of the common step of a quiet world (no world events, no timed kinds;
    nobody reached a rule cell): the step counter, discovery (only a mover can sense a
    target nobody sensed before), the team sum, the end of the step."""
    state.t += 1
    state.events = events
    n = len(rewards)
    if world.hidden:
        key, version, cells = state.hidden_cells
        if key != state.present & ~state.discovered or version != state.version:
            cells = _hidden_cells(state)
        sensed, agent_type, pos = world.sensed, world.agent_type, state.pos
        if cells and any(sensed[agent_type[i]][pos[i]] & cells for i in movers):
            discover(world, state, rewards)
        elif any(state.found):
            state.found = [0] * n
    if world.team:  # ``_team_sum`` written out for the common step
        rewards = [sum(rewards)] * n if _INACTIVE not in events else _team_sum(rewards, events)
    if state.t < world.scenario.max_cycles and True in state.active:
        return rewards, [False] * n, [False] * n  # speed trick: ``end_of_step``'s first check inlined
    return end_of_step(world, state, rewards, (), ())


def finish_step(
    world: World,
    state: State,
    events: list[Event],
    rewards: list[float],
    bonus: list[float] | None,
    exiting: Sequence[int],
) -> tuple[list[float], list[bool], list[bool]]:
    """Phases 6-8 after the moves, targets and exit: payouts, the step counter, expired
    windows, world events, the end of the step."""
    if world.hidden:
        return _finish_hidden_step(world, state, events, rewards, bonus, exiting)
    if bonus is not None or world.scenario.reward_mode == "team":
        rewards = payouts(world, events, rewards, bonus)
    state.t += 1
    if state.deadline:
        expire_windows(state)
    state.events = events
    recalled: Sequence[int] = ()
    if world.world_events and not _episode_over(world, state):
        recalled = apply_world_events(world, state, rewards, join_event=Event.JOIN)
    return end_of_step(world, state, rewards, exiting, recalled)


def _finish_hidden_step(
    world: World,
    state: State,
    events: list[Event],
    rewards: list[float],
    bonus: list[float] | None,
    exiting: Sequence[int],
) -> tuple[list[float], list[bool], list[bool]]:
    """:func:`finish_step` with hidden targets: discovery comes after the world events (a
    spawned target can be found in the step it appears), and its reward before the team sum."""
    team = world.team
    took_part = events.copy() if team else []  # the events before joins and recalls change them
    if bonus is not None:
        rewards = [bonus[i] + rewards[i] for i in range(len(rewards))]
    state.t += 1
    if state.deadline:
        expire_windows(state)
    state.events = events
    recalled: Sequence[int] = ()
    if world.world_events and not _episode_over(world, state):
        recalled = apply_world_events(world, state, rewards, join_event=Event.JOIN)
    if state.present & ~state.discovered:
        discover(world, state, rewards)
    elif any(state.found):  # nothing left to discover: nobody discovered anything
        state.found = [0] * len(rewards)
    if team:
        rewards = _team_sum(rewards, took_part)
    return end_of_step(world, state, rewards, exiting, recalled)


def discover(world: World, state: State, rewards: list[float] | None) -> None:
    """Hidden targets: every present, undiscovered target within the sensing radius of an agent
    on the grid is discovered (for the whole team, for good). ``state.found[i]`` counts the
    targets agent ``i`` sees in this step; each adds ``rewards.discover`` to its reward
    (``rewards`` None: at reset, nothing is paid; a joiner is paid 0 in its join step)."""
    n = len(state.pos)
    found = [0] * n
    hidden = state.present & ~state.discovered
    if hidden:
        target_cell = state.target_cell
        cells = _hidden_cells(state)
        sensed, agent_type, pos, on_grid = world.sensed, world.agent_type, state.pos, state.on_grid
        for i in range(n):
            if on_grid[i] and sensed[agent_type[i]][pos[i]] & cells:
                seen = sensed[agent_type[i]][pos[i]] & cells
                for j in range(len(target_cell)):
                    if (hidden >> j) & 1 and (seen >> target_cell[j]) & 1:
                        found[i] += 1
                        state.discovered |= 1 << j
        if rewards is not None and state.discovered & hidden:
            state.version += 1  # what observations show changed (a reset rebuilds them anyway)
        pay = world.scenario.rewards.discover
        if rewards is not None and pay:
            for i, count in enumerate(found):
                if count and state.events[i] != Event.JOIN:
                    rewards[i] += count * pay
    state.found = found


def _hidden_cells(state: State) -> int:
    """The cells of the present, undiscovered targets as a bitmask (cached in the state)."""
    hidden = state.present & ~state.discovered
    key, version, cells = state.hidden_cells
    if key != hidden or version != state.version:
        cells = 0
        for j, cell in enumerate(state.target_cell):
            if (hidden >> j) & 1:
                cells |= 1 << cell
        state.hidden_cells = (hidden, state.version, cells)
    return cells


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


_NO_WORKERS: tuple[tuple[int, int], ...] = ()  # the workers of a step without rubble


def work_on_rubble(
    world: World, state: State, events: list[Event], rewards: list[float], dest: list[int], movers: list[int]
) -> list[tuple[int, int]]:
    """Phase 1, with present rubble. A move into present rubble is a bump for a type that
    cannot clear its kind, and work on it from where the agent stands for one that can
    (``STAY`` until the target phase counts its visit). Such agents leave ``movers`` (in
    place) and their ``dest`` is ``NO_CELL``; returns the (agent, rubble slot) of the workers."""
    rubble = state.rubble
    workers: list[tuple[int, int]] = []
    into_rubble = [i for i in movers if dest[i] in rubble]
    for i in into_rubble:
        slot = rubble[dest[i]]
        dest[i] = NO_CELL
        if world.counts_for[world.agent_type[i]][world.target_kind[slot]]:
            events[i], rewards[i] = Event.STAY, _unshaped(world.scenario.rewards.step)
            workers.append((i, slot))
        else:
            events[i], rewards[i] = Event.BUMP, _unshaped(world.scenario.rewards.bump)
    if into_rubble:
        movers[:] = [i for i in movers if dest[i] != NO_CELL]
    return workers


def resolve_collisions(
    world: World,
    state: State,
    actions: list[int],
    events: list[Event],
    rewards: list[float],
    dest: list[int],
    movers: list[int],
    exit_open: bool,
) -> list[int]:
    """Phase 2. Blocked movers stay put with ``COLLISION``; so does an agent standing still
    (but not one that bumped) that a blocked mover runs into. Moves onto the open exit never
    conflict: agents leave the grid there. Returns the movers that still move."""
    pos = state.pos
    blocked = blocked_movers(pos, state.active, dest, movers, exit_open, world.exit_cell)
    if not blocked:
        return movers
    collision = _unshaped(world.scenario.rewards.collision)
    for i in blocked:
        events[i] = Event.COLLISION
        rewards[i] = collision
        dest[i] = NO_CELL
    occupant = {state.pos[i]: i for i in range(len(state.pos)) if state.active[i]}
    for i in blocked:
        table = state.type_next_cell[world.agent_type[i]] if world.typed else state.next_cell
        j = occupant.get(table[state.pos[i]][actions[i]], -1)
        if j >= 0 and dest[j] == NO_CELL and events[j] != Event.BUMP:
            events[j] = Event.COLLISION  # run into while standing still
            rewards[j] = collision
    return [i for i in movers if dest[i] != NO_CELL]


def blocked_movers(
    pos: list[int], active: list[bool], dest: list[int], movers: list[int], exit_open: bool, exit_cell: int
) -> list[int]:
    """Movers that must stay put, in O(N log N): several into one cell, swaps, then "blocked"
    propagated backwards from every agent that stands still through a map
    cell -> movers that want it. A move onto the open exit neither blocks nor is blocked."""
    free_cell = exit_cell if exit_open else NO_CELL
    wanting: dict[int, list[int]] = {}
    for i in movers:
        if dest[i] != free_cell:
            wanting.setdefault(dest[i], []).append(i)
    occupant = {pos[i]: i for i in range(len(pos)) if active[i]}
    moving = [False] * len(pos)
    for i in movers:
        moving[i] = True
    stuck: list[int] = []
    for cell, want in wanting.items():
        if len(want) > 1:
            stuck.extend(want)  # several movers into one cell
        else:
            i = want[0]
            j = occupant.get(cell, -1)
            if j >= 0 and moving[j] and dest[j] == pos[i] and dest[j] != free_cell:
                stuck.append(i)  # a swap (a leaver through the open exit is not in ``wanting``)
    for i in stuck:
        moving[i] = False
    # Every agent that stands still blocks the movers that want its cell, and so on (in any
    # order: speed trick, a list as the stack costs less than a deque for the few agents of most steps).
    standing = [i for i in range(len(pos)) if active[i] and not moving[i]]
    while standing:
        j = standing.pop()
        for i in wanting.get(pos[j], ()):
            if moving[i]:
                moving[i] = False
                stuck.append(i)
                standing.append(i)
    return sorted(set(stuck))


def visit_targets(
    world: World,
    state: State,
    events: list[Event],
    rewards: list[float],
    movers: list[int],
    workers: Sequence[tuple[int, int]],
    before: list[int],
) -> list[float] | None:
    """Phase 4. Counted visits, removals and partial help of the movers that reached a
    present target and of the agents working on rubble, in ``possible_agents`` order.
    Returns the ``clear`` joint payouts to the other visitors, if any."""
    visits = []
    for i in movers:
        j = state.target_at[state.pos[i]]
        if j != NO_CELL and (state.present >> j) & 1:
            visits.append((i, j))
    if workers:
        visits = sorted([*visits, *workers])
    bonus: list[float] | None = None
    worker_ids = {i for i, _ in workers} if workers else ()  # speed trick: no set for a step without workers
    for i, j in visits:
        if (state.present >> j) & 1:  # rubble removed by an earlier worker leaves the others as they are
            bonus = _visit(world, state, events, rewards, before, i, j, i in worker_ids, bonus)
    return bonus


def _visit(
    world: World,
    state: State,
    events: list[Event],
    rewards: list[float],
    before: list[int],
    i: int,
    j: int,
    worker: bool,
    bonus: list[float] | None,
) -> list[float] | None:
    """Agent ``i``'s visit to present target slot ``j``. A visit counts if the agent's type
    clears the kind, the agent has no counted visit to it yet, and (for an ordered kind) its
    type is the next of the order; a visit that does not count is paid as the agent's move
    or stay. A type that cannot clear the kind gives partial help."""
    scn = world.scenario
    ty = world.agent_type[i]
    kind = world.target_kind[j]
    bit = 1 << i
    if world.counts_for[ty][kind]:
        counted = state.visitors[j]
        order = world.order[kind]
        if counted & bit or (order and order[counted.bit_count()] != ty):
            return bonus  # a repeated or out-of-order visit counts for nothing
        per_type = world.type_needs[kind]
        if per_type and (counted & world.type_agents[ty]).bit_count() >= per_type[ty]:
            return bonus  # its type's count is already met
        if not counted and world.within[kind]:
            state.deadline[j] = state.t + 1 + world.within[kind]  # this is step t + 1
        state.visitors[j] = counted | bit
        if worker:
            rewards[i] = _unshaped(scn.rewards.step)  # a counted visit, not a collision
        needs = world.needs[kind]
        if state.visitors[j].bit_count() >= needs:
            _remove_target(state, j)
            events[i] = Event.CLEAR
            if needs > 1 and scn.joint_payout == "clear":
                if bonus is None:
                    bonus = [0.0] * len(state.pos)
                for k in range(len(state.pos)):
                    if k != i and state.active[k] and (state.visitors[j] >> k) & 1:
                        bonus[k] += world.find[world.agent_type[k]][kind]
        else:
            events[i] = Event.VISIT
            if scn.joint_payout != "visit":
                return bonus  # paid as a move
    else:
        if scn.partial_once and state.helpers[j] & bit:
            return bonus
        state.helpers[j] |= bit
        events[i] = Event.PARTIAL
    cell = state.pos[i]
    rewards[i] = _shaped(world.find[ty][kind], world.distance[before[i]], world.distance[cell], scn.shaping)
    return bonus


def _remove_target(state: State, j: int) -> None:
    state.present &= ~(1 << j)
    state.deadline.pop(j, None)
    cell = state.target_cell[j]
    state.rule_cells.discard(
        cell
    )  # speed trick: later visits to its cell skip phases 4-5 (one target per cell)
    if state.rubble.get(cell) == j:
        del state.rubble[cell]


def expire_windows(state: State) -> None:
    """After phase 6: a timed target not removed by the last step of its window loses its
    progress (its counted visitors are forgotten; partial help stays paid) and waits for a
    new first visit."""
    for j, last in list(state.deadline.items()):
        if state.t >= last:
            del state.deadline[j]
            state.visitors[j] = 0


def reach_exit(
    world: World,
    state: State,
    events: list[Event],
    rewards: list[float],
    movers: list[int],
    before: list[int],
) -> list[int]:
    """Phase 5. Movers on the exit leave the grid if it is open now (after this step's
    removals); returns them."""
    if world.exit_cell not in state.pos or not _exit_open(world, state):
        return []  # speed trick: most visits to a rule cell are to a target, so nobody is on the exit
    scn = world.scenario
    exiting = [i for i in movers if state.pos[i] == world.exit_cell]
    for i in exiting:
        events[i] = Event.EXIT
        d0, d1 = world.distance[before[i]], world.distance[world.exit_cell]
        rewards[i] = _shaped(scn.rewards.exit, d0, d1, scn.shaping)
        state.active[i] = False
        state.on_grid[i] = False
        state.exited[i] = True
    return exiting


def payouts(
    world: World, events: list[Event], rewards: list[float], bonus: list[float] | None
) -> list[float]:
    """Phase 6. Joint payouts on top of the base rewards, then the team sum over the agents
    that took part in this step (an ``INACTIVE`` agent gets 0)."""
    n = len(rewards)
    if bonus is not None:
        rewards = [bonus[i] + rewards[i] for i in range(n)]
    if world.scenario.reward_mode == "team":
        rewards = _team_sum(rewards, events)
    return rewards


def _team_sum(rewards: list[float], events: list[Event]) -> list[float]:
    """Every agent that took part in the step (its event at the start of the payouts is not
    ``INACTIVE``) gets the sum of their rewards; the others 0."""
    total = sum(rewards)  # an agent that took no part has 0.0 here, which changes no sum
    if _INACTIVE not in events:
        return [total] * len(rewards)
    return [0.0 if e == _INACTIVE else total for e in events]


def end_of_step(
    world: World, state: State, rewards: list[float], exiting: Sequence[int], recalled: Sequence[int]
) -> tuple[list[float], list[bool], list[bool]]:
    """Phase 8, truncation and the end of the episode. Dynamic roster: an agent that exited
    is terminated, a recalled one truncated, and at the end every agent still in the episode
    is truncated. Fixed roster: nobody is done before the end; then every agent that exited
    is terminated and every other one truncated, in the same step."""
    n = len(state.pos)
    terminated = [False] * n
    truncated = [False] * n
    if not (exiting or recalled) and state.t < world.scenario.max_cycles and True in state.active:
        return rewards, terminated, truncated  # speed trick: the common step, nobody is done
    state.over = _episode_over(world, state)
    if state.fixed_roster:
        if state.over:
            terminated = state.exited.copy()
            truncated = [not e for e in state.exited]
    else:
        for i in exiting:
            terminated[i] = True
        for i in recalled:
            truncated[i] = True
        if state.over:
            for i in range(n):
                if state.active[i]:
                    truncated[i] = True
    if state.over:
        state.active = [False] * n
    return rewards, terminated, truncated


def _episode_over(world: World, state: State) -> bool:
    """After ``max_cycles`` steps; or when no agent is on the grid (fixed roster: and no
    join can still happen; dynamic roster: pending joins are dropped)."""
    if state.t >= world.scenario.max_cycles:
        return True
    if True in state.active:
        return False
    return not state.fixed_roster or not _join_pending(world, state)


def _join_pending(world: World, state: State) -> bool:
    """A ``join`` that can still apply at the end of this or a later step."""
    t, last = state.t, world.scenario.max_cycles - 1
    for k, ev in enumerate(world.world_events):
        if ev.kind != "join" or state.fired[k] >= ev.count:
            continue
        if state.waiting[k]:
            return True
        if ev.at is not None:
            if t <= ev.at <= last:
                return True
        elif ev.until is None or ev.until >= t:
            return True
    return False


# ---------------------------------------------------------------------- world events


def apply_world_events(world: World, state: State, rewards: list[float], join_event: Event) -> list[int]:
    """Phase 7, the world events due at the end of step ``state.t`` (``t = 0``: at reset),
    in the order of ``scenario.events``. Returns the agents recalled in this step.

    Contract (the batched env mirrors it): event ``k`` with ``at`` is due at step ``at``;
    with ``rate`` at every step ``t >= 1`` (up to ``until``) with ``u[k][t][0] < rate``,
    while it has applied fewer than ``count`` times. A due event on a fixed cell that is not
    eligible waits, and applies at the end of the first later step in which the cell is
    eligible (a waiting event draws nothing). A due event on a random cell takes
    ``eligible[int(u[k][t][1] * len(eligible))]``, ``eligible`` in reading order; with no
    eligible cell it is skipped and does not count."""
    t = state.t
    recalled: list[int] = []
    joined: list[int] = []
    for k, ev in enumerate(world.world_events):
        if state.fired[k] >= ev.count:
            continue
        if state.waiting[k]:
            due = True
        elif ev.at is not None:
            due = ev.at == t
        else:
            assert ev.rate is not None
            due = t >= 1 and (ev.until is None or t <= ev.until) and state.uniforms[k][t][0] < ev.rate
        if not due:
            continue
        if ev.kind == "leave":
            i = _leaving_agent(world, state, ev, joined)
            if i >= 0:
                state.active[i] = False
                state.on_grid[i] = False
                state.left[i] = True
                state.events[i] = Event.LEAVE
                recalled.append(i)
            state.fired[k] += 1
            continue
        if ev.cell != NO_CELL:
            if not _cell_eligible(world, state, ev.kind, ev.cell):
                state.waiting[k] = True
                continue
            cell = ev.cell
        else:
            eligible = _eligible(world, state, ev.kind)
            if ev.kind == "spawn" and world.scenario.typed:
                eligible = spawn_reachable(world, state, ev.target_kind, eligible)
            if not eligible:
                continue
            cell = eligible[int(state.uniforms[k][t][1] * len(eligible))]
        state.waiting[k] = False
        slot = ev.slots[state.fired[k]] if ev.slots else -1
        state.fired[k] += 1
        if ev.kind == "spawn":
            state.target_cell[slot] = cell
            state.target_at[cell] = slot
            state.present |= 1 << slot
            if world.blocking[world.target_kind[slot]]:
                state.rubble[cell] = slot
            state.rule_cells.add(cell)
            state.version += 1
        elif ev.kind == "debris":
            _set_obstacle(world, state, cell, True)
        elif ev.kind == "open":
            _set_obstacle(world, state, cell, False)
        else:  # join
            state.pos[slot] = cell
            state.active[slot] = state.on_grid[slot] = state.joined[slot] = True
            state.events[slot] = join_event
            rewards[slot] = 0.0
            joined.append(slot)
    return recalled


def _leaving_agent(world: World, state: State, ev: WorldEventSpec, joined: list[int]) -> int:
    """The agent a ``leave`` recalls: the named one if it is on the grid, or the
    highest-numbered agent of the type on the grid that did not join in this step; -1: none."""
    if ev.leave_agent >= 0:
        return ev.leave_agent if state.active[ev.leave_agent] else -1
    for i in range(len(state.pos) - 1, -1, -1):
        if world.agent_type[i] == ev.leave_type and state.active[i] and i not in joined:
            return i
    return -1


def _cell_eligible(world: World, state: State, kind: str, cell: int) -> bool:
    if kind == "open":
        return True  # an ``open`` on a free cell applies and does nothing
    if state.obstacle[cell] or _agent_on(state, cell) or _target_on(state, cell):
        return False
    if kind == "join":
        return True
    return cell != world.exit_cell and cell not in world.entry_cells


def _eligible(world: World, state: State, kind: str) -> list[int]:
    if kind == "spawn":
        return spawn_eligible(world, state)
    if kind == "debris":
        return debris_eligible(world, state)
    return open_eligible(world, state)


def spawn_eligible(world: World, state: State) -> list[int]:
    """Cells where a target may appear (or fixed debris fall), in reading order: free, no
    agent on the grid, no present target, not the exit, not a start or a joiner's entry cell."""
    occupied = {state.pos[i] for i in range(len(state.pos)) if state.on_grid[i]}
    occupied.update(state.target_cell[j] for j in range(len(state.target_cell)) if (state.present >> j) & 1)
    occupied.add(world.exit_cell)
    occupied.update(world.entry_cells)
    if world.terrain:  # events use plain cells only
        occupied.update(c for c in range(world.n_cells) if world.terrain[c])
    return [c for c in range(world.n_cells) if not state.obstacle[c] and c not in occupied]


def join_eligible(world: World, state: State, cell: int) -> bool:
    """A joiner may enter ``cell`` if it is free, with no agent on the grid and no present target."""
    return _cell_eligible(world, state, "join", cell)


def open_eligible(world: World, state: State) -> list[int]:
    """Cells a random ``open`` may free, in reading order: every current obstacle."""
    return [c for c in range(world.n_cells) if state.obstacle[c]]


def debris_eligible(world: World, state: State) -> list[int]:
    """Cells random debris may fall on: those of :func:`spawn_eligible` whose loss cuts no
    agent on the grid off from a present target, the exit or a pending joiner's entry
    cell that it can reach now. O(cells) per agent: the cut cells are found by one
    depth-first search from each agent (:func:`cut_cells`), not one search per candidate.
    With terrain or agent types, each agent walks the cells its own type passes."""
    candidates = spawn_eligible(world, state)
    if not candidates:
        return candidates
    if world.scenario.typed:
        return debris_eligible_by_type(world, state, candidates)
    sources = {state.pos[i] for i in range(len(state.pos)) if state.on_grid[i]}
    wanted = {state.target_cell[j] for j in range(len(state.target_cell)) if (state.present >> j) & 1}
    wanted.update(world.starts[i] for i in range(len(state.pos)) if not state.joined[i])
    cut = cut_cells(world, state.obstacle, sorted(sources), wanted)
    return [c for c in candidates if c not in cut]


def debris_eligible_by_type(world: World, state: State, candidates: list[int]) -> list[int]:
    """:func:`debris_eligible` with terrain or agent types: of ``candidates``, the cells whose
    loss cuts no agent on the grid off from a present target, the exit or a pending joiner's
    entry cell that it can reach now through the cells its own type passes
    (:func:`passable_cells`); one :func:`cut_cells` per type. A type that passes ``"#"``
    crosses debris, so debris cuts nobody of it off."""
    wanted = {state.target_cell[j] for j in range(len(state.target_cell)) if (state.present >> j) & 1}
    wanted.update(world.starts[i] for i in range(len(state.pos)) if not state.joined[i])
    sources: dict[int, set[int]] = {}
    for i in range(len(state.pos)):
        ty = world.agent_type[i]
        if state.on_grid[i] and "#" not in world.type_passes[ty]:
            sources.setdefault(ty, set()).add(state.pos[i])
    cut: set[int] = set()
    for ty, cells in sources.items():
        blocked = [not p for p in passable_cells(world, state, ty)]
        cut |= cut_cells(world, blocked, sorted(cells), wanted)
    return [c for c in candidates if c not in cut]


def passable_cells(world: World, state: State, type_index: int) -> list[bool]:
    """Per cell, whether agents of ``type_index`` may enter it now: the current obstacles
    (debris included) unless the type passes ``"#"``, terrain it does not pass, never the
    border; present rubble counts as passable, as in the scenario's reachability checks."""
    passes = world.type_passes[type_index] if world.type_passes else frozenset()
    blocked = _blocked(state.obstacle, world.terrain, world.terrain_chars, passes)
    return [not b for b in blocked]


def spawn_reachable(world: World, state: State, kind: int, cells: list[int]) -> list[int]:
    """Of ``cells``, those that enough agents on the grid of the kind's clearing types can reach
    through the cells their types pass (per type for a ``needs`` mapping or an order)."""
    spec_order, per_type = world.order[kind], world.type_needs[kind]
    need: dict[int, int] = {}
    if per_type:
        need = {ty: n for ty, n in enumerate(per_type) if n}
    elif spec_order:
        need = {ty: spec_order.count(ty) for ty in spec_order}
    by_type: dict[int, list[bool]] = {}
    reach: list[tuple[int, set[int]]] = []
    for i in range(len(state.pos)):
        ty = world.agent_type[i]
        if state.on_grid[i] and world.counts_for[ty][kind]:
            if ty not in by_type:
                by_type[ty] = passable_cells(world, state, ty)
            reach.append((ty, _walk(world, by_type[ty], state.pos[i], NO_CELL)))
    result = []
    for c in cells:
        if need:
            ok = all(sum(1 for ty, r in reach if ty == t and c in r) >= n for t, n in need.items())
        else:
            ok = sum(1 for _, r in reach if c in r) >= world.needs[kind]
        if ok:
            result.append(c)
    return result


def _walk(world: World, passable: list[bool], src: int, blocked: int) -> set[int]:
    """The cells reachable from ``src`` through ``passable`` cells but ``blocked``; paths do not
    pass the open exit (with ``exit_requires_clear`` they may)."""
    rows, cols = world.rows, world.cols
    through_exit = world.scenario.exit_requires_clear
    seen = {src}
    queue = deque([src])
    while queue:
        cell = queue.popleft()
        if cell == world.exit_cell and not through_exit and cell != src:
            continue
        r, c = divmod(cell, cols)
        for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            nxt = nr * cols + nc
            if 0 <= nr < rows and 0 <= nc < cols and nxt not in seen and passable[nxt] and nxt != blocked:
                seen.add(nxt)
                queue.append(nxt)
    return seen


def cut_cells(world: World, obstacle: Any, sources: Sequence[int], wanted: set[int]) -> set[int]:
    """The free cells whose loss cuts some source off from a ``wanted`` cell or the exit that
    it reaches now. Agents leave at the open exit, so paths do not pass it (with
    ``exit_requires_clear`` they may): the exit counts as reached from any cell next to it.

    One iterative depth-first search per piece of the grid that holds a source (Tarjan's
    articulation points), O(cells) in all: without a cell ``c`` of the search tree, each
    subtree of a child ``v`` with ``low[v] >= disc[c]`` is a piece of its own and the rest of
    the piece stays together. ``c`` is a cut cell if one of the pieces left holds a source
    but not every wanted cell of the piece, or no cell next to the exit while it had one.
    A source standing on the exit (a joiner that entered there) walks out of it but never
    back through it: its search is its own."""
    rows, cols, exit_cell = world.rows, world.cols, world.exit_cell
    through_exit = world.scenario.exit_requires_clear
    n_cells = rows * cols
    neighbours = _neighbours(rows, cols)
    walkable = [not obstacle[c] for c in range(n_cells)]
    if not through_exit:
        walkable[exit_cell] = False
    is_source = [0] * n_cells
    on_exit = []
    for cell in sources:
        if walkable[cell]:
            is_source[cell] = 1
        else:
            on_exit.append(cell)
    is_wanted = [0] * n_cells
    for cell in wanted:
        is_wanted[cell] = 1
    near_exit = [0] * n_cells  # reaching such a cell reaches the exit
    if through_exit:
        is_wanted[exit_cell] = 1
    else:
        for cell in neighbours[exit_cell]:
            near_exit[cell] = 1
    cut: set[int] = set()
    disc = [-1] * n_cells
    for root in sources:
        if walkable[root] and disc[root] < 0:
            cut |= _cuts_of_piece(root, walkable, neighbours, disc, is_source, is_wanted, near_exit)
    for root in on_exit:  # it has reached the exit; its search walks out, never back in
        alone = [0] * n_cells
        alone[root] = 1
        searched = [-1] * n_cells
        cut |= _cuts_of_piece(root, walkable, neighbours, searched, alone, is_wanted, [0] * n_cells, root)
    return cut


def _cuts_of_piece(
    root: int,
    walkable: list[bool],
    neighbours: tuple[tuple[int, ...], ...],
    disc: list[int],
    is_source: list[int],
    is_wanted: list[int],
    near_exit: list[int],
    outside: int = -1,
) -> set[int]:
    """The cut cells (:func:`cut_cells`) of the piece of the grid that holds ``root``, by one
    iterative depth-first search that marks its cells in ``disc`` (shared by the pieces of
    one call, so a piece is searched once). ``outside`` (a source on the exit: ``root``
    itself) is a cell the search starts from but never walks back into."""
    n_cells = len(walkable)
    low = [0] * n_cells
    n_src, n_want, n_near = is_source.copy(), is_wanted.copy(), near_exit.copy()  # per subtree
    cut_off: dict[int, list[int]] = {}  # cell -> the children whose subtrees it cuts off
    order = 0
    piece = [root]
    disc[root] = low[root] = order
    order += 1
    stack = [(root, -1, iter(neighbours[root]))]
    while stack:
        cell, parent, todo = stack[-1]
        child = next(todo, -1)
        if child >= 0:
            if not walkable[child] or child == outside:
                continue
            if disc[child] < 0:
                disc[child] = low[child] = order
                order += 1
                piece.append(child)
                stack.append((child, cell, iter(neighbours[child])))
            elif child != parent and disc[child] < low[cell]:
                low[cell] = disc[child]
            continue
        stack.pop()
        if parent >= 0:
            if low[cell] < low[parent]:
                low[parent] = low[cell]
            if low[cell] >= disc[parent]:
                cut_off.setdefault(parent, []).append(cell)
            n_src[parent] += n_src[cell]
            n_want[parent] += n_want[cell]
            n_near[parent] += n_near[cell]
    total_want, total_near, total_src = n_want[root], n_near[root], n_src[root]
    cut: set[int] = set()
    for c in piece:
        children = cut_off.get(c)
        if children is None:  # the piece stays whole without ``c``: only ``c`` itself is lost
            if total_src - is_source[c] and (is_wanted[c] or (total_near and total_near == near_exit[c])):
                cut.add(c)
            continue
        pieces = [(n_src[v], n_want[v], n_near[v]) for v in children]
        pieces.append(
            (
                total_src - is_source[c] - sum(p[0] for p in pieces),
                total_want - is_wanted[c] - sum(p[1] for p in pieces),
                total_near - near_exit[c] - sum(p[2] for p in pieces),
            )
        )
        if any(src and (want < total_want or (total_near and not near)) for src, want, near in pieces):
            cut.add(c)
    return cut


@functools.cache
def _neighbours(rows: int, cols: int) -> tuple[tuple[int, ...], ...]:
    """Per cell, its cells up, down, left and right inside the grid."""
    out = []
    for cell in range(rows * cols):
        r, c = divmod(cell, cols)
        near = ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1))
        out.append(tuple(nr * cols + nc for nr, nc in near if 0 <= nr < rows and 0 <= nc < cols))
    return tuple(out)


def _agent_on(state: State, cell: int) -> bool:
    return any(state.on_grid[i] and state.pos[i] == cell for i in range(len(state.pos)))


def _target_on(state: State, cell: int) -> bool:
    j = state.target_at[cell]
    return j != NO_CELL and bool((state.present >> j) & 1)


def _set_obstacle(world: World, state: State, cell: int, value: bool) -> None:
    """Make ``cell`` an obstacle (debris) or free (open), updating the move tables of it and
    its neighbours (the state's copies, made on the first change)."""
    if bool(state.obstacle[cell]) == value:
        return
    if not isinstance(state.obstacle, list):
        state.obstacle, state.next_cell, state.outcome = (
            list(state.obstacle),
            list(state.next_cell),
            list(state.outcome),
        )
    state.obstacle[cell] = value
    rows, cols = world.rows, world.cols
    r, c = divmod(cell, cols)
    rewards, shaping = world.scenario.rewards, world.scenario.shaping
    tables = [(state.obstacle, state.next_cell, state.outcome)]  # terrain never changes, so plain cells
    if world.typed:
        if not isinstance(state.type_next_cell, list):
            state.type_next_cell = [list(t) for t in state.type_next_cell]
            state.type_outcome = [list(t) for t in state.type_outcome]
        for ty, passes in enumerate(world.type_passes):
            blocked = _blocked(state.obstacle, (), (), passes)  # a debris or open cell is plain
            tables.append((blocked, state.type_next_cell[ty], state.type_outcome[ty]))
    for blocked, next_cell, outcome in tables:
        for nr, nc in ((r, c), (r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= nr < rows and 0 <= nc < cols:
                near = nr * cols + nc
                dests = list(_next_cells(rows, cols, blocked, near, world.n_actions))
                for a, d in enumerate(dests):  # the terrain of the neighbours stays as compiled
                    if d != NO_CELL and d != cell and next_cell[near][a] == NO_CELL:
                        dests[a] = NO_CELL
                next_cell[near] = tuple(dests)
                outcome[near] = _cell_outcomes(
                    next_cell[near], near, world.distance, rewards.step, rewards.bump, shaping
                )
    state.version += 1
    state.walls += 1
    state.wall_cells.append(cell)


def moves_mask(next_cells: Any, blocked: Any = None) -> np.ndarray:
    """The one definition of an action mask: int8, 1 for each action whose move-table entry
    leads to a cell (``NO_CELL`` is a bump; ``stay`` leads to the agent's own cell), 0 where
    ``blocked`` (a move into present rubble the agent cannot clear). ``next_cells`` is one
    row of a move table or a whole batch of rows (any shape), ``blocked`` the same shape."""
    allowed = np.asarray(next_cells) != NO_CELL
    if blocked is not None:
        allowed &= ~np.asarray(blocked, bool)
    return allowed.astype(np.int8)


def action_mask(world: World, state: State, i: int) -> tuple[int, ...]:
    """Agent ``i``'s action mask: 1 for each action that is not a bump from its cell (``stay``
    always 1), a move into present rubble its type cannot clear being a bump."""
    ty = world.agent_type[i]
    dests = (state.type_next_cell[ty] if world.typed else state.next_cell)[state.pos[i]]
    rubble = state.rubble
    return tuple(
        int(d != NO_CELL and (d not in rubble or world.counts_for[ty][world.target_kind[rubble[d]]]))
        for d in dests
    )


# ---------------------------------------------------------------------- helpers


def _exit_open(world: World, state: State) -> bool:
    return state.present == 0 or not world.scenario.exit_requires_clear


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
