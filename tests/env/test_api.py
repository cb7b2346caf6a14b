"""The public API (hadq_env/rescue_v0.md): PettingZoo's test battery over one table of
configurations, spaces, infos, the registry, keyword overrides, metadata, agent ids,
determinism over many steps and resets, and pickling."""

from __future__ import annotations

import pickle
import types
import warnings
from functools import partial
from typing import Any

import gymnasium
import numpy as np
import pettingzoo
import pytest
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from hadq_env import Event, Scenario, TargetKind, WorldEvent, rescue_v0, scenarios
from hadq_env.env import RescueParallelEnv
from hadq_env.observations import OBS_MODES
from tests.helpers import DOWN, RIGHT, UP, Runner

with warnings.catch_warnings():  # pettingzoo.test imports a classic env through a deprecated path
    warnings.simplefilter("ignore", DeprecationWarning)
    from pettingzoo.test import (
        api_test,
        max_cycles_test,
        parallel_api_test,
        parallel_seed_test,
        seed_test,
        state_test,
    )

# PettingZoo's checks warn about anything odd; here every warning fails the test, except the
# advice to name agents "<lowercase>_<n>": the package fixes the names as "H_0", "M_0"; and, on
# pettingzoo < 1.28 (the declared floor is older), api_test's false alarm that a Discrete
# observation (a numpy integer, as gymnasium's Discrete samples it) is not a NumPy array.
pytestmark = [
    pytest.mark.filterwarnings("error"),
    pytest.mark.filterwarnings("ignore:We recommend agents to be named"),
    pytest.mark.filterwarnings("ignore:Observation is not a NumPy array"),
    # With roster="fixed" an agent off the grid observes zeros, on purpose.
    pytest.mark.filterwarnings("ignore:Observation numpy array is all zeros"),
    # Old pettingzoo's api_test advises against Dict observation spaces, which mask_in_obs
    # uses by design (as PettingZoo's own classic environments do).
    pytest.mark.filterwarnings("ignore:Observation space for each agent probably should be"),
]

PRESETS = tuple(scenarios.PRESETS)

# Targets appear, debris falls, walls open, agents join and are recalled, all at random.
DYNAMIC = Scenario.from_ascii(
    """
    H...#.
    .M.#..
    ....m.
    ..h..@
    """,
    max_cycles=60,
    events=[
        WorldEvent("spawn", rate=0.2, count=2, target="h"),
        WorldEvent("spawn", at=4, target="h", cell=(2, 2)),
        WorldEvent("debris", rate=0.1, count=3),
        WorldEvent("open", rate=0.1, count=2, until=30),
        WorldEvent("join", at=3, agent_type="H"),
        WorldEvent("join", rate=0.1, count=2, agent_type="M", cell=(2, 0)),
        WorldEvent("leave", at=6, agent="M"),
    ],
)
LEVEL_SET = scenarios.experiment3(n_targets=4).replace(
    layout_mode="per_episode", num_layouts=20, random_obstacles=0.1
)

