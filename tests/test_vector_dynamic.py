"""RescueVectorEnv on the dynamic world against ``parallel_env(..., roster="fixed")``.

Random scenarios (those of the static differential test) get random world events (spawn,
debris, open, join, leave; at a step or at a rate, on fixed or random cells), kinds made
ordered, timed or blocking (rubble), and, in half the cases, per-episode layouts from a
level set or an unlimited one, with random targets and obstacles. Sub-env ``e`` of a batch
built or reset with ``seed`` plays the episodes of a ParallelEnv reset with ``seed + e`` and
then without a seed; everything is compared step for step, across autoresets.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_vector import scenario_batches

from hadq_env import Event, Scenario, TargetKind, rescue_v0
from hadq_env.scenarios import MAPS_DIR
from hadq_env.vector import RescueVectorEnv

EVENT_KINDS = ("spawn", "debris", "open", "join", "leave")


@st.composite
def dynamic_scenarios(draw: st.DrawFn) -> Scenario:
    base = draw(scenario_batches())[0][0]
    rows, cols = base.parsed.rows, base.parsed.cols
    types = sorted(set(base.parsed.agent_types))
    events: list[dict[str, Any]] = []
    for _ in range(draw(st.integers(0, 4))):
        kind = draw(st.sampled_from(EVENT_KINDS if base.kinds else EVENT_KINDS[1:]))
        ev: dict[str, Any] = {"kind": kind}
        if draw(st.booleans()):
            ev["at"] = draw(st.integers(0, base.max_cycles))
        else:
            ev["rate"] = draw(st.sampled_from([0.25, 0.5, 1.0]))
            ev["count"] = draw(st.integers(1, 3))
            if draw(st.booleans()):
                ev["until"] = draw(st.integers(1, base.max_cycles))
        if kind in ("spawn", "debris", "open", "join") and draw(st.booleans()):
            ev["cell"] = [draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))]
        if kind == "spawn":
            ev["target"] = draw(st.sampled_from(sorted(base.kinds)))
        elif kind == "join":
            ev["agent_type"] = draw(st.sampled_from(types))
        elif kind == "leave":
            ev["agent"] = draw(st.sampled_from([*base.agent_ids, *types]))
        events.append(ev)
    fields: dict[str, Any] = {"events": tuple(events)}
    if draw(st.booleans()):
        fields["layout_mode"] = "per_episode"
        fields["num_layouts"] = draw(st.sampled_from([None, 1, 3]))
        fields["random_obstacles"] = draw(st.sampled_from([0.0, 0.1, 0.25]))
        fields["random_targets"] = {k: draw(st.integers(0, 2)) for k in base.random_targets}
    special = {}  # some kinds made ordered, timed or rubble
    for k, spec in base.target_kinds.items():
        if draw(st.booleans()):
            order: tuple[str, ...] = ()
            if draw(st.booleans()):
                pick = st.sampled_from(spec.clear_by)
                order = tuple(draw(st.lists(pick, min_size=spec.needs, max_size=spec.needs)))
            within = draw(st.sampled_from([None, 1, 3]))
            blocking = draw(st.booleans())
            if order or within is not None or blocking:
                special[k] = TargetKind(
                    spec.clear_by, spec.needs, order=order, within=within, blocking=blocking
                )
    if special:
        fields["target_kinds"] = {**base.target_kinds, **special}
    assume(events or "layout_mode" in fields or special)  # static worlds take the vectorised path
    try:
        scn = base.replace(**fields)
        scn.parsed  # noqa: B018 - builds (and checks) the representative layout
    except ValueError:
        assume(False)  # e.g. a join on a wall, more random targets than cells
    return scn


def _run(scn: Scenario, n_envs: int, obs_mode: str, seed: int, action_seed: int, steps: int = 30) -> None:
    try:
        vec = RescueVectorEnv(scn, n_envs, obs_mode=obs_mode, seed=seed)
    except ValueError:
        assume(False)  # more than 16 target slots with position_targets
    envs = [rescue_v0.parallel_env(scn, obs_mode=obs_mode, roster="fixed") for _ in range(n_envs)]
    try:
        par_resets = [par.reset(seed=seed + e) for e, par in enumerate(envs)]
    except ValueError:
        assume(False)  # no valid layout drawn
    obs, infos = vec.reset()
    for e, (p_obs, p_infos) in enumerate(par_resets):
        _compare(e, envs[e], (obs, None, None, None, infos), (p_obs, None, None, None, p_infos))
    rng = np.random.default_rng(action_seed)
    for _ in range(steps):
        actions = rng.integers(0, vec.n_actions, (n_envs, vec.n_agents))
        for e, par in enumerate(envs):
            for i in range(vec.n_agents):
                if not par.agents or not par.core_state.active[i]:
                    actions[e, i] = rng.integers(-5, 10)  # ignored, whatever it is
        try:
            out = vec.step(actions)
        except ValueError as err:  # no valid draw for a later episode's layout
            assume("(layout " not in str(err))
            raise
        for e, par in enumerate(envs):
            if not par.agents:
                p_obs, p_infos = par.reset()
                zeros = dict.fromkeys(p_obs, 0.0)
                falses = dict.fromkeys(p_obs, False)
                _compare(e, par, out, (p_obs, zeros, falses, falses, p_infos))
            else:
                acts = {a: int(actions[e, i]) for i, a in enumerate(par.possible_agents)}
                _compare(e, par, out, par.step(acts))


def _compare(e: int, par: Any, vec_out: tuple[Any, ...], par_out: tuple[Any, ...]) -> None:
    obs, rewards, terms, truncs, infos = vec_out
    p_obs, p_rew, p_term, p_trunc, p_infos = par_out
    assert list(p_obs) == par.possible_agents  # the fixed roster reports every agent
    for i, agent in enumerate(par.possible_agents):
        where = f"env {e}, agent {agent}"
        assert np.array_equal(obs[e, i], p_obs[agent]), where
        if rewards is not None:
            assert rewards[e, i] == np.float32(p_rew[agent]), where
            assert terms[e, i] == p_term[agent], where
            assert truncs[e, i] == p_trunc[agent], where
        info = p_infos[agent]
        for key in ("position", "event", "action_mask", "active", "layout", "discovered"):
            assert np.array_equal(infos[key][e, i], info[key]), f"{where}, info {key}"


@pytest.mark.parametrize("obs_mode", ["position", "position_targets", "flat"])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    scn=dynamic_scenarios(),
    n_envs=st.integers(1, 3),
    seed=st.integers(0, 2**31),
    action_seed=st.integers(0, 2**32 - 1),
)
def test_vector_env_matches_fixed_roster_parallel_env(
    obs_mode: str, scn: Scenario, n_envs: int, seed: int, action_seed: int
) -> None:
    _run(scn, n_envs, obs_mode, seed, action_seed)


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
    vec = RescueVectorEnv(scn, 2, seed=0)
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
    obs, rew, term, trunc, infos = vec.step(np.array([[right, right, right]] * 2))
    assert obs[0].tolist() == [7, 8, 4]
    assert infos["event"][0].tolist() == [Event.MOVE, Event.LEAVE, Event.CLEAR]
    assert infos["active"][0].tolist() == [1, 0, 1]
    assert rew[0].tolist() == [-1.0, -1.0, 10.0]
    assert not term.any()
    assert not trunc.any()
    assert vec.active[0].tolist() == [True, False, True]
    assert infos["event"][1].tolist() == infos["event"][0].tolist()  # no randomness involved


@pytest.mark.parametrize(
    "name", ["aftershock.toml", "level_set.toml", "collapsed_building.toml", "stretcher.toml", "flood.toml"]
)
@pytest.mark.parametrize("obs_mode", ["position", "grid"])
def test_example_scenarios_match_the_fixed_roster_parallel_env(name: str, obs_mode: str) -> None:
    scn = Scenario.from_toml(MAPS_DIR / name).replace(max_cycles=25)  # several autoresets
    _run(scn, 3, obs_mode, seed=11, action_seed=5, steps=80)


CAPABLE = """
G..~~.b
.D.~~..
..x..B@
"""


@st.composite
def capability_scenarios(draw: st.DrawFn) -> Scenario:
    """The map above with water only the boat (and sometimes the drone) passes, a drone over
    walls, hidden targets, needs per type, and sometimes events, team rewards and rubble."""
    drone_passes = draw(st.sampled_from([("#",), ("#", "~"), ()]))
    x_needs: Any = draw(st.sampled_from([{"B": 1, "G": 1}, 2, {"G": 1}]))
    events: list[dict[str, Any]] = []
    if draw(st.booleans()):
        events.append({"kind": "spawn", "rate": 0.5, "count": 2, "target": "g"})
    if draw(st.booleans()):
        events.append({"kind": "debris", "rate": 0.5, "count": 2})
    if draw(st.booleans()):
        events.append({"kind": "join", "at": draw(st.integers(0, 3)), "agent_type": "G", "cell": [0, 1]})
    scn = Scenario.from_ascii(
        CAPABLE,
        terrain={"~": "water"},
        agent_types={
            "B": {"passes": ["~"], "sense_radius": draw(st.sampled_from([0, 1, None]))},
            "D": {"passes": list(drone_passes), "sense_radius": draw(st.sampled_from([2, None]))},
            "G": {"sense_radius": draw(st.sampled_from([0, 1]))},
        },
        target_kinds={
            "b": TargetKind(("B",), blocking=draw(st.booleans())),
            "g": TargetKind(("G",)),
            "x": TargetKind(("B", "G"), x_needs) if isinstance(x_needs, int) else TargetKind(needs=x_needs),
        },
        hidden_targets=draw(st.booleans()),
        rewards={"discover": draw(st.sampled_from([0.0, 2.5]))},
        reward_mode=draw(st.sampled_from(["individual", "team"])),
        joint_payout=draw(st.sampled_from(["clear", "visit"])),
        allow_stay=draw(st.booleans()),
        events=tuple(events),
        max_cycles=draw(st.integers(5, 20)),
    )
    return scn


@pytest.mark.parametrize("obs_mode", ["position_targets", "flat"])
@settings(max_examples=25, deadline=None)
@given(scn=capability_scenarios(), n_envs=st.integers(1, 3), seed=st.integers(0, 2**31))
def test_capability_scenarios_match_the_fixed_roster_parallel_env(
    obs_mode: str, scn: Scenario, n_envs: int, seed: int
) -> None:
    _run(scn, n_envs, obs_mode, seed, action_seed=seed, steps=40)
