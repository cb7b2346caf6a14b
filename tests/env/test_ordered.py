"""Ordered, timed and blocking targets (docs/rules.md, "Ordered, timed and blocking targets"),
on small non-square maps with exact rewards, events and positions."""

from __future__ import annotations

import numpy as np
import pytest

from hadq_env import Event, Scenario, TargetKind, WorldEvent
from tests.helpers import DOWN, LEFT, RIGHT, STAY, UP, Runner

M_THEN_H = TargetKind(("M", "H"), order=("M", "H"))


def ordered(text: str, kind: TargetKind, **fields: object) -> Runner:
    fields.setdefault("allow_stay", True)
    return Runner(text, target_kinds={"o": kind}, **fields)


def test_needs_is_derived_from_the_order() -> None:
    assert M_THEN_H.needs == 2
    assert TargetKind(("M", "H"), order=("M", "M", "H")).needs == 3
    assert TargetKind(("H",)).needs == 1


def test_out_of_order_visit_is_paid_as_a_move_and_does_not_stop_a_later_count() -> None:
    run = ordered(
        """
        .Ho..
        ...M@
        """,
        M_THEN_H,
    )
    s = run.step(H_0=RIGHT, M_0=UP)  # H first: not the next type of the order
    assert s.event("H_0") is Event.MOVE
    assert s.rewards == {"H_0": -1.0, "M_0": -1.0}
    assert run.present_targets() == [(0, 2, "o")]
    s = run.step(H_0=LEFT, M_0=LEFT)  # M counts first
    assert s.event("M_0") is Event.VISIT
    assert s.rewards == {"H_0": -1.0, "M_0": -1.0}
    s = run.step(H_0=RIGHT, M_0=DOWN)  # then H removes it: the joint payout reaches M
    assert s.event("H_0") is Event.CLEAR
    assert s.event("M_0") is Event.MOVE
    assert s.rewards == {"H_0": 10.0, "M_0": 9.0}
    assert run.present_targets() == []


def test_joint_payout_visit_pays_each_counted_visit_at_once() -> None:
    run = ordered(
        """
        .Ho..
        ...M@
        """,
        M_THEN_H,
        joint_payout="visit",
    )
    run.step(H_0=RIGHT, M_0=UP)
    s = run.step(H_0=LEFT, M_0=LEFT)
    assert s.event("M_0") is Event.VISIT
    assert s.rewards == {"H_0": -1.0, "M_0": 10.0}
    s = run.step(H_0=RIGHT, M_0=DOWN)
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards == {"H_0": 10.0, "M_0": -1.0}


def test_repeated_types_need_distinct_agents_and_the_same_agent_counts_once() -> None:
    run = ordered(
        """
        M.o.H
        M...@
        """,
        TargetKind(("M", "H"), order=("M", "M", "H")),
    )
    assert run.env.possible_agents == ["M_0", "H_0", "M_1"]
    run.step(M_0=RIGHT, H_0=STAY, M_1=STAY)
    s = run.step(M_0=RIGHT, H_0=STAY, M_1=STAY)
    assert s.event("M_0") is Event.VISIT
    run.step(M_0=LEFT, H_0=STAY, M_1=STAY)
    s = run.step(M_0=RIGHT, H_0=STAY, M_1=STAY)  # the same M again counts for nothing
    assert s.event("M_0") is Event.MOVE
    assert s.rewards["M_0"] == -1.0
    run.step(M_0=DOWN, H_0=STAY, M_1=RIGHT)
    run.step(M_0=STAY, H_0=STAY, M_1=UP)
    s = run.step(M_0=STAY, H_0=LEFT, M_1=RIGHT)  # the second M
    assert s.event("M_1") is Event.VISIT
    assert s.pos("H_0") == (0, 3)
    s = run.step(M_0=RIGHT, H_0=STAY, M_1=DOWN)
    assert s.pos("M_1") == (1, 2)
    s = run.step(M_0=STAY, H_0=LEFT, M_1=STAY)
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards == {"M_0": 9.0, "H_0": 10.0, "M_1": 9.0}