CONFIGS: list[tuple[str, dict[str, Any]]] = [
    *((f"{p}-{m}", {"scenario": p, "obs_mode": m}) for p in PRESETS for m in OBS_MODES),
    ("grid-view2", {"obs_mode": "grid", "view_radius": 2}),
    ("flat-view0", {"obs_mode": "flat", "view_radius": 0}),
    ("flat-view3-exp1", {"scenario": "experiment1", "obs_mode": "flat", "view_radius": 3}),
    ("allow-stay", {"allow_stay": True}),
    ("allow-stay-position", {"obs_mode": "position", "allow_stay": True}),
    ("team", {"reward_mode": "team"}),
    ("joint-visit", {"joint_payout": "visit"}),
    ("partial-every-visit", {"partial_once": False}),
    ("exit-requires-clear", {"scenario": "experiment3", "exit_requires_clear": True}),
    ("no-shaping", {"shaping": 0.0}),
    ("mask-in-obs", {"mask_in_obs": True}),
    ("mask-in-obs-position", {"obs_mode": "position", "mask_in_obs": True, "allow_stay": True}),
    (
        "exp3-8-seed3-grid-view1",
        {"scenario": scenarios.experiment3(n_targets=8, layout_seed=3), "obs_mode": "grid", "view_radius": 1},
    ),
    (
        "map-large-three-types",
        {"scenario": str(scenarios.MAPS_DIR / "large_three_types.toml"), "view_radius": 2},
    ),
    (
        "map-ordered-exit",
        {"scenario": scenarios.MAPS_DIR / "ordered_exit.toml", "obs_mode": "position_targets"},
    ),
    ("map-corridor", {"scenario": scenarios.MAPS_DIR / "corridor.toml", "obs_mode": "grid"}),
    (
        "map-collapsed-building",
        {"scenario": scenarios.MAPS_DIR / "collapsed_building.toml", "obs_mode": "grid"},
    ),
    (
        "map-collapsed-building-fixed-mask",
        {"scenario": scenarios.MAPS_DIR / "collapsed_building.toml", "roster": "fixed", "mask_in_obs": True},
    ),
    ("map-stretcher", {"scenario": scenarios.MAPS_DIR / "stretcher.toml", "obs_mode": "position_targets"}),
    (
        "ordered-rubble-timed",
        {
            "scenario": Scenario.from_ascii(
                "M.b.H\n..o..\nH...@\n",
                target_kinds={
                    "b": TargetKind(("M", "H"), order=("M", "H"), blocking=True),
                    "o": TargetKind(("H", "M"), order=("H", "M", "H"), within=4),
                },
                allow_stay=True,
            ),
            "obs_mode": "flat",
            "view_radius": 1,
        },
    ),
    ("map-aftershock", {"scenario": scenarios.MAPS_DIR / "aftershock.toml"}),
    ("map-aftershock-fixed", {"scenario": scenarios.MAPS_DIR / "aftershock.toml", "roster": "fixed"}),
    ("map-level-set", {"scenario": scenarios.MAPS_DIR / "level_set.toml", "obs_mode": "grid"}),
    ("map-flood", {"scenario": scenarios.MAPS_DIR / "flood.toml"}),
    (
        "map-flood-position-targets",
        {"scenario": scenarios.MAPS_DIR / "flood.toml", "obs_mode": "position_targets"},
    ),
    (
        "map-flood-fixed-grid-view",
        {
            "scenario": scenarios.MAPS_DIR / "flood.toml",
            "roster": "fixed",
            "obs_mode": "grid",
            "view_radius": 2,
        },
    ),
    ("map-flood-mask", {"scenario": scenarios.MAPS_DIR / "flood.toml", "mask_in_obs": True}),
    ("events-dynamic", {"scenario": DYNAMIC, "obs_mode": "position_targets"}),
    ("events-fixed", {"scenario": DYNAMIC, "roster": "fixed", "obs_mode": "grid", "view_radius": 1}),
    ("events-fixed-mask", {"scenario": DYNAMIC, "roster": "fixed", "mask_in_obs": True, "allow_stay": True}),
    ("level-set", {"scenario": LEVEL_SET, "obs_mode": "flat"}),
    (
        "custom-three-types",
        {
            "scenario": Scenario.from_ascii("M.H#..r\n.R..M..\nH..xR.@\n", allow_stay=True),
            "obs_mode": "position_targets",
            "reward_mode": "team",
            "joint_payout": "visit",
        },
    ),
]
IDS = [c[0] for c in CONFIGS]
KWARGS = [c[1] for c in CONFIGS]


@pytest.mark.parametrize("kwargs", KWARGS, ids=IDS)
def test_parallel_api(kwargs: dict[str, Any]) -> None:
    parallel_api_test(rescue_v0.parallel_env(**kwargs), num_cycles=300)


@pytest.mark.parametrize("kwargs", KWARGS, ids=IDS)
def test_aec_api(kwargs: dict[str, Any]) -> None:
    api_test(rescue_v0.env(**kwargs), num_cycles=300)


@pytest.mark.parametrize("kwargs", KWARGS, ids=IDS)
def test_max_cycles(kwargs: dict[str, Any]) -> None:
    joiners = kwargs.get("scenario") in (DYNAMIC, scenarios.MAPS_DIR / "aftershock.toml")
    if joiners and kwargs.get("roster", "dynamic") == "dynamic":
        pytest.skip("max_cycles_test takes a median over possible_agents, some of which never join")
    module = types.SimpleNamespace(
        parallel_env=partial(rescue_v0.parallel_env, **kwargs), env=partial(rescue_v0.env, **kwargs)
    )
    max_cycles_test(module)


def test_max_cycles_on_the_module() -> None:
    max_cycles_test(rescue_v0)


@pytest.mark.parametrize("kwargs", KWARGS, ids=IDS)
def test_state(kwargs: dict[str, Any]) -> None:
    state_test(rescue_v0.env(**kwargs), rescue_v0.parallel_env(**kwargs), num_cycles=50)


