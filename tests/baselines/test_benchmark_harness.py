"""The benchmark's registry, command line, evaluation and run store, without torch (the deep
learners train in tests/integration/test_benchmark_training.py, in their own CI stage)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines.benchmark import ALGOS, TASKS, Task
from baselines.benchmark.__main__ import jobs_of, make_parser
from baselines.benchmark.evaluation import RunTracker, evaluate, random_legal_actions
from baselines.benchmark.runner import Job, execute, load_run, missing, run_path
from baselines.benchmark.simple import train_tabular_q
from baselines.benchmark.tasks import resolve_task
from hadq_env import Scenario, rescue_v0

UP, RIGHT = 0, 3
# H clears h on its first step and exits on its third; M walks under it and exits last.
TWO_ROWS = "Hh.@\nM.m.\n"


def _task(text: str = TWO_ROWS, **fields: Any) -> Task:
    return Task(
        "two_rows",
        lambda: Scenario.from_ascii(text, max_cycles=10, name="two_rows"),
        budget=250,
        eval_every=100,
        eval_episodes=3,
        **fields,
    )


def _scripted(m_actions: list[int]) -> Any:
    """H always right; M plays ``m_actions`` then repeats the last one."""
    t = [0]

    def act(obs: np.ndarray, infos: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
        m = m_actions[min(t[0], len(m_actions) - 1)]
        t[0] += 1
        return np.tile(np.array([RIGHT, m]), (obs.shape[0], 1))

    return act


def _parallel_rewards(text: str, m_actions: list[int]) -> list[float]:
    """The team's reward of each step on the ParallelEnv."""
    env = rescue_v0.parallel_env(Scenario.from_ascii(text, max_cycles=10, name="two_rows"))
    env.reset(seed=0)
    team = []
    while env.agents:
        m = m_actions[min(len(team), len(m_actions) - 1)]
        _, rewards, _, _, _ = env.step({a: RIGHT if a.startswith("H") else m for a in env.agents})
        team.append(sum(rewards.values()))
    return team


def _parallel_return(text: str, m_actions: list[int]) -> tuple[float, int]:
    team = _parallel_rewards(text, m_actions)
    return sum(team), len(team)


def test_registry_has_the_suite() -> None:
    required = {"experiment2", "corridor", "large_three_types", "level_set", "aftershock"}
    required |= {"collapsed_building", "stretcher", "team8"}
    assert required <= set(TASKS)
    deep = ["ippo", "ippo_per_type", "mappo", "happo"]
    assert list(ALGOS) == ["random", "leave", "planner", "tabular_q", *deep]
    team = TASKS["team8"].train_scenario()
    assert len(team.agent_ids) == 8
    assert team.layout_mode == "per_episode"
    assert len({a.split("_")[0] for a in team.agent_ids}) == 4
    for task in TASKS.values():
        assert task.budget > 0
        assert 0 < task.eval_every <= task.budget
        assert task.eval_episodes == 32


def test_level_sets_are_evaluated_on_held_out_layouts() -> None:
    task = TASKS["level_set"]
    assert task.train_scenario().start_layout == 0
    assert task.eval_scenario().start_layout == 10_000
    assert not task.tabular
    records = evaluate(task, random_legal_actions, seed=5, episodes=4)
    assert [r["episode"] for r in records] == [0, 1, 2, 3]
    assert all(10_000 <= r["layout"] < 10_200 for r in records)
    fixed = TASKS["corridor"]
    assert fixed.eval_scenario() == fixed.train_scenario()


