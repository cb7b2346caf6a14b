"""What the deep learners share (``baselines.deep_rl.onpolicy``, ``baselines.deep_rl.ppo``, run by
``.ci/stages/40-benchmark``): on factored rows the first layer computes the dense layer's value
and gradients; the step size and entropy schedules; saved weights load back into the policies
as trained."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("torch")

import torch

from baselines.benchmark.evaluation import EVAL_SEED_OFFSET, LearnerResult, evaluate
from baselines.benchmark.tasks import TASKS
from baselines.deep_rl.onpolicy import FactoredRows, TypeNets, factor_rows, load_policies, mlp
from baselines.deep_rl.ppo import PPOConfig, schedule
from hadq_env import Scenario
from hadq_env.vector import RescueVectorEnv

pytestmark = pytest.mark.integration

MAP = """
H..h..
..#m..
M..##@
"""


def _rollout_rows(steps: int = 12) -> torch.Tensor:
    """Flat ``grid`` views of every agent over a few random steps: (rows, D), 0s and 1s."""
    env = RescueVectorEnv(Scenario.from_ascii(MAP), 4, obs_mode="grid")
    obs, infos = env.reset(seed=3)
    rng = np.random.default_rng(0)
    rows = [obs.reshape(-1, obs[0, 0].size)]
    for _ in range(steps):
        actions = np.array([[rng.choice(np.flatnonzero(m)) for m in e] for e in infos["action_mask"]])
        obs, _, _, _, infos = env.step(actions)
        rows.append(obs.reshape(-1, obs[0, 0].size))
    return torch.from_numpy(np.concatenate(rows)).float()


def test_factor_rows_splits_the_columns_that_vary() -> None:
    x = torch.tensor([[1.0, 0.0, 2.0, 0.0], [1.0, 1.0, 2.0, 0.0], [1.0, 0.0, 2.0, 3.0]])
    rows = factor_rows(x)
    assert rows.columns.tolist() == [1, 3]
    assert rows.shared.tolist() == [1.0, 0.0, 2.0, 0.0]
    assert rows.values.tolist() == [[0.0, 0.0], [1.0, 0.0], [0.0, 3.0]]
    assert len(rows) == 3
    assert rows[1:].values.tolist() == [[1.0, 0.0], [0.0, 3.0]]


def test_no_rows_leave_every_column_varying() -> None:
    rows = factor_rows(torch.zeros(0, 2, 5))
    assert rows.columns.tolist() == [0, 1, 2, 3, 4]
    assert rows.values.shape == (0, 2, 5)
    assert len(rows) == 0


def test_a_grid_view_varies_in_few_columns() -> None:
    x = _rollout_rows()
    rows = factor_rows(x)
    walls = x[0].reshape(-1, 3, 6)[0]  # channel 0: obstacles, the same in every view
    assert torch.equal(rows.shared.reshape(-1, 3, 6)[0], walls)
    assert 0 < len(rows.columns) < x.shape[1] // 2
    assert torch.equal(rows.values, x[:, rows.columns])


def _grads(net: torch.nn.Module, x: torch.Tensor | FactoredRows) -> tuple[torch.Tensor, list[torch.Tensor]]:
    net.zero_grad()
    out = net(x)
    (out * torch.linspace(-1, 1, out.numel()).reshape(out.shape)).sum().backward()
    return out.detach(), [p.grad.clone() for p in net.parameters()]


def test_the_first_layer_gives_the_dense_value_and_gradients() -> None:
    torch.manual_seed(0)
    x = _rollout_rows()
    net = mlp(x.shape[1], 16, 5, out_std=0.01)
    pick = torch.randperm(len(x))[:40]
    dense_out, dense_grads = _grads(net, x[pick])
    out, grads = _grads(net, factor_rows(x)[pick])
    torch.testing.assert_close(out, dense_out, rtol=0, atol=1e-6)
    for g, d in zip(grads, dense_grads, strict=True):
        torch.testing.assert_close(g, d, rtol=0, atol=1e-5)


def test_rows_that_are_all_alike_leave_only_the_bias() -> None:
    torch.manual_seed(0)
    x = _rollout_rows()[:1].expand(6, -1)
    rows = factor_rows(x)
    assert len(rows.columns) == 0
    net = mlp(x.shape[1], 8, 3, out_std=1.0)
    dense_out, dense_grads = _grads(net, x)
    out, grads = _grads(net, rows)
    torch.testing.assert_close(out, dense_out, rtol=0, atol=1e-6)
    for g, d in zip(grads, dense_grads, strict=True):
        torch.testing.assert_close(g, d, rtol=0, atol=1e-5)


def test_type_nets_take_factored_rows_per_agent() -> None:
    torch.manual_seed(0)
    flat = _rollout_rows()
    x = flat.reshape(-1, 2, flat.shape[1])  # (pairs, 2 agents, D)
    nets = TypeNets([1, 0], lambda: mlp(x.shape[-1], 8, 4, out_std=0.01))
    dense_out, dense_grads = _grads(nets, x[3:17])
    out, grads = _grads(nets, factor_rows(x)[3:17])
    assert out.shape == (14, 2, 4)
    torch.testing.assert_close(out, dense_out, rtol=0, atol=1e-6)
    for g, d in zip(grads, dense_grads, strict=True):
        torch.testing.assert_close(g, d, rtol=0, atol=1e-5)


def test_the_schedule_anneals_the_step_size_and_the_entropy_bonus_linearly() -> None:
    n = 4
    constant = PPOConfig(learning_rate=1.0, anneal_lr=False, ent_coef=0.5)
    assert [schedule(constant, u, n) for u in range(n)] == [(1.0, 0.5)] * n
    annealed = PPOConfig(learning_rate=1.0, anneal_lr=True, ent_coef=1.0, ent_coef_final=0.0)
    assert [schedule(annealed, u, n) for u in range(n)] == [
        (1.0, 1.0),
        (0.75, 0.75),
        (0.5, 0.5),
        (0.25, 0.25),
    ]
    rising = PPOConfig(learning_rate=1.0, anneal_lr=False, ent_coef=0.0, ent_coef_final=1.0)
    assert [schedule(rising, u, n)[1] for u in range(n)] == [0.0, 0.25, 0.5, 0.75]
    default = PPOConfig()  # the benchmark's defaults: a constant step size of 1e-3, entropy 0.01
    assert [schedule(default, u, 1000) for u in (0, 999)] == [(1e-3, 0.01)] * 2
    old = PPOConfig(learning_rate=2.5e-4, anneal_lr=True)  # cleanrl's, annealed to ~0
    assert schedule(old, 999, 1000)[0] == pytest.approx(2.5e-4 / 1000)


ALGOS = ("ippo", "ippo_per_type", "mappo", "happo")
TINY = {"num_envs": 4, "num_steps": 16}


def _train(algo: str, budget: int = 128, **config: object) -> LearnerResult:
    module = importlib.import_module(f"baselines.deep_rl.{algo}")
    return module.train(TASKS["corridor"], 0, budget, module.Config(**TINY, **config))


def _same_weights(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return a.keys() == b.keys() and all(
        a[n].keys() == b[n].keys() and all(torch.equal(a[n][k], b[n][k]) for k in a[n]) for n in a
    )


@pytest.mark.parametrize("algo", ["ippo", "happo"])
def test_the_schedule_fields_change_the_training(algo: str) -> None:
    default = _train(algo).weights  # two updates
    assert default is not None
    assert _same_weights(_train(algo, ent_coef_final=0.01).weights or {}, default)  # = ent_coef
    assert not _same_weights(_train(algo, ent_coef_final=0.5).weights or {}, default)
    assert not _same_weights(_train(algo, anneal_lr=True).weights or {}, default)


@pytest.mark.parametrize("algo", ALGOS)
def test_saved_weights_load_into_the_policies_as_trained(algo: str, tmp_path: Path) -> None:
    result = _train(algo, budget=64)
    torch.save(result.weights, tmp_path / "seed0.pt")
    module = importlib.import_module(f"baselines.deep_rl.{algo}")
    policies = load_policies(module, TASKS["corridor"], tmp_path / "seed0.pt", module.Config(**TINY))
    for kind in ("sampled", "greedy"):
        final = [
            {k: v for k, v in e.items() if k not in ("env_steps", "policy")}
            for e in result.evals
            if e["env_steps"] == result.train_env_steps and e["policy"] == kind
        ]
        assert final
        assert evaluate(TASKS["corridor"], policies[kind], seed=EVAL_SEED_OFFSET) == final
