"""Copies and pickles (hadq_env/rescue_v0.md): ``copy.deepcopy`` keeps the episode, so a copy made
in mid-episode steps as the original would and independently of it; pickling gives a fresh
env from the constructor's arguments, as PettingZoo's environments do."""

from __future__ import annotations

import copy
import pickle
from typing import Any

import numpy as np
import pytest

from hadq_env import Scenario, rescue_v0, scenarios
from tests.helpers import DOWN, LEFT, RIGHT, UP

AFTERSHOCK = scenarios.MAPS_DIR / "aftershock.toml"


def same(a: Any, b: Any) -> bool:
    """Equal results of ``step`` or ``reset``: dicts, tuples and arrays compared exactly."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(same, a, b))
    return type(a) is type(b) and bool(np.array_equal(a, b))


def actions_for(agents: list[str], rng: np.random.Generator) -> dict[str, int]:
    return {a: int(rng.integers(4)) for a in agents}


def test_deepcopy_mid_episode_of_a_dynamic_world_steps_as_the_original() -> None:
    env = rescue_v0.parallel_env(AFTERSHOCK, obs_mode="grid")
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(actions_for(env.agents, rng))
    twin = copy.deepcopy(env)
    assert twin.agents == env.agents == ["H_0", "M_0"]
    assert twin.core_state.t == env.core_state.t == 20
    assert twin.core_state is not env.core_state
    assert np.array_equal(twin.state(), env.state())
    fired_at_copy = list(env.core_state.fired)
    steps = 0
    while env.agents:
        actions = actions_for(env.agents, rng)
        assert same(env.step(actions), twin.step(dict(actions)))
        assert twin.agents == env.agents
        steps += 1
    assert twin.agents == []
    assert twin.core_state.t == env.core_state.t == 150
    assert steps == 130
    # The random events after the copy were drawn alike: debris fell, H_1 joined, M_0 left.
    assert env.core_state.fired == twin.core_state.fired
    assert env.core_state.fired != fired_at_copy
    assert env.core_state.fired[3:] == [1, 1, 1]


def test_deepcopy_is_independent_of_the_original() -> None:
    env = rescue_v0.parallel_env(AFTERSHOCK, obs_mode="position")
    env.reset(seed=1)
    env.step({"H_0": RIGHT, "M_0": RIGHT})
    twin = copy.deepcopy(env)
    before = env.state().copy()
    _, _, _, _, infos = twin.step({"H_0": DOWN, "M_0": DOWN})
    assert infos["H_0"]["position"].tolist() == [1, 1]  # into the cell M_0 left
    assert infos["M_0"]["position"].tolist() == [2, 1]
    assert np.array_equal(env.state(), before)
    assert env.core_state.t == 1
    assert twin.core_state.t == 2
    _, _, _, _, infos = env.step({"H_0": RIGHT, "M_0": UP})
    assert infos["H_0"]["position"].tolist() == [0, 2]
    assert infos["M_0"]["position"].tolist() == [0, 1]  # into the cell H_0 left
    assert not infos["H_0"]["position"].flags.writeable  # shared read-only arrays stay read-only


def test_deepcopy_keeps_the_random_generators() -> None:
    env = rescue_v0.parallel_env(scenarios.MAPS_DIR / "level_set.toml", obs_mode="position")
    env.reset(seed=7)
    twin = copy.deepcopy(env)
    space, twin_space = env.action_space("H_0"), twin.action_space("H_0")
    assert [space.sample() for _ in range(20)] == [twin_space.sample() for _ in range(20)]
    layouts = []
    for _ in range(5):  # each reset draws a layout of the level set from np_random
        first, twin_first = env.reset(), twin.reset()
        assert same(first, twin_first)
        layouts.append(first[1]["H_0"]["layout"])
    assert len(set(layouts)) == 5


@pytest.mark.parametrize("wrapped", [True, False], ids=["env", "raw_env"])
def test_deepcopy_of_the_aec_env_mid_cycle_keeps_the_turn(wrapped: bool) -> None:
    make = rescue_v0.env if wrapped else rescue_v0.raw_env
    aec = make(Scenario.from_ascii("H....\n.....\nM...@"), obs_mode="position", shaping=0.0)
    aec.reset(seed=0)
    aec.step(RIGHT)  # H_0 has acted; the parallel step runs at M_0's turn
    twin = copy.deepcopy(aec)
    assert type(twin) is type(aec)
    assert twin.agent_selection == "M_0"
    twin.step(UP)
    assert twin.observe("H_0") == 1
    assert twin.observe("M_0") == 5
    assert aec.unwrapped.core_state.t == 0
    aec.step(RIGHT)
    assert aec.observe("H_0") == 1
    assert aec.observe("M_0") == 11
    assert twin.unwrapped.core_state.t == aec.unwrapped.core_state.t == 1
    assert twin.rewards == aec.rewards == {"H_0": -1.0, "M_0": -1.0}
    twin.step(LEFT)
    assert twin.observe("H_0") == 1  # H_0's move waits for M_0's turn
    assert aec.agent_selection == "H_0"


def test_pickle_gives_a_fresh_env_from_the_arguments() -> None:
    env = rescue_v0.parallel_env(AFTERSHOCK, obs_mode="position", max_cycles=60)
    env.reset(seed=3)
    env.step({"H_0": RIGHT, "M_0": RIGHT})
    back = pickle.loads(pickle.dumps(env))
    assert back.agents == []
    assert back.scenario == env.scenario
    assert back.max_cycles == 60
    with pytest.raises(ValueError, match=r"step\(\) before reset\(\)"):
        back.step({"H_0": RIGHT, "M_0": RIGHT})
    first, _ = back.reset(seed=3)
    again, _ = rescue_v0.parallel_env(AFTERSHOCK, obs_mode="position", max_cycles=60).reset(seed=3)
    assert first == again
