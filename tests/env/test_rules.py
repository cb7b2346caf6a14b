"""Every row of the reward table in docs/rules.md, on small non-square maps, with exact rewards,
positions and events; plus the options that change the rules (joint payout, partial_once,
exit_requires_clear, truncation, shaping, team rewards, allow_stay)."""

from __future__ import annotations

import numpy as np
import pytest

from hadq_env import Event, Rewards, TargetKind
from tests.helpers import DOWN, LEFT, RIGHT, STAY, UP, Runner

WALLS = """
H#..@
.....
"""


def test_reset_puts_agents_on_starts_with_event_none() -> None:
    run = Runner(WALLS)
    assert run.env.agents == ["H_0"]
    assert run.pos("H_0") == (0, 0)
    assert run.infos["H_0"]["event"] is Event.NONE
    assert run.obs["H_0"] == 0


@pytest.mark.parametrize("action", [UP, LEFT, RIGHT], ids=["boundary-up", "boundary-left", "obstacle"])
def test_bump_stays_put_and_pays_bump(action: int) -> None:
    run = Runner(WALLS)
    s = run.step(H_0=action)
    assert s.rewards == {"H_0": -50.0}
    assert s.event("H_0") is Event.BUMP
    assert s.pos("H_0") == (0, 0)
    assert s.terminated == {"H_0": False}
    assert s.truncated == {"H_0": False}


def test_plain_move_pays_step() -> None:
    run = Runner(WALLS)
    s = run.step(H_0=DOWN)
    assert s.rewards == {"H_0": -1.0}
    assert s.event("H_0") is Event.MOVE
    assert s.pos("H_0") == (1, 0)
    s = run.step(H_0=RIGHT)
    assert s.pos("H_0") == (1, 1)
    assert s.obs["H_0"] == 1 * 5 + 1


def test_bump_on_the_bottom_and_right_boundary() -> None:
    run = Runner("""
        ....@
        ....H
        """)
    assert run.step(H_0=DOWN).rewards == {"H_0": -50.0}
    assert run.step(H_0=RIGHT).rewards == {"H_0": -50.0}
    assert run.pos("H_0") == (1, 4)


def test_action_mask_marks_bumps() -> None:
    run = Runner(WALLS)
    mask = run.infos["H_0"]["action_mask"]
    assert mask.dtype == np.int8
    assert mask.tolist() == [0, 1, 0, 0]
    run.step(H_0=DOWN)
    assert run.infos["H_0"]["action_mask"].tolist() == [1, 0, 0, 1]


def test_exit_pays_exit_and_terminates() -> None:
    run = Runner("""
        .H@..
        .M...
        """)
    s = run.step(H_0=RIGHT, M_0=DOWN)
    assert s.rewards == {"H_0": 100.0, "M_0": -50.0}
    assert s.event("H_0") is Event.EXIT
    assert s.pos("H_0") == (0, 2)
    assert s.terminated == {"H_0": True, "M_0": False}
    assert s.truncated == {"H_0": False, "M_0": False}
    assert run.env.agents == ["M_0"]
    s = run.step(M_0=RIGHT)
    assert set(s.rewards) == {"M_0"}
    s = run.step(M_0=UP)
    assert s.rewards == {"M_0": 100.0}
    assert run.env.agents == []


OWN = """
Hh..@
M....
"""


def test_counted_visit_removes_a_needs_1_target() -> None:
    run = Runner(OWN)
    assert run.present_targets() == [(0, 1, "h")]
    s = run.step(H_0=RIGHT, M_0=DOWN)
    assert s.rewards == {"H_0": 10.0, "M_0": -50.0}
    assert s.event("H_0") is Event.CLEAR
    assert s.pos("H_0") == (0, 1)
    assert run.present_targets() == []
    run.step(H_0=LEFT, M_0=RIGHT)
    s = run.step(H_0=RIGHT, M_0=RIGHT)
    assert s.rewards == {"H_0": -1.0, "M_0": -1.0}  # gone: a plain move
    assert s.event("H_0") is Event.MOVE
    assert s.pos("H_0") == (0, 1)


def test_own_reward_comes_from_the_scenario() -> None:
    run = Runner(OWN, own_reward=3, partial_reward=2)
    assert run.step(H_0=RIGHT, M_0=LEFT).rewards == {"H_0": 3.0, "M_0": -50.0}


