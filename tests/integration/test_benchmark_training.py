"""The benchmark end to end (``.ci/stages/40-benchmark``, its own venv with the
``[benchmark]`` extra): every algorithm, the reference policies included, runs on a ladder
task (the learners for a tiny budget), and the outputs are checked exactly; a second call
trains nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("rliable")

from baselines.benchmark import ALGOS, TASKS
from baselines.benchmark.__main__ import main
from baselines.benchmark.report import iqm_interval
from baselines.benchmark.runner import Job, load_run, run_job, weights_path
from baselines.deep_rl.onpolicy import global_state
from hadq_env import rescue_v0
from hadq_env.vector import RescueVectorEnv

pytestmark = pytest.mark.integration

STEPS = 2048  # one rollout of the deep learners (64 envs x 32 steps)
EPISODE_KEYS = {
    "task",
    "algo",
    "seed",
    "env_steps",
    "episode",
    "layout",
    "policy",
    "return",
    "discounted_return",
    "rescue_rate",
}
EPISODE_KEYS |= {"success", "makespan", "collisions"}
TASK = "joint"
"""a ladder task: every algorithm, the reference policies included, runs on it"""


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bench")
    argv = ["--tasks", TASK, "--algos", ",".join(ALGOS), "--seeds", "2", "--steps", str(STEPS)]
    assert main([*argv, "--out", str(out), "--jobs", "2", "--no-progress"]) == 0
    return out


def test_every_run_is_saved(bench: Path) -> None:
    files = sorted(p.relative_to(bench / "runs").as_posix() for p in (bench / "runs").rglob("*.json"))
    expected = [f"{TASK}/{a}/{STEPS if ALGOS[a].trains else 0}/seed{s}.json" for a in ALGOS for s in (0, 1)]
    assert files == sorted(expected)
    for algo in ("ippo", "ippo_per_type", "mappo", "happo"):
        record = load_run(bench, Job(TASK, algo, 0, STEPS))
        assert record is not None
        assert record["train_env_steps"] == STEPS
        assert record["train_env_steps_per_s"] > 0
        assert record["config"]["num_envs"] == 64
        assert record["versions"]["torch"].startswith("2.")
        assert sorted({e["env_steps"] for e in record["evals"]}) == [0, STEPS]
        assert {e["policy"] for e in record["evals"]} == {"sampled", "greedy"}
        assert weights_path(bench, Job(TASK, algo, 0, STEPS)).stat().st_size > 1000


def test_episodes_are_json_lines(bench: Path) -> None:
    lines = (bench / "episodes.jsonl").read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    assert all(set(r) == EPISODE_KEYS for r in rows)
    # evaluations x policies: random and the reference policies once, sampled only; the
    # learners twice, sampled and greedy
    per_run = {"random": 1, "leave": 1, "planner": 1, "tabular_q": 4}
    per_run |= {"ippo": 4, "ippo_per_type": 4, "mappo": 4, "happo": 4}
    episodes = TASKS[TASK].eval_episodes
    assert len(rows) == 2 * episodes * sum(per_run.values())
    for row in rows:
        assert 0.0 <= row["rescue_rate"] <= 1.0
        assert 1 <= row["makespan"] <= TASKS[TASK].train_scenario().max_cycles


def test_summary_report_and_curves(bench: Path) -> None:
    summary = json.loads((bench / "summary.json").read_text())
    assert sorted(r["algo"] for r in summary) == sorted(ALGOS)
    for row in summary:
        assert row["seeds"] == [0, 1]
        for metric in ("return", "discounted_return", "rescue_rate", "success_rate", "makespan"):
            cell = row["sampled"][metric]
            assert cell["low"] <= cell["iqm"] <= cell["high"]
        assert (row["greedy"] is None) == (not ALGOS[row["algo"]].trains and row["algo"] != "tabular_q")
    by_algo = {r["algo"]: r for r in summary}
    assert by_algo["random"]["vs_random"] == dict.fromkeys(
        ("return", "rescue_rate", "success_rate"), "reference"
    )
    planner = by_algo["planner"]
    assert planner["normalised_rescue"]["sampled"]["iqm"] == pytest.approx(1.0)
    assert by_algo["random"]["normalised_rescue"]["sampled"]["iqm"] == pytest.approx(0.0)
    goal = json.loads((bench / "goal.json").read_text())
    assert set(goal["tasks"]) == {TASK}
    assert goal["goal"] == {
        "normalised_rescue": 0.5,
        "tasks_normalised": 7,
        "tasks_success": 3,
        "tasks_separating": 2,
    }
    report = (bench / "report.md").read_text()
    for algo in ALGOS:
        assert f"\n| {algo} | 2 |" in report
    assert (bench / "curves" / f"{TASK}.png").stat().st_size > 1000
    # The watched run: the median seed of the deep learner with the best normalised rescue.
    assert (bench / "gifs" / f"{TASK}.gif").stat().st_size > 1000
    assert f"![the median run of the best deep learner](gifs/{TASK}.gif)" in report


def test_the_watched_run_is_the_median_seed_of_the_best_deep_learner() -> None:
    from baselines.benchmark.watch import watched_run

    def run(algo: str, seed: int, ret: float) -> dict:
        return {
            "task": {"name": "t"},
            "algo": algo,
            "seed": seed,
            "evals": [
                {
                    "env_steps": 10,
                    "policy": "sampled",
                    "return": ret,
                    "discounted_return": 0.0,
                    "rescue_rate": 0.5,
                    "success": False,
                    "makespan": 5,
                }
            ],
        }

    def row(algo: str, norm: float | None, ret: float) -> dict:
        cell = {"iqm": ret, "low": ret, "high": ret}
        return {
            "task": "t",
            "algo": algo,
            "sampled": {"return": cell},
            "normalised_rescue": {"sampled": None if norm is None else {"iqm": norm}},
        }

    runs = [run("ippo", s, r) for s, r in enumerate((5.0, 1.0, 3.0, 9.0))] + [run("mappo", 0, 100.0)]
    rows = [row("ippo", 0.8, 4.0), row("mappo", 0.2, 100.0), row("random", 0.0, -9.0)]
    assert watched_run(rows, runs, "t")["seed"] == 2  # returns 1, 3, 5, 9: the lower middle one
    rows = [row("ippo", None, 4.0), row("mappo", None, 100.0)]  # no normalised score: by return
    assert watched_run(rows, runs, "t")["algo"] == "mappo"
    assert watched_run(rows, runs, "other") is None


def test_a_second_call_trains_nothing(bench: Path, capsys: pytest.CaptureFixture[str]) -> None:
    stamps = {p: p.stat().st_mtime_ns for p in (bench / "runs").rglob("*.json")}
    argv = ["--tasks", TASK, "--algos", ",".join(ALGOS), "--seeds", "2", "--steps", str(STEPS)]
    assert main([*argv, "--out", str(bench), "--no-progress"]) == 0
    assert "16 runs: 16 saved" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in (bench / "runs").rglob("*.json")} == stamps


def test_a_run_depends_only_on_its_seed(bench: Path) -> None:
    # Trained here in this process; saved above by a worker process.
    for algo in ("ippo", "happo"):
        job = Job(TASK, algo, 1, STEPS)
        saved = load_run(bench, job)
        assert saved is not None
        assert run_job(job)["evals"] == saved["evals"]


def test_ray_backend_gives_the_local_results(bench: Path, tmp_path: Path) -> None:
    pytest.importorskip("ray")
    argv = ["--tasks", TASK, "--algos", "random,ippo", "--seeds", "1", "--steps", str(STEPS)]
    assert main([*argv, "--out", str(tmp_path), "--jobs", "2", "--backend", "ray", "--no-progress"]) == 0
    for job in (Job(TASK, "random", 0, 0), Job(TASK, "ippo", 0, STEPS)):
        ray_run, local = load_run(tmp_path, job), load_run(bench, job)
        assert ray_run is not None
        assert local is not None
        assert ray_run["evals"] == local["evals"]


def test_global_state_fallback_matches_the_env_state() -> None:
    scn = TASKS["corridor"].train_scenario()
    venv = RescueVectorEnv(scn, 2, obs_mode="grid", seed=0)
    obs, infos = venv.reset(seed=0)
    env = rescue_v0.parallel_env(scn, obs_mode="grid")
    env.reset(seed=0)
    expected = np.asarray(env.state(), np.float32).reshape(-1)
    state = global_state(venv, obs, infos["active"])
    assert state.shape == (2, expected.size)
    np.testing.assert_array_equal(state[0], expected)
    np.testing.assert_array_equal(state[1], expected)


def test_an_interval_depends_only_on_its_scores() -> None:
    scores = [3.0, -1.0, 7.5, 2.0, 11.0, 0.5, 4.0, 6.0]
    # numpy's global generator, the one rliable draws from: left as it was, and its state
    # does not matter
    np.random.seed(123)  # noqa: NPY002
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    first = iqm_interval(scores)
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    np.random.rand(5)  # noqa: NPY002
    assert iqm_interval(scores) == first
    point, low, high = first
    assert point == 3.75  # the mean of the middle half: 2, 3, 4, 6
    assert low < point < high
