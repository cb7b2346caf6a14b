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
from typing import Any

import numpy as np
import torch
from torch import nn

from baselines.benchmark.evaluation import LearnerResult, RunTracker, TaskLike
from baselines.deep_rl.onpolicy import (
    Collector,
    TypeNets,
    eval_policies,
    factor_rows,
    masked_logits,
    mlp,
    sampler,
    seed_everything,
    state_size,
    team_advantages,
)
from baselines.deep_rl.ppo import Optimiser, PPOConfig, clipped_loss, minibatches, normalise, schedule

__all__ = ["Config", "build", "train"]


@dataclass
class Config(PPOConfig):
    """:class:`~baselines.deep_rl.ppo.PPOConfig`, and the actors and the critic share one loss."""

    vf_coef: float = 0.5
    """value loss weight"""


def build(env: Any, config: PPOConfig) -> dict[str, nn.Module]:
    """An actor per agent type (:class:`~baselines.deep_rl.onpolicy.TypeNets`) and one critic
    on the global state (:func:`~baselines.deep_rl.onpolicy.global_state`)."""
    n_obs = int(np.prod(env.single_observation_space.shape))
    return {
        "actor": TypeNets(
            env.world.agent_type, lambda: mlp(n_obs, config.hidden, env.n_actions, out_std=0.01)
        ),
        "critic": mlp(state_size(env), config.hidden, 1, out_std=1.0),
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
    collector = Collector(env, seed, with_state=True, reward_scale=config.reward_scale)
    n_agents, n_actions = env.n_agents, env.n_actions
    nets = build(env, config)
    actor, critic = nets["actor"], nets["critic"]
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
        team_live, advantages, returns = team_advantages(ro, critic, config.gamma, config.gae_lambda)
        assert ro.state is not None

        # Minibatches of (step, env) pairs in which some agent acts.
        pairs = team_live.reshape(-1)
        b_obs = factor_rows(ro.obs.reshape(-1, n_agents, ro.obs.shape[-1])[pairs])
        b_mask = ro.mask.reshape(-1, n_agents, n_actions)[pairs]
        b_actions = ro.actions.reshape(-1, n_agents)[pairs]
        b_logp = ro.logp.reshape(-1, n_agents)[pairs]
        b_live = ro.live.reshape(-1, n_agents)[pairs].float()
        b_state = factor_rows(ro.state.reshape(-1, ro.state.shape[-1])[pairs])
        b_adv = advantages.reshape(-1)[pairs]
        b_ret = returns.reshape(-1)[pairs]

        for mb in minibatches(len(b_obs), config):
            adv = normalise(b_adv[mb])[:, None]  # the step's advantage, for each of its agents
            live = b_live[mb]
            dist = torch.distributions.Categorical(logits=masked_logits(actor(b_obs[mb]), b_mask[mb]))
            ratio = (dist.log_prob(b_actions[mb]) - b_logp[mb]).exp()
            pg_loss = (clipped_loss(ratio, adv, config.clip_coef) * live).sum() / live.sum()
            entropy = (dist.entropy() * live).sum() / live.sum()
            v_loss = 0.5 * (critic(b_state[mb]).squeeze(-1) - b_ret[mb]).pow(2).mean()
            optimiser.step(pg_loss - ent_coef * entropy + config.vf_coef * v_loss)
        tracker.maybe_evaluate(policies)
    env.close()
    weights = {name: net.state_dict() for name, net in nets.items()}
    return tracker.finish(policies, weights, config=asdict(config))
