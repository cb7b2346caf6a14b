"""Do independent tabular Q-learners learn targets that need an order or a time window?

Two example maps of ``hadq_env/maps/`` ask for cooperation the paper's model could not
express: ``collapsed_building.toml`` (rubble ``r`` that only M clears blocks the victims
``h`` that only H carries out: M must go first) and ``stretcher.toml`` (a stretcher ``s``
needs an H and an M within 3 steps of each other, beside each type's own victims). Each map
is learned with the paper's learners under both tabular states of :data:`STATES` (the cell
alone, or the cell and which targets are still present, which lets an agent tell "rubble
cleared" from "not yet"), and the learned greedy policy is played once on the map (the map
is fixed and the greedy policy deterministic). The report gives, per map and state, the
fraction of each kind removed, the rescue rate and success, with 95% intervals over seeds
(Wilson score intervals, inside [0, 1]);
the kinds that need the order or the window are :data:`ORDERED_KINDS`.

Outputs in ``--out/ordered/``: ``report.md``, ``ordered.csv`` (one row per run),
``fig_ordered.png``, ``scenarios/`` and ``runs/``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.studies import study
from baselines.tabular.outputs import fmt
from baselines.tabular.runs import QConfig
from baselines.tabular.stats import wilson_ci
from hadq_env.scenario import Scenario
from hadq_env.scenarios import MAPS_DIR

__all__ = ["MAPS", "ORDERED_KINDS", "STATES", "build_specs", "main"]

MAPS = ("collapsed_building", "stretcher")
STATES = ("position", "position_targets")
ORDERED_KINDS: dict[str, tuple[str, ...]] = {"collapsed_building": ("r", "h"), "stretcher": ("s",)}
"""per map: the kinds whose removal needs the order (rubble first, then the victims behind
it) or the window (both carriers within 3 steps)"""
FIGURE = "fig_ordered.png"
DEFAULT_SEEDS = 5
DEFAULT_EPISODES = 2000


def map_scenario(name: str) -> Scenario:
    return Scenario.from_toml(MAPS_DIR / f"{name}.toml")


def key_of(name: str, state: str) -> str:
    return f"{name}-{state}"


def build_specs(seeds: Sequence[int], episodes: int) -> list[study.StudySpec]:
    specs = []
    for name in MAPS:
        toml = map_scenario(name).to_toml()
        evaluations = (study.Evaluation("greedy", toml, 1),)
        for state in STATES:
            config = QConfig(obs_mode=state)
            specs += [
                study.StudySpec("ordered", key_of(name, state), toml, s, config, episodes, evaluations)
                for s in seeds
            ]
    return specs


def _kinds(name: str) -> list[str]:
    return sorted(map_scenario(name).target_kinds)


COLUMNS_HEAD = ("map", "state", "seed", *study.METRICS, "train_last_exits")


def plot_ordered(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    from baselines.paper.plots import interval_bars

    fig, axes = study.panels(len(MAPS), 5.0, 3.2)
    for ax, name in zip(axes, MAPS, strict=True):
        kinds = [*_kinds(name), "rescue_rate"]
        width = 0.8 / len(STATES)
        for j, state in enumerate(STATES):
            mine = [r for r in rows if r["map"] == name and r["state"] == state]
            if not mine:
                continue
            ivs = [wilson_ci([float(r.get(f"removed_{k}", r.get(k, 0.0))) for r in mine]) for k in kinds]
            xs = [i + (j - 0.5) * width for i in range(len(kinds))]
            interval_bars(ax, xs, ivs, width, state)
        ax.set_xticks(range(len(kinds)))
        ax.set_xticklabels([f"{k} removed" if k != "rescue_rate" else "all" for k in kinds], fontsize=8)
        ax.set_ylim(0, 1.05)
        ax.set_title(name, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    title = "Ordered and timed targets: greedy policy, fraction removed, 95% interval over seeds"
    return study.save_figure(fig, path, title)


def write_outputs(
    out: Path, found: study.Found, *, seeds: Sequence[int], episodes: int, call: dict[str, Any]
) -> list[Path]:
    tomls = {name: map_scenario(name).to_toml() for name in MAPS}
    title = "# Ordered and timed targets: do independent Q-learners learn the order?"
    return study.write_study(out / "ordered", tomls, title, _outputs(found, seeds, episodes), found, call)


def _outputs(found: study.Found, seeds: Sequence[int], episodes: int) -> study.Outputs | None:
    """The CSV rows (a run each), the figure and the report of the (map, state) pairs with
    every seed's run; None if there is none."""
    done = {
        (name, state)
        for name in MAPS
        for state in STATES
        if sum(1 for s, _, _ in found if s.key == key_of(name, state)) == len(seeds)
    }
    if not done:
        return None
    columns, rows = _rows(found, done)
    body = [
        study.settings_text(seeds, episodes, state=False)
        + "one greedy episode per run on the map it learned "
        "(fixed layout, deterministic policy); a *removed* column is the fraction of that kind's "
        f"targets the greedy episode removed. {study.INTERVALS}",
        "",
        *_tables(rows, done),
        f"![ordered]({FIGURE})",
        "",
        *_findings(rows, done),
    ]
    return study.Outputs(columns, rows, FIGURE, lambda path: plot_ordered(path, rows), body)


