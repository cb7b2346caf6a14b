"""The rules of the rescue world (docs/rules.md), in one place.

Pure Python with no PettingZoo, Gymnasium or pygame: a :class:`World` holds the static
tables compiled from a :class:`~hadq_env.scenario.Scenario`, a :class:`State` the
dynamic part of one episode, and :func:`step` advances every agent at once. Every
front (ParallelEnv, AEC, the batched env's reference, the renderer, the baselines)
reads the world through this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from hadq_env.scenario import Scenario

__all__ = ["ACTION_NAMES", "MOVES", "STAY", "Event", "State", "World", "reset", "step"]

UP, DOWN, LEFT, RIGHT, STAY = 0, 1, 2, 3, 4
ACTION_NAMES = ("up", "down", "left", "right", "stay")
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


# Module-level aliases: the step loop compares events by identity, without enum lookups.
_NONE, _MOVE, _STAY, _BUMP, _COLLISION = Event.NONE, Event.MOVE, Event.STAY, Event.BUMP, Event.COLLISION
_CLEAR, _PARTIAL, _VISIT, _EXIT = Event.CLEAR, Event.PARTIAL, Event.VISIT, Event.EXIT


@dataclass(frozen=True, eq=False)
class World:
    """Static tables compiled once from a scenario. Cells are numbered ``row * cols + col``."""

    scenario: Scenario
    rows: int
    cols: int
    n_actions: int
    types: tuple[str, ...]
    kinds: tuple[str, ...]
    agent_type: tuple[int, ...]
    starts: tuple[int, ...]
    exit_cell: int
    target_cell: tuple[int, ...]
    target_kind: tuple[int, ...]
    target_at: tuple[int, ...]  # per cell: target index or NO_CELL
    next_cell: tuple[tuple[int, ...], ...]  # per cell, per action: destination or NO_CELL (bump)
    obstacle: tuple[bool, ...]  # per cell
    counts_for: tuple[tuple[bool, ...], ...]  # [type][kind]: visit counts towards clearing
    needs: tuple[int, ...]  # per kind
    find: tuple[tuple[float, ...], ...]  # [type][kind]
    distance: tuple[float, ...]  # per cell: Euclidean distance to the exit
    outcome: tuple[tuple[tuple[Event, int, float], ...], ...]  # per cell, per action (stay always last)
    """``(event, destination, reward)`` if no agent, target or exit interferes, shaping included:
    precomputed so that the common step (a plain move, stay or bump) is one lookup per agent."""
    rule_cells: frozenset[int]
    """The target cells and the exit: a step whose movers reach none of them skips steps 4-5."""

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> World:
        p = scenario.parsed
        rows, cols = p.rows, p.cols
        types = p.types
        kinds = scenario.kinds
        n_actions = 5 if scenario.allow_stay else 4
        obstacle = tuple(bool(p.obstacles[r, c]) for r in range(rows) for c in range(cols))
        next_cell = []
        for r in range(rows):
            for c in range(cols):
                row = []
                for dr, dc in MOVES[:n_actions]:
                    nr, nc = r + dr, c + dc
                    inside = 0 <= nr < rows and 0 <= nc < cols
                    row.append(nr * cols + nc if inside and not obstacle[nr * cols + nc] else NO_CELL)
                next_cell.append(tuple(row))
        target_cell = tuple(r * cols + c for r, c in p.targets)
        target_at = [NO_CELL] * (rows * cols)
        for j, cell in enumerate(target_cell):
            target_at[cell] = j
        er, ec = p.exit
        rewards = scenario.rewards
        distance = tuple(math.hypot(r - er, c - ec) for r in range(rows) for c in range(cols))
        outcome = []
        for cell, dests in enumerate(next_cell):
            plain: list[tuple[Event, int, float]] = []
            for dest in dests[:STAY]:
                if dest == NO_CELL:
                    plain.append((_BUMP, cell, _shaped(rewards.bump, 0.0, 0.0, 0.0)))
                else:
                    reward = _shaped(rewards.step, distance[cell], distance[dest], scenario.shaping)
                    plain.append((_MOVE, dest, reward))
            plain.append((_STAY, cell, _shaped(rewards.step, 0.0, 0.0, 0.0)))  # also without allow_stay
            outcome.append(tuple(plain))
        return cls(
            scenario=scenario,
            rows=rows,
            cols=cols,
            n_actions=n_actions,
            types=types,
            kinds=kinds,
            agent_type=tuple(types.index(t) for t in p.agent_types),
            starts=tuple(r * cols + c for r, c in p.agent_starts),
            exit_cell=er * cols + ec,
            target_cell=target_cell,
            target_kind=tuple(kinds.index(k) for k in p.target_kinds),
            target_at=tuple(target_at),
            next_cell=tuple(next_cell),
            obstacle=obstacle,
            counts_for=tuple(tuple(t in scenario.target_kinds[k].clear_by for k in kinds) for t in types),
            needs=tuple(scenario.target_kinds[k].needs for k in kinds),
            find=tuple(tuple(rewards.find.get(t, {}).get(k, 0.0) for k in kinds) for t in types),
            distance=distance,
            outcome=tuple(outcome),
            rule_cells=frozenset((*target_cell, er * cols + ec)),
        )

    @property
    def n_agents(self) -> int:
        return len(self.starts)

    @property
    def n_targets(self) -> int:
        return len(self.target_cell)

    @property
    def n_cells(self) -> int:
        return self.rows * self.cols

    def action_mask(self, cell: int) -> tuple[int, ...]:
        """1 for each action that is not a bump from ``cell`` (``stay`` is always 1)."""
        return tuple(int(dest != NO_CELL) for dest in self.next_cell[cell])


@dataclass
class State:
    """The dynamic part of an episode. ``present`` and the per-target ``visitors`` /
    ``helpers`` are bitmasks (bit ``j`` = target ``j``; bit ``i`` = agent ``i``)."""

    t: int
    pos: list[int]
    active: list[bool]  # still in the episode (neither terminated nor truncated)
    on_grid: list[bool]  # not yet left through the exit (what observations and renders show)
    present: int
    visitors: list[int]  # per target: agents whose visit counted towards clearing it
    helpers: list[int]  # per target: agents already paid for partial help
    events: list[Event]

    def copy(self) -> State:
        return State(
            self.t,
            self.pos.copy(),
            self.active.copy(),
            self.on_grid.copy(),
            self.present,
            self.visitors.copy(),
            self.helpers.copy(),
            self.events.copy(),
        )

    def exit_open(self, world: World) -> bool:
        return not world.scenario.exit_requires_clear or self.present == 0


def reset(world: World) -> State:
    """The first state of an episode: agents on their starts, every target present."""
    n = world.n_agents
    return State(
        t=0,
        pos=list(world.starts),
        active=[True] * n,
        on_grid=[True] * n,
        present=(1 << world.n_targets) - 1,
        visitors=[0] * world.n_targets,
        helpers=[0] * world.n_targets,
        events=[Event.NONE] * n,
    )


def step(world: World, state: State, actions: list[int]) -> tuple[list[float], list[bool], list[bool]]:
    """Advance every active agent at once, in place. ``actions[i]`` is agent ``i``'s action
    (ignored for inactive agents). Returns per-agent ``(rewards, terminated, truncated)``;
    the outcome of each agent is left in ``state.events``."""
    pos = state.pos
    active = state.active
    n = len(pos)
    scn = world.scenario
    events: list[Event] = [_NONE] * n
    rewards = [0.0] * n  # each agent's base reward with shaping, set with its outcome below
    dest = [NO_CELL] * n
    exit_cell = world.exit_cell
    exit_open = not scn.exit_requires_clear or state.present == 0  # State.exit_open, inlined
    free_cell = exit_cell if exit_open else NO_CELL

    # 1. Bumps and stays; the rest want to move. ``world.outcome`` holds each agent's event,
    #    destination and reward as if nothing else interfered; ``wanted`` collects the
    #    destinations that can conflict, so that the common case needs no collision bookkeeping.
    outcome = world.outcome
    movers = []
    wanted: set[int] = set()
    may_conflict = False
    for i in range(n):
        if active[i]:
            e, d, rewards[i] = outcome[pos[i]][actions[i]]
            events[i] = e
            if e is _MOVE:
                dest[i] = d
                movers.append(i)
                if d != free_cell:
                    may_conflict = may_conflict or d in wanted
                    wanted.add(d)

    # 2. Collisions among the moves, to a fixed point. Moves onto an open exit never
    #    conflict: agents leave the grid there.
    if wanted and not may_conflict:
        # A move into any agent's cell may conflict. Done agents count too, harmlessly: they
        # sit on the exit, which is open from then on, and ``_blocked_movers`` is exact.
        may_conflict = not wanted.isdisjoint(pos)
    if may_conflict:
        blocked = _blocked_movers(n, pos, active, dest, movers, free_cell)
        if blocked:
            collision = _shaped(scn.rewards.collision, 0.0, 0.0, 0.0)  # blocked agents stay put
            occupant = {pos[i]: i for i in range(n) if active[i]}
            for i in blocked:
                events[i] = _COLLISION
                rewards[i] = collision
                dest[i] = NO_CELL
            for i in blocked:
                j = occupant.get(world.next_cell[pos[i]][actions[i]], -1)
                if j >= 0 and dest[j] == NO_CELL and events[j] is not _BUMP:
                    events[j] = _COLLISION  # run into while standing still
                    rewards[j] = collision
            movers = [i for i in movers if dest[i] != NO_CELL]

    terminated = [False] * n
    bonus: list[float] | None = None  # joint payouts to the other visitors of a cleared target

    # 3. Unblocked agents move.
    before = pos.copy()
    for i in movers:
        pos[i] = dest[i]

    # 4. Targets and 5. exit, for the movers that reached a target's cell or the exit (most
    #    steps reach none). No target rule reads another agent's position.
    if not world.rule_cells.isdisjoint(dest):
        target_at = world.target_at
        at_exit = []
        for i in movers:
            cell = pos[i]
            if cell == exit_cell:
                at_exit.append(i)
                continue
            j = target_at[cell]
            if j == NO_CELL or not (state.present >> j) & 1:
                continue
            ty = world.agent_type[i]
            kind = world.target_kind[j]
            bit = 1 << i
            if world.counts_for[ty][kind]:
                if state.visitors[j] & bit:
                    continue  # a repeated visit counts for nothing
                state.visitors[j] |= bit
                needs = world.needs[kind]
                if state.visitors[j].bit_count() >= needs:
                    state.present &= ~(1 << j)
                    events[i] = _CLEAR
                    if needs > 1 and scn.joint_payout == "clear":
                        if bonus is None:
                            bonus = [0.0] * n
                        for k in range(n):
                            if k != i and active[k] and (state.visitors[j] >> k) & 1:
                                bonus[k] += world.find[world.agent_type[k]][kind]
                else:
                    events[i] = _VISIT
                    if scn.joint_payout != "visit":
                        continue  # paid as a move
            else:
                if scn.partial_once and state.helpers[j] & bit:
                    continue
                state.helpers[j] |= bit
                events[i] = _PARTIAL
            d0, d1 = world.distance[before[i]], world.distance[cell]
            rewards[i] = _shaped(world.find[ty][kind], d0, d1, scn.shaping)

        # 5. Exit (open once every target is removed, if the scenario asks for that).
        if at_exit and (not scn.exit_requires_clear or state.present == 0):
            for i in at_exit:
                events[i] = _EXIT
                terminated[i] = True
                d0, d1 = world.distance[before[i]], world.distance[exit_cell]
                rewards[i] = _shaped(scn.rewards.exit, d0, d1, scn.shaping)

    # Joint payouts come on top of the base rewards, then the team sum.
    if bonus is not None:
        rewards = [bonus[i] + rewards[i] for i in range(n)]
    if scn.reward_mode == "team":
        total = sum(rewards[i] for i in range(n) if active[i])
        rewards = [total if active[i] else 0.0 for i in range(n)]

    # 6. Truncation.
    state.t += 1
    truncate = state.t >= scn.max_cycles
    truncated = [False] * n
    if truncate or True in terminated:  # most steps end nobody's episode
        for i in range(n):
            if active[i]:
                if terminated[i]:
                    active[i] = False
                    state.on_grid[i] = False
                elif truncate:
                    truncated[i] = True
                    active[i] = False
    state.events = events
    return rewards, terminated, truncated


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


def _blocked_movers(
    n: int, pos: list[int], active: list[bool], dest: list[int], movers: list[int], free_cell: int
) -> list[int]:
    """Movers that must stay put: several into one cell, swaps, and moves into a cell whose
    occupant stays put, repeated until no new agent is blocked. ``free_cell`` (the open
    exit) never conflicts."""
    checked = [i for i in movers if dest[i] != free_cell]
    if not checked:
        return []
    wanted: dict[int, int] = {}
    for i in checked:
        wanted[dest[i]] = wanted.get(dest[i], 0) + 1
    occupant = {pos[i]: i for i in range(n) if active[i]}
    moving = [False] * n
    for i in movers:
        moving[i] = True
    blocked = set()
    for i in checked:
        if wanted[dest[i]] > 1:
            blocked.add(i)
            continue
        j = occupant.get(dest[i], -1)
        if j >= 0 and moving[j] and dest[j] == pos[i] and dest[j] != free_cell:
            blocked.add(i)  # swap (one that leaves through the open exit does not conflict)
    for i in blocked:
        moving[i] = False
    changed = True
    while changed:
        changed = False
        for i in checked:
            if moving[i]:
                j = occupant.get(dest[i], -1)
                if j >= 0 and not moving[j]:
                    moving[i] = False
                    blocked.add(i)
                    changed = True
    return sorted(blocked)
