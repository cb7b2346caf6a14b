"""The agent-scale study: N agents of K types, independent tabular Q-learners, per-episode
layouts, maps and targets growing with N.

The paper's introduction says "the influence of agent scale on the robustness of the model
was explored through multiple experiments by increasing the number of agents" and shows
none. Here every (N, K) of :data:`GRID` gets a map from :func:`scale_scenario`, a recipe
fixed in code (:data:`RECIPE`): the map's area grows with N, agent types are dealt round
robin, each agent brings its own target kind's victims and each pair of types a joint
victim kind that needs both, and every reset draws a new layout (random obstacles and
victims). The learners see only their own cell (``position``, the paper's state), so what
they can learn is a route and the cells where victims tend to be; the study measures how
that holds up as the team grows. Greedy evaluation plays layouts the training can never have
drawn (indices from 2**24 up).

Outputs in ``--out/scale/``: ``report.md`` (a table per metric with 95% intervals over
seeds: Wilson for rates, t otherwise), ``scale.csv`` (one row per run), ``fig_scale.png``,
``scenarios/N<n>-K<k>.toml`` and ``runs/``.
"""

from __future__ import annotations

import argparse
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines.studies import study
from baselines.tabular.outputs import fmt
from baselines.tabular.runs import QConfig
from hadq_env.scenario import Scenario, TargetKind

__all__ = ["GRID", "RECIPE", "Recipe", "build_specs", "main", "scale_scenario"]

TYPES = ("H", "M", "E", "D")
JOINT_LETTERS = "pqrstu"  # one joint kind per pair of types, in itertools.combinations order
FRESH_LAYOUTS = 2**24  # training draws layout indices below 2**24; evaluation plays these and above


@dataclass(frozen=True)
class Recipe:
    """How a map grows with the number of agents N (for K types)."""

    cells_per_agent: int = 12
    """map area per agent: rows = ceil(sqrt(cells_per_agent * N)), cols = rows + 2"""
    obstacle_density: float = 0.1
    """random_obstacles: fraction of the free cells that become obstacles, redrawn every episode"""
    targets_per_agent: int = 1
    """own-kind victims per agent (kind = its type in lower case, cleared by that type alone)"""
    agents_per_joint_target: int = 8
    """joint victims per pair of types: ceil(N / agents_per_joint_target), each needing both types"""
    steps_per_side: int = 4
    """max_cycles = steps_per_side * (rows + cols)"""


RECIPE = Recipe()
GRID: tuple[tuple[int, int], ...] = ((2, 2), (4, 2), (4, 4), (8, 2), (8, 4), (16, 2), (16, 4))
"""(N agents, K types) studied by default."""
FIGURE = "fig_scale.png"
DEFAULT_SEEDS = 5
DEFAULT_EPISODES = 1000
EVAL_EPISODES = 50


def scale_scenario(n_agents: int, n_types: int, recipe: Recipe = RECIPE, layout_seed: int = 0) -> Scenario:
    """The map of ``n_agents`` agents of ``n_types`` types by ``recipe``: agents stand in the
    first columns (column by column from the top-left), types dealt round robin, the exit in
    the bottom-right corner; victims and obstacles are drawn per episode."""
    if not 1 <= n_types <= len(TYPES):
        raise ValueError(f"scale_scenario: n_types must be in 1..{len(TYPES)}, got {n_types}")
    if n_agents < n_types:
        raise ValueError(f"scale_scenario: n_agents ({n_agents}) must be at least n_types ({n_types})")
    rows = math.ceil(math.sqrt(recipe.cells_per_agent * n_agents))
    cols = rows + 2
    grid = [["."] * cols for _ in range(rows)]
    for i in range(n_agents):
        col, row = divmod(i, rows)
        grid[row][col] = TYPES[i % n_types]
    grid[rows - 1][cols - 1] = "@"
    types = TYPES[:n_types]
    random_targets: dict[str, int] = {}
    for i in range(n_agents):
        kind = TYPES[i % n_types].lower()
        random_targets[kind] = random_targets.get(kind, 0) + recipe.targets_per_agent
    kinds: dict[str, TargetKind] = {}
    joint = math.ceil(n_agents / recipe.agents_per_joint_target)
    for letter, pair in zip(JOINT_LETTERS, itertools.combinations(types, 2), strict=False):
        kinds[letter] = TargetKind(pair, needs=2)
        random_targets[letter] = joint
    return Scenario.from_ascii(
        "\n".join("".join(r) for r in grid),
        target_kinds=kinds,
        random_targets=random_targets,
        layout_mode="per_episode",
        random_obstacles=recipe.obstacle_density,
        max_cycles=recipe.steps_per_side * (rows + cols),
        layout_seed=layout_seed,
        name=f"scale_N{n_agents}_K{n_types}",
    )


