"""Small adapters between the rescue environment and MARL libraries (``docs/integrations.md``).

The environment itself follows the PettingZoo Parallel API; these helpers cover the few
places where a library's PettingZoo bridge and the environment do not meet on their own:

- :func:`agent_type`, :func:`agent_groups`, :func:`policy_mapping_fn`: one policy or group
  per agent type, read from the agent id prefix (``"H_0"`` -> ``"H"``).
- :func:`torchrl_env`: TorchRL's ``PettingZooWrapper`` with one group per agent type, masks
  and whole episodes (``done_on_any=False``).
- :func:`torchrl_vector_env`: a TorchRL ``EnvBase`` over the batched
  :class:`~hadq_env.vector.RescueVectorEnv` (``batch_size=[num_envs]``, the same groups);
  :func:`benchmarl_vector_task`, a BenchMARL task over it.
- :func:`sb3_vec_env`: SuperSuit's ``concat_vec_envs_v1`` has no ``seed()``, which
  Stable-Baselines3 >= 2 calls when a model gets ``seed=...``; the returned vector env has one.
- :func:`rllib_env`: an RLlib env creator (``register_env``) taking ``rescue_v0`` keywords.
- :func:`benchmarl_task`: a BenchMARL task (one group per agent type, action masks, whole
  episodes) for ``benchmarl.experiment.Experiment``.
- :func:`episode_returns`, :func:`random_agent_policy`, :func:`summarize`: library-neutral
  evaluation of any policy function through the Parallel API, so that every training
  script compares its learned policy with a random one in the same way
  (``random_policy`` is the former name of ``random_agent_policy``).

The package, by library: :mod:`~hadq_env.integrations.agents` (agent types and groups) and
:mod:`~hadq_env.integrations.evaluation` need no MARL library;
:mod:`~hadq_env.integrations.rllib` imports Ray inside :func:`rllib_env`;
:mod:`~hadq_env.integrations.torchrl`, :mod:`~hadq_env.integrations.sb3` and
:mod:`~hadq_env.integrations.benchmarl` subclass their library's classes, so they import it
at their top, and only the functions below import them. No MARL library is imported at
package import time: a function here checks its arguments first, then its library, and a
missing one is a ``DependencyNotInstalled`` naming the extra to install
(``pip install "hadq-env[torchrl]"``, ``[sb3]``, ``[rllib]``, ``[benchmarl]``).
"""

from __future__ import annotations

from typing import Any

from pettingzoo import ParallelEnv

from hadq_env import rescue_v0
from hadq_env.extras import require
from hadq_env.integrations.agents import agent_groups, agent_type, check_constant_agents
from hadq_env.integrations.evaluation import (
    Policy,
    episode_returns,
    random_agent_policy,
    random_policy,
    summarize,
)
from hadq_env.integrations.rllib import policy_mapping_fn, rllib_env

__all__ = [
    "Policy",
    "agent_groups",
    "agent_type",
    "benchmarl_task",
    "benchmarl_vector_task",
    "episode_returns",
    "policy_mapping_fn",
    "random_agent_policy",
    "random_policy",
    "rllib_env",
    "sb3_vec_env",
    "summarize",
    "torchrl_env",
    "torchrl_vector_env",
]


def torchrl_env(env: ParallelEnv, **kwargs: Any) -> Any:
    """A TorchRL ``PettingZooWrapper`` with one group per agent type, ``use_mask=True``,
    ``done_on_any=False`` (an episode ends when every agent is done) and categorical
    actions; ``kwargs`` go to the wrapper (e.g. ``device``, ``return_state``)."""
    require("torchrl", "torchrl_env", "torchrl", "tensordict")
    from hadq_env.integrations.torchrl import pettingzoo_wrapper

    return pettingzoo_wrapper(env, **kwargs)


