"""The two reference points beside the deep learners: ``random`` (uniformly random legal
actions, no training) and ``tabular_q`` (the paper's independent tabular Q-learners).

``tabular_q`` trains :func:`baselines.tabular.vector_qlearning.train_batch` (one run, the
paper's hyper-parameters, state: the agent's cell) for ``budget // max_cycles`` episodes,
so at most the budget in env-steps (the steps it used are stored), then evaluates the
greedy tables once: the learner hands back its tables only at the end, so its learning
curve has two points, before and after training. Its greedy action is the paper's: the
highest Q-value, ties to the lowest action index.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from baselines.benchmark.evaluation import Outcome, Policy, TaskLike, Training, random_policy

__all__ = ["train_random", "train_tabular_q"]


def train_random(
    task: TaskLike, seed: int, budget: int, config: Any = None, on_steps: Callable[[int], None] | None = None
) -> Outcome:
    """No training: one evaluation of random legal actions (``default_rng(seed)``)."""
    training = Training(task, seed, 0, on_steps)
    policy = random_policy(seed)
    training.start(policy)
    return training.finish(policy, config={})


def _greedy_tables(tables: np.ndarray, cols: int) -> Policy:
    """``tables`` (N, cells, A): each agent's greedy action in its cell."""
    agents = np.arange(tables.shape[0])

    def act(obs: np.ndarray, infos: dict[str, np.ndarray]) -> np.ndarray:
        pos = infos["position"]
        cell = pos[..., 0] * cols + pos[..., 1]  # (E, N)
        return np.asarray(tables[agents[None, :], cell].argmax(axis=-1))

    return act


def train_tabular_q(
    task: Any, seed: int, budget: int, config: Any = None, on_steps: Callable[[int], None] | None = None
) -> Outcome:
    # The paper's learner, imported by its public module name (not copied).
    from baselines.tabular.runs import QConfig
    from baselines.tabular.vector_qlearning import train_batch

    qconfig = config or QConfig()
    scn = task.train_scenario()
    episodes = max(1, budget // scn.max_cycles)
    training = Training(task, seed, budget, on_steps)
    probe = task.make_env(1, seed=seed)
    zeros = np.zeros((probe.n_agents, probe.n_cells, probe.n_actions))
    cols = probe.world.cols
    probe.close()
    training.start(_greedy_tables(zeros, cols))
    result = train_batch([scn], qconfig, [seed], episodes=episodes)
    training.advance(int(sum(result.lengths[0])))
    tables = np.stack(result.q_tables[0])
    return training.finish(_greedy_tables(tables, cols), config={**qconfig.to_dict(), "episodes": episodes})
