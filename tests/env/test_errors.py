"""Bad input (docs/rules.md, errors): every bad input is a ValueError (TypeError for an unknown keyword) whose
message names the problem and where; nothing crashes with a bare KeyError/IndexError."""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gymnasium.error import DependencyNotInstalled

from hadq_env import Rewards, Scenario, TargetKind, WorldEvent, integrations, rescue_v0, scenarios
from hadq_env.env import ROSTERS
from hadq_env.scenario import IdleAgentTypeWarning, idle_agent_types

# ---------------------------------------------------------------------- maps


def test_ragged_rows() -> None:
    with pytest.raises(ValueError, match=r"map row 1: ragged rows, length 4 but row 0 has length 3"):
        Scenario.from_ascii("H..\n..@.")


def test_unknown_map_character() -> None:
    with pytest.raises(ValueError, match=r"map row 1, column 2: unknown map character '\?'"):
        Scenario.from_ascii("H...\n..?@")


def test_space_inside_a_row_is_an_unknown_character() -> None:
    with pytest.raises(ValueError, match=r"map row 0, column 1: unknown map character ' '"):
        Scenario.from_ascii("H .@")


def test_empty_map() -> None:
    with pytest.raises(ValueError, match=r"map: the map is empty"):
        Scenario.from_ascii("\n   \n")


def test_no_exit() -> None:
    with pytest.raises(ValueError, match=r"map: no exit \('@'\)"):
        Scenario.from_ascii("H..\n...")


def test_several_exits() -> None:
    with pytest.raises(ValueError, match=r"map: several exits \('@'\) at \[\(0, 2\), \(1, 3\)\]"):
        Scenario.from_ascii("H.@.\n...@")


def test_no_agent() -> None:
    with pytest.raises(ValueError, match=r"map: no agent"):
        Scenario.from_ascii("....\n..h@")


def test_target_unreachable() -> None:
    with pytest.raises(ValueError, match=r"map row 0, column 3: target 'h' is unreachable from every start"):
        Scenario.from_ascii("H.#h\n..#.\n@.#.")


def test_target_reachable_only_through_the_exit() -> None:
    with pytest.raises(ValueError, match=r"map row 0, column 3: target 'h' is unreachable from every start"):
        Scenario.from_ascii("H.@h\n##..")


def test_exit_unreachable() -> None:
    with pytest.raises(ValueError, match=r"map: the exit at row 1, column 3 is unreachable from every start"):
        Scenario.from_ascii("H.#.\n..#@")


# ---------------------------------------------------------------------- kinds and rewards


def test_kind_with_no_rule() -> None:
    with pytest.raises(ValueError, match=r"map row 0, column 1: target kind 'h' has no rule in target_kinds"):
        Scenario(layout="Hh.@", target_kinds={}, rewards=Rewards(find={"H": {}}))


def test_random_kind_with_no_rule() -> None:
    with pytest.raises(ValueError, match=r"random_targets: kind 'z' has no rule in target_kinds"):
        Scenario(layout="H..@", target_kinds={}, rewards=Rewards(), random_targets={"z": 1})


def test_missing_reward_for_a_used_kind() -> None:
    with pytest.raises(ValueError, match=r"rewards.find.H.h: no reward given for agent type 'H' on kind 'h'"):
        Scenario(layout="Hh.@", target_kinds={"h": TargetKind(("H",))}, rewards=Rewards())


def test_rewards_for_unknown_type() -> None:
    with pytest.raises(ValueError, match=r"rewards.find: unknown agent type 'Z'"):
        Scenario.from_ascii("Hh.@", rewards={"find": {"Z": {"h": 1}}})


def test_rewards_for_unknown_kind() -> None:
    with pytest.raises(ValueError, match=r"rewards.find.H: unknown target kind 'z'"):
        Scenario.from_ascii("Hh.@", rewards={"find": {"H": {"z": 1}}})


def test_reward_not_a_number() -> None:
    with pytest.raises(ValueError, match=r"rewards.bump must be a number, got 'a'"):
        Scenario.from_ascii("Hh.@", rewards={"bump": "a"})


def test_reward_not_finite() -> None:
    with pytest.raises(ValueError, match=r"rewards.find.H.h must be finite, got inf"):
        Scenario.from_ascii("Hh.@", rewards={"find": {"H": {"h": float("inf")}}})


def test_needs_larger_than_the_agents_able_to_clear() -> None:
    with pytest.raises(
        ValueError, match=r"target kind 'x': needs=3 but only 2 agent\(s\) on the map can clear"
    ):
        Scenario.from_ascii("HMx@\nH...", target_kinds={"x": TargetKind(("H",), needs=3)})


def test_needs_not_positive() -> None:
    with pytest.raises(ValueError, match=r"target kind 'h': needs must be a positive integer, got 0"):
        Scenario.from_ascii("Hh.@", target_kinds={"h": TargetKind(("H",), needs=0)})


def test_clear_by_names_a_type_not_on_the_map() -> None:
    with pytest.raises(ValueError, match=r"target kind 'h': clear_by names agent type 'Q', which is not on"):
        Scenario.from_ascii("Hh.@", target_kinds={"h": TargetKind(("Q",))})


