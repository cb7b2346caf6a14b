"""Runs: one (task, algorithm, seed, budget) each, trained in worker processes or as Ray
tasks, each saved as one JSON file the moment it finishes and skipped when it is there.

A run's file is ``<out>/runs/<task>/<algo>/<budget>/seed<seed>.json``, written to a
temporary name and renamed (an interrupted call never leaves half a file), so calling the
command again trains only what is missing. A learner with parameters also leaves its final
policy's weights beside it, ``seed<seed>.pt`` (``torch.save`` of a dict of state dicts),
written before the run file. A run depends only on its (task, algorithm,
seed, budget): the learners seed numpy and torch from the seed and use one torch thread,
so the ``local`` and ``ray`` backends give the same numbers.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import queue as queue_mod
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from importlib import metadata
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from baselines.benchmark.algos import ALGOS
from baselines.benchmark.tasks import resolve_task

__all__ = [
    "BACKENDS",
    "Job",
    "execute",
    "load_run",
    "missing",
    "run_job",
    "run_path",
    "save_run",
    "weights_path",
]

BACKENDS = ("local", "ray")
RECORD_VERSION = 1


@dataclass(frozen=True)
class Job:
    """One run."""

    task: str
    algo: str
    seed: int
    budget: int
    source: str | None = None
    """for a task made from a scenario (not in the registry): what ``--tasks`` named"""
    config: tuple[tuple[str, str], ...] = ()
    """the learner's hyper-parameters that differ from its defaults (``--config``)"""
    view: str = ""
    """the deep learners' observation instead of the task's (``--view``): ``"full"`` (the
    whole grid) or an egocentric radius (``"4"``); ``""``: the task's"""

    @property
    def key(self) -> str:
        return f"{self.task}/{self.algo}/{self.budget}/seed{self.seed}"


def run_path(out: Path, job: Job) -> Path:
    return out / "runs" / job.task / job.algo / str(job.budget) / f"seed{job.seed}.json"


def weights_path(out: Path, job: Job) -> Path:
    return run_path(out, job).with_suffix(".pt")


def _serialise(weights: dict[str, Any] | None) -> bytes | None:
    """The weights as ``torch.save`` bytes: they cross processes and Ray as plain bytes."""
    if weights is None:
        return None
    import io

    import torch

    buffer = io.BytesIO()
    torch.save(weights, buffer)
    return buffer.getvalue()