def test_evaluate_scores_each_episode() -> None:
    # M walks right under H and up onto the exit after H left: all out, one target of two.
    task = _task()
    records = evaluate(task, _scripted([RIGHT, RIGHT, RIGHT, UP]), seed=0)
    total, length = _parallel_return(TWO_ROWS, [RIGHT, RIGHT, RIGHT, UP])
    assert length == 4
    assert [r["return"] for r in records] == [total] * 3
    rewards = _parallel_rewards(TWO_ROWS, [RIGHT, RIGHT, RIGHT, UP])
    discounted = sum(0.99**t * r for t, r in enumerate(rewards))
    assert [r["discounted_return"] for r in records] == pytest.approx([discounted] * 3, abs=1e-9)
    assert discounted != pytest.approx(total)
    assert {r["makespan"] for r in records} == {4}
    # M passes over m at step 2 and clears it (its own kind): both targets removed.
    assert {r["rescue_rate"] for r in records} == {1.0}
    assert {r["success"] for r in records} == {True}


def test_evaluate_counts_missed_targets_and_cut_episodes() -> None:
    text = "Hh.@\nMm..\n"  # M goes up into H's start, then bumps forever: m stays
    total, length = _parallel_return(text, [UP, UP])
    assert length == 10
    records = evaluate(_task(text), _scripted([UP]), seed=0)
    assert records[0] == {
        "episode": 0,
        "layout": -1,
        "return": total,
        "discounted_return": pytest.approx(records[0]["discounted_return"]),
        "rescue_rate": 0.5,
        "success": False,
        "makespan": 10,
        "collisions": 0,
    }


def test_evaluate_ends_an_episode_that_ends_before_a_pending_join() -> None:
    # H clears h and exits in 3 steps; the second H would join at step 8, but nobody is left
    # on the grid, so the episode ends (the join dropped) with no flag for the joiner.
    join = {"kind": "join", "at": 8, "agent_type": "H", "cell": [0, 0]}
    task = Task(
        "early_end",
        lambda: Scenario.from_ascii("Hh.@", max_cycles=10, events=(join,), name="early_end"),
        budget=250,
        eval_every=100,
        eval_episodes=2,
    )
    records = evaluate(task, lambda obs, infos, rng: np.full(obs.shape[:2], RIGHT), seed=0)
    assert {r["makespan"] for r in records} == {3}
    assert {r["rescue_rate"] for r in records} == {1.0}
    assert {r["success"] for r in records} == {False}  # the second H never got out


def test_training_evaluates_on_its_schedule_and_times_training_only() -> None:
    task = _task()
    tracker = RunTracker(task, seed=0, budget=250)
    policies = {"sampled": random_legal_actions, "greedy": _scripted([RIGHT])}
    tracker.start(policies)
    while not tracker.done:
        tracker.advance(64)
        tracker.maybe_evaluate(policies)
    result = tracker.finish(policies)
    assert sorted({e["env_steps"] for e in result.evals}) == [0, 128, 256]
    assert len(result.evals) == 2 * 3 * task.eval_episodes
    # Both policies play the same seeded episodes at every evaluation, sampled first.
    first = result.evals[: 2 * task.eval_episodes]
    assert [e["policy"] for e in first] == ["sampled"] * 3 + ["greedy"] * 3
    sampled = [e for e in result.evals if e["policy"] == "sampled"]
    assert sampled[:3] == [{**e, "env_steps": 0} for e in sampled[3:6]]  # same rng, same episodes
    with pytest.raises(ValueError, match="policies must be 'sampled'"):
        tracker.start({"greedy": random_legal_actions})
    assert result.train_env_steps == 256
    assert result.train_seconds >= 0.0


def test_tabular_q_trains_within_its_budget() -> None:
    result = train_tabular_q(TASKS["corridor"], 0, 1000)
    steps = sorted({e["env_steps"] for e in result.evals})
    assert steps == [0, 1000]
    assert result.train_env_steps == 1000  # exactly the budget, as the deep learners count it
    assert {e["policy"] for e in result.evals} == {"sampled", "greedy"}
    # Episodes end early (both agents out), so more than budget // max_cycles of them fit.
    assert result.extra["config"]["episodes_completed"] > 1000 // 50