def test_clear_by_empty() -> None:
    with pytest.raises(ValueError, match=r"target kind 'h': clear_by names no agent type"):
        Scenario.from_ascii("Hh.@", target_kinds={"h": TargetKind(())})


def test_kind_name_not_a_lowercase_letter() -> None:
    with pytest.raises(ValueError, match=r"target kind 'hh': kinds are single lowercase letters"):
        Scenario.from_ascii("Hh.@", target_kinds={"hh": TargetKind(("H",))})


def test_more_random_targets_than_free_cells() -> None:
    with pytest.raises(ValueError, match=r"random_targets: 5 random targets but only 4 free reachable cells"):
        Scenario.from_ascii("H...@\n##.##", random_targets={"h": 5})


def test_random_target_count_negative() -> None:
    with pytest.raises(ValueError, match=r"random_targets.h: count must be a non-negative integer, got -1"):
        Scenario.from_ascii("H...@", random_targets={"h": -1})


def test_random_targets_not_a_table() -> None:
    with pytest.raises(ValueError, match=r"random_targets must be a table of kind -> count, got list"):
        Scenario(layout="H..@", target_kinds={}, rewards=Rewards(), random_targets=["h"])  # type: ignore[arg-type]


def test_experiment3_n_targets_negative() -> None:
    with pytest.raises(ValueError, match=r"experiment3: n_targets must be a non-negative integer, got -2"):
        scenarios.experiment3(n_targets=-2)


def test_experiment3_more_targets_than_cells() -> None:
    with pytest.raises(
        ValueError, match=r"random_targets: 100 random targets but only 84 free reachable cells"
    ):
        scenarios.experiment3(n_targets=100)


# ---------------------------------------------------------------------- scenario fields


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("max_cycles", 0, r"max_cycles must be a positive integer, got 0"),
        ("max_cycles", 2.5, r"max_cycles must be a positive integer, got 2.5"),
        ("layout_seed", -1, r"layout_seed must be a non-negative integer, got -1"),
        ("joint_payout", "both", r"joint_payout must be 'clear' or 'visit', got 'both'"),
        ("reward_mode", "shared", r"reward_mode must be 'individual' or 'team', got 'shared'"),
        ("allow_stay", 1, r"allow_stay must be true or false, got 1"),
        ("partial_once", "yes", r"partial_once must be true or false, got 'yes'"),
        ("exit_requires_clear", None, r"exit_requires_clear must be true or false, got None"),
        ("shaping", "1", r"shaping must be a number, got '1'"),
        ("shaping", float("nan"), r"shaping must be finite, got nan"),
        ("name", 3, r"name must be a string, got 3"),
    ],
)
def test_bad_scenario_field(field: str, value: Any, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario.from_ascii("H..@", **{field: value})
    with pytest.raises(ValueError, match=message):
        scenarios.experiment2().replace(**{field: value})


def test_bad_derivation_rule() -> None:
    with pytest.raises(ValueError, match=r"rule must be 'heterogeneous' or 'homogeneous', got 'mixed'"):
        Scenario.from_ascii("H..@", rule="mixed")  # type: ignore[arg-type]


def test_bad_derivation_reward() -> None:
    with pytest.raises(ValueError, match=r"partial_reward must be a number, got 'x'"):
        Scenario.from_ascii("H..@", partial_reward="x")  # type: ignore[arg-type]


def test_from_ascii_unknown_keyword() -> None:
    with pytest.raises(TypeError, match=r"from_ascii\(\) got unknown keyword\(s\): colour"):
        Scenario.from_ascii("H..@", colour="red")


def test_replace_unknown_field() -> None:
    with pytest.raises(TypeError, match=r"Scenario has no field\(s\): colour"):
        scenarios.experiment2().replace(colour="red")


# ---------------------------------------------------------------------- agent types that clear nothing


def test_a_type_that_clears_no_kind_is_warned_about() -> None:
    # An uppercase X for the joint target x: an agent X_0 of a type no kind is cleared by.
    with pytest.warns(
        IdleAgentTypeWarning, match=r"^scenario 'custom': agent type\(s\) 'X' clear no target kind"
    ):
        scn = Scenario.from_ascii("H.h.\nM.mX\n...@")
    assert scn.agent_ids == ("H_0", "M_0", "X_0")
    assert idle_agent_types(scn) == ("X",)
    assert idle_agent_types(scn, declared={"X"}) == ()


def test_a_toml_file_with_a_type_that_clears_no_kind_is_warned_about() -> None:
    with pytest.warns(IdleAgentTypeWarning, match=r"^scenario 'typo': agent type\(s\) 'M', 'X' clear"):
        Scenario.from_toml('name = "typo"\nlayout = ["HMX", "h.@"]\n')


def test_no_warning_when_every_type_clears_a_kind_or_there_is_nothing_to_clear() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", IdleAgentTypeWarning)
        for preset in scenarios.PRESETS.values():
            assert idle_agent_types(preset()) == ()
        for path in sorted(scenarios.MAPS_DIR.glob("*.toml")):
            assert idle_agent_types(Scenario.from_toml(path)) == ()
        assert idle_agent_types(Scenario.from_ascii("HMD.@")) == ()  # no target kinds
        assert idle_agent_types(Scenario.from_ascii("HM.x@")) == ()  # x is joint: both clear it
        homogeneous = Scenario.from_ascii("HMh.@", rule="homogeneous")
        assert idle_agent_types(homogeneous) == ()


# ---------------------------------------------------------------------- env construction


def test_unknown_keyword_names_it() -> None:
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\): colour"):
        rescue_v0.parallel_env(colour="red")
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\): colour"):
        rescue_v0.env(colour="red")


