"""SuperSuit + Stable-Baselines3: the vector env behind
:func:`~hadq_env.integrations.sb3_vec_env`. Imported only by that function, once SuperSuit and
SB3 are known to be installed, so it imports them at its top."""

from __future__ import annotations

from typing import Any

import supersuit as ss
from pettingzoo import ParallelEnv
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper


class SeedableSB3VecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 wrapper with a working ``seed()``: the seed is stored for the next
    ``reset``, as SB3's own vector envs do (SB3 calls it for ``PPO(..., seed=...)``)."""

    _next_seed: int | None = None

    def seed(self, seed: int | None = None) -> list[int | None]:
        self._next_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        if seed is None:
            seed, self._next_seed = self._next_seed, None
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        return observations


def seedable_vec_env(env: ParallelEnv, n_copies: int) -> SeedableSB3VecEnv:
    """``n_copies`` copies of ``env`` with one sub-environment per agent: ``black_death_v3``,
    ``pettingzoo_env_to_vec_env_v1`` and ``concat_vec_envs_v1``, in a :class:`SeedableSB3VecEnv`."""
    vec = ss.pettingzoo_env_to_vec_env_v1(ss.black_death_v3(env))
    concat = ss.concat_vec_envs_v1(vec, n_copies, num_cpus=0, base_class="gymnasium")
    return SeedableSB3VecEnv(concat)
