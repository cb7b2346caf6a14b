"""What changes during an episode: the :class:`State`, and the randomness of an episode
(its layout and its event stream)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hadq_env.core.world import Event, Outcome, World, moves_mask
from hadq_env.scenario import Scenario


@dataclass
class State:
    """Everything that changes during an episode. ``present`` and the per-target ``visitors``
    / ``helpers`` are bitmasks (bit ``j`` = target slot ``j``; bit ``i`` = agent ``i``).
    ``obstacle`` and the move tables (``next_cell``, ``outcome``, per type when typed) start
    as the world's tuples; a ``debris`` or ``open`` replaces them with new tuples, so a user
    that kept the ones it saw knows by identity that they changed, and by the identity of
    their rows which cells did. The state holds the rules' state only: what observations or
    masks cache lives with their user."""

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
    rule_cells: set[int] = field(default_factory=set)
    """A step cache: the cells of the present targets, and the exit (a step whose movers reach
    none and that works on no rubble skips phases 4-5, see :func:`~hadq_env.core.phases.move`)."""
    rubble: dict[int, int] = field(default_factory=dict)  # cell -> slot of a present blocking target
    deadline: dict[int, int] = field(default_factory=dict)  # slot -> last step of its open window
    obstacle: tuple[bool, ...] = ()  # per cell
    next_cell: tuple[tuple[int, ...], ...] = ()  # per cell, per action (the world's table until changed)
    outcome: tuple[tuple[Outcome, ...], ...] = ()
    type_next_cell: tuple[tuple[tuple[int, ...], ...], ...] = ()  # per type, when typed
    type_outcome: tuple[tuple[tuple[Outcome, ...], ...], ...] = ()
    discovered: int = -1  # bitmask of discovered slots (every bit, -1, without hidden targets)
    found: list[int] = field(default_factory=list)  # per agent: targets it discovered in this step
    fired: list[int] = field(default_factory=list)  # per event: times it applied
    waiting: list[bool] = field(default_factory=list)  # per event: fired on a cell not yet eligible
    uniforms: list[list[list[float]]] = field(default_factory=list)  # [event][t][0: fire, 1: cell]

    def copy(self) -> State:
        """An independent copy (the obstacles and move tables are tuples, so they are shared)."""
        new = State(**{f: getattr(self, f) for f in self.__dataclass_fields__})
        for name in ("pos", "active", "on_grid", "visitors", "helpers", "events", "exited", "left"):
            setattr(new, name, getattr(self, name).copy())
        for name in ("joined", "target_cell", "target_at", "fired", "waiting", "found"):
            setattr(new, name, getattr(self, name).copy())
        new.rule_cells = set(self.rule_cells)
        new.rubble = dict(self.rubble)
        new.deadline = dict(self.deadline)
        return new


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


def action_mask(world: World, state: State, i: int) -> tuple[int, ...]:
    """Agent ``i``'s action mask (:func:`~hadq_env.core.world.moves_mask` of its cell's row,
    per type when typed, and :func:`rubble_bumps`): 1 for each action that is not a bump
    (``stay`` always 1)."""
    dests = agent_moves(world, state, i)
    return tuple(moves_mask(dests, rubble_bumps(world, state, i, dests)).tolist())


def agent_moves(world: World, state: State, i: int) -> tuple[int, ...]:
    """The row of the state's move table (its type's, when typed) for agent ``i``'s cell."""
    table = state.type_next_cell[world.agent_type[i]] if world.typed else state.next_cell
    return table[state.pos[i]]


def rubble_bumps(world: World, state: State, i: int, dests: Sequence[int]) -> tuple[bool, ...] | None:
    """Per destination in ``dests``, whether it is present rubble that agent ``i``'s type
    cannot clear (a move into it is a bump); None without present rubble."""
    rubble = state.rubble
    if not rubble:
        return None
    ty = world.agent_type[i]
    return tuple(d in rubble and not world.counts_for[ty][world.target_kind[rubble[d]]] for d in dests)


def _exit_open(world: World, state: State) -> bool:
    return state.present == 0 or not world.scenario.exit_requires_clear
