"""The PPO run the four on-policy learners share: their hyper-parameters (:class:`PPOConfig`,
which each learner's ``Config`` is or specialises), the run itself (:class:`PPOLearner`:
rollouts on the batched env, an update after each, the evaluations, the saved weights), the
step size and entropy schedules (:func:`schedule`), the epochs of minibatches
(:func:`minibatches`), the clipped surrogate (:func:`clipped_loss`) and the optimiser's step
(:class:`Optimiser`).

What differs between the learners is their networks (``build``), what a row is and a
minibatch's loss: the ``update`` that :class:`PPOLearner` calls after each rollout. It reads::

    for mb in minibatches(n_rows, config):
        loss = ...  # of the rows ``mb``, from normalise() and clipped_loss()
        optimiser.step(loss)

with the optimisers it made and set to this update's step size and ``ent_coef``
(:func:`schedule`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from typing import Any, Generic, TypeVar

import torch
from torch import nn, optim

from baselines.benchmark.evaluation import LearnerResult, RunTracker, TaskLike
from baselines.deep_rl.onpolicy import Collector, Rollout, eval_policies, sampler, seed_everything

__all__ = [
    "OneLossConfig",
    "Optimiser",
    "PPOConfig",
    "PPOLearner",
    "clipped_loss",
    "live_mean",
    "minibatches",
    "normalise",
    "one_optimiser",
    "schedule",
]


@dataclass
class PPOConfig:
    num_envs: int = 64
    """environments stepped in lockstep"""
    num_steps: int = 32
    """lockstep steps per rollout (a rollout: num_envs * num_steps env-steps)"""
    hidden: int = 64
    """width of the two hidden layers of every actor and critic"""
    learning_rate: float = 1e-3
    """Adam step size (of every optimiser); cleanrl's 2.5e-4 annealed to 0 froze learning
    within the benchmark's budgets (the ablation of docs/benchmark.md)"""
    anneal_lr: bool = False
    """Adam step size annealed linearly to 0 over the run (cleanrl's default: True)"""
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
    ent_coef_final: float | None = None
    """if set, the entropy bonus is annealed linearly from ``ent_coef`` to it over the run;
    None: constant"""
    max_grad_norm: float = 0.5
    """gradient clip"""
    reward_scale: float = 0.1
    """rewards are multiplied by this before learning (returns of tens of points)"""


@dataclass
class OneLossConfig(PPOConfig):
    """:class:`PPOConfig`, and the actors and critic learn from one loss (one optimiser)."""

    vf_coef: float = 0.5
    """value loss weight"""


def schedule(config: PPOConfig, update: int, n_updates: int) -> tuple[float, float]:
    """The step size and entropy coefficient of update ``update`` (from 0) of ``n_updates``:
    both move linearly with the fraction ``update / n_updates`` of the run done before it, so
    the first update has ``learning_rate`` and ``ent_coef`` and the end of the run (after the
    last update) 0 and ``ent_coef_final``."""
    done = update / n_updates
    lr = config.learning_rate * (1.0 - done) if config.anneal_lr else config.learning_rate
    ent_coef = config.ent_coef
    if config.ent_coef_final is not None:
        ent_coef += (config.ent_coef_final - config.ent_coef) * done
    return lr, ent_coef


def normalise(adv: torch.Tensor) -> torch.Tensor:
    """Advantages with mean 0 and standard deviation 1."""
    return (adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8)


def clipped_loss(ratio: torch.Tensor, adv: torch.Tensor, clip_coef: float) -> torch.Tensor:
    """PPO's clipped surrogate, negated (a loss), per row: the worse of the ratio's and the
    clipped ratio's objective."""
    return torch.max(-adv * ratio, -adv * ratio.clamp(1 - clip_coef, 1 + clip_coef))


def live_mean(x: torch.Tensor, live: torch.Tensor) -> torch.Tensor:
    """The mean of ``x`` over the rows where ``live`` (0.0 or 1.0, of ``x``'s shape) is 1."""
    return (x * live).sum() / live.sum()


