"""The benchmark's outputs, written from the saved runs of a call:

- ``episodes.jsonl``: every evaluation episode of every run, one JSON object a line (task,
  algo, seed, env_steps, policy, episode, layout, return, discounted_return, rescue_rate,
  success, makespan);
- ``summary.json``: per (task, algorithm) and policy (``sampled``, ``greedy``) and metric the
  interquartile mean over seeds of each run's final evaluation, with a 95% stratified
  bootstrap interval (``rliable``); the normalised rescue score; the verdicts against
  ``random``;
- ``goal.json``: the reference run's goal, checked (:func:`check_goal`);
- ``curves/<task>.png``: learning curves of the sampled policy, return and rescue rate, the
  IQM over seeds, beside the reference policies' levels;
- ``report.md``: the goal, an overview of normalised scores, and a table per task.

The **normalised rescue score** of a run is ``(x - random) / (planner - random)``, ``x`` its
rescue rate, ``random`` and ``planner`` the IQMs of those reference policies on the task: 0 is
random legal actions, 1 the scripted planner (above 1 is possible). It is not given (n/a)
where planner and random differ by less than ``MIN_NORMALISING_GAP`` in rescue rate.

A row says ``above random`` for a metric only when its interval lies wholly above random's,
``below`` when wholly below, else ``~`` (not distinguishable): an algorithm that learns
nothing on a task reads as such. The comparison is made on return, rescue rate and success
rate.
"""

from __future__ import annotations

import functools
import json
import warnings
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "DEEP_ALGOS",
    "GOAL",
    "METRICS",
    "REFERENCE_ALGOS",
    "check_goal",
    "final_scores",
    "summarise",
    "write_outputs",
]

METRICS = ("return", "discounted_return", "rescue_rate", "success_rate", "makespan", "collisions")
COMPARED = ("return", "rescue_rate", "success_rate")
"""The metrics every row is compared with random on."""
REFERENCE_ALGOS = ("random", "leave", "planner")
"""Policies that do not learn: the levels every learner is read against."""
DEEP_ALGOS = ("ippo", "ippo_per_type", "mappo", "happo")
MIN_NORMALISING_GAP = 0.05
BOOTSTRAP_REPS = 2000
GOAL = {"normalised_rescue": 0.5, "tasks_normalised": 7, "tasks_success": 3, "tasks_separating": 2}
"""The reference run's goal: the best deep learner at a normalised rescue score of at least
0.5 on at least 7 tasks, a success rate above 0 on at least 3, and at least 2 tasks on which
two deep learners' intervals (of return or rescue rate, sampled policy) do not overlap."""


def _episode_metric(record: dict[str, Any], metric: str) -> float:
    return float(record["success"] if metric == "success_rate" else record[metric])


def final_scores(run: dict[str, Any], policy: str = "sampled") -> dict[str, float] | None:
    """A run's score per metric: the mean over the episodes of its last evaluation of
    ``policy`` (None if the run has no evaluation of it)."""
    evals = [e for e in run["evals"] if e.get("policy", "sampled") == policy]
    if not evals:
        return None
    last = max(e["env_steps"] for e in evals)
    episodes = [e for e in evals if e["env_steps"] == last]
    known = [
        m for m in METRICS if all(m in e or m == "success_rate" for e in episodes)
    ]  # older runs lack some
    return {m: float(np.mean([_episode_metric(e, m) for e in episodes])) for m in known}


def iqm_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """The IQM of ``values`` (one per seed) and its 95% stratified bootstrap interval."""
    return _iqm_interval(tuple(float(v) for v in values))


