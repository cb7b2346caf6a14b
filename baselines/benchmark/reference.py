"""The reference policies ``leave`` and ``planner`` (:mod:`baselines.benchmark.planner`) as
benchmark algorithms: no training, one evaluation.

Both plan from the full state of the world, which the vector env's observations do not
give. So the policy keeps, per evaluation environment ``e``, a mirror: a
``rescue_v0.parallel_env`` of the task's evaluation scenario reset with ``seed + e`` (the
episode the vector env's environment ``e`` plays, step for step). Every call it plans on
each mirror's core state, steps the mirror with those actions and hands them to the vector
env; it checks that the mirror's agents stand where the vector env says they do, and raises
:class:`MirrorDiverged` if not. It learns the number of environments from its first call
and plays the evaluation again from the start once every mirror's episode has ended.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from baselines.benchmark.evaluation import EVAL_SEED_OFFSET, LearnerResult, RunTracker, TaskLike
from baselines.benchmark.planner import leave_plan, plan
from hadq_env import rescue_v0
from hadq_env.core import State, World

__all__ = ["MirrorDiverged", "MirrorPolicy", "leave_policy", "planner_policy", "train_leave", "train_planner"]

Planner = Callable[[World, State], list[int]]


class MirrorDiverged(RuntimeError):
    """The vector env's episode is not the one the policy's mirror plays."""


class MirrorPolicy:
    """A :data:`~baselines.benchmark.evaluation.Policy` that plays ``planner`` on mirrors
    of the vector env's episodes (module docstring); ``seed``: the vector env's seed."""

    def __init__(self, task: Any, seed: int, planner: Planner) -> None:
        self.task = task
        self.seed = seed
        self.planner = planner
        self._mirrors: list[Any] = []

    def _reset(self, n: int) -> None:
        scenario = self.task.eval_scenario()
        self._mirrors = []
        for e in range(n):
            env = rescue_v0.parallel_env(scenario, obs_mode="position")
            env.reset(seed=self.seed + e)
            self._mirrors.append(env)

    def _over(self, env: Any) -> bool:
        return bool(env.core_state.over) or not env.agents

    def __call__(self, obs: np.ndarray, infos: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
        n = obs.shape[0]
        if len(self._mirrors) != n or all(self._over(env) for env in self._mirrors):
            self._reset(n)
        mask = infos["action_mask"]
        actions = np.asarray(mask.argmax(axis=-1), np.int64)  # a legal action for everyone
        for e, env in enumerate(self._mirrors):
            if self._over(env):
                continue
            state = env.core_state
            self._check(e, env.world, state, infos)
            chosen = self.planner(env.world, state)
            live = [i for i in range(len(chosen)) if state.active[i]]
            for i in live:
                actions[e, i] = chosen[i]
            env.step({env.possible_agents[i]: chosen[i] for i in live})
        return actions

    def _check(self, e: int, world: World, state: State, infos: dict[str, np.ndarray]) -> None:
        active = infos["active"][e]
        position = infos["position"][e]
        for i, on in enumerate(state.on_grid):
            cell = divmod(state.pos[i], world.cols)
            seen = (int(position[i, 0]), int(position[i, 1]))
            if bool(active[i]) != on or (on and seen != cell):
                mine = f"on the grid at {cell}" if on else "off the grid"
                theirs = f"at {seen}" if active[i] else "off the grid"
                raise MirrorDiverged(
                    f"environment {e} at step {state.t}: the policy's mirror (reset with seed "
                    f"{self.seed + e}) has agent {i} {mine}, the vector env {theirs}: evaluate the "
                    "policy on the episodes it was made for (evaluate(task, policy, seed=...) with its seed)"
                )


def leave_policy(task: Any, seed: int) -> MirrorPolicy:
    """``leave`` for the evaluation episodes of ``task`` seeded ``seed``."""
    return MirrorPolicy(task, seed, leave_plan)


def planner_policy(task: Any, seed: int) -> MirrorPolicy:
    """``planner`` for the evaluation episodes of ``task`` seeded ``seed``."""
    return MirrorPolicy(task, seed, plan)


def _train(
    factory: Callable[[Any, int], MirrorPolicy],
    task: TaskLike,
    seed: int,
    on_steps: Callable[[int], None] | None,
) -> LearnerResult:
    tracker = RunTracker(task, seed, 0, on_steps)
    policies = {"sampled": factory(task, seed + EVAL_SEED_OFFSET)}
    tracker.start(policies)
    return tracker.finish(policies, config={})


def train_leave(
    task: TaskLike, seed: int, budget: int, config: Any = None, on_steps: Callable[[int], None] | None = None
) -> LearnerResult:
    """No training: one evaluation of ``leave`` (every agent walks out)."""
    return _train(leave_policy, task, seed, on_steps)


def train_planner(
    task: TaskLike, seed: int, budget: int, config: Any = None, on_steps: Callable[[int], None] | None = None
) -> LearnerResult:
    """No training: one evaluation of ``planner`` (the heuristic upper reference)."""
    return _train(planner_policy, task, seed, on_steps)
