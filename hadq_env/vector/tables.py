"""The tables a batch is stepped from, compiled once from the worlds of its scenarios.

Everything the batched engine reads about the rules is here, as numpy arrays indexed the
way the engine looks them up: cells ``row * cols + col``, agents in ``possible_agents``
order, target kinds numbered ``scenario * n_kinds + kind`` (so that the scenarios of a batch
may differ in what their kinds count for, need and pay; the last kind is "no target"),
target slots padded to the batch's largest count (the last slot is "no target").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hadq_env import core
from hadq_env.core import STAY, Event, World
from hadq_env.observations import Channels
from hadq_env.scenario import Scenario

__all__ = ["EVENT_CODES", "LayoutBank", "Tables", "compile_tables", "impassable"]

# World-event kinds as codes (``Tables.ev_kind``); 0 pads a scenario with fewer events.
EVENT_CODES = {"spawn": 1, "debris": 2, "open": 3, "join": 4, "leave": 5}

# Fields that every scenario of a batch shares; targets, obstacles, events and what a kind
# counts for, needs and pays may differ.
SHARED_WORLD = (
    "rows",
    "cols",
    "n_actions",
    "types",
    "kinds",
    "agent_type",
    "starts",
    "exit_cell",
    "terrain",
    "terrain_chars",
    "type_passes",
    "hidden",
    "sense",
)
SHARED_SCENARIO = (
    "shaping",
    "max_cycles",
    "allow_stay",
    "joint_payout",
    "partial_once",
    "exit_requires_clear",
    "reward_mode",
    "typed",
)
NEVER = np.iinfo(np.int64).max  # an ``at`` or ``until`` that is never reached


@dataclass(frozen=True, eq=False)
class Tables:
    """The static tables of one batch (see the module docstring for the numbering)."""

    scenarios: tuple[Scenario, ...]
    worlds: tuple[World, ...]  # per distinct scenario: its fixed (or representative) layout
    env_scenario: np.ndarray  # (E,) index into ``scenarios``
    rows: int
    cols: int
    n_cells: int
    n_actions: int
    n_agents: int
    n_map_agents: int
    n_types: int
    n_kinds: int
    n_slots: int
    agent_type: np.ndarray  # (N,)
    starts: np.ndarray  # (N,) start cells, joiners' entry cells
    exit_cell: int
    entry: np.ndarray  # (cells,) bool: a start or a joiner's entry cell
    geo_next: np.ndarray  # (cells * A,) destination ignoring obstacles, -1 off the grid
    static_next: np.ndarray  # (cells * A,) destination with the first world's obstacles, -1: bump
    shaping_move: np.ndarray  # (cells * A,) shaping of the move (0 off the grid)
    distance: np.ndarray  # (cells,)
    # Kinds: (types, kinds + 1), (kinds + 1,), (kinds + 1, max needs) and per kind.
    counts_for: np.ndarray
    needs: np.ndarray
    find: np.ndarray
    order: np.ndarray  # the type of the n-th counted visit, -1: any
    within: np.ndarray
    blocking: np.ndarray
    # Rules.
    event_reward: np.ndarray  # (len(Event),) base reward by outcome
    max_cycles: int
    allow_stay: bool
    exit_requires_clear: bool
    partial_once: bool
    joint_clear: bool
    visit_pays: bool
    team: bool
    shaping: bool
    # World events, per distinct scenario (S, K); K = the most events of a scenario.
    n_world_events: int
    ev_kind: np.ndarray
    ev_at: np.ndarray
    ev_rate: np.ndarray  # < 0: an ``at`` event
    ev_count: np.ndarray
    ev_until: np.ndarray
    ev_cell: np.ndarray  # -1: a random eligible cell
    ev_slot: np.ndarray  # first target slot (spawn) or agent (join)
    ev_leave_agent: np.ndarray
    ev_leave_type: np.ndarray
    # What the engine must step: each flag switches a family of rules on.
    per_env_obstacles: bool  # layouts differ, or debris falls and walls open
    has_rubble: bool
    has_order: bool
    has_within: bool
    per_episode: np.ndarray  # (S,) bool: a new layout every reset
    # Capabilities per agent type: terrain, passes, hidden targets, needs per type.
    typed: bool  # the scenario's reachability rules go per type (terrain or agent types)
    moves_by_type: bool  # terrain or some type's passes: moves read the per-type tables below
    terrain: np.ndarray  # (cells,) 0 plain, else 1 + index into ``terrain_chars``
    n_terrain: int
    type_over: np.ndarray  # (types,) bool: the type passes "#" (obstacles and debris)
    type_block: np.ndarray  # (types, cells) bool: terrain the type does not pass
    type_static_next: np.ndarray  # (types * cells * A,) destinations with the first world's obstacles
    hidden: bool
    sense: np.ndarray  # (types,) Chebyshev sensing radius (the whole grid for None)
    discover_reward: float
    type_need: np.ndarray  # (kinds + 1, types): a needs mapping's count per type, n_agents + 1 without one
    has_type_needs: bool
    spawn_need: np.ndarray  # (kinds + 1, types): agents of each type a spawn needs to reach it
    spawn_by_type: np.ndarray  # (kinds + 1,) bool: ``spawn_need`` applies (a mapping or an order)
    # Observations: the channel layouts of ``grid`` and ``state()``.
    grid_channels: Channels
    state_channels: Channels


def compile_tables(scenarios: list[Scenario], env_scenario: np.ndarray) -> Tables:
    """The tables of a batch whose env ``e`` plays ``scenarios[env_scenario[e]]``."""
    worlds = [core.world_at(s, -1) for s in scenarios]
    _check_compatible(worlds)
    w = worlds[0]
    scn = w.scenario
    geo = np.array(
        [core._next_cells(w.rows, w.cols, (False,) * w.n_cells, c, w.n_actions) for c in range(w.n_cells)]
    )
    kinds = _kind_tables(worlds)
    ev = _event_tables(worlds)
    per_episode = np.array([s.layout_mode == "per_episode" for s in scenarios], bool)
    moves_walls = bool(np.isin(ev["ev_kind"], [EVENT_CODES["debris"], EVENT_CODES["open"]]).any())
    distinct_walls = any(x.obstacle != w.obstacle for x in worlds[1:])
    entry = np.zeros(w.n_cells, bool)
    entry[list(w.starts)] = True
    return Tables(
        scenarios=tuple(scenarios),
        worlds=tuple(worlds),
        env_scenario=env_scenario,
        rows=w.rows,
        cols=w.cols,
        n_cells=w.n_cells,
        n_actions=w.n_actions,
        n_agents=w.n_agents,
        n_map_agents=w.n_map_agents,
        n_types=len(w.types),
        n_kinds=len(w.kinds),
        n_slots=max(x.n_targets for x in worlds),
        agent_type=np.asarray(w.agent_type, np.int64),
        starts=np.asarray(w.starts, np.int64),
        exit_cell=w.exit_cell,
        entry=entry,
        **_move_tables(w, geo),
        **kinds,
        **_rule_tables(scn),
        n_world_events=max(len(x.world_events) for x in worlds),
        **ev,
        per_env_obstacles=bool(per_episode.any()) or moves_walls or distinct_walls,
        has_rubble=bool(kinds["blocking"].any()),
        has_order=bool((kinds["order"][:, 0] >= 0).any()),
        has_within=bool(kinds["within"].any()),
        per_episode=per_episode,
        typed=scn.typed,
        moves_by_type=bool(w.terrain) or w.typed,
        **_type_tables(w, geo),
        hidden=w.hidden,
        sense=np.asarray(w.sense, np.int64),
        discover_reward=float(scn.rewards.discover),
        has_type_needs=bool((kinds["type_need"] <= w.n_agents).any()),
        grid_channels=Channels.grid(w),
        state_channels=Channels.state(w),
    )


def _move_tables(w: World, geo: np.ndarray) -> dict[str, Any]:
    """``geo_next``, ``static_next``, ``shaping_move`` and ``distance``, from the grid's
    moves ``geo`` (``(cells, A)``, -1 off the grid) and the first world."""
    distance = np.asarray(w.distance, np.float64)
    d0, d1 = distance[:, None], distance[np.maximum(geo, 0)]
    sign = np.where(geo < 0, 0.0, (d1 < d0).astype(np.float64) - (d1 > d0))
    if w.n_actions > STAY:
        sign[:, STAY] = 0.0
    return {
        "geo_next": geo.reshape(-1).astype(np.int64),
        "static_next": np.asarray(w.next_cell, np.int64).reshape(-1),
        "shaping_move": (float(w.scenario.shaping) * sign).reshape(-1),
        "distance": distance,
    }


def _kind_tables(worlds: list[World]) -> dict[str, Any]:
    """What each kind (batch numbering: ``scenario * n_kinds + kind``, the last "no target")
    counts for, needs, pays, its order, window and whether it blocks; per type the needs of a
    mapping and what a spawn needs to reach."""
    w = worlds[0]
    n_types, n_kinds = len(w.types), len(w.kinds)
    size = len(worlds) * n_kinds + 1
    max_needs = max([1, *(n for x in worlds for n in x.needs)])
    t: dict[str, np.ndarray] = {
        "counts_for": np.zeros((n_types, size), bool),
        "needs": np.ones(size, np.int64),
        "find": np.zeros((n_types, size), np.float64),
        "order": np.full((size, max_needs + 1), -1, np.int64),
        "within": np.zeros(size, np.int64),
        "blocking": np.zeros(size, bool),
        "type_need": np.full((size, n_types), w.n_agents + 1, np.int64),
        "spawn_need": np.zeros((size, n_types), np.int64),
        "spawn_by_type": np.zeros(size, bool),
    }
    for s, x in enumerate(worlds):
        base = s * n_kinds
        t["counts_for"][:, base : base + n_kinds] = np.asarray(x.counts_for, bool).reshape(n_types, n_kinds)
        t["find"][:, base : base + n_kinds] = np.asarray(x.find, np.float64).reshape(n_types, n_kinds)
        for k in range(n_kinds):
            if x.type_needs[k]:
                t["type_need"][base + k] = t["spawn_need"][base + k] = x.type_needs[k]
                t["spawn_by_type"][base + k] = True
            elif x.order[k]:
                t["spawn_need"][base + k] = np.bincount(x.order[k], minlength=n_types)
                t["spawn_by_type"][base + k] = True
            t["needs"][base + k] = x.needs[k]
            t["within"][base + k] = x.within[k]
            t["blocking"][base + k] = x.blocking[k]
            t["order"][base + k, : len(x.order[k])] = x.order[k]
    return t


def _rule_tables(scn: Scenario) -> dict[str, Any]:
    """The base reward of each outcome and the scenario's rule switches."""
    rw = scn.rewards
    event_reward = np.full(len(Event), rw.step, np.float64)
    event_reward[[Event.NONE, Event.JOIN, Event.INACTIVE]] = 0.0
    event_reward[Event.BUMP] = rw.bump
    event_reward[Event.COLLISION] = rw.collision
    event_reward[Event.EXIT] = rw.exit
    return {
        "event_reward": 0.0 + event_reward,  # -0.0 pays 0.0, as in the core
        "max_cycles": scn.max_cycles,
        "allow_stay": scn.allow_stay,
        "exit_requires_clear": scn.exit_requires_clear,
        "partial_once": scn.partial_once,
        "joint_clear": scn.joint_payout == "clear",
        "visit_pays": scn.joint_payout == "visit",
        "team": scn.reward_mode == "team",
        "shaping": bool(scn.shaping),
    }


