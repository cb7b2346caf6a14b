"""CSV files, figures and ``report.md`` from finished runs, with the paper's claims tested.

The three claims and their tests (K = episodes // 10, at least 1; 95% intervals are
Student t intervals over seeds, Welch's for differences, see :mod:`baselines.tabular.stats`):

(a) *Homogeneous accumulates faster early* (paper, Fig. 6): per seed, the accumulated total
    reward after the first K episodes; difference experiment 1 - experiment 2.
(b) *Heterogeneous ends higher*: per seed, the mean per-episode total reward over the last K
    episodes; difference experiment 2 - experiment 1.
    For (a) and (b): "holds" if the difference's interval lies above 0, "opposite" if it
    lies below 0, "not shown" if it contains 0.
(c) *A peak near 6 targets* (Table II, Fig. 7): per seed and target count n, the greedy
    policy's total reward / n. The peak is the argmax of the mean; the counts *tied with the
    peak* are those whose interval reaches the peak's lower bound. "holds" if 6 is among
    them, "does not hold" otherwise.

Each output has its own function: one per CSV file, per figure and per report section; the
claim tests (:func:`claim_a`, :func:`claim_b`, :func:`claim_c`) take plain arrays, so other
studies re-test the claims on other readings of the data with the same code.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from baselines.paper.plots import plot_learning_curves, plot_plan, plot_targets
from baselines.tabular.outputs import section_provenance, seed_text, write_csv
from baselines.tabular.runs import Results, RunResult, RunSpec
from baselines.tabular.stats import Interval, diff_ci, mean_ci
from hadq_env.core import Event, World

__all__ = [
    "PAPER_TABLE_II",
    "Claim",
    "GreedyRow",
    "claim_a",
    "claim_b",
    "claim_c",
    "greedy_row",
    "write_outputs",
]

PAPER_TABLE_II = {2: 14.0, 3: 17.0, 4: 19.0, 5: 18.0, 6: 20.0, 7: 16.0, 8: 15.0}
LABELS = {"experiment1": "Award1 (exp. 1, homogeneous)", "experiment2": "Award2 (exp. 2, heterogeneous)"}
SHORT = {"experiment1": "Award1", "experiment2": "Award2"}
CLAIM_A = "(a) homogeneous accumulates faster early"
CLAIM_B = "(b) heterogeneous ends higher"
CLAIM_C = "(c) a peak near 6 targets"

Runs = list[tuple[RunSpec, RunResult]]


class GreedyRow(NamedTuple):
    """One line of ``csv/greedy.csv``: the greedy evaluation of one run."""

    experiment: str
    config: str
    seed: int
    n_single_targets: int  # h + m targets of the map
    greedy_total: float
    greedy_total_per_target: float | None  # None without h + m targets
    greedy_length: int
    single_targets_cleared: int
    joint_targets_cleared: int
    agents_exited: int


class Claim(NamedTuple):
    """One row of the claims table."""

    claim: str
    measured: str
    verdict: str


def window_sizes(episodes: int) -> tuple[int, int]:
    """(K early, K late): the first and last tenth of training."""
    k = max(1, episodes // 10)
    return k, k


def targets_cleared(world: World, result: RunResult) -> dict[str, int]:
    """Targets removed in the greedy episode, by kind (the remover's CLEAR event, read at the
    cell it stepped on)."""
    cleared: dict[str, int] = {}
    for cells, events in zip(result.greedy_trajectory, result.greedy_events, strict=True):
        for k, e in enumerate(events):
            if e == Event.CLEAR:
                r, c = cells[k + 1]
                j = world.target_at[r * world.cols + c]
                kind = world.kinds[world.target_kind[j]]
                cleared[kind] = cleared.get(kind, 0) + 1
    return cleared


def agents_exited(result: RunResult) -> int:
    """Agents whose greedy episode ended at the exit."""
    return sum(1 for ev in result.greedy_events if ev and ev[-1] == Event.EXIT)


def greedy_row(spec: RunSpec, result: RunResult) -> GreedyRow:
    world = World.from_scenario(spec.scenario())
    cleared = targets_cleared(world, result)
    n_hm = sum(1 for k in world.target_kind if world.needs[k] == 1)
    return GreedyRow(
        experiment=spec.experiment,
        config=spec.key,
        seed=spec.seed,
        n_single_targets=n_hm,
        greedy_total=result.greedy_total,
        greedy_total_per_target=result.greedy_total / n_hm if n_hm else None,
        greedy_length=result.greedy_length,
        single_targets_cleared=sum(v for k, v in cleared.items() if world.needs[world.kinds.index(k)] == 1),
        joint_targets_cleared=sum(v for k, v in cleared.items() if world.needs[world.kinds.index(k)] > 1),
        agents_exited=agents_exited(result),
    )


# ---------------------------------------------------------------- the claim tests


def verdict(iv: Interval) -> str:
    if iv.lo > 0:
        return "**holds**"
    if iv.hi < 0:
        return "**opposite** (significant in the other direction)"
    return "**not shown** (the interval contains 0)"


def claim_a(award1: np.ndarray, award2: np.ndarray, k_early: int) -> tuple[Interval, Claim]:
    """(a) from the training totals (seeds x episodes) of experiments 1 and 2."""
    a = diff_ci(award1[:, :k_early].sum(1), award2[:, :k_early].sum(1))
    measured = f"Award1 - Award2, accumulated over the first {k_early} episodes: {a}"
    return a, Claim(CLAIM_A, measured, verdict(a))


def claim_b(award1: np.ndarray, award2: np.ndarray, k_late: int) -> tuple[Interval, Claim]:
    """(b) from the training totals (seeds x episodes) of experiments 1 and 2."""
    b = diff_ci(award2[:, -k_late:].mean(1), award1[:, -k_late:].mean(1))
    measured = f"Award2 - Award1, mean per-episode total over the last {k_late} episodes: {b}"
    return b, Claim(CLAIM_B, measured, verdict(b))


def claim_c(per_target: Mapping[int, Sequence[float]]) -> tuple[dict[int, Interval], Claim]:
    """(c) from each target count's per-seed greedy total / targets."""
    counts = sorted(per_target)
    ivs = {n: mean_ci(list(per_target[n])) for n in counts}
    peak = max(counts, key=lambda n: ivs[n].mean)
    tied = [n for n in counts if ivs[n].hi >= ivs[peak].lo]
    measured = f"peak (argmax of the mean) at {peak} targets: {ivs[peak]}; tied with the peak: {tied}"
    if 6 not in counts:
        return ivs, Claim(CLAIM_C, measured + "; 6 was not run", "not evaluated")
    return ivs, Claim(CLAIM_C, measured, "**holds**" if 6 in tied else "**does not hold**")


