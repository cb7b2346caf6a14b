"""HAPPO (heterogeneous-agent PPO, as in HARL): an actor per agent type, one centralised
critic ``V(s)`` on the global state, and the actors updated one type after another.

Each update draws a random order of the types. Type ``k`` in that order is trained on the
clipped surrogate of the team advantage multiplied by the correction factor ``M``, the
product over the types updated before it of their new-to-old policy ratios
``pi_new(a | o) / pi_old(a | o)`` over all their agents' actions in that sample (``M = 1``
for the first type); after its update the factor is multiplied by its own ratios. So each
type improves the team's objective given what the types before it already changed, the
sequential update of HAPPO's monotonic improvement argument. The critic learns the team
return as in :mod:`baselines.deep_rl.mappo`, on the same rollout.

The team reward is every agent's reward summed each step. Minibatches are (step, env) pairs.
Rows of agents off the grid or of an environment being reset carry no loss and a ratio of 1
(:mod:`baselines.deep_rl.onpolicy`).
"""

from __future__ import annotations

import torch
from torch import nn

from baselines.deep_rl import mappo, ppo
from baselines.deep_rl.onpolicy import (
    Rollout,
    TeamPairs,
    TypeNets,
    masked_logits,
    team_advantages,
    team_pairs,
)

__all__ = ["Config", "build", "train", "update"]

Config = ppo.PPOConfig
"""PPO's hyper-parameters; ``update_epochs`` passes are made for each type's actor and for the
critic, each with its own optimiser (so no value loss weight)."""

build = mappo.build
"""MAPPO's networks: an actor per agent type and one critic on the global state."""


def type_optimisers(nets: ppo.Nets, config: Config) -> list[ppo.Optimiser]:
    """An optimiser for each type's actor, then one for the critic."""
    actor = nets["actor"]
    assert isinstance(actor, TypeNets)
    return [
        *(ppo.Optimiser(net.parameters(), config) for net in actor.nets),
        ppo.Optimiser(nets["critic"].parameters(), config),
    ]


def update(
    ro: Rollout, nets: ppo.Nets, optimisers: list[ppo.Optimiser], config: Config, ent_coef: float
) -> None:
    """The actors one type after another in a random order, each on the team advantage times
    the correction factor of the types before it; then the critic."""
    actor, critic = nets["actor"], nets["critic"]
    assert isinstance(actor, TypeNets)
    *actor_opts, critic_opt = optimisers
    team_live, advantages, returns = team_advantages(ro, critic, config.gamma, config.gae_lambda)
    pairs = team_pairs(ro, team_live, advantages, returns)
    adv = ppo.normalise(pairs.adv)  # once, as HARL does

    factor = torch.ones(len(pairs))
    for t in torch.randperm(actor.n_types).tolist():
        idx = actor.agents[t]
        if len(idx):
            factor = update_type(actor.nets[t], actor_opts[t], pairs, idx, adv, factor, config, ent_coef)

    for mb in ppo.minibatches(len(pairs), config):
        critic_opt.step(0.5 * (critic(pairs.state[mb]).squeeze(-1) - pairs.ret[mb]).pow(2).mean())


def update_type(
    net: nn.Module,
    opt: ppo.Optimiser,
    pairs: TeamPairs,
    idx: torch.Tensor,
    adv: torch.Tensor,
    factor: torch.Tensor,
    config: Config,
    ent_coef: float,
) -> torch.Tensor:
    """Update one type's actor ``net`` (its agents ``idx``) on the clipped surrogate of the
    normalised team advantage ``adv`` times ``factor``; returns ``factor`` times this type's
    new-to-old policy ratio over its agents, for the types after it."""
    obs, mask, actions = pairs.obs[:, idx], pairs.mask[:, idx], pairs.actions[:, idx]
    old, live_t = pairs.logp[:, idx], pairs.live[:, idx]
    for mb in ppo.minibatches(len(pairs), config):
        live = live_t[mb]
        if not live.any():
            continue
        dist = torch.distributions.Categorical(logits=masked_logits(net(obs[mb]), mask[mb]))
        ratio = (dist.log_prob(actions[mb]) - old[mb]).exp()
        surrogate = factor[mb, None] * ppo.clipped_loss(ratio, adv[mb, None], config.clip_coef)
        opt.step(ppo.live_mean(surrogate, live) - ent_coef * ppo.live_mean(dist.entropy(), live))
    with torch.no_grad():
        dist = torch.distributions.Categorical(logits=masked_logits(net(obs), mask))
        log_ratio = ((dist.log_prob(actions) - old) * live_t).sum(dim=-1)
        return factor * log_ratio.exp()


train = ppo.PPOLearner(Config, build, update, type_optimisers, with_state=True)
