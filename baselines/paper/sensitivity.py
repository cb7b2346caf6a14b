"""The paper's three claims re-tested under every reading of the paper we could not settle.

The paper leaves five things open that change what its claims mean. Each has two readings,
and :data:`READINGS` is every combination, written here before any run was made:

- the tabular state: the agent's cell (``position``, the paper's "where agents can be") or
  the cell plus which targets are still present (``position_targets``);
- the partial-help reward: 4 (Table I) or 5 (eqs. 2-3);
- the distance shaping of eq. 10: on (``shaping=1``) or off (``shaping=0``);
- the totals the claims compare: with the +100 exit rewards, or without them;
- summed over the agents, or per agent.

The first three change what is learned (each combination is its own set of training runs);
the last two only change how the same runs are measured. :data:`PAPER_READING` is the
reading of ``python -m baselines.reproduce``; its runs are the same runs, so a ``reproduce``
in the same ``--out`` is reused. Every reading gets one verdict per claim, computed by the
report's own tests (:func:`~baselines.paper.report.claim_a`, ``claim_b``, ``claim_c``), and
every reading is reported: none is picked afterwards.

Outputs in ``--out/sensitivity/``: ``report.md``, ``verdicts.csv`` (one row per reading and
claim), ``fig_sensitivity.png`` and ``scenarios/`` (the TOML of experiments 1 and 2 of each
trained combination; every run file in ``--out/runs/`` holds its own exact scenario).
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from baselines.paper.experiments import DEFAULT_EPISODES, EXPERIMENTS, TARGET_COUNTS, experiment_scenarios
from baselines.paper.report import (
    Claim,
    agents_exited,
    claim_a,
    claim_b,
    claim_c,
    paper_provenance,
    window_sizes,
)
from baselines.tabular.backends import get_backend
from baselines.tabular.command import make_parser, metas_of, paper_runs, run_command
from baselines.tabular.outputs import seed_text, write_rows_csv
from baselines.tabular.runs import QConfig, Results, RunResult, RunSpec
from baselines.tabular.stats import Interval
from baselines.tabular.store import load_run
from hadq_env.scenario import Scenario

__all__ = ["DEFAULT_SEEDS", "PAPER_READING", "READINGS", "Reading", "TrainingSetup", "main", "verdicts"]

# 8 trained combinations x (10 + 10 + 70) runs; 10 seeds keep the default call within minutes.
DEFAULT_SEEDS = 10


@dataclass(frozen=True)
class TrainingSetup:
    """What the learners are trained on: the three readings that change the runs."""

    obs_mode: str  # "position" or "position_targets"
    partial_reward: int  # 4 (Table I) or 5 (eqs. 2-3)
    shaping: bool  # the distance shaping of eq. 10 on (1) or off (0)

    @property
    def name(self) -> str:
        return f"{self.obs_mode}_partial{self.partial_reward}_shaping-{'on' if self.shaping else 'off'}"


@dataclass(frozen=True)
class Reading:
    """One reading of the paper: a training setup and how its totals are measured."""

    setup: TrainingSetup
    exit_rewards: bool  # totals include each agent's exit reward
    per_agent: bool  # totals divided by the number of agents (else summed over them)

    @property
    def name(self) -> str:
        t = self.setup
        return (
            f"{t.obs_mode}, partial {t.partial_reward}, shaping {'on' if t.shaping else 'off'}, "
            f"{'with' if self.exit_rewards else 'without'} exit, "
            f"{'per agent' if self.per_agent else 'summed'}"
        )


PAPER_READING = Reading(TrainingSetup("position", 4, True), exit_rewards=True, per_agent=False)
READINGS: tuple[Reading, ...] = tuple(
    Reading(TrainingSetup(obs, partial, shaping), exit_rewards, per_agent)
    for obs, partial, shaping, exit_rewards, per_agent in itertools.product(
        ("position", "position_targets"), (4, 5), (True, False), (True, False), (False, True)
    )
)
SETUPS: tuple[TrainingSetup, ...] = tuple(dict.fromkeys(r.setup for r in READINGS))
CLAIMS = ("a", "b", "c")


# ---------------------------------------------------------------- runs


def with_partial(scenario: Scenario, value: float) -> Scenario:
    """``scenario`` with every partial-help reward (a type visiting a single target it cannot
    clear) set to ``value``; scenarios without partial help are returned unchanged."""
    find = {t: dict(row) for t, row in scenario.rewards.find.items()}
    for agent_type, row in find.items():
        for kind in row:
            spec = scenario.target_kinds[kind]
            if spec.needs == 1 and agent_type not in spec.clear_by:
                row[kind] = float(value)
    rewards = dataclasses.replace(scenario.rewards, find=find)
    return scenario if rewards.find == scenario.rewards.find else scenario.replace(rewards=rewards)


def trained_scenario(scenario: Scenario, setup: TrainingSetup) -> Scenario:
    changed = with_partial(scenario, setup.partial_reward)
    shaping = 1.0 if setup.shaping else 0.0
    return changed if changed.shaping == shaping else changed.replace(shaping=shaping)


def build_specs(setup: TrainingSetup, seeds: Sequence[int], episodes: int) -> list[RunSpec]:
    """The paper's three experiments under one training setup; experiment 1 has no partial help, so
    its runs are the same for both partial rewards (the store keeps them once)."""
    config = QConfig(obs_mode=setup.obs_mode)
    return [
        RunSpec(e, key, trained_scenario(scn, setup).to_toml(), seed, config, episodes)
        for e in EXPERIMENTS
        for seed in seeds
        for key, scn in experiment_scenarios(e, seed, TARGET_COUNTS)
    ]


# ---------------------------------------------------------------- verdicts


class Verdict(NamedTuple):
    """One row of ``verdicts.csv``."""

    reading: str
    obs_mode: str
    partial_reward: int
    shaping: str
    exit_rewards: str
    totals: str
    claim: str
    mean: float
    lo: float
    hi: float
    measured: str
    verdict: str


def measured_totals(runs: Sequence[tuple[RunSpec, RunResult]], reading: Reading) -> np.ndarray:
    """Training totals (seeds x episodes) as the reading measures them."""
    totals = np.array([r.totals for _, r in runs], dtype=np.float64)
    if not reading.exit_rewards:
        exit_reward = runs[0][0].scenario().rewards.exit
        totals = totals - exit_reward * np.array([r.exits for _, r in runs], dtype=np.float64)
    if reading.per_agent:
        totals = totals / len(runs[0][1].agents)
    return totals


def measured_greedy(spec: RunSpec, result: RunResult, reading: Reading) -> float:
    total = result.greedy_total
    if not reading.exit_rewards:
        total -= spec.scenario().rewards.exit * agents_exited(result)
    return total / len(result.agents) if reading.per_agent else total


def _short(verdict: str) -> str:
    return verdict.replace("**", "").split(" (")[0]


def verdicts(results: Results, reading: Reading) -> dict[str, tuple[Interval, Claim]]:
    """Claims (a), (b) and (c) under ``reading``; the interval is the tested difference for
    (a) and (b) and the peak's total / targets for (c)."""
    runs1 = sorted(next(iter(results["experiment1"].values())), key=lambda sr: sr[0].seed)
    runs2 = sorted(next(iter(results["experiment2"].values())), key=lambda sr: sr[0].seed)
    k_early, k_late = window_sizes(runs1[0][0].episodes)
    c1, c2 = measured_totals(runs1, reading), measured_totals(runs2, reading)
    per_target = {
        n: [measured_greedy(s, r, reading) / n for s, r in sorted(runs, key=lambda sr: sr[0].seed)]
        for n, runs in ((int(k.split("-")[1]), v) for k, v in results["experiment3"].items())
    }
    ivs, c = claim_c(per_target)
    peak = max(ivs, key=lambda n: ivs[n].mean)
    return {"a": claim_a(c1, c2, k_early), "b": claim_b(c1, c2, k_late), "c": (ivs[peak], c)}


