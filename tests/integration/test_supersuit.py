"""SuperSuit (``[sb3]`` extra) wrappers applied to the environment as they are.

Run by ``.ci/stages/30-integrations`` in the SB3 venv:
``pytest -m integration tests/integration/test_supersuit.py``.

The corridor (conftest): ``H_0`` exits at step 5 and ``M_0`` at step 6 when both walk right
and ``M_0`` then goes up.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from hadq_env import rescue_v0
from hadq_env.core import RIGHT, UP

pytestmark = pytest.mark.integration


def test_frame_skip_repeats_actions_also_for_an_agent_that_left_meanwhile(corridor):
    """``frame_skip_v0`` reads ``env.np_random`` and sends each action dict ``n`` times: the
    second frame of the third step still holds H_0's action after its exit (ignored)."""
    import supersuit as ss

    env = ss.frame_skip_v0(rescue_v0.parallel_env(corridor), 2)
    env.reset(seed=0)
    for _ in range(2):
        _, rewards, terms, _, _ = env.step({a: RIGHT for a in env.agents})
        assert dict(rewards) == {"H_0": -2.0, "M_0": -2.0}
    _, rewards, terms, _, _ = env.step({a: RIGHT for a in env.agents})
    # frame 5: H_0 exits (+100), M_0 moves (-1); frame 6: M_0 bumps the right boundary (-50)
    assert dict(rewards) == {"H_0": 100.0, "M_0": -51.0}
    assert terms == {"H_0": True, "M_0": False}
    assert env.agents == ["M_0"]
    _, rewards, terms, _, _ = env.step({"H_0": UP, "M_0": UP})  # H_0 is gone: ignored
    assert dict(rewards) == {"M_0": 100.0}
    assert env.agents == []


def test_frame_skip_with_a_random_number_of_frames_is_seeded_by_reset(corridor):
    """``frame_skip_v0(env, (1, 3))`` draws the frame count from ``env.np_random``."""
    import supersuit as ss

    def rewards(seed: int) -> list[float]:
        env = ss.frame_skip_v0(rescue_v0.parallel_env(corridor), (1, 3))
        env.reset(seed=seed)
        return [env.step({"H_0": UP, "M_0": RIGHT})[1]["H_0"] for _ in range(6)]

    first = rewards(1)
    assert rewards(1) == first
    assert all(r in (-50.0, -100.0, -150.0) for r in first)  # 1 to 3 bumps into the boundary
    assert len({tuple(rewards(s)) for s in range(5)}) > 1


def test_frame_stack_on_grid_observations_stacks_channels(corridor):
    """``frame_stack_v2(stack_dim=0)`` on ``grid`` (channels first): 3 frames of C channels,
    oldest first; a reset fills the stack with the first observation."""
    import supersuit as ss

    plain = rescue_v0.parallel_env(corridor, obs_mode="grid")
    channels, rows, cols = plain.observation_space("H_0").shape
    assert (rows, cols) == (2, 6)
    env = ss.frame_stack_v2(rescue_v0.parallel_env(corridor, obs_mode="grid"), 3, stack_dim=0)
    assert env.observation_space("H_0").shape == (3 * channels, 2, 6)
    first, _ = env.reset(seed=0)
    plain_first, _ = plain.reset(seed=0)
    np.testing.assert_array_equal(first["H_0"], np.concatenate([plain_first["H_0"]] * 3))
    obs, *_ = env.step({"H_0": RIGHT, "M_0": RIGHT})
    plain_obs, *_ = plain.step({"H_0": RIGHT, "M_0": RIGHT})
    np.testing.assert_array_equal(obs["H_0"][: 2 * channels], np.concatenate([plain_first["H_0"]] * 2))
    np.testing.assert_array_equal(obs["H_0"][2 * channels :], plain_obs["H_0"])
    assert obs["H_0"].dtype == plain_obs["H_0"].dtype


def test_black_death_keeps_departed_agents_with_zeros_until_the_end(corridor):
    import supersuit as ss

    env = ss.black_death_v3(rescue_v0.parallel_env(corridor))
    env.reset(seed=0)
    for _ in range(4):
        _, rewards, _, _, _ = env.step({a: RIGHT for a in env.agents})
        assert rewards == {"H_0": -1.0, "M_0": -1.0}
    _, rewards, terms, _, _ = env.step({a: RIGHT for a in env.agents})
    assert rewards == {"H_0": 100.0, "M_0": -1.0}
    assert env.agents == ["H_0", "M_0"]
    assert not any(terms.values())
    obs, rewards, terms, _, _ = env.step({a: UP for a in env.agents})
    assert rewards == {"H_0": 0.0, "M_0": 100.0}
    np.testing.assert_array_equal(obs["H_0"], 0)
    # the step after the last exit ends the episode for both, with zeros
    _, rewards, terms, _, _ = env.step({a: UP for a in env.agents})
    assert rewards == {"H_0": 0.0, "M_0": 0.0}
    assert all(terms.values())
    assert env.agents == []


