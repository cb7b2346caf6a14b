"""Tianshou (``[tianshou]`` extra): ``PettingZooEnv`` over the AEC env, whole episodes, masks.

Run by ``.ci/stages/30-integrations`` in its own venv:
``pytest -m integration tests/integration/test_tianshou.py``.

Tianshou ends an episode as soon as the agent whose turn it is reports done, and reads
action masks only from ``obs["action_mask"]``: so it takes ``roster="fixed"`` (every agent
stays until the end, all done in the same step) with ``mask_in_obs=True``. Each Tianshou step
is one agent's turn of PettingZoo's AEC cycle: ``2 * max_cycles`` turns per episode here.
"""

from __future__ import annotations

import numpy as np
import pytest

from hadq_env import rescue_v0
from hadq_env.core import RIGHT, UP, Event

pytestmark = pytest.mark.integration


def tianshou_env(scenario):
    from tianshou.env.pettingzoo_env import PettingZooEnv

    return PettingZooEnv(rescue_v0.env(scenario, roster="fixed", mask_in_obs=True))


def test_whole_episode_turn_by_turn(corridor):
    """H_0 exits at its 5th turn: the episode goes on (it is inactive: only action 0 is
    legal), and ends for both when M_0 exits."""
    env = tianshou_env(corridor)
    obs, _ = env.reset(seed=0)
    assert env.agents == ["H_0", "M_0"]
    assert obs["agent_id"] == "H_0"
    assert obs["mask"] == [False, True, False, True]  # top-left corner: right and down
    turns = [RIGHT] * 10 + [UP, UP]  # H_0, M_0, H_0, ...: RIGHT x5 each, then UP
    seen = []
    for action in turns:
        obs, rewards, terminated, truncated, info = env.step(action)
        seen.append((obs["agent_id"], list(rewards), terminated, truncated))
    # the rewards of a cycle arrive with its last turn (M_0's)
    assert seen[:2] == [("M_0", [0, 0], False, False), ("H_0", [-1.0, -1.0], False, False)]
    assert seen[9] == ("H_0", [100.0, -1.0], False, False)
    assert seen[10][0] == "M_0"
    assert seen[11] == ("H_0", [0.0, 100.0], True, False)
    assert obs["mask"] == [True, False, False, False]
    assert info["event"] == Event.INACTIVE
    assert info["active"] == 0


def collect_masked_random(scenario, episodes):
    """Random legal moves for every agent through Tianshou's Collector."""
    from tianshou.algorithm import MultiAgentOffPolicyAlgorithm
    from tianshou.algorithm.random import MARLRandomDiscreteMaskedOffPolicyAlgorithm
    from tianshou.data import Collector, CollectStats, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv

    np.random.seed(0)  # noqa: NPY002 (Tianshou's random policy draws from numpy's global generator)
    env = tianshou_env(scenario)
    policy = MultiAgentOffPolicyAlgorithm(
        algorithms=[MARLRandomDiscreteMaskedOffPolicyAlgorithm(env.action_space) for _ in env.agents],
        env=env,
    )
    buffer = VectorReplayBuffer(1000, 1)
    collector = Collector[CollectStats](policy, DummyVectorEnv([lambda: tianshou_env(scenario)]), buffer)
    collector.reset()
    return collector.collect(n_episode=episodes), buffer


def test_collector_plays_whole_episodes_with_legal_moves(corridor):
    stats, buffer = collect_masked_random(corridor, episodes=3)
    assert stats.n_collected_episodes == 3
    data = buffer.sample(0)[0]  # everything, in order
    # every turn's action is legal under the mask it was taken with
    assert all(mask[act] for mask, act in zip(data.obs.mask, data.act, strict=True))
    ends = np.flatnonzero(data.done)
    assert len(ends) == 3
    lengths = np.diff(np.concatenate([[-1], ends])).tolist()
    assert stats.lens.tolist() == lengths
    # an episode ends at the horizon (20 cycles of 2 turns) or when no agent is left active
    for end, length in zip(ends, lengths, strict=True):
        assert length % 2 == 0
        assert length == 40 or data.info.active[end] == 0


def test_dqn_per_agent_trains_with_the_masks(corridor):
    """One Tianshou training call (``run_training``) of a DQN per agent on the corridor:
    every stored action, exploration included, is legal under its stored mask.

    Tianshou's multi-agent learners take each agent's reward from the transitions of its own
    turns, and a simultaneous-move env hands the rewards of a cycle out at the last agent's
    turn: the first agent's own transitions carry reward 0 (pinned here)."""
    import torch
    from tianshou.algorithm import DQN, MultiAgentOffPolicyAlgorithm
    from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy
    from tianshou.algorithm.optim import AdamOptimizerFactory
    from tianshou.data import Collector, CollectStats, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv
    from tianshou.trainer import OffPolicyTrainerParams
    from tianshou.utils.net.common import Net

    torch.manual_seed(0)
    np.random.seed(0)  # noqa: NPY002 (DQN's exploration draws from numpy's global generator)
    torch.set_num_threads(1)
    env = tianshou_env(corridor)
    shape = env.observation_space["observation"].shape
    algorithms = []
    for _ in env.agents:
        net = Net(state_shape=shape, action_shape=env.action_space.n, hidden_sizes=[64, 64])
        policy = DiscreteQLearningPolicy(model=net, action_space=env.action_space, eps_training=0.2)
        algorithms.append(
            DQN(policy=policy, optim=AdamOptimizerFactory(lr=1e-3), gamma=0.9, target_update_freq=50)
        )
    marl = MultiAgentOffPolicyAlgorithm(algorithms=algorithms, env=env)
    buffer = VectorReplayBuffer(5000, 2)
    training = Collector[CollectStats](
        marl, DummyVectorEnv([lambda: tianshou_env(corridor)] * 2), buffer, exploration_noise=True
    )
    testing = Collector[CollectStats](marl, DummyVectorEnv([lambda: tianshou_env(corridor)]))
    training.reset()
    training.collect(n_step=200)
    result = marl.run_training(
        OffPolicyTrainerParams(
            training_collector=training,
            test_collector=testing,
            max_epochs=1,
            epoch_num_steps=400,
            collection_step_num_env_steps=20,
            test_step_num_episodes=1,
            batch_size=64,
            update_step_num_gradient_steps_per_sample=0.5,
            test_in_training=False,
            multi_agent_return_reduction=lambda returns: returns.sum(axis=-1),
        )
    )
    assert result.update_step > 0
    data = buffer.sample(0)[0]
    assert len(data) >= 600
    assert all(mask[act] for mask, act in zip(data.obs.mask, data.act, strict=True))
    first = data.obs.agent_id == "H_0"
    assert (data.rew[first, 0] == 0).all()
    assert (data.rew[~first, 0] != 0).any()

    marl.eval()
    evaluation = Collector[CollectStats](marl, DummyVectorEnv([lambda: tianshou_env(corridor)]))
    learned = float(evaluation.collect(n_episode=1, reset_before_collect=True).returns.sum())
    random_stats, _ = collect_masked_random(corridor, episodes=5)
    legal = float(random_stats.returns.sum(axis=-1).mean())
    print(f"tianshou corridor: learned {learned}, random legal {legal}")


def test_docs_example_runs(doc_examples, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for i, code in enumerate(doc_examples("tianshou")):
        exec(compile(code, f"integrations.md tianshou example {i}", "exec"), {"__name__": "__doc_example__"})
