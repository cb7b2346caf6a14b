"""Conventions that client libraries rely on (hadq_env/rescue_v0.md): ignored actions for agents
that are not live, ``env.np_random`` seeded from the reset seed, and ``mask_in_obs``."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from hadq_env import Event, Scenario, rescue_v0
from tests.helpers import DOWN, RIGHT, UP

MAP = """
H.#.
..M@
"""


def test_np_random_is_seeded_from_the_reset_seed_and_continues_without_one() -> None:
    env = rescue_v0.parallel_env(Scenario.from_ascii(MAP))
    assert env.np_random is None
    env.reset(seed=7)
    assert isinstance(env.np_random, np.random.Generator)
    first = env.np_random.integers(1 << 30, size=3).tolist()
    env.reset(seed=7)
    assert env.np_random.integers(1 << 30, size=3).tolist() == first
    generator = env.np_random
    env.reset()  # no seed: the same generator goes on
    assert env.np_random is generator


def test_np_random_without_any_seed_is_made_at_the_first_reset() -> None:
    env = rescue_v0.parallel_env(Scenario.from_ascii(MAP))
    env.reset()
    assert isinstance(env.np_random, np.random.Generator)


def test_aec_env_exposes_np_random_of_the_parallel_env() -> None:
    aec = rescue_v0.env(Scenario.from_ascii(MAP))
    aec.reset(seed=3)
    assert isinstance(aec.unwrapped.np_random, np.random.Generator)  # what frame_skip reads
    first = aec.unwrapped.np_random.integers(1 << 30)
    aec.reset(seed=3)
    assert aec.unwrapped.np_random.integers(1 << 30) == first


def test_mask_in_obs_puts_the_mask_in_a_dict_observation_and_not_in_the_infos() -> None:
    env = rescue_v0.parallel_env(Scenario.from_ascii(MAP), obs_mode="position", mask_in_obs=True)
    space = env.observation_space("H_0")
    assert space is env.observation_space("M_0")
    assert isinstance(space, spaces.Dict)
    assert space["observation"] == spaces.Discrete(8)
    assert space["action_mask"] == spaces.Box(0, 1, (4,), np.int8)
    obs, infos = env.reset(seed=0)
    assert obs["H_0"]["observation"] == 0
    assert obs["H_0"]["action_mask"].tolist() == [0, 1, 0, 1]
    assert obs["H_0"]["action_mask"].dtype == np.int8
    assert obs["M_0"]["action_mask"].tolist() == [0, 0, 1, 1]
    assert "action_mask" not in infos["H_0"]
    obs, _, _, _, infos = env.step({"H_0": RIGHT, "M_0": UP})
    assert obs["H_0"]["observation"] == 1
    assert obs["H_0"]["action_mask"].tolist() == [0, 1, 1, 0]
    assert infos["M_0"]["event"] == Event.BUMP
    assert "action_mask" not in infos["M_0"]
    assert all(space.contains(o) for o in obs.values())


def test_mask_in_obs_keeps_the_observation_dtype() -> None:
    env = rescue_v0.parallel_env(Scenario.from_ascii(MAP), obs_mode="flat", mask_in_obs=True)
    obs, _ = env.reset(seed=0)
    assert obs["H_0"]["observation"].dtype == np.float32
    assert env.observation_space("H_0").contains(obs["H_0"])
    obs, *_ = env.step({"H_0": DOWN, "M_0": RIGHT})
    assert obs["H_0"]["action_mask"].tolist() == [1, 0, 0, 1]


def test_mask_in_obs_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="mask_in_obs must be True or False, got 1"):
        rescue_v0.parallel_env(Scenario.from_ascii(MAP), mask_in_obs=1)
