"""RescueVectorEnv's collision step on small non-square maps, with the exact position,
reward and event of every agent: same cell, swaps, stayers, chains, trains, rotations and
the exit. Every case runs in several environments of one batch at once, with different
actions in each, so that the collision table of one environment never leaks into another."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hadq_env import Event, Scenario
from hadq_env.vector import RescueVectorEnv

UP, DOWN, LEFT, RIGHT, STAY = 0, 1, 2, 3, 4
Outcome = dict[str, tuple[tuple[int, int], float, Event]]


def run_batch(text: str, plans: list[list[dict[str, int]]], **fields: Any) -> list[Outcome]:
    """Play ``plans[e]`` (one action dict per step) in env ``e`` of one batch; return each
    env's outcome of its last step. Agents missing from a dict send action 0."""
    fields.setdefault("shaping", 0.0)
    vec = RescueVectorEnv(Scenario.from_ascii(text, **fields), len(plans))
    vec.reset()
    agents = vec.possible_agents
    steps = max(len(p) for p in plans)
    out: tuple[Any, ...] = ()
    for t in range(steps):
        acts = np.zeros((len(plans), len(agents)), np.int64)
        for e, plan in enumerate(plans):
            for agent, a in plan[min(t, len(plan) - 1)].items():
                acts[e, agents.index(agent)] = a
        out = vec.step(acts)
    _, rewards, _, _, infos = out
    return [
        {
            agent: (
                (int(infos["position"][e, i, 0]), int(infos["position"][e, i, 1])),
                float(rewards[e, i]),
                Event(int(infos["event"][e, i])),
            )
            for i, agent in enumerate(agents)
        }
        for e in range(len(plans))
    ]


def test_same_cell_and_swap_side_by_side() -> None:
    # env 0: H and M into the same cell; env 1: they swap; env 2: both move apart.
    got = run_batch(
        "H.M.\n...@",
        [[{"H_0": RIGHT, "M_0": LEFT}], [{"H_0": RIGHT, "M_0": LEFT}], [{"H_0": DOWN, "M_0": RIGHT}]],
    )
    assert got[0] == {"H_0": ((0, 0), -10.0, Event.COLLISION), "M_0": ((0, 2), -10.0, Event.COLLISION)}
    assert got[1] == got[0]
    assert got[2] == {"H_0": ((1, 0), -1.0, Event.MOVE), "M_0": ((0, 3), -1.0, Event.MOVE)}
    swapped = run_batch("HM..\n...@", [[{"H_0": RIGHT, "M_0": LEFT}], [{"H_0": DOWN, "M_0": RIGHT}]])
    assert swapped[0] == {"H_0": ((0, 0), -10.0, Event.COLLISION), "M_0": ((0, 1), -10.0, Event.COLLISION)}
    assert swapped[1] == {"H_0": ((1, 0), -1.0, Event.MOVE), "M_0": ((0, 2), -1.0, Event.MOVE)}


def test_three_into_one_cell() -> None:
    got = run_batch(".H..\nH.M.\n...@", [[{"H_0": DOWN, "H_1": RIGHT, "M_0": LEFT}]] * 2)
    expected = {
        "H_0": ((0, 1), -10.0, Event.COLLISION),
        "H_1": ((1, 0), -10.0, Event.COLLISION),
        "M_0": ((1, 2), -10.0, Event.COLLISION),
    }
    assert got == [expected, expected]


@pytest.mark.parametrize(
    ("head", "head_outcome"),
    [
        (UP, ((0, 3), -50.0, Event.BUMP)),  # a bump is not run into
        (STAY, ((0, 3), -10.0, Event.COLLISION)),  # a stayer is
    ],
)
def test_a_chain_of_four_behind_a_stationary_head(head: int, head_outcome: tuple[Any, ...]) -> None:
    text = "HMRQ.\n....@"
    chain = {"H_0": RIGHT, "M_0": RIGHT, "R_0": RIGHT, "Q_0": head}
    train = {"H_0": RIGHT, "M_0": RIGHT, "R_0": RIGHT, "Q_0": RIGHT}
    got = run_batch(text, [[chain], [train]], allow_stay=True)
    assert got[0] == {
        "H_0": ((0, 0), -10.0, Event.COLLISION),
        "M_0": ((0, 1), -10.0, Event.COLLISION),
        "R_0": ((0, 2), -10.0, Event.COLLISION),
        "Q_0": head_outcome,
    }
    assert got[1] == {
        "H_0": ((0, 1), -1.0, Event.MOVE),
        "M_0": ((0, 2), -1.0, Event.MOVE),
        "R_0": ((0, 3), -1.0, Event.MOVE),
        "Q_0": ((0, 4), -1.0, Event.MOVE),
    }


