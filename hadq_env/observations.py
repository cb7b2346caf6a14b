"""Observation encoders: ``flat``, ``grid`` (optionally egocentric),
``position`` and ``position_targets``, plus the global ``state()`` tensor."""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np
from gymnasium import spaces

from hadq_env.core import State, World

__all__ = [
    "OBS_MODES",
    "Channels",
    "ObsMode",
    "ObservationEncoder",
    "check_view_radius",
    "global_state",
    "state_space",
    "static_grid",
]

ObsMode = Literal["flat", "grid", "position", "position_targets"]
OBS_MODES: tuple[str, ...] = get_args(ObsMode)
MAX_MASKED_TARGETS = 16


def check_view_radius(mode: str, view_radius: Any) -> int | None:
    """``view_radius`` as an ``int`` (or ``None``: the whole grid), or a ValueError: it
    applies to ``flat`` and ``grid`` only and is a non-negative integer."""
    if view_radius is None:
        return None
    if mode not in ("flat", "grid"):
        raise ValueError(f"view_radius applies to obs_mode 'flat' or 'grid', not {mode!r}")
    if isinstance(view_radius, numbers.Integral) and not isinstance(view_radius, bool):
        view_radius = int(view_radius)
    if isinstance(view_radius, bool) or not isinstance(view_radius, int) or view_radius < 0:
        raise ValueError(f"view_radius must be a non-negative integer, got {view_radius!r}")
    return view_radius


@dataclass(frozen=True)
class Channels:
    """The one channel layout of the ``grid`` observation (:meth:`grid`) or of ``state()``
    (:meth:`state`): the names in order and the index where each group starts (obstacles
    are channel 0; ``None``: a group the layout has not). Every encoder reads its offsets here."""

    names: tuple[str, ...]
    obstacles: int
    terrain: int  # one channel per terrain character
    exit: int
    agents: int  # one channel per agent type (the grid: the other agents)
    targets: int  # one channel per target kind
    own: int | None = None  # the grid: the agent itself (``self``)
    visited: int | None = None  # the grid: the targets the agent visited
    discovered: int | None = None  # ``state()`` with hidden targets: the discovered ones

    @classmethod
    def grid(cls, world: World) -> Channels:
        """The ``grid`` observation's channels."""
        return cls._of(
            ("obstacles", ["obstacles"]),
            ("terrain", [f"terrain:{ch}" for ch in world.terrain_chars]),
            ("exit", ["exit"]),
            ("own", ["self"]),
            ("agents", [f"agents:{t}" for t in world.types]),
            ("targets", [f"targets:{k}" for k in world.kinds]),
            ("visited", ["visited"]),
        )

    @classmethod
    def state(cls, world: World) -> Channels:
        """The ``state()`` channels (``discovered`` with hidden targets only)."""
        return cls._of(
            ("obstacles", ["obstacles"]),
            ("terrain", [f"terrain:{ch}" for ch in world.terrain_chars]),
            ("exit", ["exit"]),
            ("agents", [f"agents:{t}" for t in world.types]),
            ("targets", [f"targets:{k}" for k in world.kinds]),
            *([("discovered", ["discovered"])] if world.hidden else []),
        )

    @classmethod
    def _of(cls, *groups: tuple[str, list[str]]) -> Channels:
        names: list[str] = []
        start: dict[str, int] = {}
        for group, members in groups:
            start[group] = len(names)
            names.extend(members)
        return cls(tuple(names), **start)

    def __len__(self) -> int:
        return len(self.names)


def grid_channels(world: World) -> list[str]:
    """Names of the ``grid`` channels, in order."""
    return list(Channels.grid(world).names)


def state_channels(world: World) -> list[str]:
    """Names of the ``state()`` channels, in order (``discovered`` with hidden targets only)."""
    return list(Channels.state(world).names)


