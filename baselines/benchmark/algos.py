"""The benchmark's algorithms by name. Each learner is a module with a function
``train(task, seed, budget, config=None, on_steps=None) -> Outcome`` and, for the deep ones,
a ``Config`` dataclass of its hyper-parameters; the modules are imported only when a run
needs them, so the registry (and the command line) work without torch."""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from baselines.benchmark.evaluation import Outcome
from baselines.benchmark.tasks import Task

__all__ = ["ALGOS", "Algo"]


@dataclass(frozen=True)
class Algo:
    """One algorithm of the benchmark."""

    name: str
    module: str
    """the module that trains it"""
    function: str
    """its training function in ``module``"""
    description: str
    needs_torch: bool = True
    tabular: bool = False
    """runs only on tasks where a tabular state applies (``Task.tabular``)"""

    def applies(self, task: Task) -> bool:
        return task.tabular or not self.tabular

    def _train_fn(self) -> Callable[..., Outcome]:
        fn: Callable[..., Outcome] = getattr(importlib.import_module(self.module), self.function)
        return fn

    def config(self) -> dict[str, Any]:
        """The default hyper-parameters (what a saved run records)."""
        module = importlib.import_module(self.module)
        if hasattr(module, "Config"):
            return dataclasses.asdict(module.Config())
        if self.tabular:
            from baselines.tabular.runs import QConfig

            return QConfig().to_dict()
        return {}

    def train(
        self, task: Task, seed: int, budget: int, on_steps: Callable[[int], None] | None = None
    ) -> Outcome:
        return self._train_fn()(task, seed, budget, None, on_steps)


ALGOS: dict[str, Algo] = {
    a.name: a
    for a in (
        Algo("random", "baselines.benchmark.simple", "train_random", "uniformly random legal actions", False),
        Algo(
            "leave",
            "baselines.benchmark.reference",
            "train_leave",
            "reference: every agent walks a shortest path to the exit (full state, no training)",
            False,
        ),
        Algo(
            "planner",
            "baselines.benchmark.reference",
            "train_planner",
            "reference: a heuristic planner on the full state, hidden targets included (no training)",
            False,
        ),
        Algo(
            "tabular_q",
            "baselines.benchmark.simple",
            "train_tabular_q",
            "the paper's independent tabular Q-learners (state: the agent's cell)",
            False,
            tabular=True,
        ),
        Algo(
            "ippo", "baselines.deep_rl.ippo", "train", "PPO, one network for all agents, type one-hot input"
        ),
        Algo("ippo_per_type", "baselines.deep_rl.ippo_per_type", "train", "PPO, one network per agent type"),
        Algo("mappo", "baselines.deep_rl.mappo", "train", "actor per type, centralised critic on the state"),
        Algo(
            "happo", "baselines.deep_rl.happo", "train", "sequential per-type updates, importance correction"
        ),
    )
}
