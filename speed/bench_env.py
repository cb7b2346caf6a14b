"""Measure the speed of hadq-env against its peers and two reference grids.

One command runs everything::

    python -m speed.bench_env                      # table + speed/results/bench.json
    python -m speed.bench_env --skip-reproduce --skip-scaling --reps 3
    python -m speed.bench_env --skip-reproduce --skip-scaling --reps 3 \
        --cases agents_parallel_2 agents_parallel_64 agents_vector_2x4096 agents_vector_64x128
    python -m speed.bench_env --check              # exit status 1 if a target ratio is missed

Every measurement runs in a fresh Python process (``--worker CASE``), repetitions are
interleaved (rep 1 of every case, then rep 2, ...) so that a change in machine load
hits all cases alike, and random actions are drawn before the clock starts. A case
steps its env for about ``--seconds`` and reports env-steps per second: one joint step
of one environment (all agents act once), so a vector env of E envs counts E per call.
The ``agents_`` cases also report agent-steps per second (env-steps times the agent
count, done agents included), the unit in which agent counts are compared.
Episodes reset inside the timed loop, as in training.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
POOL = 4096  # distinct random joint actions per case, cycled

CASES = [
    "parallel_position",
    "parallel_flat",
    "aec_flat",
    "vector_1",
    "vector_64",
    "vector_1024",
    "vector_4096",
    "lbforaging",
    "plain_python",
    "numpy_ref_4096",
]

# Agent scaling on one 32 x 32 map (see ``agents_scenario``), reported as agent-steps/s:
# the ParallelEnv with 2-64 agents, and the vector env with the same 8192 agent slots per
# ``step`` call spread over fewer, more crowded envs.
AGENT_SIDE = 32
AGENT_PARALLEL = (2, 4, 16, 64)
AGENT_VECTOR = ((2, 4096), (4, 2048), (16, 512), (64, 128))
AGENT_CASES = [f"agents_parallel_{n}" for n in AGENT_PARALLEL] + [
    f"agents_vector_{n}x{e}" for n, e in AGENT_VECTOR
]
CASES += AGENT_CASES
# The dynamic world (hadq_env/maps/aftershock.toml: debris, new victims, a late rescuer, a
# recall), fixed roster: the ParallelEnv, and the vector env that steps it env by env.
CASES += ["aftershock_parallel", "aftershock_vector_64"]
# The open, dynamic world against the paper's map, both fronts, ``position`` observations,
# timed over whole episodes: the level set (a new layout from hadq_env/maps/level_set.toml at
# every reset), the aftershock (world events; the fixed roster) and the flood (capabilities
# per type: terrain, a drone over walls, hidden victims, needs per type, team reward).
WORLDS = ("experiment2", "level_set", "aftershock", "flood")
WORLD_CASES = [f"world_{front}_{name}" for front in ("parallel", "vector") for name in WORLDS]
WORLD_ENVS = 4096
CASES += WORLD_CASES
# Capabilities per type (hadq_env/maps/flood.toml: terrain, a drone, hidden victims, needs per
# type, team reward): the ParallelEnv in the tabular ``position`` mode.
CASES += ["flood_parallel"]

# (name, numerator, denominator, target) -- the targets we hold the env to.
RATIOS = [
    ("ParallelEnv position / lb-foraging", "parallel_position", "lbforaging", 10.0),
    ("ParallelEnv position / plain-Python reference", "parallel_position", "plain_python", 0.5),
    ("ParallelEnv flat / lb-foraging", "parallel_flat", "lbforaging", 5.0),
    ("RescueVectorEnv 4096 position / numpy reference 4096", "vector_4096", "numpy_ref_4096", 0.5),
    (
        "RescueVectorEnv 64 agents x 128 / 2 x 4096, agent-steps",
        "agents_vector_64x128",
        "agents_vector_2x4096",
        0.5,
    ),
    ("ParallelEnv 64 agents / 2 agents, agent-steps", "agents_parallel_64", "agents_parallel_2", 1.0),
    (
        "RescueVectorEnv 4096 level_set / experiment2",
        "world_vector_level_set",
        "world_vector_experiment2",
        0.5,
    ),
    (
        "RescueVectorEnv 4096 aftershock / experiment2",
        "world_vector_aftershock",
        "world_vector_experiment2",
        0.1,
    ),
    ("ParallelEnv level_set / experiment2", "world_parallel_level_set", "world_parallel_experiment2", 0.7),
    ("ParallelEnv aftershock / experiment2", "world_parallel_aftershock", "world_parallel_experiment2", 0.25),
    ("ParallelEnv flood.toml position / experiment2 position", "flood_parallel", "parallel_position", 0.5),
]


def agents_per_env_step(case: str) -> int:
    """Agent slots stepped per env-step: the agent count of an ``agents_`` case, else 1
    (the other cases are compared in env-steps)."""
    if not case.startswith("agents_"):
        return 1
    return int(case.rsplit("_", 1)[1].split("x")[0])


# ---------------------------------------------------------------------- workers


def _time_dict_env(env: Any, seconds: float, seed: int) -> float:
    """Env-steps/s of a PettingZoo-style dict env (ParallelEnv API)."""
    env.reset(seed=seed)
    agents = list(env.possible_agents)
    n_actions = env.action_space(agents[0]).n
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, n_actions, (POOL, len(agents))).tolist()
    pool = [dict(zip(agents, row, strict=True)) for row in rows]
    steps = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for acts in pool:
            if not env.agents:
                env.reset()
            live = env.agents
            env.step(acts if len(live) == len(agents) else {a: acts[a] for a in live})
        steps += POOL
        now = time.perf_counter()
        if now >= deadline:
            return steps / (now - start)


def _time_aec(seconds: float, seed: int) -> float:
    """Env-steps/s of our AEC env: one env-step is one action of every agent."""
    from hadq_env import rescue_v0

    env = rescue_v0.env()
    env.reset(seed=seed)
    n_agents = len(env.possible_agents)
    rng = np.random.default_rng(seed)
    pool = rng.integers(0, 4, POOL).tolist()
    agent_steps = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for a in pool:
            if not env.agents:
                env.reset()
            agent = env.agent_selection
            done = env.terminations[agent] or env.truncations[agent]
            env.step(None if done else a)
        agent_steps += POOL
        now = time.perf_counter()
        if now >= deadline:
            return agent_steps / n_agents / (now - start)


def _time_batch(env: Any, num_envs: int, n_agents: int, n_actions: int, seconds: float, seed: int) -> float:
    """Env-steps/s of a batched env whose ``step`` takes an ``(E, N)`` action array."""
    env.reset()
    rng = np.random.default_rng(seed)
    chunk = max(1, min(256, POOL * 64 // num_envs))
    pool = rng.integers(0, n_actions, (chunk, num_envs, n_agents))
    calls = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for acts in pool:
            env.step(acts)
        calls += chunk
        now = time.perf_counter()
        if now >= deadline:
            return calls * num_envs / (now - start)


def _time_lbforaging(seconds: float, seed: int) -> float:
    import gymnasium as gym
    import lbforaging  # noqa: F401  (registers the Foraging envs)

    env = gym.make("Foraging-8x8-2p-2f-v3", disable_env_checker=True)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    pool = [tuple(row) for row in rng.integers(0, 6, (POOL, 2)).tolist()]
    steps = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for acts in pool:
            _, _, terminated, truncated, _ = env.step(acts)
            if terminated or truncated:
                env.reset()
        steps += POOL
        now = time.perf_counter()
        if now >= deadline:
            return steps / (now - start)


def run_case(case: str, seconds: float, seed: int = 0) -> float:
    """Env-steps/s of one case, in this process."""
    if case.startswith("parallel_"):
        from hadq_env import rescue_v0

        return _time_dict_env(rescue_v0.parallel_env(obs_mode=case.removeprefix("parallel_")), seconds, seed)
    if case == "aec_flat":
        return _time_aec(seconds, seed)
    if case.startswith("vector_"):
        from hadq_env.vector import RescueVectorEnv

        e = int(case.removeprefix("vector_"))
        return _time_batch(RescueVectorEnv("experiment2", e, obs_mode="position"), e, 2, 4, seconds, seed)
    if case == "lbforaging":
        return _time_lbforaging(seconds, seed)
    if case == "plain_python":
        from speed.ref_python import PlainGrid

        return _time_dict_env(PlainGrid(), seconds, seed)
    if case.startswith("numpy_ref_"):
        from speed.ref_numpy import NumpyGrid

        e = int(case.removeprefix("numpy_ref_"))
        return _time_batch(NumpyGrid(e), e, 2, 4, seconds, seed)
    if case.startswith("scale_"):
        return _run_scaling_case(case, seconds, seed)
    if case.startswith("agents_"):
        return _run_agents_case(case, seconds, seed)
    if case.startswith("world_"):
        return _run_world_case(case, seconds, seed)
    if case.startswith("aftershock_"):
        from hadq_env import rescue_v0
        from hadq_env.scenarios import MAPS_DIR
        from hadq_env.vector import RescueVectorEnv

        path = MAPS_DIR / "aftershock.toml"
        if case == "aftershock_parallel":
            return _time_dict_env(
                rescue_v0.parallel_env(path, obs_mode="position", roster="fixed"), seconds, seed
            )
        e = int(case.rsplit("_", 1)[1])
        venv = RescueVectorEnv(path, e, obs_mode="position", seed=seed)
        return _time_batch(venv, e, venv.n_agents, venv.n_actions, seconds, seed)
    if case == "flood_parallel":
        from hadq_env import rescue_v0
        from hadq_env.scenarios import MAPS_DIR

        return _time_dict_env(
            rescue_v0.parallel_env(MAPS_DIR / "flood.toml", obs_mode="position"), seconds, seed
        )
    raise ValueError(f"bench_env: unknown case {case!r}; cases: {', '.join(CASES)}")


def world_scenario(name: str) -> Any:
    """The scenario of a ``world_`` case: a preset, or an example map (aftershock: fixed roster)."""
    from hadq_env.scenarios import MAPS_DIR

    return name if name == "experiment2" else MAPS_DIR / f"{name}.toml"


def _run_world_case(case: str, seconds: float, seed: int) -> float:
    """Env-steps/s of ``world_{parallel|vector}_{name}``, over whole episodes: the ParallelEnv
    is timed episode by episode until ``seconds`` have passed; the vector env in runs of
    ``max_cycles + 1`` calls (every environment's episode ends and restarts within each run
    of random moves, which exit early only by chance). Both first play untimed episodes
    (the ParallelEnv for ``seconds / 2``, the vector env one run), so that the layouts of a
    level set are built before the clock starts, as they are once in a training run."""
    from hadq_env import rescue_v0
    from hadq_env.vector import RescueVectorEnv

    _, front, name = case.split("_", 2)
    roster = "fixed" if name == "aftershock" else "dynamic"
    scn = world_scenario(name)
    rng = np.random.default_rng(seed)
    if front == "parallel":
        env = rescue_v0.parallel_env(scn, obs_mode="position", roster=roster)
        env.reset(seed=seed)
        agents = list(env.possible_agents)
        n_actions = env.action_space(agents[0]).n
        rows = rng.integers(0, n_actions, (POOL, len(agents))).tolist()
        pool = [dict(zip(agents, row, strict=True)) for row in rows]

        def episodes(duration: float) -> float:
            steps = 0
            start = time.perf_counter()
            while True:
                env.reset()
                while env.agents:
                    acts = pool[steps % POOL]
                    live = env.agents
                    env.step(acts if len(live) == len(agents) else {a: acts[a] for a in live})
                    steps += 1
                now = time.perf_counter()
                if now - start >= duration:
                    return steps / (now - start)

        episodes(seconds / 2)  # warm-up: the level set's layouts are built once, as in training
        return episodes(seconds)
    venv = RescueVectorEnv(scn, WORLD_ENVS, obs_mode="position", roster=roster, seed=seed)
    venv.reset()
    run = venv.scenario.max_cycles + 1
    batches = rng.integers(0, venv.n_actions, (16, WORLD_ENVS, venv.n_agents))
    for k in range(run):  # warm-up: every env plays an episode (layouts built once, as in training)
        venv.step(batches[k % 16])
    calls = 0
    start = time.perf_counter()
    while True:
        for k in range(run):
            venv.step(batches[k % 16])
        calls += run
        now = time.perf_counter()
        if now - start >= seconds:
            return calls * WORLD_ENVS / (now - start)


# ---------------------------------------------------------------------- scaling


def scaling_map(rows: int, cols: int, n_agents: int) -> str:
    """An open map: agents (types H and M alternating) along the top rows, one target of
    each kind in the middle, the exit bottom-right."""
    grid = [["."] * cols for _ in range(rows)]
    for i in range(n_agents):
        grid[i // cols][i % cols] = "HM"[i % 2]
    mid_r, mid_c = rows // 2, cols // 2
    for k, (dr, dc) in zip("hmx", ((0, 0), (0, 1), (1, 0)), strict=True):
        grid[mid_r + dr][mid_c + dc] = k
    grid[rows - 1][cols - 1] = "@"
    return "\n".join("".join(row) for row in grid)


def agents_scenario(n_agents: int) -> Any:
    """The agent-scaling map: :func:`scaling_map` at 32 x 32 (no obstacles; ``n_agents``
    agents, types H and M alternating, in reading order from the top-left corner; one
    ``h``, ``m`` and ``x`` target at the centre; the exit in the bottom-right corner), with
    the default rules (``max_cycles=200``, so episodes reset during the run)."""
    from hadq_env import Scenario

    text = scaling_map(AGENT_SIDE, AGENT_SIDE, n_agents)
    return Scenario.from_ascii(text, name=f"open-{AGENT_SIDE}x{AGENT_SIDE}-{n_agents}")


def _run_agents_case(case: str, seconds: float, seed: int) -> float:
    """Env-steps/s of an ``agents_parallel_N`` or ``agents_vector_NxE`` case (``position``
    observations, random moves)."""
    kind, size = case.removeprefix("agents_").split("_")
    if kind == "parallel":
        from hadq_env import rescue_v0

        env = rescue_v0.parallel_env(agents_scenario(int(size)), obs_mode="position")
        return _time_dict_env(env, seconds, seed)
    from hadq_env.vector import RescueVectorEnv

    n, e = (int(x) for x in size.split("x"))
    return _time_batch(RescueVectorEnv(agents_scenario(n), e, obs_mode="position"), e, n, 4, seconds, seed)


def _run_scaling_case(case: str, seconds: float, seed: int) -> float:
    from hadq_env import Scenario
    from hadq_env.vector import RescueVectorEnv

    _, side, n_agents, num_envs = case.split("_")
    s, n, e = int(side), int(n_agents), int(num_envs)
    scn = Scenario.from_ascii(scaling_map(s, s, n), name=f"open-{s}x{s}-{n}")
    return _time_batch(RescueVectorEnv(scn, e, obs_mode="position"), e, n, 4, seconds, seed)


GRID_SIDES = (10, 25, 50, 100)
AGENT_COUNTS = (2, 4, 8, 16, 32, 64)
SCALING_ENVS_GRID = 1024
SCALING_ENVS_AGENTS = 256


def scaling_cases() -> list[str]:
    grid = [f"scale_{s}_2_{SCALING_ENVS_GRID}" for s in GRID_SIDES]
    agents = [f"scale_16_{n}_{SCALING_ENVS_AGENTS}" for n in AGENT_COUNTS]
    return grid + agents


# ---------------------------------------------------------------------- driver


def _measure(case: str, seconds: float, seed: int) -> float | None:
    """One measurement in a fresh process; None if the case cannot run here."""
    cmd = [sys.executable, "-m", "speed.bench_env", "--worker", case, "--seconds", str(seconds)]
    cmd += ["--seed", str(seed)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["?"])[-1]
        print(f"  {case}: skipped ({last})", file=sys.stderr)
        return None
    return float(json.loads(proc.stdout.strip().splitlines()[-1])["steps_per_s"])


def measure_reproduce(timeout: float, extra: Sequence[str] = ()) -> dict[str, Any]:
    """Wall time and peak memory of ``python -m baselines.reproduce`` with its defaults,
    in a scratch output directory. Peak memory is the largest resident set of any one
    process of the run (getrusage of the waited children)."""
    code = (
        "import json, resource, subprocess, sys, time\n"
        "t = time.perf_counter()\n"
        "p = subprocess.run([sys.executable, '-m', 'baselines.reproduce', '--out', *sys.argv[1:]],"
        " capture_output=True, text=True)\n"
        "wall = time.perf_counter() - t\n"
        "ru = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
        "print(json.dumps({'returncode': p.returncode, 'wall_s': wall, 'peak_rss_mb': ru.ru_maxrss / 1024,"
        " 'cpu_s': ru.ru_utime + ru.ru_stime, 'stderr_tail': p.stderr[-400:]}))\n"
    )
    with tempfile.TemporaryDirectory(prefix="hadq-bench-") as out:
        try:
            proc = subprocess.run(
                [sys.executable, "-c", code, out, *extra],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=timeout,
                check=False,
            )
        except subprocess.TimeoutExpired:
            return {"error": f"timed out after {timeout:.0f} s"}
    if proc.returncode != 0 or not proc.stdout.strip():
        return {"error": proc.stderr.strip()[-400:]}
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    if result["returncode"] != 0:
        result["error"] = result["stderr_tail"]
    return result


def _fmt(x: float) -> str:
    return f"{x / 1e6:.2f}M" if x >= 1e6 else f"{x / 1e3:.1f}k"


def _machine() -> dict[str, Any]:
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "load_average": list(os.getloadavg()),
    }


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--reps", type=int, default=5, help="interleaved repetitions per case")
    parser.add_argument("--seconds", type=float, default=1.0, help="timed stepping per measurement")
    parser.add_argument(
        "--cases",
        nargs="*",
        default=CASES,
        choices=CASES,
        metavar="CASE",
        help=f"cases to run (default: all of {', '.join(CASES)})",
    )
    parser.add_argument("--out", type=Path, default=ROOT / "speed" / "results" / "bench.json")
    parser.add_argument("--skip-reproduce", action="store_true", help="do not time baselines.reproduce")
    parser.add_argument("--skip-scaling", action="store_true", help="do not measure grid/agent scaling")
    parser.add_argument("--reproduce-timeout", type=float, default=1800.0)
    parser.add_argument(
        "--reproduce-args",
        default="",
        help="extra arguments for baselines.reproduce, e.g. '--backend scalar' (default: none)",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="exit with status 1 if a target ratio is missed (default: report it, exit 0)",
    )
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    if args.worker:
        rate = run_case(args.worker, args.seconds, args.seed)
        print(json.dumps({"case": args.worker, "steps_per_s": rate}))
        return 0

    machine = _machine()
    summary, skipped = measure_cases(args.cases, args.reps, args.seconds)
    _print_cases(summary, skipped, args.reps)
    ratios = target_ratios(summary)
    print(f"\n{'ratio (medians)':<60} {'value':>8} {'target':>8}")
    for r in ratios:
        target = ">= " + format(r["target"], "g")
        print(f"{r['name']:<60} {r['value']:>8.2f} {target:>8} {'ok' if r['met'] else 'MISSED'}")

    result: dict[str, Any] = {
        "machine": machine,
        "settings": {"reps": args.reps, "seconds": args.seconds},
        "cases": summary,
        "ratios": ratios,
    }
    if not args.skip_scaling:
        result["scaling"] = measure_scaling(args.seconds)
    if not args.skip_reproduce:
        result["reproduce"] = _time_reproduce(args.reproduce_timeout, args.reproduce_args)
    result["machine"]["load_average_after"] = list(os.getloadavg())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.out}")
    status = exit_status(ratios, check=args.check)
    if status:
        missed = ", ".join(r["name"] for r in ratios if not r["met"])
        print(f"--check: target missed: {missed}", file=sys.stderr)
    return status


def measure_cases(cases: list[str], reps: int, seconds: float) -> tuple[dict[str, dict[str, Any]], set[str]]:
    """Every case ``reps`` times, interleaved (rep 1 of every case, then rep 2, ...): each
    case's median, range and samples, and the cases that could not run (a missing peer)."""
    samples: dict[str, list[float]] = {c: [] for c in cases}
    skipped: set[str] = set()
    for rep in range(reps):
        print(f"rep {rep + 1}/{reps}", file=sys.stderr)
        for case in cases:
            if case in skipped:
                continue
            sample = _measure(case, seconds, seed=rep)
            if sample is None:
                skipped.add(case)
            else:
                samples[case].append(sample)
    summary: dict[str, dict[str, Any]] = {
        c: {"median": statistics.median(v), "min": min(v), "max": max(v), "samples": v}
        for c, v in samples.items()
        if v
    }
    for case, s in summary.items():
        if case.startswith("agents_"):
            s["agent_steps_median"] = s["median"] * agents_per_env_step(case)
    return summary, skipped


