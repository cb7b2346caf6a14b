"""AgileRL (``[agilerl]`` extra): its own vectorised PettingZoo loop and MADDPG, unwrapped.

Run by ``.ci/stages/30-integrations`` in its own venv:
``pytest -m integration tests/integration/test_agilerl.py``.

AgileRL's ``AsyncPettingZooVecEnv`` steps every sub-env with an action for every possible
agent, also for one that has already left through the exit (the env ignores it), fills the
departed agent's rewards with NaN, and resets a sub-env as soon as all agents of one step are
done. Action masks are read from ``infos[a]["action_mask"]`` (the default ``mask_in_obs=False``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hadq_env import rescue_v0, scenarios
from hadq_env.core import RIGHT, UP
from hadq_env.integrations import episode_returns, random_agent_policy, summarize

pytestmark = pytest.mark.integration

CORRIDOR = scenarios.MAPS_DIR / "corridor.toml"


def test_documented_vector_loop_with_random_actions(corridor):
    """AgileRL's documented loop: random actions for ``env.agents`` of the vector env, whole
    episodes, automatic resets; every reward is finite except a departed agent's (NaN)."""
    from agilerl.utils.utils import make_multi_agent_vect_envs

    env = make_multi_agent_vect_envs(rescue_v0.parallel_env, num_envs=2, scenario=corridor)
    try:
        obs, info = env.reset(seed=0)
        assert env.agents == ["H_0", "M_0"]
        assert obs["H_0"].shape == (2, *rescue_v0.parallel_env(corridor).observation_space("H_0").shape)
        assert info["H_0"]["action_mask"].shape == (2, 4)
        finished = 0
        for _ in range(100):  # max_cycles is 20: at least 5 whole episodes per sub-env
            actions = {agent: env.action_space(agent).sample() for agent in env.agents}
            obs, reward, terminated, truncated, info = env.step(actions)
            for agent in env.agents:
                gone = np.isnan(reward[agent])
                assert np.isfinite(reward[agent][~gone]).all()
                assert np.isnan(terminated[agent][gone]).all()
            done = [
                np.nan_to_num(terminated[a], nan=1).astype(bool) | np.nan_to_num(truncated[a]).astype(bool)
                for a in env.agents
            ]
            finished += int(np.logical_and.reduce(done).sum())
        assert finished >= 10
    finally:
        env.close()


def test_agents_finishing_at_different_times(corridor):
    """H_0 exits at step 5, M_0 at step 6: AgileRL still sends H_0 an action at step 6 (ignored),
    reports NaN for it, and resets the sub-env after M_0's exit."""
    from agilerl.utils.utils import make_multi_agent_vect_envs

    env = make_multi_agent_vect_envs(rescue_v0.parallel_env, num_envs=2, scenario=corridor)
    try:
        env.reset(seed=0)
        for _ in range(4):
            _, reward, terminated, _, _ = env.step({a: np.array([RIGHT, RIGHT]) for a in env.agents})
            assert reward["H_0"].tolist() == reward["M_0"].tolist() == [-1.0, -1.0]
        _, reward, terminated, _, _ = env.step({a: np.array([RIGHT, RIGHT]) for a in env.agents})
        assert reward["H_0"].tolist() == [100.0, 100.0]
        assert terminated["H_0"].tolist() == [True, True]
        assert terminated["M_0"].tolist() == [False, False]
        _, reward, terminated, _, info = env.step({a: np.array([UP, UP]) for a in env.agents})
        assert np.isnan(reward["H_0"]).all()
        assert reward["M_0"].tolist() == [100.0, 100.0]
        assert terminated["M_0"].tolist() == [True, True]
        # the sub-envs were reset: H_0 is back at the top left, where UP bumps the boundary
        assert [tuple(p) for p in info["H_0"]["position"]] == [(0, 0), (0, 0)]
        _, reward, _, _, _ = env.step({a: np.array([UP, UP]) for a in env.agents})
        assert reward["H_0"].tolist() == [-50.0, -50.0]
    finally:
        env.close()


def test_maddpg_learns_the_corridor_map():
    """MADDPG trained by AgileRL's own ``train_multi_agent_off_policy`` on the corridor map
    (targets on the way), evaluated greedily against random and random-legal policies."""
    import torch
    from agilerl.algorithms import MADDPG
    from agilerl.components.replay_buffer import ReplayBuffer
    from agilerl.training.train_multi_agent_off_policy import train_multi_agent_off_policy
    from agilerl.utils.utils import make_multi_agent_vect_envs

    torch.manual_seed(0)
    torch.set_num_threads(1)
    num_envs = 4
    env = make_multi_agent_vect_envs(rescue_v0.parallel_env, num_envs=num_envs, scenario=CORRIDOR)
    try:
        env.reset(seed=0)
        algo = MADDPG(
            observation_spaces=[env.single_observation_space(a) for a in env.agents],
            action_spaces=[env.single_action_space(a) for a in env.agents],
            agent_ids=env.agents,
            vect_noise_dim=num_envs,
            net_config={"latent_dim": 64, "encoder_config": {"hidden_size": [64]}},
            batch_size=128,
            lr_actor=1e-3,
            lr_critic=1e-3,
            learn_step=4,
            gamma=0.95,
        )
        train_multi_agent_off_policy(
            env,
            "rescue_v0",
            "MADDPG",
            [algo],
            ReplayBuffer(20_000),
            max_steps=4000,
            evo_steps=1000,
            verbose=False,
        )
    finally:
        env.close()

    algo.set_training_mode(False)

    def greedy(agent, observation, info):
        actions, _ = algo.get_action(
            {agent: observation[None]}, infos={agent: {"action_mask": info["action_mask"][None]}}
        )
        return int(np.asarray(actions[agent]).ravel()[0])

    single = rescue_v0.parallel_env(CORRIDOR)
    learned = summarize(episode_returns(single, greedy, episodes=5))["mean_return"]
    uniform = summarize(episode_returns(single, random_agent_policy(single), episodes=5))["mean_return"]
    legal = summarize(episode_returns(single, random_agent_policy(single, legal_only=True), episodes=5))[
        "mean_return"
    ]
    print(f"agilerl corridor: learned {learned}, random {uniform}, random legal {legal}")
    assert not math.isnan(learned)
    assert learned >= legal + 75
    assert learned >= uniform + 500


def test_docs_example_runs(doc_examples, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for i, code in enumerate(doc_examples("agilerl")):
        exec(compile(code, f"integrations.md agilerl example {i}", "exec"), {"__name__": "__doc_example__"})
