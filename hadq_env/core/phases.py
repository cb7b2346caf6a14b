"""The rules of one episode: :func:`reset`, then :func:`step` as the phases of
docs/rules.md "One step", in order."""

from __future__ import annotations

from collections.abc import Sequence

from hadq_env.core.state import State, _exit_open, world_event_uniforms
from hadq_env.core.world import _INACTIVE, NO_CELL, Event, World, _shaped, _unshaped
from hadq_env.core.world_events import apply_world_events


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
        apply_world_events(world, state, state.events, rewards, 0, Event.NONE)
    if world.hidden:
        discover(world, state, None)  # reset pays nothing
    return state


def _fixed_rubble(world: World) -> dict[int, int]:
    """Cell -> slot of the layout's blocking targets."""
    fixed = world.target_cell[: world.n_fixed_targets]
    return {cell: j for j, cell in enumerate(fixed) if world.blocking[world.target_kind[j]]}


def step(world: World, state: State, actions: list[int]) -> tuple[list[float], list[bool], list[bool]]:
    """Advance every active agent at once, in place: the phases of docs/rules.md "One step",
    in order, each one function, then one end of step. ``actions[i]`` is agent ``i``'s action
    (ignored for inactive agents). Returns per-agent ``(rewards, terminated, truncated)``;
    the outcome of each agent is left in ``state.events``.

    Phases 4 and 5 have work only when a mover reached a rule cell or an agent works on
    rubble (:func:`move` says which), phase 7 only in a world with world events that goes on."""
    exit_open = state.present == 0 or not world.scenario.exit_requires_clear  # at the start of the step
    events, rewards, dest, movers, workers, crowded = intents(world, state, actions, exit_open)
    if crowded:
        movers = resolve_collisions(world, state, actions, events, rewards, dest, movers, exit_open)
    before = move(state, dest, movers, workers)
    bonus: list[float] | None = None
    exiting: Sequence[int] = ()
    if before is not None:
        bonus = visit_targets(world, state, events, rewards, movers, workers, before)
        exiting = reach_exit(world, state, events, rewards, movers, before)
    rewards = payouts(events, rewards, bonus)
    recalled: Sequence[int] = ()
    t = state.t + 1  # this step's number: its world events are due at its end
    if world.world_events and not _episode_over(world, state, t):
        recalled = apply_world_events(world, state, events, rewards, t, Event.JOIN)
    return end_of_step(world, state, events, rewards, movers, exiting, recalled)


def intents(
    world: World, state: State, actions: list[int], exit_open: bool
) -> tuple[list[Event], list[float], list[int], list[int], Sequence[tuple[int, int]], bool]:
    """Phase 1. Each active agent's event, wanted cell and reward as if nothing else
    interfered (one lookup in the outcome tables, per type when typed); an agent whose wanted
    cell is not its own is a mover; then the work on present rubble (:func:`work_on_rubble`).
    Returns ``(events, rewards, dest, movers, workers, crowded)``: ``dest`` the wanted cells
    (``NO_CELL`` for none), ``workers`` the (agent, rubble slot) of the agents working on
    rubble, ``crowded`` False when no conflict is possible (no mover, or the wanted cells but
    the open exit are distinct and hold no agent), so that the common step skips phase 2."""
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
    crowded = crowded or not wanted.isdisjoint(pos)
    # Rubble is rare, so the loop above does not look for it; this pass does.
    workers = work_on_rubble(world, state, events, rewards, dest, movers) if state.rubble else _NO_WORKERS
    return events, rewards, dest, movers, workers, crowded and bool(movers)


_NO_WORKERS: tuple[tuple[int, int], ...] = ()  # the workers of a step without rubble


