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

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.cli import parse_dataclass
from baselines.deep_rl.env import make_env
from baselines.deep_rl.training_report import against_random, write_results
from hadq_env.extras import command_requires
from hadq_env.integrations import sb3_vec_env


@dataclass
class Config:
    scenario: str = "experiment2"
    """preset name or path to a .toml"""
    obs_mode: str = "flat"
    """observation mode (flat or grid)"""
    max_cycles: int | None = None
    """override the scenario's horizon"""
    timesteps: int = 200_000
    """agent steps to train for"""
    n_copies: int = 4
    """copies of the game in the vector env"""
    n_steps: int = 128
    """PPO rollout length per sub-env"""
    batch_size: int = 256
    """PPO minibatch size"""
    n_epochs: int = 10
    """PPO epochs per rollout"""
    learning_rate: float = 3e-4
    """Adam step size"""
    gamma: float = 0.99
    """discount"""
    ent_coef: float = 0.01
    """entropy bonus"""
    seed: int = 0
    """seed of the model and the evaluation"""
    eval_episodes: int = 20
    """episodes per evaluated policy"""
    threads: int = 1
    """torch CPU threads"""
    out: str = "results/sb3_ppo"
    """output directory"""


def parse_args(argv: list[str] | None = None) -> Config:
    return parse_dataclass(Config, argv, description=__doc__.splitlines()[0])


def new_model(config: Config, venv: Any) -> Any:
    """An untrained SB3 PPO with the configuration's hyperparameters, on ``venv``."""
    from stable_baselines3 import PPO

    return PPO(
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


def train(config: Config) -> Any:
    """Train PPO on the SuperSuit vector env and return the SB3 model."""
    import torch

    torch.set_num_threads(config.threads)
    venv = sb3_vec_env(make_env(config), n_copies=config.n_copies)
    model = new_model(config, venv)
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

    return against_random(env, learned, config.eval_episodes, config.seed)


def run(config: Config) -> dict[str, Any]:
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    model = train(config)
    model.save(out / "model.zip")
    train_seconds = time.perf_counter() - start
    return write_results(
        "sb3_ppo",
        config,
        out,
        algorithm="PPO, one shared policy (SuperSuit + Stable-Baselines3)",
        evaluation=evaluate(config, out / "model.zip"),
        train_seconds=train_seconds,
        scenario=make_env(config).scenario,
        libraries=("stable-baselines3", "supersuit"),
    )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    config = parse_args(argv)  # --help works without the libraries
    command_requires("python -m baselines.sb3_ppo", "sb3", "stable_baselines3", "supersuit", "torch")
    return run(config)


if __name__ == "__main__":
    main()