def key_of(n_agents: int, n_types: int) -> str:
    return f"N{n_agents}-K{n_types}"


def build_specs(
    grid: Sequence[tuple[int, int]], seeds: Sequence[int], episodes: int, eval_episodes: int = EVAL_EPISODES
) -> list[study.StudySpec]:
    specs = []
    for n, k in grid:
        toml = scale_scenario(n, k).to_toml()
        fresh = study.Evaluation("fresh", toml, eval_episodes, seed=0, first_layout=FRESH_LAYOUTS)
        specs += [
            study.StudySpec("scale", key_of(n, k), toml, s, QConfig(), episodes, (fresh,)) for s in seeds
        ]
    return specs


# ---------------------------------------------------------------- outputs

COLUMNS = ("N", "K", "seed", *study.METRICS, "train_env_steps_per_s", "train_last_total", "targets", "cells")


def _row(spec: study.StudySpec, n: int, k: int, result: dict[str, Any], scenario: Scenario) -> dict[str, Any]:
    fresh = result["evaluations"]["fresh"]
    rows = len(scenario.layout)
    return {
        "N": n,
        "K": k,
        "seed": spec.seed,
        **{m: fresh[m] for m in study.METRICS},
        "train_env_steps_per_s": result["train_steps_per_s"],
        "train_last_total": result["train_last_total"],
        "targets": sum(scenario.random_targets.values()),
        "cells": rows * len(scenario.layout[0]),
    }