MAPS = (
    "aftershock, collapsed_building, corridor, detour, flood, joint, large_three_types, level_set, "
    "ordered_exit, rubble, scout, stretcher"
)
CHOICES = f"presets: experiment1, experiment2, experiment3; shipped maps: {MAPS}"


def exactly(message: str) -> str:
    """A ``match`` pattern for exactly ``message``."""
    return "^" + re.escape(message) + "$"


def test_unknown_scenario_lists_the_presets_and_shipped_maps() -> None:
    assert ", ".join(scenarios.shipped_maps()) == MAPS
    with pytest.raises(ValueError, match=exactly(f"unknown scenario 'nosuchmap'; {CHOICES}")):
        rescue_v0.parallel_env("nosuchmap")
    close = "unknown scenario 'aftershok' (did you mean 'aftershock'?)"
    with pytest.raises(ValueError, match=exactly(f"{close}; {CHOICES}")):
        rescue_v0.parallel_env("aftershok")
    close = "unknown scenario 'experimnt2' (did you mean 'experiment2'?)"
    with pytest.raises(ValueError, match=exactly(f"{close}; {CHOICES}")):
        rescue_v0.env("experimnt2")
    close = "scenario file 'stretch.toml' not found, and it is no shipped map (did you mean 'stretcher'?)"
    with pytest.raises(ValueError, match=exactly(f"{close}; {CHOICES}")):
        rescue_v0.parallel_env("stretch.toml")
    close = "unknown scenario preset 'experiment9' (did you mean 'experiment3'?)"
    with pytest.raises(ValueError, match=exactly(f"{close}; presets: experiment1, experiment2, experiment3")):
        scenarios.get("experiment9")


def test_a_missing_file_named_like_a_shipped_map_says_its_name_loads_it() -> None:
    message = (
        "maps/aftershock.toml: cannot read scenario file: no such file (the shipped map 'aftershock' "
        "is loaded by its name: 'aftershock')"
    )
    with pytest.raises(ValueError, match=exactly(message)):
        rescue_v0.parallel_env("maps/aftershock.toml")
    with pytest.raises(ValueError, match=exactly(message)):
        rescue_v0.parallel_env(Path("maps/aftershock.toml"))  # a Path is always a path