@pytest.mark.parametrize("partial_once", [True, False])
def test_partial_help(partial_once: bool) -> None:
    run = Runner(OWN, partial_once=partial_once)
    run.step(H_0=UP, M_0=RIGHT)
    s = run.step(H_0=UP, M_0=UP)
    assert s.rewards == {"H_0": -50.0, "M_0": 5.0}
    assert s.event("M_0") is Event.PARTIAL
    assert s.pos("M_0") == (0, 1)
    assert run.present_targets() == [(0, 1, "h")]  # partial help never removes
    run.step(H_0=UP, M_0=DOWN)
    s = run.step(H_0=UP, M_0=UP)
    if partial_once:
        assert s.rewards["M_0"] == -1.0
        assert s.event("M_0") is Event.MOVE
    else:
        assert s.rewards["M_0"] == 5.0
        assert s.event("M_0") is Event.PARTIAL
    assert run.present_targets() == [(0, 1, "h")]
    run.step(H_0=UP, M_0=RIGHT)
    s = run.step(H_0=RIGHT, M_0=DOWN)
    assert s.rewards == {"H_0": 10.0, "M_0": -1.0}
    assert s.event("H_0") is Event.CLEAR
    assert run.present_targets() == []


def test_partial_help_does_not_count_towards_needs() -> None:
    text = """
        H.h.@
        HM...
        """
    run = Runner(text, target_kinds={"h": TargetKind(("H",), needs=2)})
    # M helps first; then one H visit is not enough; the second H removes it.
    run.step(H_0=LEFT, H_1=LEFT, M_0=RIGHT)
    s = run.step(H_0=LEFT, H_1=LEFT, M_0=UP)
    assert s.event("M_0") is Event.PARTIAL
    assert s.rewards["M_0"] == 5.0
    run.step(H_0=LEFT, H_1=LEFT, M_0=RIGHT)
    s = run.step(H_0=RIGHT, H_1=LEFT, M_0=DOWN)
    s = run.step(H_0=RIGHT, H_1=UP, M_0=LEFT)
    assert s.event("H_0") is Event.VISIT
    assert s.rewards["H_0"] == -1.0
    assert s.pos("H_1") == (0, 0)
    assert run.present_targets() == [(0, 2, "h")]
    run.step(H_0=RIGHT, H_1=RIGHT, M_0=LEFT)
    s = run.step(H_0=DOWN, H_1=RIGHT, M_0=LEFT)
    assert s.event("H_1") is Event.CLEAR
    assert s.rewards == {"H_0": -1.0 + 10.0, "H_1": 10.0, "M_0": -1.0}
    assert run.present_targets() == []


JOINT = """
.x..@
HM...
"""


def test_joint_target_payout_clear() -> None:
    run = Runner(JOINT)
    s = run.step(H_0=LEFT, M_0=UP)
    assert s.rewards == {"H_0": -50.0, "M_0": -1.0}
    assert s.event("M_0") is Event.VISIT
    assert run.present_targets() == [(0, 1, "x")]
    # a repeated visit by the same agent counts for nothing
    run.step(H_0=LEFT, M_0=DOWN)
    s = run.step(H_0=LEFT, M_0=UP)
    assert s.event("M_0") is Event.MOVE
    assert s.rewards["M_0"] == -1.0
    assert run.present_targets() == [(0, 1, "x")]
    run.step(H_0=UP, M_0=RIGHT)
    s = run.step(H_0=RIGHT, M_0=DOWN)
    assert s.pos("H_0") == (0, 1)
    assert s.event("H_0") is Event.CLEAR
    assert s.event("M_0") is Event.MOVE
    assert s.rewards == {"H_0": 10.0, "M_0": -1.0 + 10.0}
    assert run.present_targets() == []


def test_joint_payout_clear_goes_on_top_of_a_bump() -> None:
    run = Runner(JOINT)
    run.step(H_0=LEFT, M_0=UP)
    run.step(H_0=UP, M_0=RIGHT)
    s = run.step(H_0=RIGHT, M_0=UP)
    assert s.event("M_0") is Event.BUMP
    assert s.rewards == {"H_0": 10.0, "M_0": -50.0 + 10.0}


def test_joint_target_payout_visit() -> None:
    run = Runner(JOINT, joint_payout="visit", joint_reward=6)
    s = run.step(H_0=LEFT, M_0=UP)
    assert s.rewards == {"H_0": -50.0, "M_0": 6.0}
    assert s.event("M_0") is Event.VISIT
    run.step(H_0=UP, M_0=RIGHT)
    s = run.step(H_0=RIGHT, M_0=DOWN)
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards == {"H_0": 6.0, "M_0": -1.0}
    assert run.present_targets() == []


