"""Simultaneous-move collisions (docs/rules.md, step 2) on small non-square maps: same cell,
swaps, moving into an agent that stays put (by choice, by a bump, by being blocked), chains,
rotations, and moves onto the exit; with the reward and event of every agent involved."""

from __future__ import annotations

import pytest
from conftest import DOWN, LEFT, RIGHT, STAY, UP, Runner, Step

from hadq_env import Event


def assert_outcome(s: Step, expected: dict[str, tuple[tuple[int, int], float, Event]]) -> None:
    """Every agent's (position, reward, event) after a step."""
    got = {a: (s.pos(a), s.rewards[a], s.event(a)) for a in s.rewards}
    assert got == expected


def test_two_agents_into_the_same_cell_are_blocked() -> None:
    run = Runner("""
        H.M.
        ...@
        """)
    s = run.step(H_0=RIGHT, M_0=LEFT)
    assert_outcome(s, {"H_0": ((0, 0), -10.0, Event.COLLISION), "M_0": ((0, 2), -10.0, Event.COLLISION)})


def test_three_agents_into_the_same_cell_are_blocked() -> None:
    run = Runner("""
        .H..
        H.M.
        ...@
        """)
    s = run.step(H_0=DOWN, H_1=RIGHT, M_0=LEFT)
    assert_outcome(
        s,
        {
            "H_0": ((0, 1), -10.0, Event.COLLISION),
            "H_1": ((1, 0), -10.0, Event.COLLISION),
            "M_0": ((1, 2), -10.0, Event.COLLISION),
        },
    )


def test_the_agent_leaving_a_contested_cell_is_not_run_into() -> None:
    run = Runner("""
        HRM.
        ...@
        """)
    s = run.step(H_0=RIGHT, R_0=DOWN, M_0=LEFT)
    assert_outcome(
        s,
        {
            "H_0": ((0, 0), -10.0, Event.COLLISION),
            "R_0": ((1, 1), -1.0, Event.MOVE),
            "M_0": ((0, 2), -10.0, Event.COLLISION),
        },
    )


@pytest.mark.parametrize(
    ("text", "actions"),
    [
        ("HM..\n...@", {"H_0": RIGHT, "M_0": LEFT}),
        ("H...\nM..@", {"H_0": DOWN, "M_0": UP}),
    ],
    ids=["horizontal", "vertical"],
)
def test_swap_is_blocked(text: str, actions: dict[str, int]) -> None:
    run = Runner(text)
    start = {a: run.pos(a) for a in actions}
    s = run.step(**actions)
    assert_outcome(s, {a: (start[a], -10.0, Event.COLLISION) for a in actions})


def test_moving_into_an_agent_that_stays_blocks_both() -> None:
    run = Runner("HM..\n...@", allow_stay=True)
    s = run.step(H_0=RIGHT, M_0=STAY)
    assert_outcome(s, {"H_0": ((0, 0), -10.0, Event.COLLISION), "M_0": ((0, 1), -10.0, Event.COLLISION)})


def test_moving_into_an_agent_that_bumps_blocks_the_mover_only() -> None:
    run = Runner("HM..\n...@")
    s = run.step(H_0=RIGHT, M_0=UP)
    assert_outcome(s, {"H_0": ((0, 0), -10.0, Event.COLLISION), "M_0": ((0, 1), -50.0, Event.BUMP)})


def test_chain_behind_a_bump_is_blocked() -> None:
    run = Runner("HHM#\n...@")
    s = run.step(H_0=RIGHT, H_1=RIGHT, M_0=RIGHT)
    assert_outcome(
        s,
        {
            "H_0": ((0, 0), -10.0, Event.COLLISION),
            "H_1": ((0, 1), -10.0, Event.COLLISION),  # blocked and run into: paid once
            "M_0": ((0, 2), -50.0, Event.BUMP),
        },
    )


