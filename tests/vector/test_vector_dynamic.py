"""RescueVectorEnv on the dynamic world: an exact case, and the strategy of random dynamic
scenarios that tests/vector/test_vector_differential.py runs against the ParallelEnv.

Random scenarios (those of the static strategy) get random world events (spawn, debris,
open, join, leave; at a step or at a rate, on fixed or random cells), kinds made ordered,
timed or blocking (rubble), and, in half the cases, per-episode layouts from a level set or
an unlimited one, with random targets and obstacles.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hadq_env import Event, Scenario, rescue_v0
from hadq_env.env import ROSTERS
from hadq_env.scenarios import MAPS_DIR
from hadq_env.vector import RescueVectorEnv
from tests.vector.strategies import capability_scenarios, scenario_batches

AFTERSHOCK = """
H.#..
M...@
"""


def test_events_joins_and_recalls_in_the_batch_arrays() -> None:
    # A target appears at the end of step 1, a third agent joins at step 2 and clears it in
    # step 3, when M is recalled; arrays keep their shape and the inactive rows say so.
    scn = Scenario.from_ascii(
        AFTERSHOCK,
        shaping=0.0,
        max_cycles=6,
        target_kinds={"h": {"clear_by": ("H",)}},
        events=(
            {"kind": "spawn", "at": 1, "target": "h", "cell": [0, 4]},
            {"kind": "join", "at": 2, "agent_type": "H", "cell": [0, 3]},
            {"kind": "leave", "at": 3, "agent": "M_0"},
        ),
    )
    vec = RescueVectorEnv(scn, 2, obs_mode="position", roster="fixed", seed=0)
    # The same episode, flags in the step an agent leaves.
    dynamic = RescueVectorEnv(scn, 2, obs_mode="position", seed=0)
    dynamic.reset()
    assert vec.possible_agents == ["H_0", "M_0", "H_1"]
    obs, infos = vec.reset()
    assert obs[0].tolist() == [0, 5, 3]  # H_1 not joined yet: its entry cell
    assert infos["event"][0].tolist() == [Event.NONE, Event.NONE, Event.INACTIVE]
    assert infos["active"][0].tolist() == [1, 1, 0]
    assert infos["action_mask"][0, 2].tolist() == [1, 0, 0, 0]  # action 0 only, no stay
    down, right = 1, 3
    obs, rew, term, trunc, infos = vec.step(np.array([[right, right, 7]] * 2))
    assert obs[0].tolist() == [1, 6, 3]
    assert rew[0].tolist() == [-1.0, -1.0, 0.0]
    assert infos["event"][0].tolist() == [Event.MOVE, Event.MOVE, Event.INACTIVE]
    obs, rew, term, trunc, infos = vec.step(np.array([[down, right, -1]] * 2))
    assert obs[0].tolist() == [6, 7, 3]
    assert infos["event"][0].tolist() == [Event.MOVE, Event.MOVE, Event.JOIN]
    assert infos["active"][0].tolist() == [1, 1, 1]
    assert rew[0].tolist() == [-1.0, -1.0, 0.0]
    for acts in ([[right, right, 7]] * 2, [[down, right, -1]] * 2):
        dynamic.step(np.array(acts))
    _, _, d_term, d_trunc, _ = dynamic.step(np.array([[right, right, right]] * 2))
    assert d_trunc.tolist() == [[False, True, False]] * 2  # M_0 recalled: truncated as it leaves
    assert not d_term.any()
    obs, rew, term, trunc, infos = vec.step(np.array([[right, right, right]] * 2))
    assert obs[0].tolist() == [7, 8, 4]
    assert infos["event"][0].tolist() == [Event.MOVE, Event.LEAVE, Event.CLEAR]
    assert infos["active"][0].tolist() == [1, 0, 1]
    assert rew[0].tolist() == [-1.0, -1.0, 10.0]
    assert not term.any()
    assert not trunc.any()
    assert vec.active[0].tolist() == [True, False, True]
    assert infos["event"][1].tolist() == infos["event"][0].tolist()  # no randomness involved


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(batch=scenario_batches(), seed=st.integers(0, 2**31), action_seed=st.integers(0, 2**32 - 1))
def test_batched_debris_eligibility_is_the_cores(
    batch: tuple[list[Scenario], bool], seed: int, action_seed: int
) -> None:
    """Where random debris may fall, for every env of a batch at once (the local test and
    the pieces of the grid without each narrow cell), equals the core's rule (one
    depth-first search per agent), step after step of random moves."""
    _check_eligibility(batch[0], seed, action_seed)


@settings(max_examples=40, deadline=None)
@given(scn=capability_scenarios(), n_envs=st.integers(1, 3), seed=st.integers(0, 2**31))
def test_batched_eligibility_per_type_is_the_cores(scn: Scenario, n_envs: int, seed: int) -> None:
    """With terrain and agent types: debris per type (each type walks the cells it passes, a
    type over walls is cut off by nothing) and the cells a spawn of each kind may take
    (enough agents of its clearing types reach it) equal the core's rules."""
    _check_eligibility([scn] * n_envs, seed, seed, spawns=True)


