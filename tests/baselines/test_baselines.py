"""The baselines: the Q-learner against exact value iteration, two independent learners, the
statistics helpers, and every CLI end to end (outputs, resume, kill and resume, determinism)."""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from baselines.cli import parse_seeds
from baselines.paper.experiments import build_specs
from baselines.tabular.backends import BackendOptions, get_backend, run_spec
from baselines.tabular.qlearning import QConfig, greedy_rollout, train
from baselines.tabular.runs import RunSpec
from baselines.tabular.stats import diff_ci, mean_ci, normal_quantile, t_quantile, wilson_ci
from baselines.tabular.vector_qlearning import VECTOR
from hadq_env import Event, Scenario
from hadq_env.core import World, reset, step
from tests.baselines.helpers import run_command

ROOT = Path(__file__).resolve().parents[2]

# ---------------------------------------------------------------- the learner vs value iteration

ONE_AGENT_MAPS = {
    # non-square, one own target that is worth a detour only via the top row
    "target": ("H.h#.\n.#...\n...#@\n", "position_targets"),
    # no target: the tabular position state is exactly Markov
    "maze": ("H...\n.##.\n.#..\n...@\n", "position"),
}


def exact_q(scenario: Scenario, gamma: float, obs_mode: str) -> dict[int, list[float]]:
    """Q* of the single-agent MDP over the learner's state, built from the core's rules on
    copies of states, by value iteration to convergence (the horizon is ignored: the learner
    bootstraps at truncation, so it estimates the infinite-horizon values)."""
    world = World.from_scenario(scenario)

    def key(s: object) -> int:
        pos, present = s.pos[0], s.present  # type: ignore[attr-defined]
        return pos + world.n_cells * present if obs_mode == "position_targets" else pos

    start = reset(world)
    model: dict[int, list[tuple[float, bool, int]]] = {}
    frontier = [start]
    seen = {key(start)}
    while frontier:
        s = frontier.pop()
        model[key(s)] = []
        for a in range(world.n_actions):
            nxt = s.copy()
            rewards, terminated, _ = step(world, nxt, [a])
            model[key(s)].append((rewards[0], terminated[0], key(nxt)))
            if not terminated[0] and key(nxt) not in seen:
                seen.add(key(nxt))
                frontier.append(nxt)
    q = {k: [0.0] * world.n_actions for k in model}
    for _ in range(10_000):
        new = {
            k: [r + (0.0 if done else gamma * max(q[k2])) for r, done, k2 in row] for k, row in model.items()
        }
        delta = max(abs(a - b) for k in q for a, b in zip(q[k], new[k], strict=True))
        q = new
        if delta < 1e-12:
            break
    return q


@pytest.mark.parametrize("name", sorted(ONE_AGENT_MAPS))
def test_learner_reaches_the_optimal_greedy_policy(name: str) -> None:
    text, obs_mode = ONE_AGENT_MAPS[name]
    scenario = Scenario.from_ascii(text, max_cycles=60)
    config = QConfig(alpha=0.5, obs_mode=obs_mode)
    q_star = exact_q(scenario, config.gamma, obs_mode)
    trained = train(scenario, config, seed=3, episodes=400)
    table = trained.q_tables[0]
    world = World.from_scenario(scenario)
    s = reset(world)
    start_key = s.pos[0] + (world.n_cells * s.present if obs_mode == "position_targets" else 0)
    assert table[start_key].max() == pytest.approx(max(q_star[start_key]), abs=0.5)
    # Follow the learned greedy policy: every action must be optimal under Q*, until the exit.
    while s.active[0]:
        k = s.pos[0] + (world.n_cells * s.present if obs_mode == "position_targets" else 0)
        a = int(np.argmax(table[k]))
        assert q_star[k][a] >= max(q_star[k]) - 1e-9, (k, a, q_star[k])
        step(world, s, [a])
    assert s.events[0] == Event.EXIT
    rollout = greedy_rollout(scenario, trained.q_tables, config)
    assert rollout.events[0][-1] == Event.EXIT
    assert len(rollout.trajectory[0]) == rollout.length + 1
    if name == "target":
        assert Event.CLEAR in rollout.events[0]  # the optimal plan takes the target


