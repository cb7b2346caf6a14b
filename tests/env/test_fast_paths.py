"""The core's fast path for quiet worlds (``World.quiet``) changes no outcome: the same
episodes stepped through the general path give the same results and states."""

from __future__ import annotations

import dataclasses
import random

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
    ],
)
def test_quiet_fast_path_matches_the_general_path(name: str, overrides: dict[str, object]) -> None:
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
        for f in ("t", "pos", "active", "on_grid", "events", "present", "visitors", "helpers", "over"):
            assert getattr(fast, f) == getattr(slow, f), f


def test_worlds_with_team_rewards_or_world_events_are_not_quiet() -> None:
    assert not core.World.from_scenario(resolve("experiment2", {"reward_mode": "team"})).quiet
    assert not core.World.from_scenario(resolve(MAPS_DIR / "aftershock.toml", {})).quiet