def _print_cases(summary: dict[str, dict[str, Any]], skipped: set[str], reps: int) -> None:
    print(f"\n{'case':<22} {'median':>10} {'min':>10} {'max':>10}   env-steps/s, {reps} reps")
    for case, s in summary.items():
        line = f"{case:<22} {_fmt(s['median']):>10} {_fmt(s['min']):>10} {_fmt(s['max']):>10}"
        if "agent_steps_median" in s:
            line += f"   {_fmt(s['agent_steps_median'])} agent-steps/s"
        print(line)
    for case in skipped:
        print(f"{case:<22} {'skipped':>10}")


def measure_scaling(seconds: float) -> dict[str, dict[str, Any]]:
    """One measurement of each :func:`scaling_cases` case: RescueVectorEnv over grid sizes,
    agent counts and env counts."""
    print("\nscaling of RescueVectorEnv (position obs, one measurement each)", file=sys.stderr)
    scaling = {}
    for case in scaling_cases():
        value = _measure(case, seconds, seed=0)
        if value is None:
            continue
        _, side, n, e = case.split("_")
        us = int(e) / value * 1e6
        scaling[case] = {
            "grid": f"{side}x{side}",
            "agents": int(n),
            "num_envs": int(e),
            "steps_per_s": value,
            "us_per_call": us,
        }
        print(f"  grid {side}x{side}, {n} agents, {e} envs: {_fmt(value)} env-steps/s, {us:.0f} us/step")
    return scaling