def test_command_line_names_are_checked(capsys: pytest.CaptureFixture[str]) -> None:
    args = make_parser().parse_args([])
    assert args.tasks == list(TASKS.values())
    assert args.algos == list(ALGOS)
    assert (args.seeds, args.out, args.backend, args.jobs) == (5, Path("results/benchmark"), "local", 2)
    with pytest.raises(SystemExit):
        make_parser().parse_args(["--tasks", "corridor,flooded"])
    err = capsys.readouterr().err
    assert "task 'flooded' is neither a registered task (experiment2, corridor," in err
    with pytest.raises(SystemExit):
        make_parser().parse_args(["--algos", "ippo,qmix"])
    assert "unknown algorithm 'qmix'" in capsys.readouterr().err


def test_jobs_skip_tabular_q_where_no_tabular_state_applies() -> None:
    args = make_parser().parse_args(
        ["--tasks", "level_set,corridor", "--algos", "tabular_q,random", "--seeds", "2", "--steps", "500"]
    )
    jobs = jobs_of(args)
    assert [(j.task, j.algo, j.seed, j.budget) for j in jobs] == [
        ("level_set", "random", 0, 0),
        ("level_set", "random", 1, 0),
        ("corridor", "tabular_q", 0, 500),
        ("corridor", "tabular_q", 1, 500),
        ("corridor", "random", 0, 0),
        ("corridor", "random", 1, 0),
    ]


def test_runs_are_saved_once_and_skipped_after(tmp_path: Path) -> None:
    jobs = [Job("corridor", "random", 0, 0), Job("corridor", "tabular_q", 1, 500)]
    assert missing(jobs, tmp_path) == jobs
    steps: list[int] = []
    execute(jobs, tmp_path, n_workers=1, on_steps=steps.append)
    assert missing(jobs, tmp_path) == []
    assert missing(jobs, tmp_path, force=True) == jobs
    assert run_path(tmp_path, jobs[1]) == tmp_path / "runs/corridor/tabular_q/500/seed1.json"
    record = load_run(tmp_path, jobs[1])
    assert record is not None
    assert sum(steps) == record["train_env_steps"]
    assert record["task"]["name"] == "corridor"
    assert (record["algo"], record["seed"], record["budget"]) == ("tabular_q", 1, 500)
    for key in ("config", "versions", "git_commit", "machine", "train_env_steps_per_s", "evals"):
        assert key in record
    assert json.loads(run_path(tmp_path, jobs[0]).read_text())["train_env_steps_per_s"] is None
    assert not list(tmp_path.rglob("*.tmp"))


def test_a_scenario_is_a_task_of_its_own(tmp_path: Path) -> None:
    path = tmp_path / "my_map.toml"
    path.write_text('name = "my_rescue"\nlayout = """\nH.h.@\nM.m..\n"""\nmax_cycles = 30\n')
    task = resolve_task(str(path))
    assert (task.name, task.budget, task.eval_every, task.eval_episodes) == ("my_rescue", 100_000, 20_000, 32)
    assert task.tabular
    assert task.train_scenario() == Scenario.from_toml(path)
    args = make_parser().parse_args(["--tasks", f"corridor,{path}", "--algos", "random,ippo", "--seeds", "1"])
    assert [(j.task, j.algo, j.budget, j.source) for j in jobs_of(args)] == [
        ("corridor", "random", 0, None),
        ("corridor", "ippo", TASKS["corridor"].budget, None),
        ("my_rescue", "random", 0, str(path)),
        ("my_rescue", "ippo", 100_000, str(path)),
    ]
    unnamed = tmp_path / "unnamed.toml"
    unnamed.write_text('layout = """\nH.h.@\n"""\n')
    assert resolve_task(str(unnamed)).name == "unnamed"  # no name: the file's stem


def test_a_scenario_named_as_a_registered_task_is_an_error(tmp_path: Path) -> None:
    assert resolve_task("corridor") is TASKS["corridor"]  # a registry name is the registry's task
    path = tmp_path / "mine.toml"
    path.write_text('name = "corridor"\nlayout = """\nH.h.@\n"""\n')
    with pytest.raises(ValueError, match="its scenario is named 'corridor', a registered task's name"):
        resolve_task(str(path))