def _event_tables(worlds: list[World]) -> dict[str, Any]:
    """The world events, ``ev_*`` per (distinct scenario, event), padded to the most events."""
    shape = (len(worlds), max(len(x.world_events) for x in worlds))
    ev: dict[str, np.ndarray] = {
        "kind": np.zeros(shape, np.int64),
        "at": np.full(shape, NEVER, np.int64),
        "rate": np.full(shape, -1.0),
        "count": np.zeros(shape, np.int64),
        "until": np.full(shape, NEVER, np.int64),
        "cell": np.full(shape, -1, np.int64),
        "slot": np.zeros(shape, np.int64),
        "leave_agent": np.full(shape, -1, np.int64),
        "leave_type": np.full(shape, -1, np.int64),
    }
    for s, x in enumerate(worlds):
        for k, spec in enumerate(x.world_events):
            ev["kind"][s, k] = EVENT_CODES[spec.kind]
            if spec.at is not None:
                ev["at"][s, k] = spec.at
            else:
                ev["rate"][s, k] = float(spec.rate or 0.0)
            ev["count"][s, k] = spec.count
            if spec.until is not None:
                ev["until"][s, k] = spec.until
            ev["cell"][s, k] = spec.cell
            ev["slot"][s, k] = spec.slots[0] if spec.slots else 0
            ev["leave_agent"][s, k] = spec.leave_agent
            ev["leave_type"][s, k] = spec.leave_type
    return {f"ev_{name}": array for name, array in ev.items()}