def test_a_chain_behind_a_same_cell_conflict() -> None:
    got = run_batch("HM.R\n...@", [[{"H_0": RIGHT, "M_0": RIGHT, "R_0": LEFT}]])
    assert got[0] == {
        "H_0": ((0, 0), -10.0, Event.COLLISION),
        "M_0": ((0, 1), -10.0, Event.COLLISION),
        "R_0": ((0, 3), -10.0, Event.COLLISION),
    }


def test_a_stayer_run_into_from_two_sides() -> None:
    got = run_batch(".H..\nHM..\n...@", [[{"H_0": DOWN, "H_1": RIGHT, "M_0": STAY}]], allow_stay=True)
    assert got[0] == {
        "H_0": ((0, 1), -10.0, Event.COLLISION),
        "H_1": ((1, 0), -10.0, Event.COLLISION),
        "M_0": ((1, 1), -10.0, Event.COLLISION),
    }


def test_a_rotation_moves_and_a_fifth_agent_breaks_it() -> None:
    text = "HMR.\nMH..\n...@"
    ring = {"H_0": RIGHT, "M_0": DOWN, "H_1": LEFT, "M_1": UP}
    got = run_batch(text, [[{**ring, "R_0": RIGHT}], [{**ring, "R_0": LEFT}]])
    assert got[0] == {
        "H_0": ((0, 1), -1.0, Event.MOVE),
        "M_0": ((1, 1), -1.0, Event.MOVE),
        "R_0": ((0, 3), -1.0, Event.MOVE),
        "M_1": ((0, 0), -1.0, Event.MOVE),
        "H_1": ((1, 0), -1.0, Event.MOVE),
    }
    assert got[1] == {
        "H_0": ((0, 0), -10.0, Event.COLLISION),
        "M_0": ((0, 1), -10.0, Event.COLLISION),
        "R_0": ((0, 2), -10.0, Event.COLLISION),
        "M_1": ((1, 0), -10.0, Event.COLLISION),
        "H_1": ((1, 1), -10.0, Event.COLLISION),
    }


def test_moves_onto_the_exit_conflict_only_while_it_is_closed() -> None:
    text = ".H..\nH@M.\n.h.."
    onto_exit = {"H_0": DOWN, "H_1": RIGHT, "M_0": LEFT}
    opened = run_batch(text, [[onto_exit]])
    assert opened[0] == {a: ((1, 1), 100.0, Event.EXIT) for a in ("H_0", "H_1", "M_0")}
    closed = run_batch(text, [[onto_exit]], exit_requires_clear=True)
    assert closed[0] == {
        "H_0": ((0, 1), -10.0, Event.COLLISION),
        "H_1": ((1, 0), -10.0, Event.COLLISION),
        "M_0": ((1, 2), -10.0, Event.COLLISION),
    }


def test_crossing_an_agent_that_leaves_through_the_open_exit() -> None:
    # H waits on the closed exit; M clears the last target, then they trade places: M
    # leaves through the open exit, so H is not blocked. In env 1, H stays on the exit.
    text = "H@Mm\n...."
    setup = [{"H_0": RIGHT, "M_0": STAY}, {"H_0": STAY, "M_0": RIGHT}, {"H_0": STAY, "M_0": LEFT}]
    got = run_batch(
        text,
        [[*setup, {"H_0": RIGHT, "M_0": LEFT}], [*setup, {"H_0": STAY, "M_0": LEFT}]],
        exit_requires_clear=True,
        allow_stay=True,
    )
    assert got[0] == {"H_0": ((0, 2), -1.0, Event.MOVE), "M_0": ((0, 1), 100.0, Event.EXIT)}
    assert got[1] == {"H_0": ((0, 1), -1.0, Event.STAY), "M_0": ((0, 1), 100.0, Event.EXIT)}