def plot_scale(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    shown = (
        "rescue_rate",
        "success",
        "reward_per_agent",
        "collisions_per_agent_step",
        "train_env_steps_per_s",
    )
    fig, axes = study.panels(len(shown), 3.2, 3.0)
    for ax, metric in zip(axes, shown, strict=True):
        for k in sorted({r["K"] for r in rows}):
            ns = sorted({r["N"] for r in rows if r["K"] == k})
            ivs = [
                study.interval(metric, [r[metric] for r in rows if r["N"] == n and r["K"] == k]) for n in ns
            ]
            means = [iv.mean for iv in ivs]
            ax.errorbar(
                ns,
                means,
                yerr=[[iv.mean - iv.lo for iv in ivs], [iv.hi - iv.mean for iv in ivs]],
                marker="o",
                capsize=3,
                label=f"K={k} types",
            )
        ax.set_xscale("log", base=2)
        ax.set_xlabel("agents N")
        ax.set_title(metric.replace("_", " "), fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    return study.save_figure(
        fig, path, "Agent scale: greedy policy on fresh layouts, mean and 95% interval over seeds"
    )


def write_outputs(
    out: Path,
    found: study.Found,
    *,
    grid: Sequence[tuple[int, int]],
    seeds: Sequence[int],
    episodes: int,
    call: dict[str, Any],
) -> list[Path]:
    tomls = {key_of(n, k): scale_scenario(n, k).to_toml() for n, k in grid}
    title = "# Agent scale: N agents of K types, independent tabular Q-learners"
    return study.write_study(out / "scale", tomls, title, _outputs(found, grid, seeds, episodes), found, call)


def _outputs(
    found: study.Found, grid: Sequence[tuple[int, int]], seeds: Sequence[int], episodes: int
) -> study.Outputs | None:
    """The CSV rows (a run each), the figure and the report of the (N, K) with every seed's
    run; None if there is none."""
    nk = {key_of(n, k): (n, k) for n, k in grid}
    runs = [(spec, *nk[spec.key], result) for spec, result, _ in found]
    complete = [
        (n, k) for n, k in grid if sum(1 for _, fn, fk, _ in runs if (fn, fk) == (n, k)) == len(seeds)
    ]
    if not complete:
        return None
    scenarios = {(n, k): scale_scenario(n, k) for n, k in complete}
    rows = [_row(s, n, k, r, scenarios[(n, k)]) for s, n, k, r in runs if (n, k) in complete]
    rows.sort(key=lambda r: (r["K"], r["N"], r["seed"]))
    r = RECIPE
    body = [
        study.settings_text(seeds, episodes, state=True)
        + f"greedy evaluation on {found[0][0].evaluations[0].episodes} layouts never drawn in training "
        f"(indices {FRESH_LAYOUTS}..). Each seed's value is the mean over its evaluation episodes. "
        f"{study.INTERVALS}",
        "",
        f"Map recipe: rows = ceil(sqrt({r.cells_per_agent} N)), cols = rows + 2; agents in the first "
        f"columns, types dealt round robin; exit bottom-right; {r.targets_per_agent} own-kind victim per "
        f"agent, ceil(N / {r.agents_per_joint_target}) joint victims per pair of types (needs both); "
        f"random obstacles {r.obstacle_density}; max_cycles = {r.steps_per_side} (rows + cols); every "
        "reset draws new obstacles and victims.",
        "",
        *_table(rows, complete, scenarios),
        "",
        f"![scale]({FIGURE})",
        "",
        *_findings(rows),
    ]
    return study.Outputs(COLUMNS, rows, FIGURE, lambda path: plot_scale(path, rows), body)


def _table(
    rows: Sequence[dict[str, Any]],
    complete: Sequence[tuple[int, int]],
    scenarios: dict[tuple[int, int], Scenario],
) -> list[str]:
    """The results table: a row per (N, K), its map and each metric over seeds."""
    lines = [
        "## Results",
        "",
        "| N | K | map | targets | rescue rate | success | makespan | reward per agent "
        "| collisions per agent-step | training env-steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n, k in sorted(complete, key=lambda nk: (nk[1], nk[0])):
        mine = [x for x in rows if (x["N"], x["K"]) == (n, k)]
        scn = scenarios[(n, k)]

        def iv(metric: str, digits: int = 2, mine: list[dict[str, Any]] = mine) -> str:
            return fmt(study.interval(metric, [x[metric] for x in mine]), digits)

        lines.append(
            f"| {n} | {k} | {len(scn.layout)} x {len(scn.layout[0])} | {mine[0]['targets']} "
            f"| {iv('rescue_rate')} | {iv('success')} | {iv('makespan', 1)} | {iv('reward_per_agent', 1)} "
            f"| {iv('collisions_per_agent_step', 3)} | {iv('train_env_steps_per_s', 0)} |"
        )
    return lines


def _findings(rows: Sequence[dict[str, Any]]) -> list[str]:
    """What the table says, computed from it: the trend of rescue rate and collisions with N."""
    lines = ["## What the numbers say", ""]
    for k in sorted({r["K"] for r in rows}):
        ns = sorted({r["N"] for r in rows if r["K"] == k})
        if len(ns) < 2:
            continue
        first, last = ns[0], ns[-1]

        def at(n: int, metric: str, k: int = k) -> Any:
            return study.interval(metric, [r[metric] for r in rows if r["N"] == n and r["K"] == k])

        a, b = at(first, "rescue_rate"), at(last, "rescue_rate")
        trend = "falls" if b.hi < a.lo else "rises" if b.lo > a.hi else "does not change beyond the intervals"
        ca, cb = at(first, "collisions_per_agent_step"), at(last, "collisions_per_agent_step")
        lines.append(
            f"- K={k}: from N={first} to N={last} the rescue rate {trend} ({fmt(a)} to {fmt(b)}); "
            f"collisions per agent-step {fmt(ca, 3)} to {fmt(cb, 3)}; success {fmt(at(first, 'success'))} "
            f"to {fmt(at(last, 'success'))}."
        )
    return lines


# ---------------------------------------------------------------- command


def main(argv: Sequence[str] | None = None, *, prog: str = "python -m baselines.scale") -> int:
    parser = study.study_parser(prog, __doc__ or "", seeds=DEFAULT_SEEDS, episodes=DEFAULT_EPISODES)
    parser.add_argument(
        "--grid",
        default=",".join(f"{n}x{k}" for n, k in GRID),
        help="(N agents)x(K types) pairs, comma-separated",
    )
    study.add_eval_episodes(parser, EVAL_EPISODES, "greedy episodes per run")

    def grid(args: argparse.Namespace) -> list[tuple[int, int]]:
        return _parse_grid(parser, args.grid)

    return study.run_study(
        parser,
        argv,
        folder="scale",
        specs=lambda args: build_specs(grid(args), args.seeds, args.episodes, args.eval_episodes),
        write=lambda args, found, call: write_outputs(
            args.out, found, grid=grid(args), seeds=args.seeds, episodes=args.episodes, call=call
        ),
    )


def _parse_grid(parser: argparse.ArgumentParser, text: str) -> list[tuple[int, int]]:
    grid = []
    for part in text.split(","):
        try:
            n, k = (int(x) for x in part.strip().lower().split("x"))
        except ValueError:
            parser.error(f"--grid: expected pairs NxK like 8x4, got {part!r}")
        if not (1 <= k <= len(TYPES) and n >= k):
            parser.error(f"--grid: {part!r} needs 1 <= K <= {len(TYPES)} and N >= K")
        grid.append((n, k))
    return grid