def _type_tables(w: World, geo: np.ndarray) -> dict[str, Any]:
    """Terrain and what each agent type passes: the terrain codes, the types that pass "#",
    the terrain each type does not pass, and each type's moves over the first world."""
    n_cells = w.n_cells
    terrain = np.asarray(w.terrain or (0,) * n_cells, np.int64)
    type_over = np.array(["#" in p for p in w.type_passes], bool)
    type_block = np.zeros((len(w.types), n_cells), bool)
    for ty, passes in enumerate(w.type_passes):
        for k, ch in enumerate(w.terrain_chars):
            if ch not in passes:
                type_block[ty] |= terrain == k + 1
    blocked = impassable(
        np.asarray(w.obstacle, bool)[None, :], type_over[:, None], type_block
    )  # (types, cells)
    inside = geo >= 0
    type_static_next = np.where(inside[None] & ~blocked[:, np.maximum(geo, 0)], geo[None], -1)
    return {
        "terrain": terrain,
        "n_terrain": len(w.terrain_chars),
        "type_over": type_over,
        "type_block": type_block,
        "type_static_next": type_static_next.reshape(-1).astype(np.int64),
    }


def impassable(obstacle: np.ndarray, over: np.ndarray, block: np.ndarray) -> np.ndarray:
    """The rule of what an agent may not enter (broadcast over agents or types): an obstacle
    (debris included) unless its type passes "#" (``over``), or terrain its type does not
    pass (``block``); present rubble is no wall here (a move into it is work or a bump)."""
    return (obstacle & ~over) | block


