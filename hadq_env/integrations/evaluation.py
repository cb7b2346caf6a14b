"""Library-neutral evaluation of any policy function through the Parallel API, so that every
training script compares its learned policy with a random one in the same way."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

Policy = Callable[[str, Any, Mapping[str, Any]], int]
"""A policy for evaluation: ``(agent_id, observation, info) -> action``."""


def random_agent_policy(env: ParallelEnv, seed: int = 0, *, legal_only: bool = False) -> Policy:
    """One agent's uniformly random action per call; with ``legal_only`` only among the moves
    that ``info["action_mask"]`` allows (the baseline for a learner that uses the mask)."""
    rng = np.random.default_rng(seed)

    def act(agent: str, observation: Any, info: Mapping[str, Any]) -> int:
        n = int(env.action_space(agent).n)
        if legal_only:
            legal = np.flatnonzero(np.asarray(info["action_mask"]))
            return int(rng.choice(legal))
        return int(rng.integers(n))

    return act


random_policy = random_agent_policy
"""The former name of :func:`random_agent_policy`, kept for existing scripts."""


def episode_returns(env: ParallelEnv, policy: Policy, episodes: int, seed: int = 0) -> list[dict[str, float]]:
    """Play ``episodes`` episodes with ``policy`` and return each episode's return per agent."""
    if episodes < 1:
        raise ValueError(f"episode_returns: episodes must be at least 1, got {episodes}")
    results = []
    for episode in range(episodes):
        observations, infos = env.reset(seed=seed + episode)
        totals = dict.fromkeys(env.possible_agents, 0.0)
        while env.agents:
            actions = {a: policy(a, observations[a], infos[a]) for a in env.agents}
            observations, rewards, _, _, infos = env.step(actions)
            for agent, reward in rewards.items():
                totals[agent] += float(reward)
        results.append(totals)
    return results


def summarize(returns: list[dict[str, float]]) -> dict[str, Any]:
    """Mean episode return of the team (sum over agents) and of each agent, as JSON-ready floats."""
    team = [sum(r.values()) for r in returns]
    agents = sorted(returns[0])
    return {
        "episodes": len(returns),
        "mean_return": float(np.mean(team)),
        "std_return": float(np.std(team)),
        "mean_return_per_agent": {a: float(np.mean([r[a] for r in returns])) for a in agents},
    }
