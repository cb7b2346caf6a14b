"""Two reference policies that read the whole state of the world: ``leave`` and ``planner``.

Neither learns. Both plan from the core's state (:class:`hadq_env.core.State`, hidden
targets included) every step, on one ParallelEnv (:func:`leave_actions`,
:func:`planner_actions`) or on the pure ``(world, state)`` (:func:`leave_plan`,
:func:`plan`); :mod:`baselines.benchmark.reference` plays them on a vector env. See
``docs/reference_policies.md``.

- ``leave``: every agent walks a shortest legal path of its own type to the exit and leaves.
- ``planner``: a heuristic upper reference, not an optimum. Each agent heads by its type's
  shortest path to the nearest present target it can help clear that nobody else has
  claimed (a joint target takes as many claims as it still needs visits), visits it and
  moves on, so that its partners can visit in turn. Targets of a timed kind (``within``) are
  claimed by a whole team at once and its members arrive inside the window: the ones close
  by wait beside the target until the farthest is near. Of an ordered kind only the type
  next in the order heads in; the later ones wait beside it, when they have nothing else to
  do. Rubble is a target like the others (its type clears it; until then it blocks every
  path through it). An agent with nothing it can help now waits where it is while some
  present target (or a victim still to appear, read from the state's event stream) may need
  it, and otherwise leaves through the exit, as it also does when just enough steps are left
  to reach the exit.

Moves are then made collision-free by a fixed priority: the agents heading for the exit
first, then those heading for a target, then the waiting ones, each group in
``possible_agents`` order. Every agent
ranks its legal actions (best first); while the rules would block some move (several into
one cell, a swap, a move into a cell whose occupant stays), the lowest-ranked agent among
those blocked and the ones standing in their way takes its next action (and in the rare
knot this leaves, the agents near it try their actions together). Distances are
breadth-first maps per agent type and goal cell, cached per world, debris and rubble.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Sequence
from typing import Any

from hadq_env.core import NO_CELL, STAY, State, World, action_mask, blocked_movers

__all__ = ["leave_actions", "leave_plan", "plan", "planner_actions"]

INF = 1 << 30
LATER_PENALTY = 10_000
"""Added to the distance of a claim that must wait its turn (an ordered kind's later type),
so that an agent takes one only when it has nothing else to do."""
EXIT_SLACK = 2
"""An agent heads for the exit, whatever it was doing, once only its distance to the exit
plus this many steps are left."""

MAX_UNTANGLE, MAX_TRIES = 7, 20_000
"""How many agents, and how many of their joint choices, :func:`_untangle` tries at most."""

_GO, _HOLD = 0, 1  # what an agent does about its claim: head in, or wait beside it


class _Maps:
    """Breadth-first distance maps of one world with one set of obstacles, rubble and exit
    status: ``dist(type, goal)[cell]`` is the number of moves an agent of ``type`` on ``cell``
    needs to enter ``goal`` (or to work on it, for rubble), through cells it may enter, never
    through present rubble nor through the open exit (entering it leaves the grid)."""

    def __init__(self, world: World, state: State, exit_open: bool, rubble_passable: bool) -> None:
        self._into: list[list[list[int]]] = []
        closed = set() if rubble_passable else set(state.rubble)
        if exit_open:
            closed.add(world.exit_cell)
        n_types = len(world.types)
        for ty in range(n_types):
            table = state.type_next_cell[ty] if world.typed else state.next_cell
            into: list[list[int]] = [[] for _ in range(world.n_cells)]
            for cell in range(world.n_cells):
                if cell in closed or _blocked_for(world, state, ty, cell):
                    continue
                for dest in table[cell][:STAY]:
                    if dest != NO_CELL:
                        into[dest].append(cell)
            self._into.append(into)
        self._dist: dict[tuple[int, int], list[int]] = {}

    def dist(self, ty: int, goal: int) -> list[int]:
        key = (ty, goal)
        d = self._dist.get(key)
        if d is None:
            into = self._into[ty]
            d = [INF] * len(into)
            d[goal] = 0
            queue = deque([goal])
            while queue:
                u = queue.popleft()
                for v in into[u]:
                    if d[v] == INF:
                        d[v] = d[u] + 1
                        queue.append(v)
            self._dist[key] = d
        return d


def _blocked_for(world: World, state: State, ty: int, cell: int) -> bool:
    """Whether an agent of ``ty`` can never stand on ``cell`` (its moves into it bump)."""
    table = state.type_next_cell[ty] if world.typed else state.next_cell
    r, c = divmod(cell, world.cols)
    for nr, nc, a in ((r + 1, c, 0), (r - 1, c, 1), (r, c + 1, 2), (r, c - 1, 3)):
        if 0 <= nr < world.rows and 0 <= nc < world.cols and table[nr * world.cols + nc][a] == cell:
            return False
    return True  # no neighbour can move into it: a wall (or an island the agent never reaches)


_CACHE: dict[tuple[Any, ...], tuple[World, _Maps]] = {}
_CACHE_SIZE = 64


def _maps(world: World, state: State, exit_open: bool, rubble_passable: bool = False) -> _Maps:
    rubble = () if rubble_passable else tuple(sorted(state.rubble))
    key = (id(world), state.obstacle, rubble, exit_open, rubble_passable)
    kept = _CACHE.get(key)
    if kept is None or kept[0] is not world:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        kept = _CACHE[key] = (world, _Maps(world, state, exit_open, rubble_passable))
    return kept[1]


def _exit_open(world: World, state: State) -> bool:
    return state.present == 0 or not world.scenario.exit_requires_clear


def _dest(world: World, state: State, i: int, action: int) -> int:
    """Where agent ``i`` stands after ``action`` if nobody is in its way (work on rubble and
    ``stay`` leave it where it is)."""
    pos = state.pos[i]
    if action == STAY:
        return pos
    table = state.type_next_cell[world.agent_type[i]] if world.typed else state.next_cell
    dest = table[pos][action]
    if dest == NO_CELL or dest in state.rubble:
        return pos
    return int(dest)


def _legal(world: World, state: State, i: int) -> list[int]:
    return [a for a, ok in enumerate(action_mask(world, state, i)) if ok]


def _rank_go(world: World, state: State, i: int, d: Sequence[int], avoid: set[int]) -> list[int]:
    """Legal actions of agent ``i`` by the distance left to its goal (``d``) after them."""
    legal = _legal(world, state, i)
    table = state.type_next_cell[world.agent_type[i]] if world.typed else state.next_cell
    pos = state.pos[i]

    def key(a: int) -> tuple[int, int, int]:
        dest = table[pos][a] if a != STAY else pos
        left = d[dest] if dest != NO_CELL else INF
        if dest in state.rubble and d[dest] != 0:
            left = INF  # work on rubble that is not the goal: staying put for nothing
        return (left, int(dest in avoid and left != 0), a)

    return sorted(legal, key=key)


def _rank_hold(world: World, state: State, i: int, d: Sequence[int], goal: int, avoid: set[int]) -> list[int]:
    """Legal actions that keep agent ``i`` beside ``goal`` without entering it: closer while
    farther than one move, then pacing between one and two moves away (``stay`` if allowed)."""
    legal = _legal(world, state, i)
    pos = state.pos[i]
    if STAY in legal and d[pos] <= 1:
        return [STAY] + [a for a in legal if a != STAY]

    def key(a: int) -> tuple[int, int, int]:
        dest = _dest(world, state, i, a)
        bad = dest == goal or dest in avoid or (a != STAY and dest == pos)
        return (int(bad), d[dest], a)

    return sorted(legal, key=key)


def _rank_idle(world: World, state: State, i: int, avoid: set[int]) -> list[int]:
    """Legal actions of an agent that waits: ``stay`` if allowed, else a step that neither
    works on rubble nor enters a target or the open exit (and back on the next step)."""
    legal = _legal(world, state, i)
    pos = state.pos[i]

    def key(a: int) -> tuple[int, int]:
        if a == STAY:
            return (-1, a)
        dest = _dest(world, state, i, a)
        return (int(dest == pos) * 2 + int(dest in avoid), a)

    return sorted(legal, key=key)


def _resolve(world: World, state: State, ranked: dict[int, list[int]], order: list[int]) -> dict[int, int]:
    """One action per agent of ``ranked`` such that the rules block no move (if the ranked
    actions allow it): while a move is blocked, the lowest in ``order`` among the blocked
    agents and those standing in their way takes its next ranked action (an agent at work on
    rubble keeps working: the others go round it)."""
    rank_of = {i: r for r, i in enumerate(order)}
    choice = {i: 0 for i in ranked}
    # An agent whose best action works on rubble stays at work: the others go round it.
    anchored = {
        i for i in ranked if _dest(world, state, i, ranked[i][0]) == state.pos[i] and ranked[i][0] != STAY
    }
    exit_open = _exit_open(world, state)
    n = len(state.pos)

    def blocked_by(choice: dict[int, int]) -> tuple[list[int], list[int]]:
        dest = [NO_CELL] * n
        movers = []
        for i, k in choice.items():
            d = _dest(world, state, i, ranked[i][k])
            if d != state.pos[i]:
                dest[i] = d
                movers.append(i)
        return blocked_movers(state.pos, state.active, dest, sorted(movers), exit_open, world.exit_cell), dest

    blocked: list[int] = []
    for _ in range(sum(len(v) for v in ranked.values()) + 1):
        blocked, dest = blocked_by(choice)
        if not blocked:
            break
        standing = {state.pos[j]: j for j in ranked if dest[j] == NO_CELL}
        involved = set(blocked)
        for i in blocked:
            j = standing.get(dest[i] if dest[i] != NO_CELL else -1, -1)
            if j < 0:
                wanted = _dest(world, state, i, ranked[i][choice[i]])
                j = standing.get(wanted, -1)
            if j >= 0:
                involved.add(j)
        movable = [i for i in involved if choice[i] + 1 < len(ranked[i]) and i not in anchored]
        if not movable:
            break
        victim = max(movable, key=lambda i: rank_of[i])
        choice[victim] += 1
    if blocked:
        choice = _untangle(world, state, ranked, order, choice, blocked, anchored, blocked_by)
    return {i: ranked[i][k] for i, k in choice.items()}


def _untangle(
    world: World,
    state: State,
    ranked: dict[int, list[int]],
    order: list[int],
    choice: dict[int, int],
    blocked: list[int],
    anchored: set[int],
    blocked_by: Any,
) -> dict[int, int]:
    """The rare knot the one-at-a-time repair leaves (a yielding agent's every way out taken
    by agents above it): try the actions of the agents near the blocked ones together, the
    higher ones' best actions first, and keep the first choice that blocks nobody."""
    cols = world.cols
    near = set()
    for i in blocked:
        r, c = divmod(state.pos[i], cols)
        for j in ranked:
            rj, cj = divmod(state.pos[j], cols)
            if abs(r - rj) + abs(c - cj) <= 2 and j not in anchored:
                near.add(j)
    group = [i for i in order if i in near][:MAX_UNTANGLE]
    for n_tried, combo in enumerate(itertools.product(*(range(len(ranked[i])) for i in group))):
        if n_tried >= MAX_TRIES:
            break
        trial = {**choice, **dict(zip(group, combo, strict=True))}
        if not blocked_by(trial)[0]:
            return trial
    return choice


def _fill(world: World, state: State, chosen: dict[int, int]) -> list[int]:
    """Actions for every agent: the chosen ones, and a legal one for agents off the grid."""
    only = STAY if world.n_actions > STAY else 0
    return [chosen.get(i, only) for i in range(len(state.pos))]


def _live(state: State) -> list[int]:
    return [i for i in range(len(state.pos)) if state.active[i]]


# ---------------------------------------------------------------------- leave


def leave_plan(world: World, state: State) -> list[int]:
    """Every agent on the grid takes a step of a shortest legal path to the exit."""
    exit_open = _exit_open(world, state)
    maps = _maps(world, state, exit_open)
    live = _live(state)
    ranked = {}
    for i in live:
        d = maps.dist(world.agent_type[i], world.exit_cell)
        ranked[i] = _rank_go(world, state, i, d, set())
    return _fill(world, state, _resolve(world, state, ranked, live))


# ---------------------------------------------------------------------- planner


def _can_help(world: World, state: State, i: int, j: int) -> str | None:
    """Whether agent ``i`` can make a counted visit to present target ``j``: ``"now"``,
    ``"later"`` (its type comes later in the kind's order) or ``None``."""
    ty = world.agent_type[i]
    kind = world.target_kind[j]
    if not world.counts_for[ty][kind]:
        return None
    visitors = state.visitors[j]
    if (visitors >> i) & 1:
        return None
    per_type = world.type_needs[kind]
    if per_type and (visitors & world.type_agents[ty]).bit_count() >= per_type[ty]:
        return None
    order = world.order[kind]
    if order:
        done = visitors.bit_count()
        if order[done] == ty:
            return "now"
        return "later" if ty in order[done:] else None
    return "now"


class _Claims:
    """How many more counted visits each present target takes, in all and per type."""

    def __init__(self, world: World, state: State, targets: list[int]) -> None:
        self.world = world
        self.left: dict[int, int] = {}
        self.per_type: dict[int, dict[int, int]] = {}
        for j in targets:
            kind = world.target_kind[j]
            visitors = state.visitors[j]
            self.left[j] = world.needs[kind] - visitors.bit_count()
            per_type = world.type_needs[kind]
            order = world.order[kind]
            if per_type:
                self.per_type[j] = {
                    ty: n - (visitors & world.type_agents[ty]).bit_count() for ty, n in enumerate(per_type)
                }
            elif order:
                rest = order[visitors.bit_count() :]
                self.per_type[j] = {ty: rest.count(ty) for ty in set(rest)}

    def fits(self, j: int, ty: int) -> bool:
        return self.left[j] > 0 and (j not in self.per_type or self.per_type[j].get(ty, 0) > 0)

    def take(self, j: int, ty: int) -> None:
        self.left[j] -= 1
        if j in self.per_type:
            self.per_type[j][ty] -= 1


def _spawn_pending(world: World, state: State, ty: int) -> bool:
    """Whether a victim that agents of ``ty`` can help is still to appear early enough to be
    reached (the state's event stream says when a ``rate`` event fires)."""
    # One that appears later than this leaves no time to reach it and the exit: not worth waiting.
    last = world.scenario.max_cycles - 1 - (world.rows + world.cols)
    for k, ev in enumerate(world.world_events):
        if ev.kind != "spawn" or state.fired[k] >= ev.count or not world.counts_for[ty][ev.target_kind]:
            continue
        if ev.cell != NO_CELL and state.obstacle[ev.cell]:
            continue  # its cell is debris now: it waits until an opening that may never come
        if state.waiting[k]:
            return True
        if ev.at is not None:
            if state.t < ev.at <= last:
                return True
        elif ev.rate is not None:
            end = min(last, ev.until if ev.until is not None else last)
            if any(state.uniforms[k][t][0] < ev.rate for t in range(state.t + 1, end + 1)):
                return True
    return False


class _Claiming:
    """Who heads for which target this step (the module docstring's claims), in three
    passes: timed targets whose window is open, timed targets without progress (a whole
    team at once), then every other target, nearest (agent, target) pairs first."""

    def __init__(self, world: World, state: State, maps: _Maps, live: list[int], targets: list[int]) -> None:
        self.world, self.state, self.maps, self.live = world, state, maps, live
        self.cell_of = {j: state.target_cell[j] for j in targets}
        self.help_of = {(i, j): _can_help(world, state, i, j) for i in live for j in targets}
        self.timed = [j for j in targets if world.within[world.target_kind[j]]]
        self.claims = _Claims(world, state, targets)
        self.goal: dict[int, tuple[int, int]] = {}  # agent -> (target, _GO or _HOLD)
        self._open_windows()
        self._teams()
        self._nearest(targets)

    def dist(self, i: int, j: int) -> int:
        return self.maps.dist(self.world.agent_type[i], self.cell_of[j])[self.state.pos[i]]

    def _take(self, i: int, j: int, what: int) -> None:
        self.claims.take(j, self.world.agent_type[i])
        self.goal[i] = (j, what)

    def _helpers(self, j: int) -> list[int]:
        """The unclaimed agents that can help ``j`` now, nearest first, then those whose
        turn in its order comes later, nearest first."""
        help_of = self.help_of
        free = [i for i in self.live if i not in self.goal and help_of[i, j] and self.dist(i, j) < INF]
        return sorted(free, key=lambda i: (help_of[i, j] != "now", self.dist(i, j), i))

    def _open_windows(self) -> None:
        """Timed targets whose window is open: the nearest agents that can still count hurry
        in (those whose turn in the order comes later wait beside it)."""
        for j in [j for j in self.timed if j in self.state.deadline]:
            for i in self._helpers(j):
                if self.claims.fits(j, self.world.agent_type[i]):
                    self._take(i, j, _GO if self.help_of[i, j] == "now" else _HOLD)

    def _teams(self) -> None:
        """Timed targets without progress: a whole team at once, the cheapest team (its
        farthest member nearest) first. Its members arrive inside the window: the near ones
        wait beside the target until the farthest is close (and those whose turn in the
        order comes later wait beside it)."""
        world = self.world
        waiting = [j for j in self.timed if j not in self.state.deadline]
        while waiting:
            best: tuple[int, int, list[int]] | None = None
            for j in waiting:
                trial = _Claims(world, self.state, [j])
                team = []
                for i in self._helpers(j):
                    if trial.fits(j, world.agent_type[i]):
                        trial.take(j, world.agent_type[i])
                        team.append(i)
                if trial.left[j] == 0:
                    cost = max(self.dist(i, j) for i in team)
                    if best is None or cost < best[0]:
                        best = (cost, j, team)
            if best is None:
                return
            far, j, team = best
            waiting.remove(j)
            for i in team:
                close = far - self.dist(i, j) <= world.within[world.target_kind[j]] - 1
                self._take(i, j, _GO if close and self.help_of[i, j] == "now" else _HOLD)

    def _nearest(self, targets: list[int]) -> None:
        """Every other target: nearest (agent, target) pairs first; a claim whose turn in
        the order comes later only for an agent with nothing else to do."""
        pairs = []
        for i in self.live:
            if i in self.goal:
                continue
            for j in targets:
                how = self.help_of[i, j]
                if how is None or j in self.timed:
                    continue
                d = self.dist(i, j)
                if d < INF:
                    pairs.append((d + (LATER_PENALTY if how == "later" else 0), i, j))
        for _, i, j in sorted(pairs):
            if i not in self.goal and self.claims.fits(j, self.world.agent_type[i]):
                self._take(i, j, _GO if self.help_of[i, j] == "now" else _HOLD)


def plan(world: World, state: State) -> list[int]:
    """The planner's actions for every agent (module docstring); agents off the grid get
    their one legal action."""
    live = _live(state)
    if not live:
        return _fill(world, state, {})
    exit_open = _exit_open(world, state)
    maps = _maps(world, state, exit_open)
    targets = [j for j in range(world.n_targets) if (state.present >> j) & 1]
    claiming = _Claiming(world, state, maps, live, targets)
    goal, cell_of = claiming.goal, claiming.cell_of

    # What each agent does: its claim, else wait while it may still be needed, else leave.
    avoid = {cell_of[j] for j in claiming.timed} | ({world.exit_cell} if exit_open else set())
    ranked: dict[int, list[int]] = {}
    leaving: list[int] = []
    busy: list[int] = []
    waiting: list[int] = []
    loose = None
    steps_left = world.scenario.max_cycles - state.t
    for i in live:
        ty = world.agent_type[i]
        to_exit = maps.dist(ty, world.exit_cell)
        if exit_open and steps_left <= to_exit[state.pos[i]] + EXIT_SLACK:
            ranked[i] = _rank_go(world, state, i, to_exit, set())  # time is up: leave
            leaving.append(i)
        elif i in goal:
            j, what = goal[i]
            to_goal = maps.dist(ty, cell_of[j])
            if what == _GO:
                ranked[i] = _rank_go(world, state, i, to_goal, avoid)
                busy.append(i)
            else:
                ranked[i] = _rank_hold(world, state, i, to_goal, cell_of[j], avoid)
                waiting.append(i)
        else:
            if loose is None:
                loose = _maps(world, state, exit_open, rubble_passable=True)
            reach = loose.dist
            needed = _spawn_pending(world, state, ty) or any(
                claiming.help_of[i, j] and reach(ty, cell_of[j])[state.pos[i]] < INF for j in targets
            )
            if needed:
                ranked[i] = _rank_idle(world, state, i, avoid | set(cell_of.values()))
                waiting.append(i)
            elif exit_open:
                ranked[i] = _rank_go(world, state, i, to_exit, set())
                leaving.append(i)
            else:  # the exit opens once every target is removed: wait beside it
                ranked[i] = _rank_hold(world, state, i, to_exit, world.exit_cell, set())
                waiting.append(i)
    # Leavers first: they are gone once through, and one that has just visited a target in a
    # dead end must come out before its partner can go in.
    return _fill(world, state, _resolve(world, state, ranked, leaving + busy + waiting))


# ---------------------------------------------------------------------- on a ParallelEnv


def _on_env(env: Any, actions: list[int]) -> dict[str, int]:
    base = env.unwrapped if hasattr(env, "unwrapped") else env
    return {a: actions[base.possible_agents.index(a)] for a in base.agents}


def planner_actions(env: Any) -> dict[str, int]:
    """The planner's actions for the agents of a ``rescue_v0.parallel_env`` (reset)."""
    base = env.unwrapped if hasattr(env, "unwrapped") else env
    return _on_env(base, plan(base.world, base.core_state))


def leave_actions(env: Any) -> dict[str, int]:
    """``leave``'s actions for the agents of a ``rescue_v0.parallel_env`` (reset)."""
    base = env.unwrapped if hasattr(env, "unwrapped") else env
    return _on_env(base, leave_plan(base.world, base.core_state))