def work_on_rubble(
    world: World, state: State, events: list[Event], rewards: list[float], dest: list[int], movers: list[int]
) -> list[tuple[int, int]]:
    """Part of phase 1, with present rubble. A move into present rubble is a bump for a type that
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


def move(
    state: State, dest: list[int], movers: list[int], workers: Sequence[tuple[int, int]]
) -> list[int] | None:
    """Phase 3. Unblocked agents move. Returns where every agent stood before the move when
    phases 4-5 have work (a mover reached a cell of ``state.rule_cells``, a present target or
    the exit, or an agent works on rubble); None for most steps, which only move, stay or bump."""
    pos = state.pos
    before = pos.copy() if workers or not state.rule_cells.isdisjoint(dest) else None
    for i in movers:
        pos[i] = dest[i]
    return before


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
    state.rule_cells.discard(cell)  # one target per cell
    if state.rubble.get(cell) == j:
        del state.rubble[cell]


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


def payouts(events: list[Event], rewards: list[float], bonus: list[float] | None) -> list[float]:
    """Phase 6. The base rewards (one row of the reward table per outcome, shaping included)
    are set by phases 1-5; the ``clear`` joint payouts come on top. The team sum is taken by
    :func:`end_of_step`, last, so that it holds the discovery rewards."""
    if bonus is None:
        return rewards
    return [bonus[i] + rewards[i] for i in range(len(rewards))]


def end_of_step(
    world: World,
    state: State,
    events: list[Event],
    rewards: list[float],
    movers: list[int],
    exiting: Sequence[int],
    recalled: Sequence[int],
) -> tuple[list[float], list[bool], list[bool]]:
    """Phase 8. The step counter advances, timed targets whose window ended lose their
    progress, the step's events are kept, hidden targets are discovered (after the world
    events: a spawned target can be found in the step it appears), the team sum is taken
    (discovery rewards included), then truncation and the end of the
    episode. Dynamic roster: an agent that exited is terminated, a recalled one truncated,
    and at the end every agent still in the episode is truncated. Fixed roster: nobody is
    done before the end; then every agent that exited is terminated and every other one
    truncated, in the same step."""
    state.t += 1
    if state.deadline:
        expire_windows(state)
    state.events = events
    n = len(state.pos)
    if world.hidden:
        # Without world events no target appears and nobody joins, so an agent that stood
        # still sees what it saw at the end of the last step: only a mover can discover.
        discover(world, state, rewards, None if world.world_events else movers)
    if world.team:
        rewards = _team_sum(rewards, events)
    terminated = [False] * n
    truncated = [False] * n
    if not (exiting or recalled) and state.t < world.scenario.max_cycles and True in state.active:
        return rewards, terminated, truncated  # speed trick: the common step, nobody is done
    state.over = _episode_over(world, state, state.t)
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


def expire_windows(state: State) -> None:
    """Part of phase 8: a timed target not removed by the last step of its window loses its
    progress (its counted visitors are forgotten; partial help stays paid) and waits for a
    new first visit."""
    for j, last in list(state.deadline.items()):
        if state.t >= last:
            del state.deadline[j]
            state.visitors[j] = 0


def discover(
    world: World, state: State, rewards: list[float] | None, seers: Sequence[int] | None = None
) -> None:
    """Hidden targets: every present, undiscovered target within the sensing radius of an agent
    on the grid is discovered (for the whole team, for good). ``state.found[i]`` counts the
    targets agent ``i`` sees in this step; each adds ``rewards.discover`` to its reward
    (``rewards`` None: at reset, nothing is paid; a joiner is paid 0 in its join step).
    ``seers``: the only agents that can see an undiscovered target (None: any)."""
    n = len(state.pos)
    hidden = state.present & ~state.discovered
    cells = _hidden_cells(state.target_cell, hidden)
    sensed, agent_type, pos, on_grid = world.sensed, world.agent_type, state.pos, state.on_grid
    candidates = range(n) if seers is None else seers
    seeing = [i for i in candidates if on_grid[i] and sensed[agent_type[i]][pos[i]] & cells] if cells else []
    if not seeing:  # nobody discovers anything (most steps)
        if any(state.found):
            state.found = [0] * n
        return
    found = [0] * n
    target_cell = state.target_cell
    for i in seeing:
        seen = sensed[agent_type[i]][pos[i]] & cells
        for j in range(len(target_cell)):
            if (hidden >> j) & 1 and (seen >> target_cell[j]) & 1:
                found[i] += 1
                state.discovered |= 1 << j
    pay = world.scenario.rewards.discover
    if rewards is not None and pay:
        for i, count in enumerate(found):
            if count and state.events[i] != Event.JOIN:
                rewards[i] += count * pay
    state.found = found


def _hidden_cells(target_cell: list[int], hidden: int) -> int:
    """The cells of the target slots in the bitmask ``hidden``, as a bitmask."""
    cells = 0
    while hidden:
        low = hidden & -hidden
        cells |= 1 << target_cell[low.bit_length() - 1]
        hidden ^= low
    return cells


def _team_sum(rewards: list[float], events: list[Event]) -> list[float]:
    """Every agent that took part in the step (on the grid at its start: its event is neither
    ``INACTIVE`` nor, for a joiner of this step, ``JOIN``; a recalled agent's ``LEAVE`` took
    part) gets the sum of their rewards; the others 0."""
    total = sum(rewards)  # an agent that took no part has 0.0 here, which changes no sum
    if _INACTIVE not in events and _JOIN not in events:
        return [total] * len(rewards)
    return [0.0 if e is _INACTIVE or e is _JOIN else total for e in events]


_JOIN = Event.JOIN


def _episode_over(world: World, state: State, t: int) -> bool:
    """After step ``t``: after ``max_cycles`` steps; or when no agent is on the grid (fixed roster: and no
    join can still happen; dynamic roster: pending joins are dropped)."""
    if t >= world.scenario.max_cycles:
        return True
    if True in state.active:
        return False
    return not state.fixed_roster or not _join_pending(world, state, t)


def _join_pending(world: World, state: State, t: int) -> bool:
    """A ``join`` that can still apply at the end of step ``t`` or a later one."""
    last = world.scenario.max_cycles - 1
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
