"""Deep multi-agent RL reference results on a fixed task suite: ``python -m baselines.benchmark``.

``TASKS`` (:mod:`.tasks`) names the tasks with their env keywords, training budgets and
evaluation protocol; ``ALGOS`` (:mod:`.algos`) the algorithms: ``random``, ``tabular_q``
and the four PyTorch learners of :mod:`baselines.deep_rl` (``ippo``, ``ippo_per_type``,
``mappo``, ``happo``). :mod:`.evaluation` evaluates and times every learner alike,
:mod:`.runner` trains and saves runs, :mod:`.report` writes the outputs. See
docs/benchmark.md.
"""

from __future__ import annotations

from baselines.benchmark.algos import ALGOS, Algo
from baselines.benchmark.tasks import TASKS, Task

__all__ = ["ALGOS", "TASKS", "Algo", "Task"]
