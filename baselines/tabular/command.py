"""The one command flow of every tabular command: its options, training the runs ``--out``
lacks (saving each as it finishes), the record of the call, and the outputs.

A command (the paper's experiments in :mod:`baselines.paper.experiments`, the sensitivity
study, the studies of :mod:`baselines.studies`) parses its options with :func:`make_parser`,
builds its list of specs and calls :func:`run_command` with how its runs are trained, found
and saved (:class:`Runs`: :func:`paper_runs` for the paper's runs) and a function that
writes its outputs; the rest is here.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import re
import sys
import textwrap
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar

from baselines.cli import add_dataclass_arguments, parse_seeds
from baselines.progress import progress
from baselines.tabular import backends
from baselines.tabular.backends import BACKENDS, DEFAULT_BACKEND, Backend, BackendOptions, get_backend
from baselines.tabular.runs import QConfig, Results, RunResult, RunSpec
from baselines.tabular.store import load_meta, load_run, provenance, save_run

__all__ = [
    "CORE_OPTIONS",
    "HelpFormatter",
    "Runs",
    "gather",
    "make_parser",
    "metas_of",
    "paper_runs",
    "plain_text",
    "positive",
    "record_call",
    "run_command",
    "train",
]


def positive(text: str) -> int:
    """A count option (``--episodes``, ``--jobs``, ...): an integer of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer of at least 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return value


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """The description as written (its paragraphs and lists kept), every option's default."""


_ROLE = re.compile(r":(?:data|func|class|meth|mod|attr|obj):`~?([^`]+)`")


def plain_text(doc: str) -> str:
    """A module docstring as ``--help`` prints it: Sphinx roles become the bare name (a
    function's with ``()``; ``~a.b.c`` the last part), double backquotes are dropped."""

    def name(match: re.Match[str]) -> str:
        target = match.group(1)
        short = target.rsplit(".", 1)[-1] if match.group(0).count("~") else target
        return short + "()" if match.group(0).startswith((":func:", ":meth:")) else short

    text = _ROLE.sub(name, doc).replace("``", "")
    return "\n\n".join(_reflow(block) for block in text.strip().split("\n\n"))


def _reflow(block: str) -> str:
    """One paragraph filled to the width the docstrings are written at; a list keeps one item a
    line group, its continuation lines indented under the text."""
    lines = block.split("\n")
    if not lines[0].startswith("- "):
        return textwrap.fill(" ".join(line.strip() for line in lines), _WIDTH)
    items: list[list[str]] = []
    for line in lines:
        if line.startswith("- ") or not items:
            items.append([line])
        else:
            items[-1].append(line.strip())
    return "\n".join(textwrap.fill(" ".join(item), _WIDTH, subsequent_indent="  ") for item in items)


_WIDTH = 92


def make_parser(
    prog: str,
    description: str,
    *,
    seeds: int | None,
    episodes: int | None,
    own_options: Callable[[argparse.ArgumentParser], None] | None = None,
    with_qconfig: bool = True,
    epilog: str | None = None,
) -> argparse.ArgumentParser:
    """The options of every experiment command (``--seeds``, ``--episodes``, ``--out``,
    ``--jobs``, ``--force``, ``--backend``, ``--no-progress``), then the command's
    ``own_options``, the learner's hyper-parameters (``with_qconfig``) and each backend's.
    ``--help`` prints ``description`` as plain text and every default; ``seeds`` or
    ``episodes`` ``None``: no default here (a command that runs others, each with its own,
    says which in ``epilog``)."""
    parser = argparse.ArgumentParser(
        prog=prog, description=plain_text(description), epilog=epilog, formatter_class=HelpFormatter
    )
    seeds_help = "seeds: a count N (seeds 0..N-1), a list a,b,c, or an inclusive range a-b"
    episodes_help = "training episodes per run"
    parser.add_argument(
        "--seeds",
        type=parse_seeds,
        default=argparse.SUPPRESS if seeds is None else str(seeds),
        help=seeds_help + (" (default: each command's own, below)" if seeds is None else ""),
    )
    parser.add_argument(
        "--episodes",
        type=positive,
        default=argparse.SUPPRESS if episodes is None else episodes,
        help=episodes_help + (" (default: each command's own, below)" if episodes is None else ""),
    )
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