def _check_eligibility(scns: list[Scenario], seed: int, action_seed: int, spawns: bool = False) -> None:
    from hadq_env import core
    from hadq_env.vector import debris, world_events

    never = {"kind": "debris", "rate": 0.0, "count": 1}  # eligibility is asked, nothing falls
    scns = [s.replace(events=(*s.events, never)) for s in scns]
    n_envs = len(scns)
    vec = RescueVectorEnv(scns, n_envs, obs_mode="position", seed=seed)
    envs = [rescue_v0.parallel_env(s, obs_mode="position") for s in scns]
    try:
        for e, par in enumerate(envs):
            par.reset(seed=seed + e)
    except ValueError:
        assume(False)  # no valid layout drawn
    vec.reset()
    b = vec._batch
    every = np.arange(n_envs)
    rng = np.random.default_rng(action_seed)
    for _ in range(12):
        candidates = world_events.spawn_eligible(b, every)
        got = debris.debris_eligible(b, every, candidates)
        for e, par in enumerate(envs):
            if par.agents:
                expected = core.debris_eligible(par.world, par.core_state)
                assert np.flatnonzero(got[e]).tolist() == expected, f"env {e}"
        if spawns:
            for k, name in enumerate(vec.world.kinds):
                kind = np.asarray([vec.scenarios.index(s) for s in scns]) * len(vec.world.kinds) + k
                reach = world_events.spawn_reachable(b, every, kind, candidates)
                for e, par in enumerate(envs):
                    if par.agents:
                        cells = core.spawn_eligible(par.world, par.core_state)
                        expected = core.spawn_reachable(par.world, par.core_state, k, cells)
                        assert np.flatnonzero(reach[e]).tolist() == expected, f"env {e}, kind {name}"
        actions = rng.integers(0, vec.n_actions, (n_envs, vec.n_agents))
        vec.step(actions)
        for e, par in enumerate(envs):
            if not par.agents:
                par.reset()
            else:
                par.step(
                    {a: int(actions[e, i]) for i, a in enumerate(par.possible_agents) if a in par.agents}
                )


def test_discovery_in_the_batch_arrays() -> None:
    # Hidden h, sensed one cell around. Env 0: H and M both come within one cell of it in one
    # step and are each paid the discover reward; env 1: only M does, and the team sees it.
    scn = Scenario.from_ascii(
        """
        H.h.M
        .....
        ....@
        """,
        hidden_targets=True,
        rewards={"discover": 3.0},
        shaping=0.0,
        agent_types={"H": {"sense_radius": 1}, "M": {"sense_radius": 1}},
        target_kinds={"h": {"clear_by": ("H",)}},
    )
    vec = RescueVectorEnv(scn, 2, obs_mode="position_targets", seed=0)
    obs, infos = vec.reset()
    assert obs.tolist() == [[0, 4], [0, 4]]  # nothing discovered: no target bit
    assert infos["discovered"].tolist() == [[0, 0], [0, 0]]
    assert vec.state_space.shape == (6, 3, 5)  # obstacles, exit, H, M, h, discovered
    assert not vec.state()[:, -1].any()
    up, down, left, right = range(4)
    obs, rewards, _, _, infos = vec.step(np.array([[right, left], [down, left]]))
    assert obs.tolist() == [[1 + 15, 3 + 15], [5 + 15, 3 + 15]]
    assert rewards.tolist() == [[2.0, 2.0], [-1.0, 2.0]]  # step -1, discover +3 each
    assert infos["discovered"].tolist() == [[1, 1], [0, 1]]
    assert vec.state()[:, -1].reshape(2, -1).nonzero()[1].tolist() == [2, 2]
    obs, rewards, _, _, infos = vec.step(np.array([[right, right], [up, right]]))
    assert obs.tolist() == [[2, 4], [0 + 15, 4 + 15]]  # env 0: H cleared it; env 1: still found
    assert rewards.tolist() == [[10.0, -1.0], [-1.0, -1.0]]
    assert infos["event"].tolist() == [[Event.CLEAR, Event.MOVE], [Event.MOVE, Event.MOVE]]
    assert infos["discovered"].tolist() == [[0, 0], [0, 0]]


