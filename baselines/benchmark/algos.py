"""The benchmark's algorithms by name. Each learner is a module with a function
``train(task, seed, budget, config=None, on_steps=None) -> LearnerResult`` and, for the deep ones,
a ``Config`` dataclass of its hyper-parameters; the modules are imported only when a run
needs them, so the registry (and the command line) work without torch."""

from __future__ import annotations

import dataclasses
import difflib
import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from baselines.benchmark.evaluation import LearnerResult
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
    trains: bool = True
    """False for a reference policy: no training, its runs have budget 0"""

    def applies(self, task: Task) -> bool:
        return task.tabular or not self.tabular

    def _train_fn(self) -> Callable[..., LearnerResult]:
        fn: Callable[..., LearnerResult] = getattr(importlib.import_module(self.module), self.function)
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

    def make_config(self, overrides: Mapping[str, str]) -> Any:
        """The learner's ``Config`` with ``overrides`` (field name -> text, converted to the
        field's type: ``true``/``false`` for booleans, ``none`` for an optional field); None
        without overrides (the learner's defaults). An unknown field or a value of the wrong
        type is a ``ValueError`` naming it."""
        if not overrides:
            return None
        module = importlib.import_module(self.module)
        if not hasattr(module, "Config"):
            raise ValueError(f"--config: {self.name} has no hyper-parameters to set")
        defaults = module.Config()
        fields = {f.name: getattr(defaults, f.name) for f in dataclasses.fields(defaults)}
        values: dict[str, Any] = {}
        for key, text in overrides.items():
            if key not in fields:
                close = difflib.get_close_matches(key, fields, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise ValueError(
                    f"--config: {self.name} has no field {key!r}; {hint}its fields: {', '.join(fields)}"
                )
            values[key] = _parse_field(key, text, fields[key])
        return dataclasses.replace(defaults, **values)

    def train(
        self,
        task: Task,
        seed: int,
        budget: int,
        on_steps: Callable[[int], None] | None = None,
        config: Mapping[str, str] | None = None,
    ) -> LearnerResult:
        return self._train_fn()(task, seed, budget, self.make_config(config or {}), on_steps)


def _parse_field(key: str, text: str, default: Any) -> Any:
    lowered = text.strip().lower()
    if lowered == "none":
        return None
    if isinstance(default, bool):
        if lowered not in ("true", "false"):
            raise ValueError(f"--config: {key} is true or false, got {text!r}")
        return lowered == "true"
    kind = int if isinstance(default, int) else float
    try:
        return kind(text)
    except ValueError:
        raise ValueError(f"--config: {key} is a number ({kind.__name__}), got {text!r}") from None


ALGOS: dict[str, Algo] = {
    a.name: a
    for a in (
        Algo(
            "random",
            "baselines.benchmark.simple",
            "train_random",
            "uniformly random legal actions",
            False,
            trains=False,
        ),
        Algo(
            "leave",
            "baselines.benchmark.reference",
            "train_leave",
            "reference: every agent walks a shortest path to the exit (full state, no training)",
            False,
            trains=False,
        ),
        Algo(
            "planner",
            "baselines.benchmark.reference",
            "train_planner",
            "reference: a heuristic planner on the full state, hidden targets included (no training)",
            False,
            trains=False,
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