def test_joint_payout_clear_skips_agents_that_left() -> None:
    run = Runner("""
        .x@..
        HM...
        """)
    run.step(H_0=LEFT, M_0=UP)
    s = run.step(H_0=UP, M_0=RIGHT)
    assert s.event("M_0") is Event.EXIT
    s = run.step(H_0=RIGHT)
    assert s.rewards == {"H_0": 10.0}
    assert s.event("H_0") is Event.CLEAR


def test_joint_clear_by_two_of_three_types() -> None:
    run = Runner(
        """
        HxR.@
        M....
        """,
        target_kinds={"x": TargetKind(("H", "R"), needs=2)},
    )
    assert run.env.possible_agents == ["H_0", "R_0", "M_0"]
    s = run.step(H_0=RIGHT, M_0=UP, R_0=DOWN)
    assert s.rewards == {"H_0": -1.0, "M_0": -1.0, "R_0": -1.0}
    assert s.event("H_0") is Event.VISIT
    s = run.step(H_0=DOWN, M_0=RIGHT, R_0=RIGHT)
    assert s.pos("M_0") == (0, 1)
    assert s.event("M_0") is Event.PARTIAL  # M is not in clear_by: partial help
    assert s.rewards["M_0"] == 5.0
    run.step(H_0=LEFT, M_0=RIGHT, R_0=UP)
    run.step(H_0=UP, M_0=DOWN, R_0=LEFT)
    s = run.step(H_0=UP, M_0=DOWN, R_0=LEFT)
    assert s.event("R_0") is Event.CLEAR
    assert s.rewards == {"H_0": -50.0 + 10.0, "M_0": -50.0, "R_0": 10.0}
    assert run.present_targets() == []


EXIT_LOCKED = """
H@.m
M...
"""


def test_exit_requires_clear_is_a_free_cell_until_all_targets_are_gone() -> None:
    run = Runner(EXIT_LOCKED, exit_requires_clear=True, allow_stay=True)
    s = run.step(H_0=RIGHT, M_0=RIGHT)
    assert s.event("H_0") is Event.MOVE
    assert s.rewards == {"H_0": -1.0, "M_0": -1.0}
    assert s.terminated == {"H_0": False, "M_0": False}
    assert s.pos("H_0") == (0, 1)
    run.step(H_0=STAY, M_0=RIGHT)
    s = run.step(H_0=STAY, M_0=RIGHT)
    s = run.step(H_0=STAY, M_0=UP)
    assert s.event("M_0") is Event.CLEAR
    # H stood on the exit when it opened: it must step off and on again
    assert s.event("H_0") is Event.STAY
    assert s.terminated == {"H_0": False, "M_0": False}
    s = run.step(H_0=STAY, M_0=LEFT)
    assert s.terminated == {"H_0": False, "M_0": False}
    s = run.step(H_0=LEFT, M_0=DOWN)
    s = run.step(H_0=RIGHT, M_0=LEFT)
    assert s.event("H_0") is Event.EXIT
    assert s.rewards == {"H_0": 100.0, "M_0": -1.0}
    assert run.env.agents == ["M_0"]


def test_exit_opens_in_the_step_that_removes_the_last_target() -> None:
    run = Runner(
        """
        H@.h
        M...
        """,
        exit_requires_clear=True,
    )
    run.step(H_0=DOWN, M_0=RIGHT)
    run.step(H_0=RIGHT, M_0=RIGHT)
    assert run.pos("H_0") == (1, 1)
    run.step(H_0=RIGHT, M_0=UP)
    s = run.step(H_0=LEFT, M_0=RIGHT)
    assert run.pos("M_0") == (0, 3)
    assert s.event("M_0") is Event.PARTIAL
    s = run.step(H_0=UP, M_0=LEFT)
    assert s.event("H_0") is Event.MOVE  # h is still there: the exit is closed
    assert s.terminated["H_0"] is False
    run.step(H_0=DOWN, M_0=LEFT)
    run.step(H_0=RIGHT, M_0=UP)
    s = run.step(H_0=RIGHT, M_0=DOWN)
    assert run.pos("H_0") == (1, 3)
    s = run.step(H_0=UP, M_0=UP)
    assert s.event("H_0") is Event.CLEAR
    assert s.event("M_0") is Event.EXIT  # moved onto the exit as the last target went
    assert s.rewards == {"H_0": 10.0, "M_0": 100.0}
    assert s.terminated == {"H_0": False, "M_0": True}