def test_a_visit_within_the_window_counts() -> None:
    run = ordered(
        """
        .Mo.H
        ....@
        """,
        TargetKind(("M", "H"), order=("M", "H"), within=2),
    )
    s = run.step(M_0=RIGHT, H_0=LEFT)  # first counted visit in step 1
    assert s.event("M_0") is Event.VISIT
    run.step(M_0=DOWN, H_0=STAY)
    s = run.step(M_0=STAY, H_0=LEFT)  # step 3 = 1 + within: still counts
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards == {"M_0": 9.0, "H_0": 10.0}


def test_the_window_expires_and_the_target_waits_for_a_new_first_visit() -> None:
    run = ordered(
        """
        .Mo.H
        ....@
        """,
        TargetKind(("M", "H"), order=("M", "H"), within=2),
        obs_mode="grid",
    )
    visited = len(run.env.scenario.parsed.types) + 3 + len(run.env.scenario.kinds)
    s = run.step(M_0=RIGHT, H_0=LEFT)
    assert s.event("M_0") is Event.VISIT
    run.step(M_0=DOWN, H_0=STAY)
    assert run.obs["M_0"][visited, 0, 2] == 1.0  # M's counted visit is progress it sees
    run.step(M_0=STAY, H_0=STAY)  # end of step 3: the progress is lost
    assert run.obs["M_0"][visited, 0, 2] == 0.0
    s = run.step(M_0=STAY, H_0=LEFT)  # H alone is not the first of the order
    assert s.event("H_0") is Event.MOVE
    s = run.step(M_0=UP, H_0=RIGHT)  # M's earlier visit was forgotten: it counts again
    assert s.event("M_0") is Event.VISIT
    s = run.step(M_0=DOWN, H_0=LEFT)
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards == {"M_0": 9.0, "H_0": 10.0}


def test_an_unordered_timed_target_forgets_its_visitors_but_partial_help_stays_paid() -> None:
    run = Runner(
        """
        Hx.R
        M..@
        """,
        target_kinds={"x": TargetKind(("H", "M"), needs=2, within=1)},
        allow_stay=True,
    )
    assert run.env.possible_agents == ["H_0", "R_0", "M_0"]
    s = run.step(H_0=RIGHT, R_0=LEFT, M_0=STAY)  # step 1: H counts
    assert s.event("H_0") is Event.VISIT
    s = run.step(H_0=LEFT, R_0=LEFT, M_0=STAY)  # R helps in step 2; the window ends with it
    assert s.event("R_0") is Event.PARTIAL
    assert s.rewards["R_0"] == 5.0
    run.step(H_0=STAY, R_0=RIGHT, M_0=RIGHT)
    s = run.step(H_0=STAY, R_0=STAY, M_0=UP)  # H was forgotten: M's visit is a first visit
    assert s.event("M_0") is Event.VISIT
    assert s.rewards["M_0"] == -1.0
    s = run.step(H_0=STAY, R_0=LEFT, M_0=DOWN)  # partial help is not paid twice
    assert s.event("R_0") is Event.MOVE
    assert s.rewards["R_0"] == -1.0
    assert run.present_targets() == [(0, 1, "x")]


RUBBLE = TargetKind(("M",), blocking=True)


def test_rubble_is_a_bump_for_others_and_cleared_from_the_neighbouring_cell() -> None:
    run = Runner(
        """
        H.r.@
        ..M..
        """,
        target_kinds={"r": RUBBLE},
        allow_stay=True,
        obs_mode="grid",
    )
    run.step(H_0=RIGHT, M_0=STAY)
    assert run.infos["H_0"]["action_mask"].tolist() == [0, 1, 1, 0, 1]  # rubble on the right
    assert run.infos["M_0"]["action_mask"].tolist() == [1, 0, 1, 1, 1]  # M may work on it
    assert run.obs["H_0"][0, 0, 2] == 1.0  # impassable while present
    s = run.step(H_0=RIGHT, M_0=UP)
    assert s.event("H_0") is Event.BUMP
    assert s.event("M_0") is Event.CLEAR
    assert s.rewards == {"H_0": -50.0, "M_0": 10.0}
    assert s.pos("H_0") == (0, 1)
    assert s.pos("M_0") == (1, 2)  # M works from where it stands
    assert run.present_targets() == []
    assert run.obs["H_0"][0, 0, 2] == 0.0
    assert run.infos["H_0"]["action_mask"].tolist() == [0, 1, 1, 1, 1]
    s = run.step(H_0=RIGHT, M_0=STAY)  # the cell is free from the next step on
    assert s.event("H_0") is Event.MOVE
    assert s.pos("H_0") == (0, 2)