TWO_AGENT_MAP = """
H.h..
.##..
....@
.##..
M.m..
"""


def test_two_independent_learners_clear_their_own_targets_and_exit() -> None:
    scenario = Scenario.from_ascii(TWO_AGENT_MAP, max_cycles=50)
    config = QConfig(alpha=0.5)
    trained = train(scenario, config, seed=0, episodes=300)
    rollout = greedy_rollout(scenario, trained.q_tables, config)
    world = World.from_scenario(scenario)
    assert trained.agents == ["H_0", "M_0"]
    for i, own in enumerate("hm"):
        cells, events = rollout.trajectory[i], rollout.events[i]
        cleared = [cells[k + 1] for k, e in enumerate(events) if e == Event.CLEAR]
        kinds = [world.kinds[world.target_kind[world.target_at[r * world.cols + c]]] for r, c in cleared]
        assert kinds == [own]
        assert events[-1] == Event.EXIT
        assert cells[-1] == (2, 4)


def test_same_seed_same_result_other_seed_other_result() -> None:
    scenario = Scenario.from_ascii(TWO_AGENT_MAP, max_cycles=50)
    a = train(scenario, QConfig(), seed=5, episodes=30)
    b = train(scenario, QConfig(), seed=5, episodes=30)
    c = train(scenario, QConfig(), seed=6, episodes=30)
    assert a.totals == b.totals
    assert a.lengths == b.lengths
    assert all(np.array_equal(x, y) for x, y in zip(a.q_tables, b.q_tables, strict=True))
    assert a.totals != c.totals


def _replay(scenario: Scenario, choose: object, episodes: int) -> tuple[list[float], list[int]]:
    """Totals and lengths of episodes played on the core with ``choose(agent) -> action``."""
    world = World.from_scenario(scenario)
    totals, lengths = [], []
    for _ in range(episodes):
        s = reset(world)
        total, n = 0.0, 0
        while any(s.active):
            actions = [choose(i) if s.active[i] else 0 for i in range(world.n_agents)]  # type: ignore[operator]
            rewards, _, _ = step(world, s, actions)
            total += sum(rewards)
            n += 1
        totals.append(total)
        lengths.append(n)
    return totals, lengths


def test_training_totals_are_the_env_rewards_summed_over_agents() -> None:
    """With epsilon=1 every action is uniformly random: each live agent (in agent order) draws
    two uniforms per step, the second picking the action. A replay on the core with the same
    stream must give the same per-episode totals and lengths."""
    scenario = Scenario.from_ascii(TWO_AGENT_MAP, max_cycles=30)
    trained = train(scenario, QConfig(epsilon=1.0), seed=1, episodes=5)
    rng = np.random.default_rng(1)
    stream = iter(rng.random(100_000).tolist())

    def choose(i: int) -> int:
        next(stream)
        return int(next(stream) * 4)

    totals, lengths = _replay(scenario, choose, 5)
    assert trained.lengths == lengths
    assert trained.totals == totals


def test_greedy_rollout_breaks_ties_to_the_lowest_action() -> None:
    """Zero tables: every agent always picks action 0 (up), deterministically."""
    scenario = Scenario.from_ascii(TWO_AGENT_MAP, max_cycles=7)
    zeros = [np.zeros((scenario.parsed.rows * scenario.parsed.cols, 4)) for _ in range(2)]
    rollout = greedy_rollout(scenario, zeros, QConfig())
    totals, lengths = _replay(scenario, lambda i: 0, 1)
    assert rollout.length == lengths[0] == 7
    assert rollout.total == totals[0]
    assert rollout.events[0] == [Event.BUMP] * 7  # H_0 starts in the top row
    assert rollout.trajectory[1][:4] == [(4, 0), (3, 0), (2, 0), (1, 0)]


