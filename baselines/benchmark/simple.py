"""The two reference points beside the deep learners: ``random`` (uniformly random legal
actions, no training) and ``tabular_q`` (the paper's independent tabular Q-learners).

``tabular_q`` trains :func:`baselines.tabular.vector_qlearning.train_batch` (one run, the
paper's hyper-parameters, state: the agent's cell) for exactly the budget in env-steps, as
the deep learners count them (the episode running then is cut), then evaluates its tables
once: the learner hands back its tables only at the end, so its learning curve has two
points, before and after training. Its greedy action is the paper's: the highest Q-value,
ties to the lowest action index; its sampled policy is the one it trained with,
epsilon-greedy (with probability ``epsilon`` any action uniformly, else the highest Q-value,
ties broken uniformly).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from baselines.benchmark.evaluation import LearnerResult, Policies, RunTracker, TaskLike, random_legal_actions

__all__ = ["train_random", "train_tabular_q"]


def train_random(
    task: TaskLike, seed: int, budget: int, config: Any = None, on_steps: Callable[[int], None] | None = None
) -> LearnerResult:
    """No training: one evaluation of random legal actions."""
    tracker = RunTracker(task, seed, 0, on_steps)
    policies = {"sampled": random_legal_actions}
    tracker.start(policies)
    return tracker.finish(policies, config={})


def _table_policies(tables: np.ndarray, cols: int, epsilon: float) -> Policies:
    """``tables`` (N, cells, A): each agent's greedy and epsilon-greedy action in its cell."""
    agents = np.arange(tables.shape[0])

    def values(infos: dict[str, np.ndarray]) -> np.ndarray:
        pos = infos["position"]
        return np.asarray(tables[agents[None, :], pos[..., 0] * cols + pos[..., 1]])  # (E, N, A)

    def greedy(obs: np.ndarray, infos: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
        return values(infos).argmax(axis=-1)

    def sampled(obs: np.ndarray, infos: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
        q = values(infos)
        tied = q == q.max(axis=-1, keepdims=True)
        best = (rng.random(q.shape) * tied).argmax(axis=-1)  # a uniform pick among the ties
        explore = rng.random(q.shape[:-1]) < epsilon
        return np.where(explore, rng.integers(0, q.shape[-1], q.shape[:-1]), best)

    return {"sampled": sampled, "greedy": greedy}


def train_tabular_q(
    task: Any, seed: int, budget: int, config: Any = None, on_steps: Callable[[int], None] | None = None
) -> LearnerResult:
    # The paper's learner, imported by its public module name (not copied).
    from baselines.tabular.runs import QConfig
    from baselines.tabular.vector_qlearning import train_batch

    qconfig = config or QConfig()
    scn = task.train_scenario()
    tracker = RunTracker(task, seed, budget, on_steps)
    probe = task.make_env(1, seed=seed)
    zeros = np.zeros((probe.n_agents, probe.n_cells, probe.n_actions))
    cols = probe.world.cols
    probe.close()
    tracker.start(_table_policies(zeros, cols, qconfig.epsilon))
    # Every episode takes at least one step: ``budget`` episodes outlast the budget.
    result = train_batch([scn], qconfig, [seed], episodes=budget, max_env_steps=budget)
    tracker.advance(budget)
    tables = np.stack(result.q_tables[0])
    policies = _table_policies(tables, cols, qconfig.epsilon)
    episodes = len(result.totals[0])
    return tracker.finish(policies, config={**qconfig.to_dict(), "episodes_completed": episodes})