# ---------------------------------------------------------------- CSV files


def write_totals_csv(out: Path, experiment: str, key: str, runs: Runs) -> Path:
    """``csv/<experiment>_<key>_totals.csv``: per-episode totals, one column per seed."""
    path = out / "csv" / f"{experiment}_{key}_totals.csv"
    runs = _by_seed(runs)
    episodes = runs[0][0].episodes
    header = ["episode", *(f"seed_{s.seed}" for s, _ in runs)]
    rows = [[e + 1, *(repr(r.totals[e]) for _, r in runs)] for e in range(episodes)]
    return write_csv(path, header, rows)


def write_greedy_csv(out: Path, rows: Sequence[GreedyRow]) -> Path:
    """``csv/greedy.csv``: the greedy evaluation of every run."""
    path = out / "csv" / "greedy.csv"
    return write_csv(path, GreedyRow._fields, rows)


# ---------------------------------------------------------------- report sections


def _by_seed(runs: Runs) -> Runs:
    return sorted(runs, key=lambda sr: sr[0].seed)


def _only_config(results: Results, experiment: str) -> Runs:
    """The runs of an experiment with a single configuration (experiments 1 and 2)."""
    return _by_seed(next(iter(results[experiment].values())))


def curves_of(runs: Runs) -> np.ndarray:
    """Training totals as seeds x episodes."""
    return np.array([r.totals for _, r in _by_seed(runs)])


