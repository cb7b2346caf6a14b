"""The open-world studies: the scale recipe, the greedy evaluation's metrics, and the two
commands (``baselines.scale``, ``baselines.dynamic``) with a tiny budget: files, CSV columns,
report sections, resuming."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from baselines.studies import dynamic, ordered, scale
from baselines.studies.study import METRICS, Evaluation, evaluate
from hadq_env import WorldEvent
from hadq_env.scenario import Scenario, TargetKind
from tests.baselines.helpers import run_command

RIGHT, UP = 3, 0


def _tables(n_states: int, best: int) -> np.ndarray:
    table = np.zeros((n_states, 4))
    table[:, best] = 1.0
    return table


def test_scale_recipe_grows_the_map_agents_and_targets_with_n() -> None:
    s = scale.scale_scenario(4, 2)
    assert s.layout == (
        "H........",
        "M........",
        "H........",
        "M........",
        ".........",
        ".........",
        "........@",
    )  # rows = ceil(sqrt(12 * 4)) = 7, cols = 9
    assert s.agent_ids == ("H_0", "M_0", "H_1", "M_1")
    assert dict(s.random_targets) == {"h": 2, "m": 2, "p": 1}
    assert s.target_kinds["p"] == TargetKind(("H", "M"), needs=2)
    assert (s.layout_mode, s.num_layouts, s.random_obstacles, s.max_cycles) == ("per_episode", None, 0.1, 64)
    big = scale.scale_scenario(16, 4)
    assert (len(big.layout), len(big.layout[0]), big.max_cycles) == (14, 16, 120)
    assert dict(big.random_targets) == {
        "h": 4, "m": 4, "e": 4, "d": 4, "p": 2, "q": 2, "r": 2, "s": 2, "t": 2, "u": 2,
    }  # fmt: skip
    assert big.target_kinds["u"].clear_by == ("E", "D")
    assert Scenario.from_toml(big.to_toml()) == big
    with pytest.raises(ValueError, match="n_agents \\(2\\) must be at least n_types \\(4\\)"):
        scale.scale_scenario(2, 4)
    with pytest.raises(ValueError, match=r"n_types must be in 1\.\.4, got 5"):
        scale.scale_scenario(8, 5)


def test_evaluate_measures_a_clean_rescue_exactly() -> None:
    scn = Scenario.from_ascii("Hh.@\n....", max_cycles=10)
    ev = Evaluation("e", scn.to_toml(), episodes=2)
    got = evaluate(scn, {"H_0": _tables(8, RIGHT)}, ev, "position")
    # right three times: clear h (10 + shaping 1), move (-1 + 1), exit (100 + 1)
    assert got == {
        "rescue_rate": 1.0,
        "success": 1.0,
        "makespan": 3.0,
        "reward_per_agent": 112.0,
        "collisions_per_agent_step": 0.0,
        "removed_h": 1.0,
    }


def test_evaluate_counts_collisions_and_unfinished_episodes() -> None:
    # H and M both want (0, 1) every step: blocked, COLLISION for both, until max_cycles.
    scn = Scenario.from_ascii("H.M.\nh..@", max_cycles=3)
    tables = {"H_0": _tables(8, RIGHT), "M_0": _tables(8, 2)}  # M: left
    got = evaluate(scn, tables, Evaluation("e", scn.to_toml(), episodes=1), "position")
    assert got["rescue_rate"] == 0.0
    assert got["removed_h"] == 0.0
    assert got["success"] == 0.0
    assert got["makespan"] == 3.0
    assert got["collisions_per_agent_step"] == 1.0
    assert got["reward_per_agent"] == -30.0  # -10 per collision, distance to the exit unchanged


def test_a_late_joiner_acts_on_the_table_of_its_type_and_counts_once_it_entered() -> None:
    scn = Scenario.from_ascii("H..@\n....", max_cycles=6, events=(WorldEvent("join", agent_type="H", at=1),))
    got = evaluate(scn, {"H_0": _tables(8, RIGHT)}, Evaluation("e", scn.to_toml(), episodes=1), "position")
    # H_0 exits after 3 steps; H_1 joins at the end of step 1 on (0, 0) and exits at step 4.
    assert got["makespan"] == 4.0
    assert got["success"] == 1.0
    assert got["rescue_rate"] == 1.0  # no target ever present
    # each: two moves towards the exit (-1 + 1 shaping) and the exit (100 + 1); the join pays 0
    assert got["reward_per_agent"] == 101.0
    other = Scenario.from_ascii("H.M@")
    with pytest.raises(ValueError, match=r"no trained table for the type of \['M_0'\]"):
        evaluate(other, {"H_0": _tables(4, RIGHT)}, Evaluation("x", other.to_toml(), 1), "position")


def _run_files(folder: Path) -> dict[str, float]:
    return {p.relative_to(folder).as_posix(): p.stat().st_mtime_ns for p in (folder / "runs").rglob("*.json")}


def test_scale_command_writes_every_output_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tiny = ["--seeds", "2", "--episodes", "3", "--eval-episodes", "2", "--jobs", "1", "--no-progress"]
    args = [*tiny, "--grid", "2x2,4x2", "--out", str(tmp_path)]
    run_command("scale", args)
    assert "4 runs, 0 already in" in capsys.readouterr().out
    folder = tmp_path / "scale"
    assert sorted(p.relative_to(folder).as_posix() for p in folder.iterdir()) == [
        "fig_scale.png", "report.md", "runs", "scale.csv", "scenarios",
    ]  # fmt: skip
    assert (folder / "fig_scale.png").stat().st_size > 0
    assert Scenario.from_toml(folder / "scenarios" / "N4-K2.toml") == scale.scale_scenario(4, 2)
    with (folder / "scale.csv").open() as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert tuple(reader.fieldnames or ()) == scale.COLUMNS
    assert [(r["N"], r["K"], r["seed"]) for r in rows] == [
        ("2", "2", "0"),
        ("2", "2", "1"),
        ("4", "2", "0"),
        ("4", "2", "1"),
    ]
    assert {r["targets"] for r in rows} == {"3", "5"}
    for r in rows:
        assert 0.0 <= float(r["rescue_rate"]) <= 1.0
        assert float(r["train_env_steps_per_s"]) > 0
    report = (folder / "report.md").read_text()
    for section in ("## Results", "## What the numbers say", "## Provenance"):
        assert section in report
    table = [line for line in report.splitlines() if line.startswith(("| 2 | 2 |", "| 4 | 2 |"))]
    assert [line.split(" | ")[2:4] for line in table] == [["5 x 7", "3"], ["7 x 9", "5"]]
    assert "- K=2: from N=2 to N=4 the rescue rate" in report
    saved = json.loads(next((folder / "runs" / "N2-K2").glob("seed-0_*.json")).read_text())
    assert saved["spec"]["scenario_toml"] == scale.scale_scenario(2, 2).to_toml()
    assert set(saved["result"]["evaluations"]["fresh"]) == {*METRICS, "removed_h", "removed_m", "removed_p"}
    assert set(saved["meta"]) >= {"versions", "git_commit", "backend"}
    # A second call trains nothing and leaves the run files untouched.
    before = _run_files(folder)
    run_command("scale", args)
    assert "trained 0 runs, reused 4" in capsys.readouterr().out
    assert _run_files(folder) == before
    # Other settings are other runs.
    run_command("scale", [*args[:3], "4", *args[4:]])
    assert "4 runs, 0 already in" in capsys.readouterr().out


def test_scale_grid_option_is_checked(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        scale.main(["--grid", "2x5"])
    assert "--grid: '2x5' needs 1 <= K <= 4 and N >= K" in capsys.readouterr().err


def test_dynamic_command_writes_every_output_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["--seeds", "2", "--episodes", "3", "--eval-episodes", "2", "--jobs", "1", "--no-progress"]
    args += ["--out", str(tmp_path)]
    assert dynamic.main(args) == 0
    assert "6 runs, 0 already in" in capsys.readouterr().out
    folder = tmp_path / "dynamic"
    assert sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if "runs" not in p.parts) == [
        "dynamic.csv", "fig_dynamic.png", "report.md", "scenarios",
        "scenarios/eval_held-out+events.toml", "scenarios/eval_held-out.toml",
        "scenarios/train_level-set-20.toml", "scenarios/train_level-set-200.toml",
        "scenarios/train_one-layout.toml",
    ]  # fmt: skip
    one = Scenario.from_toml(folder / "scenarios" / "train_one-layout.toml")
    assert (one.num_layouts, one.start_layout) == (1, 0)
    held = Scenario.from_toml(folder / "scenarios" / "eval_held-out+events.toml")
    assert (held.start_layout, held.events) == (dynamic.HELD_OUT, dynamic.EVENTS)
    with (folder / "dynamic.csv").open() as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert tuple(reader.fieldnames or ()) == dynamic.COLUMNS
    assert len(rows) == 18
    assert [(r["training"], r["num_layouts"], r["seed"], r["evaluation"]) for r in rows[:4]] == [
        ("one layout", "1", "0", "seen"),
        ("one layout", "1", "0", "held-out"),
        ("one layout", "1", "0", "held-out + events"),
        ("one layout", "1", "1", "seen"),
    ]
    report = (folder / "report.md").read_text()
    for section in ("## Rescue rate", "## Success", "## Reward per agent", "## Makespan"):
        assert section in report
    assert "| training | seen | held-out | held-out + events | gap: seen - held-out |" in report
    assert report.count("| level set 200 | ") == 4
    assert "## What the numbers say" in report
    assert "## Provenance" in report
    before = _run_files(folder)
    assert dynamic.main(args) == 0
    assert "trained 0 runs, reused 6" in capsys.readouterr().out
    assert _run_files(folder) == before


def test_ordered_command_writes_every_output_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["--seeds", "2", "--episodes", "2", "--jobs", "1", "--no-progress", "--out", str(tmp_path)]
    run_command("ordered", args)
    assert "8 runs, 0 already in" in capsys.readouterr().out
    folder = tmp_path / "ordered"
    assert sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if "runs" not in p.parts) == [
        "fig_ordered.png", "ordered.csv", "report.md", "scenarios",
        "scenarios/collapsed_building.toml", "scenarios/stretcher.toml",
    ]  # fmt: skip
    assert Scenario.from_toml(folder / "scenarios" / "stretcher.toml") == ordered.map_scenario("stretcher")
    with (folder / "ordered.csv").open() as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert tuple(reader.fieldnames or ()) == (
        *ordered.COLUMNS_HEAD, "removed_h", "removed_m", "removed_r", "removed_s",
    )  # fmt: skip
    assert [(r["map"], r["state"], r["seed"]) for r in rows[:3]] == [
        ("collapsed_building", "position", "0"),
        ("collapsed_building", "position", "1"),
        ("collapsed_building", "position_targets", "0"),
    ]
    assert len(rows) == 8
    assert {r["removed_s"] for r in rows[:4]} == {""}  # no stretcher on the collapsed building
    assert all(r["removed_s"] != "" and r["removed_r"] == "" for r in rows[4:])
    report = (folder / "report.md").read_text()
    assert "| state | h removed | r removed | rescue rate | success | makespan |" in report
    assert "| state | h removed | m removed | s removed | rescue rate | success | makespan |" in report
    assert "- stretcher, position_targets: every `s` removed in " in report
    assert "## Provenance" in report
    before = _run_files(folder)
    run_command("ordered", args)
    assert "trained 0 runs, reused 8" in capsys.readouterr().out
    assert _run_files(folder) == before


def test_run_everything_includes_the_open_world_studies() -> None:
    from baselines.all import STUDIES

    assert list(STUDIES) == ["reproduce", "sensitivity", "scale", "dynamic", "ordered"]


def test_budget_options_are_checked(capsys: pytest.CaptureFixture[str]) -> None:
    for main in (scale.main, dynamic.main):
        with pytest.raises(SystemExit):
            main(["--eval-episodes", "0"])
        assert "argument --eval-episodes: must be at least 1, got '0'" in capsys.readouterr().err


def test_the_experiments_page_states_the_recipe_and_conditions_of_the_code() -> None:
    text = (Path(__file__).resolve().parents[2] / "docs" / "experiments.md").read_text()
    r = scale.RECIPE
    assert f"rows = ceil(sqrt({r.cells_per_agent} N)), cols = rows + 2" in text
    assert f"| own victims | {r.targets_per_agent} per agent" in text
    assert f"ceil(N / {r.agents_per_joint_target}) per pair of types" in text
    assert f"`random_obstacles={r.obstacle_density}`" in text
    assert f"`max_cycles = {r.steps_per_side} (rows + cols)`" in text
    for module in (scale, dynamic, ordered):
        name = module.__name__.rsplit(".", 1)[1]
        budget = f"# {module.DEFAULT_SEEDS} seeds, {module.DEFAULT_EPISODES} episodes"
        assert re.search(rf"python -m baselines\.{name} +{budget}", text), name
    assert list(dynamic.TRAININGS.values()) == [1, 20, 200]
    assert "**one layout** (`num_layouts=1`" in text
    assert f"layouts {dynamic.HELD_OUT} to {dynamic.HELD_OUT + dynamic.EVAL_EPISODES - 1}" in text
