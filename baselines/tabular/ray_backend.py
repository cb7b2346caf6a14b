"""The ``ray`` backend: every run is a Ray task, on a local Ray instance or on a cluster.

    python -m baselines.reproduce --backend ray                          # local Ray, --jobs CPUs
    python -m baselines.experiment3 --backend ray --address auto         # join a running cluster
    python -m baselines.experiment3 --backend ray --address ray://head:10001

Each task calls :func:`baselines.tabular.backends.run_spec`, the very function the ``scalar``
backend runs in its worker processes, and a result depends only on its spec; so the
numbers are bit-identical to the scalar backend's (``learner="scalar"``: runs saved by
either backend are reused by the other). Results are yielded as tasks finish and the
caller saves each at once, so resuming works as with the scalar backend: an interrupted
call loses only the tasks in flight, which are cancelled.

Without ``--address`` a local Ray instance with ``--jobs`` CPUs is started for the call
and shut down after it. With ``--address`` the call joins that cluster (``auto``: the one
started on this machine by ``ray start``) and leaves it running. The code of this checkout
(``baselines/`` and ``hadq_env/``) is shipped to the workers (Ray's ``py_modules``), so the
cluster's nodes need only the dependencies: ``pip install "hadq-env[ray]"`` on each.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

from baselines.tabular.backends import Backend, BackendOptions, run_spec
from baselines.tabular.runs import RunResult, RunSpec

__all__ = ["RAY", "ray_map"]

S = TypeVar("S")
R = TypeVar("R")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--address",
        default=None,
        help="--backend ray: the Ray cluster to join ('auto', 'host:port' or 'ray://host:10001'); "
        "without it a local Ray instance with --jobs CPUs is started",
    )


def _code_to_ship() -> list[str]:
    """The package directories the workers import (this checkout's, whatever is installed there)."""
    import baselines
    import hadq_env

    return [str(Path(baselines.__file__).parent), str(Path(hadq_env.__file__).parent)]


def ray_map(
    fn: Callable[[S], R],
    specs: Sequence[S],
    jobs: int,
    address: str | None,
    on_done: Callable[[S], None] | None = None,
) -> Iterator[tuple[S, R]]:
    """``(spec, fn(spec))`` for every spec, one Ray task each, yielded as tasks finish. Joins
    the cluster at ``address`` (left running) or starts a local instance with ``jobs`` CPUs
    (shut down after); an interrupted call cancels the tasks in flight. ``on_done(spec)`` is
    called as each task finishes (Ray tasks report no progress while they run)."""
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        runtime_env: dict[str, Any] = {"py_modules": _code_to_ship()}
        if address:
            ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
        else:
            ray.init(num_cpus=jobs, include_dashboard=False, runtime_env=runtime_env, log_to_driver=False)
    task = ray.remote(num_cpus=1)(fn)
    pending = {task.remote(spec): spec for spec in specs}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                spec = pending.pop(ref)
                result = ray.get(ref)
                if on_done is not None:
                    on_done(spec)
                yield spec, result
    finally:
        for ref in pending:  # interrupted: the runs in flight are lost, as with the scalar backend
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()


def _run_ray(specs: Sequence[RunSpec], options: BackendOptions) -> Iterator[tuple[RunSpec, RunResult]]:
    progress = options.progress
    on_done = None if progress is None else lambda spec: progress(spec.episodes)
    return ray_map(run_spec, specs, options.jobs, options.extra.get("address"), on_done)


RAY = Backend(name="ray", learner="scalar", run=_run_ray, add_arguments=add_arguments)
