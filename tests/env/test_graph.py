"""The grid graph (hadq_env/graph.py): neighbours, the cells reachable from some sources with
the open exit reached but not passed, the cells whose loss cuts a source off, and the pieces
of many grids at once. Grids are written as text: ``#`` an obstacle, ``@`` the exit, ``S`` a
source, ``w`` a wanted cell; cells are numbered ``row * cols + col``."""

from __future__ import annotations

import random

import numpy as np
import pytest

from hadq_env import graph


def grid(text: str) -> tuple[list[str], int, int]:
    rows = text.split()
    return rows, len(rows), len(rows[0])


def cells(rows: list[str], chars: str) -> list[int]:
    cols = len(rows[0])
    return [r * cols + c for r, row in enumerate(rows) for c, ch in enumerate(row) if ch in chars]


def passable(rows: list[str]) -> list[bool]:
    return [ch != "#" for row in rows for ch in row]


def as_set(reach: np.ndarray) -> set[tuple[int, int]]:
    return {(int(r), int(c)) for r, c in np.argwhere(reach)}


# ---------------------------------------------------------------------- neighbours


def test_neighbours_up_down_left_right_inside_the_grid() -> None:
    near = graph.neighbours(2, 3)
    assert near == ((3, 1), (4, 0, 2), (5, 1), (0, 4), (1, 3, 5), (2, 4))


def test_neighbours_of_a_single_row_and_a_single_cell() -> None:
    assert graph.neighbours(1, 3) == ((1,), (0, 2), (1,))
    assert graph.neighbours(1, 1) == ((),)


# ---------------------------------------------------------------------- reachable (rows, cols)

WALLED = """
S.#..
..#.@
###..
"""


def test_reachable_stays_behind_the_wall() -> None:
    rows, _, _ = grid(WALLED)
    blocked = np.array([[ch == "#" for ch in row] for row in rows])
    reach = graph.reachable(blocked, [(0, 0)], (1, 4))
    assert as_set(reach) == {(0, 0), (0, 1), (1, 0), (1, 1)}
    assert reach.shape == (3, 5)
    assert reach.dtype == bool


def test_reachable_reaches_the_stop_cell_but_does_not_pass_it() -> None:
    blocked = np.array([[False, False, False, True, False]])
    reach = graph.reachable(blocked, [(0, 0)], (0, 1))
    assert as_set(reach) == {(0, 0), (0, 1)}
    assert as_set(graph.reachable(blocked, [(0, 0)], None)) == {(0, 0), (0, 1), (0, 2)}


def test_reachable_from_several_sources_and_from_the_stop_cell_itself() -> None:
    rows, _, _ = grid(WALLED)
    blocked = np.array([[ch == "#" for ch in row] for row in rows])
    right = {(0, 3), (0, 4), (1, 3), (1, 4), (2, 3), (2, 4)}
    reach = graph.reachable(blocked, [(0, 0), (2, 3)], (1, 4))
    assert as_set(reach) == {(0, 0), (0, 1), (1, 0), (1, 1)} | right
    # A source on the stop cell is reached, but not walked on from.
    assert as_set(graph.reachable(blocked, [(1, 4)], (1, 4))) == {(1, 4)}


# ---------------------------------------------------------------------- walk (flat cells)

ROOM = """
S...
.##.
...@
"""


def test_walk_around_the_room_with_the_exit_reached_not_passed() -> None:
    rows, r, c = grid(ROOM)
    ok = passable(rows)
    assert graph.walk(ok, r, c, 0, stop=11) == {0, 1, 2, 3, 4, 7, 8, 9, 10, 11}
    # The exit as a corridor's middle: what lies beyond it is not reached.
    assert graph.walk([True] * 4, 1, 4, 0, stop=2) == {0, 1, 2}
    assert graph.walk([True] * 4, 1, 4, 0) == {0, 1, 2, 3}


def test_walk_never_enters_the_avoided_cell() -> None:
    rows, r, c = grid(ROOM)
    ok = passable(rows)
    assert graph.walk(ok, r, c, 0, stop=11, avoid=1) == {0, 4, 8, 9, 10, 11}
    assert graph.walk(ok, r, c, 0, stop=11, avoid=4) == {0, 1, 2, 3, 7, 11}
    assert graph.walk([True] * 4, 1, 4, 0, avoid=1) == {0}