class Spec(Protocol):
    """What the command flow reads of a run's spec (``RunSpec``, ``StudySpec``)."""

    @property
    def run_id(self) -> str: ...

    @property
    def episodes(self) -> int: ...


S = TypeVar("S", bound=Spec)
R = TypeVar("R")


@dataclass(frozen=True)
class Runs(Generic[S, R]):
    """How a command's runs are trained (``run``, a backend's), found in ``--out`` (``load``:
    ``None`` when absent) and saved there (``save``, the moment each is finished);
    ``backend`` names it in the call."""

    backend: str
    run: Callable[[Sequence[S], BackendOptions], Iterator[tuple[S, R]]]
    load: Callable[[Path, S], object]
    save: Callable[[Path, S, R], object]


def paper_runs(backend: Backend) -> Runs[RunSpec, RunResult]:
    """The paper's runs under ``backend``: saved in ``--out/runs/`` under its learner's name."""
    meta = provenance()
    return Runs(
        backend=backend.name,
        run=backend.run,
        load=lambda out, spec: load_run(out, spec, backend.learner),
        save=lambda out, spec, result: save_run(out, spec, result, backend.learner, backend.name, meta),
    )


def run_command(
    specs: Sequence[S],
    runs: Runs[S, R],
    args: argparse.Namespace,
    argv: Sequence[str] | None,
    prog: str,
    *,
    started: float,
    write: Callable[[dict[str, Any]], list[Path]],
    report: Path,
) -> int:
    """The body of every tabular command: train the runs of ``specs`` that ``--out`` lacks
    (all of them with ``--force``) under a progress bar, record the call in
    ``--out/calls.jsonl``, ``write(call)`` the outputs from every finished run and say where
    the ``report`` is."""
    todo = [s for s in specs if args.force or runs.load(args.out, s) is None]
    reused = len(specs) - len(todo)
    print(f"{prog}: {len(specs)} runs, {reused} already in {args.out}, {len(todo)} to train")
    trained = train(todo, runs, args, label=prog)
    call = record_call(
        args.out,
        prog=prog,
        argv=argv,
        trained=trained,
        reused=reused,
        started=started,
        backend=runs.backend,
        jobs=args.jobs,
    )
    written = write(call)
    print(
        f"{prog}: trained {trained} runs, reused {reused}, {call['wall_time_s']:.1f} s; "
        f"wrote {len(written)} files"
    )
    print(f"{prog}: report: {report}")
    return 0


def train(todo: Sequence[S], runs: Runs[S, R], args: argparse.Namespace, *, label: str = "train") -> int:
    """Train ``todo``, saving each run in ``--out`` the moment the backend yields it. The
    progress bar counts training episodes as the learners finish them (a batch of runs moves
    it during training, not only at its end), so its rate and ETA are those of the work
    itself; when stderr is not a terminal it is a plain line per tenth of the episodes,
    starting with ``label`` (:func:`baselines.progress.progress`). Returns the number of
    runs trained."""
    if not todo:
        return 0
    extra = {k: v for k, v in vars(args).items() if k not in CORE_OPTIONS}
    count = 0
    total = sum(s.episodes for s in todo)
    with progress(total, unit="episode", label=label, disable=args.no_progress) as bar:
        options = BackendOptions(jobs=args.jobs, extra=extra, progress=bar.update)
        for spec, result in runs.run(todo, options):
            runs.save(args.out, spec, result)
            count += 1
            bar.set_postfix_str(f"{count}/{len(todo)} runs, last {spec.run_id}")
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
    backend: str,
    jobs: int,
) -> dict[str, Any]:
    """Append this call to ``out/calls.jsonl`` (the history the reports' timings come from)."""
    call = {
        "command": " ".join([prog, *(sys.argv[1:] if argv is None else argv)]),
        "trained": trained,
        "reused": reused,
        "wall_time_s": time.perf_counter() - started,
        "backend": backend,
        "jobs": jobs,
        "finished_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    out.mkdir(parents=True, exist_ok=True)
    with (out / "calls.jsonl").open("a") as fh:
        fh.write(json.dumps(call) + "\n")
    return call
