"""SuperSuit + Stable-Baselines3 (``[sb3]`` extra): one shared PPO policy.

Run by ``.ci/stages/30-integrations`` in its own venv:
``pytest -m integration tests/integration/test_sb3.py``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hadq_env import rescue_v0
from hadq_env.core import DOWN, RIGHT, UP
from hadq_env.integrations import sb3_vec_env

pytestmark = pytest.mark.integration


def test_ppo_learns_the_corridor(corridor_toml, tmp_path, assert_beats_random):
    from baselines.deep_rl import sb3_ppo

    out = tmp_path / "out"
    argv = ["--scenario", str(corridor_toml), "--timesteps", "8000", "--n-steps", "64"]
    argv += ["--batch-size", "128", "--learning-rate", "1e-3", "--eval-episodes", "5", "--out", str(out)]
    results = sb3_ppo.main(argv)
    learned = assert_beats_random(results)
    ev = results["evaluation"]
    print(
        f"sb3 corridor: learned {learned}, random {ev['random']['mean_return']}, "
        f"random legal {ev['random_legal']['mean_return']}"
    )
    assert (out / "model.zip").is_file()
    assert json.loads((out / "results.json").read_text()) == results
    assert results["versions"]["stable-baselines3"]
    assert results["versions"]["supersuit"]


def test_agents_finishing_at_different_times(corridor):
    """H_0 leaves at step 5, M_0 at step 6: H_0's slot then sees zeros and earns 0 until the
    episode ends; both slots are done together and the next observation is a reset."""
    venv = sb3_vec_env(rescue_v0.parallel_env(corridor), n_copies=1)
    first = venv.reset()
    plan = [(RIGHT, RIGHT)] * 4 + [(RIGHT, RIGHT), (DOWN, UP)]  # H_0 exits at 5, M_0 at 6
    totals = np.zeros(2)
    obs = first
    for t, (h, m) in enumerate(plan, start=1):
        obs, rewards, dones, _ = venv.step(np.array([h, m]))
        totals += rewards
        assert not dones.any()
        assert obs[1].any()
        # H_0's last real observation comes with its exit step; black death zeros after
        assert obs[0].any() == (t <= 5)
    assert totals.tolist() == [96.0, 95.0]
    # SuperSuit's black_death_v3 ends the episode one step after the last agent left
    # (actions after the end are ignored, rewards 0), then resets.
    obs, rewards, dones, _ = venv.step(np.array([UP, UP]))
    assert rewards.tolist() == [0.0, 0.0]
    assert dones.tolist() == [True, True]
    np.testing.assert_array_equal(obs, first)


def test_ppo_seed_makes_training_repeatable(corridor):
    """``PPO(seed=...)`` works on the SuperSuit env (it calls ``seed()``) and fixes the result."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)

    def weights(seed: int) -> list[torch.Tensor]:
        venv = sb3_vec_env(rescue_v0.parallel_env(corridor), n_copies=2)
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=2, seed=seed)
        model.learn(256)
        return [p.detach().clone() for p in model.policy.parameters()]

    a, b, c = weights(1), weights(1), weights(2)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(torch.equal(x, z) for x, z in zip(a, c, strict=True))


def test_docs_example_runs(doc_examples, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for i, code in enumerate(doc_examples("sb3")):
        exec(compile(code, f"integrations.md sb3 example {i}", "exec"), {"__name__": "__doc_example__"})


def test_docs_command_runs(doc_command, tmp_path):
    doc_command("sb3-cli", tmp_path / "out")
    assert (tmp_path / "out" / "results.json").is_file()


def test_deep_rl_benchmark_counts_env_steps_and_checks_the_ratio(tmp_path, monkeypatch, capsys):
    """``speed.bench_deep_rl``: SB3's agent-steps become env-steps (2 agents on the
    paper's map); ``--check`` fails when the batched side is missing or under 20x. The
    batched side is replaced here, to test the table and the check alone."""
    from speed import bench_deep_rl

    sb3 = bench_deep_rl._sb3_ppo_steps_per_s(1024, seed=0)
    assert sb3["agent_steps"] == 1024  # 4 copies x 2 agents x 128 steps: one rollout
    assert sb3["env_steps"] == 512
    assert sb3["env_steps_per_s"] == 512 / sb3["seconds"]

    monkeypatch.setattr(bench_deep_rl, "_sb3_ppo_steps_per_s", lambda *args: sb3)
    monkeypatch.setattr(bench_deep_rl, "_batched_ppo_steps_per_s", lambda *args: None)
    assert bench_deep_rl.main(["--check"]) == 1
    assert "not available" in capsys.readouterr().out
    assert bench_deep_rl.main([]) == 0

    speed = sb3["env_steps_per_s"]
    for factor, code in ((19.5, 1), (20.0, 0)):
        batched = {"env_steps": 4096, "seconds": 1.0, "env_steps_per_s": factor * speed}
        monkeypatch.setattr(bench_deep_rl, "_batched_ppo_steps_per_s", lambda *args, b=batched: b)
        out = tmp_path / f"bench{factor}.json"
        assert bench_deep_rl.main(["--check", "--json", str(out)]) == code
        assert json.loads(out.read_text())["ratio"] == pytest.approx(factor)
        assert f"ratio batched / SB3: {factor:.1f}x" in capsys.readouterr().out
