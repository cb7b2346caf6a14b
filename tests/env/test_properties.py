"""Property-based tests over random valid maps, options and actions.

Every step is checked against an independent reading of the rules in docs/rules.md written here: which
agents bump, which are blocked (same cell, swap, into an agent that stays put, to a fixed
point), what each agent's event must be, and what the reward table pays for it. On top of
that: no agent on an obstacle or sharing a cell, removed targets never come back, and every
observation, state and info lies in its space with the space's dtype.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hadq_env import Event, Scenario, rescue_v0
from tests.helpers import random_map

MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1), (0, 0))
STAY = 4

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


class Reference:
    """The rules of docs/rules.md, read independently of ``hadq_env.core``."""

    def __init__(self, scn: Scenario) -> None:
        self.scn = scn
        self.rows, self.cols = len(scn.layout), len(scn.layout[0])
        self.wall = {(r, c) for r, row in enumerate(scn.layout) for c, ch in enumerate(row) if ch == "#"}
        self.exit = next((r, c) for r, row in enumerate(scn.layout) for c, ch in enumerate(row) if ch == "@")
        self.kind_at = dict(zip(scn.parsed.targets, scn.parsed.target_kinds, strict=True))
        self.n_actions = 5 if scn.allow_stay else 4

    def dest(self, cell: tuple[int, int], action: int) -> tuple[int, int] | None:
        """Where a move leads, or None for a bump."""
        dr, dc = MOVES[action]
        r, c = cell[0] + dr, cell[1] + dc
        if not (0 <= r < self.rows and 0 <= c < self.cols) or (r, c) in self.wall:
            return None
        return r, c

    def mask(self, cell: tuple[int, int]) -> list[int]:
        return [1 if a == STAY or self.dest(cell, a) is not None else 0 for a in range(self.n_actions)]

    def distance(self, cell: tuple[int, int]) -> float:
        return math.hypot(cell[0] - self.exit[0], cell[1] - self.exit[1])

    def moves(
        self, pos: dict[str, tuple[int, int]], actions: dict[str, int], exit_open: bool
    ) -> tuple[dict[str, tuple[int, int]], dict[str, Event]]:
        """New positions and the movement part of each event (MOVE, STAY, BUMP, COLLISION)."""
        want = {}
        events: dict[str, Event] = {}
        for a, action in actions.items():
            if action == STAY:
                events[a] = Event.STAY
            elif (d := self.dest(pos[a], action)) is None:
                events[a] = Event.BUMP
            else:
                want[a] = d
        free = self.exit if exit_open else None
        checked = [a for a in want if want[a] != free]
        blocked: set[str] = set()
        for a in checked:
            if any(b != a and want[b] == want[a] for b in checked):
                blocked.add(a)
            if any(pos[b] == want[a] and want.get(b) == pos[a] and b in checked for b in want):
                blocked.add(a)
        changed = True
        while changed:
            changed = False
            for a in checked:
                if a in blocked:
                    continue
                stays = [b for b in pos if pos[b] == want[a] and (b not in want or b in blocked)]
                if stays:
                    blocked.add(a)
                    changed = True
        new_pos = dict(pos)
        for a in want:
            if a in blocked:
                events[a] = Event.COLLISION
            else:
                events[a] = Event.MOVE
                new_pos[a] = want[a]
        for a in blocked:
            for b in pos:
                if pos[b] == want[a] and events[b] == Event.STAY:
                    events[b] = Event.COLLISION  # run into while standing still
        return new_pos, events


def random_action(rng: np.random.Generator, mask: list[int]) -> int:
    """Mostly moves that are not bumps (so that agents get around), sometimes any action."""
    if rng.random() < 0.2:
        return int(rng.integers(len(mask)))
    return int(rng.choice(np.flatnonzero(mask)))


def check_spaces(env: Any, obs: dict[str, Any], infos: dict[str, Any], ref: Reference) -> None:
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
        assert info["action_mask"].tolist() == ref.mask(tuple(info["position"]))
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
    ref = Reference(scn)
    rng = np.random.default_rng(action_seed)
    observations, infos = env.reset(seed=action_seed % 1000)
    check_spaces(env, observations, infos, ref)
    starts = dict(zip(env.possible_agents, scn.parsed.agent_starts, strict=True))
    assert {a: tuple(infos[a]["position"]) for a in env.agents} == starts
    assert {infos[a]["event"] for a in env.agents} == {Event.NONE}

    types = {a: a.split("_")[0] for a in env.possible_agents}
    rewards_cfg = scn.rewards
    pos = dict(starts)
    present = set(ref.kind_at)
    assert present_targets(env) == present
    visits: dict[tuple[int, int], set[str]] = {cell: set() for cell in present}
    helped: dict[tuple[int, int], set[str]] = {cell: set() for cell in present}

    for t in range(1, scn.max_cycles + 1):
        live = list(env.agents)
        actions = {a: random_action(rng, ref.mask(pos[a])) for a in live}
        exit_open_before = not scn.exit_requires_clear or not present
        new_pos, expected_events = ref.moves({a: pos[a] for a in live}, actions, exit_open_before)

        observations, rewards, terminated, truncated, infos = env.step(actions)
        assert set(rewards) == set(live) == set(observations) == set(infos)
        check_spaces(env, observations, infos, ref)

        # targets: what each mover finds, in the reference's own bookkeeping
        removed_now: dict[tuple[int, int], str] = {}
        for a in live:
            cell = new_pos[a]
            if expected_events[a] != Event.MOVE or cell not in present:
                continue
            spec = scn.target_kinds[ref.kind_at[cell]]
            if types[a] in spec.clear_by:
                if a in visits[cell]:
                    continue
                visits[cell].add(a)
                if len(visits[cell]) >= spec.needs:
                    expected_events[a] = Event.CLEAR
                    removed_now[cell] = a
                else:
                    expected_events[a] = Event.VISIT
            elif not scn.partial_once or a not in helped[cell]:
                helped[cell].add(a)
                expected_events[a] = Event.PARTIAL
        present_after = present - set(removed_now)
        exit_open_after = not scn.exit_requires_clear or not present_after
        for a in live:
            if expected_events[a] == Event.MOVE and new_pos[a] == ref.exit and exit_open_after:
                expected_events[a] = Event.EXIT

        assert {a: infos[a]["event"] for a in live} == expected_events
        assert {a: tuple(int(v) for v in infos[a]["position"]) for a in live} == new_pos
        assert terminated == {a: expected_events[a] == Event.EXIT for a in live}
        assert truncated == {a: t == scn.max_cycles and not terminated[a] for a in live}

        # the reward table, from the events
        expected: dict[str, float] = {}
        for a in live:
            e = expected_events[a]
            kind = ref.kind_at.get(new_pos[a])
            if e == Event.BUMP:
                r = rewards_cfg.bump
            elif e == Event.COLLISION:
                r = rewards_cfg.collision
            elif e == Event.EXIT:
                r = rewards_cfg.exit
            elif e in (Event.CLEAR, Event.PARTIAL) or (e == Event.VISIT and scn.joint_payout == "visit"):
                assert kind is not None
                r = rewards_cfg.find[types[a]][kind]
            else:
                r = rewards_cfg.step
            d0, d1 = ref.distance(pos[a]), ref.distance(new_pos[a])
            r += scn.shaping * ((d1 < d0) - (d1 > d0))
            expected[a] = r
        for cell, remover in removed_now.items():
            kind = ref.kind_at[cell]
            if scn.target_kinds[kind].needs >= 2 and scn.joint_payout == "clear":
                for b in visits[cell] - {remover}:
                    if b in expected:
                        expected[b] += rewards_cfg.find[types[b]][kind]
        if scn.reward_mode == "team":
            total = sum(expected.values())
            expected = dict.fromkeys(live, total)
        assert set(rewards) == set(expected)
        for a in live:
            assert math.isclose(rewards[a], expected[a], abs_tol=1e-9), (a, rewards[a], expected[a])
        assert math.isclose(sum(rewards.values()), sum(expected.values()), abs_tol=1e-9)

        # invariants
        now = present_targets(env)
        assert now == present_after
        assert now <= present  # removed targets never come back
        present = now
        for a in live:
            assert new_pos[a] not in ref.wall
        on_grid = [new_pos[a] for a in live if not terminated[a]]
        assert len(on_grid) == len(set(on_grid))
        pos.update(new_pos)
        assert env.agents == [a for a in live if not (terminated[a] or truncated[a])]
        if not env.agents:
            break
    assert env.agents == []
