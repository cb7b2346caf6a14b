"""The library-free parts of ``hadq_env.integrations`` (part of the default test suite)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hadq_env import Scenario, rescue_v0, scenarios
from hadq_env.core import DOWN, RIGHT, UP
from hadq_env.integrations import (
    agent_groups,
    agent_type,
    episode_returns,
    policy_mapping_fn,
    random_agent_policy,
    random_policy,
    summarize,
)


def test_agent_type_reads_the_id_prefix():
    assert agent_type("H_0") == "H"
    assert agent_type("M_12") == "M"
    assert policy_mapping_fn("D_3", None, worker=None) == "D"


@pytest.mark.parametrize("bad", ["H", "H_", "_0", "H_x", ""])
def test_agent_type_rejects_ids_without_an_index(bad):
    with pytest.raises(ValueError, match=f"agent id {bad!r} is not of the form"):
        agent_type(bad)


def test_agent_groups_one_group_per_type_in_reading_order():
    env = rescue_v0.parallel_env(scenarios.MAPS_DIR / "large_three_types.toml")
    assert agent_groups(env) == {"H": ["H_0"], "M": ["M_0"], "D": ["D_0"]}
    two_each = Scenario.from_ascii("HM..\n....\nMH.@")
    assert agent_groups(rescue_v0.parallel_env(two_each)) == {"H": ["H_0", "H_1"], "M": ["M_0", "M_1"]}


def test_the_env_ignores_actions_of_departed_agents_only(corridor):
    """What a ``LiveActions`` wrapper once did for the libraries, the env now does itself."""
    env = rescue_v0.parallel_env(corridor)
    env.reset(seed=0)
    for _ in range(5):
        _, rewards, terms, _, _ = env.step({"H_0": RIGHT, "M_0": RIGHT})
    assert terms == {"H_0": True, "M_0": False}
    assert env.agents == ["M_0"]
    _, rewards, terms, _, _ = env.step({"H_0": DOWN, "M_0": UP})  # H_0 has left: dropped
    assert rewards == {"M_0": 100.0}
    assert terms == {"M_0": True}
    env.reset(seed=0)
    with pytest.raises(ValueError, match="'X_0', which is not an agent of this env"):
        env.step({"H_0": RIGHT, "M_0": RIGHT, "X_0": RIGHT})


def test_episode_returns_of_a_scripted_optimal_policy(corridor):
    """The corridor's optimum (conftest): H_0 right x5 (96), M_0 right x5 then up (95)."""
    env = rescue_v0.parallel_env(corridor)

    def optimal(agent, observation, info):
        _, col = info["position"]
        return RIGHT if col < 5 else UP

    returns = episode_returns(env, optimal, episodes=2)
    assert returns == [{"H_0": 96.0, "M_0": 95.0}] * 2
    assert summarize(returns) == {
        "episodes": 2,
        "mean_return": 191.0,
        "std_return": 0.0,
        "mean_return_per_agent": {"H_0": 96.0, "M_0": 95.0},
    }


def test_random_policies_are_seeded_and_legal_only_never_bumps(corridor):
    env = rescue_v0.parallel_env(corridor)
    first = episode_returns(env, random_agent_policy(env, 3), episodes=3)
    assert episode_returns(env, random_agent_policy(env, 3), episodes=3) == first
    bumps = []

    def legal_checked(agent, observation, info):
        action = legal(agent, observation, info)
        bumps.append(not info["action_mask"][action])
        return action

    legal = random_agent_policy(env, 3, legal_only=True)
    episode_returns(env, legal_checked, episodes=3)
    assert bumps
    assert not any(bumps)
    assert np.mean([sum(r.values()) for r in first]) < -100  # uniform random bumps a lot


def test_the_former_random_policy_names_still_import():
    from hadq_env import record

    assert random_policy is random_agent_policy
    assert record.random_policy is record.random_joint_policy


def test_episode_returns_needs_an_episode(corridor):
    env = rescue_v0.parallel_env(corridor)
    with pytest.raises(ValueError, match="episodes must be at least 1, got 0"):
        episode_returns(env, random_agent_policy(env), episodes=0)


def test_importing_the_package_imports_no_marl_library():
    """Each library is imported by the helper that needs it, after its checks (a fresh
    interpreter, since other tests may have imported the libraries already)."""
    libraries = ("torch", "torchrl", "tensordict", "ray", "stable_baselines3", "supersuit", "benchmarl")
    code = f"import sys, hadq_env.integrations; print([m for m in {libraries!r} if m in sys.modules])"
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
