"""How long the full default benchmark run takes: every (task, algorithm) of
``python -m baselines.benchmark`` trained briefly here, its costs extrapolated to the
default budgets, 5 seeds and ``--jobs 2``.

    python -m speed.bench_budgets  # table + speed/results/...json
    python -m speed.bench_budgets --steps 16384 --tasks corridor,experiment2

Each (task, algorithm) trains once for ``--steps`` env-steps (seed 0) with its default
configuration, in this process. Two costs are measured in CPU seconds of this process
(``time.process_time``, so that other load on the machine slows the wall clock but not the
estimate): the training per env-step (the run's CPU time in the share its wall clock spent
training, ``train_seconds``), and one evaluation (the rest, over the run's evaluations). A
default run of the task then costs ``budget`` training env-steps plus its evaluations (at 0,
every ``eval_every`` env-steps and at the end); the estimate adds every (task, algorithm)
with 5 seeds and divides by 2 workers. It leaves out the workers' start-up (a few seconds
each, once) and the report (seconds).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

from baselines.benchmark import ALGOS, TASKS

ROOT = Path(__file__).resolve().parent.parent
SEEDS = 5
WORKERS = 2


def measure(task_name: str, algo_name: str, steps: int) -> dict[str, Any]:
    task, algo = TASKS[task_name], ALGOS[algo_name]
    budget = steps if algo.trains else 0
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result = algo.train(task, 0, budget)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    n_evals = len({e["env_steps"] for e in result.evals})
    share = result.train_seconds / wall if wall > 0 else 0.0
    train_cpu = cpu * share
    eval_cpu = (cpu - train_cpu) / n_evals
    default_budget = task.budget if algo.trains else 0
    default_evals = len(range(0, default_budget, task.eval_every)) + 1 if algo.trains else 1
    per_step = train_cpu / result.train_env_steps if result.train_env_steps else 0.0
    return {
        "task": task_name,
        "algo": algo_name,
        "steps": result.train_env_steps,
        "train_cpu_s_per_1k_steps": 1000 * per_step,
        "eval_cpu_s": eval_cpu,
        "train_env_steps_per_s_wall": result.train_env_steps_per_s,
        "default_run_cpu_s": default_budget * per_step + default_evals * eval_cpu,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=8192, help="training env-steps per (task, algo)")
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument("--algos", default=",".join(ALGOS))
    default_out = ROOT / "speed" / "results" / "bench_budgets.json"
    parser.add_argument("--out", type=Path, default=default_out)
    args = parser.parse_args()
    rows = []
    print(f"{'task':20} {'algo':14} {'cpu s/1k steps':>15} {'cpu s/eval':>11} {'default run cpu s':>18}")
    for t in args.tasks.split(","):
        for a in args.algos.split(","):
            if not ALGOS[a].applies(TASKS[t]):
                continue
            row = measure(t, a, args.steps)
            rows.append(row)
            print(
                f"{t:20} {a:14} {row['train_cpu_s_per_1k_steps']:15.3f} {row['eval_cpu_s']:11.2f} "
                f"{row['default_run_cpu_s']:18.1f}",
                flush=True,
            )
    total = SEEDS * sum(r["default_run_cpu_s"] for r in rows)
    estimate = total / WORKERS
    print(f"full default run: {total:.0f} CPU s; with --jobs {WORKERS}: about {estimate / 60:.0f} min")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "steps": args.steps,
        "rows": rows,
        "total_cpu_s": total,
        "estimate_wall_s_jobs2": estimate,
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "load_average": os.getloadavg(),
    }
    args.out.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
