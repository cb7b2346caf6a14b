"""``python -m speed.bench_env --check``: the exit status from the target ratios, fed
fixed figures (nothing is timed)."""

from __future__ import annotations

from typing import Any

import pytest

from speed import bench_env


def medians(**cases: float) -> dict[str, dict[str, Any]]:
    return {case: {"median": value} for case, value in cases.items()}


def test_ratios_from_the_medians_and_agent_counts() -> None:
    ratios = bench_env.target_ratios(
        medians(
            parallel_position=1000.0,
            lbforaging=50.0,
            agents_parallel_64=10.0,
            agents_parallel_2=400.0,
        )
    )
    assert ratios == [
        {"name": "ParallelEnv position / lb-foraging", "value": 20.0, "target": 10.0, "met": True},
        # agent-steps: 64 * 10 / (2 * 400)
        {"name": "ParallelEnv 64 agents / 2 agents, agent-steps", "value": 0.8, "target": 1.0, "met": False},
    ]


@pytest.mark.parametrize(
    ("lbforaging", "check", "status"),
    [
        (50.0, False, 0),
        (50.0, True, 0),  # 1000 / 50 = 20 >= 10: met
        (100.0, True, 0),  # exactly the target: met
        (200.0, True, 1),  # 5 < 10: missed
        (200.0, False, 0),  # missed, but without --check the command reports it and exits 0
    ],
)
def test_exit_status(lbforaging: float, check: bool, status: int) -> None:
    ratios = bench_env.target_ratios(medians(parallel_position=1000.0, lbforaging=lbforaging))
    assert bench_env.exit_status(ratios, check=check) == status


def test_a_ratio_whose_cases_did_not_run_is_not_missed() -> None:
    assert bench_env.target_ratios(medians(parallel_position=1000.0)) == []
    assert bench_env.exit_status([], check=True) == 0