def _rows(found: study.Found, done: set[tuple[str, str]]) -> tuple[tuple[str, ...], list[dict[str, Any]]]:
    """The CSV's columns and one row per finished run: the greedy episode's metrics and the
    fraction of each kind of the map it removed."""
    all_kinds = sorted({k for name in MAPS for k in _kinds(name)})
    columns = (*COLUMNS_HEAD, *(f"removed_{k}" for k in all_kinds))
    rows = []
    for spec, result, _ in found:
        name, state = spec.key.rsplit("-", 1)
        if (name, state) not in done:
            continue
        greedy = result["evaluations"]["greedy"]
        row: dict[str, Any] = {"map": name, "state": state, "seed": spec.seed}
        row.update({m: greedy[m] for m in study.METRICS})
        row["train_last_exits"] = result["train_last_exits"]
        row.update({f"removed_{k}": greedy.get(f"removed_{k}", "") for k in all_kinds if k in _kinds(name)})
        rows.append(row)
    return columns, rows


def _tables(rows: Sequence[dict[str, Any]], done: set[tuple[str, str]]) -> list[str]:
    """One table per map: a row per state, the fraction of each kind removed and the episode's metrics."""
    lines = []
    for name in MAPS:
        kinds = _kinds(name)
        lines += [
            f"## {name}",
            "",
            "| state | "
            + " | ".join(f"{k} removed" for k in kinds)
            + " | rescue rate | success | makespan |",
            "|---|" + "---|" * (len(kinds) + 3),
        ]
        for state in STATES:
            if (name, state) not in done:
                continue
            mine = [r for r in rows if (r["map"], r["state"]) == (name, state)]
            cells = [fmt(wilson_ci([float(r[f"removed_{k}"]) for r in mine])) for k in kinds]
            cells += [
                fmt(study.interval(m, [r[m] for r in mine]), d)
                for m, d in (("rescue_rate", 2), ("success", 2), ("makespan", 1))
            ]
            lines.append(f"| {state} | {' | '.join(cells)} |")
        lines.append("")
    return lines


def _findings(rows: Sequence[dict[str, Any]], done: set[tuple[str, str]]) -> list[str]:
    lines = ["## What the numbers say", ""]
    for name, state in sorted(done):
        mine = [r for r in rows if (r["map"], r["state"]) == (name, state)]
        for kind in ORDERED_KINDS[name]:
            all_removed = sum(1 for r in mine if float(r[f"removed_{kind}"]) == 1.0)
            lines.append(
                f"- {name}, {state}: every `{kind}` removed in {all_removed} of {len(mine)} seeds' greedy "
                f"episodes (mean fraction {fmt(wilson_ci([float(r[f'removed_{kind}']) for r in mine]))})."
            )
    return lines


def main(argv: Sequence[str] | None = None, *, prog: str = "python -m baselines.ordered") -> int:
    return study.run_study(
        study.study_parser(prog, __doc__ or "", seeds=DEFAULT_SEEDS, episodes=DEFAULT_EPISODES),
        argv,
        folder="ordered",
        specs=lambda args: build_specs(args.seeds, args.episodes),
        write=lambda args, found, call: write_outputs(
            args.out, found, seeds=args.seeds, episodes=args.episodes, call=call
        ),
    )
