"""Backends: how a batch of training runs gets executed.

The experiment scripts never train anything themselves. They build a list of
:class:`RunSpec` (one per experiment, configuration and seed), drop those already saved in
``--out``, hand the rest to a backend, and save every :class:`RunResult` the backend yields,
as soon as it is yielded. So a backend only has to turn specs into results.

The interface, for whoever adds a backend (``--backend vector``, ``--backend ray``)::

    @dataclass(frozen=True)
    class Backend:
        name: str      # the --backend value
        learner: str   # identity of the numbers it computes (see below)
        run: Callable[[Sequence[RunSpec], BackendOptions], Iterator[tuple[RunSpec, RunResult]]]
        add_arguments: Callable[[argparse.ArgumentParser], None] | None = None

- ``run(specs, options)`` must yield exactly one ``(spec, result)`` per spec, in any order,
  each as soon as it is finished (the caller saves it at once, which is what makes an
  interrupted call lose only the runs in progress). It must not write to ``--out``.
- A result must depend only on its spec (never on ``options.jobs``, on batching or on
  scheduling), so that the same seeds give the same numbers whatever the parallelism.
- ``learner`` names the numerical procedure. Saved runs are keyed by it: a run saved by a
  backend with the same ``learner`` is reused, one with another ``learner`` is not. A backend
  that produces bit-identical results to ``scalar`` (e.g. Ray tasks calling
  :func:`run_spec`, or the default ``auto``, which batches only float32-exact runs) uses
  ``learner="scalar"``; a learner whose numbers may differ (the vector backend, whose
  sums of rewards are exact only for integer rewards) uses its own name, e.g. ``"vector-v2"``.
- ``options.jobs`` is ``--jobs`` (worker processes; default all cores); ``options.extra``
  holds the parsed values of the options ``add_arguments`` added (e.g. ``--address``).
  ``add_arguments`` is called for every registered backend when a CLI builds its parser,
  so backend modules must import their heavy dependencies (ray, ...) inside ``run`` only.
- ``options.progress(n)`` (when set) is to be called in the caller's process with the number
  of training episodes just finished, as they finish: it moves the progress bar. Running work items
  with :func:`baselines.tabular.pool.imap_unordered` and learners that call
  :func:`baselines.tabular.pool.report` does that; a backend that cannot see inside a run
  calls it with the run's episodes when the run is done (``ray``).

Registering: add one line to :data:`BACKENDS` mapping the name to ``"module:attribute"``;
the module is imported only when that backend is used or a parser is built. The
experiment scripts need no change: ``--backend`` offers every key of :data:`BACKENDS`, and
defaults to :data:`DEFAULT_BACKEND`. ``run`` receives every spec of a call at once, so a
batched backend may group them freely (e.g. all seeds and target counts of one map).

The ``scalar`` backend here runs :func:`run_spec` (the readable learner of
:mod:`baselines.tabular.qlearning` plus a greedy evaluation) in the process pool of
:mod:`baselines.tabular.pool`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from baselines.tabular import pool
from baselines.tabular.qlearning import greedy_rollout, train
from baselines.tabular.runs import RunResult, RunSpec

__all__ = [
    "BACKENDS",
    "DEFAULT_BACKEND",
    "Backend",
    "BackendOptions",
    "get_backend",
    "run_spec",
]


@dataclass
class BackendOptions:
    jobs: int = 1
    extra: dict[str, Any] = field(default_factory=dict)
    progress: Callable[[int], None] | None = None
    """called in the caller's process with training episodes as they finish"""


RunFn = Callable[[Sequence[RunSpec], BackendOptions], Iterator[tuple[RunSpec, RunResult]]]


@dataclass(frozen=True)
class Backend:
    name: str
    learner: str
    run: RunFn
    add_arguments: Callable[[argparse.ArgumentParser], None] | None = None


def run_spec(spec: RunSpec, keep_q_tables: bool = False) -> RunResult:
    """Train with the scalar learner and evaluate the greedy policy once."""
    start = time.perf_counter()
    scenario = spec.scenario()
    trained = train(scenario, spec.config, spec.seed, episodes=spec.episodes, on_episode=pool.episode_done)
    greedy = greedy_rollout(scenario, trained.q_tables, spec.config, seed=spec.seed)
    return RunResult(
        totals=trained.totals,
        lengths=trained.lengths,
        exits=trained.exits,
        greedy_total=greedy.total,
        greedy_length=greedy.length,
        greedy_trajectory=greedy.trajectory,
        greedy_events=greedy.events,
        agents=trained.agents,
        wall_time=time.perf_counter() - start,
        q_tables=trained.q_tables if keep_q_tables else None,
    )


def _run_scalar(specs: Sequence[RunSpec], options: BackendOptions) -> Iterator[tuple[RunSpec, RunResult]]:
    """:func:`run_spec` for every spec in the process pool of ``jobs`` workers."""
    return pool.imap_unordered(run_spec, specs, options.jobs, options.progress)


SCALAR = Backend(name="scalar", learner="scalar", run=_run_scalar)

# name -> "module:attribute" of a Backend; imported on use.
BACKENDS: dict[str, str] = {
    "auto": "baselines.tabular.auto_backend:AUTO",
    "scalar": "baselines.tabular.backends:SCALAR",
    "vector": "baselines.tabular.vector_qlearning:VECTOR",
    "ray": "baselines.tabular.ray_backend:RAY",
}
# What --backend is when it is not given.
DEFAULT_BACKEND = "auto"  # the scalar learner's numbers, batched where that is faster


def get_backend(name: str) -> Backend:
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; backends: {', '.join(BACKENDS)}")
    module, _, attr = BACKENDS[name].partition(":")
    backend = getattr(importlib.import_module(module), attr)
    if not isinstance(backend, Backend):
        raise ValueError(f"backend {name!r}: {BACKENDS[name]} is not a baselines.tabular.backends.Backend")
    return backend


def default_jobs() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
