"""The layout of a scenario: its map read into a :class:`Layout`, and the layouts drawn
from it (random obstacles, then random targets), each checked so that every target and the
exit stay reachable (for every agent type, through the cells it passes, with terrain or
agent types)."""

from __future__ import annotations

import dataclasses
import string
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from hadq_env import graph
from hadq_env.scenario.parts import EXIT, FREE, OBSTACLE, Layout, TargetKind, event_count
from hadq_env.scenario.validation import check_map_rules

if TYPE_CHECKING:
    from hadq_env.scenario.model import Scenario

__all__ = ["MAX_OBSTACLE_DRAWS", "draw_layout", "parse_map", "passable"]

MAX_OBSTACLE_DRAWS = 100

Cell = tuple[int, int]


def parse_map(scn: Scenario) -> tuple[Layout, np.ndarray]:
    """The map read and checked against the scenario's rules, with its fixed targets only,
    and the cells some agent can walk to (paths do not pass the open exit)."""
    base = _read_map(scn)
    check_map_rules(scn, base)
    reach = graph.reachable(
        base.obstacles, list(base.agent_starts), None if scn.exit_requires_clear else base.exit
    )
    return base, reach


def _read_map(scn: Scenario) -> Layout:
    """What stands where on the map: rectangular, known characters, one exit, some agent."""
    layout = scn.layout
    if not layout:
        raise ValueError("map: the map is empty")
    width = len(layout[0])
    for r, row in enumerate(layout):
        if len(row) != width:
            raise ValueError(f"map row {r}: ragged rows, length {len(row)} but row 0 has length {width}")
    allowed = set(OBSTACLE + FREE + EXIT + string.ascii_letters) | set(scn.terrain)
    obstacles = np.zeros((len(layout), width), dtype=bool)
    terrain = np.full((len(layout), width), "", dtype="<U1")
    exits, starts, types, targets, tkinds = [], [], [], [], []
    for r, row in enumerate(layout):
        for c, ch in enumerate(row):
            if ch not in allowed:
                raise ValueError(
                    f"map row {r}, column {c}: unknown map character {ch!r} "
                    "(use '#', '.', '@', an uppercase agent type or a lowercase target kind)"
                )
            if ch == OBSTACLE:
                obstacles[r, c] = True
            elif ch in scn.terrain:
                terrain[r, c] = ch
            elif ch == EXIT:
                exits.append((r, c))
            elif ch in string.ascii_uppercase:
                starts.append((r, c))
                types.append(ch)
            elif ch in string.ascii_lowercase:
                targets.append((r, c))
                tkinds.append(ch)
    if not exits:
        raise ValueError("map: no exit ('@')")
    if len(exits) > 1:
        raise ValueError(f"map: several exits ('@') at {exits}; a scenario has exactly one")
    if not starts:
        raise ValueError("map: no agent (an uppercase letter marks an agent's start cell)")
    return Layout(
        rows=len(layout),
        cols=width,
        obstacles=obstacles,
        exit=exits[0],
        agent_starts=tuple(starts),
        agent_types=tuple(types),
        targets=tuple(targets),
        target_kinds=tuple(tkinds),
        terrain=terrain if scn.terrain else None,
    )


def draw_layout(
    scn: Scenario,
    base: Layout,
    reach: np.ndarray,
    rng: np.random.Generator,
    which: str,
    with_obstacles: bool = True,
) -> Layout:
    """Random obstacles (redrawn until every target and the exit stay reachable), then random
    targets on free reachable cells, both from ``rng``; then the reachability checks.
    ``which`` names the layout in errors."""
    if scn.typed:
        return _draw_typed_layout(scn, base, rng, which, with_obstacles)
    obstacles = base.obstacles
    if scn.random_obstacles > 0 and with_obstacles:
        obstacles, reach = _draw_obstacles(scn, base, rng, which)
    targets, tkinds = list(base.targets), list(base.target_kinds)
    total_random = sum(scn.random_targets.values())
    if total_random:
        taken = set(base.agent_starts) | set(targets) | {base.exit}
        free = [
            (r, c)
            for r in range(base.rows)
            for c in range(base.cols)
            if not obstacles[r, c] and (r, c) not in taken and reach[r, c]
        ]
        if total_random > len(free):
            raise ValueError(
                f"random_targets: {total_random} random targets but only {len(free)} free reachable cells"
                + which
            )
        cells = rng.choice(len(free), size=total_random, replace=False)
        kinds_drawn = [k for k in sorted(scn.random_targets) for _ in range(scn.random_targets[k])]
        for idx, k in zip(cells, kinds_drawn, strict=True):
            targets.append(free[int(idx)])
            tkinds.append(k)
        targets, tkinds = _in_reading_order(targets, tkinds)
    _check_reached(base.exit, targets, tkinds, reach)
    return dataclasses.replace(base, obstacles=obstacles, targets=tuple(targets), target_kinds=tuple(tkinds))