@pytest.mark.parametrize("at", [4, 6])
def test_greedy_rollout_moves_a_joiner_only_from_when_it_is_on_the_grid(at: int) -> None:
    """3 x 7, zero tables (every agent picks up): H_1 joins at (0, 6) at the end of step
    ``at`` of 5. Joining at step 4 it acts once, a bump; its join due at step 6 never comes."""
    join = {"kind": "join", "agent_type": "H", "at": at, "cell": [0, 6]}
    scenario = Scenario.from_ascii("H.h..#.\n.#...m.\nM.....@\n", max_cycles=5, events=(join,))
    zeros = [np.zeros((21, 4)) for _ in range(3)]
    rollout = greedy_rollout(scenario, zeros, QConfig())
    assert rollout.length == 5
    assert rollout.trajectory[0] == [(0, 0)] * 6  # H_0 bumps into the top border
    assert rollout.events[0] == [Event.BUMP] * 5
    # M_0 steps up (away from the exit: -1 - 1) and then collides with H_0 (-10) four times.
    assert rollout.trajectory[1] == [(2, 0)] + [(1, 0)] * 5
    assert rollout.events[1] == [Event.MOVE] + [Event.COLLISION] * 4
    if at == 4:
        assert rollout.trajectory[2] == [(0, 6), (0, 6)]
        assert rollout.events[2] == [Event.BUMP]
        assert rollout.total == 5 * -50 - 2 - 4 * 10 - 50
    else:
        assert rollout.trajectory[2] == rollout.events[2] == []
        assert rollout.total == 5 * -50 - 2 - 4 * 10


def test_config_is_validated() -> None:
    with pytest.raises(ValueError, match="alpha"):
        QConfig(alpha=0.0)
    with pytest.raises(ValueError, match="obs_mode"):
        QConfig(obs_mode="flat")
    with pytest.raises(ValueError, match="episodes"):
        train(Scenario.from_ascii(TWO_AGENT_MAP), QConfig(), seed=0, episodes=0)


# ---------------------------------------------------------------- statistics and CLI helpers


@pytest.mark.parametrize(("df", "q"), [(1, 12.7062), (2, 4.3027), (4, 2.7764), (9, 2.2622), (19, 2.0930)])
def test_t_quantile_matches_tables(df: int, q: float) -> None:
    assert t_quantile(0.975, df) == pytest.approx(q, abs=1e-4)
    assert t_quantile(0.025, df) == pytest.approx(-q, abs=1e-4)


def test_intervals() -> None:
    iv = mean_ci([1.0, 2.0, 3.0])
    assert iv.mean == 2.0
    assert iv.hi - iv.mean == pytest.approx(4.3027 * 1.0 / np.sqrt(3), abs=1e-3)
    d = diff_ci([10.0, 11.0, 12.0, 13.0], [0.0, 1.0, 2.0, 3.0])
    assert d.mean == 10.0
    assert d.lo > 0


def test_normal_quantile() -> None:
    assert normal_quantile(0.975) == pytest.approx(1.959963984540054, abs=1e-12)
    assert normal_quantile(0.5) == pytest.approx(0.0, abs=1e-12)
    assert normal_quantile(0.05) == pytest.approx(-1.6448536269514722, abs=1e-12)


def test_wilson_interval_of_rates() -> None:
    # 2 successes in 10 trials: the textbook Wilson 95% interval (0.0567, 0.5098).
    iv = wilson_ci([1.0, 1.0] + [0.0] * 8)
    assert (iv.mean, iv.n) == (0.2, 10)
    assert iv.lo == pytest.approx(0.0566821514544, abs=1e-12)
    assert iv.hi == pytest.approx(0.5098375284634, abs=1e-12)
    # A rescue rate of 0.10 at 2 seeds: the t interval is [-1.17, 1.37]; Wilson stays in [0, 1].
    iv = wilson_ci([0.2, 0.0])
    assert iv.mean == pytest.approx(0.1)
    assert iv.lo == pytest.approx(0.0047463852045, abs=1e-12)
    assert iv.hi == pytest.approx(0.7213494327902, abs=1e-12)
    assert mean_ci([0.2, 0.0]).lo < 0 < iv.lo
    # All zeros, all ones: one end at the bound, the other z^2 / (n + z^2) away.
    z2 = 1.959963984540054**2
    iv = wilson_ci([0.0] * 10)
    assert (iv.lo, iv.hi) == (0.0, pytest.approx(z2 / (10 + z2), abs=1e-12))
    iv = wilson_ci([1.0])
    assert (iv.lo, iv.hi) == (pytest.approx(1 - z2 / (1 + z2), abs=1e-12), 1.0)
    for bad in ([], [1.5], [-0.1, 0.5]):
        with pytest.raises(ValueError, match="wilson_ci"):
            wilson_ci(bad)