def section_learning_curves(
    out: Path, results: Results, greedy: Mapping[tuple[str, str, int], GreedyRow], k_early: int, k_late: int
) -> tuple[list[str], list[Path]]:
    """Experiments 1 and 2: the figure (paper Fig. 6) and the table of their runs."""
    lines = ["## Experiments 1 and 2 (paper Fig. 6)", ""]
    pair = [e for e in ("experiment1", "experiment2") if e in results]
    if not pair:
        return lines, []
    curves = {e: curves_of(_only_config(results, e)) for e in pair}
    fig = out / "fig6_learning_curves.png"
    plot_learning_curves(fig, [(LABELS[e], SHORT[e], curves[e]) for e in pair], k_early, k_late)
    lines += [
        f"![learning curves]({fig.name})",
        "",
        f"Shaded grey: the first and last K = {k_early} episodes used by the tests below. "
        "The left panel averages each seed's totals over log-spaced bins of episodes (x on a log "
        "scale), so that both the early transient and the flat end are visible.",
        "",
        "| | accumulated total, first K episodes | mean total per episode, last K episodes "
        "| greedy policy total | greedy: h + m cleared | greedy: x cleared "
        "| mean episode length, last K |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in pair:
        runs = _only_config(results, e)
        c = curves[e]
        lengths = np.array([r.lengths for _, r in runs])
        totals = [r.greedy_total for _, r in runs]
        rows = [greedy[(e, spec.key, spec.seed)] for spec, _ in runs]
        lines.append(
            f"| {LABELS[e]} | {mean_ci(c[:, :k_early].sum(1))} | {mean_ci(c[:, -k_late:].mean(1))} "
            f"| {mean_ci(totals)} | {np.mean([row.single_targets_cleared for row in rows]):.2f} "
            f"| {np.mean([row.joint_targets_cleared for row in rows]):.2f} "
            f"| {mean_ci(lengths[:, -k_late:].mean(1))} |"
        )
    lines += ["", "Values: mean [95% CI] over seeds.", ""]
    return lines, [fig]


def claims_a_b(results: Results, k_early: int, k_late: int) -> tuple[list[Claim], list[str]]:
    """Claims (a) and (b), and the greedy difference reported beside them."""
    missing = [e for e in ("experiment1", "experiment2") if e not in results]
    if missing:
        needs = f"needs {', '.join(missing)} with the same settings"
        return [Claim(CLAIM_A, needs, "not evaluated"), Claim(CLAIM_B, needs, "not evaluated")], []
    runs1, runs2 = _only_config(results, "experiment1"), _only_config(results, "experiment2")
    c1, c2 = curves_of(runs1), curves_of(runs2)
    g1 = [r.greedy_total for _, r in runs1]
    g2 = [r.greedy_total for _, r in runs2]
    lines = [f"Greedy policy after training, Award2 - Award1: {diff_ci(g2, g1)} (not one of the tests).", ""]
    return [claim_a(c1, c2, k_early)[1], claim_b(c1, c2, k_late)[1]], lines


def section_plan(out: Path, results: Results) -> tuple[list[str], list[Path]]:
    """Experiment 2's greedy joint plan on the map (paper Fig. 3), for its first seed."""
    if "experiment2" not in results:
        return [], []
    runs = _by_seed(results["experiment2"]["heterogeneous"])
    spec, r = runs[0]
    world = World.from_scenario(spec.scenario())
    fig = out / "fig3_plan.png"
    plot_plan(
        fig,
        world,
        r.agents,
        r.greedy_trajectory,
        r.greedy_events,
        f"Experiment 2: greedy joint plan, seed {spec.seed}, total {r.greedy_total:g}",
    )
    distinct = {json.dumps(rr.greedy_trajectory) for _, rr in runs}
    lines = [
        "## Experiment 2: the learned joint plan (paper Fig. 3)",
        "",
        f"![greedy plan]({fig.name})",
        "",
        f"Seed {spec.seed}: {_plan_text(world, r)}. "
        f"Across the {len(runs)} seeds there are {len(distinct)} distinct greedy joint plans.",
        "",
    ]
    return lines, [fig]


def target_counts(results: Results) -> list[int]:
    return sorted(int(k.split("-")[1]) for k in results.get("experiment3", {}))


def section_experiment3(
    out: Path, results: Results, greedy: Mapping[tuple[str, str, int], GreedyRow], n_seeds: int
) -> tuple[list[str], list[Path], Claim]:
    """Experiment 3: the table beside the paper's Table II, the figure (Fig. 7) and claim (c)."""
    if "experiment3" not in results:
        return [], [], Claim(CLAIM_C, "needs experiment3 with the same settings", "not evaluated")
    configs = results["experiment3"]
    counts = target_counts(results)
    per_target = {n: [r.greedy_total / n for _, r in _by_seed(configs[f"targets-{n}"])] for n in counts}
    ivs, claim = claim_c(per_target)
    lines = [
        "## Experiment 3 (paper Table II, Fig. 7)",
        "",
        "Greedy policy's total reward divided by the number of h + m targets; the layout of the "
        "targets is drawn with `layout_seed = seed`.",
        "",
        "| targets | ours: total / targets | ours: greedy total | h + m cleared | x cleared | paper |",
        "|---|---|---|---|---|---|",
    ]
    for n in counts:
        runs = _by_seed(configs[f"targets-{n}"])
        rows = [greedy[("experiment3", f"targets-{n}", s.seed)] for s, _ in runs]
        paper = PAPER_TABLE_II.get(n)
        lines.append(
            f"| {n} | {ivs[n]} | {mean_ci([r.greedy_total for _, r in runs])} "
            f"| {np.mean([row.single_targets_cleared for row in rows]):.2f} "
            f"| {np.mean([row.joint_targets_cleared for row in rows]):.2f} "
            f"| {'' if paper is None else f'{paper:g}'} |"
        )
    fig = out / "fig7_reward_per_target.png"
    plot_targets(fig, counts, [(ivs[n].mean, ivs[n].lo, ivs[n].hi) for n in counts], PAPER_TABLE_II, n_seeds)
    lines += ["", f"![reward per target]({fig.name})", ""]
    return lines, [fig], claim


def section_claims(claims: Sequence[Claim]) -> list[str]:
    return [
        "## The paper's claims, tested here",
        "",
        "Tests as defined in `baselines/paper/report.py` (K = episodes // 10; 95% t intervals over "
        "seeds, Welch's for differences).",
        "",
        "| claim | measured | verdict |",
        "|---|---|---|",
        *(f"| {c.claim} | {c.measured} | {c.verdict} |" for c in claims),
        "",
    ]


def paper_provenance(
    out: Path, n_runs: int, call: dict[str, Any], metas: Sequence[dict[str, Any]]
) -> list[str]:
    """Compute time, the calls that trained the runs, commits and versions."""
    return section_provenance(
        n_runs,
        sum(float(m.get("wall_time_s", 0.0)) for m in metas),
        [_call_text(c) for c in _calls(out, call)],
        metas,
        ["every run's scenario (TOML), hyper-parameters, seed, versions and commit: `runs/**.json`"],
    )


def settings_line(runs: Runs) -> str:
    spec0 = runs[0][0]
    seeds = sorted({s.seed for s, _ in runs})
    return (
        f"Settings: {len(seeds)} seeds ({seed_text(seeds)}), {spec0.episodes} training episodes per run, "
        f"hyper-parameters {json.dumps(spec0.config.to_dict())}."
    )


# ---------------------------------------------------------------- all outputs


def write_outputs(
    out: Path, results: Results, call: dict[str, Any], metas: Sequence[dict[str, Any]]
) -> list[Path]:
    """Write every output the finished runs allow; returns the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "csv").mkdir(exist_ok=True)
    title = ["# Reproduction report: HADQ (Gan et al., 2021) on hadq-env", ""]
    all_runs = [r for exp in results.values() for runs in exp.values() for r in runs]
    report = out / "report.md"
    if not all_runs:
        report.write_text("\n".join([*title, "No finished runs match these settings yet.", ""]))
        return [report]
    k_early, k_late = window_sizes(all_runs[0][0].episodes)
    n_seeds = len({s.seed for s, _ in all_runs})

    written: list[Path] = []
    greedy_rows: list[GreedyRow] = []
    for experiment, configs in sorted(results.items()):
        for key, runs in configs.items():
            written.append(write_totals_csv(out, experiment, key, runs))
            greedy_rows += [greedy_row(spec, r) for spec, r in _by_seed(runs)]
    written.append(write_greedy_csv(out, greedy_rows))
    greedy = {(row.experiment, row.config, row.seed): row for row in greedy_rows}

    curves_lines, figs = section_learning_curves(out, results, greedy, k_early, k_late)
    claims, greedy_diff = claims_a_b(results, k_early, k_late)
    plan_lines, plan_figs = section_plan(out, results)
    exp3_lines, exp3_figs, claim = section_experiment3(out, results, greedy, n_seeds)
    written += figs + plan_figs + exp3_figs
    lines = [
        *title,
        settings_line(all_runs),
        "",
        *section_claims([*claims, claim]),
        *curves_lines,
        *greedy_diff,
        *plan_lines,
        *exp3_lines,
        *paper_provenance(out, len(all_runs), call, metas),
    ]
    report.write_text("\n".join(lines))
    written.append(report)
    return written


def _calls(out: Path, call: dict[str, Any]) -> list[dict[str, Any]]:
    """The calls that trained runs in ``out`` (last five), then this call."""
    history = []
    try:
        for line in (out / "calls.jsonl").read_text().splitlines():
            entry = json.loads(line)
            if entry.get("trained") and entry != call:
                history.append(entry)
    except (OSError, json.JSONDecodeError):
        pass
    return [*history[-5:], call]


def _call_text(c: dict[str, Any]) -> str:
    return (
        f"call `{c.get('command', '')}` ({c.get('finished_utc', '?')}): trained {c.get('trained')} runs, "
        f"reused {c.get('reused')}, backend {c.get('backend')}, jobs {c.get('jobs')}, "
        f"{float(c.get('wall_time_s', 0.0)):.1f} s wall before writing outputs"
    )


def _plan_text(world: World, r: RunResult) -> str:
    parts = []
    for name, cells, events in zip(r.agents, r.greedy_trajectory, r.greedy_events, strict=True):
        what = []
        for k, e in enumerate(events):
            if e in (Event.CLEAR, Event.PARTIAL, Event.VISIT):
                row, col = cells[k + 1]
                kind = world.kinds[world.target_kind[world.target_at[row * world.cols + col]]]
                verb = {Event.CLEAR: "clears", Event.PARTIAL: "helps with", Event.VISIT: "visits"}[Event(e)]
                what.append(f"{verb} {kind} at ({row}, {col}) in step {k + 1}")
        end = "exits" if events and events[-1] == Event.EXIT else "does not exit"
        parts.append(f"{name} {', '.join(what) or 'visits no target'} and {end} after {len(events)} steps")
    return "; ".join(parts)
