"""The paper's three experiments as lists of runs, and the command line every script shares.

- ``experiment1`` (paper Experiment 1, homogeneous): one configuration, ``homogeneous``.
- ``experiment2`` (paper Experiment 2, heterogeneous): one configuration, ``heterogeneous``.
- ``experiment3`` (paper Experiment 3, gradient): one configuration per number of ``h``+``m``
  targets, ``targets-2`` ... ``targets-8``. The target layout varies with the run seed
  (``layout_seed = seed``): the paper's targets are "random", so a result should average over
  layouts rather than describe one lucky or unlucky placement.

A call trains the runs of its experiments that ``--out`` does not hold yet (``--force``:
all of them), saving each the moment it finishes, then writes the CSV files, figures and
``report.md`` from every finished run in ``--out`` that matches the call's settings, so
``experiment1`` followed by ``experiment2`` gives the same report as ``reproduce``.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from baselines import backends
from baselines.backends import BACKENDS, DEFAULT_BACKEND, BackendOptions, RunResult, RunSpec, get_backend
from baselines.cli import add_dataclass_arguments, dataclass_from_args, parse_seeds
from baselines.qlearning import QConfig
from baselines.store import load_meta, load_run, provenance, save_run
from hadq_env import scenarios

__all__ = ["DEFAULT_EPISODES", "DEFAULT_SEEDS", "EXPERIMENTS", "TARGET_COUNTS", "build_specs", "main"]

EXPERIMENTS = ("experiment1", "experiment2", "experiment3")
TARGET_COUNTS = (2, 3, 4, 5, 6, 7, 8)
# Chosen from measurements on experiment 2 (docs/reproduction.md): the mean learning curve is
# flat after about 600 episodes; 3000 leaves a long flat stretch for the "ends higher" test.
DEFAULT_EPISODES = 3000
DEFAULT_SEEDS = 20

Results = dict[str, dict[str, list[tuple[RunSpec, RunResult]]]]


def build_specs(
    experiment: str,
    seeds: Sequence[int],
    episodes: int,
    config: QConfig,
    targets: Sequence[int] = TARGET_COUNTS,
) -> list[RunSpec]:
    """The runs of one experiment, configuration by configuration, seed by seed."""
    specs = []
    for seed in seeds:
        if experiment == "experiment1":
            specs.append(
                RunSpec(experiment, "homogeneous", scenarios.experiment1().to_toml(), seed, config, episodes)
            )
        elif experiment == "experiment2":
            specs.append(
                RunSpec(
                    experiment, "heterogeneous", scenarios.experiment2().to_toml(), seed, config, episodes
                )
            )
        elif experiment == "experiment3":
            for n in targets:
                scn = scenarios.experiment3(n_targets=n, layout_seed=seed)
                specs.append(RunSpec(experiment, f"targets-{n}", scn.to_toml(), seed, config, episodes))
        else:
            raise ValueError(f"unknown experiment {experiment!r}; experiments: {', '.join(EXPERIMENTS)}")
    return sorted(specs, key=lambda s: (s.experiment, _key_order(s.key), s.seed))


def _key_order(key: str) -> tuple[int, str]:
    head, _, tail = key.rpartition("-")
    return (int(tail), head) if tail.isdigit() else (0, key)


def _parse_targets(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values or any(v < 1 for v in values) or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(
            f"--targets: expected distinct positive integers a,b,c, got {text!r}"
        )
    return sorted(values)


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def make_parser(prog: str, description: str, with_targets: bool) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument(
        "--seeds",
        type=parse_seeds,
        default=str(DEFAULT_SEEDS),
        help="seeds: a count N (seeds 0..N-1), a list a,b,c, or an inclusive range a-b",
    )
    parser.add_argument(
        "--episodes", type=_positive, default=DEFAULT_EPISODES, help="training episodes per run"
    )
    parser.add_argument(
        "--out", type=Path, default=Path("results"), help="output folder (runs, CSV, PNG, report)"
    )
    parser.add_argument(
        "--jobs", type=_positive, default=backends.default_jobs(), help="parallel worker processes"
    )
    parser.add_argument("--force", action="store_true", help="retrain runs that are already saved in --out")
    parser.add_argument(
        "--backend", choices=list(BACKENDS), default=DEFAULT_BACKEND, help="how runs are executed"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    if with_targets:
        parser.add_argument(
            "--targets",
            type=_parse_targets,
            default=",".join(map(str, TARGET_COUNTS)),
            help="experiment 3: numbers of h+m targets, a,b,c (the paper's 2..8 by default)",
        )
    add_dataclass_arguments(parser, QConfig, "Q-learning hyper-parameters")
    for name in BACKENDS:
        hook = get_backend(name).add_arguments
        if hook is not None:
            hook(parser)
    return parser


def main(
    experiments: Sequence[str], argv: Sequence[str] | None = None, *, prog: str, description: str
) -> int:
    parser = make_parser(prog, description, with_targets="experiment3" in experiments)
    args = parser.parse_args(argv)
    try:
        config = dataclass_from_args(QConfig, args)
    except ValueError as err:
        parser.error(str(err))
    targets = getattr(args, "targets", list(TARGET_COUNTS))
    out: Path = args.out
    backend = get_backend(args.backend)
    started = time.perf_counter()

    specs = [s for e in experiments for s in build_specs(e, args.seeds, args.episodes, config, targets)]
    todo = [s for s in specs if args.force or load_run(out, s, backend.learner) is None]
    print(f"{prog}: {len(specs)} runs, {len(specs) - len(todo)} already in {out}, {len(todo)} to train")
    trained = _train(todo, backend, args, out)

    every = {e: build_specs(e, args.seeds, args.episodes, config, targets) for e in EXPERIMENTS}
    results: Results = {}
    for experiment, exp_specs in every.items():
        for spec in exp_specs:
            result = load_run(out, spec, backend.learner)
            if result is not None:
                results.setdefault(experiment, {}).setdefault(spec.key, []).append((spec, result))
    # A configuration is reported only when every seed of the call is there.
    for experiment in list(results):
        complete = {k: v for k, v in results[experiment].items() if len(v) == len(args.seeds)}
        if complete:
            results[experiment] = complete
        else:
            del results[experiment]

    from baselines.report import write_outputs

    wall = time.perf_counter() - started
    call = {
        "command": " ".join([prog, *(sys.argv[1:] if argv is None else argv)]),
        "trained": trained,
        "reused": len(specs) - len(todo),
        "wall_time_s": wall,
        "backend": backend.name,
        "jobs": args.jobs,
        "finished_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    out.mkdir(parents=True, exist_ok=True)
    with (out / "calls.jsonl").open("a") as fh:  # the history of calls, for the report's timings
        fh.write(json.dumps(call) + "\n")
    metas = [
        load_meta(out, spec, backend.learner)
        for exp in results.values()
        for runs in exp.values()
        for spec, _ in runs
    ]
    written = write_outputs(out, results, call=call, metas=metas)
    reused = len(specs) - len(todo)
    print(f"{prog}: trained {trained} runs, reused {reused}, {wall:.1f} s; wrote {len(written)} files")
    print(f"{prog}: report: {out / 'report.md'}")
    return 0


def _train(todo: list[RunSpec], backend: backends.Backend, args: argparse.Namespace, out: Path) -> int:
    if not todo:
        return 0
    from tqdm import tqdm

    extra = {k: v for k, v in vars(args).items() if k not in _CORE_OPTIONS}
    options = BackendOptions(jobs=args.jobs, extra=extra)
    meta = provenance()
    count = 0
    with tqdm(total=len(todo), unit="run", disable=args.no_progress, dynamic_ncols=True) as bar:
        for spec, result in backend.run(todo, options):
            save_run(out, spec, result, backend.learner, backend.name, meta)
            count += 1
            bar.set_postfix_str(spec.run_id, refresh=False)
            bar.update()
    return count


_CORE_OPTIONS = frozenset(
    {"seeds", "episodes", "out", "jobs", "force", "backend", "no_progress", "targets"}
    | {f.name for f in dataclasses.fields(QConfig)}
)
