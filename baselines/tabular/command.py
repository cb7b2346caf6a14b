"""What every experiment command shares: its options, training the runs ``--out`` lacks
(saving each as it finishes), gathering the finished runs, and the record of the call.

An experiment module (the paper's three in :mod:`baselines.paper.experiments`, the
sensitivity study in :mod:`baselines.paper.sensitivity`) builds its list of
:class:`~baselines.tabular.runs.RunSpec` and writes its own outputs; the rest is here, so a new
study is one more module that calls :func:`make_parser`, :func:`train_missing`,
:func:`gather` and :func:`record_call`.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from baselines.cli import add_dataclass_arguments, parse_seeds
from baselines.tabular import backends
from baselines.tabular.backends import BACKENDS, DEFAULT_BACKEND, Backend, BackendOptions, get_backend
from baselines.tabular.runs import QConfig, Results, RunSpec
from baselines.tabular.store import load_meta, load_run, provenance, save_run

__all__ = ["CORE_OPTIONS", "gather", "make_parser", "metas_of", "missing", "positive", "record_call", "train"]


def positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def make_parser(
    prog: str,
    description: str,
    *,
    seeds: int,
    episodes: int,
    own_options: Callable[[argparse.ArgumentParser], None] | None = None,
    with_qconfig: bool = True,
) -> argparse.ArgumentParser:
    """The options of every experiment command (``--seeds``, ``--episodes``, ``--out``,
    ``--jobs``, ``--force``, ``--backend``, ``--no-progress``), then the command's
    ``own_options``, the learner's hyper-parameters (``with_qconfig``) and each backend's."""
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument(
        "--seeds",
        type=parse_seeds,
        default=str(seeds),
        help="seeds: a count N (seeds 0..N-1), a list a,b,c, or an inclusive range a-b",
    )
    parser.add_argument("--episodes", type=positive, default=episodes, help="training episodes per run")
    parser.add_argument(
        "--out", type=Path, default=Path("results"), help="output folder (runs, CSV, PNG, report)"
    )
    parser.add_argument(
        "--jobs", type=positive, default=backends.default_jobs(), help="parallel worker processes"
    )
    parser.add_argument("--force", action="store_true", help="retrain runs that are already saved in --out")
    parser.add_argument(
        "--backend", choices=list(BACKENDS), default=DEFAULT_BACKEND, help="how runs are executed"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    if own_options is not None:
        own_options(parser)
    if with_qconfig:
        add_dataclass_arguments(parser, QConfig, "Q-learning hyper-parameters")
    for name in BACKENDS:
        hook = get_backend(name).add_arguments
        if hook is not None:
            hook(parser)
    return parser


CORE_OPTIONS = frozenset(
    {"seeds", "episodes", "out", "jobs", "force", "backend", "no_progress", "targets"}
    | {f.name for f in dataclasses.fields(QConfig)}
)
"""Options of the commands themselves; every other parsed option belongs to a backend."""


def missing(specs: Sequence[RunSpec], backend: Backend, args: argparse.Namespace) -> list[RunSpec]:
    """The specs ``--out`` does not hold for this backend's learner (all of them with ``--force``)."""
    return [s for s in specs if args.force or load_run(args.out, s, backend.learner) is None]


def train(todo: Sequence[RunSpec], backend: Backend, args: argparse.Namespace) -> int:
    """Train ``todo``, saving each run in ``--out`` the moment the backend yields it, under a
    progress bar. Returns the number of runs trained."""
    if not todo:
        return 0
    from tqdm import tqdm

    extra = {k: v for k, v in vars(args).items() if k not in CORE_OPTIONS}
    options = BackendOptions(jobs=args.jobs, extra=extra)
    meta = provenance()
    count = 0
    with tqdm(total=len(todo), unit="run", disable=args.no_progress, dynamic_ncols=True) as bar:
        for spec, result in backend.run(todo, options):
            save_run(args.out, spec, result, backend.learner, backend.name, meta)
            count += 1
            bar.set_postfix_str(spec.run_id, refresh=False)
            bar.update()
    return count


def gather(out: Path, specs: Iterable[RunSpec], learner: str, n_seeds: int) -> Results:
    """The saved results of ``specs`` by experiment and configuration; a configuration is kept
    only when all ``n_seeds`` seeds of the call are there, an experiment only when one is."""
    results: Results = {}
    for spec in specs:
        result = load_run(out, spec, learner)
        if result is not None:
            results.setdefault(spec.experiment, {}).setdefault(spec.key, []).append((spec, result))
    for experiment in list(results):
        complete = {k: v for k, v in results[experiment].items() if len(v) == n_seeds}
        if complete:
            results[experiment] = complete
        else:
            del results[experiment]
    return results


def metas_of(out: Path, results: Results, learner: str) -> list[dict[str, Any]]:
    """The provenance saved beside every gathered run."""
    return [
        load_meta(out, spec, learner) for exp in results.values() for runs in exp.values() for spec, _ in runs
    ]


def record_call(
    out: Path,
    *,
    prog: str,
    argv: Sequence[str] | None,
    trained: int,
    reused: int,
    started: float,
    backend: Backend,
    jobs: int,
) -> dict[str, Any]:
    """Append this call to ``out/calls.jsonl`` (the history the reports' timings come from)."""
    call = {
        "command": " ".join([prog, *(sys.argv[1:] if argv is None else argv)]),
        "trained": trained,
        "reused": reused,
        "wall_time_s": time.perf_counter() - started,
        "backend": backend.name,
        "jobs": jobs,
        "finished_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    out.mkdir(parents=True, exist_ok=True)
    with (out / "calls.jsonl").open("a") as fh:
        fh.write(json.dumps(call) + "\n")
    return call