class LayoutBank:
    """The layouts a batch has played, compiled into rows an environment starts from and
    stacked, so that the envs that reset copy theirs in one indexing per array: obstacles,
    the action mask of each cell (8 int8 packed in one int64), target cells, kinds (batch
    numbers) and presence, the slot on each cell (``slots``: none), the layout index."""

    KEPT = 1024  # layouts kept; when full, the bank starts again after its fixed layouts
    obstacle: np.ndarray  # (rows of the bank, cells) and so on: see ``_grow``
    cell_mask: np.ndarray
    target_cell: np.ndarray
    target_kind: np.ndarray
    present: np.ndarray
    cell_slot: np.ndarray
    layout_index: np.ndarray

    def __init__(self, tables: Tables) -> None:
        self.tables = tables
        self._index: dict[tuple[int, World], int] = {}
        self._grow(16)
        # The scenarios' fixed layouts first, kept for good (envs replay them without a copy).
        self.fixed = np.array([self.index(s, w) for s, w in enumerate(tables.worlds)], np.int64)
        self._permanent = dict(self._index)

    def _grow(self, size: int) -> None:
        tb = self.tables
        old = getattr(self, "obstacle", None)  # None: the first allocation
        fresh = {
            "obstacle": np.zeros((size, tb.n_cells), bool),
            "cell_mask": np.zeros((size, tb.n_cells), np.int64),
            "target_cell": np.zeros((size, tb.n_slots + 1), np.int64),
            "target_kind": np.zeros((size, tb.n_slots + 1), np.int64),
            "present": np.zeros((size, tb.n_slots + 1), bool),
            "cell_slot": np.zeros((size, tb.n_cells), np.int64),
            "layout_index": np.zeros(size, np.int64),
        }
        if old is not None:
            for name, array in fresh.items():
                array[: len(old)] = getattr(self, name)
        for name, array in fresh.items():
            setattr(self, name, array)

    def index(self, s: int, world: World) -> int:
        """The bank row of ``world``, a layout of distinct scenario ``s`` (compiled once)."""
        key = (s, world)
        row = self._index.get(key)
        if row is not None:
            return row
        if len(self._index) >= self.KEPT:
            self._index = dict(self._permanent)  # rows already copied to envs stay valid there
        row = len(self._index)
        if row >= len(self.obstacle):
            self._grow(2 * len(self.obstacle))
        self._fill(row, s, world)
        self._index[key] = row
        return row

    def _fill(self, row: int, s: int, world: World) -> None:
        tb = self.tables
        self.obstacle[row] = world.obstacle
        masks = np.zeros((tb.n_cells, 8), np.int8)
        masks[:, : tb.n_actions] = core.moves_mask(
            np.asarray(world.next_cell).reshape(tb.n_cells, tb.n_actions)
        )
        self.cell_mask[row] = masks.view(np.int64).reshape(-1)
        self.target_cell[row] = 0
        self.target_kind[row] = tb.counts_for.shape[1] - 1
        self.present[row] = False
        self.cell_slot[row] = tb.n_slots
        for j, (cell, kind) in enumerate(zip(world.target_cell, world.target_kind, strict=True)):
            self.target_kind[row, j] = s * tb.n_kinds + kind
            if j < world.n_fixed_targets:
                self.target_cell[row, j] = cell
                self.present[row, j] = True
                self.cell_slot[row, cell] = j
        self.layout_index[row] = world.layout_index

    def copy_to(self, batch: Any, envs: np.ndarray, rows: np.ndarray) -> None:
        """Give env ``envs[i]`` the rows of bank row ``rows[i]``."""
        n_envs = batch.num_envs
        batch.obstacle.reshape(n_envs, -1)[envs] = self.obstacle[rows]
        batch.cell_mask.reshape(n_envs, -1)[envs] = self.cell_mask[rows]
        batch.target_cell[envs] = self.target_cell[rows]
        batch.target_kind[envs] = self.target_kind[rows]
        batch.present[envs] = self.present[rows]
        batch.cell_slot.reshape(n_envs, -1)[envs] = self.cell_slot[rows]
        batch.layout[envs] = self.layout_index[rows]