def test_unknown_keyword_suggests_the_close_field() -> None:
    with pytest.raises(
        TypeError,
        match=r"^rescue_v0: unexpected keyword argument\(s\): max_cycle \(did you mean max_cycles\?\)$",
    ):
        rescue_v0.parallel_env(max_cycle=100)
    with pytest.raises(
        TypeError, match=r"unknown keyword\(s\): colour, own_rewards \(did you mean own_reward\?\)$"
    ):
        Scenario.from_ascii("H..@", own_rewards=3, colour="red")
    with pytest.raises(
        TypeError, match=r"^Scenario has no field\(s\): allowstay \(did you mean allow_stay\?\)$"
    ):
        scenarios.experiment2().replace(allowstay=True)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('layout = "H.@"\nmax_cycle = 5\n', r"unknown key 'max_cycle' \(did you mean 'max_cycles'\?\)$"),
        (
            'layout = "Hh@"\n[targets.h]\nclear_by = ["H"]\nneed = 1\n',
            r"'targets.h.need' \(did you mean 'needs'\?\)$",
        ),
        ('layout = "H.@"\n[rewards]\nstepp = 1\n', r"unknown key 'rewards.stepp' \(did you mean 'step'\?\)$"),
    ],
)
def test_unknown_toml_key_suggests_the_close_key(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario.from_toml(text)


@pytest.mark.parametrize(
    ("scenario", "message"),
    [
        (
            "maps/rescue.txt",
            r"^scenario 'maps/rescue.txt' is not a preset or shipped map name \(presets: experiment1, "
            rf"experiment2, experiment3; shipped maps: {MAPS}\), and scenario files must end in .toml$",
        ),
        ("rescue.TXT", r"^scenario 'rescue.TXT' is not a preset or shipped map name .*must end in .toml$"),
        (
            'layout = "H.@"',
            r"""^scenario 'layout = "H.@"' looks like TOML text, not a preset name, a shipped map's """
            r"name or a path ending in .toml: pass Scenario.from_toml\(text\)$",
        ),
        ("x" * 50, rf"^unknown scenario 'x{{40}}'\.\.\.; presets: experiment1, .*; shipped maps: {MAPS}$"),
    ],
)
def test_a_string_that_names_no_scenario_says_why(scenario: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        rescue_v0.parallel_env(scenario)


def test_toml_text_given_as_scenario_is_cut_to_its_first_line() -> None:
    text = Scenario.from_ascii("H" + "." * 60 + "@", max_cycles=9).to_toml()
    with pytest.raises(
        ValueError, match=r"^scenario 'name = \"custom\"'\.\.\. looks like TOML text"
    ) as caught:
        rescue_v0.parallel_env(text)
    assert "H...." not in str(caught.value)
    assert len(str(caught.value)) < 200


def test_scenario_of_a_wrong_type() -> None:
    with pytest.raises(
        ValueError,
        match=r"scenario must be a preset name, a shipped map.s name, a path to a .toml file or a Scenario",
    ):
        rescue_v0.parallel_env(3)  # type: ignore[arg-type]


def test_bad_obs_mode() -> None:
    with pytest.raises(
        ValueError, match=r"obs_mode must be one of flat, grid, position, position_targets; got"
    ):
        rescue_v0.parallel_env(obs_mode="pixels")


def test_bad_render_mode() -> None:
    with pytest.raises(
        ValueError, match=r"render_mode must be None or one of human, rgb_array, ansi; got 'rgb'"
    ):
        rescue_v0.parallel_env(render_mode="rgb")


def test_view_radius_with_a_tabular_mode() -> None:
    with pytest.raises(ValueError, match=r"view_radius applies to obs_mode 'flat' or 'grid', not 'position'"):
        rescue_v0.parallel_env(obs_mode="position", view_radius=2)


def test_view_radius_negative() -> None:
    with pytest.raises(ValueError, match=r"view_radius must be a non-negative integer, got -1"):
        rescue_v0.parallel_env(obs_mode="grid", view_radius=-1)


def test_position_targets_with_more_than_16_targets() -> None:
    with pytest.raises(ValueError, match=r"at most 16 targets; scenario 'experiment3-16' has 17"):
        rescue_v0.parallel_env(scenarios.experiment3(n_targets=16), obs_mode="position_targets")


def test_unknown_agent_id_for_spaces() -> None:
    env = rescue_v0.parallel_env()
    with pytest.raises(ValueError, match=r"unknown agent 'R_0'; agents are H_0, M_0"):
        env.observation_space("R_0")
    with pytest.raises(ValueError, match=r"unknown agent 'R_0'; agents are H_0, M_0"):
        env.action_space("R_0")


# ---------------------------------------------------------------------- actions


@pytest.fixture
def env() -> Any:
    env = rescue_v0.parallel_env()
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("value", [4, -1, 99, np.int64(7)])
def test_action_out_of_range(env: Any, value: Any) -> None:
    with pytest.raises(
        ValueError, match=rf"action for agent 'M_0' is out of range: {int(value)} not in \[0, 4\)"
    ):
        env.step({"H_0": 0, "M_0": value})


@pytest.mark.parametrize(
    ("value", "shown"),
    [
        (1.0, r"1.0 of type float"),
        ("up", r"'up' of type str"),
        (None, r"None of type NoneType"),
        (True, r"True of type bool"),
        (np.array([1, 2]), r"array\(\[1, 2\]\) of type ndarray"),
        (np.float32(1), r".*1.* of type float32"),
    ],
)
def test_action_of_the_wrong_type(env: Any, value: Any, shown: str) -> None:
    with pytest.raises(
        ValueError, match=rf"action for agent 'H_0' must be an integer in \[0, 4\), got {shown}"
    ):
        env.step({"H_0": value, "M_0": 0})


def test_integer_like_actions_are_accepted(env: Any) -> None:
    _, rewards, *_ = env.step({"H_0": np.int32(1), "M_0": np.array([1])})
    assert set(rewards) == {"H_0", "M_0"}


def test_action_for_an_unknown_agent(env: Any) -> None:
    with pytest.raises(ValueError, match=r"action for agent 'R_0', which is not an agent of this env"):
        env.step({"H_0": 0, "M_0": 0, "R_0": 0})


def test_action_for_an_agent_that_is_done_is_ignored_unvalidated() -> None:
    env = rescue_v0.parallel_env(Scenario.from_ascii(".H@\nM.."))
    env.reset()
    env.step({"H_0": 3, "M_0": 0})
    assert env.agents == ["M_0"]
    for ignored in (3, None, "up", 99):
        _, rewards, *_ = env.step({"H_0": ignored, "M_0": 0})
        assert set(rewards) == {"M_0"}
    with pytest.raises(ValueError, match=r"action for agent 'M_0' is out of range: 7"):
        env.step({"H_0": None, "M_0": 7})
    with pytest.raises(ValueError, match=r"missing action for live agent\(s\): M_0"):
        env.step({"H_0": 0})


def test_step_after_the_episode_ended_is_a_no_op_that_still_rejects_unknown_names() -> None:
    env = rescue_v0.parallel_env(Scenario.from_ascii("H@"))
    env.reset()
    env.step({"H_0": 3})
    assert env.agents == []
    assert env.step({"H_0": 3}) == ({}, {}, {}, {}, {})
    assert env.core_state.t == 1
    with pytest.raises(ValueError, match=r"action for agent 'R_0', which is not an agent of this env"):
        env.step({"R_0": 0})


def test_action_before_reset() -> None:
    env = rescue_v0.parallel_env()
    with pytest.raises(
        ValueError, match=r"agent 'H_0', which is not in env.agents .*reset\(\) was not called"
    ):
        env.step({"H_0": 0, "M_0": 0})
    with pytest.raises(ValueError, match=r"step\(\) before reset\(\)"):
        env.step({})


def test_missing_action_for_a_live_agent(env: Any) -> None:
    with pytest.raises(ValueError, match=r"missing action for live agent\(s\): M_0"):
        env.step({"H_0": 0})
    with pytest.raises(ValueError, match=r"missing action for live agent\(s\): H_0, M_0"):
        env.step({})


def test_actions_not_a_dict(env: Any) -> None:
    with pytest.raises(ValueError, match=r"step\(\) takes a dict of agent id -> action, got list"):
        env.step([0, 0])


def test_a_rejected_step_changes_nothing(env: Any) -> None:
    before = env.state().copy()
    with pytest.raises(ValueError, match="missing action"):
        env.step({"H_0": 1})
    assert np.array_equal(env.state(), before)
    env.step({"H_0": 1, "M_0": 3})
    assert env.core_state.t == 1


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (4, r"action for agent '{}' is out of range: 4 not in \[0, 4\)"),
        ("up", r"action for agent '{}' must be an integer in \[0, 4\), got 'up' of type str"),
        (None, r"action for agent '{}' must be an integer in \[0, 4\), got None of type NoneType"),
    ],
)
def test_aec_bad_action_raises_in_the_step_that_passes_it(value: Any, message: str) -> None:
    aec = rescue_v0.env(Scenario.from_ascii("H..\n...\nM.@"), obs_mode="position")
    aec.reset(seed=0)
    with pytest.raises(ValueError, match=message.format("H_0")):
        aec.step(value)  # the first agent's turn: the parallel step would run at M_0's
    assert aec.agent_selection == "H_0"
    aec.step(3)
    assert aec.agent_selection == "M_0"
    with pytest.raises(ValueError, match=message.format("M_0")):
        aec.step(value)
    assert aec.agent_selection == "M_0"
    assert aec.unwrapped.core_state.t == 0
    aec.step(3)
    assert aec.unwrapped.core_state.t == 1
    assert aec.observe("H_0") == 1
    assert aec.observe("M_0") == 7


