"""Where random debris may fall, for many environments at once.

The rule (:func:`hadq_env.core.debris_eligible`): a cell where a target could appear, whose
loss cuts no agent on the grid off from a present target, the exit or a pending joiner's
entry cell that it reaches now. Agents leave at the open exit, so paths do not pass it
(with ``exit_requires_clear`` they may).

Most cells cut nothing, and a local test proves it: if the walkable cells among the eight
around a cell join all its walkable neighbours up, down, left and right into one run around
it, any path through the cell can go round it instead. Only the cells that fail this test
(narrow passages, and cells next to the exit, where paths may end) are checked exactly, all
of them at once: each such (environment, cell) pair labels the pieces of its grid without
that cell (``scipy.ndimage.label``), and the cell is refused if some agent's piece then lacks
a wanted cell, or the exit, that its piece held before.
"""

from __future__ import annotations

import numpy as np

from hadq_env import core
from hadq_env.graph import neighbours, pieces
from hadq_env.vector.batch_state import BatchState
from hadq_env.vector.tables import impassable

__all__ = ["debris_eligible"]

# The eight cells around a cell, clockwise from the one above, as (row, col) offsets.
_RING = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))


def _locally_safe_table() -> np.ndarray:
    """Per 8-bit pattern of walkable ring cells (bit ``i`` = ``_RING[i]``): whether the
    walkable neighbours up, right, down and left (bits 0, 2, 4, 6) lie in one run of
    consecutive walkable ring cells (diagonal cells join their two sides)."""
    table = np.zeros(256, bool)
    for pattern in range(256):
        walk = [(pattern >> i) & 1 for i in range(8)]
        run = [-1] * 8
        label = 0
        for i in range(8):
            if walk[i] and run[i] < 0:
                j = i
                while walk[j] and run[j] < 0:  # forwards
                    run[j] = label
                    j = (j + 1) % 8
                j = (i - 1) % 8
                while walk[j] and run[j] < 0:  # and backwards round the ring
                    run[j] = label
                    j = (j - 1) % 8
                label += 1
        sides = {run[i] for i in (0, 2, 4, 6) if walk[i]}
        table[pattern] = len(sides) <= 1
    return table


_LOCALLY_SAFE = _locally_safe_table()


