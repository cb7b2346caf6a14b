"""HADQ in the open, dynamic world: trained on one layout or on a level set, judged on
layouts never seen and with world events.

The paper sets its task in an "open-dynamic environment" and trains and tests on one map.
Here the learners (H and M, the paper's tabular Q-learners with the paper's state
``position``) train on the level set of ``hadq_env/maps/level_set.toml`` (random walls and
victims on an open floor), under each of :data:`TRAININGS`: a single layout (layout 0, the
paper's setting) or a level set of ``num_layouts`` layouts. Each run is then played greedily
on :data:`EVALUATIONS`:

- ``seen``: the layouts it trained on (layout 0, or layouts drawn from its level set);
- ``held-out``: layouts from index 100000 up, which no training draws;
- ``held-out + events``: the same layouts while the world changes (:data:`EVENTS`: debris
  falls, victims appear, a second H joins late and acts on H_0's table).

The generalisation gap of a metric is ``seen - held-out`` per seed, with its 95% t interval (rates get
Wilson intervals, which stay inside [0, 1]).
Outputs in ``--out/dynamic/``: ``report.md``, ``dynamic.csv`` (one row per run and
evaluation), ``fig_dynamic.png``, ``scenarios/`` and ``runs/``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.studies import study
from baselines.tabular.outputs import fmt
from baselines.tabular.runs import QConfig
from baselines.tabular.stats import mean_ci
from hadq_env.scenario import Scenario, WorldEvent
from hadq_env.scenarios import MAPS_DIR

__all__ = ["EVALUATIONS", "EVENTS", "TRAININGS", "base_scenario", "build_specs", "main"]

HELD_OUT = 100_000
TRAININGS: dict[str, int] = {"one layout": 1, "level set 20": 20, "level set 200": 200}
"""training condition -> num_layouts (layouts start_layout=0 .. num_layouts-1)"""
EVALUATIONS = ("seen", "held-out", "held-out + events")
EVENTS: tuple[WorldEvent, ...] = (
    WorldEvent("debris", rate=0.05, count=4, until=60),
    WorldEvent("spawn", target="h", rate=0.03, count=2),
    WorldEvent("spawn", target="m", at=30),
    WorldEvent("join", agent_type="H", at=20),
)
"""The world events of ``held-out + events``."""
FIGURE = "fig_dynamic.png"
DEFAULT_SEEDS = 10
DEFAULT_EPISODES = 3000
EVAL_EPISODES = 100


def base_scenario() -> Scenario:
    return Scenario.from_toml(MAPS_DIR / "level_set.toml")


def scenarios_of(num_layouts: int) -> dict[str, Scenario]:
    """The training scenario of a condition and its three evaluation scenarios."""
    base = base_scenario()
    train = base.replace(num_layouts=num_layouts, start_layout=0)
    held = base.replace(num_layouts=1_000, start_layout=HELD_OUT)
    return {"train": train, "seen": train, "held-out": held, "held-out + events": held.replace(events=EVENTS)}


def key_of(condition: str) -> str:
    return condition.replace(" ", "-")


def build_specs(
    seeds: Sequence[int],
    episodes: int,
    eval_episodes: int = EVAL_EPISODES,
    trainings: dict[str, int] = TRAININGS,
) -> list[study.StudySpec]:
    specs = []
    for condition, n in trainings.items():
        scn = scenarios_of(n)
        evaluations = (
            study.Evaluation("seen", scn["seen"].to_toml(), eval_episodes, seed=0, first_layout=None),
            study.Evaluation(
                "held-out", scn["held-out"].to_toml(), eval_episodes, seed=0, first_layout=HELD_OUT
            ),
            study.Evaluation(
                "held-out + events",
                scn["held-out + events"].to_toml(),
                eval_episodes,
                seed=0,
                first_layout=HELD_OUT,
            ),
        )
        specs += [
            study.StudySpec(
                "dynamic", key_of(condition), scn["train"].to_toml(), s, QConfig(), episodes, evaluations
            )
            for s in seeds
        ]
    return specs


# ---------------------------------------------------------------- outputs

COLUMNS = ("training", "num_layouts", "seed", "evaluation", *study.METRICS, "train_env_steps_per_s")


def plot_dynamic(path: Path, rows: Sequence[dict[str, Any]], conditions: Sequence[str]) -> Path:
    from baselines.paper.plots import interval_bars

    shown = ("rescue_rate", "success", "reward_per_agent")
    fig, axes = study.panels(len(shown), 4.2, 3.2)
    width = 0.8 / len(EVALUATIONS)
    for ax, metric in zip(axes, shown, strict=True):
        for j, ev in enumerate(EVALUATIONS):
            ivs = [
                study.interval(
                    metric, [r[metric] for r in rows if r["training"] == c and r["evaluation"] == ev]
                )
                for c in conditions
            ]
            xs = [i + (j - 1) * width for i in range(len(conditions))]
            interval_bars(ax, xs, ivs, width, ev)
        ax.set_xticks(range(len(conditions)))
        ax.set_xticklabels(conditions, fontsize=8)
        ax.set_title(metric.replace("_", " "), fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    return study.save_figure(
        fig, path, "Open, dynamic world: greedy policy, mean and 95% interval over seeds"
    )


def write_outputs(
    out: Path,
    found: study.Found,
    *,
    trainings: dict[str, int],
    seeds: Sequence[int],
    episodes: int,
    call: dict[str, Any],
) -> list[Path]:
    tomls = {f"train_{key_of(c)}": scenarios_of(n)["train"].to_toml() for c, n in trainings.items()}
    for name in ("held-out", "held-out + events"):
        tomls[f"eval_{key_of(name.replace(' + ', '+'))}"] = scenarios_of(1)[name].to_toml()
    title = "# The open, dynamic world: one layout versus a level set, judged on unseen layouts"
    return study.write_study(
        out / "dynamic", tomls, title, _outputs(found, trainings, seeds, episodes), found, call
    )


def _outputs(
    found: study.Found, trainings: dict[str, int], seeds: Sequence[int], episodes: int
) -> study.Outputs | None:
    """The CSV rows (a run and evaluation each), the figure and the report of the conditions
    with every seed's run; None if there is none."""
    condition_of = {key_of(c): c for c in trainings}
    runs = [(spec, condition_of[spec.key], result) for spec, result, _ in found]
    conditions = [c for c in trainings if sum(1 for _, fc, _ in runs if fc == c) == len(seeds)]
    if not conditions:
        return None
    rows = [
        {
            "training": condition,
            "num_layouts": trainings[condition],
            "seed": spec.seed,
            "evaluation": ev,
            **{m: result["evaluations"][ev][m] for m in study.METRICS},
            "train_env_steps_per_s": result["train_steps_per_s"],
        }
        for spec, condition, result in runs
        if condition in conditions
        for ev in EVALUATIONS
    ]
    n_eval = found[0][0].evaluations[0].episodes
    body = [
        study.settings_text(seeds, episodes, state=True)
        + "map `level_set.toml` (H and M, 2 h, 2 m and 1 joint x victims and 15% random walls per "
        f"layout). Each run is played greedily for {n_eval} episodes per evaluation: *seen* (its "
        f"training layouts), *held-out* (layouts {HELD_OUT}.. never drawn in training), *held-out + "
        "events* (the same layouts with debris (up to 4, rate 0.05 until step 60), 2 random h victims "
        "(rate 0.03), an m victim at step 30 and a second H joining at step 20, acting on H_0's table). "
        + study.INTERVALS,
        "",
        *_tables(rows, conditions),
        f"![dynamic]({FIGURE})",
        "",
        *_findings(rows, conditions),
    ]
    return study.Outputs(COLUMNS, rows, FIGURE, lambda path: plot_dynamic(path, rows, conditions), body)


