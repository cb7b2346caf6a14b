"""Scenarios (docs/scenarios.md): text-map derivation rules, the paper presets exactly, random
target placement, TOML round trips and partial files, replace, and pickling."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hadq_env import Rewards, Scenario, TargetKind, rescue_v0, scenarios
from tests.helpers import RIGHT, random_map

PAPER_MAP_TEXT = """\
H.........
M...#.....
....#..h..
.m..#.....
....###...
.........x
..#....#..
.h#..m.#..
..#....#..
.........@
"""

THREE_TYPES = """
H.#.r..
.m.#..M
R..h.x@
"""

# ---------------------------------------------------------------------- text maps


def test_from_ascii_parses_the_map_in_reading_order() -> None:
    scn = Scenario.from_ascii(THREE_TYPES)
    p = scn.parsed
    assert (p.rows, p.cols) == (3, 7)
    assert scn.layout == ("H.#.r..", ".m.#..M", "R..h.x@")
    assert p.exit == (2, 6)
    assert p.agent_starts == ((0, 0), (1, 6), (2, 0))
    assert p.agent_types == ("H", "M", "R")
    assert p.types == ("H", "M", "R")
    assert p.targets == ((0, 4), (1, 1), (2, 3), (2, 5))
    assert p.target_kinds == ("r", "m", "h", "x")
    assert scn.kinds == ("h", "m", "r", "x")
    assert scn.agent_ids == ("H_0", "M_0", "R_0")
    assert p.obstacles.tolist() == [
        [False, False, True, False, False, False, False],
        [False, False, False, True, False, False, False],
        [False] * 7,
    ]


def test_blank_lines_and_common_indentation_are_ignored() -> None:
    a = Scenario.from_ascii("\n\n    H..\n    ..@\n\n")
    b = Scenario.from_ascii("H..\n..@")
    assert a == b
    assert a.layout == ("H..", "..@")


def test_heterogeneous_derivation() -> None:
    scn = Scenario.from_ascii(THREE_TYPES, own_reward=11, partial_reward=3, joint_reward=8)
    assert scn.target_kinds == {
        "h": TargetKind(("H",)),
        "m": TargetKind(("M",)),
        "r": TargetKind(("R",)),
        "x": TargetKind(("H", "M", "R"), needs=2),
    }
    assert scn.rewards.find == {
        "H": {"r": 3.0, "m": 3.0, "h": 11.0, "x": 8.0},
        "M": {"r": 3.0, "m": 11.0, "h": 3.0, "x": 8.0},
        "R": {"r": 11.0, "m": 3.0, "h": 3.0, "x": 8.0},
    }
    assert scn.rewards == Rewards(step=-1, bump=-50, collision=-10, exit=100, find=scn.rewards.find)


def test_default_derivation_rewards() -> None:
    scn = Scenario.from_ascii("HMhmx@")
    assert scn.rewards.find == {"H": {"h": 10.0, "m": 5.0, "x": 10.0}, "M": {"h": 5.0, "m": 10.0, "x": 10.0}}


def test_homogeneous_derivation() -> None:
    scn = Scenario.from_ascii(THREE_TYPES, rule="homogeneous", homogeneous_reward=6, joint_reward=9)
    every = ("H", "M", "R")
    assert scn.target_kinds == {
        "h": TargetKind(every),
        "m": TargetKind(every),
        "r": TargetKind(every),
        "x": TargetKind(every, needs=2),
    }
    assert scn.rewards.find == {t: {"r": 6.0, "m": 6.0, "h": 6.0, "x": 9.0} for t in every}


def test_a_kind_whose_type_is_absent_is_joint() -> None:
    scn = Scenario.from_ascii("HMr@")
    assert scn.target_kinds == {"r": TargetKind(("H", "M"), needs=2)}


def test_given_kinds_and_rewards_are_kept_the_rest_derived() -> None:
    scn = Scenario.from_ascii(
        "HMhm@",
        target_kinds={"h": TargetKind(("H", "M"))},
        rewards={"exit": 50, "find": {"M": {"m": 2}}},
    )
    assert scn.target_kinds == {"h": TargetKind(("H", "M")), "m": TargetKind(("M",))}
    assert scn.rewards.exit == 50.0
    assert scn.rewards.step == -1.0
    assert scn.rewards.find == {"H": {"h": 10.0, "m": 5.0}, "M": {"h": 10.0, "m": 2.0}}


def test_target_behind_a_closed_exit_is_reachable() -> None:
    scn = Scenario.from_ascii("H@h", exit_requires_clear=True)
    assert scn.parsed.targets == ((0, 2),)
    run_env = rescue_v0.parallel_env(scn, obs_mode="position")
    run_env.reset()
    _, rewards, term, *_ = run_env.step({"H_0": RIGHT})
    assert term == {"H_0": False}
    _, rewards, *_ = run_env.step({"H_0": RIGHT})
    assert rewards == {"H_0": 10.0 - 1.0}  # cleared h, one cell further from the exit


def test_scenario_defaults() -> None:
    scn = Scenario.from_ascii("H.@")
    assert (scn.shaping, scn.layout_seed, scn.max_cycles, scn.allow_stay) == (1.0, 0, 200, False)
    assert (scn.joint_payout, scn.partial_once, scn.exit_requires_clear) == ("clear", True, False)
    assert (scn.reward_mode, scn.name, dict(scn.random_targets)) == ("individual", "custom", {})


def test_scenario_is_frozen() -> None:
    scn = Scenario.from_ascii("H.@")
    with pytest.raises(AttributeError):
        scn.max_cycles = 3  # type: ignore[misc]


# ---------------------------------------------------------------------- presets


def test_paper_map_is_the_spec_map() -> None:
    assert scenarios.PAPER_MAP == PAPER_MAP_TEXT
    for scn in (scenarios.experiment1(), scenarios.experiment2()):
        assert "\n".join(scn.layout) + "\n" == PAPER_MAP_TEXT
        assert scn.parsed.agent_starts == ((0, 0), (1, 0))
        assert scn.parsed.exit == (9, 9)


def test_experiment1_is_homogeneous() -> None:
    scn = scenarios.experiment1()
    assert scn.name == "experiment1"
    assert scn.target_kinds == {
        "h": TargetKind(("H", "M")),
        "m": TargetKind(("H", "M")),
        "x": TargetKind(("H", "M"), needs=2),
    }
    assert scn.rewards.find == {"H": {"h": 7.0, "m": 7.0, "x": 10.0}, "M": {"h": 7.0, "m": 7.0, "x": 10.0}}
    assert scn.rewards == Rewards(-1, -50, -10, 100, scn.rewards.find)
    assert scn.parsed.targets == ((2, 7), (3, 1), (5, 9), (7, 1), (7, 5))
    assert scn.parsed.target_kinds == ("h", "m", "x", "h", "m")
    assert (scn.shaping, scn.max_cycles, dict(scn.random_targets)) == (1.0, 200, {})


def test_experiment2_is_heterogeneous_table_1() -> None:
    scn = scenarios.experiment2()
    assert scn.name == "experiment2"
    assert scn.target_kinds == {
        "h": TargetKind(("H",)),
        "m": TargetKind(("M",)),
        "x": TargetKind(("H", "M"), needs=2),
    }
    assert scn.rewards.find == {"H": {"h": 10.0, "m": 4.0, "x": 10.0}, "M": {"h": 4.0, "m": 10.0, "x": 10.0}}
    assert scn.rewards == Rewards(-1, -50, -10, 100, scn.rewards.find)
    assert scn.parsed.targets == ((2, 7), (3, 1), (5, 9), (7, 1), (7, 5))


@pytest.mark.parametrize("n", range(2, 9))
def test_experiment3_gradient(n: int) -> None:
    scn = scenarios.experiment3(n_targets=n, layout_seed=5)
    p = scn.parsed
    fixed = "".join(scn.layout)
    assert "h" not in fixed
    assert "m" not in fixed
    assert scn.layout == tuple(row.replace("h", ".").replace("m", ".") for row in PAPER_MAP_TEXT.splitlines())
    assert dict(scn.random_targets) == {"h": math.ceil(n / 2), "m": n // 2}
    assert p.target_kinds.count("h") == math.ceil(n / 2)
    assert p.target_kinds.count("m") == n // 2
    assert p.target_kinds.count("x") == 1
    assert (5, 9) in p.targets
    assert scn.layout_seed == 5
    assert scn.name == f"experiment3-{n}"
    assert scn.target_kinds == scenarios.experiment2().target_kinds
    assert scn.rewards == scenarios.experiment2().rewards


def test_presets_by_name() -> None:
    assert scenarios.get("experiment1") == scenarios.experiment1()
    assert scenarios.get("experiment3") == scenarios.experiment3()
    for name in ("experiment1", "experiment2", "experiment3"):
        assert rescue_v0.parallel_env(name).scenario == scenarios.get(name)
    assert rescue_v0.parallel_env().scenario == scenarios.experiment2()


def test_preset_fields_can_be_overridden() -> None:
    scn = scenarios.experiment2(max_cycles=50, shaping=0.0)
    assert (scn.max_cycles, scn.shaping, scn.name) == (50, 0.0, "experiment2")
    env = rescue_v0.parallel_env("experiment3", layout_seed=4)
    assert env.scenario == scenarios.experiment3(layout_seed=4)


# ---------------------------------------------------------------------- random targets


def test_random_targets_reproducible_with_layout_seed() -> None:
    a = scenarios.experiment3(n_targets=6, layout_seed=3)
    b = scenarios.experiment3(n_targets=6, layout_seed=3)
    assert a.parsed.targets == b.parsed.targets
    assert a.parsed.target_kinds == b.parsed.target_kinds
    assert a.ascii() == b.ascii()


def test_random_targets_differ_across_seeds() -> None:
    layouts = {scenarios.experiment3(n_targets=6, layout_seed=s).parsed.targets for s in range(8)}
    assert len(layouts) == 8


def test_random_targets_on_free_reachable_cells_only() -> None:
    text = """
        H....#..
        .##..#..
        .#@M.###
        """
    blocked = {(0, 6), (0, 7), (1, 6), (1, 7)}
    for seed in range(20):
        scn = Scenario.from_ascii(text, random_targets={"h": 4, "x": 1}, layout_seed=seed, rule="homogeneous")
        p = scn.parsed
        assert len(p.targets) == 5 == len(set(p.targets))
        for r, c in p.targets:
            assert text.split()[r][c] == "."
            assert (r, c) not in blocked
        assert list(p.targets) == sorted(p.targets)


def test_random_targets_are_the_same_every_episode() -> None:
    env = rescue_v0.parallel_env(scenarios.experiment3(n_targets=8, layout_seed=2))
    env.reset(seed=1)
    first = env.state().copy()
    env.step({"H_0": 1, "M_0": 3})
    env.reset(seed=2)
    assert np.array_equal(env.state(), first)


def test_random_targets_drawn_in_ascii() -> None:
    scn = Scenario.from_ascii("H...@", random_targets={"h": 3})
    assert scn.ascii() == "Hhhh@"
    assert scn.layout == ("H...@",)


# ---------------------------------------------------------------------- TOML


def custom_scenarios() -> list[Scenario]:
    return [
        Scenario.from_ascii(THREE_TYPES, name="three types", max_cycles=77, allow_stay=True),
        Scenario.from_ascii(
            THREE_TYPES,
            rule="homogeneous",
            shaping=0.1,
            joint_payout="visit",
            partial_once=False,
            exit_requires_clear=True,
            reward_mode="team",
            rewards=Rewards(step=-0.5, bump=-3, collision=-2.25, exit=7),
        ),
        Scenario.from_ascii(
            "H..#..\n..M..@",
            target_kinds={"z": TargetKind(("H", "M"), needs=2), "h": TargetKind(("H",))},
            random_targets={"z": 1, "h": 2},
            layout_seed=9,
        ),
        Scenario.from_ascii("H.@", target_kinds={"q": TargetKind(("H",))}, random_targets={"q": 0}),
    ]


PRESETS = [
    scenarios.experiment1(),
    scenarios.experiment2(),
    *(scenarios.experiment3(n_targets=n, layout_seed=n) for n in (0, 1, 2, 5, 8)),
]


@pytest.mark.parametrize("scn", PRESETS + custom_scenarios(), ids=lambda s: s.name)
def test_toml_round_trip(scn: Scenario, tmp_path: Path) -> None:
    text = scn.to_toml()
    assert Scenario.from_toml(text) == scn
    path = tmp_path / "scenario.toml"
    path.write_text(text, encoding="utf-8")
    back = Scenario.from_toml(path)
    assert back == scn
    assert back.parsed.targets == scn.parsed.targets
    assert Scenario.from_toml(str(path)) == scn
    assert rescue_v0.parallel_env(str(path)).scenario == scn
    assert back.to_toml() == text


def test_direct_scenarios_need_a_reward_for_every_type_and_kind() -> None:
    # Otherwise the TOML file would derive the missing reward and the round trip would not hold.
    with pytest.raises(ValueError, match=r"rewards.find.H.q: no reward given for agent type 'H' on kind 'q'"):
        Scenario(layout="H.@", target_kinds={"q": TargetKind(("H",))}, rewards=Rewards())


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    options=st.fixed_dictionaries(
        {
            "shaping": st.sampled_from([0.0, 0.3, 1.0]),
            "max_cycles": st.integers(1, 500),
            "allow_stay": st.booleans(),
            "joint_payout": st.sampled_from(["clear", "visit"]),
            "partial_once": st.booleans(),
            "exit_requires_clear": st.booleans(),
            "reward_mode": st.sampled_from(["individual", "team"]),
            "rule": st.sampled_from(["heterogeneous", "homogeneous"]),
            "layout_seed": st.integers(0, 1000),
        }
    ),
)
def test_toml_round_trip_random_scenarios(seed: int, options: dict) -> None:  # type: ignore[type-arg]
    scn = Scenario.from_ascii(random_map(np.random.default_rng(seed)), **options)
    assert Scenario.from_toml(scn.to_toml()) == scn


def test_toml_with_only_a_layout_derives_everything(tmp_path: Path) -> None:
    path = tmp_path / "mini.toml"
    path.write_text('layout = """\nHMhmx\n....@\n"""\n', encoding="utf-8")
    assert Scenario.from_toml(path) == Scenario.from_ascii("HMhmx\n....@")


def test_toml_layout_as_a_list_of_rows() -> None:
    assert Scenario.from_toml('layout = ["HMh", "..@"]\n') == Scenario.from_ascii("HMh\n..@")


def test_partial_toml_derives_missing_kinds_and_rewards() -> None:
    text = """
