"""PPO with one policy shared by every agent: SuperSuit + Stable-Baselines3.

    python -m baselines.sb3_ppo --scenario experiment2 --timesteps 200000 --out results/sb3_ppo

SuperSuit turns the ParallelEnv into an SB3 vector env in which every agent is one
sub-environment (``hadq_env.integrations.sb3_vec_env``): ``black_death_v3`` keeps an agent
that has left through the exit in the batch with zero observations and zero reward until
the episode ends, ``pettingzoo_env_to_vec_env_v1`` makes one sub-env per agent and
``concat_vec_envs_v1`` stacks copies of the game. All agents therefore train one shared
policy; the agent type is visible to it through the observation's ``self`` channel and the
positions only, so it suits maps where the types can play alike. (For one policy per type
see ``baselines.rllib_ppo``.)

Writes to ``--out``: ``model.zip`` (the trained SB3 model) and ``results.json`` (the mean
return of the learned greedy policy, re-loaded from ``model.zip``, against uniformly random
policies, plus the scenario, the config and the library versions).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from hadq_env import rescue_v0
from hadq_env.integrations import episode_returns, random_policy, sb3_vec_env, summarize


@dataclass
class Config:
    scenario: str = field(default="experiment2", metadata={"help": "preset name or path to a .toml"})
    obs_mode: str = field(default="flat", metadata={"help": "observation mode (flat or grid)"})
    max_cycles: int | None = field(default=None, metadata={"help": "override the scenario's horizon"})
    timesteps: int = field(default=200_000, metadata={"help": "agent steps to train for"})
    n_copies: int = field(default=4, metadata={"help": "copies of the game in the vector env"})
    n_steps: int = field(default=128, metadata={"help": "PPO rollout length per sub-env"})
    batch_size: int = field(default=256, metadata={"help": "PPO minibatch size"})
    n_epochs: int = field(default=10, metadata={"help": "PPO epochs per rollout"})
    learning_rate: float = field(default=3e-4, metadata={"help": "Adam step size"})
    gamma: float = field(default=0.99, metadata={"help": "discount"})
    ent_coef: float = field(default=0.01, metadata={"help": "entropy bonus"})
    seed: int = field(default=0, metadata={"help": "seed of the model and the evaluation"})
    eval_episodes: int = field(default=20, metadata={"help": "episodes per evaluated policy"})
    threads: int = field(default=1, metadata={"help": "torch CPU threads"})
    out: str = field(default="results/sb3_ppo", metadata={"help": "output directory"})


def make_env(config: Config) -> Any:
    overrides: dict[str, Any] = {} if config.max_cycles is None else {"max_cycles": config.max_cycles}
    return rescue_v0.parallel_env(config.scenario, obs_mode=config.obs_mode, **overrides)


def train(config: Config) -> Any:
    """Train PPO on the SuperSuit vector env and return the SB3 model."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(config.threads)
    venv = sb3_vec_env(make_env(config), n_copies=config.n_copies)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=config.n_steps,
        batch_size=config.batch_size,
        n_epochs=config.n_epochs,
        learning_rate=config.learning_rate,
        gamma=config.gamma,
        ent_coef=config.ent_coef,
        seed=config.seed,
        verbose=0,
    )
    model.learn(total_timesteps=config.timesteps)
    venv.close()
    return model


def evaluate(config: Config, model_path: Path) -> dict[str, Any]:
    """Mean returns of the saved policy (greedy) and of random policies, same episodes."""
    from stable_baselines3 import PPO

    model = PPO.load(model_path, device="cpu")
    env = make_env(config)

    def learned(agent: str, observation: Any, info: Any) -> int:
        action, _ = model.predict(np.asarray(observation), deterministic=True)
        return int(action)

    n, seed = config.eval_episodes, config.seed
    return {
        "learned": summarize(episode_returns(env, learned, n, seed)),
        "random": summarize(episode_returns(env, random_policy(env, seed), n, seed)),
        "random_legal": summarize(episode_returns(env, random_policy(env, seed, legal_only=True), n, seed)),
    }


def versions() -> dict[str, str]:
    names = ("hadq-env", "pettingzoo", "gymnasium", "numpy", "torch", "stable-baselines3", "supersuit")
    return {name: metadata.version(name) for name in names}


def run(config: Config) -> dict[str, Any]:
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    model = train(config)
    model.save(out / "model.zip")
    train_seconds = time.perf_counter() - start
    results = {
        "algorithm": "PPO, one shared policy (SuperSuit + Stable-Baselines3)",
        "evaluation": evaluate(config, out / "model.zip"),
        "train_seconds": round(train_seconds, 1),
        "config": dataclasses.asdict(config),
        "scenario_toml": make_env(config).scenario.to_toml(),
        "versions": versions(),
    }
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    ev = results["evaluation"]
    print(
        f"sb3_ppo: mean return learned {ev['learned']['mean_return']:.1f}, "
        f"random {ev['random']['mean_return']:.1f}, random legal {ev['random_legal']['mean_return']:.1f} "
        f"({config.eval_episodes} episodes; {train_seconds:.0f}s training) -> {out / 'results.json'}"
    )
    return results


def parse_args(argv: list[str] | None = None) -> Config:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in dataclasses.fields(Config):
        kind = {"int | None": int, "int": int, "float": float}.get(str(f.type), str)
        flag = f"--{f.name.replace('_', '-')}"
        parser.add_argument(flag, type=kind, default=f.default, help=f.metadata["help"])
    return Config(**vars(parser.parse_args(argv)))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    return run(parse_args(argv))


if __name__ == "__main__":
    main()
