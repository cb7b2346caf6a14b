"""The paper's three experiments as lists of runs, and their command.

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
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.cli import dataclass_from_args
from baselines.tabular.backends import get_backend
from baselines.tabular.command import gather, make_parser, metas_of, paper_runs, run_command
from baselines.tabular.runs import QConfig, RunSpec
from hadq_env import scenarios
from hadq_env.scenario import Scenario

__all__ = [
    "DEFAULT_EPISODES",
    "DEFAULT_SEEDS",
    "EXPERIMENTS",
    "TARGET_COUNTS",
    "build_specs",
    "experiment_scenarios",
    "main",
]

EXPERIMENTS = ("experiment1", "experiment2", "experiment3")
TARGET_COUNTS = (2, 3, 4, 5, 6, 7, 8)
# Chosen from measurements on experiment 2 (docs/reproduction.md): the mean learning curve is
# flat after about 600 episodes; 3000 leaves a long flat stretch for the "ends higher" test.
DEFAULT_EPISODES = 3000
DEFAULT_SEEDS = 20


def experiment_scenarios(experiment: str, seed: int, targets: Sequence[int]) -> list[tuple[str, Scenario]]:
    """(configuration key, scenario) of one experiment's runs for ``seed``."""
    if experiment == "experiment1":
        return [("homogeneous", scenarios.experiment1())]
    if experiment == "experiment2":
        return [("heterogeneous", scenarios.experiment2())]
    if experiment == "experiment3":
        return [(f"targets-{n}", scenarios.experiment3(n_targets=n, layout_seed=seed)) for n in targets]
    raise ValueError(f"unknown experiment {experiment!r}; experiments: {', '.join(EXPERIMENTS)}")


def build_specs(
    experiment: str,
    seeds: Sequence[int],
    episodes: int,
    config: QConfig,
    targets: Sequence[int] = TARGET_COUNTS,
) -> list[RunSpec]:
    """The runs of one experiment, configuration by configuration, seed by seed."""
    specs = [
        RunSpec(experiment, key, scn.to_toml(), seed, config, episodes)
        for seed in seeds
        for key, scn in experiment_scenarios(experiment, seed, targets)
    ]
    return sorted(specs, key=lambda s: (s.experiment, key_order(s.key), s.seed))


def key_order(key: str) -> tuple[int, str]:
    """Configurations in a natural order: ``targets-2`` before ``targets-10``."""
    head, _, tail = key.rpartition("-")
    return (int(tail), head) if tail.isdigit() else (0, key)


def _parse_targets(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if any(v < 1 for v in values):
        raise argparse.ArgumentTypeError(f"every count must be at least 1, got {text!r}")
    if not values or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"expected distinct integers a,b,c, got {text!r}")
    return sorted(values)


def add_targets_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--targets",
        type=_parse_targets,
        default=",".join(map(str, TARGET_COUNTS)),
        help="experiment 3: numbers of h+m targets, a,b,c (the paper's 2..8 by default)",
    )


def main(
    experiments: Sequence[str], argv: Sequence[str] | None = None, *, prog: str, description: str
) -> int:
    parser = make_parser(
        prog,
        description,
        seeds=DEFAULT_SEEDS,
        episodes=DEFAULT_EPISODES,
        own_options=add_targets_option if "experiment3" in experiments else None,
    )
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

    def write(call: dict[str, Any]) -> list[Path]:
        from baselines.paper.report import write_outputs

        every = [s for e in EXPERIMENTS for s in build_specs(e, args.seeds, args.episodes, config, targets)]
        results = gather(out, every, backend.learner, len(args.seeds))
        return write_outputs(out, results, call=call, metas=metas_of(out, results, backend.learner))

    return run_command(
        specs, paper_runs(backend), args, argv, prog, started=started, write=write, report=out / "report.md"
    )