@pytest.mark.parametrize("kwargs", KWARGS, ids=IDS)
def test_seeding(kwargs: dict[str, Any]) -> None:
    parallel_seed_test(partial(rescue_v0.parallel_env, **kwargs))
    seed_test(partial(rescue_v0.env, **kwargs), num_cycles=50)


@pytest.mark.parametrize("kwargs", KWARGS, ids=IDS)
def test_spaces_cached_identical_and_dtypes(kwargs: dict[str, Any]) -> None:
    env = rescue_v0.parallel_env(**kwargs)
    first = env.possible_agents[0]
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(first)
        assert env.action_space(agent) is env.action_space(first)
    obs_space, act_space = env.observation_space(first), env.action_space(first)
    assert isinstance(act_space, gymnasium.spaces.Discrete)
    assert act_space.n == (5 if env.scenario.allow_stay else 4)
    assert env.state_space is env.state_space
    observations, infos = env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(60):
        assert env.observation_space(first) is obs_space
        for obs in observations.values():
            assert obs_space.contains(obs)
            if isinstance(obs_space, gymnasium.spaces.Dict):  # mask_in_obs
                for key, sub in obs_space.spaces.items():
                    assert np.asarray(obs[key]).dtype == sub.dtype, key
            else:
                assert np.asarray(obs).dtype == obs_space.dtype
            assert type(obs) is type(next(iter(observations.values())))
        state = env.state()
        assert state.dtype == env.state_space.dtype == np.float32
        assert env.state_space.contains(state)
        check_infos(env, infos)
        if not env.agents:
            break
        actions = {a: int(rng.integers(act_space.n)) for a in env.agents}
        observations, _, _, _, infos = env.step(actions)


def check_infos(env: RescueParallelEnv, infos: dict[str, dict[str, Any]]) -> None:
    n_actions = env.action_space(env.possible_agents[0]).n
    for info in infos.values():
        if env.mask_in_obs:
            assert set(info) == {"position", "event", "active", "layout", "discovered"}
        else:
            assert set(info) == {"position", "action_mask", "event", "active", "layout", "discovered"}
            assert isinstance(info["action_mask"], np.ndarray)
            assert info["action_mask"].dtype == np.int8
            assert info["action_mask"].shape == (n_actions,)
        assert type(info["active"]) is np.int8
        assert info["active"] in (0, 1)
        assert type(info["layout"]) is int
        assert isinstance(info["position"], np.ndarray)
        assert info["position"].dtype == np.int64
        assert info["position"].shape == (2,)
        assert isinstance(info["event"], Event)
        assert isinstance(info["event"], int)


def test_observation_space_shapes_on_the_paper_map() -> None:
    # 9 grid channels: obstacles, exit, self, H, M, h, m, x, visited; 5 targets
    expected = {
        ("flat", None): gymnasium.spaces.Box(0, 1, (900,), np.float32),
        ("grid", None): gymnasium.spaces.Box(0, 1, (9, 10, 10), np.float32),
        ("grid", 2): gymnasium.spaces.Box(0, 1, (9, 5, 5), np.float32),
        ("flat", 1): gymnasium.spaces.Box(0, 1, (81,), np.float32),
        ("position", None): gymnasium.spaces.Discrete(100),
        ("position_targets", None): gymnasium.spaces.Discrete(100 * 2**5),
    }
    for (mode, radius), space in expected.items():
        env = rescue_v0.parallel_env(obs_mode=mode, view_radius=radius)
        assert env.observation_space("H_0") == space
    env = rescue_v0.parallel_env()
    assert env.state_space == gymnasium.spaces.Box(0, 1, (7, 10, 10), np.float32)
    assert env.action_space("M_0") == gymnasium.spaces.Discrete(4)


NON_SQUARE = """
M.H#..
.R..M.
H.x.R@
"""


def test_agent_ids_in_reading_order_with_three_types() -> None:
    env = rescue_v0.parallel_env(Scenario.from_ascii(NON_SQUARE))
    assert env.possible_agents == ["M_0", "H_0", "R_0", "M_1", "H_1", "R_1"]
    _, infos = env.reset()
    assert env.agents == env.possible_agents
    assert env.agents is not env.possible_agents
    positions = {a: tuple(infos[a]["position"].tolist()) for a in env.agents}
    assert positions == {
        "M_0": (0, 0),
        "H_0": (0, 2),
        "R_0": (1, 1),
        "M_1": (1, 4),
        "H_1": (2, 0),
        "R_1": (2, 4),
    }