class ObservationEncoder:
    """Encodes one agent's view of a :class:`~hadq_env.core.State` in one mode."""

    def __init__(self, world: World, mode: str, view_radius: int | None = None) -> None:
        if mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {', '.join(OBS_MODES)}; got {mode!r}")
        view_radius = check_view_radius(mode, view_radius)
        if mode == "position_targets" and world.n_targets > MAX_MASKED_TARGETS:
            spawns = world.n_targets - world.n_fixed_targets
            extra = f" ({world.n_fixed_targets} on the map, {spawns} possible spawns)" if spawns else ""
            raise ValueError(
                f"obs_mode 'position_targets' supports at most {MAX_MASKED_TARGETS} targets; "
                f"scenario {world.scenario.name!r} has {world.n_targets}{extra}"
            )
        self.world = world
        self.mode = mode
        self.view_radius = view_radius
        n_cells = world.n_cells
        self.space: spaces.Space[Any]
        if mode == "position":
            self.space = spaces.Discrete(n_cells)
        elif mode == "position_targets":
            self.space = spaces.Discrete(n_cells * 2**world.n_targets)
        else:
            self._n_channels = len(Channels.grid(world))
            if view_radius is None:
                shape: tuple[int, ...] = (self._n_channels, world.rows, world.cols)
            else:
                side = 2 * view_radius + 1
                shape = (self._n_channels, side, side)
            self._shape = shape
            if mode == "flat":
                shape = (int(np.prod(shape)),)
            self.space = spaces.Box(0.0, 1.0, shape, np.float32)
        self.set_world(world)

    def set_world(self, world: World) -> None:
        """Encode states of ``world`` (another layout of the same scenario: same spaces)."""
        self.world = world
        self._obstacles = world.obstacle  # the obstacles the static channels show
        if self.mode in ("position", "position_targets"):
            return
        self._static = static_grid(world, world.obstacle)
        if self.view_radius is not None:
            self._padded_static = self._padded(self._static)
        # For ``_full_view``: offsets into the flat grid, and its cache of the targets.
        n_cells = world.n_cells
        self._channels = ch = Channels.grid(world)
        assert ch.own is not None  # the grid has a ``self`` channel
        self._self_offset = ch.own * n_cells
        self._agent_offset = [(ch.agents + world.agent_type[i]) * n_cells for i in range(world.n_agents)]
        self._seen_present = -1  # never a bitmask: the first encode builds the target part
        self._seen_visitors: list[int] = []
        self._seen_helpers: list[int] = []
        self._seen_discovered = 0
        self._seen_target_cell: list[int] = []
        self._with_targets = np.zeros(0, np.float32)
        self._visited_offsets: list[list[int]] = []

    def _padded(self, static: np.ndarray) -> np.ndarray:
        r, w = self.view_radius or 0, self.world
        padded = np.zeros((self._n_channels, w.rows + 2 * r, w.cols + 2 * r), np.float32)
        padded[0] = 1.0
        padded[:, r : r + w.rows, r : r + w.cols] = static
        return padded

    def _track_obstacles(self, state: State) -> None:
        """Rebuild the static channels when debris fell or an obstacle opened (the state's
        obstacles are then a new tuple)."""
        if state.obstacle is not self._obstacles:
            self._obstacles = state.obstacle
            self._static = static_grid(self.world, state.obstacle)
            if self.view_radius is not None:
                self._padded_static = self._padded(self._static)
            self._seen_present = -1

    def encode(self, state: State, agent: int) -> Any:
        if self.mode == "position":
            return np.int64(state.pos[agent])
        if self.mode == "position_targets":  # the bits of the targets the team has discovered
            return np.int64(state.pos[agent] + self.world.n_cells * (state.present & state.discovered))
        self._track_obstacles(state)
        if self.view_radius is None:
            flat = self._full_view(state, agent)
            return flat if self.mode == "flat" else flat.reshape(self._shape)
        grid = self._grid(state, agent)
        return grid.ravel() if self.mode == "flat" else grid

    def _full_view(self, state: State, agent: int) -> np.ndarray:
        """The whole-grid view, flat (channel-major): a copy of the static channels with the
        present targets, then one write per agent and per target this agent visited. The
        target part is rebuilt only when what it shows changed since the last call: ``present``,
        ``visitors``, ``helpers``, ``discovered``, the targets' cells or the obstacles."""
        if (
            state.present != self._seen_present
            or state.visitors != self._seen_visitors
            or state.helpers != self._seen_helpers
            or state.discovered != self._seen_discovered
            or state.target_cell != self._seen_target_cell
        ):
            self._update_targets(state)
        flat = self._with_targets.copy()
        for offset in self._visited_offsets[agent]:
            flat[offset] = 1.0
        self_offset = self._self_offset
        agent_offset = self._agent_offset
        on_grid = state.on_grid
        for i, cell in enumerate(state.pos):
            if i == agent:
                flat[self_offset + cell] = 1.0
            elif on_grid[i]:
                flat[agent_offset[i] + cell] = 1.0
        return flat

    def _update_targets(self, state: State) -> None:
        w = self.world
        n_cells = w.n_cells
        target_channel, visited_channel = self._channels.targets, self._channels.visited
        assert visited_channel is not None  # the grid has a ``visited`` channel
        visited = visited_channel * n_cells
        flat = self._static.ravel().copy()
        visited_offsets: list[list[int]] = [[] for _ in range(w.n_agents)]
        shown = state.present & state.discovered  # hidden targets: the discovered ones only
        for j, cell in enumerate(state.target_cell):
            if (state.present >> j) & 1 and w.blocking[w.target_kind[j]]:
                flat[cell] = 1.0  # rubble is impassable while present (found or not, as the mask says)
            if (shown >> j) & 1:
                flat[(target_channel + w.target_kind[j]) * n_cells + cell] = 1.0
                seen = state.visitors[j] | state.helpers[j]
                for i in range(w.n_agents):
                    if (seen >> i) & 1:
                        visited_offsets[i].append(visited + cell)
        self._with_targets = flat
        self._visited_offsets = visited_offsets
        self._seen_present = state.present
        self._seen_visitors = state.visitors.copy()
        self._seen_helpers = state.helpers.copy()
        self._seen_discovered = state.discovered
        self._seen_target_cell = state.target_cell.copy()

    def _grid(self, state: State, agent: int) -> np.ndarray:
        """The egocentric view: the padded whole grid with agents and targets, then the
        window of ``2r+1`` cells around this agent."""
        w = self.world
        cols = w.cols
        ch = self._channels
        grid = self._padded_static.copy()
        off = r = self.view_radius or 0
        for i, cell in enumerate(state.pos):
            if state.on_grid[i] or i == agent:
                row, col = divmod(cell, cols)
                channel = ch.own if i == agent else ch.agents + w.agent_type[i]
                grid[channel, row + off, col + off] = 1.0
        bit = 1 << agent
        shown = state.present & state.discovered
        for j, cell in enumerate(state.target_cell):
            if (state.present >> j) & 1 and w.blocking[w.target_kind[j]]:
                row, col = divmod(cell, cols)
                grid[ch.obstacles, row + off, col + off] = 1.0  # rubble is impassable while present
            if (shown >> j) & 1:
                row, col = divmod(cell, cols)
                grid[ch.targets + w.target_kind[j], row + off, col + off] = 1.0
                if (state.visitors[j] | state.helpers[j]) & bit:
                    grid[ch.visited, row + off, col + off] = 1.0
        row, col = divmod(state.pos[agent], cols)
        side = 2 * r + 1
        return np.ascontiguousarray(grid[:, row : row + side, col : col + side])