def _tables(rows: Sequence[dict[str, Any]], conditions: Sequence[str]) -> list[str]:
    """One table per metric: a row per training condition, a column per evaluation, and the
    gap between the seen and the held-out layouts."""
    lines = []
    for metric, digits in (("rescue_rate", 2), ("success", 2), ("reward_per_agent", 1), ("makespan", 1)):
        lines += [
            f"## {metric.replace('_', ' ').capitalize()}",
            "",
            "| training | " + " | ".join(EVALUATIONS) + " | gap: seen - held-out |",
            "|---|" + "---|" * (len(EVALUATIONS) + 1),
        ]
        for c in conditions:
            by_ev = {
                ev: [
                    r[metric]
                    for r in sorted(rows, key=lambda r: r["seed"])
                    if r["training"] == c and r["evaluation"] == ev
                ]
                for ev in EVALUATIONS
            }
            gap = mean_ci([a - b for a, b in zip(by_ev["seen"], by_ev["held-out"], strict=True)])
            cells = [fmt(study.interval(metric, by_ev[ev]), digits) for ev in EVALUATIONS]
            lines.append(f"| {c} | {' | '.join(cells)} | {fmt(gap, digits)} |")
        lines.append("")
    return lines


def _findings(rows: Sequence[dict[str, Any]], conditions: Sequence[str]) -> list[str]:
    lines = ["## What the numbers say", ""]

    def values(c: str, ev: str) -> list[float]:
        return [
            r["rescue_rate"]
            for r in sorted(rows, key=lambda r: r["seed"])
            if r["training"] == c and r["evaluation"] == ev
        ]

    for c in conditions:
        gap = mean_ci([a - b for a, b in zip(values(c, "seen"), values(c, "held-out"), strict=True)])
        verdict = "a gap" if gap.lo > 0 else "held-out higher" if gap.hi < 0 else "no gap shown"
        events = mean_ci(
            [a - b for a, b in zip(values(c, "held-out + events"), values(c, "held-out"), strict=True)]
        )
        lines.append(
            f"- {c}: rescue rate seen - held-out {fmt(gap)} ({verdict}); events - no events on held-out "
            f"layouts {fmt(events)}."
        )
    return lines


# ---------------------------------------------------------------- command


def main(argv: Sequence[str] | None = None, *, prog: str = "python -m baselines.dynamic") -> int:
    parser = study.study_parser(prog, __doc__ or "", seeds=DEFAULT_SEEDS, episodes=DEFAULT_EPISODES)
    study.add_eval_episodes(parser, EVAL_EPISODES, "greedy episodes per evaluation")
    return study.run_study(
        parser,
        argv,
        folder="dynamic",
        specs=lambda args: build_specs(args.seeds, args.episodes, args.eval_episodes),
        write=lambda args, found, call: write_outputs(
            args.out, found, trainings=TRAININGS, seeds=args.seeds, episodes=args.episodes, call=call
        ),
    )
