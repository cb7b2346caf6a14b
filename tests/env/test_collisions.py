"""Simultaneous-move collisions (docs/rules.md, step 2) on small non-square maps: same cell,
swaps, moving into an agent that stays put (by choice, by a bump, by being blocked), chains,
trains, rotations, and moves onto the exit; with the position, reward and event of every
agent involved.

Each case is written once, in :data:`CASES`, and run on every front: the ParallelEnv, the
AEC env and the vector env (in a batch of three environments, the case in the first and the
last and a different plan in the middle, so that the collision table of one environment
never leaks into another)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from hadq_env import Event, Scenario, rescue_v0
from hadq_env.vector import RescueVectorEnv
from tests.helpers import DOWN, LEFT, RIGHT, STAY, UP

Expected = dict[str, tuple[tuple[int, int], float, Event]]


@dataclass(frozen=True)
class Case:
    """A map, its rule fields, the joint actions of each step (agents left out send 0, or
    nothing once they left), and every listed agent's outcome after the last step."""

    text: str
    plan: tuple[dict[str, int], ...]
    expected: Expected
    fields: dict[str, Any] = field(default_factory=dict)


COLLIDE = ((0, 0), -10.0, Event.COLLISION)


def _blocked(*cells: tuple[str, tuple[int, int]]) -> Expected:
    return {agent: (cell, -10.0, Event.COLLISION) for agent, cell in cells}


def _moved(*cells: tuple[str, tuple[int, int]]) -> Expected:
    return {agent: (cell, -1.0, Event.MOVE) for agent, cell in cells}


STAND_ON_OPEN_EXIT = (  # H onto the closed exit, M clears the last target, M back beside H
    {"H_0": RIGHT, "M_0": STAY},
    {"H_0": STAY, "M_0": RIGHT},
    {"H_0": STAY, "M_0": LEFT},
)

