"""Independent PPO (IPPO) with one policy per agent type: TorchRL.

    python -m baselines.torchrl_ippo --scenario experiment2 --iterations 100 --out results/torchrl_ippo

The env is TorchRL's ``PettingZooWrapper`` with one group per agent type, ``use_mask=True``
(agents that have left through the exit are masked out) and ``done_on_any=False`` (an
episode ends when every agent is done), built by ``hadq_env.integrations.torchrl_env``.
The ``action_mask`` of the infos (moves that do not bump) restricts every policy.

Each group has its own actor and critic, two small MLPs over the ``flat`` observation,
shared by the agents of that type (decentralised critics: IPPO, not MAPPO). One iteration
collects ``--frames`` env steps, computes GAE per group on the whole batch (per-agent
``done``/``terminated`` cut the returns at the exit and bootstrap at truncation), then
trains PPO's clipped loss on the steps in which an agent was still alive (``mask``).

Writes to ``--out``: ``policy.pt`` (the actors' weights per group) and ``results.json``
(the mean return of the learned greedy policies, re-loaded from ``policy.pt``, against
random policies, plus the scenario, the config and the library versions).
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
from hadq_env.integrations import (
    agent_type,
    torchrl_env,
)


@dataclass
class Config:
    scenario: str = "experiment2"
    """preset name or path to a .toml"""
    max_cycles: int | None = None
    """override the scenario's horizon"""
    iterations: int = 100
    """collect-and-train iterations"""
    frames: int = 1000
    """env steps collected per iteration"""
    num_epochs: int = 10
    """PPO epochs per iteration"""
    minibatch_size: int = 250
    """PPO minibatch size (agent steps)"""
    hidden: int = 64
    """width of the two hidden layers"""
    learning_rate: float = 3e-4
    """Adam step size"""
    gamma: float = 0.99
    """discount"""
    lmbda: float = 0.95
    """GAE lambda"""
    clip_epsilon: float = 0.2
    """PPO clip range"""
    entropy_coeff: float = 0.01
    """entropy bonus"""
    seed: int = 0
    """seed of torch and the evaluation"""
    eval_episodes: int = 20
    """episodes per evaluated policy"""
    threads: int = 1
    """torch CPU threads"""
    out: str = "results/torchrl_ippo"
    """output directory"""


def parse_args(argv: list[str] | None = None) -> Config:
    return parse_dataclass(Config, argv, description=__doc__.splitlines()[0])


def mlp(config: Config, n_in: int, n_out: int) -> Any:
    from torch import nn
    from torchrl.modules import MLP

    return MLP(in_features=n_in, out_features=n_out, num_cells=[config.hidden] * 2, activation_class=nn.Tanh)


def build_group(config: Config, env: Any, group: str) -> tuple[Any, Any]:
    """The actor (a masked categorical policy) and the PPO loss (with its critic) of one group."""
    from tensordict.nn import TensorDictModule
    from torchrl.modules import MaskedCategorical, ProbabilisticActor
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    n_obs = env.observation_spec[group, "observation"].shape[-1]
    n_actions = env.full_action_spec[group, "action"].space.n
    logits = TensorDictModule(mlp(config, n_obs, n_actions), [(group, "observation")], [(group, "logits")])
    actor = ProbabilisticActor(
        logits,
        in_keys={"logits": (group, "logits"), "mask": (group, "action_mask")},
        out_keys=[(group, "action")],
        distribution_class=MaskedCategorical,
        return_log_prob=True,
        log_prob_key=(group, "action_log_prob"),
    )
    critic = TensorDictModule(mlp(config, n_obs, 1), [(group, "observation")], [(group, "state_value")])
    loss = ClipPPOLoss(
        actor_network=actor,
        critic_network=critic,
        clip_epsilon=config.clip_epsilon,
        entropy_coeff=config.entropy_coeff,
        normalize_advantage=True,
    )
    loss.set_keys(
        reward=(group, "reward"),
        action=(group, "action"),
        sample_log_prob=(group, "action_log_prob"),
        value=(group, "state_value"),
        done=(group, "done"),
        terminated=(group, "terminated"),
        advantage=(group, "advantage"),
        value_target=(group, "value_target"),
    )
    loss.make_value_estimator(ValueEstimators.GAE, gamma=config.gamma, lmbda=config.lmbda)
    return actor, loss


