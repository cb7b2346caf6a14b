"""Observation encoders (SPEC section 5): ``flat``, ``grid`` (optionally egocentric),
``position`` and ``position_targets``, plus the global ``state()`` tensor."""

from __future__ import annotations

import numbers
from typing import Any, Literal

import numpy as np
from gymnasium import spaces

from hadq_env.core import State, World

__all__ = ["OBS_MODES", "ObsMode", "ObservationEncoder", "global_state", "state_space"]

ObsMode = Literal["flat", "grid", "position", "position_targets"]
OBS_MODES: tuple[str, ...] = ("flat", "grid", "position", "position_targets")
MAX_MASKED_TARGETS = 16


def grid_channels(world: World) -> list[str]:
    """Names of the ``grid`` channels, in order."""
    return [
        "obstacles",
        "exit",
        "self",
        *(f"agents:{t}" for t in world.types),
        *(f"targets:{k}" for k in world.kinds),
        "visited",
    ]


def state_channels(world: World) -> list[str]:
    """Names of the ``state()`` channels, in order."""
    return [
        "obstacles",
        "exit",
        *(f"agents:{t}" for t in world.types),
        *(f"targets:{k}" for k in world.kinds),
    ]


class ObservationEncoder:
    """Encodes one agent's view of a :class:`~hadq_env.core.State` in one mode."""

    def __init__(self, world: World, mode: str, view_radius: int | None = None) -> None:
        if mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {', '.join(OBS_MODES)}; got {mode!r}")
        if view_radius is not None:
            if mode not in ("flat", "grid"):
                raise ValueError(f"view_radius applies to obs_mode 'flat' or 'grid', not {mode!r}")
            if isinstance(view_radius, numbers.Integral) and not isinstance(view_radius, bool):
                view_radius = int(view_radius)
            if isinstance(view_radius, bool) or not isinstance(view_radius, int) or view_radius < 0:
                raise ValueError(f"view_radius must be a non-negative integer, got {view_radius!r}")
        if mode == "position_targets" and world.n_targets > MAX_MASKED_TARGETS:
            raise ValueError(
                f"obs_mode 'position_targets' supports at most {MAX_MASKED_TARGETS} targets; "
                f"scenario {world.scenario.name!r} has {world.n_targets}"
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
            self._static = _static_grid(world)
            self._n_channels = len(grid_channels(world))
            if view_radius is None:
                shape: tuple[int, ...] = (self._n_channels, world.rows, world.cols)
            else:
                side = 2 * view_radius + 1
                shape = (self._n_channels, side, side)
                r = view_radius
                padded = np.zeros((self._n_channels, world.rows + 2 * r, world.cols + 2 * r), np.float32)
                padded[0] = 1.0
                padded[:, r : r + world.rows, r : r + world.cols] = self._static
                self._padded_static = padded
            if mode == "flat":
                shape = (int(np.prod(shape)),)
            self.space = spaces.Box(0.0, 1.0, shape, np.float32)

    def encode(self, state: State, agent: int) -> Any:
        if self.mode == "position":
            return np.int64(state.pos[agent])
        if self.mode == "position_targets":
            return np.int64(state.pos[agent] + self.world.n_cells * state.present)
        grid = self._grid(state, agent)
        return grid.ravel() if self.mode == "flat" else grid

    def _grid(self, state: State, agent: int) -> np.ndarray:
        w = self.world
        cols = w.cols
        n_types = len(w.types)
        visited_channel = 3 + n_types + len(w.kinds)
        if self.view_radius is None:
            grid = self._static.copy()
            off_r = off_c = 0
        else:
            grid = self._padded_static.copy()
            off_r = off_c = self.view_radius
        for i, cell in enumerate(state.pos):
            if state.on_grid[i] or i == agent:
                r, c = divmod(cell, cols)
                channel = 2 if i == agent else 3 + w.agent_type[i]
                grid[channel, r + off_r, c + off_c] = 1.0
        bit = 1 << agent
        for j, cell in enumerate(w.target_cell):
            if (state.present >> j) & 1:
                r, c = divmod(cell, cols)
                grid[3 + n_types + w.target_kind[j], r + off_r, c + off_c] = 1.0
                if (state.visitors[j] | state.helpers[j]) & bit:
                    grid[visited_channel, r + off_r, c + off_c] = 1.0
        if self.view_radius is None:
            return grid
        r, c = divmod(state.pos[agent], cols)
        side = 2 * self.view_radius + 1
        return np.ascontiguousarray(grid[:, r : r + side, c : c + side])


def _static_grid(world: World) -> np.ndarray:
    grid = np.zeros((len(grid_channels(world)), world.rows, world.cols), np.float32)
    grid[0] = np.asarray(world.obstacle, np.float32).reshape(world.rows, world.cols)
    grid[1].flat[world.exit_cell] = 1.0
    return grid


def state_space(world: World) -> spaces.Box:
    return spaces.Box(0.0, 1.0, (len(state_channels(world)), world.rows, world.cols), np.float32)


def global_state(world: World, state: State) -> np.ndarray:
    """The global grid: obstacles, exit, one channel per agent type, one per target kind."""
    n_types = len(world.types)
    grid = np.zeros((len(state_channels(world)), world.rows, world.cols), np.float32)
    grid[0] = np.asarray(world.obstacle, np.float32).reshape(world.rows, world.cols)
    grid[1].flat[world.exit_cell] = 1.0
    for i, cell in enumerate(state.pos):
        if state.on_grid[i]:
            grid[2 + world.agent_type[i]].flat[cell] = 1.0
    for j, cell in enumerate(world.target_cell):
        if (state.present >> j) & 1:
            grid[2 + n_types + world.target_kind[j]].flat[cell] = 1.0
    return grid
