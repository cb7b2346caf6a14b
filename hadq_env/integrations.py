"""Small adapters between the rescue environment and MARL libraries (``docs/integrations.md``).

The environment itself follows the PettingZoo Parallel API; these helpers cover the few
places where a library's PettingZoo bridge and the environment do not meet on their own:

- :func:`agent_type`, :func:`agent_groups`, :func:`policy_mapping_fn`: one policy or group
  per agent type, read from the agent id prefix (``"H_0"`` -> ``"H"``).
- :func:`torchrl_env`: TorchRL's ``PettingZooWrapper`` with one group per agent type, masks
  and whole episodes (``done_on_any=False``).
- :func:`sb3_vec_env`: SuperSuit's ``concat_vec_envs_v1`` has no ``seed()``, which
  Stable-Baselines3 >= 2 calls when a model gets ``seed=...``; the returned vector env has one.
- :func:`rllib_env`: an RLlib env creator (``register_env``) taking ``rescue_v0`` keywords.
- :func:`benchmarl_task`: a BenchMARL task (one group per agent type, action masks, whole
  episodes) for ``benchmarl.experiment.Experiment``.
- :func:`episode_returns`, :func:`random_policy`, :func:`summarize`: library-neutral
  evaluation of any policy function through the Parallel API, so that every training
  script compares its learned policy with a random one in the same way.

No MARL library is imported at module import time: each helper imports what it needs, and
a missing one is a ``DependencyNotInstalled`` naming the extra to install
(``pip install "hadq-env[torchrl]"``, ``[sb3]``, ``[rllib]``, ``[benchmarl]``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from pettingzoo import ParallelEnv

from hadq_env.extras import require

if TYPE_CHECKING:
    from hadq_env.env import RescueParallelEnv

__all__ = [
    "agent_groups",
    "agent_type",
    "benchmarl_task",
    "episode_returns",
    "policy_mapping_fn",
    "random_policy",
    "rllib_env",
    "sb3_vec_env",
    "summarize",
    "torchrl_env",
]


def agent_type(agent_id: str) -> str:
    """The agent type of an id: ``"H_0"`` -> ``"H"`` (ids are ``"{type}_{i}"``)."""
    kind, sep, index = agent_id.rpartition("_")
    if not sep or not kind or not index.isdigit():
        raise ValueError(f"agent id {agent_id!r} is not of the form '<type>_<index>'")
    return kind


def agent_groups(env: ParallelEnv) -> dict[str, list[str]]:
    """Agents grouped by type, in ``possible_agents`` order: ``{"H": ["H_0"], "M": ["M_0"]}``.
    This is TorchRL's ``group_map`` with one group per agent type."""
    groups: dict[str, list[str]] = {}
    for agent in env.possible_agents:
        groups.setdefault(agent_type(agent), []).append(agent)
    return groups


