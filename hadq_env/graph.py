"""The grid as a graph: the neighbours of a cell, the cells reachable from some sources, the
cells whose loss cuts a source off, and the pieces of many grids at once.

Cells are 4-connected (up, down, left, right). Agents leave the grid at the open exit, so a
search may be given a ``stop`` cell: it is reached but never walked on from.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["cut_cells", "neighbours", "pieces", "reachable", "walk"]


@functools.cache
def neighbours(rows: int, cols: int) -> tuple[tuple[int, ...], ...]:
    """Per cell (``row * cols + col``), its cells up, down, left and right inside the grid."""
    out = []
    for cell in range(rows * cols):
        r, c = divmod(cell, cols)
        near = ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1))
        out.append(tuple(nr * cols + nc for nr, nc in near if 0 <= nr < rows and 0 <= nc < cols))
    return tuple(out)


def reachable(
    blocked: np.ndarray, sources: Sequence[tuple[int, int]], stop: tuple[int, int] | None
) -> np.ndarray:
    """bool (rows, cols): the cells walked to from ``sources`` through cells not ``blocked``.
    ``stop`` (the open exit) is reached but never walked on from, even as a source;
    ``None`` lets paths pass every cell."""
    rows, cols = blocked.shape
    seen = np.zeros_like(blocked)
    queue = deque(sources)
    for s in sources:
        seen[s] = True
    while queue:
        r, c = queue.popleft()
        if (r, c) == stop:
            continue
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < rows and 0 <= nc < cols and not blocked[nr, nc] and not seen[nr, nc]:
                seen[nr, nc] = True
                queue.append((nr, nc))
    return seen


def walk(
    passable: Sequence[bool], rows: int, cols: int, src: int, stop: int = -1, avoid: int = -1
) -> set[int]:
    """The cells (``row * cols + col``) walked to from ``src`` through ``passable`` cells,
    never entering ``avoid``. ``stop`` (the open exit; -1: none) is reached but not walked on
    from, unless it is ``src`` itself: an agent standing on the exit walks out of it."""
    near = neighbours(rows, cols)
    seen = {src}
    queue = deque([src])
    while queue:
        cell = queue.popleft()
        if cell == stop and cell != src:
            continue
        for nxt in near[cell]:
            if nxt not in seen and passable[nxt] and nxt != avoid:
                seen.add(nxt)
                queue.append(nxt)
    return seen


def cut_cells(
    obstacle: Any,
    rows: int,
    cols: int,
    exit_cell: int,
    sources: Sequence[int],
    wanted: set[int],
    *,
    through_exit: bool,
) -> set[int]:
    """The free cells whose loss cuts some source off from a ``wanted`` cell or the exit that
    it reaches now. Agents leave at the open exit, so paths do not pass it (``through_exit``,
    as with ``exit_requires_clear``, lets them): the exit counts as reached from any cell next
    to it.

    One iterative depth-first search per piece of the grid that holds a source (Tarjan's
    articulation points), O(cells) in all: without a cell ``c`` of the search tree, each
    subtree of a child ``v`` with ``low[v] >= disc[c]`` is a piece of its own and the rest of
    the piece stays together. ``c`` is a cut cell if one of the pieces left holds a source
    but not every wanted cell of the piece, or no cell next to the exit while it had one.
    A source standing on the exit (a joiner that entered there) walks out of it but never
    back through it: its search is its own."""
    n_cells = rows * cols
    near = neighbours(rows, cols)
    walkable = [not obstacle[c] for c in range(n_cells)]
    if not through_exit:
        walkable[exit_cell] = False
    is_source = [0] * n_cells
    on_exit = []
    for cell in sources:
        if walkable[cell]:
            is_source[cell] = 1
        else:
            on_exit.append(cell)
    is_wanted = [0] * n_cells
    for cell in wanted:
        is_wanted[cell] = 1
    near_exit = [0] * n_cells  # reaching such a cell reaches the exit
    if through_exit:
        is_wanted[exit_cell] = 1
    else:
        for cell in near[exit_cell]:
            near_exit[cell] = 1
    cut: set[int] = set()
    disc = [-1] * n_cells
    for root in sources:
        if walkable[root] and disc[root] < 0:
            cut |= _cuts_of_piece(root, walkable, near, disc, is_source, is_wanted, near_exit)
    for root in on_exit:  # it has reached the exit; its search walks out, never back in
        alone = [0] * n_cells
        alone[root] = 1
        searched = [-1] * n_cells
        cut |= _cuts_of_piece(root, walkable, near, searched, alone, is_wanted, [0] * n_cells, root)
    return cut


def _cuts_of_piece(
    root: int,
    walkable: list[bool],
    near: tuple[tuple[int, ...], ...],
    disc: list[int],
    is_source: list[int],
    is_wanted: list[int],
    near_exit: list[int],
    outside: int = -1,
) -> set[int]:
    """The cut cells (:func:`cut_cells`) of the piece of the grid that holds ``root``, by one
    iterative depth-first search that marks its cells in ``disc`` (shared by the pieces of
    one call, so a piece is searched once). ``outside`` (a source on the exit: ``root``
    itself) is a cell the search starts from but never walks back into."""
    n_cells = len(walkable)
    low = [0] * n_cells
    n_src, n_want, n_near = is_source.copy(), is_wanted.copy(), near_exit.copy()  # per subtree
    cut_off: dict[int, list[int]] = {}  # cell -> the children whose subtrees it cuts off
    order = 0
    piece = [root]
    disc[root] = low[root] = order
    order += 1
    stack = [(root, -1, iter(near[root]))]
    while stack:
        cell, parent, todo = stack[-1]
        child = next(todo, -1)
        if child >= 0:
            if not walkable[child] or child == outside:
                continue
            if disc[child] < 0:
                disc[child] = low[child] = order
                order += 1
                piece.append(child)
                stack.append((child, cell, iter(near[child])))
            elif child != parent and disc[child] < low[cell]:
                low[cell] = disc[child]
            continue
        stack.pop()
        if parent >= 0:
            if low[cell] < low[parent]:
                low[parent] = low[cell]
            if low[cell] >= disc[parent]:
                cut_off.setdefault(parent, []).append(cell)
            n_src[parent] += n_src[cell]
            n_want[parent] += n_want[cell]
            n_near[parent] += n_near[cell]
    total_want, total_near, total_src = n_want[root], n_near[root], n_src[root]
    cut: set[int] = set()
    for c in piece:
        children = cut_off.get(c)
        if children is None:  # the piece stays whole without ``c``: only ``c`` itself is lost
            if total_src - is_source[c] and (is_wanted[c] or (total_near and total_near == near_exit[c])):
                cut.add(c)
            continue
        parts = [(n_src[v], n_want[v], n_near[v]) for v in children]
        parts.append(
            (
                total_src - is_source[c] - sum(p[0] for p in parts),
                total_want - is_wanted[c] - sum(p[1] for p in parts),
                total_near - near_exit[c] - sum(p[2] for p in parts),
            )
        )
        if any(src and (want < total_want or (total_near and not by_exit)) for src, want, by_exit in parts):
            cut.add(c)
    return cut


def pieces(walkable: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """``(K, cells)`` labels of the pieces of ``K`` grids (walkable masks ``(K, cells)``),
    all labelled at once by ``scipy.ndimage.label`` (4-connected within each grid); cells
    that are not walkable get their own negative label, so that they share no piece."""
    from scipy import ndimage  # on first use: ``import hadq_env`` does not load SciPy

    k, n_cells = walkable.shape
    label, _ = ndimage.label(walkable.reshape(k, rows, cols), structure=_IN_ONE_GRID)
    return np.where(walkable, label.reshape(k, n_cells), -1 - np.arange(n_cells, dtype=np.int64)[None, :])


# 4-neighbours within one grid of a (grid, row, col) stack, never across grids.
_IN_ONE_GRID = np.zeros((3, 3, 3), bool)
_IN_ONE_GRID[1] = [[False, True, False], [True, True, True], [False, True, False]]
