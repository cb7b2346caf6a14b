"""IPPO with one network per agent type: independent PPO where the agents of a type share an
actor and a critic of their own and nothing is shared between types (the heterogeneous
baseline beside :mod:`baselines.deep_rl.ippo`'s single network).

Each agent learns from its own reward with its type's value estimate ``V_type(o_i)``.
Observations are the ``grid`` views, flattened; illegal actions are masked; rows of agents
off the grid or of an environment being reset carry no loss
(:mod:`baselines.deep_rl.onpolicy`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from baselines.deep_rl import ppo
from baselines.deep_rl.onpolicy import Rollout, TypeNets, agent_advantages, agent_rows, masked_logits, mlp

__all__ = ["Config", "build", "train", "update"]

Config = ppo.OneLossConfig
"""PPO's hyper-parameters, and actors and critics share one loss (``vf_coef``)."""


def build(env: Any, config: Config) -> ppo.Nets:
    """An actor and a critic per agent type (:class:`~baselines.deep_rl.onpolicy.TypeNets`)."""
    n_obs = int(np.prod(env.single_observation_space.shape))
    return {
        "actor": TypeNets(
            env.world.agent_type, lambda: mlp(n_obs, config.hidden, env.n_actions, out_std=0.01)
        ),
        "critic": TypeNets(env.world.agent_type, lambda: mlp(n_obs, config.hidden, 1, out_std=1.0)),
    }


def update(
    ro: Rollout, nets: ppo.Nets, optimisers: list[ppo.Optimiser], config: Config, ent_coef: float
) -> None:
    """PPO on each live row with the agent's own advantage, through its type's actor and critic;
    a minibatch's loss is the mean over its rows of every type."""
    actor, critic = nets["actor"], nets["critic"]
    assert isinstance(actor, TypeNets)
    assert isinstance(critic, TypeNets)
    (optimiser,) = optimisers
    advantages, returns = agent_advantages(ro, critic, config.gamma, config.gae_lambda)
    rows = agent_rows(ro, ro.obs, advantages, returns)
    row_type = actor.agent_type.expand(*ro.live.shape).reshape(-1)[ro.live.reshape(-1)]
    for mb in ppo.minibatches(len(rows), config):
        adv = ppo.normalise(rows.adv[mb])
        loss = torch.zeros(())
        for t, (a_net, c_net) in enumerate(zip(actor.nets, critic.nets, strict=True)):
            sel = row_type[mb] == t
            if not sel.any():
                continue
            mine = mb[sel]
            obs = rows.obs[mine]
            dist = torch.distributions.Categorical(logits=masked_logits(a_net(obs), rows.mask[mine]))
            ratio = (dist.log_prob(rows.actions[mine]) - rows.logp[mine]).exp()
            pg_loss = ppo.clipped_loss(ratio, adv[sel], config.clip_coef)
            v_loss = 0.5 * (c_net(obs).squeeze(-1) - rows.ret[mine]).pow(2)
            # Sums over this type's rows; divided by all rows below: the mean over rows.
            loss = loss + (pg_loss.sum() - ent_coef * dist.entropy().sum() + config.vf_coef * v_loss.sum())
        optimiser.step(loss / len(mb))


train = ppo.PPOLearner(Config, build, update)
