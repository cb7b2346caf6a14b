"""IPPO: independent PPO with one network shared by every agent, the agent's type one-hot
appended to its observation (cleanrl's ``ppo.py`` on a batched multi-agent env).

Each agent learns from its own reward with its own value estimate ``V(o_i, type_i)``; the
shared parameters see every agent's rows. Observations are the ``grid`` views, flattened;
illegal actions are masked; rows of agents off the grid or of an environment being reset
carry no loss (:mod:`baselines.deep_rl.onpolicy`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from baselines.deep_rl import ppo
from baselines.deep_rl.onpolicy import FactoredRows, Rollout, agent_advantages, agent_rows, masked_logits, mlp

__all__ = ["Config", "build", "train", "update"]

Config = ppo.OneLossConfig
"""PPO's hyper-parameters, and actor and critic share one loss (``vf_coef``)."""


class TypeInput(nn.Sequential):
    """An :func:`~baselines.deep_rl.onpolicy.mlp` on the agent's observation with its type's
    one-hot appended: ``forward`` maps ``(..., N, D)`` to ``(..., N, out)``. The update calls
    :meth:`inputs` once on a rollout and :meth:`layers` on its (factored) rows."""

    def __init__(self, onehot: torch.Tensor, net: nn.Sequential) -> None:
        super().__init__(*net)
        self.onehot: torch.Tensor
        self.register_buffer("onehot", onehot, persistent=False)  # (N, n_types); not a weight

    def inputs(self, obs: torch.Tensor) -> torch.Tensor:  # (..., N, D) -> (..., N, D + n_types)
        return torch.cat([obs, self.onehot.expand(*obs.shape[:-1], self.onehot.shape[-1])], dim=-1)

    def layers(self, x: torch.Tensor | FactoredRows) -> torch.Tensor:
        return super().forward(x)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.layers(self.inputs(obs))


def build(env: Any, config: Config) -> ppo.Nets:
    """One actor and one critic for every agent (:class:`TypeInput`)."""
    n_obs = int(np.prod(env.single_observation_space.shape))
    n_types = len(env.world.types)
    onehot = torch.eye(n_types)[torch.as_tensor(env.world.agent_type)]
    return {
        "actor": TypeInput(onehot, mlp(n_obs + n_types, config.hidden, env.n_actions, out_std=0.01)),
        "critic": TypeInput(onehot, mlp(n_obs + n_types, config.hidden, 1, out_std=1.0)),
    }


def update(
    ro: Rollout, nets: ppo.Nets, optimisers: list[ppo.Optimiser], config: Config, ent_coef: float
) -> None:
    """PPO on each live row with the agent's own advantage, actor and critic in one loss."""
    actor, critic = nets["actor"], nets["critic"]
    assert isinstance(actor, TypeInput)
    assert isinstance(critic, TypeInput)
    (optimiser,) = optimisers
    advantages, returns = agent_advantages(ro, critic, config.gamma, config.gae_lambda)
    rows = agent_rows(ro, actor.inputs(ro.obs), advantages, returns)
    for mb in ppo.minibatches(len(rows), config):
        obs = rows.obs[mb]
        dist = torch.distributions.Categorical(logits=masked_logits(actor.layers(obs), rows.mask[mb]))
        ratio = (dist.log_prob(rows.actions[mb]) - rows.logp[mb]).exp()
        pg_loss = ppo.clipped_loss(ratio, ppo.normalise(rows.adv[mb]), config.clip_coef)
        v_loss = 0.5 * (critic.layers(obs).squeeze(-1) - rows.ret[mb]).pow(2)
        optimiser.step(pg_loss.mean() - ent_coef * dist.entropy().mean() + config.vf_coef * v_loss.mean())


train = ppo.PPOLearner(Config, build, update)