def test_aec_ignores_the_actions_of_inactive_and_done_agents_as_the_parallel_env_does() -> None:
    scn = Scenario.from_ascii("H.@\nM..", events=[WorldEvent("join", at=5, agent_type="H")])
    aec = rescue_v0.env(scn, obs_mode="position", roster="fixed")
    aec.reset(seed=0)
    assert aec.agents == ["H_0", "M_0", "H_1"]
    aec.step(3)
    aec.step(0)
    aec.step("up")  # H_1 is inactive until step 5: its action is ignored, whatever it is
    assert aec.unwrapped.core_state.t == 1
    aec = rescue_v0.env(Scenario.from_ascii("H.@\nM.."), obs_mode="position")
    aec.reset(seed=0)
    for action in (3, 1, 3, 3):  # H_0 exits in step 2
        aec.step(action)
    assert aec.terminations["H_0"]
    assert aec.agent_selection == "H_0"
    aec.step(None)  # the done agent's turn, as PettingZoo requires
    assert aec.agent_selection == "M_0"
    with pytest.raises(ValueError, match=r"action for agent 'M_0' is out of range: 9"):
        aec.step(9)


@pytest.mark.parametrize("roster", ROSTERS)
def test_aec_action_for_a_done_agent_says_to_pass_none(roster: str) -> None:
    """PettingZoo's conversion asserts a done agent's action is None (a bare AssertionError,
    after dropping its pending action); here a ValueError says what to pass, and the env is
    unchanged, so the turn then takes None. Dynamic roster: H_0's exit in step 2; fixed:
    the end of the episode at max_cycles, H_0 terminated, then M_0 truncated."""
    aec = rescue_v0.env(Scenario.from_ascii("H.@\nM..", max_cycles=3), obs_mode="position", roster=roster)
    aec.reset(seed=0)
    for action in (3, 1, 3, 3):  # H_0 exits in step 2
        aec.step(action)
    dones = [("H_0", "terminated")]
    if roster == "fixed":  # the flags come at the end of the episode
        assert not aec.terminations["H_0"]
        aec.step(0)  # H_0, inactive: ignored
        aec.step(3)  # step 3, the last
        dones.append(("M_0", "truncated"))
    for done, flag in dones:
        assert aec.agent_selection == done
        for action in (0, 3, np.int64(1), "up"):
            message = (
                rf"^action for agent '{done}', which is done \({flag}\): pass None for a done agent's turn"
            )
            with pytest.raises(ValueError, match=message):
                aec.step(action)
            assert aec.agent_selection == done
        aec.step(None)
        assert done not in aec.agents
    assert aec.agents == ([] if roster == "fixed" else ["M_0"])