def test_a_scenario_task_trains_and_saves_under_its_name(tmp_path: Path) -> None:
    path = tmp_path / "my_map.toml"
    path.write_text('name = "my_rescue"\nlayout = """\nH.h.@\nM.m..\n"""\nmax_cycles = 30\n')
    job = Job("my_rescue", "tabular_q", 0, 300, str(path))
    execute([job], tmp_path / "out", n_workers=1)
    record = load_run(tmp_path / "out", job)
    assert record is not None
    assert run_path(tmp_path / "out", job) == tmp_path / "out/runs/my_rescue/tabular_q/300/seed0.json"
    assert (record["task"]["name"], record["train_env_steps"]) == ("my_rescue", 300)


def test_config_overrides_are_parsed_into_the_jobs() -> None:
    args = make_parser().parse_args(
        [
            "--tasks",
            "corridor",
            "--algos",
            "random,ippo",
            "--seeds",
            "1",
            "--config",
            "ent_coef=0.05, hidden=32",
        ]
    )
    assert [(j.algo, j.config) for j in jobs_of(args)] == [
        ("random", ()),
        ("ippo", (("ent_coef", "0.05"), ("hidden", "32"))),
    ]


def test_config_overrides_are_checked(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    from baselines.benchmark.__main__ import main

    for given, message in (
        ("learning_rat=1", "ippo has no field 'learning_rat'; did you mean 'learning_rate'?"),
        ("learning_rate=fast", "learning_rate is a number (float), got 'fast'"),
        ("hidden=1.5", "hidden is a number (int), got '1.5'"),
    ):
        with pytest.raises(SystemExit):
            main(["--tasks", "corridor", "--algos", "ippo", "--config", given, "--out", "/nonexistent"])
        assert message in capsys.readouterr().err
    config = ALGOS["ippo"].make_config({"learning_rate": "1e-3", "hidden": "32"})
    assert (config.learning_rate, config.hidden, config.gamma) == (1e-3, 32, 0.99)


def test_evaluate_counts_targets_on_a_map_with_terrain() -> None:
    # The terrain channel comes before the target channels of state(): H clears h, then exits.
    task = Task(
        "terrain",
        lambda: Scenario.from_ascii("Hh.@\n~~~~\n", terrain={"~": "water"}, max_cycles=10, name="terrain"),
        budget=250,
        eval_every=100,
        eval_episodes=2,
    )
    records = evaluate(task, lambda obs, infos, rng: np.full(obs.shape[:2], RIGHT), seed=0)
    assert [(r["rescue_rate"], r["success"], r["makespan"]) for r in records] == [(1.0, True, 3)] * 2


def test_the_view_option_sets_the_deep_learners_observation(capsys: pytest.CaptureFixture[str]) -> None:
    args = make_parser().parse_args(
        ["--tasks", "level_set", "--algos", "random,ippo", "--seeds", "1", "--view", "4"]
    )
    assert [(j.algo, j.view) for j in jobs_of(args)] == [("random", ""), ("ippo", "4")]
    assert make_parser().parse_args(["--view", "full"]).view == "full"
    with pytest.raises(SystemExit):
        make_parser().parse_args(["--view", "0"])
    assert "expected 'full' or a positive view radius, got '0'" in capsys.readouterr().err
    task = dataclasses.replace(TASKS["corridor"], view_radius=2)
    env = task.make_env(2, seed=0)
    assert env.single_observation_space.shape[1:] == (5, 5)  # the window of radius 2
    assert task.make_env(2, seed=0, obs_mode="position").single_observation_space.n > 0


def test_evaluate_counts_the_collisions() -> None:
    # H moves right and M left into the same cell, every step: both blocked, two COLLISIONs
    # a step for the episode's 10 steps.
    task = _task("H.M@\n....\n")
    records = evaluate(task, _scripted([2]), seed=0)
    assert [(r["collisions"], r["makespan"]) for r in records] == [(20, 10)] * 3
