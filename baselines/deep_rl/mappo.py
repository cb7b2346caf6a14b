"""MAPPO: PPO with an actor per agent type and one centralised critic ``V(s)`` on the global
state (``RescueVectorEnv.state()``, :func:`baselines.deep_rl.onpolicy.global_state`).

The team learns the team reward (every agent's reward summed each step) as in MAPPO's
cooperative setting: the critic's advantage of a step is every live agent's advantage in
that step; the actors see only their own ``grid`` views. Minibatches are (step, env) pairs,
so each one holds the state and the agents acting in it. Rows of agents off the grid or of
an environment being reset carry no loss (:mod:`baselines.deep_rl.onpolicy`).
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
    collector = Collector(env, seed, with_state=True, reward_scale=config.reward_scale)
    n_agents, n_actions = env.n_agents, env.n_actions
    n_obs = int(np.prod(env.single_observation_space.shape))
    actor = TypeNets(env.world.agent_type, lambda: mlp(n_obs, config.hidden, n_actions, out_std=0.01))
    critic: nn.Module | None = None
    params: list[nn.Parameter] = []
    optimizer: optim.Adam | None = None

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
            params = [*actor.parameters(), *critic.parameters()]
            optimizer = optim.Adam(params, lr=config.learning_rate, eps=1e-5, fused=True)
        assert optimizer is not None
        optimizer.param_groups[0]["lr"] = config.learning_rate * (1.0 - update / n_updates)

        # The team's trajectory: summed rewards, live while any agent is, cut when the env's
        # episode ends.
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

        # Minibatches of (step, env) pairs in which some agent acts.
        pairs = team_live.reshape(-1)
        b_obs = factor_rows(ro.obs.reshape(-1, n_agents, n_obs)[pairs])
        b_mask = ro.mask.reshape(-1, n_agents, n_actions)[pairs]
        b_actions = ro.actions.reshape(-1, n_agents)[pairs]
        b_logp = ro.logp.reshape(-1, n_agents)[pairs]
        b_live = ro.live.reshape(-1, n_agents)[pairs].float()
        b_state = factor_rows(ro.state.reshape(-1, ro.state.shape[-1])[pairs])
        b_adv = advantages.reshape(-1)[pairs]
        b_ret = returns.reshape(-1)[pairs]
        n_pairs = len(b_obs)
        mb_size = max(1, n_pairs // config.num_minibatches)
        for _epoch in range(config.update_epochs):
            order = torch.randperm(n_pairs)
            for start in range(0, n_pairs, mb_size):
                mb = order[start : start + mb_size]
                adv = b_adv[mb]
                adv = ((adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8))[:, None]
                live = b_live[mb]
                dist = torch.distributions.Categorical(logits=masked_logits(actor(b_obs[mb]), b_mask[mb]))
                ratio = (dist.log_prob(b_actions[mb]) - b_logp[mb]).exp()
                clipped = ratio.clamp(1 - config.clip_coef, 1 + config.clip_coef)
                pg_loss = (torch.max(-adv * ratio, -adv * clipped) * live).sum() / live.sum()
                entropy = (dist.entropy() * live).sum() / live.sum()
                v_loss = 0.5 * (critic(b_state[mb]).squeeze(-1) - b_ret[mb]).pow(2).mean()
                loss = pg_loss - config.ent_coef * entropy + config.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(params, config.max_grad_norm)
                optimizer.step()
        training.maybe_evaluate(policies)
    env.close()
    weights = {"actor": actor.state_dict(), "critic": critic.state_dict() if critic else {}}
    return training.finish(policies, weights, config=asdict(config))
