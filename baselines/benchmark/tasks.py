"""The benchmark's task suite, fixed in code: what each task trains on, for how long, and how
it is evaluated.

A task is a scenario plus keyword overrides, a training budget in env-steps and an
evaluation protocol: every ``eval_every`` training env-steps (and once before training and
once at the end) the greedy policy plays ``eval_episodes`` episodes on the evaluation
scenario. For a level set (``layout_mode = "per_episode"`` with ``num_layouts``) the agents
train on the set's own layouts and are evaluated only on held-out layouts from
``start_layout = 10_000`` on, so nothing is tuned on evaluation layouts.

To add a task (a new map), add one :class:`Task` to ``TASKS``; the command line, the reports
and the tests pick it up from there. To benchmark a map of your own without editing code,
pass its ``.toml`` path (or a shipped map's name) where a task name goes:
:func:`resolve_task` makes a task of it with ``USER_BUDGET`` and ``USER_EVAL_EVERY``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hadq_env.scenario import Scenario
from hadq_env.scenarios import MAPS_DIR, resolve
from hadq_env.vector import RescueVectorEnv

__all__ = [
    "EVAL_START_LAYOUT",
    "MISSION",
    "TASKS",
    "USER_BUDGET",
    "USER_EVAL_EVERY",
    "Task",
    "resolve_task",
    "team8",
]

EVAL_START_LAYOUT = 10_000
"""Held-out layouts of a level set start here (training uses the set's own layouts)."""
USER_BUDGET = 100_000
"""The training budget of a task made from a scenario (``--steps`` overrides it)."""
USER_EVAL_EVERY = 20_000
"""Its evaluation interval (32 episodes each, as every task)."""

TEAM8_MAP = """\
HHMM........
DDSS........
............
............
............
............
............
............
............
............
............
...........@
"""


def team8() -> Scenario:
    """Eight agents of four types (two each of ``H``, ``M``, ``D``, ``S``) on a 12 x 12 floor;
    every episode plays one of 200 layouts (random walls, two victims of each type's own kind
    and one joint target ``x`` that two agents must visit), so a policy has to generalise."""
    return Scenario.from_ascii(
        TEAM8_MAP,
        name="team8",
        layout_mode="per_episode",
        num_layouts=200,
        random_obstacles=0.12,
        random_targets={"h": 2, "m": 2, "d": 2, "s": 2, "x": 1},
        target_kinds={"x": {"clear_by": ("H", "M", "D", "S"), "needs": 2}},
        max_cycles=150,
    )


@dataclass(frozen=True)
class Task:
    """One benchmark task (see the module docstring)."""

    name: str
    scenario: str | Path | Callable[[], Scenario]
    """a preset name, a ``.toml`` path, or a function that builds the Scenario"""
    budget: int
    """training env-steps of the default run (one env-step: one step of one environment)"""
    eval_every: int
    """training env-steps between two evaluations"""
    eval_episodes: int = 32
    """greedy episodes per evaluation"""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Scenario field overrides, as ``rescue_v0.parallel_env(..., **overrides)`` takes them"""
    tabular: bool = True
    """whether the paper's tabular Q-learners (state: the agent's cell) apply: not where the
    layout changes from episode to episode"""
    view_radius: int | None = None
    """the deep learners' observation: the whole grid (None) or the egocentric window of
    this radius around each agent (``RescueVectorEnv(..., view_radius=r)``)"""

    def train_scenario(self) -> Scenario:
        source = self.scenario() if callable(self.scenario) else self.scenario
        return resolve(source, dict(self.overrides))

    @property
    def level_set(self) -> bool:
        scn = self.train_scenario()
        return scn.layout_mode == "per_episode" and scn.num_layouts is not None

    def eval_scenario(self) -> Scenario:
        """The training scenario, or for a level set the same set from layout 10 000 on."""
        scn = self.train_scenario()
        if scn.layout_mode == "per_episode" and scn.num_layouts is not None:
            return scn.replace(start_layout=EVAL_START_LAYOUT)
        return scn

    def make_env(self, num_envs: int, *, seed: int, evaluation: bool = False, obs_mode: str = "grid") -> Any:
        """A :class:`~hadq_env.vector.RescueVectorEnv` of this task (``evaluation``: on the
        evaluation scenario), reset with ``seed`` by its first caller."""
        scn = self.eval_scenario() if evaluation else self.train_scenario()
        radius = self.view_radius if obs_mode in ("grid", "flat") else None
        return RescueVectorEnv(scn, num_envs, obs_mode=obs_mode, seed=seed, view_radius=radius)

    def describe(self) -> dict[str, Any]:
        """What a saved run records about its task."""
        scn = self.train_scenario()
        source = self.scenario
        return {
            "name": self.name,
            "scenario": source.__name__ if callable(source) else str(Path(source).name),
            "overrides": dict(self.overrides),
            "budget": self.budget,
            "eval_every": self.eval_every,
            "eval_episodes": self.eval_episodes,
            "eval_start_layout": EVAL_START_LAYOUT if self.level_set else None,
            "view_radius": self.view_radius,
            "max_cycles": scn.max_cycles,
            "agents": list(scn.agent_ids),
        }


def _map(name: str) -> Path:
    return MAPS_DIR / f"{name}.toml"


MISSION: dict[str, Any] = {"exit_requires_clear": True}
"""The mission's rule on every task but the paper's experiment: the exit opens once no target
is present (rescue everyone, then leave). With the exit always open, walking out early pays
more than any detour to a victim at the maps' rewards (docs/benchmark.md, "Rewards")."""

