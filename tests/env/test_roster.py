"""Who is in the episode (docs/rules.md): ``roster="fixed"`` keeps ``env.agents ==
possible_agents`` with inactive agents that observe zeros, earn 0, may send anything and end
the episode together; ``roster="dynamic"`` lets agents appear and go; ``infos["active"]``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hadq_env import Event, Scenario, WorldEvent, rescue_v0
from hadq_env.env import RescueParallelEnv
from tests.helpers import DOWN, LEFT, RIGHT, STAY, UP, random_map


def make(text: str, *events: WorldEvent, roster: str = "fixed", **kwargs: Any) -> RescueParallelEnv:
    obs_mode = kwargs.pop("obs_mode", "position")
    mask_in_obs = kwargs.pop("mask_in_obs", False)
    kwargs.setdefault("shaping", 0.0)
    scn = Scenario.from_ascii(text, events=list(events), **kwargs)
    return rescue_v0.parallel_env(scn, obs_mode=obs_mode, roster=roster, mask_in_obs=mask_in_obs)


def test_fixed_roster_keeps_every_agent_until_the_episode_ends() -> None:
    env = make("H.@.\nM...")
    env.reset(seed=0)
    assert env.agents == env.possible_agents == ["H_0", "M_0"]
    obs, rewards, terms, truncs, infos = env.step({"H_0": RIGHT, "M_0": RIGHT})
    obs, rewards, terms, truncs, infos = env.step({"H_0": RIGHT, "M_0": RIGHT})
    assert infos["H_0"]["event"] is Event.EXIT
    assert rewards == {"H_0": 100.0, "M_0": -1.0}
    assert terms == {"H_0": False, "M_0": False}  # nobody is done before the end
    assert int(infos["H_0"]["active"]) == 0
    assert env.agents == ["H_0", "M_0"]
    # H_0 is inactive now: it observes its last cell, earns 0, may send anything or nothing.
    obs, rewards, terms, truncs, infos = env.step({"M_0": RIGHT})
    assert rewards == {"H_0": 0.0, "M_0": -1.0}
    assert infos["H_0"]["event"] is Event.INACTIVE
    assert infos["H_0"]["action_mask"].tolist() == [1, 0, 0, 0]
    assert obs["H_0"] == 2
    env.step({"H_0": "anything", "M_0": UP})
    obs, rewards, terms, truncs, infos = env.step({"H_0": None, "M_0": LEFT})
    assert infos["M_0"]["event"] is Event.EXIT
    # The last active agent left: every exited agent is terminated, all in the same step.
    assert terms == {"H_0": True, "M_0": True}
    assert truncs == {"H_0": False, "M_0": False}
    assert env.agents == []


def test_fixed_roster_truncates_every_agent_that_did_not_exit_at_max_cycles() -> None:
    env = make("H.@.\nM...", max_cycles=3)
    env.reset(seed=0)
    env.step({"H_0": RIGHT, "M_0": LEFT})
    env.step({"H_0": RIGHT, "M_0": LEFT})  # H_0 exits
    _, rewards, terms, truncs, infos = env.step({"H_0": 3, "M_0": LEFT})
    assert infos["M_0"]["event"] is Event.BUMP
    assert terms == {"H_0": True, "M_0": False}
    assert truncs == {"H_0": False, "M_0": True}
    assert rewards == {"H_0": 0.0, "M_0": -50.0}


def test_inactive_agents_observe_zeros_in_grid_modes_and_a_one_action_mask_with_stay() -> None:
    env = make(
        "H@.\n...", WorldEvent("join", at=2, agent_type="H", cell=(1, 0)), obs_mode="flat", allow_stay=True
    )
    obs, infos = env.reset(seed=0)
    assert env.agents == ["H_0", "H_1"]
    assert not obs["H_1"].any()
    assert obs["H_1"].dtype == np.float32
    assert infos["H_1"]["event"] is Event.INACTIVE
    assert infos["H_1"]["action_mask"].tolist() == [0, 0, 0, 0, 1]
    assert infos["H_1"]["position"].tolist() == [1, 0]  # its entry cell before it joins
    assert int(infos["H_1"]["active"]) == 0
    _, rewards, _, _, infos = env.step({"H_0": STAY, "H_1": "ignored"})
    assert rewards == {"H_0": -1.0, "H_1": 0.0}
    _, rewards, _, _, infos = env.step({"H_0": STAY})
    assert infos["H_1"]["event"] is Event.JOIN
    assert int(infos["H_1"]["active"]) == 1
    assert rewards == {"H_0": -1.0, "H_1": 0.0}
    with pytest.raises(ValueError, match=r"missing action for live agent\(s\): H_1"):
        env.step({"H_0": STAY})


def test_fixed_roster_waits_for_a_pending_join_when_nobody_is_on_the_grid() -> None:
    env = make("H@\n..", WorldEvent("join", at=3, agent_type="H", cell=(1, 0)), max_cycles=10)
    env.reset(seed=0)
    _, _, terms, _, infos = env.step({"H_0": RIGHT, "H_1": 0})
    assert infos["H_0"]["event"] is Event.EXIT
    assert terms == {"H_0": False, "H_1": False}  # H_1 can still join
    env.step({"H_0": 0, "H_1": 0})
    _, _, _, _, infos = env.step({"H_0": 0, "H_1": 0})
    assert infos["H_1"]["event"] is Event.JOIN
    _, _, terms, truncs, infos = env.step({"H_0": 0, "H_1": UP})
    assert infos["H_1"]["position"].tolist() == [0, 0]
    _, _, terms, truncs, _ = env.step({"H_0": 0, "H_1": RIGHT})
    assert terms == {"H_0": True, "H_1": True}
    assert truncs == {"H_0": False, "H_1": False}
    assert env.agents == []


def test_fixed_roster_leave_makes_the_agent_inactive_and_truncated_at_the_end() -> None:
    env = make("H..\nM.@", WorldEvent("leave", at=1, agent="M_0"), max_cycles=3)
    env.reset(seed=0)
    _, rewards, terms, truncs, infos = env.step({"H_0": RIGHT, "M_0": RIGHT})
    assert infos["M_0"]["event"] is Event.LEAVE
    assert rewards == {"H_0": -1.0, "M_0": -1.0}
    assert truncs == {"H_0": False, "M_0": False}
    _, rewards, _, _, infos = env.step({"H_0": RIGHT, "M_0": RIGHT})
    assert infos["M_0"]["event"] is Event.INACTIVE
    assert rewards["M_0"] == 0.0
    _, _, terms, truncs, _ = env.step({"H_0": DOWN, "M_0": RIGHT})  # H_0 exits in the last step
    assert terms == {"H_0": True, "M_0": False}
    assert truncs == {"H_0": False, "M_0": True}


def test_team_reward_counts_only_agents_that_took_part() -> None:
    env = make("H@\nM.", reward_mode="team", max_cycles=5)
    env.reset(seed=0)
    _, rewards, *_ = env.step({"H_0": RIGHT, "M_0": RIGHT})
    assert rewards == {"H_0": 99.0, "M_0": 99.0}
    _, rewards, *_ = env.step({"M_0": LEFT})
    assert rewards == {"H_0": 0.0, "M_0": -1.0}


def test_mask_in_obs_with_an_inactive_agent() -> None:
    env = make("H@\nM.", mask_in_obs=True)
    env.reset(seed=0)
    obs, _, _, _, infos = env.step({"H_0": RIGHT, "M_0": UP})
    obs, _, _, _, infos = env.step({"M_0": UP})
    assert obs["H_0"]["action_mask"].tolist() == [1, 0, 0, 0]
    assert obs["H_0"]["observation"] == 1
    assert "action_mask" not in infos["H_0"]
    assert env.observation_space("H_0").contains(obs["H_0"])


def test_dynamic_roster_active_info_and_removal() -> None:
    env = make("H@\nM.", roster="dynamic")
    _, infos = env.reset(seed=0)
    assert [int(i["active"]) for i in infos.values()] == [1, 1]
    _, _, terms, _, infos = env.step({"H_0": RIGHT, "M_0": UP})
    assert int(infos["H_0"]["active"]) == 0
    assert terms == {"H_0": True, "M_0": False}
    assert env.agents == ["M_0"]


def test_bad_roster() -> None:
    with pytest.raises(ValueError, match="roster must be one of dynamic, fixed; got 'open'"):
        rescue_v0.parallel_env(roster="open")


def test_aec_env_with_the_fixed_roster_and_joiners() -> None:
    scn = Scenario.from_ascii("H.@\n...", events=[WorldEvent("join", at=1, agent_type="H", cell=(1, 0))])
    aec = rescue_v0.env(scn, roster="fixed", obs_mode="position")
    aec.reset(seed=0)
    assert aec.agents == ["H_0", "H_1"]
    seen = []
    for agent in aec.agent_iter(max_iter=6):
        _, _, term, trunc, info = aec.last()
        seen.append((agent, info["event"]))
        aec.step(None if term or trunc else RIGHT)
    assert seen[:4] == [
        ("H_0", Event.NONE),
        ("H_1", Event.INACTIVE),
        ("H_0", Event.MOVE),
        ("H_1", Event.JOIN),
    ]


def test_both_rosters_play_the_same_world_step_for_step() -> None:
    """Same seed, same actions: the world (state(), positions, rewards and events of the
    agents on the grid) is the same in both rosters; only the reporting differs."""
    rng = np.random.default_rng(0)
    for trial in range(12):
        text = random_map(rng)
        known = sorted({ch.lower() for ch in text if ch.isalpha()})  # on the map or a type's own kind
        events = [
            WorldEvent("spawn", rate=0.2, count=2, target="h" if "h" in known else known[0]),
            WorldEvent("debris", rate=0.15, count=2),
            WorldEvent("open", rate=0.1, count=1),
            WorldEvent(
                "join",
                rate=0.2,
                count=2,
                agent_type=text[next(i for i, ch in enumerate(text) if ch.isupper())],
            ),
            WorldEvent(
                "leave", rate=0.1, count=1, agent=text[next(i for i, ch in enumerate(text) if ch.isupper())]
            ),
        ]
        scn = Scenario.from_ascii(text, events=events, max_cycles=25)
        dyn = rescue_v0.parallel_env(scn, obs_mode="grid", roster="dynamic")
        fix = rescue_v0.parallel_env(scn, obs_mode="grid", roster="fixed")
        dyn.reset(seed=trial)
        fix.reset(seed=trial)
        while dyn.agents:
            actions = {a: int(rng.integers(4)) for a in fix.possible_agents}
            d = dyn.step({a: actions[a] for a in dyn.agents})
            f = fix.step(actions)
            assert np.array_equal(dyn.state(), fix.state()), trial
            for a in d[1]:
                assert d[1][a] == f[1][a], (trial, a)
                assert d[4][a]["event"] == f[4][a]["event"], (trial, a)
                assert np.array_equal(d[0][a], f[0][a]), (trial, a)
            for a in set(f[1]) - set(d[1]):
                assert f[1][a] == 0.0
                assert f[4][a]["event"] is Event.INACTIVE
        if fix.agents:  # the fixed roster may go on while a join is pending
            assert any(ev.kind == "join" for ev in scn.events)
