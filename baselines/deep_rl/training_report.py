"""How the deep-RL baseline scripts (``sb3_ppo``, ``rllib_ppo``, ``torchrl_ippo``) end a run: the
learned policy against random ones on the same episodes, then ``results.json`` (evaluation,
training time, config, scenario, library versions) and a one-line summary of it.

Its own module rather than ``baselines/cli.py`` (which turns a dataclass into a command line and
nothing else) or ``hadq_env.integrations`` (library glue for users of the env, not the project's
scripts). Imports no torch, RLlib or TorchRL, so the core test suite can import it.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any, ClassVar, Protocol

from hadq_env import Scenario
from hadq_env.integrations import Policy, episode_returns, random_agent_policy, summarize

__all__ = ["against_random", "library_versions", "write_results"]

COMMON_LIBRARIES = ("hadq-env", "pettingzoo", "gymnasium", "numpy", "torch")
"""Every baseline script runs on these; each adds its own RL libraries after them."""


class RunConfig(Protocol):
    """A script's ``Config``: a dataclass with (at least) ``eval_episodes``."""

    __dataclass_fields__: ClassVar[dict[str, Any]]
    eval_episodes: int


def against_random(env: Any, learned: Policy, episodes: int, seed: int) -> dict[str, Any]:
    """``summarize`` of the ``learned`` policy's returns, then of uniformly random and random legal
    policies' on the same ``episodes`` seeded episodes: the ``evaluation`` of ``write_results``."""
    return {
        "learned": summarize(episode_returns(env, learned, episodes, seed)),
        "random": summarize(episode_returns(env, random_agent_policy(env, seed), episodes, seed)),
        "random_legal": summarize(
            episode_returns(env, random_agent_policy(env, seed, legal_only=True), episodes, seed)
        ),
    }


def library_versions(libraries: Sequence[str]) -> dict[str, str]:
    """Installed versions of the common libraries, then of ``libraries``, in that order."""
    return {name: metadata.version(name) for name in (*COMMON_LIBRARIES, *libraries)}


def write_results(
    script: str,
    config: RunConfig,
    out: Path,
    *,
    algorithm: str,
    evaluation: dict[str, Any],
    extra: Mapping[str, Any] | None = None,
    train_seconds: float,
    scenario: Scenario,
    libraries: Sequence[str],
) -> dict[str, Any]:
    """Write ``out/results.json``, print the summary line of ``script`` and return the results.

    ``evaluation`` maps ``learned``, ``random`` and ``random_legal`` to ``summarize`` dicts;
    ``extra`` (e.g. a training curve) comes right after it in the file."""
    results = {
        "algorithm": algorithm,
        "evaluation": evaluation,
        **(extra or {}),
        "train_seconds": round(train_seconds, 1),
        "config": dataclasses.asdict(config),
        "scenario_toml": scenario.to_toml(),
        "versions": library_versions(libraries),
    }
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    ev = evaluation
    print(
        f"{script}: mean return learned {ev['learned']['mean_return']:.1f}, "
        f"random {ev['random']['mean_return']:.1f}, random legal {ev['random_legal']['mean_return']:.1f} "
        f"({config.eval_episodes} episodes; {train_seconds:.0f}s training) -> {out / 'results.json'}"
    )
    return results
