"""The one process pool every tabular backend and study runs its work items in.

:func:`imap_unordered` yields ``(item, fn(item))`` as each item finishes, from ``jobs``
spawned worker processes (spawn, not fork: the caller may hold threads, e.g. tqdm's
monitor), or in this process when one worker is enough. Two things come with it:

- Progress: a learner calls :func:`report` with the training episodes it has just
  finished; in a worker the counts go to the parent through a queue (at most every
  :data:`FLUSH_SECONDS`, and when an item ends), and the parent passes them to the
  ``on_progress`` callback between results, so a progress bar moves during a long batch.
- Workers exit when their parent dies (a ``SIGKILL`` of the command, a crash): each worker
  watches its parent's sentinel (:func:`multiprocessing.parent_process`, a pipe on POSIX and
  a process handle on Windows, so the same code serves both) in a daemon thread and leaves
  with ``os._exit`` when it fires. Without it the idle workers stay alive: a worker's copy of
  the work queue holds the queue's write end open, so it never reads an end of file.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing import get_context, parent_process
from multiprocessing.connection import wait as wait_ready
from typing import Any, TypeVar

__all__ = ["FLUSH_SECONDS", "episode_done", "imap_unordered", "report"]

T = TypeVar("T")
R = TypeVar("R")

FLUSH_SECONDS = 0.2
"""How often a worker sends its progress counts at most (a queue message costs tens of us)."""

_POLL_SECONDS = 0.1  # how often the parent forwards progress while no item finishes

# In this process: where report() sends counts (the caller's callback, or the queue in a worker).
_sink: Callable[[int], None] | None = None
_queue: Any = None  # the worker's progress queue
_unsent = 0
_last_flush = 0.0


def report(episodes: int = 1) -> None:
    """Count ``episodes`` finished training episodes toward the progress of the current call
    (nothing happens outside a pool, e.g. a learner called from a test)."""
    global _unsent, _last_flush
    if _queue is not None:
        _unsent += episodes
        now = time.monotonic()
        if now - _last_flush >= FLUSH_SECONDS:
            _flush(now)
    elif _sink is not None:
        _sink(episodes)


def episode_done(_index: int) -> None:
    """:func:`report` one episode; the shape of the learners' ``on_episode`` hook."""
    report(1)


def _flush(now: float) -> None:
    global _unsent, _last_flush
    if _unsent:
        _queue.put(_unsent)
        _unsent = 0
    _last_flush = now


def _init_worker(progress_queue: Any) -> None:
    global _queue
    _queue = progress_queue
    parent = parent_process()
    if parent is not None:
        threading.Thread(target=_exit_with_parent, args=(parent.sentinel,), daemon=True).start()


def _exit_with_parent(sentinel: int) -> None:
    wait_ready([sentinel])  # ready when the parent has ended, however it ended
    os._exit(1)


def _run_one(fn: Callable[[T], R], item: T) -> R:
    """Run one item in a worker, then send what its progress counts still hold."""
    try:
        return fn(item)
    finally:
        _flush(time.monotonic())


def imap_unordered(
    fn: Callable[[T], R],
    items: Sequence[T],
    jobs: int,
    on_progress: Callable[[int], None] | None = None,
) -> Iterator[tuple[T, R]]:
    """``(item, fn(item))`` for every item, as each finishes; items start in the order given
    (put the longest first). ``jobs == 1`` or a single item runs here, in order. ``fn`` must
    be picklable (a module-level function). An interrupted call starts no queued item; the
    ones in progress are lost."""
    global _sink
    jobs = max(1, min(jobs, len(items)))
    if jobs == 1:
        previous, _sink = _sink, on_progress
        try:
            for item in items:
                yield item, fn(item)
        finally:
            _sink = previous
        return
    ctx = get_context("spawn")
    progress_queue = ctx.Queue()
    pool = ProcessPoolExecutor(
        max_workers=jobs, mp_context=ctx, initializer=_init_worker, initargs=(progress_queue,)
    )
    try:
        pending: dict[Future[R], T] = {pool.submit(_run_one, fn, item): item for item in items}
        while pending:
            done, _ = wait(pending, timeout=_POLL_SECONDS, return_when=FIRST_COMPLETED)
            _forward(progress_queue, on_progress)
            for fut in done:
                yield pending.pop(fut), fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        _forward(progress_queue, on_progress)
        progress_queue.close()


def _forward(progress_queue: Any, on_progress: Callable[[int], None] | None) -> None:
    while True:
        try:
            count = progress_queue.get_nowait()
        except queue.Empty:
            return
        if on_progress is not None:
            on_progress(count)
