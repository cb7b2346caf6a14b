"""IPPO: independent PPO with one network shared by every agent, the agent's type one-hot
appended to its observation (cleanrl's ``ppo.py`` on a batched multi-agent env).

Each agent learns from its own reward with its own value estimate ``V(o_i, type_i)``; the
shared parameters see every agent's rows. Observations are the ``grid`` views, flattened;
illegal actions are masked; rows of agents off the grid or of an environment being reset
carry no loss (:mod:`baselines.deep_rl.onpolicy`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn, optim

from baselines.benchmark.evaluation import Outcome, TaskLike, Training
from baselines.deep_rl.onpolicy import (
    Collector,
    eval_policies,
    factor_rows,
    gae,
    masked_logits,
    mlp,
    seed_everything,
)

__all__ = ["Config", "train"]


@dataclass
class Config:
    num_envs: int = 64
    """environments stepped in lockstep"""
    num_steps: int = 32
    """lockstep steps per rollout (a rollout: num_envs * num_steps env-steps)"""
    hidden: int = 64
    """width of the two hidden layers of the actor and of the critic"""
    learning_rate: float = 2.5e-4
    """Adam step size, annealed linearly to 0"""
    gamma: float = 0.99
    """discount factor"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    update_epochs: int = 4
    """passes over each rollout"""
    num_minibatches: int = 4
    """minibatches per pass"""
    clip_coef: float = 0.2
    """PPO's ratio clip"""
    ent_coef: float = 0.01
    """entropy bonus"""
    vf_coef: float = 0.5
    """value loss weight"""
    max_grad_norm: float = 0.5
    """gradient clip"""
    reward_scale: float = 0.1
    """rewards are multiplied by this before learning (returns of tens of points)"""


class Agent(nn.Module):
    def __init__(self, n_obs: int, n_types: int, n_actions: int, hidden: int) -> None:
        super().__init__()
        self.actor = mlp(n_obs + n_types, hidden, n_actions, out_std=0.01)
        self.critic = mlp(n_obs + n_types, hidden, 1, out_std=1.0)


def train(
    task: TaskLike,
    seed: int,
    budget: int,
    config: Config | None = None,
    on_steps: Callable[[int], None] | None = None,
) -> Outcome:
    config = config or Config()
    seed_everything(seed)
    env = task.make_env(config.num_envs, seed=seed)
    collector = Collector(env, seed, reward_scale=config.reward_scale)
    n_actions = env.n_actions
    n_obs = int(np.prod(env.single_observation_space.shape))
    n_types = len(env.world.types)
    onehot = torch.eye(n_types)[torch.as_tensor(env.world.agent_type)]  # (N, n_types)
    agent = Agent(n_obs, n_types, n_actions, config.hidden)
    optimizer = optim.Adam(agent.parameters(), lr=config.learning_rate, eps=1e-5, fused=True)

    def inputs(obs: torch.Tensor) -> torch.Tensor:  # (..., N, D) -> (..., N, D + n_types)
        return torch.cat([obs, onehot.expand(*obs.shape[:-1], n_types)], dim=-1)

    def act(obs: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        dist = torch.distributions.Categorical(logits=masked_logits(agent.actor(inputs(obs)), mask))
        actions = dist.sample()
        return actions, dist.log_prob(actions)

    policies = eval_policies(lambda obs: agent.actor(inputs(obs)))
    training = Training(task, seed, budget, on_steps)
    training.start(policies)
    batch = config.num_envs * config.num_steps
    n_updates = -(-budget // batch)
    for update in range(n_updates):
        optimizer.param_groups[0]["lr"] = config.learning_rate * (1.0 - update / n_updates)
        ro = collector.collect(config.num_steps, act)
        training.advance(batch)

        with torch.no_grad():
            values = agent.critic(inputs(ro.obs)).squeeze(-1)
            next_value = agent.critic(inputs(ro.next_obs)).squeeze(-1) * ro.next_live
        advantages, returns = gae(
            ro.rewards, values, ro.live, ro.done, next_value, config.gamma, config.gae_lambda
        )

        # Flatten to rows, keep the live ones.
        live = ro.live.reshape(-1)
        b_obs = factor_rows(inputs(ro.obs).reshape(-1, n_obs + n_types)[live])
        b_mask = ro.mask.reshape(-1, n_actions)[live]
        b_actions = ro.actions.reshape(-1)[live]
        b_logp = ro.logp.reshape(-1)[live]
        b_adv = advantages.reshape(-1)[live]
        b_ret = returns.reshape(-1)[live]
        n_rows = len(b_obs)
        mb_size = max(1, n_rows // config.num_minibatches)
        for _epoch in range(config.update_epochs):
            order = torch.randperm(n_rows)
            for start in range(0, n_rows, mb_size):
                mb = order[start : start + mb_size]
                obs = b_obs[mb]
                dist = torch.distributions.Categorical(logits=masked_logits(agent.actor(obs), b_mask[mb]))
                logratio = dist.log_prob(b_actions[mb]) - b_logp[mb]
                ratio = logratio.exp()
                adv = b_adv[mb]
                adv = (adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8)
                pg_loss = torch.max(
                    -adv * ratio, -adv * ratio.clamp(1 - config.clip_coef, 1 + config.clip_coef)
                )
                v_loss = 0.5 * (agent.critic(obs).squeeze(-1) - b_ret[mb]).pow(2)
                loss = (
                    pg_loss.mean() - config.ent_coef * dist.entropy().mean() + config.vf_coef * v_loss.mean()
                )
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)
                optimizer.step()
        training.maybe_evaluate(policies)
    env.close()
    weights = {"actor": agent.actor.state_dict(), "critic": agent.critic.state_dict()}
    return training.finish(policies, weights, config=asdict(config))