# ---------------------------------------------------------------------- TOML files


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("layout = '''H.@\n", r"malformed TOML"),
        ("max_cycles = 3\n", r"missing key 'layout'"),
        ("layout = 'H.@'\ncolour = 1\n", r"unknown key 'colour'"),
        ("layout = 3\n", r"key 'layout' must be a string or a list of strings"),
        ("layout = 'H.@'\nmax_cycles = 'a'\n", r"max_cycles must be a positive integer, got 'a'"),
        ("layout = 'Hh@'\ntargets = 3\n", r"key 'targets' must be a table"),
        ("layout = 'Hh.@'\n[targets.h]\nneeds = 1\n", r"missing key 'targets.h.clear_by'"),
        ("layout = 'Hh.@'\n[targets.h]\nclear_by = 'H'\n", r"key 'targets.h.clear_by' must be a list"),
        ("layout = 'Hh.@'\n[targets.h]\nclear_by = ['H']\nneed = 1\n", r"unknown key 'targets.h.need'"),
        ("layout = 'Hh.@'\n[targets.h]\nclear_by = ['H']\nneeds = '2'\n", r"key 'targets.h.needs' must be"),
        ("layout = 'Hh.@'\nrewards = 3\n", r"key 'rewards' must be a table"),
        ("layout = 'Hh.@'\n[rewards]\nstepp = 1\n", r"unknown key 'rewards.stepp'"),
        ("layout = 'Hh.@'\n[rewards]\nstep = 'x'\n", r"rewards.step must be a number"),
        ("layout = 'Hh.@'\n[rewards]\nfind = 2\n", r"key 'rewards.find' must be a table"),
        ("layout = 'Hh.@'\n[rewards.find]\nH = 3\n", r"key 'rewards.find.H' must be a table"),
        ("layout = 'Hh.@'\n[rewards.find.H]\nh = 'x'\n", r"rewards.find.H.h must be a number"),
        ("layout = 'Hh.@'\n[rewards.find.Q]\nh = 1\n", r"rewards.find: unknown agent type 'Q'"),
        ("layout = 'H..@'\nrandom_targets = 3\n", r"key 'random_targets' must be a table"),
        ("layout = 'H..@'\nown_reward = 'x'\n", r"own_reward must be a number"),
        ("layout = '''\nH.@\n..\n'''\n", r"map row 1: ragged rows"),
    ],
)
def test_malformed_toml_names_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ValueError, match=rf"^{path}: .*{message}"):
        Scenario.from_toml(path)
    with pytest.raises(ValueError, match=rf"^{path}: .*{message}"):
        rescue_v0.parallel_env(str(path))


def test_missing_toml_file(tmp_path: Path) -> None:
    path = tmp_path / "nothere.toml"
    with pytest.raises(ValueError, match=rf"{path}: cannot read scenario file"):
        rescue_v0.parallel_env(path)


# ---------------------------------------------------------------------- the dynamic world

EVENT_MAP = "H.#.\nM..@"


