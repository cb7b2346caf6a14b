"""``python -m baselines.sensitivity``: the readings, the runs they train, and the outputs."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from baselines.paper.sensitivity import (
    PAPER_READING,
    READINGS,
    SETUPS,
    Reading,
    TrainingSetup,
    build_specs,
    measured_greedy,
    measured_totals,
    with_partial,
)
from baselines.tabular.runs import RunResult, RunSpec
from hadq_env import Event, scenarios
from tests.baselines.helpers import run_command


def test_readings_are_every_combination_with_the_paper_reading_first() -> None:
    assert len(READINGS) == 32
    assert len(set(READINGS)) == 32
    assert READINGS[0] == PAPER_READING
    assert PAPER_READING.setup == TrainingSetup("position", 4, True)
    assert len(SETUPS) == 8


def test_partial_reward_and_shaping_change_only_what_they_name() -> None:
    e2 = scenarios.experiment2()
    five = with_partial(e2, 5)
    assert five.rewards.find == {"H": {"h": 10.0, "m": 5.0, "x": 10.0}, "M": {"h": 5.0, "m": 10.0, "x": 10.0}}
    e1 = scenarios.experiment1()
    assert with_partial(e1, 5) is e1  # homogeneous: no partial help
    specs = build_specs(TrainingSetup("position", 5, False), [3], 7)
    assert [s.key for s in specs][:2] == ["homogeneous", "heterogeneous"]
    assert len(specs) == 9  # 1 + 1 + 7 target counts
    e3 = specs[5].scenario()
    assert e3.shaping == 0.0
    assert e3.layout_seed == 3
    assert e3.rewards.find["H"]["m"] == 5.0
    assert specs[0].scenario().to_toml() == scenarios.experiment1(shaping=0.0).to_toml()
    assert {s.config.obs_mode for s in specs} == {"position"}
    assert build_specs(PAPER_READING.setup, [0], 7)[0].scenario_toml == e1.to_toml()


def test_measurements_without_exit_rewards_and_per_agent() -> None:
    spec = RunSpec("experiment2", "heterogeneous", scenarios.experiment2().to_toml(), 0, READINGS[0].setup, 2)  # type: ignore[arg-type]
    result = RunResult(
        totals=[150.0, 230.0],
        lengths=[200, 20],
        greedy_total=224.0,
        greedy_length=18,
        greedy_trajectory=[[(0, 0)], [(0, 1)]],
        greedy_events=[[Event.MOVE, Event.EXIT], [Event.MOVE]],
        agents=["H_0", "M_0"],
        exits=[1, 2],
    )
    runs = [(spec, result)]
    without = Reading(PAPER_READING.setup, exit_rewards=False, per_agent=True)
    assert measured_totals(runs, PAPER_READING).tolist() == [[150.0, 230.0]]
    assert np.array_equal(measured_totals(runs, without), np.array([[25.0, 15.0]]))
    assert measured_greedy(spec, result, PAPER_READING) == 224.0
    assert measured_greedy(spec, result, without) == 62.0  # (224 - 100 for H_0's exit) / 2


def test_all_runs_the_reproduction_then_the_study_which_reuses_its_runs_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tiny = ["--episodes", "10", "--seeds", "2", "--jobs", "1", "--no-progress", "--out", str(tmp_path)]
    with pytest.raises(SystemExit):
        run_command("all", [*tiny, "--targets", "2"])  # not an option of every command: refused first
    assert "unrecognized arguments: --targets" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()
    run_command("all", tiny)
    printed = capsys.readouterr().out
    assert "python -m baselines.reproduce: trained 18 runs, reused 0" in printed
    # 8 trainings x (2 + 2 + 14) runs, experiment 1's shared by both partial rewards: 136;
    # the paper reading's 18 are the reproduction's.
    assert "136 runs, 18 already in" in printed
    assert "trained 118 runs, reused 18" in printed
    folder = tmp_path / "sensitivity"
    for name in ("report.md", "verdicts.csv", "fig_sensitivity.png"):
        assert (folder / name).stat().st_size > 0, name
    tomls = sorted(p.relative_to(folder).as_posix() for p in (folder / "scenarios").rglob("*.toml"))
    assert len(tomls) == 16
    assert "scenarios/position_partial4_shaping-on/experiment2.toml" in tomls
    with (folder / "verdicts.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 96
    assert [r["reading"] for r in rows[::3]] == [r.name for r in READINGS]
    assert {r["verdict"] for r in rows} <= {"holds", "opposite", "not shown", "does not hold"}
    # The paper reading's verdicts are the reproduction report's, claim for claim.
    report = (tmp_path / "report.md").read_text().splitlines()
    claims = [
        line.split(" | ")[-1].strip("| ").replace("**", "").split(" (")[0]
        for line in report
        if line.startswith("| (")
    ]
    assert [r["verdict"] for r in rows[:3]] == claims
    text = (folder / "report.md").read_text()
    assert "## Which readings change a verdict" in text
    table = [line for line in text.splitlines() if line.startswith(("| position", "| **position"))]
    assert len(table) == 32
    assert table[0].startswith("| **position (paper reading)** | 4 | on | with | summed | ")
    assert "## Provenance" in text
    assert "runs: 136" in text
    # A second call trains nothing.
    run_command("sensitivity", tiny)
    assert "trained 0 runs, reused 136" in capsys.readouterr().out