CASES: dict[str, Case] = {
    "two into one cell": Case(
        "H.M.\n...@",
        ({"H_0": RIGHT, "M_0": LEFT},),
        _blocked(("H_0", (0, 0)), ("M_0", (0, 2))),
    ),
    "two moving apart": Case(
        "H.M.\n...@", ({"H_0": DOWN, "M_0": RIGHT},), _moved(("H_0", (1, 0)), ("M_0", (0, 3)))
    ),
    "three into one cell": Case(
        ".H..\nH.M.\n...@",
        ({"H_0": DOWN, "H_1": RIGHT, "M_0": LEFT},),
        _blocked(("H_0", (0, 1)), ("H_1", (1, 0)), ("M_0", (1, 2))),
    ),
    "the agent leaving a contested cell is not run into": Case(
        "HRM.\n...@",
        ({"H_0": RIGHT, "R_0": DOWN, "M_0": LEFT},),
        {**_blocked(("H_0", (0, 0)), ("M_0", (0, 2))), "R_0": ((1, 1), -1.0, Event.MOVE)},
    ),
    "horizontal swap": Case(
        "HM..\n...@", ({"H_0": RIGHT, "M_0": LEFT},), _blocked(("H_0", (0, 0)), ("M_0", (0, 1)))
    ),
    "vertical swap": Case(
        "H...\nM..@", ({"H_0": DOWN, "M_0": UP},), _blocked(("H_0", (0, 0)), ("M_0", (1, 0)))
    ),
    "into an agent that stays: both collide": Case(
        "HM..\n...@",
        ({"H_0": RIGHT, "M_0": STAY},),
        _blocked(("H_0", (0, 0)), ("M_0", (0, 1))),
        {"allow_stay": True},
    ),
    "into an agent that bumps: the mover only": Case(
        "HM..\n...@",
        ({"H_0": RIGHT, "M_0": UP},),
        {"H_0": COLLIDE, "M_0": ((0, 1), -50.0, Event.BUMP)},
    ),
    "a chain behind a bump": Case(
        "HHM#\n...@",
        ({"H_0": RIGHT, "H_1": RIGHT, "M_0": RIGHT},),
        {**_blocked(("H_0", (0, 0)), ("H_1", (0, 1))), "M_0": ((0, 2), -50.0, Event.BUMP)},
    ),
    "a chain of four behind a bump": Case(
        "HMRQ.\n....@",
        ({"H_0": RIGHT, "M_0": RIGHT, "R_0": RIGHT, "Q_0": UP},),
        {**_blocked(("H_0", (0, 0)), ("M_0", (0, 1)), ("R_0", (0, 2))), "Q_0": ((0, 3), -50.0, Event.BUMP)},
        {"allow_stay": True},
    ),
    "a chain of four behind a stayer": Case(
        "HMRQ.\n....@",
        ({"H_0": RIGHT, "M_0": RIGHT, "R_0": RIGHT, "Q_0": STAY},),
        _blocked(("H_0", (0, 0)), ("M_0", (0, 1)), ("R_0", (0, 2)), ("Q_0", (0, 3))),
        {"allow_stay": True},
    ),
    "a train of four": Case(
        "HMRQ.\n....@",
        ({"H_0": RIGHT, "M_0": RIGHT, "R_0": RIGHT, "Q_0": RIGHT},),
        _moved(("H_0", (0, 1)), ("M_0", (0, 2)), ("R_0", (0, 3)), ("Q_0", (0, 4))),
        {"allow_stay": True},
    ),
    "a chain behind a same-cell conflict": Case(
        "HM.R\n...@",
        ({"H_0": RIGHT, "M_0": RIGHT, "R_0": LEFT},),
        _blocked(("H_0", (0, 0)), ("M_0", (0, 1)), ("R_0", (0, 3))),
    ),
    "a chain behind a stayer": Case(
        "HMR.\n...@",
        ({"H_0": RIGHT, "M_0": RIGHT, "R_0": STAY},),
        _blocked(("H_0", (0, 0)), ("M_0", (0, 1)), ("R_0", (0, 2))),
        {"allow_stay": True},
    ),
    "a train turning a corner": Case(
        "HMR.\n...@",
        ({"H_0": RIGHT, "M_0": RIGHT, "R_0": DOWN},),
        _moved(("H_0", (0, 1)), ("M_0", (0, 2)), ("R_0", (1, 2))),
    ),
    "a stayer run into from two sides pays collision once": Case(
        ".H..\nHM..\n...@",
        ({"H_0": DOWN, "H_1": RIGHT, "M_0": STAY},),
        _blocked(("H_0", (0, 1)), ("H_1", (1, 0)), ("M_0", (1, 1))),
        {"allow_stay": True, "shaping": 1.0},
    ),
    "a rotation of four": Case(
        "HM..\nMH..\n...@",
        ({"H_0": RIGHT, "M_0": DOWN, "H_1": LEFT, "M_1": UP},),
        _moved(("H_0", (0, 1)), ("M_0", (1, 1)), ("H_1", (1, 0)), ("M_1", (0, 0))),
    ),
    "a rotation of six": Case(
        "HMR.\nRMH.\n...@",
        ({"H_0": RIGHT, "M_0": RIGHT, "R_0": DOWN, "H_1": LEFT, "M_1": LEFT, "R_1": UP},),
        _moved(
            ("H_0", (0, 1)),
            ("M_0", (0, 2)),
            ("R_0", (1, 2)),
            ("H_1", (1, 1)),
            ("M_1", (1, 0)),
            ("R_1", (0, 0)),
        ),
    ),
    "three agents around a square are a train": Case(  # a square grid has no 3-cycle
        "HM..\n.R..\n...@",
        ({"H_0": RIGHT, "M_0": DOWN, "R_0": LEFT},),
        _moved(("H_0", (0, 1)), ("M_0", (1, 1)), ("R_0", (1, 0))),
    ),
    "a rotation beside a fifth agent moving away": Case(
        "HMR.\nMH..\n...@",
        ({"H_0": RIGHT, "M_0": DOWN, "H_1": LEFT, "M_1": UP, "R_0": RIGHT},),
        _moved(("H_0", (0, 1)), ("M_0", (1, 1)), ("R_0", (0, 3)), ("M_1", (0, 0)), ("H_1", (1, 0))),
    ),
    "a rotation broken by a fifth agent": Case(
        "HMR.\nMH..\n...@",
        ({"H_0": RIGHT, "M_0": DOWN, "H_1": LEFT, "M_1": UP, "R_0": LEFT},),
        _blocked(("H_0", (0, 0)), ("M_0", (0, 1)), ("R_0", (0, 2)), ("M_1", (1, 0)), ("H_1", (1, 1))),
    ),
    "moves onto the open exit never conflict": Case(
        ".H..\nH@M.",
        ({"H_0": DOWN, "H_1": RIGHT, "M_0": LEFT},),
        {a: ((1, 1), 100.0, Event.EXIT) for a in ("H_0", "H_1", "M_0")},
    ),
    "moves onto a closed exit conflict like any cell": Case(
        ".H.h\nH@M.",
        ({"H_0": DOWN, "H_1": RIGHT, "M_0": LEFT},),
        _blocked(("H_0", (0, 1)), ("H_1", (1, 0)), ("M_0", (1, 2))),
        {"exit_requires_clear": True},
    ),
    "following an agent through the exit": Case(
        ".HM@\n....",
        ({"H_0": RIGHT, "M_0": RIGHT},),
        {"H_0": ((0, 2), -1.0, Event.MOVE), "M_0": ((0, 3), 100.0, Event.EXIT)},
    ),
    "onto an open exit someone stands on": Case(
        "H@Mm\n....",
        (*STAND_ON_OPEN_EXIT, {"H_0": STAY, "M_0": LEFT}),
        {"H_0": ((0, 1), -1.0, Event.STAY), "M_0": ((0, 1), 100.0, Event.EXIT)},
        {"exit_requires_clear": True, "allow_stay": True},
    ),
    "crossing an agent that leaves through the open exit": Case(
        "H@Mm\n....",
        (*STAND_ON_OPEN_EXIT, {"H_0": RIGHT, "M_0": LEFT}),
        {"H_0": ((0, 2), -1.0, Event.MOVE), "M_0": ((0, 1), 100.0, Event.EXIT)},
        {"exit_requires_clear": True, "allow_stay": True},
    ),
    "an agent that left blocks nobody": Case(
        ".H@\n.M.",
        ({"H_0": RIGHT, "M_0": RIGHT}, {"M_0": UP}),
        {"M_0": ((0, 2), 100.0, Event.EXIT)},
    ),
    "blocked agents take no shaping": Case(
        "H.M.\n...@",
        ({"H_0": RIGHT, "M_0": LEFT},),
        _blocked(("H_0", (0, 0)), ("M_0", (0, 2))),
        {"shaping": 1.0},
    ),
}