def minibatches(n_rows: int, config: PPOConfig) -> Iterator[torch.Tensor]:
    """The rows' indices in minibatches: ``update_epochs`` passes over ``n_rows`` rows, each in a
    fresh random order cut into ``num_minibatches`` minibatches (a last smaller one when they
    do not divide)."""
    mb_size = max(1, n_rows // config.num_minibatches)
    for _epoch in range(config.update_epochs):
        order = torch.randperm(n_rows)
        for start in range(0, n_rows, mb_size):
            yield order[start : start + mb_size]


class Optimiser:
    """Adam on ``params`` (eps 1e-5 as in cleanrl) whose :meth:`step` takes a loss: its
    gradient, clipped to ``max_grad_norm``, makes one step at the step size last set."""

    def __init__(self, params: Iterable[nn.Parameter], config: PPOConfig) -> None:
        self.params = list(params)
        self.max_grad_norm = config.max_grad_norm
        self.adam = optim.Adam(self.params, lr=config.learning_rate, eps=1e-5, fused=True)

    def set_lr(self, lr: float) -> None:
        self.adam.param_groups[0]["lr"] = lr

    def step(self, loss: torch.Tensor) -> None:
        self.adam.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(self.params, self.max_grad_norm)
        self.adam.step()


Nets = dict[str, nn.Module]
"""A learner's networks by name: ``"actor"`` (observations to logits) and ``"critic"``."""
ConfigT = TypeVar("ConfigT", bound=PPOConfig)


def one_optimiser(nets: Nets, config: PPOConfig) -> list[Optimiser]:
    """One :class:`Optimiser` on the actor's and the critic's parameters (one loss)."""
    return [Optimiser([*nets["actor"].parameters(), *nets["critic"].parameters()], config)]


Update = Callable[[Rollout, Nets, list[Optimiser], ConfigT, float], None]
"""``update(rollout, nets, optimisers, config, ent_coef)``: a learner's update after a rollout."""


@dataclass(frozen=True)
class PPOLearner(Generic[ConfigT]):
    """An on-policy learner, called as its ``train(task, seed, budget, config=None,
    on_steps=None)``: ``config.num_envs`` environments of ``task`` stepped in rollouts of
    ``config.num_steps`` by the actor's sampled policy (the global state too ``with_state``)
    until ``budget`` env-steps, each rollout followed by ``update``; evaluated as the
    benchmark's :class:`RunTracker` asks, with the nets' final weights and ``config`` in the
    result. What makes a learner is its fields."""

    config: type[ConfigT]
    """its hyper-parameters, and the default ones"""
    build: Callable[[Any, ConfigT], Nets]
    """its networks for an env"""
    update: Update[ConfigT]
    optimisers: Callable[[Nets, ConfigT], list[Optimiser]] = one_optimiser
    """its optimisers for the networks, each set to the schedule's step size"""
    with_state: bool = False
    """whether the rollouts hold the global state (a centralised critic)"""

    def __call__(
        self,
        task: TaskLike,
        seed: int,
        budget: int,
        config: ConfigT | None = None,
        on_steps: Callable[[int], None] | None = None,
    ) -> LearnerResult:
        config = config or self.config()
        seed_everything(seed)
        env = task.make_env(config.num_envs, seed=seed)
        collector = Collector(env, seed, with_state=self.with_state, reward_scale=config.reward_scale)
        nets = self.build(env, config)
        actor = nets["actor"]
        opts = self.optimisers(nets, config)

        policies = eval_policies(actor)
        tracker = RunTracker(task, seed, budget, on_steps)
        tracker.start(policies)
        batch = config.num_envs * config.num_steps
        n_updates = -(-budget // batch)
        for i in range(n_updates):
            lr, ent_coef = schedule(config, i, n_updates)
            for opt in opts:
                opt.set_lr(lr)
            ro = collector.collect(config.num_steps, sampler(actor))
            tracker.advance(batch)
            self.update(ro, nets, opts, config, ent_coef)
            tracker.maybe_evaluate(policies)
        env.close()
        weights = {name: net.state_dict() for name, net in nets.items()}
        return tracker.finish(policies, weights, config=asdict(config))
