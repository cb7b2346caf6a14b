"""The benchmark's outputs, written from the saved runs of a call:

- ``episodes.jsonl``: every evaluation episode of every run, one JSON object a line (task,
  algo, seed, env_steps, episode, layout, return, rescue_rate, success, makespan);
- ``summary.json``: per (task, algorithm) and metric the interquartile mean over seeds of
  each run's final evaluation, with a 95% stratified bootstrap interval (``rliable``);
- ``curves/<task>.png``: learning curves, the IQM over seeds of the evaluation return;
- ``report.md``: the tables, with each learner compared to ``random``'s interval.

A learner's row says ``above random`` only when its return interval lies wholly above
random's, ``below random`` when wholly below, else ``not distinguishable from random``:
an algorithm that learns nothing on a task reads as such.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["METRICS", "final_scores", "summarise", "write_outputs"]

METRICS = ("return", "rescue_rate", "success_rate", "makespan")
BOOTSTRAP_REPS = 2000


def _episode_metric(record: dict[str, Any], metric: str) -> float:
    return float(record["success"] if metric == "success_rate" else record[metric])


def final_scores(run: dict[str, Any]) -> dict[str, float]:
    """A run's score per metric: the mean over the episodes of its last evaluation."""
    last = max(e["env_steps"] for e in run["evals"])
    episodes = [e for e in run["evals"] if e["env_steps"] == last]
    return {m: float(np.mean([_episode_metric(e, m) for e in episodes])) for m in METRICS}