def test_grid_observation_channels_on_a_non_square_map() -> None:
    run = Runner(NON_SQUARE, obs_mode="grid")
    obs = run.obs["R_0"]
    assert obs.shape == (3 + 3 + 1 + 1, 3, 6)  # obstacles, exit, self, M H R, x, visited
    assert np.argwhere(obs[0]).tolist() == [[0, 3]]
    assert np.argwhere(obs[1]).tolist() == [[2, 5]]
    assert np.argwhere(obs[2]).tolist() == [[1, 1]]  # self
    assert np.argwhere(obs[3]).tolist() == [[0, 0], [1, 4]]  # M
    assert np.argwhere(obs[4]).tolist() == [[0, 2], [2, 0]]  # H
    assert np.argwhere(obs[5]).tolist() == [[2, 4]]  # the other R only
    assert np.argwhere(obs[6]).tolist() == [[2, 2]]  # x
    assert not obs[7].any()
    # R_0 steps onto x (a counted visit): the x stays and is marked visited for R_0 only
    s = run.step(M_0=UP, H_0=UP, R_0=DOWN, M_1=UP, H_1=UP, R_1=UP)
    assert s.event("R_0") is Event.MOVE
    s = run.step(M_0=UP, H_0=UP, R_0=RIGHT, M_1=UP, H_1=DOWN, R_1=DOWN)
    assert s.pos("R_0") == (2, 2)
    assert s.event("R_0") is Event.VISIT
    assert np.argwhere(s.obs["R_0"][7]).tolist() == [[2, 2]]
    assert not s.obs["M_0"][7].any()
    assert np.array_equal(
        run.env.state()[2:], np.stack([s.obs["M_0"][2] + s.obs["M_0"][3], *s.obs["M_0"][4:7]])
    )


def test_flat_is_the_grid_flattened() -> None:
    grid = Runner(NON_SQUARE, obs_mode="grid")
    flat = Runner(NON_SQUARE, obs_mode="flat")
    for agent in grid.env.agents:
        assert np.array_equal(flat.obs[agent], grid.obs[agent].ravel())


def test_egocentric_view_pads_outside_with_obstacles() -> None:
    run = Runner(NON_SQUARE, obs_mode="grid", view_radius=1)
    obs = run.obs["M_0"]  # at (0, 0): the row above and the column left are outside
    assert obs.shape == (8, 3, 3)
    assert obs[0].tolist() == [[1, 1, 1], [1, 0, 0], [1, 0, 0]]
    assert obs[2].tolist() == [[0, 0, 0], [0, 1, 0], [0, 0, 0]]
    assert obs[5].tolist() == [[0, 0, 0], [0, 0, 0], [0, 0, 1]]  # R_0 at (1, 1)
    obs = run.obs["R_1"]  # at (2, 4): exit to the right, bottom row outside
    assert obs[1].tolist() == [[0, 0, 0], [0, 0, 1], [0, 0, 0]]
    assert obs[0].tolist() == [[0, 0, 0], [0, 0, 0], [1, 1, 1]]


def test_position_observations() -> None:
    text = "Hh..\n.x.@\nM..."
    run = Runner(text, obs_mode="position_targets")
    # row * 4 + col; targets in reading order: h (0, 1) is bit 0, x (1, 1) bit 1
    assert run.obs == {"H_0": 0 + 12 * 0b11, "M_0": 8 + 12 * 0b11}
    s = run.step(H_0=RIGHT, M_0=RIGHT)
    assert s.event("H_0") is Event.CLEAR
    assert s.obs == {"H_0": 1 + 12 * 0b10, "M_0": 9 + 12 * 0b10}
    assert all(isinstance(o, np.int64) for o in s.obs.values())
    run = Runner(text, obs_mode="position")
    assert run.obs == {"H_0": 0, "M_0": 8}
    assert run.step(H_0=DOWN, M_0=RIGHT).obs == {"H_0": 4, "M_0": 9}


def test_state_channels() -> None:
    run = Runner(NON_SQUARE, obs_mode="position")
    state = run.env.state()
    assert state.shape == (2 + 3 + 1, 3, 6)  # obstacles, exit, M H R, x
    assert np.argwhere(state[2]).tolist() == [[0, 0], [1, 4]]
    assert np.argwhere(state[4]).tolist() == [[1, 1], [2, 4]]
    assert np.argwhere(state[5]).tolist() == [[2, 2]]