# Budgets: where the learning curves of the default learners flatten, within the time the
# full default run may take (docs/benchmark.md, "Budgets"). Per-episode layouts observe an
# egocentric window of radius 4 (the observation ablation of docs/benchmark.md).
TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task("experiment2", "experiment2", budget=150_000, eval_every=30_000),
        *(
            Task(
                name,
                source,
                budget=budget,
                eval_every=budget // 5,
                tabular=view is None,
                overrides=MISSION,
                view_radius=view,
            )
            for name, source, budget, view in (
                ("corridor", _map("corridor"), 50_000, None),
                ("large_three_types", _map("large_three_types"), 150_000, None),
                ("level_set", _map("level_set"), 150_000, 4),
                ("aftershock", _map("aftershock"), 100_000, None),
                ("collapsed_building", _map("collapsed_building"), 120_000, None),
                ("stretcher", _map("stretcher"), 80_000, None),
                ("team8", team8, 50_000, 4),
                ("flood", _map("flood"), 80_000, None),
                # The ladder: small maps that each isolate one skill (docs/reference_policies.md).
                ("detour", _map("detour"), 50_000, None),
                ("joint", _map("joint"), 80_000, None),
                ("rubble", _map("rubble"), 120_000, None),
                ("scout", _map("scout"), 100_000, None),
            )
        ),
    )
}


def resolve_task(source: str) -> Task:
    """The task ``source`` names: a registry name always means the registry's task; anything
    else is a scenario as every env front takes it (a preset, a shipped map's name with or
    without ``.toml``, or a ``.toml`` path), made a task named by the scenario's ``name``
    (else the file's stem) with ``USER_BUDGET`` and ``USER_EVAL_EVERY``. A scenario whose
    name is a registry name is an error: the name would mean two tasks."""
    if source in TASKS:
        return TASKS[source]
    try:
        scenario = resolve(source, {})
    except (ValueError, OSError) as err:
        raise ValueError(
            f"task {source!r} is neither a registered task ({', '.join(TASKS)}) nor a scenario: {err}"
        ) from None
    name = scenario.name if scenario.name != Scenario.name else Path(source).stem  # not the default
    if name in TASKS:
        raise ValueError(
            f"task {source!r}: its scenario is named {name!r}, a registered task's name; give the "
            f"scenario another name (its 'name' field) or use the registered task {name!r}"
        )
    per_episode = scenario.layout_mode == "per_episode"
    return Task(name, source, budget=USER_BUDGET, eval_every=USER_EVAL_EVERY, tabular=not per_episode)
