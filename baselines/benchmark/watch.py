"""Watch what was learned: per task, a GIF of the median run of the best deep learner, its
final sampled policy re-loaded from the run's saved weights (``seed<k>.pt``).

The best deep learner of a task is the one with the highest normalised rescue score (where
the task has one, else the highest return), both of the sampled policy; its median run is
the seed whose final sampled return is the median of its seeds (the lower one of the middle
two for an even count). The GIF plays that policy, sampled, on the task's evaluation scenario
reset with the run's first evaluation seed: the vector env the policy was evaluated on, with a
``ParallelEnv`` of the same seed stepped beside it for the frames.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.benchmark.algos import ALGOS
from baselines.benchmark.evaluation import EVAL_SEED_OFFSET, Policy
from baselines.benchmark.report import DEEP_ALGOS, final_scores
from baselines.benchmark.runner import Job, weights_path
from baselines.benchmark.tasks import Task, resolve_task

__all__ = ["record_policy", "watched_run", "write_gifs"]


def watched_run(
    rows: Sequence[dict[str, Any]], runs: Sequence[dict[str, Any]], task: str
) -> dict[str, Any] | None:
    """The run to watch on ``task`` (module docstring), or None without deep runs."""
    deep = [r for r in rows if r["task"] == task and r["algo"] in DEEP_ALGOS and r["sampled"]]
    if not deep:
        return None

    def key(row: dict[str, Any]) -> tuple[float, float]:
        norm = row["normalised_rescue"]["sampled"]
        return (-np.inf if norm is None else norm["iqm"], row["sampled"]["return"]["iqm"])

    best = max(deep, key=key)["algo"]
    members = [r for r in runs if r["task"]["name"] == task and r["algo"] == best]
    ranked = sorted(members, key=lambda r: (final_scores(r) or {"return": 0.0})["return"])
    return ranked[(len(ranked) - 1) // 2]


def record_policy(task: Task, policy: Policy, seed: int, path: Path, fps: float = 8.0) -> Path:
    """Play one episode of the vector-env ``policy`` on ``task``'s evaluation scenario seeded
    ``seed`` (its generator ``default_rng(seed)``) and write its frames to ``path``."""
    from hadq_env import rescue_v0
    from hadq_env.record import write_video

    venv = task.make_env(1, seed=seed, evaluation=True)
    obs, infos = venv.reset(seed=seed)
    mirror = rescue_v0.parallel_env(task.eval_scenario(), render_mode="rgb_array")
    mirror.reset(seed=seed)
    agents = list(mirror.possible_agents)
    frames = [mirror.render()]
    rng = np.random.default_rng(seed)
    while mirror.agents:
        actions = policy(obs, infos, rng)
        mirror.step({a: int(actions[0, agents.index(a)]) for a in mirror.agents})
        obs, _, _, _, infos = venv.step(actions)
        frames.append(mirror.render())
        if venv.episode_ended[0]:
            break
    venv.close()
    mirror.close()
    return write_video(frames, path, fps=fps)


def write_gifs(out: Path, rows: Sequence[dict[str, Any]], runs: Sequence[dict[str, Any]]) -> dict[str, Path]:
    """One GIF per task with deep runs, ``<out>/gifs/<task>.gif``; returns them by task."""
    from baselines.deep_rl.onpolicy import load_policies

    written = {}
    for task_name in dict.fromkeys(r["task"]["name"] for r in runs):
        run = watched_run(rows, runs, task_name)
        if run is None:
            continue
        source = run.get("source") or task_name
        job = Job(task_name, run["algo"], run["seed"], run["budget"], run.get("source"))
        weights = weights_path(out, job)
        if not weights.exists():
            continue
        task = resolve_task(source)
        module = importlib.import_module(ALGOS[run["algo"]].module)
        policies = load_policies(module, task, weights, module.Config(**run["config"]))
        path = out / "gifs" / f"{task_name}.gif"
        path.parent.mkdir(parents=True, exist_ok=True)
        written[task_name] = record_policy(task, policies["sampled"], run["seed"] + EVAL_SEED_OFFSET, path)
    return written
