"""The environment every deep-RL script trains and evaluates on, built from its ``Config``.

One place for the keywords, so that ``sb3_ppo``, ``rllib_ppo`` and ``torchrl_ippo`` build the
same ParallelEnv from the same flags (RLlib rebuilds it in its workers from the keywords).
"""

from __future__ import annotations

from typing import Any, Protocol

from hadq_env import rescue_v0

__all__ = ["EnvConfig", "env_kwargs", "make_env"]


class EnvConfig(Protocol):
    """What a script's ``Config`` says about its env (``obs_mode`` is optional: ``flat``)."""

    scenario: str
    max_cycles: int | None


def env_kwargs(config: EnvConfig) -> dict[str, Any]:
    """Keywords of ``rescue_v0.parallel_env``: the scenario, the observation mode (the config's
    ``obs_mode`` if it has one, else ``flat``) and ``max_cycles`` only when it is overridden."""
    kwargs: dict[str, Any] = {"scenario": config.scenario, "obs_mode": getattr(config, "obs_mode", "flat")}
    if config.max_cycles is not None:
        kwargs["max_cycles"] = config.max_cycles
    return kwargs


def make_env(config: EnvConfig) -> Any:
    return rescue_v0.parallel_env(**env_kwargs(config))