@functools.cache
def _iqm_interval(values: tuple[float, ...]) -> tuple[float, float, float]:
    # Cached: the bootstrap is seeded, so equal values give equal intervals, and a report
    # asks for many equal ones (a success rate of 0 on every seed, a full rescue...).
    from rliable import library, metrics

    scores = np.asarray(values, np.float64).reshape(-1, 1)  # (runs, tasks)
    # rliable 1.2's StratifiedBootstrap resamples with numpy's global generator
    # (np.random.choice) whatever random_state says: seed that for the call, then restore it,
    # so that the same runs always give the same interval.
    # arch warns that the random_state rliable passes it is deprecated: not the user's concern.
    saved = np.random.get_state()  # noqa: NPY002 (the global generator is what rliable uses)
    np.random.seed(0)  # noqa: NPY002
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
            point, interval = library.get_interval_estimates(
                {"x": scores},
                lambda s: np.array([metrics.aggregate_iqm(s)]),
                reps=BOOTSTRAP_REPS,
                random_state=np.random.RandomState(0),
            )
    finally:
        np.random.set_state(saved)  # noqa: NPY002
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def _cells(scores: Sequence[dict[str, float]], metrics: Sequence[str]) -> dict[str, dict[str, float]]:
    cells = {}
    for m in metrics:
        if not all(m in s for s in scores):
            continue
        point, low, high = iqm_interval([s[m] for s in scores])
        cells[m] = {"iqm": point, "low": low, "high": high}
    return cells