def torchrl_vector_env(
    scenario: Any,
    num_envs: int,
    *,
    obs_mode: str = "flat",
    view_radius: int | None = None,
    render_mode: str | None = None,
    seed: int | None = None,
    device: Any = "cpu",
    **overrides: Any,
) -> Any:
    """A TorchRL ``EnvBase`` over :class:`hadq_env.vector.RescueVectorEnv` (``num_envs``
    worlds stepped in lockstep with numpy), ``batch_size=[num_envs]``, one group per agent
    type as in :func:`torchrl_env`. ``obs_mode``, ``view_radius``, ``render_mode``, ``seed``
    and ``overrides`` (``roster``, scenario fields such as ``max_cycles``) go to the vector env.

    Each group ``g`` holds ``(g, "observation")``, ``(g, "action_mask")`` (moves that do
    not bump), ``(g, "mask")`` (agents still in their episode), ``(g, "action")``,
    ``(g, "reward")`` and ``(g, "done" | "terminated" | "truncated")``, each
    ``[num_envs, n_agents_of_g, ...]``; an agent's done flags stay true from the step it
    ends until its environment resets (as ``torchrl_env`` with ``done_on_any=False``). The
    env-level ``done`` is true when every agent of that environment is done, ``terminated``
    when every agent terminated, ``truncated`` when the horizon cut it.

    Ended environments reset through TorchRL's partial ``"_reset"`` as usual; the vector env
    has already reset them in the step that ended them (``step_agent_major(...,
    reset_ended=True)``), so the step returns the final observation and ``_reset`` the
    first one of the next episode. The masks are the vector env's own
    (:meth:`~hadq_env.vector.RescueVectorEnv.action_masks`), so every world the batched engine
    steps works here, the dynamic one included; an agent not yet joined counts as in its
    episode (its mask allows one action) until it leaves, or until its environment's episode
    ends (then it is truncated, also when it never joined)."""
    from hadq_env.integrations.torchrl import vector_env

    return vector_env(
        scenario,
        num_envs,
        obs_mode=obs_mode,
        view_radius=view_radius,
        render_mode=render_mode,
        seed=seed,
        device=device,
        **overrides,
    )


def sb3_vec_env(env: ParallelEnv, n_copies: int = 1) -> Any:
    """A Stable-Baselines3 ``VecEnv`` with one sub-environment per agent per copy (one shared
    policy), built with SuperSuit: ``black_death_v3`` (finished agents see zeros and get 0
    until the episode ends), ``pettingzoo_env_to_vec_env_v1`` and ``concat_vec_envs_v1``.

    Unlike SuperSuit's own ``base_class="stable_baselines3"`` result, the returned env has
    a working ``seed()`` (SB3 calls it for ``PPO(..., seed=...)``): the seed is passed to the
    next ``reset``, as SB3's own vector envs do.

    SuperSuit's vector env needs every agent from reset on: a scenario whose agents join
    during an episode (``join`` world events) is a ``ValueError`` with the dynamic roster;
    ``roster="fixed"`` gives it a constant agent list. Agents that exit or are recalled are
    what ``black_death_v3`` handles."""
    if n_copies < 1:
        raise ValueError(f"sb3_vec_env: n_copies must be at least 1, got {n_copies}")
    check_constant_agents("sb3_vec_env", env, "SuperSuit's vector env", ("join",))
    require("sb3", "sb3_vec_env", "supersuit", "stable_baselines3")
    from hadq_env.integrations.sb3 import seedable_vec_env

    return seedable_vec_env(env, n_copies)


def benchmarl_task(**env_kwargs: Any) -> Any:
    """A BenchMARL task for ``Experiment(task=...)``: ``env_kwargs`` are
    ``rescue_v0.parallel_env`` keywords (``scenario``, ``obs_mode``, ``roster``...).

    Each environment is TorchRL's ``PettingZooWrapper`` (as in :func:`torchrl_env`: one
    group per agent type, ``done_on_any=False`` so an episode lasts until every agent is
    done) and the infos' ``action_mask`` as each group's mask. Discrete actions only;
    centralised critics (MAPPO) see the agents' observations, not ``state()``. BenchMARL
    needs a constant agent list: with the dynamic roster a scenario whose agents join or are
    recalled during an episode is a ``ValueError`` (pass ``roster="fixed"``)."""
    if env_kwargs.get("roster", "dynamic") == "dynamic":
        env = rescue_v0.parallel_env(**env_kwargs)
        check_constant_agents("benchmarl_task", env, "BenchMARL", ("join", "leave"), "benchmarl_task")
    require("benchmarl", "benchmarl_task", "benchmarl")
    from hadq_env.integrations.benchmarl import RescueTask

    return RescueTask("rescue", dict(env_kwargs))


def benchmarl_vector_task(**env_kwargs: Any) -> Any:
    """A BenchMARL task over :func:`torchrl_vector_env`: ``env_kwargs`` are its keywords
    (``scenario``, ``obs_mode``, scenario overrides such as ``max_cycles``); BenchMARL's
    ``n_envs_per_worker`` worlds are one batched env, as for its VMAS tasks. Discrete
    actions, masks, no ``state`` (as :func:`benchmarl_task`); static worlds only."""
    from hadq_env.integrations.benchmarl import RescueVectorTask

    return RescueVectorTask("rescue_vector", dict(env_kwargs))
