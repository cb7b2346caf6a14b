"""IPPO with one network per agent type: independent PPO where the agents of a type share an
actor and a critic of their own and nothing is shared between types (the heterogeneous
baseline beside :mod:`baselines.deep_rl.ippo`'s single network).

Each agent learns from its own reward with its type's value estimate ``V_type(o_i)``.
Observations are the ``grid`` views, flattened; illegal actions are masked; rows of agents
off the grid or of an environment being reset carry no loss
(:mod:`baselines.deep_rl.onpolicy`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from baselines.benchmark.evaluation import LearnerResult, RunTracker, TaskLike
from baselines.deep_rl.onpolicy import (
    Collector,
    TypeNets,
    agent_advantages,
    eval_policies,
    factor_rows,
    masked_logits,
    mlp,
    sampler,
    seed_everything,
)
from baselines.deep_rl.ppo import Optimiser, PPOConfig, clipped_loss, minibatches, normalise, schedule

__all__ = ["Config", "build", "train"]


@dataclass
class Config(PPOConfig):
    """:class:`~baselines.deep_rl.ppo.PPOConfig`, and actors and critics share one loss."""

    vf_coef: float = 0.5
    """value loss weight"""


def build(env: Any, config: Config) -> dict[str, nn.Module]:
    """An actor and a critic per agent type (:class:`~baselines.deep_rl.onpolicy.TypeNets`)."""
    n_obs = int(np.prod(env.single_observation_space.shape))
    return {
        "actor": TypeNets(
            env.world.agent_type, lambda: mlp(n_obs, config.hidden, env.n_actions, out_std=0.01)
        ),
        "critic": TypeNets(env.world.agent_type, lambda: mlp(n_obs, config.hidden, 1, out_std=1.0)),
    }


def train(
    task: TaskLike,
    seed: int,
    budget: int,
    config: Config | None = None,
    on_steps: Callable[[int], None] | None = None,
) -> LearnerResult:
    config = config or Config()
    seed_everything(seed)
    env = task.make_env(config.num_envs, seed=seed)
    collector = Collector(env, seed, reward_scale=config.reward_scale)
    agent_type = torch.as_tensor(env.world.agent_type)
    nets = build(env, config)
    actor, critic = nets["actor"], nets["critic"]
    assert isinstance(actor, TypeNets)
    assert isinstance(critic, TypeNets)
    optimiser = Optimiser([*actor.parameters(), *critic.parameters()], config)

    policies = eval_policies(actor)
    tracker = RunTracker(task, seed, budget, on_steps)
    tracker.start(policies)
    batch = config.num_envs * config.num_steps
    n_updates = -(-budget // batch)
    for update in range(n_updates):
        lr, ent_coef = schedule(config, update, n_updates)
        optimiser.set_lr(lr)
        ro = collector.collect(config.num_steps, sampler(actor))
        tracker.advance(batch)

        advantages, returns = agent_advantages(ro, critic, config.gamma, config.gae_lambda)

        # Flatten to rows with their agent's type, keep the live ones.
        live = ro.live.reshape(-1)
        b_type = agent_type.expand(*ro.live.shape).reshape(-1)[live]
        b_obs = factor_rows(ro.obs.reshape(-1, ro.obs.shape[-1])[live])
        b_mask = ro.mask.reshape(-1, env.n_actions)[live]
        b_actions = ro.actions.reshape(-1)[live]
        b_logp = ro.logp.reshape(-1)[live]
        b_adv = advantages.reshape(-1)[live]
        b_ret = returns.reshape(-1)[live]

        for mb in minibatches(len(b_obs), config):
            adv = normalise(b_adv[mb])
            loss = torch.zeros(())
            for t, (a_net, c_net) in enumerate(zip(actor.nets, critic.nets, strict=True)):
                sel = b_type[mb] == t
                if not sel.any():
                    continue
                rows = mb[sel]
                obs = b_obs[rows]
                dist = torch.distributions.Categorical(logits=masked_logits(a_net(obs), b_mask[rows]))
                ratio = (dist.log_prob(b_actions[rows]) - b_logp[rows]).exp()
                pg_loss = clipped_loss(ratio, adv[sel], config.clip_coef)
                v_loss = 0.5 * (c_net(obs).squeeze(-1) - b_ret[rows]).pow(2)
                # Sums over this type's rows; divided by all rows below: the mean over rows.
                loss = loss + (
                    pg_loss.sum() - ent_coef * dist.entropy().sum() + config.vf_coef * v_loss.sum()
                )
            optimiser.step(loss / len(mb))
        tracker.maybe_evaluate(policies)
    env.close()
    weights = {name: net.state_dict() for name, net in nets.items()}
    return tracker.finish(policies, weights, config=asdict(config))
