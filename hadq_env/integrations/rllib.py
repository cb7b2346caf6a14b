"""Ray RLlib: the env creator and the policy mapping. RLlib's env needs no subclass here, so
this module imports Ray only inside :func:`rllib_env`, and importing it needs no Ray."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hadq_env import rescue_v0
from hadq_env.extras import require
from hadq_env.integrations.agents import agent_type


def policy_mapping_fn(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """RLlib's ``policy_mapping_fn``: the module id of an agent is its type (``"H_1"`` -> ``"H"``)."""
    return agent_type(agent_id)


def rllib_env(config: Mapping[str, Any] | None = None) -> Any:
    """An RLlib env creator: ``register_env("hadq_rescue", rllib_env)``; the ``env_config``
    holds ``rescue_v0.parallel_env`` keywords (``scenario``, ``obs_mode``, ``max_cycles``...).
    RLlib's ``ParallelPettingZooEnv`` reads the agent ids at construction (it resets once)."""
    require("rllib", "rllib_env", "ray.rllib")
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(rescue_v0.parallel_env(**dict(config or {})))