def test_exit_without_requires_clear_is_open_with_targets_left() -> None:
    run = Runner("""
        H@.h
        M...
        """)
    s = run.step(H_0=RIGHT, M_0=RIGHT)
    assert s.event("H_0") is Event.EXIT
    assert run.present_targets() == [(0, 3, "h")]


def test_truncation_at_max_cycles() -> None:
    run = Runner(WALLS, max_cycles=3)
    s = run.step(H_0=DOWN)
    assert (s.truncated, s.pos("H_0")) == ({"H_0": False}, (1, 0))
    s = run.step(H_0=UP)
    assert (s.truncated, s.pos("H_0")) == ({"H_0": False}, (0, 0))
    s = run.step(H_0=DOWN)
    assert s.truncated == {"H_0": True}
    assert s.terminated == {"H_0": False}
    assert s.rewards == {"H_0": -1.0}
    assert s.event("H_0") is Event.MOVE
    assert s.pos("H_0") == (1, 0)
    assert run.env.agents == []


def test_exit_in_the_last_step_is_termination_not_truncation() -> None:
    run = Runner(
        """
        .H@
        M..
        """,
        max_cycles=2,
    )
    run.step(H_0=UP, M_0=RIGHT)
    s = run.step(H_0=RIGHT, M_0=LEFT)
    assert s.terminated == {"H_0": True, "M_0": False}
    assert s.truncated == {"H_0": False, "M_0": True}
    assert s.rewards == {"H_0": 100.0, "M_0": -1.0}
    assert run.env.agents == []


SHAPING = """
H....
.....
....@
"""


@pytest.mark.parametrize("shaping", [1.0, 0.25])
def test_distance_shaping(shaping: float) -> None:
    run = Runner(SHAPING, shaping=shaping)
    # distance to the exit: hypot(2, 4) -> hypot(2, 3): closer
    assert run.step(H_0=RIGHT).rewards == {"H_0": -1.0 + shaping}
    assert run.step(H_0=LEFT).rewards == {"H_0": -1.0 - shaping}
    assert run.step(H_0=UP).rewards == {"H_0": -50.0}  # unchanged distance
    assert run.step(H_0=DOWN).rewards == {"H_0": -1.0 + shaping}
    run.step(H_0=DOWN)
    for _ in range(3):
        run.step(H_0=RIGHT)
    s = run.step(H_0=RIGHT)
    assert s.event("H_0") is Event.EXIT
    assert s.rewards == {"H_0": 100.0 + shaping}


def test_distance_shaping_is_euclidean_not_chebyshev() -> None:
    # (0, 4) -> (1, 4) with the exit at (2, 0): Euclidean sqrt(20) -> sqrt(17) is closer; the
    # Chebyshev distance (4 -> 4) would call it unchanged
    run = Runner(
        """
        ....H
        .....
        @....
        """,
        shaping=1.0,
    )
    assert run.step(H_0=DOWN).rewards == {"H_0": 0.0}
    assert run.step(H_0=RIGHT).rewards == {"H_0": -50.0}
    assert run.step(H_0=UP).rewards == {"H_0": -2.0}


def test_shaping_zero_turns_it_off() -> None:
    run = Runner(SHAPING, shaping=0.0)
    assert run.step(H_0=RIGHT).rewards == {"H_0": -1.0}
    assert run.step(H_0=LEFT).rewards == {"H_0": -1.0}


def test_shaping_is_added_to_find_rewards() -> None:
    run = Runner(
        """
        Hh...
        ....@
        """,
        shaping=0.5,
    )
    assert run.step(H_0=RIGHT).rewards == {"H_0": 10.5}


def test_default_shaping_is_one() -> None:
    from hadq_env import Scenario

    scn = Scenario.from_ascii(SHAPING)
    assert scn.shaping == 1.0


def test_team_reward_mode_sums_every_agent() -> None:
    run = Runner(
        """
        H....
        M...@
        """,
        reward_mode="team",
    )
    s = run.step(H_0=UP, M_0=RIGHT)
    assert s.rewards == {"H_0": -51.0, "M_0": -51.0}
    run.step(H_0=DOWN, M_0=RIGHT)  # H follows into the cell M leaves
    assert run.pos("H_0") == (1, 0)
    run.step(H_0=RIGHT, M_0=RIGHT)
    s = run.step(H_0=RIGHT, M_0=RIGHT)
    assert s.event("M_0") is Event.EXIT
    assert s.rewards == {"H_0": 99.0, "M_0": 99.0}
    s = run.step(H_0=UP)
    assert s.rewards == {"H_0": -1.0}