def debris_eligible(b: BatchState, envs: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """``candidates`` (``(len(envs), cells)``, the spawn-eligible cells of ``envs``) less the
    cells whose loss would cut an agent off from something it reaches now. With terrain or
    agent types (:func:`hadq_env.core.debris_eligible_by_type`), each type's agents walk the
    cells it passes, one test per type; a type that passes "#" crosses debris and is cut off
    by none."""
    tb = b.tables
    n_cells = tb.n_cells
    obstacle = b.obstacle.reshape(b.num_envs, n_cells)[envs]
    on_grid = b.on_grid[:, envs]
    if not tb.typed:
        return _eligible(b, envs, candidates, ~obstacle, np.where(on_grid, b.pos[:, envs], -1), None)
    out = candidates
    for ty in range(tb.n_types):
        mine = tb.agent_type == ty
        if tb.type_over[ty] or not (on_grid & mine[:, None]).any():
            continue
        walk = ~impassable(obstacle, tb.type_over[ty], tb.type_block[ty][None, :])
        src = np.where(on_grid & mine[:, None], b.pos[:, envs], -1)
        out = out & _eligible(b, envs, candidates, walk, src, ty)
    return out


def _eligible(
    b: BatchState, envs: np.ndarray, candidates: np.ndarray, walk: np.ndarray, src: np.ndarray, ty: int | None
) -> np.ndarray:
    """:func:`debris_eligible` for the sources ``src`` (``(N, D)`` cells, -1: none) that walk
    the cells ``walk`` (``(D, cells)``, a copy this may change); ``ty``: their type (``None``:
    every agent, untyped). The local test clears most candidates, the exact test the rest."""
    tb = b.tables
    through_exit = tb.exit_requires_clear
    if not through_exit:
        walk[:, tb.exit_cell] = False
        if (src == tb.exit_cell).any():
            return _with_source_on_exit(b, envs, candidates, walk, src, ty)
    unsafe = _locally_unsafe(walk, candidates, tb.rows, tb.cols, tb.exit_cell, through_exit)
    pair_env, pair_cell = np.nonzero(unsafe)
    if not len(pair_env):
        return candidates
    lost = _cut_off(b, envs, walk, src, pair_env, pair_cell)
    out = candidates.copy()
    out[pair_env[lost], pair_cell[lost]] = False
    return out


def _with_source_on_exit(
    b: BatchState, envs: np.ndarray, candidates: np.ndarray, walk: np.ndarray, src: np.ndarray, ty: int | None
) -> np.ndarray:
    """:func:`_eligible` of a batch where some agent stands on the open exit (it joined
    there): those rare envs take the core's rule (:func:`_core_eligible`), the others the
    batched one. The batched test models what an agent reaches as its piece of the grid;
    the core's :func:`hadq_env.core.cut_cells` gives an agent on the exit a search of its own
    from the exit that never walks back into it, whose answer hangs on the search's tree
    (it may refuse a cell whose loss leaves the agent another way out of the exit), so no
    test of pieces gives it and the one rule for such an env is the core's."""
    on_exit = (src == b.tables.exit_cell).any(axis=0)
    out = candidates.copy()
    for d in on_exit.nonzero()[0].tolist():
        out[d] = _core_eligible(b, int(envs[d]), candidates[d], ty)
    rest = ~on_exit
    if rest.any():
        out[rest] = _eligible(b, envs[rest], candidates[rest], walk[rest], src[:, rest], ty)
    return out


def _locally_unsafe(
    walk: np.ndarray, candidates: np.ndarray, rows: int, cols: int, exit_cell: int, through_exit: bool
) -> np.ndarray:
    """``(D, cells)``: the candidates the local test cannot clear (their walkable ring does
    not join their walkable sides; or, when paths end at the exit, next to it)."""
    n_envs, n_cells = walk.shape
    padded = np.zeros((n_envs, rows + 2, cols + 2), bool)
    padded[:, 1:-1, 1:-1] = walk.reshape(-1, rows, cols)
    pattern = np.zeros((n_envs, rows, cols), np.int64)
    for bit, (dr, dc) in enumerate(_RING):
        pattern |= padded[:, 1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols].astype(np.int64) << bit
    unsafe = candidates & ~_LOCALLY_SAFE[pattern.reshape(n_envs, n_cells)]
    if not through_exit:
        unsafe |= candidates & _near_exit(rows, cols, exit_cell)
    return unsafe


def _near_exit(rows: int, cols: int, exit_cell: int) -> np.ndarray:
    """(cells,) bool: the cells next to the exit."""
    near = np.zeros(rows * cols, bool)
    near[list(neighbours(rows, cols)[exit_cell])] = True
    return near


def _cut_off(
    b: BatchState,
    envs: np.ndarray,
    walk: np.ndarray,
    src: np.ndarray,
    pair_env: np.ndarray,
    pair_cell: np.ndarray,
) -> np.ndarray:
    """The exact test, ``(P,)`` bool per (env, cell) pair: whether some source's piece of the
    grid without the cell lacks a wanted cell (a present target, a pending joiner's entry
    cell; the exit, or when paths end there a cell next to it) that its piece held before."""
    tb = b.tables
    rows, cols, n_cells, exit_cell = tb.rows, tb.cols, tb.n_cells, tb.exit_cell
    through_exit = tb.exit_requires_clear
    wanted = b.cell_present.reshape(b.num_envs, n_cells)[envs].copy()
    pending = ~b.joined[:, envs]  # (N, D): joiners not yet on the grid
    ja, jd = np.nonzero(pending)
    wanted[jd, tb.starts[ja]] = True
    wanted[:, exit_cell] = through_exit  # else the exit is reached through the cells next to it
    near = _near_exit(rows, cols, exit_cell)
    before = pieces(walk, rows, cols)
    cut_walk = walk[pair_env]
    cut_walk[np.arange(len(pair_env)), pair_cell] = False
    after = pieces(cut_walk, rows, cols)
    lost = np.zeros(len(pair_env), bool)
    b_pairs = before[pair_env]  # (P, cells)
    w_pairs = wanted[pair_env]
    p = np.arange(len(pair_env))
    for i in range(src.shape[0]):
        s = src[i, pair_env]  # (P,)
        has = s >= 0
        s0 = np.maximum(s, 0)
        mine_before = b_pairs == b_pairs[p, s0][:, None]
        mine_after = after == after[p, s0][:, None]
        reach_lost = mine_before & ~mine_after & w_pairs
        lost |= has & reach_lost.any(axis=1)
        if not through_exit:
            exit_before = (mine_before & near).any(axis=1)
            exit_after = (mine_after & near).any(axis=1)
            lost |= has & exit_before & ~exit_after
    return lost


def _core_eligible(b: BatchState, e: int, candidates: np.ndarray, ty: int | None) -> np.ndarray:
    """The core's rule for env ``e`` (for the rare env with an agent on the exit), for the
    agents of type ``ty`` through the cells it passes (``None``: every agent, untyped)."""
    tb = b.tables
    n_cells = tb.n_cells
    world = tb.worlds[int(tb.env_scenario[e])]
    blocked = b.obstacle[e * n_cells : (e + 1) * n_cells]
    if ty is not None:
        blocked = blocked | tb.type_block[ty]
    obstacle = blocked.tolist()
    agents = [i for i in range(tb.n_agents) if ty is None or tb.agent_type[i] == ty]
    sources = sorted({int(b.pos[i, e]) for i in agents if b.on_grid[i, e]})
    wanted = set(np.flatnonzero(b.cell_present[e * n_cells : (e + 1) * n_cells]).tolist())
    wanted.update(int(tb.starts[i]) for i in range(tb.n_agents) if not b.joined[i, e])
    cut = core.cut_cells(world, obstacle, sources, wanted)
    out = candidates.copy()
    out[list(cut)] = False
    return out
