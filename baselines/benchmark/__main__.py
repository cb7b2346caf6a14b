"""``python -m baselines.benchmark``: train the missing runs of the chosen tasks, algorithms
and seeds, saving each as it finishes, then write the outputs of every run asked for
(docs/benchmark.md).

    python -m baselines.benchmark                                  # the full default run
    python -m baselines.benchmark --tasks corridor --algos ippo,random --seeds 2 --steps 20000
    python -m baselines.benchmark --tasks my_map.toml --algos ippo,random,leave,planner
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.benchmark.algos import ALGOS
from baselines.benchmark.runner import BACKENDS, Job, execute, load_run, missing
from baselines.benchmark.tasks import TASKS, Task, resolve_task

__all__ = ["jobs_of", "main", "make_parser"]


def _names(kind: str, registry: Sequence[str]) -> type:
    def parse(text: str) -> list[str]:
        names = [n.strip() for n in text.split(",") if n.strip()]
        unknown = [n for n in names if n not in registry]
        if unknown or not names:
            raise argparse.ArgumentTypeError(
                f"unknown {kind} {', '.join(map(repr, unknown)) or '(none given)'}; "
                f"choose from {', '.join(registry)}"
            )
        return list(dict.fromkeys(names))

    return parse  # type: ignore[return-value]


def _tasks(text: str) -> list[Task]:
    sources = [n.strip() for n in text.split(",") if n.strip()]
    if not sources:
        raise argparse.ArgumentTypeError(f"no task given; choose from {', '.join(TASKS)} or a .toml path")
    tasks = []
    for source in dict.fromkeys(sources):
        try:
            tasks.append(resolve_task(source))
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
    names = [t.name for t in tasks]
    if len(set(names)) < len(names):
        raise argparse.ArgumentTypeError(f"two tasks share a name: {', '.join(names)}")
    return tasks


def _assignments(text: str) -> dict[str, str]:
    pairs = [p.strip() for p in text.split(",") if p.strip()]
    bad = [p for p in pairs if "=" not in p or not p.split("=", 1)[0].strip()]
    if bad:
        raise argparse.ArgumentTypeError(f"expected name=value pairs, got {', '.join(map(repr, bad))}")
    return {k.strip(): v.strip() for k, v in (p.split("=", 1) for p in pairs)}


def _view(text: str) -> str:
    if text.strip() == "full":
        return "full"
    try:
        return str(_positive(text))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected 'full' or a positive view radius, got {text!r}") from None


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m baselines.benchmark",
        description="Deep MARL reference results: train, evaluate and report (docs/benchmark.md).",
    )
    parser.add_argument(
        "--tasks",
        type=_tasks,
        default=list(TASKS.values()),
        help="comma-separated task names, or scenarios (a .toml path, a shipped map's name) "
        "benchmarked as tasks of their own (default: every registered task)",
    )
    parser.add_argument(
        "--algos",
        type=_names("algorithm", list(ALGOS)),
        default=list(ALGOS),
        help="comma-separated algorithms (default: all)",
    )
    parser.add_argument(
        "--seeds", type=_positive, default=5, help="seeds per (task, algorithm): 0..N-1 (default: 5)"
    )
    parser.add_argument(
        "--steps",
        type=_positive,
        default=None,
        help="training env-steps of every run instead of each task's budget",
    )
    parser.add_argument(
        "--config",
        type=_assignments,
        default={},
        help="hyper-parameters of the deep learners instead of their defaults, "
        "e.g. learning_rate=2.5e-4,anneal_lr=true (use another --out: runs are stored by task, "
        "algorithm, budget and seed)",
    )
    parser.add_argument(
        "--view",
        type=_view,
        default=None,
        help="the deep learners' observation on every task instead of each task's: 'full' (the "
        "whole grid) or an egocentric view radius, e.g. 4 (use another --out)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/benchmark"),
        help="output folder (default: results/benchmark)",
    )
    parser.add_argument("--jobs", type=_positive, default=2, help="runs trained at once (default: 2)")
    parser.add_argument("--force", action="store_true", help="retrain runs already saved in --out")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--no-gifs", action="store_true", help="no GIF of each task's median run in the report"
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: worker processes; ray: Ray tasks on the cluster that ray.init(address='auto') "
        "finds, else on a local Ray instance (default: local)",
    )
    return parser


def _can_record() -> bool:
    """GIFs need torch (the policies) and imageio (the files)."""
    import importlib.util

    return all(importlib.util.find_spec(m) is not None for m in ("torch", "imageio"))


def jobs_of(args: argparse.Namespace) -> list[Job]:
    """Every run the call asks for, in task then algorithm then seed order; ``tabular_q``
    only where a tabular state applies."""
    jobs: list[Job] = []
    for task in args.tasks:
        source = None if task.name in TASKS else str(task.scenario)
        for a in args.algos:
            if not ALGOS[a].applies(task):
                continue
            algo = ALGOS[a]
            budget = (args.steps or task.budget) if algo.trains else 0
            config = tuple(sorted(args.config.items())) if algo.needs_torch else ()
            view = (args.view or "") if algo.needs_torch else ""
            jobs.extend(Job(task.name, a, seed, budget, source, config, view) for seed in range(args.seeds))
    return jobs


def _saved(bar: Any, job: Job, record: dict[str, Any]) -> None:
    # A run trains whole rollouts (tabular_q whole episodes): its env-steps differ a little
    # from its budget, which the bar's total counts.
    bar.update(job.budget - record["train_env_steps"])
    bar.set_postfix_str(job.key)


def main(argv: Sequence[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    start = time.perf_counter()
    if args.config:  # checked before anything trains
        for name in args.algos:
            if ALGOS[name].needs_torch:
                try:
                    ALGOS[name].make_config(args.config)
                except ValueError as err:
                    parser.error(str(err))
    jobs = jobs_of(args)
    todo = missing(jobs, args.out, args.force)
    print(f"{len(jobs)} runs: {len(jobs) - len(todo)} saved in {args.out}, {len(todo)} to train")
    from baselines.progress import progress

    total = sum(j.budget for j in todo)
    label = "python -m baselines.benchmark"
    with progress(total, unit="env-step", label=label, disable=args.no_progress) as bar:
        execute(
            todo,
            args.out,
            n_workers=args.jobs,
            backend=args.backend,
            on_steps=bar.update,
            on_saved=lambda job, rec: _saved(bar, job, rec),
        )
    runs = [load_run(args.out, j) for j in jobs]
    from baselines.benchmark.report import write_outputs

    command = "python -m baselines.benchmark " + shlex.join(sys.argv[1:] if argv is None else list(argv))
    paths = write_outputs(
        args.out,
        [r for r in runs if r is not None],
        {
            "command": command.strip(),
            "wall_time_s": time.perf_counter() - start,
            "trained": len(todo),
            "reused": len(jobs) - len(todo),
        },
        gifs=not args.no_gifs and _can_record(),
    )
    print(f"report: {paths['report']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