def test_chain_behind_a_same_cell_conflict_is_blocked() -> None:
    run = Runner("HM.R\n...@")
    s = run.step(H_0=RIGHT, M_0=RIGHT, R_0=LEFT)
    assert_outcome(
        s,
        {
            "H_0": ((0, 0), -10.0, Event.COLLISION),
            "M_0": ((0, 1), -10.0, Event.COLLISION),
            "R_0": ((0, 3), -10.0, Event.COLLISION),
        },
    )


def test_chain_behind_a_stayer_is_blocked() -> None:
    run = Runner("HMR.\n...@", allow_stay=True)
    s = run.step(H_0=RIGHT, M_0=RIGHT, R_0=STAY)
    assert_outcome(
        s,
        {
            "H_0": ((0, 0), -10.0, Event.COLLISION),
            "M_0": ((0, 1), -10.0, Event.COLLISION),
            "R_0": ((0, 2), -10.0, Event.COLLISION),
        },
    )


def test_a_train_moves_together() -> None:
    run = Runner("HMR.\n...@")
    s = run.step(H_0=RIGHT, M_0=RIGHT, R_0=DOWN)
    assert_outcome(
        s,
        {
            "H_0": ((0, 1), -1.0, Event.MOVE),
            "M_0": ((0, 2), -1.0, Event.MOVE),
            "R_0": ((1, 2), -1.0, Event.MOVE),
        },
    )


def test_a_stayer_run_into_from_two_sides_pays_collision_once() -> None:
    run = Runner(
        """
        .H..
        HM..
        ...@
        """,
        allow_stay=True,
        shaping=1.0,
    )
    s = run.step(H_0=DOWN, H_1=RIGHT, M_0=STAY)
    assert_outcome(
        s,
        {
            "H_0": ((0, 1), -10.0, Event.COLLISION),
            "H_1": ((1, 0), -10.0, Event.COLLISION),
            "M_0": ((1, 1), -10.0, Event.COLLISION),
        },
    )


def test_rotation_of_four_is_allowed() -> None:
    run = Runner("""
        HM..
        MH..
        ...@
        """)
    assert run.env.possible_agents == ["H_0", "M_0", "M_1", "H_1"]
    s = run.step(H_0=RIGHT, M_0=DOWN, H_1=LEFT, M_1=UP)
    assert_outcome(
        s,
        {
            "H_0": ((0, 1), -1.0, Event.MOVE),
            "M_0": ((1, 1), -1.0, Event.MOVE),
            "H_1": ((1, 0), -1.0, Event.MOVE),
            "M_1": ((0, 0), -1.0, Event.MOVE),
        },
    )


def test_rotation_of_six_is_allowed() -> None:
    run = Runner("""
        HMR.
        RMH.
        ...@
        """)
    assert run.env.possible_agents == ["H_0", "M_0", "R_0", "R_1", "M_1", "H_1"]
    s = run.step(H_0=RIGHT, M_0=RIGHT, R_0=DOWN, H_1=LEFT, M_1=LEFT, R_1=UP)
    assert {a: s.pos(a) for a in s.rewards} == {
        "H_0": (0, 1),
        "M_0": (0, 2),
        "R_0": (1, 2),
        "H_1": (1, 1),
        "M_1": (1, 0),
        "R_1": (0, 0),
    }
    assert set(s.rewards.values()) == {-1.0}


def test_three_agents_around_a_square_move() -> None:
    # A 3-cycle cannot exist on a square grid (it is bipartite); three agents turning around
    # a 2x2 block with one free cell are a train through that cell.
    run = Runner("""
        HM..
        .R..
        ...@
        """)
    s = run.step(H_0=RIGHT, M_0=DOWN, R_0=LEFT)
    assert_outcome(
        s,
        {
            "H_0": ((0, 1), -1.0, Event.MOVE),
            "M_0": ((1, 1), -1.0, Event.MOVE),
            "R_0": ((1, 0), -1.0, Event.MOVE),
        },
    )


