"""Drawing: ``ansi`` text and ``rgb_array`` frames in pure numpy; a pygame window for
``human`` (pygame is imported only when a window opens)."""

from __future__ import annotations

from typing import Any

import numpy as np

from hadq_env.core import State, World

CELL = 40


def ansi(world: World, state: State) -> str:
    """The text map of the current state: removed targets are gone, agents stand where they are."""
    grid = [
        ["#" if world.obstacle[r * world.cols + c] else "." for c in range(world.cols)]
        for r in range(world.rows)
    ]
    er, ec = divmod(world.exit_cell, world.cols)
    grid[er][ec] = "@"
    for j, cell in enumerate(world.target_cell):
        if (state.present >> j) & 1:
            r, c = divmod(cell, world.cols)
            grid[r][c] = world.kinds[world.target_kind[j]]
    for i, cell in enumerate(state.pos):
        if state.on_grid[i]:
            r, c = divmod(cell, world.cols)
            grid[r][c] = world.types[world.agent_type[i]]
    return "\n".join("".join(row) for row in grid)


def rgb_array(world: World, state: State) -> np.ndarray:
    raise NotImplementedError


class Window:
    def __init__(self, width: int, height: int, fps: int) -> None:
        raise NotImplementedError

    def show(self, frame: np.ndarray) -> Any:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError
