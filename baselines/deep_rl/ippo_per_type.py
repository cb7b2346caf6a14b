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

import numpy as np
import torch
from torch import nn, optim

from baselines.benchmark.evaluation import Outcome, TaskLike, Training
from baselines.deep_rl.onpolicy import (
    Collector,
    TypeNets,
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
    """width of the two hidden layers of every actor and critic"""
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
    agent_type = torch.as_tensor(env.world.agent_type)
    actor = TypeNets(env.world.agent_type, lambda: mlp(n_obs, config.hidden, n_actions, out_std=0.01))
    critic = TypeNets(env.world.agent_type, lambda: mlp(n_obs, config.hidden, 1, out_std=1.0))
    params = [*actor.parameters(), *critic.parameters()]
    optimizer = optim.Adam(params, lr=config.learning_rate, eps=1e-5, fused=True)

    def act(obs: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        dist = torch.distributions.Categorical(logits=masked_logits(actor(obs), mask))
        actions = dist.sample()
        return actions, dist.log_prob(actions)

    policies = eval_policies(actor)
    training = Training(task, seed, budget, on_steps)
    training.start(policies)
    batch = config.num_envs * config.num_steps
    n_updates = -(-budget // batch)
    for update in range(n_updates):
        optimizer.param_groups[0]["lr"] = config.learning_rate * (1.0 - update / n_updates)
        ro = collector.collect(config.num_steps, act)
        training.advance(batch)

        with torch.no_grad():
            values = critic(ro.obs).squeeze(-1)
            next_value = critic(ro.next_obs).squeeze(-1) * ro.next_live
        advantages, returns = gae(
            ro.rewards, values, ro.live, ro.done, next_value, config.gamma, config.gae_lambda
        )

        # Flatten to rows with their agent's type, keep the live ones.
        live = ro.live.reshape(-1)
        b_type = agent_type.expand(*ro.live.shape).reshape(-1)[live]
        b_obs = factor_rows(ro.obs.reshape(-1, n_obs)[live])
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
                adv = b_adv[mb]
                adv = (adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8)
                loss = torch.zeros(())
                for t, (a_net, c_net) in enumerate(zip(actor.nets, critic.nets, strict=True)):
                    sel = b_type[mb] == t
                    if not sel.any():
                        continue
                    rows = mb[sel]
                    obs = b_obs[rows]
                    dist = torch.distributions.Categorical(logits=masked_logits(a_net(obs), b_mask[rows]))
                    ratio = (dist.log_prob(b_actions[rows]) - b_logp[rows]).exp()
                    a = adv[sel]
                    clipped = ratio.clamp(1 - config.clip_coef, 1 + config.clip_coef)
                    pg_loss = torch.max(-a * ratio, -a * clipped)
                    v_loss = 0.5 * (c_net(obs).squeeze(-1) - b_ret[rows]).pow(2)
                    # Sums over this type's rows; divided by all rows below: the mean over rows.
                    loss = loss + (
                        pg_loss.sum() - config.ent_coef * dist.entropy().sum() + config.vf_coef * v_loss.sum()
                    )
                loss = loss / len(mb)
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(params, config.max_grad_norm)
                optimizer.step()
        training.maybe_evaluate(policies)
    env.close()
    weights = {"actor": actor.state_dict(), "critic": critic.state_dict()}
    return training.finish(policies, weights, config=asdict(config))
