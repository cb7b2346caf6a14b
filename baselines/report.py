"""CSV files, figures and ``report.md`` from finished runs, with the paper's claims tested.

The three claims and their tests (K = episodes // 10, at least 1; 95% intervals are
Student t intervals over seeds, Welch's for differences, see :mod:`baselines.stats`):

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
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.backends import RunResult, RunSpec
from baselines.plots import plot_learning_curves, plot_plan, plot_targets
from baselines.stats import Interval, diff_ci, mean_ci
from hadq_env.core import Event, World

__all__ = ["PAPER_TABLE_II", "write_outputs"]

PAPER_TABLE_II = {2: 14.0, 3: 17.0, 4: 19.0, 5: 18.0, 6: 20.0, 7: 16.0, 8: 15.0}
LABELS = {"experiment1": "Award1 (exp. 1, homogeneous)", "experiment2": "Award2 (exp. 2, heterogeneous)"}
SHORT = {"experiment1": "Award1", "experiment2": "Award2"}

Results = dict[str, dict[str, list[tuple[RunSpec, RunResult]]]]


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


def _write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)


def _verdict(iv: Interval) -> str:
    if iv.lo > 0:
        return "**holds**"
    if iv.hi < 0:
        return "**opposite** (significant in the other direction)"
    return "**not shown** (the interval contains 0)"


def write_outputs(
    out: Path, results: Results, call: dict[str, Any], metas: Sequence[dict[str, Any]]
) -> list[Path]:
    """Write every output the finished runs allow; returns the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "csv").mkdir(exist_ok=True)
    written: list[Path] = []
    lines: list[str] = ["# Reproduction report: HADQ (Gan et al., 2021) on hadq-env", ""]
    any_runs = [r for exp in results.values() for runs in exp.values() for r in runs]
    if not any_runs:
        lines += ["No finished runs match these settings yet.", ""]
        (out / "report.md").write_text("\n".join(lines))
        return [out / "report.md"]
    spec0 = any_runs[0][0]
    seeds = sorted({s.seed for s, _ in any_runs})
    episodes = spec0.episodes
    k_early, k_late = window_sizes(episodes)
    lines += [
        f"Settings: {len(seeds)} seeds ({_seed_text(seeds)}), {episodes} training episodes per run, "
        f"hyper-parameters {json.dumps(spec0.config.to_dict())}.",
        "",
    ]

    # ---- CSV: per-episode totals, one file per experiment/configuration; greedy evaluations.
    greedy_rows = []
    for experiment, configs in sorted(results.items()):
        for key, runs in configs.items():
            path = out / "csv" / f"{experiment}_{key}_totals.csv"
            runs = sorted(runs, key=lambda sr: sr[0].seed)
            header = ["episode", *(f"seed_{s.seed}" for s, _ in runs)]
            rows = [[e + 1, *(repr(r.totals[e]) for _, r in runs)] for e in range(episodes)]
            _write_csv(path, header, rows)
            written.append(path)
            for spec, r in runs:
                world = World.from_scenario(spec.scenario())
                cleared = targets_cleared(world, r)
                n_hm = sum(1 for k in world.target_kind if world.needs[k] == 1)
                greedy_rows.append(
                    [
                        experiment,
                        key,
                        spec.seed,
                        n_hm,
                        repr(r.greedy_total),
                        repr(r.greedy_total / n_hm) if n_hm else "",
                        r.greedy_length,
                        sum(v for k, v in cleared.items() if world.needs[world.kinds.index(k)] == 1),
                        sum(v for k, v in cleared.items() if world.needs[world.kinds.index(k)] > 1),
                        sum(1 for ev in r.greedy_events if ev and ev[-1] == Event.EXIT),
                    ]
                )
    path = out / "csv" / "greedy.csv"
    _write_csv(
        path,
        [
            "experiment",
            "config",
            "seed",
            "n_single_targets",
            "greedy_total",
            "greedy_total_per_target",
            "greedy_length",
            "single_targets_cleared",
            "joint_targets_cleared",
            "agents_exited",
        ],
        greedy_rows,
    )
    written.append(path)
    greedy_by = {(row[0], row[1], row[2]): row for row in greedy_rows}

    # ---- Experiments 1 and 2.
    lines += ["## Experiments 1 and 2 (paper Fig. 6)", ""]
    pair = [e for e in ("experiment1", "experiment2") if e in results]
    curves = {
        e: np.array([r.totals for _, r in sorted(next(iter(results[e].values())), key=_seed)]) for e in pair
    }
    if pair:
        fig = out / "fig6_learning_curves.png"
        plot_learning_curves(fig, [(LABELS[e], SHORT[e], curves[e]) for e in pair], k_early, k_late)
        written.append(fig)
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
            c = curves[e]
            lengths = np.array([r.lengths for _, r in sorted(next(iter(results[e].values())), key=_seed)])
            greedy = [r.greedy_total for _, r in next(iter(results[e].values()))]
            keys = [(sp.key, sp.seed) for sp, _ in next(iter(results[e].values()))]
            lines.append(
                f"| {LABELS[e]} | {mean_ci(c[:, :k_early].sum(1))} | {mean_ci(c[:, -k_late:].mean(1))} "
                f"| {mean_ci(greedy)} | {np.mean([greedy_by[(e, k, s)][7] for k, s in keys]):.2f} "
                f"| {np.mean([greedy_by[(e, k, s)][8] for k, s in keys]):.2f} "
                f"| {mean_ci(lengths[:, -k_late:].mean(1))} |"
            )
        lines += ["", "Values: mean [95% CI] over seeds.", ""]
    claims: list[tuple[str, str, str]] = []
    if len(pair) == 2:
        c1, c2 = curves["experiment1"], curves["experiment2"]
        a = diff_ci(c1[:, :k_early].sum(1), c2[:, :k_early].sum(1))
        b = diff_ci(c2[:, -k_late:].mean(1), c1[:, -k_late:].mean(1))
        claims.append(
            (
                "(a) homogeneous accumulates faster early",
                f"Award1 - Award2, accumulated over the first {k_early} episodes: {a}",
                _verdict(a),
            )
        )
        claims.append(
            (
                "(b) heterogeneous ends higher",
                f"Award2 - Award1, mean per-episode total over the last {k_late} episodes: {b}",
                _verdict(b),
            )
        )
        g1 = [r.greedy_total for _, r in next(iter(results["experiment1"].values()))]
        g2 = [r.greedy_total for _, r in next(iter(results["experiment2"].values()))]
        lines += [
            f"Greedy policy after training, Award2 - Award1: {diff_ci(g2, g1)} (not one of the tests).",
            "",
        ]
    else:
        missing = [e for e in ("experiment1", "experiment2") if e not in results]
        for claim in ("(a) homogeneous accumulates faster early", "(b) heterogeneous ends higher"):
            claims.append((claim, f"needs {', '.join(missing)} with the same settings", "not evaluated"))

    # ---- Experiment 2's plan (Fig. 3).
    if "experiment2" in results:
        runs = sorted(results["experiment2"]["heterogeneous"], key=_seed)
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
        written.append(fig)
        distinct = {json.dumps(rr.greedy_trajectory) for _, rr in runs}
        lines += [
            "## Experiment 2: the learned joint plan (paper Fig. 3)",
            "",
            f"![greedy plan]({fig.name})",
            "",
            f"Seed {spec.seed}: {_plan_text(world, r)}. "
            f"Across the {len(runs)} seeds there are {len(distinct)} distinct greedy joint plans.",
            "",
        ]

    # ---- Experiment 3.
    if "experiment3" in results:
        configs = results["experiment3"]
        counts = sorted(int(k.split("-")[1]) for k in configs)
        ivs = {}
        lines += [
            "## Experiment 3 (paper Table II, Fig. 7)",
            "",
            "Greedy policy's total reward divided by the number of h + m targets; the layout of the "
            "targets is drawn with `layout_seed = seed`.",
            "",
            "| targets | ours: total / targets | ours: greedy total | h + m cleared | x cleared | paper |",
            "|---|---|---|---|---|---|",
        ]
        for n in counts:
            runs = configs[f"targets-{n}"]
            per = [r.greedy_total / n for _, r in runs]
            ivs[n] = mean_ci(per)
            rows = [greedy_by[("experiment3", f"targets-{n}", s.seed)] for s, _ in runs]
            paper = PAPER_TABLE_II.get(n)
            lines.append(
                f"| {n} | {ivs[n]} | {mean_ci([r.greedy_total for _, r in runs])} "
                f"| {np.mean([row[7] for row in rows]):.2f} | {np.mean([row[8] for row in rows]):.2f} "
                f"| {'' if paper is None else f'{paper:g}'} |"
            )
        fig = out / "fig7_reward_per_target.png"
        plot_targets(
            fig, counts, [(ivs[n].mean, ivs[n].lo, ivs[n].hi) for n in counts], PAPER_TABLE_II, len(seeds)
        )
        written.append(fig)
        lines += ["", f"![reward per target]({fig.name})", ""]
        peak = max(counts, key=lambda n: ivs[n].mean)
        tied = [n for n in counts if ivs[n].hi >= ivs[peak].lo]
        measured = f"peak (argmax of the mean) at {peak} targets: {ivs[peak]}; tied with the peak: {tied}"
        if 6 in counts:
            claims.append(
                ("(c) a peak near 6 targets", measured, "**holds**" if 6 in tied else "**does not hold**")
            )
        else:
            claims.append(("(c) a peak near 6 targets", measured + "; 6 was not run", "not evaluated"))
    else:
        claims.append(
            ("(c) a peak near 6 targets", "needs experiment3 with the same settings", "not evaluated")
        )

    claim_lines = [
        "## The paper's claims, tested here",
        "",
        "Tests as defined in `baselines/report.py` (K = episodes // 10; 95% t intervals over seeds, "
        "Welch's for differences).",
        "",
        "| claim | measured | verdict |",
        "|---|---|---|",
        *(f"| {c} | {m} | {v} |" for c, m, v in claims),
        "",
    ]
    head = 4
    lines[head:head] = claim_lines

    commits = sorted({str(m.get("git_commit", "unknown")) for m in metas})
    versions = sorted({json.dumps(m.get("versions", {}), sort_keys=True) for m in metas})
    total_wall = sum(float(m.get("wall_time_s", 0.0)) for m in metas)
    lines += [
        "## Provenance",
        "",
        f"- runs: {len(any_runs)}, their own compute time summed: {total_wall:.1f} s",
        *(f"- {_call_text(c)}" for c in _calls(out, call)),
        f"- git commit(s) of the runs: {', '.join(commits)}",
        *(f"- versions: {v}" for v in versions),
        "- every run's scenario (TOML), hyper-parameters, seed, versions and commit: `runs/**.json`",
        "",
    ]
    report = out / "report.md"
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


def _seed(sr: tuple[RunSpec, RunResult]) -> int:
    return sr[0].seed


def _seed_text(seeds: Sequence[int]) -> str:
    if list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}..{seeds[-1]}"
    return ", ".join(map(str, seeds))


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