def test_ordered_rubble_worked_on_by_two_agents_in_one_step_in_possible_agents_order() -> None:
    kind = TargetKind(("M", "H"), order=("M", "H"), blocking=True)
    run = Runner(
        """
        .M..
        .bH@
        """,
        target_kinds={"b": kind},
        allow_stay=True,
    )
    s = run.step(M_0=DOWN, H_0=LEFT)  # M first in possible_agents: M counts, then H removes it
    assert s.event("M_0") is Event.VISIT
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards == {"M_0": 9.0, "H_0": 10.0}
    assert (s.pos("M_0"), s.pos("H_0")) == ((0, 1), (1, 2))

    run = Runner(
        """
        .H..
        .bM@
        """,
        target_kinds={"b": kind},
        allow_stay=True,
    )
    s = run.step(H_0=DOWN, M_0=LEFT)  # H first: out of order, it stays put; then M counts
    assert s.event("H_0") is Event.STAY
    assert s.event("M_0") is Event.VISIT
    assert s.rewards == {"H_0": -1.0, "M_0": -1.0}
    s = run.step(H_0=DOWN, M_0=STAY)
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards == {"H_0": 10.0, "M_0": 9.0}


def test_an_agent_working_on_rubble_stays_put_for_the_collision_rule() -> None:
    run = Runner(
        """
        .r..@
        HM...
        """,
        target_kinds={"r": RUBBLE},
    )
    s = run.step(H_0=RIGHT, M_0=UP)
    assert s.event("H_0") is Event.COLLISION  # M did not move: H is blocked
    assert s.event("M_0") is Event.CLEAR  # its counted visit is its outcome
    assert s.rewards == {"H_0": -10.0, "M_0": 10.0}
    assert (s.pos("H_0"), s.pos("M_0")) == ((1, 0), (1, 1))


def test_rubble_counts_for_exit_requires_clear() -> None:
    run = Runner(
        """
        Mr@
        ...
        """,
        target_kinds={"r": RUBBLE},
        exit_requires_clear=True,
    )
    assert run.step(M_0=RIGHT).event("M_0") is Event.CLEAR
    assert run.step(M_0=RIGHT).pos("M_0") == (0, 1)
    s = run.step(M_0=RIGHT)
    assert s.event("M_0") is Event.EXIT
    assert s.rewards == {"M_0": 100.0}