def test_agents_that_left_disappear_from_state_and_observations() -> None:
    run = Runner(".H@\nM..", obs_mode="grid")
    run.step(H_0=RIGHT, M_0=RIGHT)
    assert run.env.agents == ["M_0"]
    state = run.env.state()
    assert not state[2].any()  # no H on the grid
    assert not run.obs["M_0"][3].any()


# ---------------------------------------------------------------------- construction


def test_metadata_exactly_as_spec() -> None:
    spec = {
        "name": "rescue_v0",
        "render_modes": ["human", "rgb_array", "ansi"],
        "render_fps": 10,
        "is_parallelizable": True,
    }
    assert rescue_v0.parallel_env().metadata == spec
    assert rescue_v0.env().metadata == spec
    assert rescue_v0.raw_env().metadata == spec


def test_env_raw_env_and_parallel_env_types() -> None:
    assert isinstance(rescue_v0.parallel_env(), pettingzoo.ParallelEnv)
    aec = rescue_v0.env()
    assert isinstance(aec, pettingzoo.AECEnv)
    assert isinstance(aec, wrappers.OrderEnforcingWrapper)
    raw = rescue_v0.raw_env()
    assert isinstance(raw, parallel_to_aec_wrapper)
    assert isinstance(aec.unwrapped, RescueParallelEnv)


def test_defaults() -> None:
    env = rescue_v0.parallel_env()
    assert env.scenario == scenarios.experiment2()
    assert (env.obs_mode, env.view_radius, env.render_mode) == ("flat", None, None)
    assert env.max_cycles == 200


def test_keyword_overrides() -> None:
    env = rescue_v0.parallel_env("experiment3", max_cycles=100, shaping=0.5, layout_seed=3, allow_stay=True)
    assert env.scenario == scenarios.experiment3(layout_seed=3).replace(
        max_cycles=100, shaping=0.5, allow_stay=True
    )
    assert env.action_space("H_0").n == 5
    aec = rescue_v0.env("experiment1", obs_mode="position", reward_mode="team")
    assert aec.unwrapped.scenario.reward_mode == "team"
    assert aec.unwrapped.obs_mode == "position"


def test_overrides_apply_to_a_scenario_object_and_a_toml_path(tmp_path: Any) -> None:
    scn = Scenario.from_ascii(NON_SQUARE)
    assert rescue_v0.parallel_env(scn, max_cycles=7).scenario == scn.replace(max_cycles=7)
    path = tmp_path / "map.toml"
    path.write_text(scn.to_toml(), encoding="utf-8")
    assert rescue_v0.parallel_env(str(path), max_cycles=7).scenario == scn.replace(max_cycles=7)
    assert rescue_v0.parallel_env(path).scenario == scn


def test_unknown_keyword_is_a_type_error_naming_it() -> None:
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\): colour, n_agents"):
        rescue_v0.parallel_env(colour="red", n_agents=3)
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\): colour"):
        rescue_v0.env(colour="red")


needs_registry = pytest.mark.skipif(not hasattr(pettingzoo, "make"), reason="pettingzoo has no registry")


@needs_registry
def test_registry_parallel() -> None:
    env = pettingzoo.make(
        "parallel", "hadq/rescue-v0", scenario="experiment1", obs_mode="position", max_cycles=9
    )
    assert isinstance(env, RescueParallelEnv)
    assert env.scenario == scenarios.experiment1(max_cycles=9)
    assert env.obs_mode == "position"
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\): colour"):
        pettingzoo.make("parallel", "hadq/rescue-v0", colour="red")


@needs_registry
def test_registry_aec() -> None:
    env = pettingzoo.make("aec", "hadq/rescue-v0", scenario="experiment3", shaping=0.0)
    assert isinstance(env, pettingzoo.AECEnv)
    assert env.unwrapped.scenario == scenarios.experiment3(shaping=0.0)
    api_test(env, num_cycles=50)


@needs_registry
def test_registering_again_is_harmless() -> None:
    import importlib

    import hadq_env

    importlib.reload(hadq_env)
    assert "hadq/rescue-v0" in pettingzoo.parallel_registry
    assert "hadq/rescue-v0" in pettingzoo.aec_registry


# ---------------------------------------------------------------------- determinism and pickling