def test_a_joiner_discovers_in_its_join_step_unpaid() -> None:
    # H_1 joins next to the hidden m at the end of step 1: it discovers m (its info counts
    # it) but is paid 0 in its join step; H_0 discovers h in the same step and is paid.
    scn = Scenario.from_ascii(
        """
        H.h.M
        .....
        m...@
        """,
        hidden_targets=True,
        rewards={"discover": 3.0},
        shaping=0.0,
        agent_types={"H": {"sense_radius": 1}, "M": {"sense_radius": 1}},
        target_kinds={"h": {"clear_by": ("H",)}, "m": {"clear_by": ("M",)}},
        events=({"kind": "join", "at": 1, "agent_type": "H", "cell": [1, 0]},),
    )
    for roster in ROSTERS:
        vec = RescueVectorEnv(scn, 1, obs_mode="position_targets", roster=roster, seed=0)
        assert vec.possible_agents == ["H_0", "M_0", "H_1"]
        vec.reset()
        down, right = 1, 3
        obs, rewards, _, _, infos = vec.step(np.array([[right, down, 0]]))
        assert infos["event"].tolist() == [[Event.MOVE, Event.MOVE, Event.JOIN]]
        assert infos["discovered"].tolist() == [[1, 0, 1]]
        assert rewards.tolist() == [[2.0, -1.0, 0.0]]
        assert obs.tolist() == [[1 + 15 * 3, 9 + 15 * 3, 5 + 15 * 3]]  # h (slot 0) and m (slot 1) found


def test_episode_ended_marks_an_end_before_a_pending_join() -> None:
    """H exits in the second step. Dynamic roster: the episode ends (nobody on the grid, the
    pending join dropped) with a flag for H only, ``episode_ended`` says so, and the next step
    resets the environment. Fixed roster: the join is still to come, the episode goes on."""
    join = {"kind": "join", "at": 5, "agent_type": "H", "cell": [0, 0]}
    scn = Scenario.from_ascii("H.\n.@", events=(join,), shaping=0.0)
    up, down, right = 0, 1, 3
    vec = RescueVectorEnv(scn, 2, obs_mode="position")
    vec.reset(seed=0)
    assert vec.episode_ended.tolist() == [False, False]
    vec.step(np.array([[right, 0], [down, 0]]))
    assert vec.episode_ended.tolist() == [False, False]
    _, _, term, trunc, _ = vec.step(np.array([[down, 0], [up, 0]]))
    assert term.tolist() == [[True, False], [False, False]]
    assert trunc.tolist() == [[False, False], [False, False]]
    assert vec.episode_ended.tolist() == [True, False]
    _, _, _, _, info = vec.step(np.array([[up, 0], [down, 0]]))
    assert vec.episode_ended.tolist() == [False, False]
    assert info["position"][0, 0].tolist() == [0, 0]  # env 0 reset: H back at its start

    fixed = RescueVectorEnv(scn, 1, obs_mode="position", roster="fixed")
    fixed.reset(seed=0)
    fixed.step(np.array([[right, 0]]))
    _, _, term, _, _ = fixed.step(np.array([[down, 0]]))
    assert term.tolist() == [[False, False]]
    assert fixed.episode_ended.tolist() == [False]


def test_reset_takes_one_seed_per_env_as_gymnasiums_vector_envs_do() -> None:
    """``reset(seed=[a, b])``: env 0 draws the layout of ``parallel_env(...).reset(seed=a)``,
    env 1 that of ``seed=b`` (a level set with world events); an integer ``s`` is
    the list ``[s, s + 1]``; a list of the wrong length or with a non-integer is refused."""
    scn = Scenario.from_toml(MAPS_DIR / "aftershock.toml").replace(layout_mode="per_episode", num_layouts=50)
    vec = RescueVectorEnv(scn, 2, obs_mode="position")
    _, info = vec.reset(seed=[7, 3])
    for e, seed in enumerate([7, 3]):
        env = rescue_v0.parallel_env(scn, obs_mode="position")
        _, pinfo = env.reset(seed=seed)
        assert info["layout"][e, 0] == pinfo[env.agents[0]]["layout"]
    _, by_list = vec.reset(seed=[5, 6])
    _, by_int = vec.reset(seed=5)
    assert by_list["layout"].tolist() == by_int["layout"].tolist()
    with pytest.raises(ValueError, match=r"a list of 2 integers \(or None\), one per env; got \[1\]"):
        vec.reset(seed=[1])
    with pytest.raises(ValueError, match=r"seed must be an integer, got 1\.5"):
        vec.reset(seed=1.5)  # type: ignore[arg-type]