def versions() -> dict[str, str]:
    found = {"python": platform.python_version()}
    for dist in ("hadq-env", "numpy", "gymnasium", "pettingzoo", "torch", "rliable"):
        try:
            found[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            found[dist] = "not installed"
    return found


def machine() -> dict[str, Any]:
    return {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count()}


def run_job(job: Job, progress: Any = None) -> dict[str, Any]:
    """Train and evaluate one run; the record a run file holds, with the final weights (as
    bytes) under ``"weights"`` for :func:`save_run` to store beside it. ``progress``: a queue
    that receives the number of training env-steps of every batch (the progress bar)."""
    from baselines.tabular.store import git_commit

    task, algo = resolve_task(job.source or job.task), ALGOS[job.algo]
    if job.view:
        task = dataclasses.replace(task, view_radius=None if job.view == "full" else int(job.view))
    on_steps: Callable[[int], None] | None = None
    if progress is not None:
        on_steps = progress.put
    t0 = time.perf_counter()
    result = algo.train(task, job.seed, job.budget, on_steps, dict(job.config))
    wall = time.perf_counter() - t0
    return {
        "record_version": RECORD_VERSION,
        "task": task.describe(),
        "source": job.source,
        "algo": job.algo,
        "seed": job.seed,
        "budget": job.budget,
        "config": result.extra.get("config", {}),
        "train_env_steps": result.train_env_steps,
        "train_seconds": result.train_seconds,
        "train_env_steps_per_s": result.train_env_steps_per_s,
        "wall_time_s": wall,
        "versions": versions(),
        "git_commit": git_commit(),
        "machine": machine(),
        "evals": result.evals,
        "weights": _serialise(result.weights),
    }


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def save_run(out: Path, job: Job, record: dict[str, Any]) -> Path:
    """Save a record of :func:`run_job`: its weights (if any) first, then the run file, so a
    saved run always has its weights."""
    path = run_path(out, job)
    path.parent.mkdir(parents=True, exist_ok=True)
    record = dict(record)
    weights = record.pop("weights", None)
    if weights is not None:
        _write_atomic(weights_path(out, job), weights)
    _write_atomic(path, (json.dumps(record) + "\n").encode())
    return path


def missing(jobs: Sequence[Job], out: Path, force: bool = False) -> list[Job]:
    """The runs of ``jobs`` to train: those not saved in ``out`` (all of them with ``force``)."""
    return [j for j in jobs if force or not run_path(out, j).exists()]


def load_run(out: Path, job: Job) -> dict[str, Any] | None:
    path = run_path(out, job)
    if not path.exists():
        return None
    record: dict[str, Any] = json.loads(path.read_text())
    return record


def _drain(
    progress: Any, on_steps: Callable[[int], None], empty: tuple[type[Exception], ...] = (queue_mod.Empty,)
) -> None:
    """Pass on every step count waiting in ``progress``."""
    while True:
        try:
            on_steps(progress.get_nowait())
        except empty:
            return


def execute(
    jobs: Sequence[Job],
    out: Path,
    *,
    n_workers: int,
    backend: str = "local",
    on_steps: Callable[[int], None] | None = None,
    on_saved: Callable[[Job, dict[str, Any]], None] | None = None,
) -> None:
    """Train ``jobs`` (none of them saved yet), saving each as it finishes. ``on_steps``
    receives the training env-steps as they happen, ``on_saved`` each saved run."""
    tick = on_steps or (lambda n: None)

    def saved(job: Job, record: dict[str, Any]) -> None:
        save_run(out, job, record)
        if on_saved is not None:
            on_saved(job, record)

    if backend == "ray":
        _execute_ray(jobs, n_workers, tick, saved)
        return
    if backend != "local":
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if n_workers == 1:
        for job in jobs:
            saved(job, run_job(job, _Callback(tick)))
        return
    import multiprocessing

    # spawn, not fork: the caller holds tqdm's monitor thread.
    with (
        multiprocessing.Manager() as manager,
        ProcessPoolExecutor(n_workers, mp_context=get_context("spawn")) as pool,
    ):
        progress = manager.Queue()
        pending: dict[Future[dict[str, Any]], Job] = {
            pool.submit(run_job, job, progress): job for job in jobs
        }
        try:
            while pending:
                done, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(progress, tick)
                for future in done:
                    saved(pending.pop(future), future.result())
        except BaseException:
            for future in pending:
                future.cancel()
            raise


class _Callback:
    """A queue-like object that calls a function (one worker: the bar updates in place)."""

    def __init__(self, fn: Callable[[int], None]) -> None:
        self.put = fn


def _code_to_ship() -> list[str]:
    import baselines
    import hadq_env

    return [str(Path(baselines.__file__).parent), str(Path(hadq_env.__file__).parent)]


def _execute_ray(
    jobs: Sequence[Job],
    n_workers: int,
    tick: Callable[[int], None],
    saved: Callable[[Job, dict[str, Any]], None],
) -> None:
    """Each run a Ray task: on the cluster ``ray.init(address="auto")`` finds, else on a local
    instance with ``n_workers`` CPUs (shut down after the call)."""
    import ray
    from ray.util.queue import Empty, Queue

    empty = (queue_mod.Empty, Empty)

    started_here = not ray.is_initialized()
    if started_here:
        runtime_env = {"py_modules": _code_to_ship()}
        try:
            ray.init(address="auto", runtime_env=runtime_env, log_to_driver=False)
        except (ConnectionError, RuntimeError):  # no cluster running: a local instance
            ray.init(
                num_cpus=n_workers, include_dashboard=False, runtime_env=runtime_env, log_to_driver=False
            )
    try:
        progress = Queue()
        task = ray.remote(num_cpus=1)(run_job)
        pending = {task.remote(job, progress): job for job in jobs}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
                _drain(progress, tick, empty)
                for ref in done:
                    saved(pending.pop(ref), ray.get(ref))
            _drain(progress, tick, empty)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started_here:
            ray.shutdown()
