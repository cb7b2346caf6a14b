"""Phase 7 of a step: the world events (spawns, debris, openings, joins and recalls) and
the rules of which cells each may use."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hadq_env import graph
from hadq_env.core.state import State
from hadq_env.core.world import NO_CELL, Event, World, WorldEventSpec, _blocked, _cell_outcomes, _next_cells


def apply_world_events(
    world: World, state: State, events: list[Event], rewards: list[float], t: int, join_event: Event
) -> list[int]:
    """Phase 7, the world events due at the end of step ``t`` (``t = 0``: at reset), in the
    order of ``scenario.events``; a joiner's event becomes ``join_event`` and a recalled
    agent's ``LEAVE`` in ``events``. Returns the agents recalled in this step.

    Contract (the batched env mirrors it): event ``k`` with ``at`` is due at step ``at``;
    with ``rate`` at every step ``t >= 1`` (up to ``until``) with ``u[k][t][0] < rate``,
    while it has applied fewer than ``count`` times. A due event on a fixed cell that is not
    eligible waits, and applies at the end of the first later step in which the cell is
    eligible (a waiting event draws nothing). A due event on a random cell takes
    ``eligible[int(u[k][t][1] * len(eligible))]``, ``eligible`` in reading order; with no
    eligible cell it is skipped and does not count."""
    recalled: list[int] = []
    joined: list[int] = []
    for k, ev in enumerate(world.world_events):
        if state.fired[k] >= ev.count or not _due(state, k, ev, t):
            continue
        if ev.kind == "leave":
            i = _leaving_agent(world, state, ev, joined)
            if i >= 0:
                state.active[i] = False
                state.on_grid[i] = False
                state.left[i] = True
                events[i] = Event.LEAVE
                recalled.append(i)
            state.fired[k] += 1
            continue
        cell = _event_cell(world, state, k, ev, t)
        if cell == NO_CELL:
            continue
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
        elif ev.kind == "debris":
            _set_obstacle(world, state, cell, True)
        elif ev.kind == "open":
            _set_obstacle(world, state, cell, False)
        else:  # join
            state.pos[slot] = cell
            state.active[slot] = state.on_grid[slot] = state.joined[slot] = True
            events[slot] = join_event
            rewards[slot] = 0.0
            joined.append(slot)
    return recalled


def _due(state: State, k: int, ev: WorldEventSpec, t: int) -> bool:
    """Whether event ``k`` (which may still apply) is due at the end of step ``t``."""
    if state.waiting[k]:
        return True
    if ev.at is not None:
        return ev.at == t
    assert ev.rate is not None
    return t >= 1 and (ev.until is None or t <= ev.until) and state.uniforms[k][t][0] < ev.rate


def _event_cell(world: World, state: State, k: int, ev: WorldEventSpec, t: int) -> int:
    """The cell due event ``k`` applies to, or ``NO_CELL``: its fixed cell while not eligible
    (it waits), or no eligible random cell (it is skipped)."""
    if ev.cell != NO_CELL:
        if not _cell_eligible(world, state, ev.kind, ev.cell):
            state.waiting[k] = True
            return NO_CELL
        return ev.cell
    eligible = _eligible(world, state, ev.kind)
    if ev.kind == "spawn" and world.scenario.typed:
        eligible = spawn_reachable(world, state, ev.target_kind, eligible)
    if not eligible:
        return NO_CELL
    return eligible[int(state.uniforms[k][t][1] * len(eligible))]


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
    stop = NO_CELL if world.scenario.exit_requires_clear else world.exit_cell  # the open exit: not passed
    reach: list[tuple[int, set[int]]] = []
    for i in range(len(state.pos)):
        ty = world.agent_type[i]
        if state.on_grid[i] and world.counts_for[ty][kind]:
            if ty not in by_type:
                by_type[ty] = passable_cells(world, state, ty)
            reach.append((ty, graph.walk(by_type[ty], world.rows, world.cols, state.pos[i], stop)))
    result = []
    for c in cells:
        if need:
            ok = all(sum(1 for ty, r in reach if ty == t and c in r) >= n for t, n in need.items())
        else:
            ok = sum(1 for _, r in reach if c in r) >= world.needs[kind]
        if ok:
            result.append(c)
    return result


def cut_cells(world: World, obstacle: Any, sources: Sequence[int], wanted: set[int]) -> set[int]:
    """The free cells of ``world`` whose loss cuts some source off from a ``wanted`` cell or
    the exit that it reaches now (:func:`hadq_env.graph.cut_cells`, with paths through the
    exit as the world's ``exit_requires_clear`` allows)."""
    through_exit = world.scenario.exit_requires_clear
    return graph.cut_cells(
        obstacle, world.rows, world.cols, world.exit_cell, sources, wanted, through_exit=through_exit
    )


def _agent_on(state: State, cell: int) -> bool:
    return any(state.on_grid[i] and state.pos[i] == cell for i in range(len(state.pos)))


def _target_on(state: State, cell: int) -> bool:
    j = state.target_at[cell]
    return j != NO_CELL and bool((state.present >> j) & 1)


def _set_obstacle(world: World, state: State, cell: int, value: bool) -> None:
    """Make ``cell`` an obstacle (debris) or free (open): new tuples for the state's obstacles
    and move tables, in which the rows of it and its neighbours are new (the others, and the
    world's tables, stay as they are)."""
    if bool(state.obstacle[cell]) == value:
        return
    obstacle = list(state.obstacle)
    obstacle[cell] = value
    state.obstacle = tuple(obstacle)
    rows, cols = world.rows, world.cols
    r, c = divmod(cell, cols)
    rewards, shaping = world.scenario.rewards, world.scenario.shaping
    tables = [(state.obstacle, list(state.next_cell), list(state.outcome))]  # terrain never changes
    for ty, passes in enumerate(world.type_passes if world.typed else ()):
        blocked = _blocked(state.obstacle, (), (), passes)  # a debris or open cell is plain
        tables.append((blocked, list(state.type_next_cell[ty]), list(state.type_outcome[ty])))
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
    state.next_cell, state.outcome = tuple(tables[0][1]), tuple(tables[0][2])
    if world.typed:
        state.type_next_cell = tuple(tuple(next_cell) for _, next_cell, _ in tables[1:])
        state.type_outcome = tuple(tuple(outcome) for _, _, outcome in tables[1:])