name = "partial"
layout = '''
HMhmx
....@
'''
rule = "heterogeneous"
partial_reward = 2
max_cycles = 40

[targets.x]
clear_by = ["H", "M"]
needs = 1

[rewards]
bump = -5

[rewards.find.M]
m = 20
"""
    scn = Scenario.from_toml(text)
    assert scn.name == "partial"
    assert scn.max_cycles == 40
    assert scn.target_kinds == {
        "h": TargetKind(("H",)),
        "m": TargetKind(("M",)),
        "x": TargetKind(("H", "M"), needs=1),
    }
    assert scn.rewards == Rewards(
        step=-1,
        bump=-5,
        collision=-10,
        exit=100,
        find={"H": {"h": 10, "m": 2, "x": 10}, "M": {"h": 2, "m": 20, "x": 10}},
    )


def test_partial_toml_homogeneous_rule() -> None:
    scn = Scenario.from_toml('layout = "HMhm@"\nrule = "homogeneous"\nhomogeneous_reward = 3\n')
    assert scn == Scenario.from_ascii("HMhm@", rule="homogeneous", homogeneous_reward=3)
    assert scn.rewards.find == {"H": {"h": 3.0, "m": 3.0}, "M": {"h": 3.0, "m": 3.0}}


def test_partial_toml_with_random_targets() -> None:
    scn = Scenario.from_toml('layout = "H.....@"\nlayout_seed = 4\n[random_targets]\nh = 2\n')
    assert scn == Scenario.from_ascii("H.....@", random_targets={"h": 2}, layout_seed=4)
    assert scn.parsed.target_kinds == ("h", "h")


# ---------------------------------------------------------------------- replace and pickle


def test_replace() -> None:
    base = scenarios.experiment3(n_targets=4, layout_seed=0)
    changed = base.replace(max_cycles=9, layout_seed=1)
    assert (changed.max_cycles, changed.layout_seed) == (9, 1)
    assert (base.max_cycles, base.layout_seed) == (200, 0)
    assert changed.parsed.targets == scenarios.experiment3(n_targets=4, layout_seed=1).parsed.targets
    assert changed.replace(max_cycles=200, layout_seed=0) == base
    assert base.replace() == base


@pytest.mark.parametrize("scn", [*PRESETS[:3], *custom_scenarios()], ids=lambda s: s.name)
def test_scenario_pickle_round_trip(scn: Scenario) -> None:
    back = pickle.loads(pickle.dumps(scn))
    assert back == scn
    assert back.parsed.targets == scn.parsed.targets


def test_env_pickle_round_trip() -> None:
    scn = scenarios.experiment3(n_targets=5, layout_seed=7)
    env = rescue_v0.parallel_env(scn, obs_mode="grid", view_radius=2, max_cycles=30)
    env.reset(seed=0)
    env.step({"H_0": 1, "M_0": 3})
    back = pickle.loads(pickle.dumps(env))
    assert back.scenario == env.scenario
    assert back.scenario.max_cycles == 30
    assert (back.obs_mode, back.view_radius) == ("grid", 2)
    assert back.observation_space("H_0") == env.observation_space("H_0")
    obs_a, _ = env.reset(seed=3)
    obs_b, _ = back.reset(seed=3)
    assert all(np.array_equal(obs_a[a], obs_b[a]) for a in obs_a)
    for _ in range(40):
        if not env.agents:
            break
        actions = {a: env.action_space(a).sample() for a in env.agents}
        a = env.step(actions)
        b = back.step(actions)
        assert a[1:4] == b[1:4]
        for agent in a[0]:
            assert np.array_equal(a[0][agent], b[0][agent])


def test_from_toml_path_with_equals_signs(tmp_path: Path) -> None:
    # sweep tools (Ray Tune, Hydra) name run directories like "seed=3"
    folder = tmp_path / "lr=0.1,seed=3"
    folder.mkdir()
    scn = scenarios.experiment3(n_targets=3, layout_seed=3)
    for name in ("scenario.toml", "scenario"):
        path = folder / name
        path.write_text(scn.to_toml(), encoding="utf-8")
        assert Scenario.from_toml(str(path)) == scn
    assert Scenario.from_toml('layout = "H.@"') == Scenario.from_ascii("H.@")


def test_from_ascii_derives_the_kinds_that_spawn_events_bring() -> None:
    from hadq_env import WorldEvent

    # m is M's own kind; q is not on the map, so it is declared (its rewards are derived).
    scn = Scenario.from_ascii(
        "H..\nM.@",
        events=[WorldEvent("spawn", at=1, target="m"), {"kind": "spawn", "at": 2, "target": "q"}],
        target_kinds={"q": TargetKind(("H", "M"), needs=2)},
    )
    assert scn.target_kinds == {"m": TargetKind(("M",)), "q": TargetKind(("H", "M"), needs=2)}
    assert scn.rewards.find == {"H": {"m": 5.0, "q": 10.0}, "M": {"m": 10.0, "q": 10.0}}
    assert Scenario.from_toml(scn.to_toml()) == scn
    # A kind among the random targets is known too.
    scn = Scenario.from_ascii(
        "H..\nM.@", random_targets={"x": 1}, events=[WorldEvent("spawn", at=1, target="x")]
    )
    assert scn.target_kinds == {"x": TargetKind(("H", "M"), needs=2)}


# ---------------------------------------------------------------------- scenarios by name


def shipped(name: str) -> Scenario:
    return Scenario.from_toml(scenarios.MAPS_DIR / f"{name}.toml")


@pytest.mark.parametrize("given", ["aftershock", "aftershock.toml"])
def test_a_shipped_map_by_name_on_every_env_front(given: str) -> None:
    from baselines.deep_rl import rllib_ppo, sb3_ppo, torchrl_ippo
    from baselines.deep_rl.env import make_env
    from hadq_env.vector import RescueVectorEnv

    expected = shipped("aftershock")
    assert scenarios.resolve(given, {}) == expected
    assert rescue_v0.parallel_env(given).scenario == expected
    assert rescue_v0.env(given).unwrapped.scenario == expected
    assert RescueVectorEnv(given, num_envs=2).scenario == expected
    assert RescueVectorEnv([given, given], num_envs=2).scenarios[0] == expected
    for script in (sb3_ppo, rllib_ppo, torchrl_ippo):  # --scenario of the deep-RL scripts
        assert make_env(script.parse_args(["--scenario", given])).scenario == expected
    assert scenarios.resolve(given, {"max_cycles": 9}) == expected.replace(max_cycles=9)


def test_every_shipped_map_loads_by_name() -> None:
    names = scenarios.shipped_maps()
    assert names == tuple(sorted(p.stem for p in scenarios.MAPS_DIR.glob("*.toml")))
    assert "aftershock" in names
    for name in names:
        assert scenarios.resolve(name, {}) == shipped(name)


def test_an_existing_toml_file_wins_over_a_shipped_map_and_a_preset_over_a_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    mine = Scenario.from_ascii("H.@", name="mine")
    for file in ("aftershock.toml", "experiment2.toml", "corridor"):
        (tmp_path / file).write_text(mine.to_toml(), encoding="utf-8")
    assert rescue_v0.parallel_env("aftershock.toml").scenario.name == "mine"  # the file here
    assert rescue_v0.parallel_env("./aftershock.toml").scenario.name == "mine"
    assert rescue_v0.parallel_env("aftershock").scenario == shipped("aftershock")  # no .toml: a name
    assert rescue_v0.parallel_env("experiment2").scenario == scenarios.experiment2()
    assert rescue_v0.parallel_env("experiment2.toml").scenario.name == "mine"
    assert rescue_v0.parallel_env("corridor").scenario == shipped("corridor")  # not a .toml file
    assert rescue_v0.parallel_env(Path("aftershock.toml")).scenario.name == "mine"