def play(env: RescueParallelEnv, seed: int, steps: int) -> list[Any]:
    """A trace of ``steps`` steps with seeded random actions, resetting with new seeds."""
    rng = np.random.default_rng(seed)
    trace: list[Any] = []
    episode = 0
    obs, infos = env.reset(seed=seed)
    trace.append(("reset", obs, infos))
    for _ in range(steps):
        if not env.agents:
            episode += 1
            obs, infos = env.reset(seed=seed + episode)
            trace.append(("reset", obs, infos, env.state()))
            continue
        masks = {a: obs[a]["action_mask"] if env.mask_in_obs else infos[a]["action_mask"] for a in env.agents}
        actions = {a: int(env.action_space(a).sample(mask=masks[a])) for a in env.agents}
        if rng.random() < 0.3:
            actions = {a: int(rng.integers(env.action_space(a).n)) for a in env.agents}
        result = env.step(actions)
        obs, infos = result[0], result[4]
        trace.append((actions, *result, env.state()))
    trace.append(("episodes", episode))
    return trace


def same(a: Any, b: Any) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.asarray(a).dtype == np.asarray(b).dtype and np.array_equal(a, b)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scenario": scenarios.experiment3(n_targets=6, layout_seed=1), "obs_mode": "grid", "max_cycles": 40},
        {"scenario": "experiment2", "obs_mode": "position_targets", "allow_stay": True, "max_cycles": 25},
    ],
    ids=["exp3-grid", "exp2-position-targets-stay"],
)
def test_determinism_over_many_steps_and_resets(kwargs: dict[str, Any]) -> None:
    a = play(rescue_v0.parallel_env(**kwargs), seed=11, steps=600)
    b = play(rescue_v0.parallel_env(**kwargs), seed=11, steps=600)
    assert len(a) == len(b) >= 600
    assert a[-1][1] >= 10  # several resets
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        assert same(x, y), f"traces differ at entry {i}"
    c = play(rescue_v0.parallel_env(**kwargs), seed=12, steps=600)
    assert not same(a, c)  # the seed matters: the comparison can fail


def test_reset_restores_the_first_state() -> None:
    env = rescue_v0.parallel_env(obs_mode="position_targets")
    obs0, infos0 = env.reset(seed=0)
    state0 = env.state()
    for _ in range(30):
        if not env.agents:
            break
        env.step({a: env.action_space(a).sample() for a in env.agents})
    obs1, infos1 = env.reset(seed=5)
    assert same(obs0, obs1)
    assert same(infos0, infos1)
    assert np.array_equal(state0, env.state())


@pytest.mark.parametrize("kwargs", KWARGS, ids=IDS)
def test_ezpickle_round_trip(kwargs: dict[str, Any]) -> None:
    env = rescue_v0.parallel_env(**kwargs)
    back = pickle.loads(pickle.dumps(env))
    assert type(back) is RescueParallelEnv
    assert back.scenario == env.scenario
    assert back.metadata == env.metadata
    assert back.possible_agents == env.possible_agents
    assert back.observation_space(env.possible_agents[0]) == env.observation_space(env.possible_agents[0])
    assert same(play(env, seed=3, steps=60), play(back, seed=3, steps=60))
    aec = rescue_v0.env(**kwargs)
    aec_back = pickle.loads(pickle.dumps(aec))
    assert aec_back.unwrapped.scenario == env.scenario


def test_max_cycles_set_on_the_env_survives_pickle_and_copy() -> None:
    import copy

    env = rescue_v0.parallel_env(scenarios.experiment3(n_targets=4, layout_seed=2), obs_mode="position")
    env.max_cycles = 7
    assert env.scenario.max_cycles == 7
    for back in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert back.max_cycles == 7
        assert back.scenario == env.scenario
    env.reset()
    for _ in range(6):
        _, _, _, truncated, _ = env.step(dict.fromkeys(env.agents, 0))
        assert set(truncated.values()) == {False}
    _, _, _, truncated, _ = env.step(dict.fromkeys(env.agents, 0))
    assert truncated == {"H_0": True, "M_0": True}


def test_numpy_numbers_from_a_sweep_are_accepted() -> None:
    env = rescue_v0.parallel_env(
        scenarios.experiment3(n_targets=np.int64(4), layout_seed=np.int64(2)),
        obs_mode="grid",
        view_radius=np.int32(2),
        max_cycles=np.int64(50),
        shaping=np.float32(0.5),
        allow_stay=np.bool_(True),
    )
    scn = env.scenario
    assert scn == scenarios.experiment3(
        n_targets=4, layout_seed=2, max_cycles=50, shaping=0.5, allow_stay=True
    )
    assert type(scn.max_cycles) is int
    assert type(scn.allow_stay) is bool
    assert env.observation_space("H_0").shape == (9, 5, 5)
    assert Scenario.from_toml(scn.to_toml()) == scn
