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
    "benchmarl_vector_task",
    "episode_returns",
    "policy_mapping_fn",
    "random_policy",
    "rllib_env",
    "sb3_vec_env",
    "summarize",
    "torchrl_env",
    "torchrl_vector_env",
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
    next ``reset``, as SB3's own vector envs do.

    SuperSuit's vector env needs every agent from reset on: a scenario whose agents join
    during an episode (``join`` world events) is a ``ValueError`` with the dynamic roster;
    ``roster="fixed"`` gives it a constant agent list. Agents that exit or are recalled are
    what ``black_death_v3`` handles."""
    if n_copies < 1:
        raise ValueError(f"sb3_vec_env: n_copies must be at least 1, got {n_copies}")
    _check_constant_agents("sb3_vec_env", env, "SuperSuit's vector env", ("join",))
    require("sb3", "sb3_vec_env", "supersuit", "stable_baselines3")
    import supersuit as ss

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
    centralised critics (MAPPO) see the agents' observations, not ``state()``. BenchMARL
    needs a constant agent list: with the dynamic roster a scenario whose agents join or are
    recalled during an episode is a ``ValueError`` (pass ``roster="fixed"``)."""
    if env_kwargs.get("roster", "dynamic") == "dynamic":
        env = _make_env(dict(env_kwargs))
        _check_constant_agents("benchmarl_task", env, "BenchMARL", ("join", "leave"), "benchmarl_task")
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


def _check_constant_agents(
    helper: str, env: Any, library: str, kinds: tuple[str, ...], where: str = "rescue_v0.parallel_env"
) -> None:
    """A ``ValueError`` when ``env`` is a rescue env with the dynamic roster whose scenario
    has world events of ``kinds`` (agents arriving or leaving during an episode), which
    ``library`` cannot take; other envs pass unchecked."""
    base = getattr(env, "unwrapped", env)
    scenario: Any = getattr(base, "scenario", None)
    if getattr(base, "roster", None) != "dynamic" or not hasattr(scenario, "events"):
        return
    found = [f"events[{i}]: {ev.kind}" for i, ev in enumerate(scenario.events) if ev.kind in kinds]
    if not found:
        return
    what = {("join",): "join", ("join", "leave"): "join or are recalled"}.get(kinds, "/".join(kinds))
    raise ValueError(
        f"{helper}: scenario {scenario.name!r} has agents that {what} during an episode "
        f"({', '.join(found)}), and {library} needs a constant agent list; "
        f'pass roster="fixed" to {where}: every agent stays in env.agents for the whole episode, '
        "inactive while off the grid"
    )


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


# ---------------------------------------------------------------------- TorchRL, batched


