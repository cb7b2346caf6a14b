"""The shared parts of the deep-RL baseline scripts, without torch: their command lines
(``baselines.cli.parse_dataclass``) and their ``results.json`` (``baselines.deep_rl.training_report``)."""

from __future__ import annotations

import dataclasses
import importlib
import json
from dataclasses import dataclass
from pathlib import Path

import pytest

from baselines.cli import field_docs, parse_dataclass
from baselines.deep_rl import training_report
from baselines.deep_rl.training_report import against_random, write_results
from hadq_env import Scenario, rescue_v0
from hadq_env.core import RIGHT
from hadq_env.integrations import episode_returns, random_agent_policy, summarize

SCRIPTS = ("sb3_ppo", "rllib_ppo", "torchrl_ippo")


@dataclass
class Flags:
    horizon: int | None = None
    """override the horizon"""
    rate: float = 0.5
    """step size"""
    name: str = "x"
    """a name"""


@dataclass
class BadFlags:
    items: list[int] = dataclasses.field(default_factory=list)
    """not a command-line type"""


def test_parse_dataclass_optional_int_and_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert parse_dataclass(Flags, [], "d") == Flags(None, 0.5, "x")
    assert parse_dataclass(Flags, ["--horizon", "7", "--rate", "2", "--name", "y"], "d") == Flags(7, 2.0, "y")
    with pytest.raises(SystemExit):
        parse_dataclass(Flags, ["--horizon", "seven"], "d")
    assert "invalid int value: 'seven'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_dataclass(Flags, ["--help"], "d")
    text = " ".join(capsys.readouterr().out.split())
    assert (
        "options: -h, --help show this help message and exit --horizon HORIZON override the horizon" in text
    )
    assert "--rate RATE step size --name NAME a name" in text
    with pytest.raises(ValueError, match=r"BadFlags\.items has unsupported type"):
        parse_dataclass(BadFlags, [], "d")


@pytest.mark.parametrize("script", SCRIPTS)
def test_script_flags(script: str) -> None:
    """Every field of each script's Config is a flag with a help text; ``--max-cycles`` is an int."""
    module = importlib.import_module(f"baselines.deep_rl.{script}")
    defaults = module.parse_args([])
    assert defaults == module.Config()
    assert defaults.max_cycles is None
    assert module.parse_args(["--max-cycles", "7", "--seed", "3"]) == module.Config(max_cycles=7, seed=3)
    docs = field_docs(module.Config)
    assert [f.name for f in dataclasses.fields(module.Config)] == list(docs)
    assert all(docs.values())


def test_write_results(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(training_report.metadata, "version", lambda name: f"v-{name}")
    rllib = importlib.import_module("baselines.deep_rl.rllib_ppo")
    config = rllib.Config(eval_episodes=3)
    scenario = Scenario.from_ascii("H.@\n", shaping=0.0, max_cycles=5, name="tiny")
    evaluation = {
        k: {"mean_return": v} for k, v in (("learned", 9.96), ("random", -3.0), ("random_legal", 1.04))
    }
    results = write_results(
        "rllib_ppo",
        config,
        tmp_path,
        algorithm="algo",
        evaluation=evaluation,
        extra={"curve": [1.0]},
        train_seconds=12.345,
        scenario=scenario,
        libraries=("ray",),
    )
    assert list(results) == [
        "algorithm",
        "evaluation",
        "curve",
        "train_seconds",
        "config",
        "scenario_toml",
        "versions",
    ]
    assert results["train_seconds"] == 12.3
    assert results["config"] == dataclasses.asdict(config)
    assert results["scenario_toml"] == scenario.to_toml()
    assert list(results["versions"]) == ["hadq-env", "pettingzoo", "gymnasium", "numpy", "torch", "ray"]
    assert results["versions"]["ray"] == "v-ray"
    assert json.loads((tmp_path / "results.json").read_text(encoding="utf-8")) == results
    assert capsys.readouterr().out == (
        "rllib_ppo: mean return learned 10.0, random -3.0, random legal 1.0 "
        f"(3 episodes; 12s training) -> {tmp_path / 'results.json'}\n"
    )


def test_against_random_is_the_three_summaries_on_the_same_episodes() -> None:
    env = rescue_v0.parallel_env(Scenario.from_ascii("H..@\n", shaping=0.0, max_cycles=6, name="line"))

    def right(agent: str, observation: object, info: object) -> int:
        return RIGHT  # 2 moves at -1, then onto the exit at +100

    ev = against_random(env, right, 3, 5)
    assert list(ev) == ["learned", "random", "random_legal"]
    assert ev["learned"] == summarize([{"H_0": 98.0}] * 3)
    assert ev["random"] == summarize(episode_returns(env, random_agent_policy(env, 5), 3, 5))
    assert ev["random_legal"] == summarize(
        episode_returns(env, random_agent_policy(env, 5, legal_only=True), 3, 5)
    )