def train(config: Config) -> dict[str, Any]:
    """Train and return each group's actor network (the logits MLP)."""
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictSequential
    from torchrl.collectors import Collector

    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    env = torchrl_env(make_env(config))
    env.set_seed(config.seed)
    groups = list(env.group_map)
    built = {g: build_group(config, env, g) for g in groups}
    losses = {g: loss for g, (_, loss) in built.items()}
    params = [p for loss in losses.values() for p in loss.parameters()]
    optimizer = torch.optim.Adam(params, lr=config.learning_rate)
    collector = Collector(
        env,
        TensorDictSequential(*(actor for actor, _ in built.values())),
        frames_per_batch=config.frames,
        total_frames=config.frames * config.iterations,
        auto_register_policy_transforms=True,
    )
    for data in collector:
        for g in groups:
            with torch.no_grad():
                losses[g].value_estimator(
                    data,
                    params=losses[g].critic_network_params,
                    target_params=losses[g].target_critic_network_params,
                )
        for g in groups:
            alive = data[g][data[g, "mask"]]  # the steps in which an agent of g acted
            batch = TensorDict({g: alive}, batch_size=alive.batch_size)
            for _ in range(config.num_epochs):
                for index in torch.randperm(batch.shape[0]).split(config.minibatch_size):
                    parts = losses[g](batch[index])
                    total = parts["loss_objective"] + parts["loss_critic"] + parts["loss_entropy"]
                    optimizer.zero_grad()
                    total.backward()
                    torch.nn.utils.clip_grad_norm_(params, 1.0)
                    optimizer.step()
    collector.shutdown()
    return {g: actor.module[0].module for g, (actor, _) in built.items()}


def save(config: Config, networks: dict[str, Any], path: Path) -> None:
    import torch

    sizes = {g: (net[0].in_features, net[-1].out_features) for g, net in networks.items()}
    torch.save({"sizes": sizes, "state": {g: net.state_dict() for g, net in networks.items()}}, path)


def evaluate(config: Config, path: Path) -> dict[str, Any]:
    """Mean returns of the saved actors (greedy among legal moves) and of random policies."""
    import torch

    saved = torch.load(path, weights_only=True)
    networks = {}
    for g, (n_in, n_out) in saved["sizes"].items():
        networks[g] = mlp(config, n_in, n_out)
        networks[g].load_state_dict(saved["state"][g])
    env = make_env(config)

    def learned(agent: str, observation: Any, info: Any) -> int:
        with torch.no_grad():
            logits = networks[agent_type(agent)](torch.as_tensor(np.asarray(observation)))
        legal = torch.as_tensor(np.asarray(info["action_mask"]), dtype=torch.bool)
        return int(torch.argmax(torch.where(legal, logits, -torch.inf)))

    return against_random(env, learned, config.eval_episodes, config.seed)


def run(config: Config) -> dict[str, Any]:
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    networks = train(config)
    save(config, networks, out / "policy.pt")
    train_seconds = time.perf_counter() - start
    return write_results(
        "torchrl_ippo",
        config,
        out,
        algorithm="IPPO, one actor and critic per agent type (TorchRL)",
        evaluation=evaluate(config, out / "policy.pt"),
        train_seconds=train_seconds,
        scenario=make_env(config).scenario,
        libraries=("torchrl", "tensordict"),
    )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    config = parse_args(argv)  # --help works without the libraries
    command_requires("python -m baselines.torchrl_ippo", "torchrl", "torchrl", "tensordict", "torch")
    return run(config)


if __name__ == "__main__":
    main()
