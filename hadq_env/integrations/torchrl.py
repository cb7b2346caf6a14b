"""TorchRL: the ``PettingZooWrapper`` of :func:`~hadq_env.integrations.torchrl_env` and the
``EnvBase`` of :func:`~hadq_env.integrations.torchrl_vector_env`, over the batched
:class:`~hadq_env.vector.RescueVectorEnv`. Imported only by those functions (and the
BenchMARL tasks), so it imports torch and TorchRL at its top."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from pettingzoo import ParallelEnv
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

from hadq_env.integrations.agents import agent_groups
from hadq_env.vector import RescueVectorEnv

DONE_KEYS = ("done", "terminated", "truncated")


def pettingzoo_wrapper(env: ParallelEnv, **kwargs: Any) -> PettingZooWrapper:
    """TorchRL's own wrapper with one group per agent type, masks, whole episodes and
    categorical actions; ``kwargs`` override these options."""
    options: dict[str, Any] = {
        "group_map": agent_groups(env),
        "use_mask": True,
        "done_on_any": False,
        "categorical_actions": True,
    }
    options.update(kwargs)
    return PettingZooWrapper(env, **options)


def vector_env(
    scenario: Any, num_envs: int, *, seed: int | None, device: Any, **venv_kwargs: Any
) -> RescueTorchRLVectorEnv:
    """A :class:`RescueTorchRLVectorEnv` over ``RescueVectorEnv(scenario, num_envs,
    seed=seed, **venv_kwargs)``, whose first reset also takes ``seed``."""
    venv = RescueVectorEnv(scenario, num_envs, seed=seed, **venv_kwargs)
    return RescueTorchRLVectorEnv(venv, seed=seed, device=device)


class RescueTorchRLVectorEnv(EnvBase):
    """See :func:`hadq_env.integrations.torchrl_vector_env`."""

    def __init__(self, venv: RescueVectorEnv, *, seed: int | None, device: Any) -> None:
        super().__init__(device=device, batch_size=torch.Size([venv.num_envs]))
        self.venv = venv
        self.num_envs = e = venv.num_envs
        self.obs_mode = venv.obs_mode
        self._next_seed = seed
        self.group_map = agent_groups(venv)
        index = {a: i for i, a in enumerate(venv.possible_agents)}
        self._rows = {g: np.array([index[a] for a in agents]) for g, agents in self.group_map.items()}
        n = venv.n_agents
        self._terminated = np.zeros((n, e), bool)  # per agent, since its env's last reset
        self._truncated = np.zeros((n, e), bool)
        self._ended = np.zeros(e, bool)  # ended in the last step (the venv reset them)
        self._obs: np.ndarray | None = None  # agent-major, the venv's current state
        self._set_specs(device)

    def _set_specs(self, device: Any) -> None:
        """The observation, action, reward and done specs: one entry per group, each
        ``[num_envs, n_agents_of_group, ...]``, and the env-level done flags."""
        e = self.num_envs
        space: Any = self.venv.single_observation_space
        groups = {
            g: _group_specs(space, self.obs_mode, (e, len(rows)), self.venv.n_actions, device)
            for g, rows in self._rows.items()
        }

        def batched(part: str, **root: Any) -> Composite:
            return Composite(
                {**root, **{g: specs[part] for g, specs in groups.items()}}, shape=(e,), device=device
            )

        self.observation_spec = batched("observation")
        self.action_spec = batched("action")
        self.reward_spec = batched("reward")
        self.done_spec = batched("done", **{k: _flags((e, 1), device) for k in DONE_KEYS})

    # ------------------------------------------------------------------ TorchRL's hooks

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

    # ------------------------------------------------------------------ helpers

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


def _group_specs(
    space: Any, obs_mode: str, shape: tuple[int, int], n_actions: int, device: Any
) -> dict[str, Composite]:
    """One group's entry of the observation, action, reward and done specs, each of
    ``shape`` ``(num_envs, n_agents_of_group)``."""
    if obs_mode in ("flat", "grid"):
        observation: Any = Bounded(0.0, 1.0, shape=(*shape, *space.shape), dtype=torch.float32, device=device)
    else:
        observation = Categorical(int(space.n), shape=shape, device=device, dtype=torch.int64)
    return {
        "observation": Composite(
            observation=observation,
            action_mask=_flags((*shape, n_actions), device),
            mask=_flags(shape, device),
            shape=shape,
            device=device,
        ),
        "action": Composite(
            action=Categorical(n_actions, shape=shape, device=device, dtype=torch.int64),
            shape=shape,
            device=device,
        ),
        "reward": Composite(
            reward=Unbounded(shape=(*shape, 1), device=device, dtype=torch.float32),
            shape=shape,
            device=device,
        ),
        "done": Composite({k: _flags((*shape, 1), device) for k in DONE_KEYS}, shape=shape, device=device),
    }


def _flags(shape: tuple[int, ...], device: Any) -> Categorical:
    """A spec of boolean flags."""
    return Categorical(2, shape=shape, device=device, dtype=torch.bool)


def _env_major_tensor(a: np.ndarray) -> torch.Tensor:
    """A torch tensor ``(num_envs, n, ...)`` of an agent-major array ``(n, num_envs, ...)``."""
    return torch.from_numpy(np.ascontiguousarray(np.swapaxes(a, 0, 1)))
