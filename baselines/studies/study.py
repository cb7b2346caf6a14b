"""What the studies of the open world share: a training run judged by greedy episodes on
other layouts, saved and resumed like the paper's runs.

The paper's runs (:class:`~baselines.tabular.runs.RunSpec`) are judged by one greedy episode on
the layout they were trained on. The studies beyond the paper ask other questions (how much
of the world do the learners rescue on layouts they never saw, with world events, with 16
agents?), so a :class:`StudySpec` is a training run plus a list of :class:`Evaluation`: each
a scenario (a held-out level set, the same one with events, ...) played greedily for a
number of episodes. :func:`run_study_spec` trains with the readable scalar learner
(:func:`baselines.tabular.qlearning.train`, which plays per-episode layouts as any PettingZoo
client does: one seeded reset, then the env's own stream) and measures every evaluation.

Backends: ``scalar`` (and ``auto``, the default) run :func:`run_study_spec` in ``--jobs``
spawned worker processes, ``ray`` as Ray tasks (the same function, so the same numbers). The
batched learner (``vector``) is not used here: it turns a spec into the paper's result (one
greedy episode on the training layout), not into these evaluations, so ``--backend vector``
runs the scalar learner too and says so.

Runs are saved as ``<out>/<study>/runs/<key>/seed-<s>_<hash>.json`` (spec, result,
provenance), atomically, the moment they finish; ``<hash>`` is a digest of the spec, so a
call with other settings never reuses them.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.tabular import pool
from baselines.tabular.backends import BackendOptions
from baselines.tabular.command import Runs, make_parser, positive, run_command
from baselines.tabular.outputs import section_provenance, seed_text, write_csv
from baselines.tabular.qlearning import train
from baselines.tabular.runs import QConfig
from baselines.tabular.stats import Interval, mean_ci, wilson_ci
from baselines.tabular.store import provenance, read_run, spec_path, write_json
from hadq_env import Event, rescue_v0
from hadq_env.scenario import Scenario

__all__ = [
    "INTERVALS",
    "METRICS",
    "NO_RUNS_YET",
    "Evaluation",
    "Found",
    "Outputs",
    "StudySpec",
    "add_eval_episodes",
    "evaluate",
    "interval",
    "is_rate",
    "load_study_run",
    "panels",
    "run_study",
    "run_study_spec",
    "save_figure",
    "save_study_run",
    "settings_text",
    "study_parser",
    "study_provenance",
    "study_runs",
    "write_report",
    "write_scenarios",
    "write_study",
]

FORMAT = 1

METRICS = ("rescue_rate", "success", "makespan", "reward_per_agent", "collisions_per_agent_step")
"""What every greedy evaluation measures, averaged over its episodes."""


@dataclass(frozen=True)
class Evaluation:
    """Greedy episodes of ``scenario_toml``: episode ``j`` is ``reset(seed=seed + j)``, and on
    a per-episode scenario plays layout ``first_layout + j`` (``None``: the layout the reset
    draws)."""

    name: str
    scenario_toml: str
    episodes: int
    seed: int = 0
    first_layout: int | None = None


@dataclass(frozen=True)
class StudySpec:
    """One training run of a study and how it is judged; everything its result depends on."""

    study: str  # "scale", "dynamic", ...
    key: str  # the condition, e.g. "N8-K4"
    scenario_toml: str  # what the learners train on
    seed: int
    config: QConfig
    episodes: int
    evaluations: tuple[Evaluation, ...]

    @property
    def run_id(self) -> str:
        return f"{self.study}/{self.key}/seed-{self.seed}"

    def identity(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "study": self.study,
            "key": self.key,
            "seed": self.seed,
            "episodes": self.episodes,
            "config": self.config.to_dict(),
            "scenario_toml": self.scenario_toml,
            "evaluations": [dataclasses.asdict(e) for e in self.evaluations],
        }


# ---------------------------------------------------------------- training and evaluation


def _popcount(x: int) -> int:
    return bin(x).count("1")


def _table_rows(tables: dict[str, np.ndarray], agents: Sequence[str], name: str) -> list[list[list[float]]]:
    """Each agent's Q-table as nested lists (the fastest to index one state at a time): its own,
    or for an agent the training never had the first trained table of its type."""
    by_type: dict[str, np.ndarray] = {}
    for agent, table in tables.items():
        by_type.setdefault(agent.split("_")[0], table)
    chosen = [tables.get(a, by_type.get(a.split("_")[0])) for a in agents]
    missing = [a for a, t in zip(agents, chosen, strict=True) if t is None]
    if missing:
        raise ValueError(f"evaluate {name!r}: no trained table for the type of {missing}")
    return [t.tolist() for t in chosen if t is not None]


def _play_greedy(
    env: Any, agents: Sequence[str], rows: list[list[list[float]]], obs: dict[str, Any]
) -> tuple[int, float, int, int, int]:
    """Play the episode ``env`` was reset into (first observations ``obs``) greedily:
    ``(appeared, total, collisions, agent_steps, steps)``, the targets present at some point
    (bits), the reward of the agents on the grid, their collisions and steps, the joint steps."""
    raw = env.unwrapped
    appeared = raw.core_state.present
    total = 0.0
    collisions = 0
    agent_steps = 0
    steps = 0
    while env.agents:
        actions = {}
        for i, a in enumerate(agents):
            row = rows[i][int(obs[a])]
            actions[a] = row.index(max(row))
        obs, rewards, _, _, infos = env.step(actions)
        steps += 1
        appeared |= raw.core_state.present
        for a in agents:
            event = infos[a]["event"]
            if event == Event.INACTIVE:
                continue
            total += float(rewards[a])
            if event != Event.JOIN:
                agent_steps += 1
            collisions += event == Event.COLLISION
    return appeared, total, collisions, agent_steps, steps


def evaluate(
    scenario: Scenario, tables: dict[str, np.ndarray], evaluation: Evaluation, obs_mode: str
) -> dict[str, float]:
    """Play ``evaluation`` greedily (ties: lowest action index) and average its metrics.

    ``tables`` maps the trained agents' ids to their Q-tables; an agent the training never had
    (a late joiner) acts on the table of the first trained agent of its type. Rescue rate:
    targets removed / targets that were present at some point (fixed and spawned); success:
    no target left and every agent that entered the grid is out (exited or recalled);
    makespan: joint steps of the episode; reward per agent: the episode's reward summed over
    the agents that entered, divided by their number; collisions per agent-step: ``COLLISION``
    events / steps agents spent on the grid. ``removed_<kind>``: of the targets of that kind
    present at some point in any episode, the fraction removed."""
    env = rescue_v0.parallel_env(scenario=scenario, obs_mode=obs_mode, roster="fixed")
    raw = env.unwrapped
    agents = list(env.possible_agents)
    rows = _table_rows(tables, agents, evaluation.name)
    sums = dict.fromkeys(METRICS, 0.0)
    by_kind: dict[str, list[int]] = {}  # kind -> [removed, present at some point], all episodes
    for j in range(evaluation.episodes):
        options = None if evaluation.first_layout is None else {"layout": evaluation.first_layout + j}
        obs, _ = env.reset(seed=evaluation.seed + j, options=options)
        appeared, total, collisions, agent_steps, steps = _play_greedy(env, agents, rows, obs)
        state = raw.core_state
        entered = [i for i, joined in enumerate(state.joined) if joined]
        removed = _popcount(appeared & ~state.present)
        world = raw.world
        for slot, kind in enumerate(world.target_kind):
            if appeared >> slot & 1:
                counts = by_kind.setdefault(world.kinds[kind], [0, 0])
                counts[0] += not state.present >> slot & 1
                counts[1] += 1
        out = all(state.exited[i] or state.left[i] for i in entered)
        sums["rescue_rate"] += removed / _popcount(appeared) if appeared else 1.0
        sums["success"] += float(state.present == 0 and out)
        sums["makespan"] += steps
        sums["reward_per_agent"] += total / max(1, len(entered))
        sums["collisions_per_agent_step"] += collisions / max(1, agent_steps)
    env.close()
    means = {k: v / evaluation.episodes for k, v in sums.items()}
    return {**means, **{f"removed_{k}": r / n for k, (r, n) in sorted(by_kind.items())}}


def run_study_spec(spec: StudySpec) -> dict[str, Any]:
    """Train one run with the scalar learner, then play every evaluation greedily."""
    scenario = Scenario.from_toml(spec.scenario_toml)
    start = time.perf_counter()
    trained = train(scenario, spec.config, spec.seed, episodes=spec.episodes, on_episode=pool.episode_done)
    train_seconds = time.perf_counter() - start
    tables = dict(zip(trained.agents, trained.q_tables, strict=True))
    tail = max(1, spec.episodes // 10)
    evaluations = {
        e.name: evaluate(Scenario.from_toml(e.scenario_toml), tables, e, spec.config.obs_mode)
        for e in spec.evaluations
    }
    env_steps = int(sum(trained.lengths))
    return {
        "agents": trained.agents,
        "train_env_steps": env_steps,
        "train_seconds": train_seconds,
        "train_steps_per_s": env_steps / train_seconds if train_seconds > 0 else 0.0,
        "train_last_total": float(np.mean(trained.totals[-tail:])),
        "train_last_exits": float(np.mean(trained.exits[-tail:])),
        "evaluations": evaluations,
        "wall_time_s": time.perf_counter() - start,
    }


# ---------------------------------------------------------------- store


def study_run_path(out: Path, spec: StudySpec) -> Path:
    return spec_path(Path(out) / spec.study / "runs" / spec.key, f"seed-{spec.seed}", spec.identity())


def save_study_run(out: Path, spec: StudySpec, result: dict[str, Any], backend: str) -> Path:
    """Write one run atomically (the store's :func:`~baselines.tabular.store.write_json`)."""
    data = {"spec": spec.identity(), "result": result, "meta": {**provenance(), "backend": backend}}
    return write_json(study_run_path(out, spec), data)


def load_study_run(out: Path, spec: StudySpec) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """``(result, meta)`` of a saved run, or None if it was not run with exactly this spec."""
    data = read_run(study_run_path(out, spec), spec.identity())
    return None if data is None else (data["result"], data.get("meta", {}))


# ---------------------------------------------------------------- execution


def study_runs(backend: str, prog: str) -> Runs[StudySpec, dict[str, Any]]:
    """A study's runs under ``--backend``: :func:`run_study_spec` in the process pool (``ray``:
    as Ray tasks), saved in ``--out/<study>/runs/``."""

    def run(
        specs: Sequence[StudySpec], options: BackendOptions
    ) -> Iterator[tuple[StudySpec, dict[str, Any]]]:
        if backend == "ray":
            from baselines.tabular.ray_backend import ray_map

            progress = options.progress
            on_done = None if progress is None else lambda spec: progress(spec.episodes)
            return ray_map(run_study_spec, specs, options.jobs, options.extra.get("address"), on_done)
        if backend == "vector":
            print(f"{prog}: the batched learner does not serve this study; training with the scalar learner")
        # The largest runs first, so the last worker is not left with one long run.
        order = sorted(specs, key=lambda s: -len(s.scenario_toml) * s.episodes)
        return pool.imap_unordered(run_study_spec, order, options.jobs, options.progress)

    return Runs(
        backend=backend,
        run=run,
        load=lambda out, spec: load_study_run(out, spec),
        save=lambda out, spec, result: save_study_run(out, spec, result, backend),
    )


Found = list[tuple["StudySpec", dict[str, Any], dict[str, Any]]]  # (spec, result, meta) in --out


def study_parser(prog: str, doc: str, *, seeds: int, episodes: int) -> argparse.ArgumentParser:
    """A study command's options: the paper's commands' own, without the learner's
    hyper-parameters (a study fixes them)."""
    return make_parser(prog, doc, seeds=seeds, episodes=episodes, with_qconfig=False)


def add_eval_episodes(parser: argparse.ArgumentParser, default: int, help: str) -> None:
    parser.add_argument("--eval-episodes", type=positive, default=default, help=help)


def run_study(
    parser: argparse.ArgumentParser,
    argv: Sequence[str] | None,
    *,
    folder: str,
    specs: Callable[[argparse.Namespace], Sequence[StudySpec]],
    write: Callable[[argparse.Namespace, Found, dict[str, Any]], list[Path]],
) -> int:
    """A study command's body (:func:`~baselines.tabular.command.run_command`): parse ``argv``,
    train the ``specs(args)`` that ``--out`` lacks, then ``write(args, found, call)`` the
    outputs (in ``--out/<folder>/``) from every finished run of them."""
    args = parser.parse_args(argv)
    started = time.perf_counter()
    chosen = specs(args)

    def write_found(call: dict[str, Any]) -> list[Path]:
        found = [(spec, *loaded) for spec in chosen if (loaded := load_study_run(args.out, spec)) is not None]
        return write(args, found, call)

    report = args.out / folder / "report.md"
    runs = study_runs(args.backend, parser.prog)
    return run_command(
        chosen, runs, args, argv, parser.prog, started=started, write=write_found, report=report
    )


# ---------------------------------------------------------------- reporting helpers


RATES = ("rescue_rate", "success")
"""Metrics that are proportions (so are the ``removed_<kind>`` fractions)."""

INTERVALS = (
    "Mean over seeds and 95% interval: for a rate (rescue rate, success, a fraction removed) the "
    "Wilson score interval with one trial per seed, which stays inside [0, 1] and is conservative "
    "(it assumes the largest spread rates with that mean can have, so it is wide when the seeds "
    "agree); for other metrics and for differences, Student's t."
)
"""How the studies' reports state their intervals."""


def is_rate(metric: str) -> bool:
    return metric in RATES or metric.startswith("removed_")


def interval(metric: str, values: Sequence[float]) -> Interval:
    """The mean of ``metric`` over seeds with its 95% interval: Wilson for a rate, t otherwise."""
    return wilson_ci(list(values)) if is_rate(metric) else mean_ci(list(values))


def study_provenance(
    folder: Path, metas: Sequence[dict[str, Any]], results: Sequence[dict[str, Any]], call: dict[str, Any]
) -> list[str]:
    """The provenance section of a study's report: its runs, this call, commits and versions."""
    return section_provenance(
        len(results),
        sum(float(r.get("wall_time_s", 0.0)) for r in results),
        [
            f"this call: `{call['command']}`, trained {call['trained']}, reused {call['reused']}, "
            f"{call['wall_time_s']:.1f} s wall, backend {call['backend']}, {call['jobs']} jobs"
        ],
        metas,
        [
            f"the scenarios (TOML): `{folder.name}/scenarios/`; every run's spec (scenario, evaluations, "
            f"hyper-parameters, seed), result, versions and commit: `{folder.name}/runs/**.json`"
        ],
    )


# ---------------------------------------------------------------- what every study's outputs share

NO_RUNS_YET = "No finished runs match these settings yet."


def write_scenarios(folder: Path, tomls: Mapping[str, str]) -> list[Path]:
    """Each study scenario as ``folder/scenarios/<name>.toml``, the files its report points to."""
    (folder / "scenarios").mkdir(parents=True, exist_ok=True)
    written = []
    for name, toml in tomls.items():
        path = folder / "scenarios" / f"{name}.toml"
        path.write_text(toml)
        written.append(path)
    return written


def write_report(folder: Path, lines: Sequence[str]) -> Path:
    report = folder / "report.md"
    report.write_text("\n".join(lines))
    return report


@dataclass(frozen=True)
class Outputs:
    """What a study writes from its finished runs, beside its scenarios: ``rows`` in
    ``<study>.csv`` under ``columns``, the figure ``plot(path)`` as ``figure`` (a file name) and
    the report's ``body`` (between its title and its provenance)."""

    columns: Sequence[str]
    rows: Sequence[dict[str, Any]]
    figure: str
    plot: Callable[[Path], Path]
    body: Sequence[str]


def write_study(
    folder: Path,
    tomls: Mapping[str, str],
    title: str,
    outputs: Outputs | None,
    found: Found,
    call: dict[str, Any],
) -> list[Path]:
    """A study's files in ``folder``: its scenarios, and ``outputs`` with a report titled
    ``title`` that ends with the provenance of the runs ``found`` and this ``call``; with no
    ``outputs`` (no condition has all its runs yet), a report that says so."""
    written = write_scenarios(folder, tomls)
    lines = [title, ""]
    if outputs is None:
        return [*written, write_report(folder, [*lines, NO_RUNS_YET, ""])]
    written.append(write_csv(folder / f"{folder.name}.csv", outputs.columns, outputs.rows))
    written.append(outputs.plot(folder / outputs.figure))
    provenance = study_provenance(folder, [m for _, _, m in found], [r for _, r, _ in found], call)
    written.append(write_report(folder, [*lines, *outputs.body, "", *provenance]))
    return written


def panels(n: int, width: float, height: float) -> tuple[Any, Any]:
    """A study's figure: ``(fig, axes)``, a row of ``n`` axes of ``width`` x ``height`` inches
    (matplotlib without a display, imported only when a study plots)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(1, n, figsize=(width * n, height), dpi=100)


def save_figure(fig: Any, path: Path, title: str) -> Path:
    """Title ``fig``, save it as ``path`` and close it."""
    import matplotlib.pyplot as plt

    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def settings_text(seeds: Sequence[int], episodes: int, *, state: bool) -> str:
    """The opening of a report's settings: seeds, training episodes and the learner's
    hyper-parameters (``state`` names the ``position`` observation)."""
    q = QConfig()
    return (
        f"Settings: {len(seeds)} seeds ({seed_text(list(seeds))}), {episodes} training episodes per run, "
        + ("state `position`, " if state else "")
        + f"alpha {q.alpha}, gamma {q.gamma}, epsilon {q.epsilon}; "
    )
