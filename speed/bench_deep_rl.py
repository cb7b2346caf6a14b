"""Deep-RL training speed on the paper's map: SB3 PPO through SuperSuit against batched PPO.

    python -m speed.bench_deep_rl                       # table and ratio
    python -m speed.bench_deep_rl --check               # exit 1 unless batched >= 20x SB3

Both learners train on scenario ``experiment2`` with ``flat`` observations, one after the
other in this process, each on one torch thread (as every run of ``baselines.benchmark``:
the learners fix it so that a run depends on its seed only). The unit is the
env-step: one step of one environment with all its agents. SB3 counts agent-steps (in
SuperSuit's vector env every agent is one sub-environment, and ``black_death_v3`` keeps
agents that have left in the batch until the episode ends), so its env-steps are its
agent-steps divided by the number of agents.

- **SB3 PPO** (``baselines.sb3_ppo``'s defaults: one shared MLP policy, 4 copies of the
  game, 128 steps per rollout, 10 epochs): the wall time of ``model.learn()`` alone, the
  model and the vector env built beforehand.
- **Batched PPO** (``baselines.deep_rl.ippo`` on ``RescueVectorEnv``): its own
  ``train_env_steps_per_s`` (training env-steps per second of wall time, evaluation
  excluded). Where that module is not in the checkout, it is reported as not available.

Needs the ``[sb3]`` extra. Speeds depend on the machine and its load: compare the ratio
within one run, never figures across runs.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

SCENARIO = "experiment2"
OBS_MODE = "flat"
REQUIRED_RATIO = 20.0


def _sb3_ppo_steps_per_s(agent_steps: int, seed: int) -> dict[str, Any]:
    """SB3 PPO's training speed: env-steps per second of ``model.learn()``."""
    import torch

    from baselines.deep_rl.sb3_ppo import Config, new_model
    from hadq_env import rescue_v0
    from hadq_env.integrations import sb3_vec_env

    torch.set_num_threads(1)
    config = Config(scenario=SCENARIO, obs_mode=OBS_MODE, timesteps=agent_steps, seed=seed)
    env = rescue_v0.parallel_env(SCENARIO, obs_mode=OBS_MODE)
    n_agents = len(env.possible_agents)
    venv = sb3_vec_env(env, n_copies=config.n_copies)
    model = new_model(config, venv)
    start, cpu_start = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=config.timesteps)
    seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu_start
    venv.close()
    done = int(model.num_timesteps)  # whole rollouts: at least the asked agent-steps
    return {
        "agent_steps": done,
        "env_steps": done / n_agents,
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,  # this process's CPU time: below ``seconds`` on a loaded machine
        "env_steps_per_s": done / n_agents / seconds,
        "config": {"n_copies": config.n_copies, "n_steps": config.n_steps, "n_epochs": config.n_epochs},
    }


def _batched_ppo_steps_per_s(env_steps: int, seed: int) -> dict[str, Any] | None:
    """The batched IPPO's ``train_env_steps_per_s`` on the same task, or None where
    ``baselines.deep_rl.ippo`` (or the task registry it trains on) is not in the checkout."""
    try:
        tasks = importlib.import_module("baselines.benchmark").TASKS
        ippo = importlib.import_module("baselines.deep_rl.ippo")
    except ModuleNotFoundError as err:
        if err.name in ("baselines.benchmark", "baselines.deep_rl.ippo"):
            return None
        raise
    result = ippo.train(tasks[SCENARIO], seed, env_steps)
    speed = result.train_env_steps_per_s
    return {
        "env_steps": result.train_env_steps,
        "seconds": result.train_seconds,
        "env_steps_per_s": speed,
    }


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sb3-agent-steps", type=int, default=20_480, help="SB3 budget in agent-steps")
    parser.add_argument(
        "--batched-env-steps", type=int, default=200_000, help="batched PPO budget in env-steps"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="also write the figures to this file")
    parser.add_argument(
        "--check", action="store_true", help=f"exit 1 unless the ratio is >= {REQUIRED_RATIO:g}"
    )
    args = parser.parse_args(argv)
    for name in ("sb3_agent_steps", "batched_env_steps"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    return args


def _row(name: str, result: dict[str, Any] | None) -> str:
    if result is None or result["env_steps_per_s"] is None:
        return f"| {name} | not available | | |"
    speed, steps, seconds = result["env_steps_per_s"], result["env_steps"], result["seconds"]
    return f"| {name} | {speed:,.0f} | {steps:,.0f} | {seconds:.1f} |"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    sb3 = _sb3_ppo_steps_per_s(args.sb3_agent_steps, args.seed)
    batched = _batched_ppo_steps_per_s(args.batched_env_steps, args.seed)
    ratio = None
    if batched is not None and batched["env_steps_per_s"] is not None:
        ratio = batched["env_steps_per_s"] / sb3["env_steps_per_s"]
    print(f"scenario {SCENARIO}, obs_mode {OBS_MODE}, one torch thread each, {os.cpu_count()} CPUs")
    print("| learner | env-steps/s | env-steps | seconds |")
    print("|---|---|---|---|")
    print(_row("SB3 PPO through SuperSuit (learn() alone)", sb3))
    print(_row("batched PPO on RescueVectorEnv (baselines.deep_rl.ippo)", batched))
    print(f"SB3 learn(): {sb3['cpu_seconds']:.1f} CPU-seconds in {sb3['seconds']:.1f} s of wall time")
    if ratio is None:
        print("ratio batched / SB3: not available (baselines.deep_rl.ippo is not in this checkout)")
    else:
        print(f"ratio batched / SB3: {ratio:.1f}x (required: {REQUIRED_RATIO:g}x)")
    if args.json is not None:
        record = {
            "scenario": SCENARIO,
            "obs_mode": OBS_MODE,
            "threads": 1,
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "sb3": sb3,
            "batched": batched,
            "ratio": ratio,
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    if args.check and (ratio is None or ratio < REQUIRED_RATIO):
        print(f"check failed: the ratio is {'not available' if ratio is None else f'{ratio:.1f}x'}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
