"""Property-based tests over random valid maps, options and actions.

Every step of the ParallelEnv is checked against the rules core stepped directly with the same
actions (``hadq_env.core``: the rules are written once, there), and against invariants that
hold whatever the rules decide: each agent's event agrees with its action, its move and its
mask; each reward is the reward table's row for the event plus the distance shaping (and the
joint payouts of the targets removed in the step); no agent on an obstacle or sharing a cell;
removed targets never come back; and every observation, state and info lies in its space with
the space's dtype.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from hypothesis import given, settings
from hypothesis import strategies as st

from hadq_env import Event, Scenario, core, rescue_v0
from hadq_env.core import MOVES, STAY
from tests.helpers import random_map

MOVED = (Event.MOVE, Event.CLEAR, Event.PARTIAL, Event.VISIT, Event.EXIT)

OPTIONS = st.fixed_dictionaries(
    {
        "shaping": st.sampled_from([0.0, 1.0, 0.5]),
        "max_cycles": st.integers(1, 40),
        "allow_stay": st.booleans(),
        "joint_payout": st.sampled_from(["clear", "visit"]),
        "partial_once": st.booleans(),
        "exit_requires_clear": st.booleans(),
        "reward_mode": st.sampled_from(["individual", "team"]),
        "rule": st.sampled_from(["heterogeneous", "homogeneous"]),
    }
)
OBS = st.sampled_from(
    [("flat", None), ("grid", None), ("grid", 1), ("flat", 2), ("position", None), ("position_targets", None)]
)


class Geometry:
    """What a text map fixes: its walls, exit, targets and the cells next to each cell."""

    def __init__(self, scn: Scenario) -> None:
        self.scn = scn
        self.rows, self.cols = len(scn.layout), len(scn.layout[0])
        self.wall = {(r, c) for r, row in enumerate(scn.layout) for c, ch in enumerate(row) if ch == "#"}
        self.exit = next((r, c) for r, row in enumerate(scn.layout) for c, ch in enumerate(row) if ch == "@")
        self.kind_at = dict(zip(scn.parsed.targets, scn.parsed.target_kinds, strict=True))
        self.n_actions = 5 if scn.allow_stay else 4

    def dest(self, cell: tuple[int, int], action: int) -> tuple[int, int] | None:
        """Where an action leads, or None outside the grid or into a wall."""
        dr, dc = MOVES[action]
        r, c = cell[0] + dr, cell[1] + dc
        if not (0 <= r < self.rows and 0 <= c < self.cols) or (r, c) in self.wall:
            return None
        return r, c

    def mask(self, cell: tuple[int, int]) -> list[int]:
        return [1 if a == STAY or self.dest(cell, a) is not None else 0 for a in range(self.n_actions)]

    def distance(self, cell: tuple[int, int]) -> float:
        return math.hypot(cell[0] - self.exit[0], cell[1] - self.exit[1])


def random_action(rng: np.random.Generator, mask: list[int]) -> int:
    """Mostly moves that are not bumps (so that agents get around), sometimes any action."""
    if rng.random() < 0.2:
        return int(rng.integers(len(mask)))
    return int(rng.choice(np.flatnonzero(mask)))


def check_spaces(env: Any, obs: dict[str, Any], infos: dict[str, Any], geo: Geometry) -> None:
    for a, o in obs.items():
        space = env.observation_space(a)
        assert space is env.observation_space(env.possible_agents[0])
        assert space.contains(o), (a, o)
        assert np.asarray(o).dtype == space.dtype
    for info in infos.values():
        assert set(info) == {"position", "action_mask", "event", "active", "layout", "discovered"}
        assert info["position"].dtype == np.int64
        assert info["position"].shape == (2,)
        assert info["action_mask"].dtype == np.int8
        assert isinstance(info["event"], Event)
        assert info["action_mask"].tolist() == geo.mask(tuple(info["position"]))
    state = env.state()
    assert env.state_space.contains(state)
    assert state.dtype == env.state_space.dtype


def present_targets(env: Any) -> set[tuple[int, int]]:
    scn = env.scenario
    state = env.state()
    first = 2 + len(scn.parsed.types)
    channels = state[first : first + len(scn.kinds)]
    return {(int(r), int(c)) for r, c in zip(*np.nonzero(channels.sum(axis=0)), strict=True)}


@settings(max_examples=100, deadline=None)
@given(map_seed=st.integers(0, 2**32 - 1), action_seed=st.integers(0, 2**32 - 1), options=OPTIONS, obs=OBS)
def test_random_play_follows_the_rules(map_seed: int, action_seed: int, options: dict, obs: tuple) -> None:  # type: ignore[type-arg]
    scn = Scenario.from_ascii(random_map(np.random.default_rng(map_seed)), **options)
    obs_mode, radius = obs
    env = rescue_v0.parallel_env(scn, obs_mode=obs_mode, view_radius=radius)
    geo = Geometry(scn)
    rng = np.random.default_rng(action_seed)
    seed = action_seed % 1000
    observations, infos = env.reset(seed=seed)
    world = core.World.from_scenario(scn)
    state = core.reset(world, core.draw_episode(scn, seeding.np_random(seed)[0])[1])
    check_spaces(env, observations, infos, geo)
    index = {a: i for i, a in enumerate(env.possible_agents)}
    starts = dict(zip(env.possible_agents, scn.parsed.agent_starts, strict=True))
    assert {a: tuple(infos[a]["position"]) for a in env.agents} == starts
    assert {infos[a]["event"] for a in env.agents} == {Event.NONE}

    types = {a: a.split("_")[0] for a in env.possible_agents}
    table = scn.rewards
    pos = dict(starts)
    present = set(geo.kind_at)
    assert present_targets(env) == present

    for t in range(1, scn.max_cycles + 1):
        live = list(env.agents)
        actions = {a: random_action(rng, geo.mask(pos[a])) for a in live}
        visitors = state.visitors.copy()
        observations, rewards, terminated, truncated, infos = env.step(actions)
        assert set(rewards) == set(live) == set(observations) == set(infos)
        check_spaces(env, observations, infos, geo)

        # the env is the core stepped directly
        core_actions = [actions.get(a, 0) for a in env.possible_agents]
        core_rewards, core_terminated, core_truncated = core.step(world, state, core_actions)
        assert rewards == {a: core_rewards[index[a]] for a in live}
        assert terminated == {a: core_terminated[index[a]] for a in live}
        assert truncated == {a: core_truncated[index[a]] for a in live}
        events = {a: infos[a]["event"] for a in live}
        assert events == {a: state.events[index[a]] for a in live}
        new_pos = {a: (int(infos[a]["position"][0]), int(infos[a]["position"][1])) for a in live}
        assert new_pos == {a: divmod(state.pos[index[a]], geo.cols) for a in live}

        # each event agrees with the action, the move and the mask
        for a in live:
            action, e = actions[a], events[a]
            if e in MOVED:
                assert new_pos[a] == geo.dest(pos[a], action), (a, e)
            else:
                assert new_pos[a] == pos[a], (a, e)
            if action == STAY:
                assert e in (Event.STAY, Event.COLLISION), (a, e)
            else:
                assert (e == Event.BUMP) == (geo.dest(pos[a], action) is None), (a, e)
            assert terminated[a] == (e == Event.EXIT)
            assert truncated[a] == (t == scn.max_cycles and e != Event.EXIT)

        # the reward table, from the events, plus the joint payouts of the targets removed now
        now = present_targets(env)
        removed = present - now
        expected: dict[str, float] = {}
        for a in live:
            e = events[a]
            kind = geo.kind_at.get(new_pos[a])
            if e == Event.BUMP:
                r = table.bump
            elif e == Event.COLLISION:
                r = table.collision
            elif e == Event.EXIT:
                r = table.exit
            elif e in (Event.CLEAR, Event.PARTIAL) or (e == Event.VISIT and scn.joint_payout == "visit"):
                assert kind is not None
                r = table.find[types[a]][kind]
            else:
                r = table.step
            d0, d1 = geo.distance(pos[a]), geo.distance(new_pos[a])
            r += scn.shaping * ((d1 < d0) - (d1 > d0))
            for j, cell in enumerate(scn.parsed.targets):
                joint = scn.target_kinds[geo.kind_at[cell]].needs >= 2 and scn.joint_payout == "clear"
                removed_by_other = cell in removed and not (e == Event.CLEAR and new_pos[a] == cell)
                if joint and removed_by_other and (visitors[j] >> index[a]) & 1:
                    r += table.find[types[a]][geo.kind_at[cell]]
            expected[a] = r
        if scn.reward_mode == "team":
            total = sum(expected.values())
            expected = dict.fromkeys(live, total)
        for a in live:
            assert math.isclose(rewards[a], expected[a], abs_tol=1e-9), (a, rewards[a], expected[a])

        # invariants
        assert now <= present  # removed targets never come back
        assert removed == {new_pos[a] for a in live if events[a] == Event.CLEAR}
        present = now
        for a in live:
            assert new_pos[a] not in geo.wall
        on_grid = [new_pos[a] for a in live if not terminated[a]]
        assert len(on_grid) == len(set(on_grid))
        pos.update(new_pos)
        assert env.agents == [a for a in live if not (terminated[a] or truncated[a])]
        if not env.agents:
            break
    assert env.agents == []
    assert state.over