def policy_mapping_fn(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """RLlib's ``policy_mapping_fn``: the module id of an agent is its type (``"H_1"`` -> ``"H"``)."""
    return agent_type(agent_id)


def torchrl_env(env: ParallelEnv, **kwargs: Any) -> Any:
    """A TorchRL ``PettingZooWrapper`` with one group per agent type, ``use_mask=True``,
    ``done_on_any=False`` (an episode ends when every agent is done) and categorical
    actions; ``kwargs`` go to the wrapper (e.g. ``device``, ``return_state``)."""
    require("torchrl", "torchrl_env", "torchrl", "tensordict")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    options: dict[str, Any] = {
        "group_map": agent_groups(env),
        "use_mask": True,
        "done_on_any": False,
        "categorical_actions": True,
    }
    options.update(kwargs)
    return PettingZooWrapper(env, **options)


def sb3_vec_env(env: ParallelEnv, n_copies: int = 1) -> Any:
    """A Stable-Baselines3 ``VecEnv`` with one sub-environment per agent per copy (one shared
    policy), built with SuperSuit: ``black_death_v3`` (finished agents see zeros and get 0
    until the episode ends), ``pettingzoo_env_to_vec_env_v1`` and ``concat_vec_envs_v1``.

    Unlike SuperSuit's own ``base_class="stable_baselines3"`` result, the returned env has
    a working ``seed()`` (SB3 calls it for ``PPO(..., seed=...)``): the seed is passed to the
    next ``reset``, as SB3's own vector envs do."""
    require("sb3", "sb3_vec_env", "supersuit", "stable_baselines3")
    import supersuit as ss

    if n_copies < 1:
        raise ValueError(f"sb3_vec_env: n_copies must be at least 1, got {n_copies}")
    vec = ss.pettingzoo_env_to_vec_env_v1(ss.black_death_v3(env))
    concat = ss.concat_vec_envs_v1(vec, n_copies, num_cpus=0, base_class="gymnasium")
    return _seedable_sb3_wrapper()(concat)


def _seedable_sb3_wrapper() -> type:
    """SuperSuit's SB3 wrapper with ``seed()`` stored for the next reset (defined lazily so
    that importing this module does not need SuperSuit or SB3)."""
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class SeedableSB3VecEnv(SB3VecEnvWrapper):
        _next_seed: int | None = None

        def seed(self, seed: int | None = None) -> list[int | None]:
            self._next_seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
            if seed is None:
                seed, self._next_seed = self._next_seed, None
            observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
            return observations

    return SeedableSB3VecEnv


def rllib_env(config: Mapping[str, Any] | None = None) -> Any:
    """An RLlib env creator: ``register_env("hadq_rescue", rllib_env)``; the ``env_config``
    holds ``rescue_v0.parallel_env`` keywords (``scenario``, ``obs_mode``, ``max_cycles``...).
    RLlib's ``ParallelPettingZooEnv`` reads the agent ids at construction (it resets once)."""
    require("rllib", "rllib_env", "ray.rllib")
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(_make_env(dict(config or {})))


def benchmarl_task(**env_kwargs: Any) -> Any:
    """A BenchMARL task for ``Experiment(task=...)``: ``env_kwargs`` are
    ``rescue_v0.parallel_env`` keywords (``scenario``, ``obs_mode``, ``roster``...).

    Each environment is TorchRL's ``PettingZooWrapper`` (as in :func:`torchrl_env`: one
    group per agent type, ``done_on_any=False`` so an episode lasts until every agent is
    done) and the infos' ``action_mask`` as each group's mask. Discrete actions only;
    centralised critics (MAPPO) see the agents' observations, not ``state()``."""
    require("benchmarl", "benchmarl_task", "benchmarl")
    return _benchmarl_task_class()("rescue", dict(env_kwargs))


def _rebuild_benchmarl_task(config: dict[str, Any]) -> Any:
    """Unpickles a :func:`benchmarl_task` (BenchMARL pickles the task of an experiment)."""
    return benchmarl_task(**config)


@functools.cache
def _benchmarl_task_class() -> type:
    """BenchMARL's PettingZoo task class adapted to this env (defined lazily, once, so that
    importing this module does not need BenchMARL; pickled by its config)."""
    from benchmarl.environments.pettingzoo.common import PettingZooClass

    class RescueTask(PettingZooClass):
        def __reduce__(self) -> tuple[Any, ...]:
            return (_rebuild_benchmarl_task, (dict(self.config),))

        def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any) -> Any:
            config = dict(self.config)
            return lambda: torchrl_env(_make_env(config), device=device, seed=seed)

        def supports_continuous_actions(self) -> bool:
            return False

        def supports_discrete_actions(self) -> bool:
            return True

        def has_state(self) -> bool:  # state() is a (channels, rows, cols) grid; MLPs need flat
            return False

        def has_render(self, env: Any) -> bool:
            return False

        def max_steps(self, env: Any) -> int:
            return _make_env(dict(self.config)).max_cycles

        @staticmethod
        def env_name() -> str:
            return "hadq_rescue"

    return RescueTask


def _make_env(kwargs: dict[str, Any]) -> RescueParallelEnv:
    from hadq_env import rescue_v0

    return rescue_v0.parallel_env(**kwargs)


# ---------------------------------------------------------------------- evaluation

Policy = Callable[[str, Any, Mapping[str, Any]], int]
"""A policy for evaluation: ``(agent_id, observation, info) -> action``."""


def random_policy(env: ParallelEnv, seed: int = 0, *, legal_only: bool = False) -> Policy:
    """Uniformly random actions; with ``legal_only`` only among the moves that
    ``info["action_mask"]`` allows (the baseline for a learner that uses the mask)."""
    rng = np.random.default_rng(seed)

    def act(agent: str, observation: Any, info: Mapping[str, Any]) -> int:
        n = int(env.action_space(agent).n)
        if legal_only:
            legal = np.flatnonzero(np.asarray(info["action_mask"]))
            return int(rng.choice(legal))
        return int(rng.integers(n))

    return act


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
