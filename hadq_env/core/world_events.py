"""Phase 7 of a step: the world events (spawns, debris, openings, joins and recalls) and
the rules of which cells each may use."""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Sequence
from typing import Any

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