def _draw_obstacles(
    scn: Scenario, base: Layout, rng: np.random.Generator, which: str
) -> tuple[np.ndarray, np.ndarray]:
    """Random obstacles on free cells (not starts, targets, the exit or an event's cell) and
    the cells then reached: the first of :data:`MAX_OBSTACLE_DRAWS` draws that keeps the exit
    and every target reachable."""
    starts = list(base.agent_starts)
    through = None if scn.exit_requires_clear else base.exit
    kept = set(starts) | set(base.targets) | {base.exit} | _event_cells(scn)
    candidates = [
        (r, c)
        for r in range(base.rows)
        for c in range(base.cols)
        if not base.obstacles[r, c] and (r, c) not in kept
    ]
    count = int(scn.random_obstacles * len(candidates))
    for _ in range(MAX_OBSTACLE_DRAWS):
        drawn = base.obstacles.copy()
        for idx in rng.choice(len(candidates), size=count, replace=False):
            drawn[candidates[int(idx)]] = True
        reach = graph.reachable(drawn, starts, through)
        if reach[base.exit] and all(reach[cell] for cell in base.targets):
            return drawn, reach
    raise ValueError(
        f"random_obstacles: no draw{which} keeps every target and the exit reachable "
        f"after {MAX_OBSTACLE_DRAWS} tries; lower random_obstacles"
    )


def _in_reading_order(targets: list[Cell], tkinds: list[str]) -> tuple[list[Cell], list[str]]:
    """Targets and their kinds sorted by cell (row, then column)."""
    order = sorted(range(len(targets)), key=lambda i: targets[i])
    return [targets[i] for i in order], [tkinds[i] for i in order]


def _check_reached(exit_cell: Cell, targets: list[Cell], tkinds: list[str], reach: np.ndarray) -> None:
    """The exit and every target are reached from some start."""
    if not reach[exit_cell]:
        raise ValueError(
            f"map: the exit at row {exit_cell[0]}, column {exit_cell[1]} is unreachable from every start"
        )
    for (r, c), k in zip(targets, tkinds, strict=True):
        if not reach[r, c]:
            raise ValueError(f"map row {r}, column {c}: target {k!r} is unreachable from every start")


def _draw_typed_layout(
    scn: Scenario, base: Layout, rng: np.random.Generator, which: str, with_obstacles: bool
) -> Layout:
    """:func:`draw_layout` with terrain or agent types: random obstacles and random targets on
    plain free cells only, each check per type (:func:`_typed_problem`); random targets drawn
    kind by kind (alphabetical), each among the cells enough of its clearing agents reach."""
    obstacles = base.obstacles
    terrain = base.terrain if base.terrain is not None else np.full(obstacles.shape, "", "<U1")
    targets, tkinds = list(base.targets), list(base.target_kinds)
    rows, cols = base.rows, base.cols
    plain = [(r, c) for r in range(rows) for c in range(cols) if not obstacles[r, c] and not terrain[r, c]]
    if scn.random_obstacles > 0 and with_obstacles:
        obstacles = _draw_typed_obstacles(scn, base, plain, rng, which)
    if sum(scn.random_targets.values()):
        _draw_typed_targets(scn, base, obstacles, plain, targets, tkinds, rng, which)
        targets, tkinds = _in_reading_order(targets, tkinds)
    problem = _typed_problem(scn, base, obstacles, targets, tkinds)
    if problem is not None:
        raise ValueError(problem + which)
    return dataclasses.replace(base, obstacles=obstacles, targets=tuple(targets), target_kinds=tuple(tkinds))


def _draw_typed_obstacles(
    scn: Scenario, base: Layout, plain: list[Cell], rng: np.random.Generator, which: str
) -> np.ndarray:
    """Random obstacles on the ``plain`` cells that are no start, target, exit or event cell:
    the first of :data:`MAX_OBSTACLE_DRAWS` draws with no :func:`_typed_problem`."""
    targets, tkinds = list(base.targets), list(base.target_kinds)
    kept = set(base.agent_starts) | set(targets) | {base.exit} | _event_cells(scn)
    candidates = [cell for cell in plain if cell not in kept]
    count = int(scn.random_obstacles * len(candidates))
    for _ in range(MAX_OBSTACLE_DRAWS):
        drawn = base.obstacles.copy()
        for idx in rng.choice(len(candidates), size=count, replace=False):
            drawn[candidates[int(idx)]] = True
        if _typed_problem(scn, base, drawn, targets, tkinds) is None:
            return drawn
    raise ValueError(
        f"random_obstacles: no draw{which} keeps every target reachable by the agents that clear "
        f"it and the exit by every agent type after {MAX_OBSTACLE_DRAWS} tries; "
        "lower random_obstacles"
    )


