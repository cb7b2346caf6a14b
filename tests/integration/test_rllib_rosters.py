"""Ray RLlib (``[rllib]`` extra) with ``roster="fixed"`` on the aftershock map.

Run by ``.ci/stages/30-integrations`` in the RLlib venv:
``pytest -m integration tests/integration/test_rllib_rosters.py``.
"""

from __future__ import annotations

import math

import pytest

from hadq_env import scenarios
from hadq_env.core import RIGHT, UP
from hadq_env.integrations import policy_mapping_fn, rllib_env

pytestmark = pytest.mark.integration

AFTERSHOCK = scenarios.MAPS_DIR / "aftershock.toml"


def test_fixed_roster_keeps_every_agent_until_the_end(corridor):
    """All agents stay in RLlib's dicts (the departed H_0 inactive, reward 0) and are done
    together when M_0 leaves."""
    env = rllib_env({"scenario": corridor, "roster": "fixed"})
    env.reset(seed=0)
    for _ in range(5):
        obs, rewards, terminateds, _, infos = env.step({"H_0": RIGHT, "M_0": RIGHT})
    assert rewards == {"H_0": 100.0, "M_0": -1.0}
    assert terminateds == {"H_0": False, "M_0": False, "__all__": False}
    obs, rewards, terminateds, truncateds, infos = env.step({"H_0": UP, "M_0": UP})
    assert sorted(obs) == ["H_0", "M_0"]
    assert rewards == {"H_0": 0.0, "M_0": 100.0}
    assert infos["H_0"]["active"] == 0
    assert terminateds == {"H_0": True, "M_0": True, "__all__": True}
    assert truncateds["__all__"] is False


def test_ppo_trains_on_the_aftershock_map_with_the_fixed_roster():
    """A late joiner (H_1) and a recall (M_0): one RLModule per type, whole 150-step episodes."""
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        register_env("hadq_rescue", rllib_env)
        config = (
            PPOConfig()
            .environment("hadq_rescue", env_config={"scenario": AFTERSHOCK, "roster": "fixed"})
            .multi_agent(policies={"H", "M"}, policy_mapping_fn=policy_mapping_fn)
            .rl_module(
                rl_module_spec=MultiRLModuleSpec(rl_module_specs={"H": RLModuleSpec(), "M": RLModuleSpec()})
            )
            .env_runners(num_env_runners=0)
            .training(train_batch_size_per_learner=300, minibatch_size=150, lr=1e-3)
        )
        algo = config.build_algo()
        returns = [algo.train()["env_runners"]["episode_return_mean"]]  # 2 whole episodes
        algo.stop()
    finally:
        ray.shutdown()
    assert all(not math.isnan(r) for r in returns)
    print(f"rllib aftershock (fixed roster): episode return mean {returns[0]}")