def iqm_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """The IQM of ``values`` (one per seed) and its 95% stratified bootstrap interval."""
    from rliable import library, metrics

    scores = np.asarray(values, np.float64).reshape(-1, 1)  # (runs, tasks)
    # rliable 1.2's StratifiedBootstrap resamples with numpy's global generator
    # (np.random.choice) whatever random_state says: seed that for the call, then restore it,
    # so that the same runs always give the same interval.
    saved = np.random.get_state()  # noqa: NPY002 (the global generator is what rliable uses)
    np.random.seed(0)  # noqa: NPY002
    try:
        point, interval = library.get_interval_estimates(
            {"x": scores},
            lambda s: np.array([metrics.aggregate_iqm(s)]),
            reps=BOOTSTRAP_REPS,
            random_state=np.random.RandomState(0),
        )
    finally:
        np.random.set_state(saved)  # noqa: NPY002
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def summarise(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (task, algorithm): the IQM and interval of each metric, the seeds, the
    median training speed, and the verdict against ``random``."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for run in runs:
        groups[run["task"]["name"], run["algo"]].append(run)
    rows = []
    for (task, algo), members in groups.items():
        scores = [final_scores(r) for r in members]
        row: dict[str, Any] = {
            "task": task,
            "algo": algo,
            "seeds": sorted(r["seed"] for r in members),
            "budget": members[0]["budget"],
            "train_env_steps": int(np.median([r["train_env_steps"] for r in members])),
        }
        for m in METRICS:
            point, low, high = iqm_interval([s[m] for s in scores])
            row[m] = {"iqm": point, "low": low, "high": high}
        speeds = [r["train_env_steps_per_s"] for r in members if r["train_env_steps_per_s"]]
        row["train_env_steps_per_s"] = float(np.median(speeds)) if speeds else None
        rows.append(row)
    for row in rows:
        ref = next((r for r in rows if r["task"] == row["task"] and r["algo"] == "random"), None)
        row["vs_random"] = _verdict(row, ref)
    return rows


def _verdict(row: dict[str, Any], ref: dict[str, Any] | None) -> str:
    if row["algo"] == "random":
        return "reference"
    if ref is None:
        return "no random runs"
    mine, theirs = row["return"], ref["return"]
    if mine["low"] > theirs["high"]:
        return "above random"
    if mine["high"] < theirs["low"]:
        return "below random"
    return "not distinguishable from random"


def _fmt(cell: dict[str, float], digits: int) -> str:
    return f"{cell['iqm']:.{digits}f} [{cell['low']:.{digits}f}, {cell['high']:.{digits}f}]"


def _curves(task: str, runs: Sequence[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import metrics

    fig, ax = plt.subplots(figsize=(6, 4))
    by_algo: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for run in runs:
        by_algo[run["algo"]].append(run)
    x_max = max((e["env_steps"] for r in runs for e in r["evals"]), default=1)
    for algo, members in by_algo.items():
        points = sorted({e["env_steps"] for r in members for e in r["evals"]})
        iqm, low, high = [], [], []
        for step in points:
            per_seed = [
                np.mean([e["return"] for e in r["evals"] if e["env_steps"] == step])
                for r in members
                if any(e["env_steps"] == step for e in r["evals"])
            ]
            iqm.append(metrics.aggregate_iqm(np.asarray(per_seed).reshape(-1, 1)))
            low.append(np.percentile(per_seed, 25))
            high.append(np.percentile(per_seed, 75))
        if algo == "random":
            ax.axhline(iqm[0], color="grey", linestyle="--", label="random")
            continue
        (line,) = ax.plot(points, iqm, marker="o", markersize=3, label=algo)
        ax.fill_between(points, low, high, color=line.get_color(), alpha=0.2)
    ax.set_xlim(0, x_max)
    ax.set_xlabel("training env-steps")
    ax.set_ylabel("evaluation return (IQM over seeds)")
    ax.set_title(task)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_outputs(out: Path, runs: Sequence[dict[str, Any]], call: dict[str, Any]) -> dict[str, Path]:
    """Write every output of the module docstring for ``runs``; ``call`` describes the call
    (command, wall time) for the report's header. Returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {"episodes": out / "episodes.jsonl", "summary": out / "summary.json", "report": out / "report.md"}
    runs = sorted(runs, key=lambda r: (r["task"]["name"], r["algo"], r["seed"]))
    with paths["episodes"].open("w") as f:
        for run in runs:
            for e in run["evals"]:
                head = {"task": run["task"]["name"], "algo": run["algo"], "seed": run["seed"]}
                f.write(json.dumps({**head, **e}) + "\n")
    rows = summarise(runs)
    paths["summary"].write_text(json.dumps(rows, indent=1) + "\n")
    tasks = list(dict.fromkeys(r["task"]["name"] for r in runs))
    for task in tasks:
        paths[f"curve:{task}"] = out / "curves" / f"{task}.png"
        _curves(task, [r for r in runs if r["task"]["name"] == task], paths[f"curve:{task}"])

    commits = sorted({r["git_commit"] for r in runs})
    first = runs[0] if runs else {"versions": {}, "machine": {}}
    lines = [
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
        "Each cell: interquartile mean over seeds of each run's final greedy evaluation, with its 95% "
        "stratified bootstrap interval (rliable). Success: every target removed and every agent out. "
        "Makespan: episode length in steps. `vs random` compares the return intervals.",
        "",
    ]
    for task in tasks:
        lines += [
            f"## {task}",
            "",
            f"![learning curves](curves/{task}.png)",
            "",
            "| algo | seeds | env-steps | return | rescue rate | success rate | makespan | train env-steps/s "
            "| vs random |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for row in sorted((r for r in rows if r["task"] == task), key=lambda r: r["algo"]):
            speed = row["train_env_steps_per_s"]
            cells = [
                row["algo"],
                str(len(row["seeds"])),
                str(row["train_env_steps"]),
                _fmt(row["return"], 1),
                _fmt(row["rescue_rate"], 2),
                _fmt(row["success_rate"], 2),
                _fmt(row["makespan"], 1),
                "-" if speed is None else f"{speed:.0f}",
                row["vs_random"],
            ]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    paths["report"].write_text("\n".join(lines))
    return paths
