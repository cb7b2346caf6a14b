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

import torch

from baselines.benchmark.evaluation import LearnerResult, RunTracker, TaskLike
from baselines.deep_rl import mappo
from baselines.deep_rl.onpolicy import (
    Collector,
    TypeNets,
    eval_policies,
    factor_rows,
    masked_logits,
    sampler,
    seed_everything,
    team_advantages,
)
from baselines.deep_rl.ppo import Optimiser, PPOConfig, clipped_loss, minibatches, normalise, schedule

__all__ = ["Config", "build", "train"]


@dataclass
class Config(PPOConfig):
    """:class:`~baselines.deep_rl.ppo.PPOConfig`; ``update_epochs`` passes are made for each
    type's actor and for the critic, each with its own optimiser (so no value loss weight)."""


build = mappo.build
"""MAPPO's networks: an actor per agent type and one critic on the global state."""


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
    collector = Collector(env, seed, with_state=True, reward_scale=config.reward_scale)
    n_agents, n_actions = env.n_agents, env.n_actions
    nets = build(env, config)
    actor, critic = nets["actor"], nets["critic"]
    assert isinstance(actor, TypeNets)
    actor_opts = [Optimiser(net.parameters(), config) for net in actor.nets]
    critic_opt = Optimiser(critic.parameters(), config)

    policies = eval_policies(actor)
    tracker = RunTracker(task, seed, budget, on_steps)
    tracker.start(policies)
    batch = config.num_envs * config.num_steps
    n_updates = -(-budget // batch)
    for update in range(n_updates):
        lr, ent_coef = schedule(config, update, n_updates)
        for opt in [*actor_opts, critic_opt]:
            opt.set_lr(lr)
        ro = collector.collect(config.num_steps, sampler(actor))
        tracker.advance(batch)
        team_live, advantages, returns = team_advantages(ro, critic, config.gamma, config.gae_lambda)
        assert ro.state is not None

        pairs = team_live.reshape(-1)
        b_obs = factor_rows(ro.obs.reshape(-1, n_agents, ro.obs.shape[-1])[pairs])
        b_mask = ro.mask.reshape(-1, n_agents, n_actions)[pairs]
        b_actions = ro.actions.reshape(-1, n_agents)[pairs]
        b_logp = ro.logp.reshape(-1, n_agents)[pairs]
        b_live = ro.live.reshape(-1, n_agents)[pairs].float()
        b_state = factor_rows(ro.state.reshape(-1, ro.state.shape[-1])[pairs])
        b_ret = returns.reshape(-1)[pairs]
        b_adv = normalise(advantages.reshape(-1)[pairs])  # once, as HARL does
        n_pairs = len(b_obs)

        # The actors, one type after another in a random order.
        factor = torch.ones(n_pairs)
        for t in torch.randperm(actor.n_types).tolist():
            idx = actor.agents[t]
            if not len(idx):
                continue
            net, opt = actor.nets[t], actor_opts[t]
            obs_t, mask_t, act_t = b_obs[:, idx], b_mask[:, idx], b_actions[:, idx]
            old_t, live_t = b_logp[:, idx], b_live[:, idx]

            for mb in minibatches(n_pairs, config):
                live = live_t[mb]
                if not live.any():
                    continue
                dist = torch.distributions.Categorical(logits=masked_logits(net(obs_t[mb]), mask_t[mb]))
                ratio = (dist.log_prob(act_t[mb]) - old_t[mb]).exp()
                surrogate = factor[mb, None] * clipped_loss(ratio, b_adv[mb, None], config.clip_coef)
                pg_loss = (surrogate * live).sum() / live.sum()
                entropy = (dist.entropy() * live).sum() / live.sum()
                opt.step(pg_loss - ent_coef * entropy)
            with torch.no_grad():  # this type's ratio over its agents, for the types after it
                dist = torch.distributions.Categorical(logits=masked_logits(net(obs_t), mask_t))
                log_ratio = ((dist.log_prob(act_t) - old_t) * live_t).sum(dim=-1)
                factor = factor * log_ratio.exp()

        # The critic.
        for mb in minibatches(n_pairs, config):
            critic_opt.step(0.5 * (critic(b_state[mb]).squeeze(-1) - b_ret[mb]).pow(2).mean())
        tracker.maybe_evaluate(policies)
    env.close()
    weights = {name: net.state_dict() for name, net in nets.items()}
    return tracker.finish(policies, weights, config=asdict(config))