def test_walk_from_the_stop_cell_walks_out_of_it() -> None:
    assert graph.walk([True] * 4, 1, 4, 2, stop=2) == {0, 1, 2, 3}
    rows, r, c = grid(ROOM)
    assert graph.walk(passable(rows), r, c, 11, stop=11) == {0, 1, 2, 3, 4, 7, 8, 9, 10, 11}


def test_walk_from_an_enclosed_cell_is_that_cell() -> None:
    assert graph.walk([False, True, False], 1, 3, 1) == {1}


# ---------------------------------------------------------------------- cut cells


def cut(text: str, *, through_exit: bool = False) -> set[int]:
    rows, r, c = grid(text)
    obstacle = [not p for p in passable(rows)]
    (exit_cell,) = cells(rows, "@")
    wanted = set(cells(rows, "w"))
    return graph.cut_cells(obstacle, r, c, exit_cell, cells(rows, "S"), wanted, through_exit=through_exit)


def test_cut_cells_of_a_corridor_to_the_exit() -> None:
    assert cut("S...@") == {1, 2, 3}
    # With ``exit_requires_clear`` the exit is a wanted cell walked into: it cuts itself off.
    assert cut("S...@", through_exit=True) == {1, 2, 3, 4}
    assert cut("S..w.#@") == {1, 2, 3}


def test_cut_cells_of_an_open_room_are_only_a_wanted_cell_itself() -> None:
    assert cut("S...\n....\n...@") == set()
    assert cut("S..w\n....\n...@") == {3}


def test_cut_cells_of_a_narrow_passage() -> None:
    text = """
    S.#w.
    .....
    ##.##
    ...@.
    """
    # 6 and 7 lead on from the start, 8 to w, 12 through the wall, 17 the one cell by the exit
    assert cut(text) == {3, 6, 7, 8, 12, 17}


def test_cut_cells_match_removing_each_cell_in_turn() -> None:
    """On random grids, a free cell that is no source and not the exit is cut iff without it
    some source reaches less of the wanted cells or the exit than it reached before."""
    rng = random.Random(7)
    for _ in range(200):
        r, c = rng.randint(1, 5), rng.randint(1, 5)
        n = r * c
        exit_cell = rng.randrange(n)
        obstacle = [rng.random() < 0.3 and cell != exit_cell for cell in range(n)]
        sources = sorted({s for s in rng.sample(range(n), min(n, 2)) if not obstacle[s] and s != exit_cell})
        wanted = set(rng.sample(range(n), min(n, 2)))
        through = rng.random() < 0.3
        stop = -1 if through else exit_cell
        goals = wanted | {exit_cell} if through else wanted - {exit_cell}
        ok = [not o for o in obstacle]
        expected = set()
        for cell in range(n):
            if obstacle[cell] or cell in sources or cell == exit_cell:
                continue
            for s in sources:
                before = graph.walk(ok, r, c, s, stop)
                after = graph.walk(ok, r, c, s, stop, avoid=cell)
                lost_goal = any(g in before and g not in after for g in goals)
                lost_exit = not through and exit_cell in before and exit_cell not in after
                if lost_goal or lost_exit:
                    expected.add(cell)
        got = graph.cut_cells(obstacle, r, c, exit_cell, sources, wanted, through_exit=through)
        assert {x for x in got if x not in sources and x != exit_cell} == expected


# ---------------------------------------------------------------------- pieces


def test_pieces_label_each_grid_apart() -> None:
    walkable = np.array(
        [
            [True, False, True, True, False, True],  # 2 x 3: two pieces, the columns
            [True, True, True, True, True, True],  # one piece
        ]
    )
    label = graph.pieces(walkable, 2, 3)
    assert label.tolist() == [[1, -2, 2, 1, -5, 2], [3, 3, 3, 3, 3, 3]]


@pytest.mark.parametrize("shape", [(1, 4), (3, 2)])
def test_pieces_never_join_grids_or_blocked_cells(shape: tuple[int, int]) -> None:
    rows, cols = shape
    walkable = np.zeros((3, rows * cols), bool)
    walkable[0] = True
    walkable[2] = True
    label = graph.pieces(walkable, rows, cols)
    assert len(set(label[0].tolist())) == 1
    assert len(set(label[2].tolist())) == 1
    assert label[0, 0] != label[2, 0]
    assert sorted(label[1].tolist()) == sorted(-1 - np.arange(rows * cols))
