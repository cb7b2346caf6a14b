"""The ``auto`` backend (the default): the scalar learner's numbers, computed the fastest way.

The batched learner (:mod:`baselines.tabular.vector_qlearning`) reproduces the scalar learner
bit for bit whenever every reward is exact in float32, but a lockstep step costs a fixed
overhead (numpy calls, about 120 us on a 2-core machine) plus a little per run, while the
scalar learner costs about 9 us per env step. So batching pays only for many runs at once:
below :data:`VECTOR_MIN_RUNS` runs that can share one batched env, worker processes running
the scalar learner are faster. ``auto`` groups the specs as the vector backend does, trains
the large exact groups batched and everything else with the scalar learner, all in one pool
of ``--jobs`` workers (the longest work items first).

Its results are the scalar learner's, so it declares ``learner="scalar"``: runs saved by
``auto``, ``scalar`` and ``ray`` are the same runs and each reuses the others'.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

from baselines.tabular import pool
from baselines.tabular.backends import Backend, BackendOptions, run_spec
from baselines.tabular.runs import RunResult, RunSpec
from baselines.tabular.vector_qlearning import (
    MAX_BATCH,
    MIN_SPLIT,
    _batches,
    exact_in_float32,
    groups,
    halves,
    run_batch,
)

__all__ = ["AUTO", "VECTOR_MIN_RUNS", "plan"]

# A lockstep step of R runs costs about 120 + 0.4 R us (numpy call overhead, then per run), a
# scalar step about 9 us (whole runs of the paper's experiments on a quiet 2-core machine):
# R runs as scalar runs on two workers beat two half batches below R = 2 * 120 / (9 - 0.4),
# about 28; the threshold leaves a margin.
VECTOR_MIN_RUNS = 32

WorkItem = tuple[Callable[[list[RunSpec]], list[RunResult]], list[RunSpec]]


def _scalar_runs(specs: list[RunSpec]) -> list[RunResult]:
    return [run_spec(spec) for spec in specs]


def plan(specs: Sequence[RunSpec], jobs: int) -> tuple[list[list[RunSpec]], list[RunSpec]]:
    """(batches for the batched learner, specs for the scalar learner). A compatible group of at
    least :data:`VECTOR_MIN_RUNS` runs with float32-exact rewards is batched, every other spec
    runs alone. While there are fewer work items than ``jobs``, the largest batch is halved (down to
    ``MIN_SPLIT`` runs)."""
    batched: list[RunSpec] = []
    scalar: list[RunSpec] = []
    for group in groups(specs):
        if len(group) >= VECTOR_MIN_RUNS and all(exact_in_float32(s.scenario()) for s in group):
            batched += group
        else:
            scalar += group
    batches = _batches(batched, MAX_BATCH) if batched else []
    # Halving a batch costs a second lockstep overhead, so it pays only for a worker that would
    # otherwise idle: on a loaded machine the total work, not the longest work item, sets the time.
    while batches and len(batches) + len(scalar) < jobs and len(batches[0]) >= 2 * MIN_SPLIT:
        largest = batches.pop(0)
        batches = sorted([*batches, *halves(largest)], key=len, reverse=True)
    return batches, scalar


def _run_item(item: WorkItem) -> list[RunResult]:
    fn, members = item
    return fn(members)


def _run_auto(specs: Sequence[RunSpec], options: BackendOptions) -> Iterator[tuple[RunSpec, RunResult]]:
    if not specs:
        return
    batches, scalar = plan(specs, max(1, options.jobs))
    # Longest first: batches (each as long as a whole run), then single scalar runs.
    items: list[WorkItem] = [(run_batch, b) for b in batches] + [(_scalar_runs, [s]) for s in scalar]
    for (_, members), results in pool.imap_unordered(_run_item, items, options.jobs, options.progress):
        yield from zip(members, results, strict=True)


AUTO = Backend(name="auto", learner="scalar", run=_run_auto)