def test_markov_vector_env_needs_black_death_with_the_dynamic_roster(corridor):
    """Without ``black_death`` SuperSuit's vector env needs a constant agent list."""
    import supersuit as ss

    vec = ss.pettingzoo_env_to_vec_env_v1(rescue_v0.parallel_env(corridor))
    vec.reset(seed=0)
    for _ in range(4):
        vec.step(np.array([RIGHT, RIGHT]))
    with pytest.raises(AssertionError, match="does not support environments with varying numbers"):
        vec.step(np.array([RIGHT, RIGHT]))


def test_markov_vector_env_without_black_death_with_the_fixed_roster(corridor):
    """With ``roster="fixed"`` the agent list is constant: one slot per agent, H_0 inactive
    (zeros, reward 0) from the step after its exit, both terminated in the step of M_0's
    exit, then a reset."""
    import supersuit as ss

    vec = ss.pettingzoo_env_to_vec_env_v1(rescue_v0.parallel_env(corridor, roster="fixed"))
    first, _ = vec.reset(seed=0)
    for _ in range(4):
        _, rewards, terms, truncs, _ = vec.step(np.array([RIGHT, RIGHT]))
        assert rewards.tolist() == [-1.0, -1.0]
    _, rewards, terms, _, infos = vec.step(np.array([RIGHT, RIGHT]))
    assert rewards.tolist() == [100.0, -1.0]
    assert terms.tolist() == [False, False]
    obs, rewards, terms, _, infos = vec.step(np.array([UP, RIGHT]))  # M_0 bumps the boundary
    assert rewards.tolist() == [0.0, -50.0]
    np.testing.assert_array_equal(obs[0], 0)
    assert (infos[0]["active"], infos[1]["active"]) == (0, 1)
    obs, rewards, terms, truncs, _ = vec.step(np.array([UP, UP]))
    assert rewards.tolist() == [0.0, 100.0]
    assert terms.tolist() == [True, True]
    assert truncs.tolist() == [False, False]
    np.testing.assert_array_equal(obs, first)  # the vector env reset itself


def test_sb3_ppo_trains_on_the_aftershock_map_with_the_fixed_roster():
    """Agents joining late and recalled, debris, new victims: SB3 PPO trains on SuperSuit's
    vector env of the fixed roster (one shared policy, no ``black_death``)."""
    import supersuit as ss
    import torch
    from stable_baselines3 import PPO

    from hadq_env import scenarios
    from hadq_env.integrations import episode_returns, random_agent_policy, summarize

    torch.set_num_threads(1)
    aftershock = scenarios.MAPS_DIR / "aftershock.toml"
    vec = ss.pettingzoo_env_to_vec_env_v1(rescue_v0.parallel_env(aftershock, roster="fixed"))
    venv = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
    assert venv.num_envs == 6  # H_0, M_0 and the late H_1, in 2 copies
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, learning_rate=1e-3)
    model.learn(3072)
    assert model.num_timesteps == 3072

    env = rescue_v0.parallel_env(aftershock, roster="fixed")

    def greedy(agent, observation, info):
        return int(model.predict(observation, deterministic=True)[0])

    learned = summarize(episode_returns(env, greedy, episodes=2))["mean_return"]
    uniform = summarize(episode_returns(env, random_agent_policy(env), episodes=2))["mean_return"]
    legal = summarize(episode_returns(env, random_agent_policy(env, legal_only=True), episodes=2))[
        "mean_return"
    ]
    print(f"sb3 aftershock (fixed roster): learned {learned}, random {uniform}, random legal {legal}")


def test_uppercase_agent_ids_and_the_lowercase_name_convention(corridor):
    """Agent ids are ``<TYPE>_<n>`` with the type letter of the map (``H_0``): PettingZoo's
    recommended ``[a-z]+_[0-9]+`` pattern does not match them. ``api_test`` passes with one
    naming warning per agent, and ``agent_indicator_v0(type_only=True)`` refuses the ids;
    ``type_only=False`` (one indicator per agent) works."""
    import supersuit as ss
    from pettingzoo.test import api_test

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        api_test(rescue_v0.env(corridor), num_cycles=10)
    naming = [w for w in caught if "<descriptor>_<number>" in str(w.message)]
    assert len(naming) == 2
    with pytest.raises(AssertionError, match="must follow the `<type>_<n>` format"):
        ss.agent_indicator_v0(rescue_v0.parallel_env(corridor), type_only=True)
    env = ss.agent_indicator_v0(rescue_v0.parallel_env(corridor), type_only=False)
    size = rescue_v0.parallel_env(corridor).observation_space("H_0").shape[0]
    assert env.observation_space("H_0").shape == (size + 2,)