def summarise(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (task, algorithm): per policy the IQM and interval of each metric and the
    normalised rescue score, the seeds, the median training speed, the verdicts against
    ``random`` (module docstring)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for run in runs:
        groups[run["task"]["name"], run["algo"]].append(run)
    rows = []
    for (task, algo), members in groups.items():
        row: dict[str, Any] = {
            "task": task,
            "algo": algo,
            "seeds": sorted(r["seed"] for r in members),
            "budget": members[0]["budget"],
            "train_env_steps": int(np.median([r["train_env_steps"] for r in members])),
        }
        for policy in ("sampled", "greedy"):
            scores = [s for r in members if (s := final_scores(r, policy)) is not None]
            metrics = METRICS if policy == "sampled" else (*COMPARED, "collisions")  # beside the headline
            row[policy] = _cells(scores, metrics) if len(scores) == len(members) else None
        speeds = [r["train_env_steps_per_s"] for r in members if r["train_env_steps_per_s"]]
        row["train_env_steps_per_s"] = float(np.median(speeds)) if speeds else None
        rows.append(row)
    for row in rows:
        ref = {r["algo"]: r for r in rows if r["task"] == row["task"] and r["algo"] in REFERENCE_ALGOS}
        members = groups[row["task"], row["algo"]]
        row["vs_random"] = _verdicts(row, ref.get("random"))
        row["normalised_rescue"] = {p: _normalised(row, members, ref, p) for p in ("sampled", "greedy")}
    return rows


def _normalised(
    row: dict[str, Any], members: Sequence[dict[str, Any]], ref: dict[str, dict[str, Any]], policy: str
) -> dict[str, float] | None:
    """The normalised rescue score of ``row``'s runs ``members`` (module docstring)."""
    if row[policy] is None or "random" not in ref or "planner" not in ref:
        return None
    low = ref["random"]["sampled"]["rescue_rate"]["iqm"]
    high = ref["planner"]["sampled"]["rescue_rate"]["iqm"]
    if high - low < MIN_NORMALISING_GAP:
        return None
    per_run = []
    for run in members:
        scores = final_scores(run, policy)
        assert scores is not None
        per_run.append((scores["rescue_rate"] - low) / (high - low))
    point, lo, hi = iqm_interval(per_run)
    return {"iqm": point, "low": lo, "high": hi}


def _verdicts(row: dict[str, Any], ref: dict[str, Any] | None) -> dict[str, str]:
    if row["algo"] == "random":
        return {m: "reference" for m in COMPARED}
    if ref is None:
        return {m: "no random runs" for m in COMPARED}
    out = {}
    for m in COMPARED:
        mine, theirs = row["sampled"][m], ref["sampled"][m]
        if mine["low"] > theirs["high"]:
            out[m] = "above"
        elif mine["high"] < theirs["low"]:
            out[m] = "below"
        else:
            out[m] = "~"
    return out


def _disjoint(a: dict[str, float], b: dict[str, float]) -> bool:
    return a["low"] > b["high"] or b["low"] > a["high"]


def check_goal(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The reference run's goal (``GOAL``) on ``rows`` of :func:`summarise`: per task the best
    deep learner by normalised rescue score (sampled policy), its score and success rate, and
    the pairs of deep learners whose return or rescue-rate intervals do not overlap."""
    tasks: dict[str, Any] = {}
    for task in dict.fromkeys(r["task"] for r in rows):
        deep = [r for r in rows if r["task"] == task and r["algo"] in DEEP_ALGOS and r["sampled"]]
        if not deep:
            continue
        scored = [r for r in deep if r["normalised_rescue"]["sampled"] is not None]
        best = max(scored, key=lambda r: r["normalised_rescue"]["sampled"]["iqm"], default=None)
        pairs = [
            [a["algo"], b["algo"], m]
            for i, a in enumerate(deep)
            for b in deep[i + 1 :]
            for m in ("return", "rescue_rate")
            if _disjoint(a["sampled"][m], b["sampled"][m])
        ]
        tasks[task] = {
            "best": best["algo"] if best else None,
            "normalised_rescue": best["normalised_rescue"]["sampled"]["iqm"] if best else None,
            "best_success_rate": max(r["sampled"]["success_rate"]["iqm"] for r in deep),
            "separating_pairs": pairs,
        }
    counts = {
        "tasks_normalised": sum(
            1 for t in tasks.values() if (t["normalised_rescue"] or -np.inf) >= GOAL["normalised_rescue"]
        ),
        "tasks_success": sum(1 for t in tasks.values() if t["best_success_rate"] > 0),
        "tasks_separating": sum(1 for t in tasks.values() if t["separating_pairs"]),
    }
    met = {k: counts[k] >= GOAL[k] for k in counts}
    return {"goal": GOAL, "tasks": tasks, "counts": counts, "met": met, "all_met": all(met.values())}


def _fmt(cell: dict[str, float] | None, digits: int) -> str:
    if cell is None:
        return "n/a"
    return f"{cell['iqm']:.{digits}f} [{cell['low']:.{digits}f}, {cell['high']:.{digits}f}]"


REFERENCE_STYLE = {"random": ("grey", "--"), "leave": ("tab:brown", ":"), "planner": ("black", "-.")}


def _curves(task: str, runs: Sequence[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import metrics

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    by_algo: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for run in runs:
        by_algo[run["algo"]].append(run)
    x_max = max((e["env_steps"] for r in runs for e in r["evals"]), default=1) or 1
    for ax, metric, label in zip(
        axes, ("return", "rescue_rate"), ("evaluation return", "rescue rate"), strict=True
    ):
        for algo, members in by_algo.items():
            evals = [[e for e in r["evals"] if e.get("policy", "sampled") == "sampled"] for r in members]
            points = sorted({e["env_steps"] for ev in evals for e in ev})
            iqm, low, high = [], [], []
            for step in points:
                per_seed = [np.mean([e[metric] for e in ev if e["env_steps"] == step]) for ev in evals]
                iqm.append(metrics.aggregate_iqm(np.asarray(per_seed).reshape(-1, 1)))
                low.append(np.percentile(per_seed, 25))
                high.append(np.percentile(per_seed, 75))
            if algo in REFERENCE_STYLE:
                color, style = REFERENCE_STYLE[algo]
                ax.axhline(iqm[0], color=color, linestyle=style, label=algo)
                continue
            (line,) = ax.plot(points, iqm, marker="o", markersize=3, label=algo)
            ax.fill_between(points, low, high, color=line.get_color(), alpha=0.2)
        ax.set_xlim(0, x_max)
        ax.set_xlabel("training env-steps")
        ax.set_ylabel(f"{label} (IQM over seeds, sampled policy)")
    axes[0].set_title(task)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _goal_lines(goal: dict[str, Any]) -> list[str]:
    g, c, met = goal["goal"], goal["counts"], goal["met"]
    mark = {True: "met", False: "missed"}
    lines = [
        "## Goal",
        "",
        f"- best deep learner at a normalised rescue score >= {g['normalised_rescue']} on "
        f"{c['tasks_normalised']} tasks (goal {g['tasks_normalised']}): {mark[met['tasks_normalised']]}",
        f"- a deep learner's success rate above 0 on {c['tasks_success']} tasks (goal "
        f"{g['tasks_success']}): {mark[met['tasks_success']]}",
        f"- tasks separating two deep learners (return or rescue-rate intervals disjoint): "
        f"{c['tasks_separating']} (goal {g['tasks_separating']}): {mark[met['tasks_separating']]}",
        "",
        "| task | best deep learner | normalised rescue | best success rate | separating pairs |",
        "| --- | --- | --- | --- | --- |",
    ]
    for task, t in goal["tasks"].items():
        score = "n/a" if t["normalised_rescue"] is None else f"{t['normalised_rescue']:.2f}"
        pairs = "; ".join(f"{a}/{b} ({m})" for a, b, m in t["separating_pairs"]) or "-"
        lines.append(f"| {task} | {t['best'] or '-'} | {score} | {t['best_success_rate']:.2f} | {pairs} |")
    return [*lines, ""]


def _overview_lines(rows: Sequence[dict[str, Any]], tasks: Sequence[str]) -> list[str]:
    algos = [a for a in dict.fromkeys(r["algo"] for r in rows) if a not in ("random", "planner")]
    lines = [
        "## Normalised rescue score (sampled policy; 0: random, 1: planner)",
        "",
        "| task | " + " | ".join(algos) + " |",
        "| --- |" + " --- |" * len(algos),
    ]
    by = {(r["task"], r["algo"]): r for r in rows}
    for task in tasks:
        cells = []
        for algo in algos:
            row = by.get((task, algo))
            cells.append("-" if row is None else _fmt(row["normalised_rescue"]["sampled"], 2))
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def write_outputs(
    out: Path, runs: Sequence[dict[str, Any]], call: dict[str, Any], *, gifs: bool = False
) -> dict[str, Path]:
    """Write every output of the module docstring for ``runs``; ``call`` describes the call
    (command, wall time) for the report's header. With ``gifs`` (needs torch and imageio),
    also ``gifs/<task>.gif`` of each task's watched run (:mod:`.watch`), shown in the report.
    Returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "episodes": out / "episodes.jsonl",
        "summary": out / "summary.json",
        "goal": out / "goal.json",
        "report": out / "report.md",
    }
    runs = sorted(runs, key=lambda r: (r["task"]["name"], r["algo"], r["seed"]))
    _write_episodes(paths["episodes"], runs)
    rows = summarise(runs)
    goal = check_goal(rows)
    paths["summary"].write_text(json.dumps(rows, indent=1) + "\n")
    paths["goal"].write_text(json.dumps(goal, indent=1) + "\n")
    tasks = list(dict.fromkeys(r["task"]["name"] for r in runs))
    watched: dict[str, Path] = {}
    if gifs:
        from baselines.benchmark.watch import write_gifs

        watched = write_gifs(out, rows, runs)
        paths.update({f"gif:{task}": path for task, path in watched.items()})
    for task in tasks:
        paths[f"curve:{task}"] = out / "curves" / f"{task}.png"
        _curves(task, [r for r in runs if r["task"]["name"] == task], paths[f"curve:{task}"])
    lines = [*_header_lines(runs, call), *_goal_lines(goal), *_overview_lines(rows, tasks)]
    for task in tasks:
        gif = watched[task].relative_to(out).as_posix() if task in watched else None
        lines += _task_lines(task, [r for r in rows if r["task"] == task], gif)
    paths["report"].write_text("\n".join(lines))
    return paths


def _write_episodes(path: Path, runs: Sequence[dict[str, Any]]) -> None:
    """One JSON line per evaluated episode, headed by its run's task, algorithm and seed."""
    with path.open("w") as f:
        for run in runs:
            for e in run["evals"]:
                head = {"task": run["task"]["name"], "algo": run["algo"], "seed": run["seed"]}
                f.write(json.dumps({**head, **e}) + "\n")


def _header_lines(runs: Sequence[dict[str, Any]], call: dict[str, Any]) -> list[str]:
    """The report's title, this call, where the runs come from, and how to read a cell."""
    commits = sorted({r["git_commit"] for r in runs})
    first = runs[0] if runs else {"versions": {}, "machine": {}}
    return [
        "# Benchmark report",
        "",
        f"Command: `{call.get('command', 'python -m baselines.benchmark')}`  ",
        f"Wall time of this call: {call.get('wall_time_s', 0.0):.0f} s "
        f"({call.get('trained', 0)} runs trained, {call.get('reused', 0)} reused); "
        f"the runs' own wall time summed: {sum(r['wall_time_s'] for r in runs):.0f} s  ",
        f"Commit(s): {', '.join(commits)}  ",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in first["versions"].items()) + "  ",
        "Machine: " + ", ".join(f"{k} {v}" for k, v in first["machine"].items()),
        "",
        "Each cell: interquartile mean over seeds of each run's final evaluation, with its 95% "
        "stratified bootstrap interval (rliable). Sampled: the policy as trained (actions drawn "
        "from it; tabular_q epsilon-greedy); greedy: its most probable action. Success: every "
        "target removed and every agent out. Normalised rescue: (x - random) / (planner - random). "
        "`vs random`: return / rescue / success intervals of the sampled policy against random's "
        "(above, below, ~ not distinguishable).",
        "",
    ]


