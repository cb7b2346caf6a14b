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
    """width of the two hidden layers of every actor and of the critic"""
    learning_rate: float = 2.5e-4
    """Adam step size of the actors and the critic, annealed linearly to 0"""
    gamma: float = 0.99
    """discount factor"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    update_epochs: int = 4
    """passes over each rollout, for each type's actor and for the critic"""
    num_minibatches: int = 4
    """minibatches per pass"""
    clip_coef: float = 0.2
    """PPO's ratio clip"""
    ent_coef: float = 0.01
    """entropy bonus"""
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
    collector = Collector(env, seed, with_state=True, reward_scale=config.reward_scale)
    n_agents, n_actions = env.n_agents, env.n_actions
    n_obs = int(np.prod(env.single_observation_space.shape))
    actor = TypeNets(env.world.agent_type, lambda: mlp(n_obs, config.hidden, n_actions, out_std=0.01))
    actor_opts = [
        optim.Adam(net.parameters(), lr=config.learning_rate, eps=1e-5, fused=True) for net in actor.nets
    ]
    critic: nn.Module | None = None
    critic_opt: optim.Adam | None = None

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
        ro = collector.collect(config.num_steps, act)
        training.advance(batch)
        assert ro.state is not None
        assert ro.next_state is not None
        if critic is None:  # the state's size is known once the collector has produced one
            critic = mlp(ro.state.shape[-1], config.hidden, 1, out_std=1.0)
            critic_opt = optim.Adam(critic.parameters(), lr=config.learning_rate, eps=1e-5, fused=True)
        assert critic_opt is not None
        lr = config.learning_rate * (1.0 - update / n_updates)
        for opt in [*actor_opts, critic_opt]:
            opt.param_groups[0]["lr"] = lr

        team_live = ro.live.any(dim=-1)
        with torch.no_grad():
            values = critic(ro.state).squeeze(-1)
            next_value = critic(ro.next_state).squeeze(-1) * ro.next_live.any(dim=-1)
        advantages, returns = gae(
            ro.rewards.sum(dim=-1),
            values,
            team_live,
            ro.env_done,
            next_value,
            config.gamma,
            config.gae_lambda,
        )

        pairs = team_live.reshape(-1)
        b_obs = factor_rows(ro.obs.reshape(-1, n_agents, n_obs)[pairs])
        b_mask = ro.mask.reshape(-1, n_agents, n_actions)[pairs]
        b_actions = ro.actions.reshape(-1, n_agents)[pairs]
        b_logp = ro.logp.reshape(-1, n_agents)[pairs]
        b_live = ro.live.reshape(-1, n_agents)[pairs].float()
        b_state = factor_rows(ro.state.reshape(-1, ro.state.shape[-1])[pairs])
        b_ret = returns.reshape(-1)[pairs]
        b_adv = advantages.reshape(-1)[pairs]
        b_adv = (b_adv - b_adv.mean()) / (b_adv.std(unbiased=False) + 1e-8)  # once, as HARL does
        n_pairs = len(b_obs)
        mb_size = max(1, n_pairs // config.num_minibatches)

        # The actors, one type after another in a random order.
        factor = torch.ones(n_pairs)
        for t in torch.randperm(actor.n_types).tolist():
            idx = actor.agents[t]
            if not len(idx):
                continue
            net, opt = actor.nets[t], actor_opts[t]
            obs_t, mask_t, act_t = b_obs[:, idx], b_mask[:, idx], b_actions[:, idx]
            old_t, live_t = b_logp[:, idx], b_live[:, idx]
            for _epoch in range(config.update_epochs):
                order = torch.randperm(n_pairs)
                for start in range(0, n_pairs, mb_size):
                    mb = order[start : start + mb_size]
                    live = live_t[mb]
                    if not live.any():
                        continue
                    dist = torch.distributions.Categorical(logits=masked_logits(net(obs_t[mb]), mask_t[mb]))
                    ratio = (dist.log_prob(act_t[mb]) - old_t[mb]).exp()
                    adv = b_adv[mb, None]
                    clipped = ratio.clamp(1 - config.clip_coef, 1 + config.clip_coef)
                    surrogate = factor[mb, None] * torch.min(ratio * adv, clipped * adv)
                    pg_loss = -(surrogate * live).sum() / live.sum()
                    entropy = (dist.entropy() * live).sum() / live.sum()
                    loss = pg_loss - config.ent_coef * entropy
                    opt.zero_grad()
                    loss.backward()
                    nn.utils.clip_grad_norm_(net.parameters(), config.max_grad_norm)
                    opt.step()
            with torch.no_grad():  # this type's ratio over its agents, for the types after it
                dist = torch.distributions.Categorical(logits=masked_logits(net(obs_t), mask_t))
                log_ratio = ((dist.log_prob(act_t) - old_t) * live_t).sum(dim=-1)
                factor = factor * log_ratio.exp()

        # The critic.
        for _epoch in range(config.update_epochs):
            order = torch.randperm(n_pairs)
            for start in range(0, n_pairs, mb_size):
                mb = order[start : start + mb_size]
                v_loss = 0.5 * (critic(b_state[mb]).squeeze(-1) - b_ret[mb]).pow(2).mean()
                critic_opt.zero_grad()
                v_loss.backward()
                nn.utils.clip_grad_norm_(critic.parameters(), config.max_grad_norm)
                critic_opt.step()
        training.maybe_evaluate(policies)
    env.close()
    weights = {"actor": actor.state_dict(), "critic": critic.state_dict() if critic else {}}
    return training.finish(policies, weights, config=asdict(config))