def test_toml_round_trip_of_ordered_timed_and_blocking_kinds() -> None:
    scn = Scenario.from_ascii(
        """
        Mr.o@
        H....
        """,
        target_kinds={"r": RUBBLE, "o": TargetKind(("M", "H"), order=("M", "H"), within=3)},
    )
    text = scn.to_toml()
    assert "blocking = true" in text
    assert (
        'order = [\n    "M",\n    "H",\n]' in text
        or 'order = [ "M", "H" ]' in text
        or 'order = ["M", "H"]' in text
    )
    assert Scenario.from_toml(text) == scn
    loaded = Scenario.from_toml(
        """
        layout = "Mo@\\nH..\\n"
        [targets.o]
        clear_by = ["M", "H"]
        order = ["M", "H"]
        within = 3
        """
    )
    assert loaded.target_kinds["o"] == TargetKind(("M", "H"), needs=2, order=("M", "H"), within=3)


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        (
            TargetKind(("M",), order=("H",)),
            r"target kind 'o': order names agent type 'H', which is not in clear_by",
        ),
        (TargetKind(("M", "H"), 3, order=("M", "H")), r"target kind 'o': needs=3 but order has 2 visits"),
        (
            TargetKind(("M", "H"), order=("M", "M", "H")),
            r"target kind 'o': order needs 2 distinct agent\(s\) of type 'M' but the map and its joiners",
        ),
        (TargetKind(("M",), within=0), r"target kind 'o': within must be an integer >= 1"),
        (TargetKind(("M",), within=True), r"target kind 'o': within must be an integer >= 1"),  # type: ignore[arg-type]
        (TargetKind(("M",), blocking=1), r"target kind 'o': blocking must be true or false"),  # type: ignore[arg-type]
    ],
)
def test_bad_ordered_kinds_are_errors_naming_the_kind_and_key(kind: TargetKind, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario.from_ascii("Mo@\nH..", target_kinds={"o": kind})


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("within = 0", r"key 'targets.o.within' must be an integer >= 1"),
        ('order = "MH"', r"key 'targets.o.order' must be a list of agent types"),
        ('blocking = "yes"', r"key 'targets.o.blocking' must be true or false"),
    ],
)
def test_bad_ordered_kinds_in_toml_name_the_file_key(table: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario.from_toml(f'layout = "Mo@\\nH..\\n"\n[targets.o]\nclear_by = ["M", "H"]\n{table}\n')


def test_position_targets_bits_follow_removal_of_rubble() -> None:
    run = Runner("Mr@\n...", target_kinds={"r": RUBBLE}, obs_mode="position_targets")
    n_cells = 6
    assert run.obs["M_0"] == 0 + n_cells * 1
    run.step(M_0=RIGHT)
    assert run.obs["M_0"] == np.int64(0)


def test_joiners_count_for_the_agents_an_order_needs() -> None:
    kind = TargetKind(("M", "H"), order=("M", "M", "H"))
    with pytest.raises(
        ValueError, match=r"order needs 2 distinct agent\(s\) of type 'M' but the map and its"
    ):
        Scenario.from_ascii("Mo.@\nH...", target_kinds={"o": kind})
    scn = Scenario.from_ascii(
        "Mo.@\nH...", target_kinds={"o": kind}, events=[WorldEvent("join", at=3, agent_type="M")]
    )
    assert scn.target_kinds["o"].needs == 3


def test_blocking_kind_cannot_spawn_on_a_start_or_the_exit() -> None:
    for cell in ((0, 0), (0, 3)):
        with pytest.raises(ValueError, match=r"events\[0\].cell: blocking kind 'r' cannot spawn on"):
            Scenario.from_ascii(
                "Mr.@\nH...",
                target_kinds={"r": RUBBLE},
                events=[WorldEvent("spawn", at=2, target="r", cell=cell)],
            )


def test_a_victim_spawning_behind_rubble_is_reached_once_the_rubble_is_cleared() -> None:
    run = Runner(
        """
        .r...
        ##..@
        M...H
        """,
        target_kinds={"r": RUBBLE, "h": TargetKind(("H",))},
        events=[WorldEvent("spawn", at=1, target="h", cell=(0, 0))],
        allow_stay=True,
    )
    run.step(M_0=RIGHT, H_0=LEFT)
    assert run.present_targets() == [(0, 0, "h"), (0, 1, "r")]
    for m_move, h_move in ((RIGHT, UP), (UP, STAY), (UP, STAY)):
        run.step(M_0=m_move, H_0=h_move)
    assert (run.pos("M_0"), run.pos("H_0")) == ((0, 2), (1, 3))
    s = run.step(M_0=LEFT, H_0=STAY)  # M works on the rubble from where it stands
    assert s.event("M_0") is Event.CLEAR
    assert run.present_targets() == [(0, 0, "h")]
    run.step(M_0=DOWN, H_0=UP)
    for _ in range(2):
        s = run.step(M_0=STAY, H_0=LEFT)
    assert s.pos("H_0") == (0, 1)
    s = run.step(M_0=STAY, H_0=LEFT)
    assert s.event("H_0") is Event.CLEAR
    assert s.rewards["H_0"] == 10.0


def test_rubble_removed_by_the_first_worker_leaves_the_next_one_standing() -> None:
    run = Runner(
        """
        .M..
        MrH@
        """,
        target_kinds={"r": RUBBLE},
        allow_stay=True,
    )
    assert run.env.possible_agents == ["M_0", "M_1", "H_0"]
    s = run.step(M_0=DOWN, M_1=RIGHT, H_0=STAY)
    assert s.event("M_0") is Event.CLEAR  # first in possible_agents order
    assert s.event("M_1") is Event.STAY  # nothing left to work on
    assert s.rewards == {"M_0": 10.0, "M_1": -1.0, "H_0": -1.0}
    assert (s.pos("M_0"), s.pos("M_1")) == ((0, 1), (1, 0))
