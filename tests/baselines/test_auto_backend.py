"""The default ``auto`` backend: the scalar learner's numbers, batched only where that pays."""

from __future__ import annotations

from collections import Counter

import pytest

from baselines.paper.experiments import EXPERIMENTS, build_specs
from baselines.tabular import auto_backend
from baselines.tabular.auto_backend import AUTO, plan
from baselines.tabular.backends import DEFAULT_BACKEND, BackendOptions, get_backend, run_spec
from baselines.tabular.runs import QConfig, RunSpec
from baselines.tabular.vector_qlearning import exact_in_float32
from hadq_env import Scenario, scenarios


def test_auto_is_the_default_and_shares_the_scalar_learners_runs() -> None:
    assert DEFAULT_BACKEND == "auto"
    assert get_backend("auto") is AUTO
    assert AUTO.learner == get_backend("scalar").learner == "scalar"


def test_plan_batches_only_large_exact_groups() -> None:
    config = QConfig()
    every = [s for e in EXPERIMENTS for s in build_specs(e, range(20), 10, config)]
    batches, scalar = plan(every, jobs=2)
    # The three experiments share one batched env (180 runs), halved so that both workers
    # have one batch, every other run to each: the halves mix the configurations alike.
    assert [len(b) for b in batches] == [90, 90]
    for batch in batches:
        keys = Counter(s.key for s in batch)
        assert keys == {"homogeneous": 10, "heterogeneous": 10, **{f"targets-{n}": 10 for n in range(2, 9)}}
    assert {s.run_id for b in batches for s in b} == {s.run_id for s in every}
    assert scalar == []
    # Experiment 1 alone has fewer runs than VECTOR_MIN_RUNS: they run alone.
    exp1 = build_specs("experiment1", range(20), 10, config)
    assert plan(exp1, jobs=2) == ([], exp1)
    # Alone, the batch is halved so that both workers have one.
    exp3 = build_specs("experiment3", range(20), 10, config)
    assert [len(b) for b in plan(exp3, jobs=2)[0]] == [70, 70]
    assert [len(b) for b in plan(exp3, jobs=1)[0]] == [140]
    small = build_specs("experiment2", range(20), 10, config)
    assert plan(small, jobs=2) == ([], small)


def test_rewards_inexact_in_float32_are_never_batched() -> None:
    assert exact_in_float32(scenarios.experiment2())
    assert exact_in_float32(scenarios.experiment2(shaping=0.0))
    third = scenarios.experiment2(shaping=0.3)
    assert not exact_in_float32(third)
    specs = [RunSpec("experiment2", "heterogeneous", third.to_toml(), s, QConfig(), 10) for s in range(70)]
    assert plan(specs, jobs=2) == ([], specs)


def test_auto_results_are_the_scalar_results(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the threshold lowered, a mixed call batches one group and runs the other alone;
    every result equals the scalar learner's, bit for bit."""
    monkeypatch.setattr(auto_backend, "VECTOR_MIN_RUNS", 3)
    scn = Scenario.from_ascii("H.h#\nM..m\n#..@\n", max_cycles=30)
    config = QConfig(alpha=0.1)
    specs = [RunSpec("custom", "small", scn.to_toml(), s, config, 40) for s in range(3)]
    specs += [RunSpec("experiment1", "homogeneous", scenarios.experiment1().to_toml(), 0, config, 5)]
    batches, scalar = plan(specs, jobs=1)
    assert [len(b) for b in batches] == [3]
    assert scalar == specs[3:]
    got = dict(AUTO.run(specs, BackendOptions(jobs=1)))
    assert set(got) == set(specs)
    for spec in specs:
        ref = run_spec(spec)
        assert got[spec].totals == ref.totals
        assert got[spec].lengths == ref.lengths
        assert got[spec].greedy_trajectory == ref.greedy_trajectory
        assert got[spec].greedy_events == ref.greedy_events