def compatible(a: Scenario | World, b: Scenario | World) -> bool:
    """Whether two scenarios can share one RescueVectorEnv (the same map size, agents, kind
    names and rules; they may differ in targets, obstacles, events and in what their kinds
    count for, need and pay)."""
    try:
        _check_compatible([x if isinstance(x, World) else core.world_at(x, -1) for x in (a, b)])
    except ValueError:
        return False
    return True


def _check_compatible(worlds: list[World]) -> None:
    first = worlds[0]
    for s, w in enumerate(worlds[1:], start=1):
        pairs: list[tuple[str, Any, Any]] = [(n, getattr(w, n), getattr(first, n)) for n in SHARED_WORLD]
        pairs += [(n, getattr(w.scenario, n), getattr(first.scenario, n)) for n in SHARED_SCENARIO]
        pairs += [
            (f"rewards.{n}", getattr(w.scenario.rewards, n), getattr(first.scenario.rewards, n))
            for n in ("step", "bump", "collision", "exit", "discover")
        ]
        for name, value, expected in pairs:
            if value != expected:
                raise ValueError(
                    f"RescueVectorEnv: scenario {w.scenario.name!r} (distinct scenario {s}) differs from "
                    f"{first.scenario.name!r} in {name}; a batch may differ only in its targets, obstacles, "
                    "world events, layouts and its kinds' clear_by, needs, order, timing and rewards"
                )