def _time_reproduce(timeout: float, extra: str) -> dict[str, Any]:
    print("\ntiming python -m baselines.reproduce (defaults) ...", file=sys.stderr)
    timing = measure_reproduce(timeout, extra.split())
    timing["args"] = extra
    if "error" in timing:
        print(f"baselines.reproduce: failed: {timing['error']}")
    else:
        print(f"baselines.reproduce: {timing['wall_s']:.1f} s wall, peak RSS {timing['peak_rss_mb']:.0f} MB")
    return timing


def target_ratios(summary: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Each ratio of :data:`RATIOS` whose two cases ran: its value (of the medians, per
    agent-step for the ``agents_`` cases), its target and whether it is met."""
    ratios = []
    for name, num, den, target in RATIOS:
        if num in summary and den in summary:
            scale = agents_per_env_step(num) / agents_per_env_step(den)
            value = scale * summary[num]["median"] / summary[den]["median"]
            ratios.append({"name": name, "value": value, "target": target, "met": value >= target})
    return ratios


def exit_status(ratios: list[dict[str, Any]], *, check: bool) -> int:
    """1 with ``--check`` if a measured ratio misses its target, else 0 (a ratio whose cases
    did not run, e.g. without lb-foraging, is not measured and so not missed)."""
    return int(check and not all(r["met"] for r in ratios))


if __name__ == "__main__":
    raise SystemExit(main())