def static_grid(world: World, obstacle: Any = None) -> np.ndarray:
    """Obstacles (``obstacle``, default the layout's), the terrain and the exit, other channels empty."""
    ch = Channels.grid(world)
    grid = np.zeros((len(ch), world.rows, world.cols), np.float32)
    _fill_static(world, grid, world.obstacle if obstacle is None else obstacle, ch)
    return grid


def _fill_static(world: World, grid: np.ndarray, obstacle: Any, ch: Channels) -> None:
    """The obstacles, the terrain and the exit channels of layout ``ch``."""
    grid[ch.obstacles] = np.asarray(obstacle, np.float32).reshape(world.rows, world.cols)
    if world.terrain:
        terrain = np.asarray(world.terrain).reshape(world.rows, world.cols)
        for k in range(len(world.terrain_chars)):
            grid[ch.terrain + k] = terrain == k + 1
    grid[ch.exit].flat[world.exit_cell] = 1.0


def state_space(world: World) -> spaces.Box:
    return spaces.Box(0.0, 1.0, (len(Channels.state(world)), world.rows, world.cols), np.float32)


def global_state(world: World, state: State) -> np.ndarray:
    """The global grid: obstacles, terrain, exit, one channel per agent type, one per target
    kind (every present target), and with hidden targets the discovered ones."""
    ch = Channels.state(world)
    grid = np.zeros((len(ch), world.rows, world.cols), np.float32)
    _fill_static(world, grid, state.obstacle, ch)
    for i, cell in enumerate(state.pos):
        if state.on_grid[i]:
            grid[ch.agents + world.agent_type[i]].flat[cell] = 1.0
    for j, cell in enumerate(state.target_cell):
        if (state.present >> j) & 1:
            grid[ch.targets + world.target_kind[j]].flat[cell] = 1.0
            if world.blocking[world.target_kind[j]]:
                grid[ch.obstacles].flat[cell] = 1.0  # rubble is impassable while present
            if ch.discovered is not None and (state.discovered >> j) & 1:
                grid[ch.discovered].flat[cell] = 1.0
    return grid