def torchrl_vector_env(
    scenario: Any,
    num_envs: int,
    *,
    obs_mode: str = "flat",
    seed: int | None = None,
    device: Any = "cpu",
    **overrides: Any,
) -> Any:
    """A TorchRL ``EnvBase`` over :class:`hadq_env.vector.RescueVectorEnv` (``num_envs``
    worlds stepped in lockstep with numpy), ``batch_size=[num_envs]``, one group per agent
    type as in :func:`torchrl_env`.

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
    return _torchrl_vector_env_class()(
        scenario, num_envs, obs_mode=obs_mode, seed=seed, device=device, overrides=overrides
    )


@functools.cache
def _torchrl_vector_env_class() -> type:
    """The ``EnvBase`` subclass behind :func:`torchrl_vector_env` (defined lazily, once, so
    that importing this module needs neither torch nor TorchRL)."""
    import torch
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase

    from hadq_env.vector import RescueVectorEnv

    class RescueTorchRLVectorEnv(EnvBase):
        """See :func:`torchrl_vector_env`."""

        def __init__(
            self,
            scenario: Any,
            num_envs: int,
            *,
            obs_mode: str,
            seed: int | None,
            device: Any,
            overrides: dict[str, Any],
        ) -> None:
            venv = RescueVectorEnv(scenario, num_envs, obs_mode=obs_mode, seed=seed, **overrides)
            super().__init__(device=device, batch_size=torch.Size([venv.num_envs]))
            self.venv = venv
            self.num_envs = e = venv.num_envs
            self.obs_mode = obs_mode
            self._next_seed = seed
            self.group_map: dict[str, list[str]] = {}
            for agent in venv.possible_agents:
                self.group_map.setdefault(agent_type(agent), []).append(agent)
            index = {a: i for i, a in enumerate(venv.possible_agents)}
            self._rows = {g: np.array([index[a] for a in agents]) for g, agents in self.group_map.items()}
            n, a = venv.n_agents, venv.n_actions
            self._terminated = np.zeros((n, e), bool)  # per agent, since its env's last reset
            self._truncated = np.zeros((n, e), bool)
            self._ended = np.zeros(e, bool)  # ended in the last step (the venv reset them)
            self._obs: np.ndarray | None = None  # agent-major, the venv's current state

            space: Any = venv.single_observation_space
            obs_specs, act_specs, rew_specs, done_specs = {}, {}, {}, {}
            for g, rows in self._rows.items():
                shape = (e, len(rows))
                if obs_mode in ("flat", "grid"):
                    obs_spec: Any = Bounded(
                        0.0, 1.0, shape=(*shape, *space.shape), dtype=torch.float32, device=device
                    )
                else:
                    obs_spec = Categorical(int(space.n), shape=shape, device=device, dtype=torch.int64)
                obs_specs[g] = Composite(
                    observation=obs_spec,
                    action_mask=Categorical(2, shape=(*shape, a), device=device, dtype=torch.bool),
                    mask=Categorical(2, shape=shape, device=device, dtype=torch.bool),
                    shape=shape,
                    device=device,
                )
                act_specs[g] = Composite(
                    action=Categorical(a, shape=shape, device=device, dtype=torch.int64),
                    shape=shape,
                    device=device,
                )
                rew_specs[g] = Composite(
                    reward=Unbounded(shape=(*shape, 1), device=device, dtype=torch.float32),
                    shape=shape,
                    device=device,
                )
                done_specs[g] = Composite(
                    {
                        k: Categorical(2, shape=(*shape, 1), device=device, dtype=torch.bool)
                        for k in _DONE_KEYS
                    },
                    shape=shape,
                    device=device,
                )
            self.observation_spec = Composite(obs_specs, shape=(e,), device=device)
            self.action_spec = Composite(act_specs, shape=(e,), device=device)
            self.reward_spec = Composite(rew_specs, shape=(e,), device=device)
            root = {k: Categorical(2, shape=(e, 1), device=device, dtype=torch.bool) for k in _DONE_KEYS}
            self.done_spec = Composite({**root, **done_specs}, shape=(e,), device=device)

        # -------------------------------------------------------------- TorchRL's hooks

        def _set_seed(self, seed: int | None) -> None:
            """Used by the next full reset (``RescueVectorEnv.reset(seed=...)``)."""
            self._next_seed = seed

        def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
            partial = self._reset_mask(tensordict)
            if partial is None:
                obs, _ = self.venv.reset(seed=self._next_seed)
                self._next_seed = None
                self._obs = np.swapaxes(obs, 0, 1)
                self._terminated[:] = False
                self._truncated[:] = False
            else:
                stale = partial & ~self._ended
                if stale.any():
                    raise ValueError(
                        f"torchrl_vector_env: a partial reset can only restart environments whose "
                        f"episode ended in the last step (RescueVectorEnv has reset those itself); env "
                        f"{int(np.flatnonzero(stale)[0])} had not ended. Reset without '_reset' to "
                        "restart every environment."
                    )
            self._ended = np.zeros(self.num_envs, bool)
            assert self._obs is not None
            return self._pack(self._obs, None)

        def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
            if self._obs is None:
                raise RuntimeError("torchrl_vector_env: reset() before the first step()")
            actions = np.zeros((self.venv.n_agents, self.num_envs), np.int64)
            for g, rows in self._rows.items():
                actions[rows] = tensordict.get((g, "action")).cpu().numpy().T
            obs, rewards, terminated, truncated, final = self.venv.step_agent_major(actions, reset_ended=True)
            self._terminated |= terminated
            self._truncated |= truncated
            ended = self.venv.episode_ended
            # An agent without a flag when its environment's episode ends (one that never
            # joined) is truncated with it, so every agent of an ended environment is done.
            self._truncated[:, ended] |= ~self._terminated[:, ended]
            out = self._pack(final, rewards)
            # The ended envs are at their reset state already: clear their flags now,
            # the next _reset returns their first observation.
            self._terminated[:, ended] = False
            self._truncated[:, ended] = False
            self._ended = ended
            self._obs = obs
            return out

        # -------------------------------------------------------------- helpers

        def _reset_mask(self, tensordict: TensorDictBase | None) -> np.ndarray | None:
            """The envs that TorchRL asks to reset, or None for all of them."""
            if tensordict is None:
                return None
            masks = []
            for key in self.reset_keys:
                value = tensordict.get(key, None)
                if value is not None:
                    masks.append(value.reshape(self.num_envs, -1).any(-1).cpu().numpy())
            if not masks:
                return None
            mask = np.logical_or.reduce(masks)
            return None if mask.all() else mask

        def _pack(self, obs: np.ndarray, rewards: np.ndarray | None) -> TensorDictBase:
            """A TensorDict of agent-major ``obs`` (and ``rewards``, after a step) with the
            current done flags, split by group into ``[num_envs, n_agents_of_group, ...]``."""
            e = self.num_envs
            device = self.device
            action_mask = np.swapaxes(self.venv.action_masks(), 0, 1).astype(bool)  # (n, e, actions)
            term, trunc = self._terminated, self._truncated
            done = term | trunc
            data: dict[str, Any] = {}
            for g, rows in self._rows.items():
                group: dict[str, Any] = {
                    "observation": _env_major_tensor(obs[rows]),
                    "action_mask": _env_major_tensor(action_mask[rows]),
                    "mask": _env_major_tensor(~done[rows]),
                    "done": _env_major_tensor(done[rows]).unsqueeze(-1),
                    "terminated": _env_major_tensor(term[rows]).unsqueeze(-1),
                    "truncated": _env_major_tensor(trunc[rows]).unsqueeze(-1),
                }
                if rewards is not None:
                    group["reward"] = _env_major_tensor(rewards[rows].astype(np.float32)).unsqueeze(-1)
                data[g] = TensorDict(group, batch_size=(e, len(rows)))
                action_spec = self.full_action_spec[g, "action"]
                action_spec.update_mask(group["action_mask"].to(device))
            all_done = done.all(axis=0)
            all_term = term.all(axis=0)
            data["done"] = torch.from_numpy(all_done).unsqueeze(-1)
            data["terminated"] = torch.from_numpy(all_term).unsqueeze(-1)
            data["truncated"] = torch.from_numpy(all_done & ~all_term).unsqueeze(-1)
            return TensorDict(data, batch_size=(e,)).to(device)

    return RescueTorchRLVectorEnv


_DONE_KEYS = ("done", "terminated", "truncated")


def _env_major_tensor(a: np.ndarray) -> Any:
    """A torch tensor ``(num_envs, n, ...)`` of an agent-major array ``(n, num_envs, ...)``."""
    import torch

    return torch.from_numpy(np.ascontiguousarray(np.swapaxes(a, 0, 1)))


def benchmarl_vector_task(**env_kwargs: Any) -> Any:
    """A BenchMARL task over :func:`torchrl_vector_env`: ``env_kwargs`` are its keywords
    (``scenario``, ``obs_mode``, scenario overrides such as ``max_cycles``); BenchMARL's
    ``n_envs_per_worker`` worlds are one batched env, as for its VMAS tasks. Discrete
    actions, masks, no ``state`` (as :func:`benchmarl_task`); static worlds only."""
    return _benchmarl_vector_task_class()("rescue_vector", dict(env_kwargs))


def _rebuild_benchmarl_vector_task(config: dict[str, Any]) -> Any:
    """Unpickles a :func:`benchmarl_vector_task`."""
    return benchmarl_vector_task(**config)


@functools.cache
def _benchmarl_vector_task_class() -> type:
    """BenchMARL's PettingZoo task class over the batched env: its specs are read without
    the batch dimension, as BenchMARL's VMAS tasks read theirs (defined lazily, once)."""
    from benchmarl.environments.pettingzoo.common import PettingZooClass

    class RescueVectorTask(PettingZooClass):
        def __reduce__(self) -> tuple[Any, ...]:
            return (_rebuild_benchmarl_vector_task, (dict(self.config),))

        def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any) -> Any:
            config = dict(self.config)
            scenario = config.pop("scenario", "experiment2")
            return lambda: torchrl_vector_env(scenario, num_envs, seed=seed, device=device, **config)

        def _group_entry(self, env: Any, key: str) -> Any:
            spec = env.full_observation_spec_unbatched.clone()
            for group in self.group_map(env):
                for other in set(spec[group].keys()) - {key}:
                    del spec[group][other]
            return spec

        def observation_spec(self, env: Any) -> Any:
            return self._group_entry(env, "observation")

        def action_mask_spec(self, env: Any) -> Any:
            return self._group_entry(env, "action_mask")

        def info_spec(self, env: Any) -> Any:
            return None

        def action_spec(self, env: Any) -> Any:
            return env.full_action_spec_unbatched

        def state_spec(self, env: Any) -> Any:
            return None

        def supports_continuous_actions(self) -> bool:
            return False

        def supports_discrete_actions(self) -> bool:
            return True

        def has_state(self) -> bool:
            return False

        def has_render(self, env: Any) -> bool:
            return False

        def max_steps(self, env: Any) -> int:
            return int(env.venv.scenario.max_cycles)

        @staticmethod
        def env_name() -> str:
            return "hadq_rescue_vector"

    return RescueVectorTask
