"""Ray RLlib (``[rllib]`` extra): PPO on the new API stack, one RLModule per agent type.

Run by ``.ci/stages/30-integrations`` in its own venv:
``pytest -m integration tests/integration/test_rllib.py``.
"""

from __future__ import annotations

import json

import pytest

from hadq_env.core import RIGHT, UP
from hadq_env.integrations import policy_mapping_fn, rllib_env

pytestmark = pytest.mark.integration


@pytest.fixture
def local_ray():
    """A small local Ray instance for one test."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    yield
    ray.shutdown()


def test_ppo_learns_the_corridor_with_one_module_per_type(
    local_ray, corridor_toml, tmp_path, assert_beats_random
):
    from baselines.deep_rl import rllib_ppo

    out = tmp_path / "out"
    argv = ["--scenario", str(corridor_toml), "--iterations", "8", "--batch-size", "500"]
    argv += ["--minibatch-size", "125", "--learning-rate", "1e-3", "--eval-episodes", "5", "--out", str(out)]
    results = rllib_ppo.main(argv)
    learned = assert_beats_random(results)
    ev = results["evaluation"]
    print(
        f"rllib corridor: learned {learned}, random {ev['random']['mean_return']}, "
        f"random legal {ev['random_legal']['mean_return']}"
    )
    modules = out / "checkpoint" / "learner_group" / "learner" / "rl_module"
    assert sorted(p.name for p in modules.iterdir() if p.is_dir()) == ["H", "M"]
    assert json.loads((out / "results.json").read_text()) == results
    curve = results["training_episode_return_mean"]
    assert len(curve) == 8
    assert curve[-1] > curve[0]


def test_env_reports_agents_finishing_at_different_times(corridor):
    """RLlib's ParallelPettingZooEnv reads the agent ids at construction and marks the
    episode done (``__all__``) only when the last agent has left."""
    env = rllib_env({"scenario": corridor})
    assert sorted(env.possible_agents) == ["H_0", "M_0"]
    assert sorted(env.observation_space) == ["H_0", "M_0"]
    obs, _ = env.reset(seed=0)
    assert sorted(obs) == ["H_0", "M_0"]
    for _ in range(4):
        obs, *_ = env.step({"H_0": RIGHT, "M_0": RIGHT})
    obs, rewards, terminateds, truncateds, _ = env.step({"H_0": RIGHT, "M_0": RIGHT})
    assert rewards == {"H_0": 100.0, "M_0": -1.0}
    assert terminateds == {"H_0": True, "M_0": False, "__all__": False}
    assert truncateds["__all__"] is False
    obs, rewards, terminateds, truncateds, _ = env.step({"M_0": UP})
    assert sorted(obs) == ["M_0"]
    assert rewards == {"M_0": 100.0}
    assert terminateds == {"M_0": True, "__all__": True}


def test_policy_mapping_by_type():
    assert policy_mapping_fn("H_0") == "H"
    assert policy_mapping_fn("M_12", None, worker=None) == "M"


def test_docs_example_runs(doc_examples, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for i, code in enumerate(doc_examples("rllib")):
        exec(compile(code, f"integrations.md rllib example {i}", "exec"), {"__name__": "__doc_example__"})


def test_docs_command_runs(doc_command, tmp_path):
    doc_command("rllib-cli", tmp_path / "out")
    assert (tmp_path / "out" / "results.json").is_file()
