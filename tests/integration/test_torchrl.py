"""TorchRL (``[torchrl]`` extra): PettingZooWrapper with one group per agent type, IPPO.

Run by ``.ci/stages/30-integrations`` in its own venv:
``pytest -m integration tests/integration/test_torchrl.py``.
"""

from __future__ import annotations

import json

import pytest

from hadq_env import rescue_v0, scenarios
from hadq_env.core import RIGHT, UP
from hadq_env.integrations import agent_groups, torchrl_env

pytestmark = pytest.mark.integration

THREE_TYPES = scenarios.MAPS_DIR / "large_three_types.toml"


@pytest.mark.parametrize(
    ("scenario", "groups"),
    [
        ("experiment2", {"H": ["H_0"], "M": ["M_0"]}),
        (THREE_TYPES, {"H": ["H_0"], "M": ["M_0"], "D": ["D_0"]}),
    ],
    ids=["experiment2", "three_types"],
)
def test_check_env_specs(scenario, groups):
    from torchrl.envs.utils import check_env_specs

    env = torchrl_env(rescue_v0.parallel_env(scenario))
    assert env.group_map == groups
    check_env_specs(env, seed=0)
    for group in groups:
        assert env.full_action_spec[group, "action"].space.n == 4
        assert (group, "action_mask") in env.observation_spec.keys(True)
        assert (group, "mask") in env.observation_spec.keys(True)


def scripted(plan):
    """A TorchRL policy playing ``plan[t] = {group: action}`` at step t."""
    import torch

    steps = iter(plan)

    def policy(td):
        for group, action in next(steps).items():
            td.set((group, "action"), torch.tensor([action]))
        return td

    return policy


def test_agents_finishing_at_different_times(corridor):
    """H_0 leaves at step 5, M_0 at step 6: H_0 is masked out from then on, the episode
    ends only with M_0 (``done_on_any=False``), and the actions TorchRL still sends for the
    departed H_0 are ignored by the env."""
    env = torchrl_env(rescue_v0.parallel_env(corridor))
    plan = [{"H": RIGHT, "M": RIGHT}] * 5 + [{"H": UP, "M": UP}]
    rollout = env.rollout(10, policy=scripted(plan), break_when_any_done=True)
    assert rollout.shape[0] == 6
    assert rollout["H", "mask"].flatten().tolist() == [True] * 5 + [False]
    assert rollout["M", "mask"].flatten().tolist() == [True] * 6
    assert rollout["next", "H", "reward"].sum().item() == 96.0
    assert rollout["next", "M", "reward"].sum().item() == 95.0
    assert rollout["next", "done"].flatten().tolist() == [False] * 5 + [True]
    assert rollout["next", "H", "terminated"].flatten().tolist() == [False] * 4 + [True] * 2


def test_plain_wrapper_sends_actions_for_departed_agents_which_the_env_ignores(corridor):
    """TorchRL sends an action for every agent of a group; the env ignores the departed H_0's."""
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    par = rescue_v0.parallel_env(corridor)
    env = PettingZooWrapper(par, group_map=agent_groups(par), use_mask=True, done_on_any=False)
    plan = [{"H": RIGHT, "M": RIGHT}] * 5 + [{"H": UP, "M": UP}]
    rollout = env.rollout(10, policy=scripted(plan))
    assert rollout.shape[0] == 6
    assert rollout["next", "H", "reward"].sum().item() == 96.0
    assert rollout["next", "M", "reward"].sum().item() == 95.0


def test_ippo_learns_the_corridor(corridor_toml, tmp_path, assert_beats_random):
    from baselines.deep_rl import torchrl_ippo

    out = tmp_path / "out"
    argv = ["--scenario", str(corridor_toml), "--iterations", "10", "--frames", "400"]
    argv += ["--minibatch-size", "100", "--learning-rate", "1e-3", "--eval-episodes", "5", "--out", str(out)]
    results = torchrl_ippo.main(argv)
    learned = assert_beats_random(results)
    ev = results["evaluation"]
    print(
        f"torchrl corridor: learned {learned}, random {ev['random']['mean_return']}, "
        f"random legal {ev['random_legal']['mean_return']}"
    )
    assert (out / "policy.pt").is_file()
    assert json.loads((out / "results.json").read_text()) == results


def test_docs_example_runs(doc_examples, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for i, code in enumerate(doc_examples("torchrl")):
        exec(compile(code, f"integrations.md torchrl example {i}", "exec"), {"__name__": "__doc_example__"})


def test_docs_command_runs(doc_command, tmp_path):
    doc_command("torchrl-cli", tmp_path / "out")
    assert (tmp_path / "out" / "results.json").is_file()
