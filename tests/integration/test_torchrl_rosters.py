"""TorchRL (``[torchrl]`` extra) with nothing but its own ``PettingZooWrapper``: which roster
each of its paths needs.

Run by ``.ci/stages/30-integrations`` in the TorchRL venv:
``pytest -m integration tests/integration/test_torchrl_rosters.py``.

- Parallel, plain (no ``use_mask``): needs a constant agent list, ``roster="fixed"``.
- AEC (``parallel=False``, TorchRL requires ``use_mask=True``): whole episodes with
  ``roster="fixed"``; with agents leaving mid-episode TorchRL 0.15 passes the departed agent's
  group action to PettingZoo's AEC env, which only accepts ``None`` for a done agent.
"""

from __future__ import annotations

import pytest

from hadq_env import rescue_v0, scenarios
from hadq_env.core import RIGHT, UP

pytestmark = pytest.mark.integration

AFTERSHOCK = scenarios.MAPS_DIR / "aftershock.toml"
PLAN = [RIGHT] * 5 + [UP]  # H_0 exits at step 5, M_0 at step 6 (conftest)


def scripted(env, actions):
    """A TorchRL policy setting every agent's action to ``actions[t]`` at call t."""
    import torch

    steps = iter(actions)

    def policy(td):
        action = next(steps)
        for group in env.group_map:
            td.set((group, "action"), torch.full(env.full_action_spec[group, "action"].shape, action))
        return td

    return policy


def test_plain_parallel_wrapper_plays_whole_episodes_with_the_fixed_roster(corridor):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    env = PettingZooWrapper(rescue_v0.parallel_env(corridor, roster="fixed"), done_on_any=False)
    assert env.group_map == {"H": ["H_0"], "M": ["M_0"]}  # TorchRL groups by the id prefix
    check_env_specs(env, seed=0)
    rollout = env.rollout(10, policy=scripted(env, PLAN * 2))
    assert rollout.shape[0] == 6
    assert rollout["next", "done"].flatten().tolist() == [False] * 5 + [True]
    assert rollout["next", "H", "reward"].flatten().tolist() == [-1.0] * 4 + [100.0, 0.0]
    assert rollout["next", "M", "reward"].flatten().tolist() == [-1.0] * 5 + [100.0]
    # H_0 is inactive after its exit, and both are terminated together at the end
    assert rollout["next", "H", "info", "active"].flatten().tolist() == [1.0] * 4 + [0.0, 0.0]
    assert rollout["next", "H", "terminated"].flatten().tolist() == [False] * 5 + [True]


def test_plain_parallel_wrapper_refuses_agents_leaving_with_the_dynamic_roster(corridor):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    env = PettingZooWrapper(rescue_v0.parallel_env(corridor), done_on_any=False)
    with pytest.raises(ValueError, match="Dead agents found in the environment"):
        env.rollout(10, policy=scripted(env, PLAN))


def test_plain_parallel_wrapper_on_the_aftershock_map():
    """Agents joining late and being recalled, debris and new victims: specs hold and a
    random episode runs to the horizon with one group per type (``H_0``, ``H_1`` -> ``H``)."""
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    env = PettingZooWrapper(rescue_v0.parallel_env(AFTERSHOCK, roster="fixed"), done_on_any=False)
    assert env.group_map == {"H": ["H_0", "H_1"], "M": ["M_0"]}
    check_env_specs(env, seed=0)
    rollout = env.rollout(200)
    assert rollout.shape[0] == 150
    active = rollout["next", "H", "info", "active"]
    assert active[:, 1].tolist()[:24] == [0.0] * 24  # H_1 joins at step 25


def test_aec_wrapper_plays_whole_episodes_with_the_fixed_roster(corridor):
    """One TorchRL step per AEC turn: H_0, M_0, H_0, ... (12 turns = 6 cycles); TorchRL's AEC
    path makes one group per agent."""
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    env = PettingZooWrapper(rescue_v0.env(corridor, roster="fixed"), use_mask=True, done_on_any=False)
    check_env_specs(env, seed=0)
    turns = [a for a in PLAN for _ in range(2)]
    rollout = env.rollout(20, policy=scripted(env, turns))
    assert rollout.shape[0] == 12
    assert rollout["next", "done"].flatten().tolist() == [False] * 11 + [True]
    assert rollout["next", "H_0", "reward"].sum().item() == 96.0
    assert rollout["next", "M_0", "reward"].sum().item() == 95.0


def test_aec_wrapper_with_the_dynamic_roster_sends_an_action_for_a_departed_agent(corridor):
    """TorchRL's bug, pinned: after H_0's exit its turn comes with its group's action, and
    the AEC env refuses it: a done agent's action is ``None``."""
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    env = PettingZooWrapper(rescue_v0.env(corridor), use_mask=True, done_on_any=False)
    turns = [a for a in PLAN for _ in range(2)]
    with pytest.raises(ValueError, match=r"action for agent 'H_0', which is done \(terminated\): pass None"):
        env.rollout(20, policy=scripted(env, turns))