@pytest.mark.parametrize(
    ("events", "message"),
    [
        ([{"kind": "quake", "at": 1}], r"events\[0\]\.kind: unknown kind 'quake'"),
        ([{"at": 1}], r"events\[0\]\.kind: missing"),
        ([{"kind": "debris", "at": 1, "size": 2}], r"events\[0\]\.size: unknown key"),
        (
            [{"kind": "debris", "at": 1}, {"kind": "debris", "at": 1, "rate": 0.5}],
            r"events\[1\]: give exactly one",
        ),
        ([{"kind": "debris"}], r"events\[0\]: give exactly one of 'at'"),
        ([{"kind": "debris", "rate": 0.5}], r"events\[0\]\.count: required with 'rate'"),
        (
            [{"kind": "debris", "rate": 1.5, "count": 1}],
            r"events\[0\]\.rate: must be a number in \[0, 1\], got 1.5",
        ),
        ([{"kind": "debris", "rate": -0.1, "count": 1}], r"events\[0\]\.rate: must be a number in \[0, 1\]"),
        ([{"kind": "debris", "rate": 0.1, "count": 0}], r"events\[0\]\.count: must be a positive integer"),
        ([{"kind": "debris", "at": -1}], r"events\[0\]\.at: must be a non-negative integer"),
        ([{"kind": "debris", "at": 2, "count": 2}], r"events\[0\]\.count: only with 'rate'"),
        (
            [{"kind": "debris", "rate": 0.1, "count": 1, "until": 0}],
            r"events\[0\]\.until: must be a positive",
        ),
        (
            [{"kind": "debris", "at": 1, "cell": [2, 0]}],
            r"events\[0\]\.cell: \[2, 0\] is outside the 2 x 4 grid",
        ),
        ([{"kind": "debris", "at": 1, "cell": [0, -1]}], r"events\[0\]\.cell: \[0, -1\] is outside"),
        ([{"kind": "open", "at": 1, "cell": "a1"}], r"events\[0\]\.cell: must be \[row, col\]"),
        ([{"kind": "spawn", "at": 1}], r"events\[0\]\.target: required for 'spawn'"),
        ([{"kind": "spawn", "at": 1, "target": "Q"}], r"events\[0\]\.target: unknown target kind 'Q'"),
        ([{"kind": "debris", "at": 1, "target": "h"}], r"events\[0\]\.target: not a key of a 'debris' event"),
        ([{"kind": "join", "at": 1, "agent_type": "R"}], r"events\[0\]\.agent_type: unknown agent type 'R'"),
        ([{"kind": "join", "at": 1}], r"events\[0\]\.agent_type: required for 'join'"),
        ([{"kind": "leave", "at": 1, "agent": "H_1"}], r"events\[0\]\.agent: 'H_1' can never exist"),
        ([{"kind": "leave", "at": 0, "agent": "H_0"}], r"events\[0\]\.at: a 'leave' cannot fire at reset"),
        (
            [{"kind": "leave", "at": 1, "agent": "H_0", "cell": [0, 0]}],
            r"events\[0\]\.cell: not a key of a 'leave'",
        ),
        ("debris", r"events must be a list of events, got str"),
        ([3], r"events\[0\]: an event is a WorldEvent or a table of keys, got int"),
    ],
)
def test_bad_events_name_the_event_and_the_key(events: Any, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario.from_ascii(EVENT_MAP, events=events)


def test_leave_of_a_joiner_is_valid() -> None:
    scn = Scenario.from_ascii(
        EVENT_MAP,
        events=[{"kind": "join", "at": 1, "agent_type": "H"}, {"kind": "leave", "at": 3, "agent": "H_1"}],
    )
    assert scn.agent_ids == ("H_0", "M_0", "H_1")


def test_bad_events_in_toml_name_the_file_the_event_and_the_key(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "layout = 'H.@'\n[[events]]\nkind = 'debris'\nat = 1\n"
        "[[events]]\nkind = 'debris'\nrate = 2.0\ncount = 1\n",
    )
    with pytest.raises(
        ValueError, match=rf"^{path}: events\[1\]\.rate: must be a number in \[0, 1\], got 2.0"
    ):
        Scenario.from_toml(path)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        (
            {"layout_mode": "per_episode", "num_layouts": 0},
            r"num_layouts must be a positive integer or None, got 0",
        ),
        ({"num_layouts": 5}, r"num_layouts: needs layout_mode='per_episode'"),
        ({"layout_mode": "sometimes"}, r"layout_mode must be 'fixed' or 'per_episode', got 'sometimes'"),
        ({"start_layout": -2}, r"start_layout must be a non-negative integer, got -2"),
        ({"random_obstacles": 1.0}, r"random_obstacles must be a number in \[0, 1\), got 1.0"),
        ({"random_obstacles": -0.1}, r"random_obstacles must be a number in \[0, 1\), got -0.1"),
        ({"random_obstacles": "many"}, r"random_obstacles must be a number in \[0, 1\), got 'many'"),
    ],
)
def test_bad_layout_fields(fields: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario.from_ascii(EVENT_MAP, **fields)


def test_position_targets_with_more_than_16_target_slots() -> None:
    scn = Scenario.from_ascii("Hh.\n..@", events=[{"kind": "spawn", "rate": 0.1, "count": 16, "target": "h"}])
    with pytest.raises(
        ValueError, match=r"at most 16 targets; scenario 'custom' has 17 \(1 on the map, 16 possible spawns\)"
    ):
        rescue_v0.parallel_env(scn, obs_mode="position_targets")
    rescue_v0.parallel_env(scn, obs_mode="flat")  # other modes have no limit


def test_random_obstacles_with_no_valid_draw_fail_at_that_reset() -> None:
    scn = Scenario.from_ascii("H.....\n#####.\n.....@", layout_mode="per_episode", random_obstacles=0.9)
    env = rescue_v0.parallel_env(scn)
    with pytest.raises(
        ValueError, match=r"random_obstacles: no draw \(layout \d+\) keeps every target and the exit"
    ):
        env.reset(seed=0)


def test_trailing_whitespace_that_shortens_a_row_names_the_row_and_the_character() -> None:
    with pytest.raises(
        ValueError, match=r"map row 1, column 2: trailing whitespace '\\t' is not a map character"
    ):
        Scenario.from_ascii("H.@\n..\t\n")
    assert Scenario.from_ascii("H.. \n..@").layout == ("H..", "..@")  # trailing spaces on equal rows


def test_equal_scenarios_hash_equal() -> None:
    a = Scenario.from_ascii(EVENT_MAP, events=[{"kind": "debris", "at": 1, "cell": [0, 1]}])
    b = Scenario.from_toml(a.to_toml())
    assert a == b
    assert hash(a) == hash(b)
    assert len({a, b, a.replace(max_cycles=5)}) == 2


def test_spawn_of_a_kind_the_scenario_does_not_know() -> None:
    # EVENT_MAP has H and M but no target: h and m are the types' own kinds, q is a typo.
    message = (
        "events[1].target: spawn of unknown target kind 'q': not on the map, not declared in "
        "target_kinds and no agent type's own kind (did you mean one of 'h', 'm'? A new kind must be "
        "declared in target_kinds)"
    )
    events = [WorldEvent("debris", at=1), WorldEvent("spawn", target="q", at=2)]
    with pytest.raises(ValueError, match=exactly(message)):
        Scenario.from_ascii(EVENT_MAP, events=events)
    with pytest.raises(ValueError, match=exactly(message)):
        Scenario.from_ascii(EVENT_MAP, events=[e.to_dict() for e in events])
    toml = 'layout = ["H.#.", "M..@"]\n[[events]]\nkind = "debris"\nat = 1\n[[events]]\nkind = "spawn"\n'
    with pytest.raises(ValueError, match=exactly(f"<toml text>: {message}")):
        Scenario.from_toml(toml + 'target = "q"\nat = 2\n')
    on_map = "Hx#.\nM..@"  # x on the map: a known kind, named in the list
    with pytest.raises(ValueError, match=r"\(did you mean one of 'h', 'm', 'x'\? "):
        Scenario.from_ascii(on_map, events=[WorldEvent("spawn", target="y", at=2)])
    # Known kinds: the types' own kinds, a kind on the map, a declared one.
    scn = Scenario.from_ascii(
        on_map,
        target_kinds={"q": TargetKind(("H",))},
        events=[WorldEvent("spawn", target=k, at=2) for k in "hmxq"],
    )
    assert sorted(scn.target_kinds) == ["h", "m", "q", "x"]
    assert scn.target_kinds["q"] == TargetKind(("H",))
    assert Scenario.from_toml(toml + 'target = "q"\nat = 2\n[targets.q]\nclear_by = ["H"]\n').kinds == ("q",)


def test_spawn_of_a_kind_without_a_rule_in_a_scenario_built_directly() -> None:
    base = Scenario.from_ascii(EVENT_MAP)
    with pytest.raises(ValueError, match=r"events\[0\]\.target: unknown target kind 'q' \(kinds: \)"):
        Scenario(base.layout, {}, base.rewards, events=({"kind": "spawn", "at": 1, "target": "q"},))


# ---------------------------------------------------------------------- library helpers


@pytest.fixture
def no_libraries(monkeypatch: pytest.MonkeyPatch) -> None:
    """SuperSuit, SB3 and BenchMARL unimportable: the checks come before any import."""
    for name in ("supersuit", "stable_baselines3", "benchmarl"):
        monkeypatch.setitem(sys.modules, name, None)


@pytest.mark.usefixtures("no_libraries")
def test_sb3_vec_env_refuses_agents_joining_with_the_dynamic_roster() -> None:
    message = (
        "sb3_vec_env: scenario 'aftershock' has agents that join during an episode (events[4]: join), "
        'and SuperSuit\'s vector env needs a constant agent list; pass roster="fixed" to '
        "rescue_v0.parallel_env: every agent stays in env.agents for the whole episode, inactive while "
        "off the grid"
    )
    with pytest.raises(ValueError, match=exactly(message)):
        integrations.sb3_vec_env(rescue_v0.parallel_env("aftershock"))
    with pytest.raises(DependencyNotInstalled):  # the fixed roster passes the check
        integrations.sb3_vec_env(rescue_v0.parallel_env("aftershock", roster="fixed"))
    recall_only = Scenario.from_ascii("HM.@", events=[WorldEvent("leave", agent="M_0", at=2)])
    with pytest.raises(DependencyNotInstalled):  # a recall is what black_death_v3 handles, as an exit
        integrations.sb3_vec_env(rescue_v0.parallel_env(recall_only))


@pytest.mark.usefixtures("no_libraries")
def test_benchmarl_task_refuses_agents_joining_or_recalled_with_the_dynamic_roster() -> None:
    message = (
        "benchmarl_task: scenario 'aftershock' has agents that join or are recalled during an episode "
        "(events[4]: join, events[5]: leave), and BenchMARL needs a constant agent list; pass "
        'roster="fixed" to benchmarl_task: every agent stays in env.agents for the whole episode, '
        "inactive while off the grid"
    )
    with pytest.raises(ValueError, match=exactly(message)):
        integrations.benchmarl_task(scenario="aftershock")
    recall_only = Scenario.from_ascii("HM.@", events=[WorldEvent("leave", agent="M_0", at=2)])
    with pytest.raises(ValueError, match=r"^benchmarl_task: scenario 'custom' .*\(events\[0\]: leave\)"):
        integrations.benchmarl_task(scenario=recall_only, roster="dynamic")
    with pytest.raises(DependencyNotInstalled):
        integrations.benchmarl_task(scenario="aftershock", roster="fixed")
