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
from typing import Any

import numpy as np
import torch
from torch import nn

from baselines.benchmark.evaluation import LearnerResult, RunTracker, TaskLike
from baselines.deep_rl.onpolicy import (
    Collector,
    FactoredRows,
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
    """:class:`~baselines.deep_rl.ppo.PPOConfig`, and actor and critic share one loss."""

    vf_coef: float = 0.5
    """value loss weight"""


class TypeInput(nn.Sequential):
    """An :func:`~baselines.deep_rl.onpolicy.mlp` on the agent's observation with its type's
    one-hot appended: ``forward`` maps ``(..., N, D)`` to ``(..., N, out)``. The update calls
    :meth:`inputs` once on a rollout and :meth:`layers` on its (factored) rows."""

    def __init__(self, onehot: torch.Tensor, net: nn.Sequential) -> None:
        super().__init__(*net)
        self.onehot: torch.Tensor
        self.register_buffer("onehot", onehot, persistent=False)  # (N, n_types); not a weight

    def inputs(self, obs: torch.Tensor) -> torch.Tensor:  # (..., N, D) -> (..., N, D + n_types)
        return torch.cat([obs, self.onehot.expand(*obs.shape[:-1], self.onehot.shape[-1])], dim=-1)

    def layers(self, x: torch.Tensor | FactoredRows) -> torch.Tensor:
        return super().forward(x)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.layers(self.inputs(obs))


def build(env: Any, config: Config) -> dict[str, nn.Module]:
    """One actor and one critic for every agent (:class:`TypeInput`)."""
    n_obs = int(np.prod(env.single_observation_space.shape))
    n_types = len(env.world.types)
    onehot = torch.eye(n_types)[torch.as_tensor(env.world.agent_type)]
    return {
        "actor": TypeInput(onehot, mlp(n_obs + n_types, config.hidden, env.n_actions, out_std=0.01)),
        "critic": TypeInput(onehot, mlp(n_obs + n_types, config.hidden, 1, out_std=1.0)),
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
    nets = build(env, config)
    actor, critic = nets["actor"], nets["critic"]
    assert isinstance(actor, TypeInput)
    assert isinstance(critic, TypeInput)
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

        # Flatten to rows, keep the live ones.
        live = ro.live.reshape(-1)
        inputs = actor.inputs(ro.obs)
        b_obs = factor_rows(inputs.reshape(-1, inputs.shape[-1])[live])
        b_mask = ro.mask.reshape(-1, env.n_actions)[live]
        b_actions = ro.actions.reshape(-1)[live]
        b_logp = ro.logp.reshape(-1)[live]
        b_adv = advantages.reshape(-1)[live]
        b_ret = returns.reshape(-1)[live]

        for mb in minibatches(len(b_obs), config):
            obs = b_obs[mb]
            dist = torch.distributions.Categorical(logits=masked_logits(actor.layers(obs), b_mask[mb]))
            ratio = (dist.log_prob(b_actions[mb]) - b_logp[mb]).exp()
            pg_loss = clipped_loss(ratio, normalise(b_adv[mb]), config.clip_coef)
            v_loss = 0.5 * (critic.layers(obs).squeeze(-1) - b_ret[mb]).pow(2)
            optimiser.step(pg_loss.mean() - ent_coef * dist.entropy().mean() + config.vf_coef * v_loss.mean())
        tracker.maybe_evaluate(policies)
    env.close()
    weights = {name: net.state_dict() for name, net in nets.items()}
    return tracker.finish(policies, weights, config=asdict(config))
