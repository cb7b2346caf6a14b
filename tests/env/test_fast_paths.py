"""The core's fast path for quiet worlds (``World.quiet``: no world events, no timed kinds)
changes no outcome: the same episodes stepped through the general path give the same
results and states, team rewards, rubble and hidden targets included."""

from __future__ import annotations

import dataclasses
import random
from pathlib import Path

import pytest

from hadq_env import core
from hadq_env.scenarios import MAPS_DIR, resolve


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("experiment1", {}),
        ("experiment2", {}),
        ("experiment2", {"max_cycles": 7}),
        ("experiment2", {"exit_requires_clear": True}),
        ("experiment3", {}),
        ("experiment2", {"reward_mode": "team"}),
        (MAPS_DIR / "collapsed_building.toml", {}),
        (MAPS_DIR / "flood.toml", {}),
        (MAPS_DIR / "flood.toml", {"reward_mode": "individual", "max_cycles": 9}),
    ],
)
def test_quiet_fast_path_matches_the_general_path(name: str | Path, overrides: dict[str, object]) -> None:
    world = core.World.from_scenario(resolve(name, overrides))
    assert world.quiet
    general = dataclasses.replace(world, quiet=False)
    rng = random.Random(0)
    fast, slow = core.reset(world), core.reset(general)
    for _ in range(3000):
        if fast.over:
            assert slow.over
            fast, slow = core.reset(world), core.reset(general)
        actions = [rng.randrange(world.n_actions) for _ in range(world.n_agents)]
        assert core.step(world, fast, actions) == core.step(general, slow, actions)
        fields = ("t", "pos", "active", "on_grid", "events", "present", "visitors", "helpers", "over")
        for f in (*fields, "discovered", "found", "rubble"):
            assert getattr(fast, f) == getattr(slow, f), f


def test_worlds_with_world_events_or_timed_kinds_are_not_quiet() -> None:
    assert core.World.from_scenario(resolve("experiment2", {"reward_mode": "team"})).quiet
    assert core.World.from_scenario(resolve(MAPS_DIR / "flood.toml", {})).quiet
    assert not core.World.from_scenario(resolve(MAPS_DIR / "aftershock.toml", {})).quiet
    assert not core.World.from_scenario(resolve(MAPS_DIR / "stretcher.toml", {})).quiet