def test_parse_seeds() -> None:
    assert parse_seeds("3") == [0, 1, 2]
    assert parse_seeds("4,7") == [4, 7]
    assert parse_seeds("7,") == [7]
    assert parse_seeds("2-4") == [2, 3, 4]
    for bad in ("0", "a", "1,1", "-3"):
        with pytest.raises(argparse.ArgumentTypeError, match=r"at least 1|expected a count|distinct"):
            parse_seeds(bad)


def test_help_text_comes_from_the_dataclass_docstrings(capsys: pytest.CaptureFixture[str]) -> None:
    run_command("experiment1", ["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--alpha ALPHA learning rate (paper: 0.01) (default: 0.01)" in text
    assert "--obs-mode OBS_MODE tabular state" in text


TABULAR_COMMANDS = (
    "experiment1",
    "experiment2",
    "experiment3",
    "reproduce",
    "sensitivity",
    "scale",
    "dynamic",
    "ordered",
    "all",
)


def _help(module: str, capsys: pytest.CaptureFixture[str]) -> str:
    run_command(module, ["--help"])
    return capsys.readouterr().out


def _options(text: str) -> dict[str, str]:
    """``--flag`` -> its help text (joined over lines), from an argparse ``--help``."""
    body = text.split("options:", 1)[1].split("\n\n")
    options: dict[str, str] = {}
    flag = None
    for block in body:
        for line in block.splitlines():
            match = re.match(r"^  (--[\w-]+)(?: [A-Z_{},]+| \{[^}]*\})?\s*(.*)$", line)
            if match and match.group(1) != "--help":
                flag = match.group(1)
                options[flag] = match.group(2)
            elif line.startswith("      ") and flag is not None:
                options[flag] += " " + line.strip()
            else:
                flag = None
    return {k: " ".join(v.split()) for k, v in options.items()}


@pytest.mark.parametrize("command", TABULAR_COMMANDS)
def test_help_shows_every_default_in_plain_text(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    text = _help(command, capsys)
    assert not re.search(r":(data|func|class|mod|meth):|``", text), text
    options = _options(text)
    assert {"--seeds", "--episodes", "--out", "--jobs", "--backend"} <= set(options)
    for flag, help_text in options.items():
        assert "(default: " in help_text, f"{command} {flag}: {help_text!r}"


@pytest.mark.parametrize(
    ("command", "seeds", "episodes"),
    [
        ("reproduce", "20", "3000"),
        ("sensitivity", "10", "3000"),
        ("scale", "5", "1000"),
        ("ordered", "5", "2000"),
    ],
)
def test_help_states_the_defaults_the_command_runs_with(
    command: str, seeds: str, episodes: str, capsys: pytest.CaptureFixture[str]
) -> None:
    options = _options(_help(command, capsys))
    assert options["--seeds"].endswith(f"(default: {seeds})")
    assert options["--episodes"].endswith(f"(default: {episodes})")


def test_all_help_says_each_commands_own_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    text = _help("all", capsys)
    options = _options(text)
    assert options["--seeds"].endswith("(default: each command's own, below)")
    assert options["--episodes"].endswith("(default: each command's own, below)")
    table = text.split("each command's own defaults (an option left out takes them):\n", 1)[1]
    assert [line.split() for line in table.strip().splitlines()] == [
        ["reproduce", "--seeds", "20", "--episodes", "3000"],
        ["sensitivity", "--seeds", "10", "--episodes", "3000"],
        ["scale", "--seeds", "5", "--episodes", "1000"],
        ["dynamic", "--seeds", "10", "--episodes", "3000"],
        ["ordered", "--seeds", "5", "--episodes", "2000"],
    ]


@pytest.mark.parametrize(
    ("command", "args", "message"),
    [
        ("experiment1", ["--seeds", "0"], "argument --seeds: a count must be at least 1, got '0'"),
        ("scale", ["--seeds", "0"], "argument --seeds: a count must be at least 1, got '0'"),
        ("all", ["--seeds", "0"], "argument --seeds: a count must be at least 1, got '0'"),
        ("experiment2", ["--episodes", "0"], "argument --episodes: must be at least 1, got '0'"),
        ("sensitivity", ["--jobs", "-2"], "argument --jobs: must be at least 1, got '-2'"),
        ("dynamic", ["--eval-episodes", "0"], "argument --eval-episodes: must be at least 1, got '0'"),
        (
            "experiment3",
            ["--targets", "0,2"],
            "argument --targets: every count must be at least 1, got '0,2'",
        ),
        ("ordered", ["--episodes", "x"], "argument --episodes: expected an integer of at least 1, got 'x'"),
    ],
)
def test_a_bad_count_is_a_usage_error_saying_at_least_1(
    command: str, args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """argparse's usage error (exit status 2) with the message, before anything is trained."""
    with pytest.raises(SystemExit) as stop:
        run_command(command, [*args, "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_bad_count_prints_no_traceback(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "baselines.experiment1", "--seeds", "0", "--out", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.splitlines()[-1] == (
        "python -m baselines.experiment1: error: argument --seeds: a count must be at least 1, got '0'"
    )
    assert "Traceback" not in proc.stderr


def test_progress_to_a_pipe_is_a_plain_line_per_tenth(tmp_path: Path) -> None:
    """Not a terminal (a log file, CI): no bar redrawn with carriage returns, but one line
    per tenth of the episodes and a last one naming the last run."""
    args = ["--seeds", "1", "--episodes", "10", "--targets", "2", "--jobs", "1", "--backend", "scalar"]
    proc = subprocess.run(
        [sys.executable, "-m", "baselines.reproduce", *args, "--out", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "\r" not in proc.stderr
    prog = "python -m baselines.reproduce"
    lines = proc.stderr.splitlines()
    assert len(lines) == 11, proc.stderr
    for tenth, line in enumerate(lines[:10], start=1):
        eta = r", ETA \d+\.\d s" if tenth < 10 else ""
        runs = r"( \(\d/3 runs, last experiment\d/[\w-]+/seed-0\))?"
        pattern = rf"{prog}: {tenth * 10}% {tenth * 3}/30 episodes, \d+\.\d s{eta}{runs}"
        assert re.fullmatch(pattern, line), line
    assert re.fullmatch(
        rf"{prog}: done, 30/30 episodes in \d+\.\d s \(3/3 runs, last experiment3/targets-2/seed-0\)",
        lines[10],
    )
    assert proc.stdout.splitlines()[0] == f"{prog}: 3 runs, 0 already in {tmp_path}, 3 to train"


def test_progress_on_a_terminal_is_tqdm_and_no_progress_shows_nothing() -> None:
    import io

    from tqdm import tqdm

    from baselines.progress import PlainProgress, progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    assert isinstance(progress(10, unit="episode", label="x", stream=Terminal()), tqdm)
    assert isinstance(progress(10, unit="episode", label="x", stream=io.StringIO()), PlainProgress)
    quiet = io.StringIO()
    with progress(10, unit="episode", label="x", disable=True, stream=quiet) as bar:
        bar.update(10)
    assert quiet.getvalue() == ""
    plain = io.StringIO()
    with progress(4, unit="step", label="x", stream=plain) as bar:
        bar.update(3)  # 75%: the line of the seventh tenth, one line for the tenths crossed
        bar.set_postfix_str("last a")
        bar.update(1)
    assert [re.sub(r"\d+\.\d s", "T", line) for line in plain.getvalue().splitlines()] == [
        "x: 75% 3/4 steps, T, ETA T",
        "x: 100% 4/4 steps, T (last a)",
        "x: done, 4/4 steps in T (last a)",
    ]


# ---------------------------------------------------------------- CLIs end to end

TINY = ["--episodes", "20", "--seeds", "2", "--jobs", "1", "--no-progress"]


def _run_files(out: Path) -> dict[str, int]:
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in sorted((out / "runs").rglob("*.json"))}


EXPECTED = {
    "experiment1": ["csv/experiment1_homogeneous_totals.csv", "fig6_learning_curves.png"],
    "experiment2": ["csv/experiment2_heterogeneous_totals.csv", "fig6_learning_curves.png", "fig3_plan.png"],
    "experiment3": [
        "csv/experiment3_targets-2_totals.csv",
        "csv/experiment3_targets-6_totals.csv",
        "fig7_reward_per_target.png",
    ],
}
EXPECTED["reproduce"] = sorted({f for files in EXPECTED.values() for f in files})


@pytest.mark.parametrize("module", ["experiment1", "experiment2", "experiment3", "reproduce"])
def test_cli_writes_every_output_and_resumes(
    module: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [*TINY, "--out", str(tmp_path)]
    if module in ("experiment3", "reproduce"):
        args += ["--targets", "2,6"]
    run_command(module, args)
    first = capsys.readouterr().out
    n_runs = {"experiment1": 2, "experiment2": 2, "experiment3": 4, "reproduce": 8}[module]
    assert f"trained {n_runs} runs, reused 0" in first
    for name in [*EXPECTED[module], "csv/greedy.csv", "report.md"]:
        assert (tmp_path / name).is_file(), name
    runs = _run_files(tmp_path)
    assert len(runs) == n_runs
    report = (tmp_path / "report.md").read_text()
    assert "## The paper's claims, tested here" in report
    if module == "reproduce":
        assert "not evaluated" not in report  # all three claims tested
        assert "(a) homogeneous accumulates faster early" in report

    # Every run file carries its provenance, and the CSV holds exactly the runs' totals.
    for rel in runs:
        data = json.loads((tmp_path / rel).read_text())
        assert Scenario.from_toml(data["spec"]["scenario_toml"]).to_toml() == data["spec"]["scenario_toml"]
        assert data["spec"]["config"] == QConfig().to_dict()
        assert data["spec"]["episodes"] == 20
        assert set(data["meta"]["versions"]) == {"hadq-env", "pettingzoo", "gymnasium", "numpy", "python"}
        assert data["meta"]["git_commit"]
        assert len(data["result"]["totals"]) == 20
    experiment = "experiment1" if module in ("experiment1", "reproduce") else None
    if experiment:
        with (tmp_path / "csv/experiment1_homogeneous_totals.csv").open() as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == ["episode", "seed_0", "seed_1"]
        assert len(rows) == 21
        seed1 = next(json.loads((tmp_path / r).read_text()) for r in runs if "homogeneous/seed-1_" in r)
        assert [float(row[2]) for row in rows[1:]] == seed1["result"]["totals"]

    # A second call trains nothing and leaves every run file untouched.
    run_command(module, args)
    second = capsys.readouterr().out
    assert f"trained 0 runs, reused {n_runs}" in second
    assert _run_files(tmp_path) == runs
    # Other settings are other runs, never mistaken for these.
    if module == "experiment1":
        run_command(module, [*args, "--alpha", "0.2"])
        assert "trained 2 runs, reused 0" in capsys.readouterr().out
        run_command(module, [*args, "--force"])
        assert "trained 2 runs, reused 0" in capsys.readouterr().out
        assert _run_files(tmp_path).keys() == {**runs, **_run_files(tmp_path)}.keys()


def _results(out: Path) -> dict[str, object]:
    return {rel: json.loads((out / rel).read_text())["result"] for rel in _run_files(out)}


def test_killed_call_resumes_to_the_same_results_as_an_uninterrupted_one(tmp_path: Path) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    base = [
        sys.executable,
        "-m",
        "baselines.experiment2",
        "--episodes",
        "300",
        "--seeds",
        "6",
        "--no-progress",
    ]
    killed = tmp_path / "killed"
    proc = subprocess.Popen([*base, "--jobs", "1", "--out", str(killed)], cwd=ROOT, env=env)
    try:
        while proc.poll() is None and not list((killed / "runs").rglob("*.json")):
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    partial = _run_files(killed)
    assert 1 <= len(partial) <= 6
    subprocess.run([*base, "--jobs", "1", "--out", str(killed)], cwd=ROOT, env=env, check=True)
    assert len(_run_files(killed)) == 6
    for rel, mtime in partial.items():
        assert _run_files(killed)[rel] == mtime  # finished before the kill: not retrained
    straight = tmp_path / "straight"
    subprocess.run([*base, "--jobs", "2", "--out", str(straight)], cwd=ROOT, env=env, check=True)
    assert _results(killed) == _results(straight)  # bitwise, whatever --jobs


def _descendants(pid: int) -> set[int]:
    """Live (not zombie) processes below ``pid``, from ``/proc``."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z":
            parents[int(stat.parent.name)] = int(fields[1])
    found: set[int] = set()
    todo = [pid]
    while todo:
        parent = todo.pop()
        children = {p for p, pp in parents.items() if pp == parent}
        found |= children
        todo += children
    return found


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(p)
    return alive


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_exit_when_the_command_is_killed(tmp_path: Path) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "baselines.experiment3", "--backend", "scalar", "--jobs", "2"]
    args = ["--seeds", "4", "--episodes", "100000", "--targets", "2", "--no-progress", "--out", str(tmp_path)]
    proc = subprocess.Popen([*cmd, *args], cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        workers: set[int] = set()
        while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            workers = {
                p for p in _descendants(proc.pid) if b"spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes()
            }
        assert len(workers) >= 2, "the pool's workers did not start"
        below = _descendants(proc.pid)  # the workers and multiprocessing's resource tracker
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    deadline = time.monotonic() + 10
    while _alive(below) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _alive(below) == set()


def test_progress_counts_episodes_while_a_batch_trains() -> None:
    """The batched learner reports episodes as they end, before its batch's results exist."""
    specs = build_specs("experiment3", [0, 1, 2], 12, QConfig(), targets=[2, 3])
    seen: list[int] = []
    before_first_result: list[int] = []
    for _ in VECTOR.run(specs, BackendOptions(jobs=1, progress=seen.append)):
        before_first_result = before_first_result or list(seen)
    assert sum(seen) == 6 * 12
    assert before_first_result == seen  # one batch: every count came during its training
    assert len(seen) > 1
    assert max(seen) <= 6


def test_progress_counts_every_episode_through_the_pool() -> None:
    specs = build_specs("experiment2", [0, 1, 2], 15, QConfig())
    seen: list[int] = []
    results = dict(get_backend("scalar").run(specs, BackendOptions(jobs=2, progress=seen.append)))
    assert len(results) == 3
    assert sum(seen) == 3 * 15


def test_the_progress_bar_counts_training_episodes(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    run_command("experiment1", ["--episodes", "20", "--seeds", "2", "--jobs", "1", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert "40/40" in err
    assert "episode" in err
    assert "2/2 runs, last experiment1/homogeneous/seed-1" in err


def test_build_specs_experiment3_layout_follows_the_seed() -> None:
    specs = build_specs("experiment3", [0, 1], 5, QConfig(), targets=[4])
    assert [s.key for s in specs] == ["targets-4", "targets-4"]
    layouts = [Scenario.from_toml(s.scenario_toml) for s in specs]
    assert [sc.layout_seed for sc in layouts] == [0, 1]
    assert layouts[0].parsed.targets != layouts[1].parsed.targets
    result = run_spec(RunSpec("experiment3", "targets-4", specs[0].scenario_toml, 0, QConfig(), 5))
    assert len(result.totals) == 5
    assert len(result.greedy_events) == 2


# ---------------------------------------------------------------- the claim tests of the report


def _synthetic(
    experiment: str, seeds: list[int], totals: object, greedy: object
) -> list[tuple[RunSpec, object]]:
    from baselines.tabular.runs import RunResult

    out = []
    for spec in build_specs(experiment, seeds, 20, QConfig(), targets=[2, 4, 6, 8]):
        n = int(spec.key.split("-")[1]) if spec.key.startswith("targets-") else 0
        world = World.from_scenario(spec.scenario())
        starts = [divmod(c, world.cols) for c in world.starts]
        result = RunResult(
            totals=[float(t) for t in totals(spec.seed)],  # type: ignore[operator]
            lengths=[10] * 20,
            greedy_total=float(greedy(spec.seed, n)),  # type: ignore[operator]
            greedy_length=1,
            greedy_trajectory=[[s] for s in starts],
            greedy_events=[[] for _ in starts],
            agents=list(spec.scenario().agent_ids),
        )
        out.append((spec, result))
    return out


def _claims(tmp_path: Path, exp1: object, exp2: object, per_target: dict[int, float]) -> dict[str, str]:
    from baselines.paper.report import write_outputs

    seeds = [0, 1, 2, 3]
    results: dict[str, dict[str, list[tuple[RunSpec, object]]]] = {
        "experiment1": {"homogeneous": _synthetic("experiment1", seeds, exp1, lambda s, n: 0)},
        "experiment2": {"heterogeneous": _synthetic("experiment2", seeds, exp2, lambda s, n: 0)},
        "experiment3": {},
    }
    for spec, r in _synthetic("experiment3", seeds, lambda s: [0] * 20, lambda s, n: n * (per_target[n] + s)):
        results["experiment3"].setdefault(spec.key, []).append((spec, r))
    write_outputs(tmp_path, results, call={"command": "test"}, metas=[])  # type: ignore[arg-type]
    lines = (tmp_path / "report.md").read_text().splitlines()
    rows = [line.strip("| ").split(" | ") for line in lines if line.startswith("| (")]
    return {row[0][:3]: row[2] for row in rows}


def test_report_claims_hold_when_the_data_say_so(tmp_path: Path) -> None:
    # K = 2 of 20 episodes: experiment 1 leads early, experiment 2 leads late; peak at 6.
    claims = _claims(
        tmp_path,
        lambda s: [50 + s] * 2 + [10 + s] * 18,
        lambda s: [0 + s] * 2 + [30 + s] * 18,
        {2: 14, 4: 19, 6: 30, 8: 15},
    )
    assert claims == {"(a)": "**holds**", "(b)": "**holds**", "(c)": "**holds**"}
    for name in ("fig6_learning_curves.png", "fig3_plan.png", "fig7_reward_per_target.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_report_claims_fail_when_the_data_say_so(tmp_path: Path) -> None:
    claims = _claims(
        tmp_path,
        lambda s: [0 + s] * 20,
        lambda s: [50 + s] * 2 + [s] * 18,  # equal late: (b) not shown; exp2 leads early: (a) opposite
        {2: 40, 4: 19, 6: 20, 8: 15},  # peak at 2, far above 6
    )
    assert claims["(a)"].startswith("**opposite**")
    assert claims["(b)"].startswith("**not shown**")
    assert claims["(c)"] == "**does not hold**"


# ---------------------------------------------------------------- the backend interface


def test_a_registered_backend_plugs_into_the_scripts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A backend registered in BACKENDS gets the specs and its own CLI option, may yield in any
    order, and its runs are kept apart from the scalar learner's (another ``learner``)."""
    import types

    from baselines.tabular import backends

    seen: dict[str, object] = {}

    def run(specs: list[RunSpec], options: backends.BackendOptions) -> object:
        seen["options"] = options
        for spec in reversed(specs):
            yield spec, run_spec(spec)

    def add_arguments(parser: object) -> None:
        parser.add_argument("--fake-level", type=int, default=1)  # type: ignore[attr-defined]

    module = types.ModuleType("fake_backend_module")
    module.BACKEND = backends.Backend("fake", "fake-v1", run, add_arguments)  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "fake_backend_module", module)
    monkeypatch.setitem(backends.BACKENDS, "fake", "fake_backend_module:BACKEND")

    args = [*TINY, "--out", str(tmp_path)]
    run_command("experiment2", [*args, "--backend", "fake", "--fake-level", "3"])
    assert "trained 2 runs, reused 0" in capsys.readouterr().out
    options = seen["options"]
    assert isinstance(options, backends.BackendOptions)
    assert options.jobs == 1
    assert options.extra["fake_level"] == 3  # (other backends add their own options too)
    saved = [json.loads((tmp_path / r).read_text()) for r in _run_files(tmp_path)]
    assert {d["spec"]["learner"] for d in saved} == {"fake-v1"}
    assert {d["meta"]["backend"] for d in saved} == {"fake"}
    run_command("experiment2", [*args, "--backend", "scalar"])
    assert "trained 2 runs, reused 0" in capsys.readouterr().out  # not the fake learner's runs
    # Same computation, other learner name: the numbers agree run for run.
    by_seed: dict[tuple[str, int], list[float]] = {}
    for rel in _run_files(tmp_path):
        data = json.loads((tmp_path / rel).read_text())
        by_seed[(data["spec"]["learner"], data["spec"]["seed"])] = data["result"]["totals"]
    assert by_seed[("fake-v1", 0)] == by_seed[("scalar", 0)]
    assert by_seed[("fake-v1", 1)] == by_seed[("scalar", 1)]