def test_a_rotation_broken_by_a_fifth_agent_is_blocked_all_round() -> None:
    run = Runner("""
        HMR.
        MH..
        ...@
        """)
    s = run.step(H_0=RIGHT, M_0=DOWN, H_1=LEFT, M_1=UP, R_0=LEFT)
    assert set(s.rewards.values()) == {-10.0}
    assert {a: s.pos(a) for a in s.rewards} == {
        "H_0": (0, 0),
        "M_0": (0, 1),
        "R_0": (0, 2),
        "M_1": (1, 0),
        "H_1": (1, 1),
    }


EXIT_CROSS = """
.H..
H@M.
"""


def test_moves_onto_the_exit_never_conflict() -> None:
    run = Runner(EXIT_CROSS)
    s = run.step(H_0=DOWN, H_1=RIGHT, M_0=LEFT)
    assert_outcome(
        s,
        {
            "H_0": ((1, 1), 100.0, Event.EXIT),
            "H_1": ((1, 1), 100.0, Event.EXIT),
            "M_0": ((1, 1), 100.0, Event.EXIT),
        },
    )
    assert s.terminated == {"H_0": True, "H_1": True, "M_0": True}
    assert run.env.agents == []


def test_moves_onto_a_closed_exit_conflict_like_any_cell() -> None:
    run = Runner(".H.h\nH@M.", exit_requires_clear=True)
    s = run.step(H_0=DOWN, H_1=RIGHT, M_0=LEFT)
    assert_outcome(
        s,
        {
            "H_0": ((0, 1), -10.0, Event.COLLISION),
            "H_1": ((1, 0), -10.0, Event.COLLISION),
            "M_0": ((1, 2), -10.0, Event.COLLISION),
        },
    )


def test_following_an_agent_through_the_exit() -> None:
    run = Runner(".HM@\n....")
    s = run.step(H_0=RIGHT, M_0=RIGHT)
    assert_outcome(s, {"H_0": ((0, 2), -1.0, Event.MOVE), "M_0": ((0, 3), 100.0, Event.EXIT)})


def _stand_on_open_exit() -> Runner:
    """H on the exit, opened after H stepped on it (M cleared the last target); M beside it."""
    run = Runner("H@Mm\n....", exit_requires_clear=True, allow_stay=True)
    run.step(H_0=RIGHT, M_0=STAY)
    s = run.step(H_0=STAY, M_0=RIGHT)
    assert s.event("M_0") is Event.CLEAR
    run.step(H_0=STAY, M_0=LEFT)
    assert (run.pos("H_0"), run.pos("M_0")) == ((0, 1), (0, 2))
    return run


def test_moving_onto_an_open_exit_someone_stands_on() -> None:
    run = _stand_on_open_exit()
    s = run.step(H_0=STAY, M_0=LEFT)
    assert_outcome(s, {"H_0": ((0, 1), -1.0, Event.STAY), "M_0": ((0, 1), 100.0, Event.EXIT)})


def test_crossing_an_agent_that_leaves_through_the_exit() -> None:
    run = _stand_on_open_exit()
    s = run.step(H_0=RIGHT, M_0=LEFT)
    assert_outcome(s, {"H_0": ((0, 2), -1.0, Event.MOVE), "M_0": ((0, 1), 100.0, Event.EXIT)})


def test_an_agent_that_left_blocks_nobody() -> None:
    run = Runner(".H@\n.M.")
    run.step(H_0=RIGHT, M_0=RIGHT)
    s = run.step(M_0=UP)
    assert_outcome(s, {"M_0": ((0, 2), 100.0, Event.EXIT)})


def test_blocked_agents_take_no_shaping() -> None:
    run = Runner("H.M.\n...@", shaping=1.0)
    s = run.step(H_0=RIGHT, M_0=LEFT)
    assert s.rewards == {"H_0": -10.0, "M_0": -10.0}
