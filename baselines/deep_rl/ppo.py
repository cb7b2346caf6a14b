"""The PPO update the four on-policy learners share: their hyper-parameters
(:class:`PPOConfig`, which each learner's ``Config`` specialises), the step size and entropy
schedules (:func:`schedule`), the epochs of minibatches (:func:`minibatches`), the clipped
surrogate (:func:`clipped_loss`) and the optimiser's step (:class:`Optimiser`).

What differs between the learners is what a row is and a minibatch's loss. A learner's
update reads::

    for mb in minibatches(n_rows, config):
        loss = ...  # of the rows ``mb``, from normalise() and clipped_loss()
        optimiser.step(loss)

after ``optimiser.set_lr(lr)`` with ``lr, ent_coef = schedule(config, update, n_updates)``.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import torch
from torch import nn, optim

__all__ = ["Optimiser", "PPOConfig", "clipped_loss", "minibatches", "normalise", "schedule"]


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