def _draw_typed_targets(
    scn: Scenario,
    base: Layout,
    obstacles: np.ndarray,
    plain: list[Cell],
    targets: list[Cell],
    tkinds: list[str],
    rng: np.random.Generator,
    which: str,
) -> None:
    """Append the random targets to ``targets`` and ``tkinds``, kind by kind (alphabetical),
    each on free ``plain`` cells that enough of its clearing agents reach."""
    reach = _reach_by_agent(scn, base, obstacles)
    taken = set(base.agent_starts) | set(targets) | {base.exit}
    for k in sorted(scn.random_targets):
        count = scn.random_targets[k]
        if not count:
            continue
        spec = scn.target_kinds[k]
        free = [
            cell
            for cell in plain
            if not obstacles[cell] and cell not in taken and _enough_reach(scn, base, spec, reach, cell)
        ]
        if count > len(free):
            raise ValueError(
                f"random_targets.{k}: {count} random targets but only {len(free)} free cells that enough "
                f"of the agents clearing {k!r} can reach{which}"
            )
        for idx in rng.choice(len(free), size=count, replace=False):
            targets.append(free[int(idx)])
            tkinds.append(k)
            taken.add(free[int(idx)])


def _agent_sources(scn: Scenario, base: Layout, obstacles: np.ndarray) -> list[tuple[str, tuple[int, int]]]:
    """(type, cell) of every agent that can ever be on the grid: the map's agents at their
    starts, then each possible joiner at its entry cell (one on a wall is left out: it waits
    until an ``open`` frees its cell)."""
    sources = list(zip(base.agent_types, base.agent_starts, strict=True))
    for ev in scn.events:
        if ev.kind != "join" or ev.agent_type not in base.agent_types:
            continue
        cell = ev.cell if ev.cell is not None else base.agent_starts[base.agent_types.index(ev.agent_type)]
        if obstacles[cell] and OBSTACLE not in scn.passes(ev.agent_type):
            continue
        sources.extend([(ev.agent_type, cell)] * (1 if ev.at is not None else event_count(ev)))
    return sources


def passable(scn: Scenario, agent_type: str, obstacles: np.ndarray, terrain: np.ndarray | None) -> np.ndarray:
    """bool (rows, cols): the cells agents of ``agent_type`` may enter: free cells, the terrain
    characters it passes, and obstacles if it passes ``"#"`` (the border never)."""
    passes = scn.passes(agent_type)
    cells = np.ones(obstacles.shape, bool) if OBSTACLE in passes else ~obstacles
    if terrain is not None:
        cells &= (terrain == "") | np.isin(terrain, [ch for ch in passes if ch != OBSTACLE])
    return cells


def _reach_by_agent(scn: Scenario, base: Layout, obstacles: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Per agent that can ever be on the grid, its type and the cells it can walk to through
    the cells its type passes (paths do not pass the open exit, as in :func:`hadq_env.graph.reachable`)."""
    through = None if scn.exit_requires_clear else base.exit
    grids: dict[str, np.ndarray] = {}
    cache: dict[tuple[str, tuple[int, int]], np.ndarray] = {}
    result = []
    for t, cell in _agent_sources(scn, base, obstacles):
        if (t, cell) not in cache:
            if t not in grids:
                grids[t] = ~passable(scn, t, obstacles, base.terrain)
            cache[(t, cell)] = graph.reachable(grids[t], [cell], through)
        result.append((t, cache[(t, cell)]))
    return result


def _enough_reach(
    scn: Scenario, base: Layout, spec: TargetKind, reach: list[tuple[str, np.ndarray]], cell: tuple[int, int]
) -> bool:
    """Whether as many distinct agents of the kind's clearing types reach ``cell`` as it needs
    (per type for a ``needs`` mapping or an ``order``, in all otherwise)."""
    needs = spec.needs
    if isinstance(needs, Mapping) or spec.order:
        per_type = needs if isinstance(needs, Mapping) else {t: spec.order.count(t) for t in spec.order}
        return all(sum(1 for t, r in reach if t == ty and r[cell]) >= n for ty, n in per_type.items())
    return sum(1 for t, r in reach if t in spec.clear_by and r[cell]) >= needs


def _typed_problem(
    scn: Scenario,
    base: Layout,
    obstacles: np.ndarray,
    targets: list[tuple[int, int]],
    tkinds: list[str],
) -> str | None:
    """What breaks the per-type reachability rule on this layout, or None: every target reached
    by as many distinct agents of its clearing types as it needs, the exit by some agent of
    each type. Rubble (a blocking target) counts as passable."""
    reach = _reach_by_agent(scn, base, obstacles)
    er, ec = base.exit
    for t in base.types:
        if not any(r[base.exit] for ty, r in reach if ty == t):
            return f"map: the exit at row {er}, column {ec} is unreachable for every agent of type {t!r}"
    for (r, c), k in zip(targets, tkinds, strict=True):
        spec = scn.target_kinds[k]
        if not _enough_reach(scn, base, spec, reach, (r, c)):
            return (
                f"map row {r}, column {c}: target {k!r} cannot be reached by enough of the agents that clear "
                f"it (needs {dict(spec.needs) if isinstance(spec.needs, Mapping) else spec.total_needs} "
                f"of types {list(spec.clear_by)}, through the cells each type passes)"
            )
    return None


def _event_cells(scn: Scenario) -> set[tuple[int, int]]:
    """Fixed cells of ``spawn`` and ``join`` events: random obstacles never cover them."""
    return {ev.cell for ev in scn.events if ev.cell is not None and ev.kind in ("spawn", "join")}