def gather_setup(
    out: Path, setup: TrainingSetup, seeds: Sequence[int], episodes: int, learner: str
) -> Results:
    """Every run of one training setup, or an empty dict while any is missing."""
    results: Results = {}
    for spec in build_specs(setup, seeds, episodes):
        result = load_run(out, spec, learner)
        if result is None:
            return {}
        results.setdefault(spec.experiment, {}).setdefault(spec.key, []).append((spec, result))
    return results


# ---------------------------------------------------------------- outputs


def plot_sensitivity(path: Path, rows: Sequence[Verdict], readings: Sequence[Reading]) -> Path:
    """One panel per claim: the tested interval of every reading, the paper reading on top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13.5, 0.26 * len(readings) + 1.6), dpi=100, sharey=True)
    names = [r.name for r in readings]
    y = np.arange(len(names))[::-1]
    colours = {"holds": "#2ca02c", "opposite": "#d62728", "not shown": "#7f7f7f", "does not hold": "#d62728"}
    titles = {
        "a": "(a) Award1 - Award2, accumulated, first K episodes",
        "b": "(b) Award2 - Award1, mean per episode, last K",
        "c": "(c) peak's greedy total / targets (label: peak)",
    }
    for ax, claim in zip(axes, CLAIMS, strict=True):
        by_name = {row.reading: row for row in rows if row.claim == claim}
        for yi, name in zip(y, names, strict=True):
            row = by_name[name]
            colour = colours.get(_short(row.verdict), "black")
            ax.errorbar(
                row.mean, yi, xerr=[[row.mean - row.lo], [row.hi - row.mean]], fmt="o", color=colour, ms=3
            )
            if claim == "c":
                ax.annotate(
                    row.measured.split(" targets")[0].split()[-1],
                    (row.hi, yi),
                    fontsize=6,
                    xytext=(3, -2),
                    textcoords="offset points",
                )
        if claim != "c":
            ax.axvline(0, color="grey", lw=0.8)
        ax.set_title(titles[claim], fontsize=8)
        ax.tick_params(labelsize=6)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y)
    axes[0].set_yticklabels(names, fontsize=6)
    fig.suptitle(
        "The paper's claims under every reading: 95% intervals over seeds (green holds, red against)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _flag(value: bool, yes: str, no: str) -> str:
    return yes if value else no


def verdict_rows(results: dict[TrainingSetup, Results]) -> list[Verdict]:
    rows = []
    for reading in READINGS:
        if reading.setup not in results:
            continue
        for claim, (iv, c) in verdicts(results[reading.setup], reading).items():
            t = reading.setup
            rows.append(
                Verdict(
                    reading=reading.name,
                    obs_mode=t.obs_mode,
                    partial_reward=t.partial_reward,
                    shaping=_flag(t.shaping, "on", "off"),
                    exit_rewards=_flag(reading.exit_rewards, "with", "without"),
                    totals=_flag(reading.per_agent, "per agent", "summed"),
                    claim=claim,
                    mean=iv.mean,
                    lo=iv.lo,
                    hi=iv.hi,
                    measured=c.measured,
                    verdict=_short(c.verdict),
                )
            )
    return rows


def section_table(rows: Sequence[Verdict], readings: Sequence[Reading]) -> list[str]:
    paper = {row.claim: row.verdict for row in rows if row.reading == PAPER_READING.name}
    lines = [
        "| state | partial | shaping | exit rewards | totals | (a) homogeneous faster early "
        "| (b) heterogeneous ends higher | (c) peak near 6 targets |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for reading in readings:
        mine = {row.claim: row for row in rows if row.reading == reading.name}
        cells = []
        for claim in CLAIMS:
            row = mine[claim]
            changed = " (changed)" if row.verdict != paper.get(claim) else ""
            if claim == "c":
                figure = row.measured.split("; tied")[0].replace("peak (argmax of the mean) at ", "peak ")
                tied = row.measured.split("tied with the peak: ")[-1]
                cells.append(f"**{row.verdict}**{changed}: {figure}, tied {tied}")
            else:
                cells.append(f"**{row.verdict}**{changed}: {Interval(row.mean, row.lo, row.hi, 0)}")
        head = mine["a"]
        state = f"**{head.obs_mode} (paper reading)**" if reading == PAPER_READING else head.obs_mode
        lines.append(
            f"| {state} | {head.partial_reward} | {head.shaping} | {head.exit_rewards} "
            f"| {head.totals} | {' | '.join(cells)} |"
        )
    return lines


def section_changes(rows: Sequence[Verdict], readings: Sequence[Reading]) -> list[str]:
    """Which readings change a verdict of the paper reading, claim by claim, and which single
    reading, changed alone, does."""
    paper = {row.claim: row.verdict for row in rows if row.reading == PAPER_READING.name}
    lines = ["## Which readings change a verdict", ""]
    names = {"a": "(a)", "b": "(b)", "c": "(c)"}
    for claim in CLAIMS:
        changed = [r for r in rows if r.claim == claim and r.verdict != paper[claim]]
        counts: dict[str, int] = {}
        for r in changed:
            counts[r.verdict] = counts.get(r.verdict, 0) + 1
        detail = ", ".join(f"{n} to *{v}*" for v, n in sorted(counts.items()))
        lines.append(
            f"- {names[claim]}: the paper reading gives *{paper[claim]}*; "
            f"{len(changed)} of {len(readings)} readings change it" + (f" ({detail})." if changed else ".")
        )
    lines += ["", "One reading changed at a time from the paper reading:", ""]
    singles = {
        "state position_targets": Reading(TrainingSetup("position_targets", 4, True), True, False),
        "partial reward 5": Reading(TrainingSetup("position", 5, True), True, False),
        "shaping off": Reading(TrainingSetup("position", 4, False), True, False),
        "without exit rewards": Reading(TrainingSetup("position", 4, True), False, False),
        "per agent": Reading(TrainingSetup("position", 4, True), True, True),
    }
    for label, reading in singles.items():
        mine = {r.claim: r.verdict for r in rows if r.reading == reading.name}
        if not mine:
            continue
        diffs = [f"{names[c]} {paper[c]} -> {mine[c]}" for c in CLAIMS if mine[c] != paper[c]]
        lines.append(f"- {label}: " + ("; ".join(diffs) if diffs else "no verdict changes"))
    lines.append("")
    return lines


def write_scenarios(folder: Path, setups: Sequence[TrainingSetup]) -> list[Path]:
    written = []
    for setup in setups:
        for experiment in ("experiment1", "experiment2"):
            ((_, scn),) = experiment_scenarios(experiment, 0, TARGET_COUNTS)
            path = folder / setup.name / f"{experiment}.toml"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(trained_scenario(scn, setup).to_toml())
            written.append(path)
    return written


def write_outputs(
    out: Path,
    results: dict[TrainingSetup, Results],
    *,
    seeds: Sequence[int],
    episodes: int,
    call: dict[str, Any],
    metas: Sequence[dict[str, Any]],
) -> list[Path]:
    folder = out / "sensitivity"
    folder.mkdir(parents=True, exist_ok=True)
    report = folder / "report.md"
    lines = ["# Sensitivity of the paper's claims to its readings", ""]
    readings = [r for r in READINGS if r.setup in results]
    if not readings:
        report.write_text("\n".join([*lines, "No finished trainings match these settings yet.", ""]))
        return [report]
    rows = verdict_rows(results)
    k_early, k_late = window_sizes(episodes)
    written = [write_rows_csv(folder / "verdicts.csv", rows)]
    written.append(plot_sensitivity(folder / "fig_sensitivity.png", rows, readings))
    written += write_scenarios(folder / "scenarios", [s for s in SETUPS if s in results])
    n_runs = len({s for res in results.values() for exp in res.values() for v in exp.values() for s, _ in v})
    lines += [
        f"Settings: {len(seeds)} seeds ({seed_text(list(seeds))}), {episodes} training episodes per run, "
        f"alpha {QConfig().alpha}, gamma {QConfig().gamma}, epsilon {QConfig().epsilon}; "
        f"{len(readings)} readings of {len(READINGS)} ({len(results)} trained combinations of "
        f"{len(SETUPS)}).",
        "",
        "Each claim is tested exactly as in the reproduction report (K = episodes // 10 = "
        f"{k_early}; 95% t intervals over seeds, Welch's for differences): (a) Award1 - Award2 "
        f"accumulated over the first {k_early} episodes, (b) Award2 - Award1 mean per episode over "
        f"the last {k_late}, both *holds* above 0, *opposite* below 0, *not shown* across 0; (c) the "
        "greedy total / targets for 2..8 targets, *holds* if 6 is tied with the peak. The readings "
        "only change what is trained (state, partial reward, shaping) and what is summed (exit "
        "rewards, per agent). The first row, in bold, is the paper reading of `baselines.reproduce`; "
        "*(changed)* marks a verdict that differs from it.",
        "",
        *section_table(rows, readings),
        "",
        "![sensitivity](fig_sensitivity.png)",
        "",
        *section_changes(rows, readings),
        *paper_provenance(out, n_runs, call, metas),
        "- the scenario of experiments 1 and 2 of each trained combination: `sensitivity/scenarios/`",
        "",
    ]
    report.write_text("\n".join(lines))
    written.append(report)
    return written


# ---------------------------------------------------------------- command


def main(argv: Sequence[str] | None = None, *, prog: str = "python -m baselines.sensitivity") -> int:
    parser = make_parser(
        prog, __doc__ or "", seeds=DEFAULT_SEEDS, episodes=DEFAULT_EPISODES, with_qconfig=False
    )
    args = parser.parse_args(argv)
    out: Path = args.out
    backend = get_backend(args.backend)
    started = time.perf_counter()
    specs = list({s: None for t in SETUPS for s in build_specs(t, args.seeds, args.episodes)})

    def write(call: dict[str, Any]) -> list[Path]:
        results = {}
        for setup in SETUPS:
            found = gather_setup(out, setup, args.seeds, args.episodes, backend.learner)
            if found:
                results[setup] = found
        unique: Results = {}  # experiment 1's runs serve both partial rewards: count them once
        for res in results.values():
            for experiment, configs in res.items():
                for key, runs in configs.items():
                    unique.setdefault(experiment, {}).setdefault(key, [])
                    known = {spec for spec, _ in unique[experiment][key]}
                    unique[experiment][key] += [(s, r) for s, r in runs if s not in known]
        metas = metas_of(out, unique, backend.learner)
        return write_outputs(out, results, seeds=args.seeds, episodes=args.episodes, call=call, metas=metas)

    report = out / "sensitivity" / "report.md"
    return run_command(
        specs, paper_runs(backend), args, argv, prog, started=started, write=write, report=report
    )
