"""MAPPO: PPO with an actor per agent type and one centralised critic ``V(s)`` on the global
state (``RescueVectorEnv.state()``, :func:`baselines.deep_rl.onpolicy.global_state`).

The team learns the team reward (every agent's reward summed each step) as in MAPPO's
cooperative setting: the critic's advantage of a step is every live agent's advantage in
that step; the actors see only their own ``grid`` views. Minibatches are (step, env) pairs,
so each one holds the state and the agents acting in it. Rows of agents off the grid or of
an environment being reset carry no loss (:mod:`baselines.deep_rl.onpolicy`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from baselines.deep_rl import ppo
from baselines.deep_rl.onpolicy import (
    Rollout,
    TypeNets,
    masked_logits,
    mlp,
    state_size,
    team_advantages,
    team_pairs,
)

__all__ = ["Config", "build", "train", "update"]

Config = ppo.OneLossConfig
"""PPO's hyper-parameters, and the actors and the critic share one loss (``vf_coef``)."""


def build(env: Any, config: ppo.PPOConfig) -> ppo.Nets:
    """An actor per agent type (:class:`~baselines.deep_rl.onpolicy.TypeNets`) and one critic
    on the global state (:func:`~baselines.deep_rl.onpolicy.global_state`)."""
    n_obs = int(np.prod(env.single_observation_space.shape))
    return {
        "actor": TypeNets(
            env.world.agent_type, lambda: mlp(n_obs, config.hidden, env.n_actions, out_std=0.01)
        ),
        "critic": mlp(state_size(env), config.hidden, 1, out_std=1.0),
    }


def update(
    ro: Rollout, nets: ppo.Nets, optimisers: list[ppo.Optimiser], config: Config, ent_coef: float
) -> None:
    """PPO on the (step, env) pairs with the team's advantage for each live agent, the actors and
    the critic in one loss."""
    actor, critic = nets["actor"], nets["critic"]
    (optimiser,) = optimisers
    team_live, advantages, returns = team_advantages(ro, critic, config.gamma, config.gae_lambda)
    pairs = team_pairs(ro, team_live, advantages, returns)
    for mb in ppo.minibatches(len(pairs), config):
        adv = ppo.normalise(pairs.adv[mb])[:, None]  # the step's advantage, for each of its agents
        live = pairs.live[mb]
        dist = torch.distributions.Categorical(logits=masked_logits(actor(pairs.obs[mb]), pairs.mask[mb]))
        ratio = (dist.log_prob(pairs.actions[mb]) - pairs.logp[mb]).exp()
        pg_loss = ppo.live_mean(ppo.clipped_loss(ratio, adv, config.clip_coef), live)
        entropy = ppo.live_mean(dist.entropy(), live)
        v_loss = 0.5 * (critic(pairs.state[mb]).squeeze(-1) - pairs.ret[mb]).pow(2).mean()
        optimiser.step(pg_loss - ent_coef * entropy + config.vf_coef * v_loss)


train = ppo.PPOLearner(Config, build, update, with_state=True)