def _scenario(case: Case) -> Scenario:
    return Scenario.from_ascii(case.text, **{"shaping": 0.0, **case.fields})


def _outcome(pos: Any, reward: Any, event: Any) -> tuple[tuple[int, int], float, Event]:
    return (int(pos[0]), int(pos[1])), float(reward), Event(int(event))


def run_parallel(case: Case) -> Expected:
    env = rescue_v0.parallel_env(_scenario(case), obs_mode="position")
    env.reset(seed=0)
    out: tuple[Any, ...] = ()
    for actions in case.plan:
        out = env.step({a: actions.get(a, 0) for a in env.agents})
    _, rewards, _, _, infos = out
    return {a: _outcome(infos[a]["position"], rewards[a], infos[a]["event"]) for a in case.expected}


def run_aec(case: Case) -> Expected:
    """The AEC env: each agent acts in turn, the step is taken after the last of a cycle."""
    env = rescue_v0.env(scenario=_scenario(case), obs_mode="position")
    env.reset(seed=0)
    for actions in case.plan:
        for _ in range(len(env.agents)):
            agent = env.agent_selection
            done = env.terminations[agent] or env.truncations[agent]
            env.step(None if done else actions.get(agent, 0))
    return {
        a: _outcome(env.infos[a]["position"], env.rewards[a], env.infos[a]["event"]) for a in case.expected
    }


def run_vector(case: Case) -> Expected:
    """Three environments of one batch: the case in the first and the last, and in the middle
    every agent's first action reversed, so that one env's collisions never leak."""
    reverse = {UP: DOWN, DOWN: UP, LEFT: RIGHT, RIGHT: LEFT, STAY: STAY}
    plans = [case.plan, tuple({a: reverse[x] for a, x in step.items()} for step in case.plan), case.plan]
    vec = RescueVectorEnv(_scenario(case), len(plans), obs_mode="position")
    vec.reset()
    agents = vec.possible_agents
    out: tuple[Any, ...] = ()
    for t in range(len(case.plan)):
        acts = np.zeros((len(plans), len(agents)), np.int64)
        for e, plan in enumerate(plans):
            for agent, a in plan[t].items():
                acts[e, agents.index(agent)] = a
        out = vec.step(acts)
    _, rewards, _, _, infos = out
    first, last = (
        {
            a: _outcome(infos["position"][e, i], rewards[e, i], infos["event"][e, i])
            for i, a in enumerate(agents)
            if a in case.expected
        }
        for e in (0, 2)
    )
    assert first == last
    return first


FRONTS: dict[str, Callable[[Case], Expected]] = {
    "parallel": run_parallel,
    "aec": run_aec,
    "vector": run_vector,
}


@pytest.mark.parametrize("front", FRONTS)
@pytest.mark.parametrize("name", CASES)
def test_collision_case(name: str, front: str) -> None:
    case = CASES[name]
    assert FRONTS[front](case) == case.expected


def test_every_agent_of_a_rotation_is_numbered_in_reading_order() -> None:
    env = rescue_v0.parallel_env(_scenario(CASES["a rotation of six"]))
    assert env.possible_agents == ["H_0", "M_0", "R_0", "R_1", "M_1", "H_1"]


def test_agents_that_exit_together_are_terminated_and_leave() -> None:
    env = rescue_v0.parallel_env(_scenario(CASES["moves onto the open exit never conflict"]))
    env.reset(seed=0)
    _, _, terminated, _, _ = env.step({"H_0": DOWN, "H_1": RIGHT, "M_0": LEFT})
    assert terminated == {"H_0": True, "H_1": True, "M_0": True}
    assert env.agents == []
