"""What the core skips or keeps for speed changes no outcome. ``core.step`` has one path; a
step skips phase 2 when no conflict is possible (``intents`` says ``crowded``) and phases 4-5
when no mover reached a cell of the step cache ``State.rule_cells`` and nobody works on rubble
(``move`` returns no ``before``). Forcing both phases on every step gives the same rewards,
flags, events and states, and the cache equals its definition after every step. The worlds
``core.world_at`` builds are kept per scenario and go with it."""

from __future__ import annotations

import gc
import random
import weakref
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hadq_env import Scenario, core
from hadq_env.core import phases
from hadq_env.scenarios import MAPS_DIR, resolve
from tests.helpers import random_map

CASES = [
    ("experiment1", {}),
    ("experiment2", {}),
    ("experiment2", {"max_cycles": 7}),
    ("experiment2", {"exit_requires_clear": True}),
    ("experiment3", {}),
    ("experiment2", {"reward_mode": "team"}),
    (MAPS_DIR / "collapsed_building.toml", {}),
    (MAPS_DIR / "flood.toml", {}),
    (MAPS_DIR / "flood.toml", {"reward_mode": "individual", "max_cycles": 9}),
    (MAPS_DIR / "aftershock.toml", {}),
    (MAPS_DIR / "aftershock.toml", {"reward_mode": "team"}),
    (MAPS_DIR / "stretcher.toml", {}),
]
FIELDS = ("t", "pos", "active", "on_grid", "events", "present", "visitors", "helpers", "over")
FIELDS += ("exited", "left", "joined", "target_cell", "rubble", "deadline", "discovered", "found", "fired")


def rule_cells(world: core.World, state: core.State) -> set[int]:
    """The definition of ``State.rule_cells``: the cells of the present targets, and the exit."""
    present = {state.target_cell[j] for j in range(world.n_targets) if (state.present >> j) & 1}
    return present | {world.exit_cell}


def forced(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every step run phase 2 and phases 4-5, and let every agent discover, whatever the
    skips would say."""
    intents, move, discover = phases.intents, phases.move, phases.discover

    def always_crowded(*args: Any) -> Any:
        return (*intents(*args)[:-1], True)

    def always_before(state: core.State, *args: Any) -> list[int]:
        before = state.pos.copy()
        move(state, *args)
        return before

    def anyone_discovers(world: core.World, state: core.State, rewards: Any, seers: Any = None) -> None:
        discover(world, state, rewards)

    monkeypatch.setattr(phases, "intents", always_crowded)
    monkeypatch.setattr(phases, "move", always_before)
    monkeypatch.setattr(phases, "discover", anyone_discovers)


def play(world: core.World, seed: int, steps: int, fixed_roster: bool = False) -> list[Any]:
    """Random episodes of ``world``: after each step its result and the state's fields."""
    rng = random.Random(seed)
    entropy = 0
    state = core.reset(world, entropy, fixed_roster=fixed_roster)
    record: list[Any] = []
    for _ in range(steps):
        if state.over:
            entropy += 1
            state = core.reset(world, entropy, fixed_roster=fixed_roster)
        actions = [rng.randrange(world.n_actions) for _ in range(world.n_agents)]
        result = core.step(world, state, actions)
        assert state.rule_cells == rule_cells(world, state)
        record.append((result, *(getattr(state, f) for f in FIELDS), list(state.obstacle)))
    return record


@pytest.mark.parametrize(("name", "overrides"), CASES)
@pytest.mark.parametrize("fixed_roster", [False, True])
def test_skipped_phases_change_nothing(
    name: str | Path, overrides: dict[str, object], fixed_roster: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    world = core.World.from_scenario(resolve(name, overrides))
    usual = play(world, 0, 1500, fixed_roster)
    with monkeypatch.context() as m:
        forced(m)
        assert play(world, 0, 1500, fixed_roster) == usual


@pytest.mark.parametrize("seed", range(40))
def test_skipped_phases_change_nothing_on_random_maps(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(seed)
    options = {"reward_mode": ["individual", "team"][seed % 2], "exit_requires_clear": seed % 3 == 0}
    world = core.World.from_scenario(Scenario.from_ascii(random_map(rng), max_cycles=20, **options))
    usual = play(world, seed, 300)
    with monkeypatch.context() as m:
        forced(m)
        assert play(world, seed, 300) == usual


def test_world_at_keeps_each_scenarios_worlds_and_lets_them_go_with_it() -> None:
    scn = resolve("experiment2", {"layout_mode": "per_episode", "num_layouts": 3})
    world = core.world_at(scn, 1)
    assert core.world_at(scn, 1) is world
    assert world.scenario is scn
    assert world.layout_index == 1
    assert core.world_at(scn.replace(max_cycles=7), 1) is not world  # another scenario, its own worlds
    for index in range(core.WORLD_CACHE + 1):
        core.world_at(scn, index)
    assert len(vars(scn)["_core_worlds"]) == core.WORLD_CACHE
    alive = weakref.ref(scn)
    del scn, world
    gc.collect()
    assert alive() is None
