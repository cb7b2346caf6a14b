"""PPO with one policy per agent type: Ray RLlib, new API stack (RLModule, EnvRunner, Learner).

    python -m baselines.rllib_ppo --scenario experiment2 --iterations 50 --out results/rllib_ppo

The heterogeneous case the environment exists for: every agent type (``H``, ``M``, ...) gets
its own RLModule, and an agent is mapped to the module of its type through the id prefix
(``hadq_env.integrations.policy_mapping_fn``: ``"H_0"`` -> ``"H"``). Agents that leave
through the exit early simply stop stepping; RLlib's multi-agent episodes handle that.
The env is built by ``hadq_env.integrations.rllib_env`` (RLlib's ``ParallelPettingZooEnv``
around ``rescue_v0.parallel_env``, whose keywords are the ``env_config``); the modules are
RLlib's default MLPs over the ``flat`` observation.

Writes to ``--out``: ``checkpoint/`` (the algorithm, ``Algorithm.from_checkpoint`` restores
it) and ``results.json`` (the mean return of the learned greedy policies, re-loaded from the
checkpoint, against uniformly random policies, plus the scenario, the config and versions).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.cli import parse_dataclass
from baselines.deep_rl.env import env_kwargs, make_env
from baselines.deep_rl.training_report import against_random, write_results
from hadq_env.extras import command_requires
from hadq_env.integrations import (
    agent_groups,
    agent_type,
    policy_mapping_fn,
    rllib_env,
)


@dataclass
class Config:
    scenario: str = "experiment2"
    """preset name or path to a .toml"""
    max_cycles: int | None = None
    """override the scenario's horizon"""
    iterations: int = 50
    """RLlib training iterations"""
    batch_size: int = 2000
    """env steps per iteration (per learner)"""
    minibatch_size: int = 250
    """PPO minibatch size"""
    num_epochs: int = 5
    """PPO epochs per iteration"""
    learning_rate: float = 3e-4
    """Adam step size"""
    gamma: float = 0.99
    """discount"""
    entropy_coeff: float = 0.01
    """entropy bonus"""
    env_runners: int = 0
    """remote EnvRunners (0: sample in the driver)"""
    num_cpus: int = 2
    """CPUs of the local Ray instance"""
    seed: int = 0
    """seed of RLlib and the evaluation"""
    eval_episodes: int = 20
    """episodes per evaluated policy"""
    out: str = "results/rllib_ppo"
    """output directory"""


def parse_args(argv: list[str] | None = None) -> Config:
    return parse_dataclass(Config, argv, description=__doc__.splitlines()[0])


def build_algorithm(config: Config) -> Any:
    """The PPO algorithm with one RLModule per agent type."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    register_env("hadq_rescue", rllib_env)
    types = sorted(agent_groups(make_env(config)))
    ppo = (
        PPOConfig()
        .environment("hadq_rescue", env_config=env_kwargs(config))
        .multi_agent(policies=set(types), policy_mapping_fn=policy_mapping_fn)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={t: RLModuleSpec() for t in types}))
        .env_runners(num_env_runners=config.env_runners)
        .training(
            train_batch_size_per_learner=config.batch_size,
            minibatch_size=config.minibatch_size,
            num_epochs=config.num_epochs,
            lr=config.learning_rate,
            gamma=config.gamma,
            entropy_coeff=config.entropy_coeff,
        )
        .debugging(seed=config.seed)
    )
    return ppo.build_algo()


def train(config: Config, checkpoint: Path) -> list[float]:
    """Train, save the checkpoint, and return the mean episode return of each iteration."""
    import ray

    ray.init(num_cpus=config.num_cpus, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    algo = build_algorithm(config)
    curve = []
    for _ in range(config.iterations):
        result = algo.train()
        curve.append(float(result["env_runners"].get("episode_return_mean", float("nan"))))
    algo.save_to_path(str(checkpoint.resolve()))
    algo.stop()
    return curve


def evaluate(config: Config, checkpoint: Path) -> dict[str, Any]:
    """Mean returns of the saved modules (greedy) and of random policies, same episodes."""
    import torch
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModule

    modules = MultiRLModule.from_checkpoint(checkpoint.resolve() / "learner_group" / "learner" / "rl_module")
    env = make_env(config)

    def learned(agent: str, observation: Any, info: Any) -> int:
        batch = {"obs": torch.as_tensor(np.asarray(observation)[None])}
        with torch.no_grad():
            logits = modules[agent_type(agent)].forward_inference(batch)["action_dist_inputs"]
        return int(torch.argmax(logits[0]))

    return against_random(env, learned, config.eval_episodes, config.seed)


def run(config: Config) -> dict[str, Any]:
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    curve = train(config, out / "checkpoint")
    train_seconds = time.perf_counter() - start
    return write_results(
        "rllib_ppo",
        config,
        out,
        algorithm="PPO, one RLModule per agent type (Ray RLlib, new API stack)",
        evaluation=evaluate(config, out / "checkpoint"),
        extra={"training_episode_return_mean": curve},
        train_seconds=train_seconds,
        scenario=make_env(config).scenario,
        libraries=("ray",),
    )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    config = parse_args(argv)  # --help works without the libraries
    command_requires("python -m baselines.rllib_ppo", "rllib", "ray.rllib", "torch")
    return run(config)


if __name__ == "__main__":
    main()