def _task_lines(task: str, rows: Sequence[dict[str, Any]], gif: str | None) -> list[str]:
    """A task's section: its learning curves, the watched run's GIF (when written) and a row per
    algorithm."""
    lines = [f"## {task}", "", f"![learning curves](curves/{task}.png)", ""]
    if gif is not None:
        lines += [f"![the median run of the best deep learner]({gif})", ""]
    lines += [
        "| algo | seeds | env-steps | return | rescue rate | success rate | normalised rescue "
        "| greedy: return | rescue | success | makespan | collisions (sampled / greedy) "
        "| train env-steps/s | vs random |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in sorted(rows, key=lambda r: r["algo"]):
        lines.append("| " + " | ".join(_row_cells(row)) + " |")
    return [*lines, ""]


def _row_cells(row: dict[str, Any]) -> list[str]:
    """An algorithm's cells in its task's table: the sampled policy, then the greedy one."""
    speed = row["train_env_steps_per_s"]
    s, g = row["sampled"], row["greedy"]
    return [
        row["algo"],
        str(len(row["seeds"])),
        str(row["train_env_steps"]),
        _fmt(s["return"], 1),
        _fmt(s["rescue_rate"], 2),
        _fmt(s["success_rate"], 2),
        _fmt(row["normalised_rescue"]["sampled"], 2),
        "-" if g is None else _fmt(g["return"], 1),
        "-" if g is None else _fmt(g["rescue_rate"], 2),
        "-" if g is None else _fmt(g["success_rate"], 2),
        _fmt(s["makespan"], 1),
        " / ".join(
            "-" if cells is None or "collisions" not in cells else f"{cells['collisions']['iqm']:.1f}"
            for cells in (s, g)
        ),
        "-" if speed is None else f"{speed:.0f}",
        " / ".join(row["vs_random"][m] for m in COMPARED),
    ]
