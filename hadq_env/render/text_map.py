"""The ``ansi`` text map (the module is not named ``ansi``, so that ``render.ansi`` is the function)."""

from __future__ import annotations

from hadq_env.core import State, World

UNDISCOVERED_CHAR = "?"  # a hidden target not yet discovered, in ``ansi``


def ansi(world: World, state: State) -> str:
    """The text map of the current state: removed targets are gone, agents stand where they are,
    terrain shows its character and a hidden target not yet discovered shows ``?``."""
    grid = [
        ["#" if state.obstacle[r * world.cols + c] else "." for c in range(world.cols)]
        for r in range(world.rows)
    ]
    for cell, k in enumerate(world.terrain):
        if k:
            r, c = divmod(cell, world.cols)
            grid[r][c] = world.terrain_chars[k - 1]
    er, ec = divmod(world.exit_cell, world.cols)
    grid[er][ec] = "@"
    for j, cell in enumerate(state.target_cell):
        if (state.present >> j) & 1:
            r, c = divmod(cell, world.cols)
            found = (state.discovered >> j) & 1
            grid[r][c] = world.kinds[world.target_kind[j]] if found else UNDISCOVERED_CHAR
    for i, cell in enumerate(state.pos):
        if state.on_grid[i]:
            r, c = divmod(cell, world.cols)
            grid[r][c] = world.types[world.agent_type[i]]
    return "\n".join("".join(row) for row in grid)