def test_team_reward_mode_includes_joint_payout() -> None:
    run = Runner(JOINT, reward_mode="team")
    run.step(H_0=LEFT, M_0=UP)
    run.step(H_0=UP, M_0=RIGHT)
    s = run.step(H_0=RIGHT, M_0=DOWN)
    assert s.rewards == {"H_0": 19.0, "M_0": 19.0}


def test_individual_reward_mode_is_default() -> None:
    run = Runner(JOINT)
    assert run.scenario.reward_mode == "individual"
    assert run.step(H_0=LEFT, M_0=RIGHT).rewards == {"H_0": -50.0, "M_0": -1.0}


def test_allow_stay() -> None:
    run = Runner(WALLS, allow_stay=True)
    assert run.env.action_space("H_0").n == 5
    assert run.infos["H_0"]["action_mask"].tolist() == [0, 1, 0, 0, 1]
    s = run.step(H_0=STAY)
    assert s.rewards == {"H_0": -1.0}
    assert s.event("H_0") is Event.STAY
    assert s.pos("H_0") == (0, 0)


def test_stay_is_not_an_action_by_default() -> None:
    run = Runner(WALLS)
    assert run.env.action_space("H_0").n == 4
    with pytest.raises(ValueError, match=r"agent 'H_0' is out of range: 4"):
        run.step(H_0=STAY)


def test_stay_with_shaping_is_unchanged_distance() -> None:
    run = Runner(WALLS, allow_stay=True, shaping=3.0)
    assert run.step(H_0=STAY).rewards == {"H_0": -1.0}


def test_custom_reward_table_is_used_for_every_row() -> None:
    rewards = Rewards(step=-2, bump=-7, collision=-3, exit=50, find={"H": {"h": 9, "m": 2}, "M": {"h": 1}})
    run = Runner(
        """
        Hhm.@
        M....
        """,
        rewards=rewards,
    )
    assert run.scenario.rewards.find == {"H": {"h": 9.0, "m": 2.0}, "M": {"h": 1.0, "m": 10.0}}
    s = run.step(H_0=RIGHT, M_0=LEFT)
    assert s.rewards == {"H_0": 9.0, "M_0": -7.0}
    s = run.step(H_0=RIGHT, M_0=UP)
    assert s.rewards == {"H_0": 2.0, "M_0": -2.0}
    assert s.event("H_0") is Event.PARTIAL
    s = run.step(H_0=LEFT, M_0=RIGHT)
    assert s.rewards == {"H_0": -3.0, "M_0": -3.0}  # both into (0, 1)
    assert s.event("H_0") is Event.COLLISION
    s = run.step(H_0=DOWN, M_0=RIGHT)
    assert s.pos("M_0") == (0, 1)
    assert s.rewards == {"H_0": -2.0, "M_0": -2.0}
    run.step(H_0=RIGHT, M_0=DOWN)
    s = run.step(H_0=RIGHT, M_0=RIGHT)
    assert s.pos("H_0") == (1, 4)
    s = run.step(H_0=UP, M_0=RIGHT)
    assert s.rewards == {"H_0": 50.0, "M_0": -2.0}


def test_exit_requires_clear_without_targets_is_open_from_the_start() -> None:
    run = Runner(".H@\n...", exit_requires_clear=True)
    s = run.step(H_0=RIGHT)
    assert s.event("H_0") is Event.EXIT
    assert s.terminated == {"H_0": True}


def test_event_names() -> None:
    assert [e.name for e in Event] == [
        "NONE",
        "MOVE",
        "STAY",
        "BUMP",
        "COLLISION",
        "CLEAR",
        "PARTIAL",
        "VISIT",
        "EXIT",
        "JOIN",
        "LEAVE",
        "INACTIVE",
    ]
    assert all(isinstance(e, int) for e in Event)


def test_joint_payout_clear_reaches_an_agent_leaving_in_the_same_step() -> None:
    run = Runner("""
        .x@..
        HM...
        """)
    run.step(H_0=LEFT, M_0=UP)
    run.step(H_0=UP, M_0=DOWN)
    run.step(H_0=LEFT, M_0=RIGHT)
    assert (run.pos("H_0"), run.pos("M_0")) == ((0, 0), (1, 2))
    s = run.step(H_0=RIGHT, M_0=UP)
    assert s.event("H_0") is Event.CLEAR
    assert s.event("M_0") is Event.EXIT
    assert s.rewards == {"H_0": 10.0, "M_0": 100.0 + 10.0}
