"""Wall time of the baseline commands with the default backend against ``--backend scalar``.

One command measures every case::

    python -m speed.bench_baselines                    # table + speed/results/bench_baselines.json
    python -m speed.bench_baselines --reps 3 --cases exp2-seeds3,exp2-seeds20

Each measurement is one fresh ``python -m baselines...`` process writing to an empty
temporary ``--out`` (nothing reused), timed from start to exit, so it includes start-up,
training, evaluation and writing the report. Repetitions are interleaved (every case and
backend once, then again) so a change in machine load hits all alike; the table shows the
median of each and the ratio default / scalar (the default should never be the slower).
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
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

# name -> the command's module and arguments (the backend is added per measurement)
CASES: dict[str, list[str]] = {
    "exp2-seeds3": ["baselines.experiment2", "--seeds", "3"],
    "exp2-seeds20": ["baselines.experiment2", "--seeds", "20"],
    "exp3-20000-episodes": [
        "baselines.experiment3",
        "--seeds",
        "6",
        "--targets",
        "2,4",
        "--episodes",
        "20000",
    ],
    "reproduce": ["baselines.reproduce"],
}
BACKENDS = ("default", "scalar", "vector")


def measure(case: str, backend: str, jobs: int | None) -> float:
    """Seconds of wall time of one fresh call."""
    args = [*CASES[case], "--no-progress"]
    if backend != "default":
        args += ["--backend", backend]
    if jobs is not None:
        args += ["--jobs", str(jobs)]
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", *args, "--out", out],
            cwd=ROOT,
            env=env,
            check=True,
            stdout=subprocess.DEVNULL,
        )
        return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--reps", type=int, default=1, help="interleaved repetitions per measurement")
    parser.add_argument("--cases", default=",".join(CASES), help=f"comma-separated, of {', '.join(CASES)}")
    parser.add_argument(
        "--backends", default=",".join(BACKENDS), help="comma-separated: default, scalar, vector, ray"
    )
    parser.add_argument("--jobs", type=int, default=None, help="--jobs of every call (default: theirs)")
    parser.add_argument("--out", type=Path, default=ROOT / "speed" / "results" / "bench_baselines.json")
    args = parser.parse_args(argv)
    cases = [c for c in args.cases.split(",") if c]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        parser.error(f"--cases: unknown case(s) {', '.join(unknown)}; cases: {', '.join(CASES)}")
    backends = [b for b in args.backends.split(",") if b]
    if "default" not in backends or "scalar" not in backends:
        parser.error("--backends must include default and scalar (the ratio compares them)")

    times: dict[str, dict[str, list[float]]] = {c: {b: [] for b in backends} for c in cases}
    for rep in range(args.reps):
        for case in cases:
            for backend in backends:
                seconds = measure(case, backend, args.jobs)
                times[case][backend].append(seconds)
                print(f"rep {rep + 1}: {case:<20} {backend:<8} {seconds:7.1f} s", flush=True)

    header = f"| case | {' | '.join(f'{b} (s)' for b in backends)} | default / scalar | target |"
    print("\n" + header)
    print("|---" * (len(backends) + 3) + "|")
    rows: list[dict[str, Any]] = []
    for case in cases:
        med = {b: statistics.median(times[case][b]) for b in backends}
        ratio = med["default"] / med["scalar"]
        cells = " | ".join(f"{med[b]:.1f}" for b in backends)
        verdict = "met" if ratio <= 1.0 else "MISSED"
        print(f"| {' '.join(CASES[case])} | {cells} | {ratio:.2f} | <= 1.0 {verdict} |")
        rows.append({"case": case, "command": CASES[case], "seconds": times[case], "ratio": ratio})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    machine = {"python": platform.python_version(), "cpus": os.cpu_count(), "load": os.getloadavg()}
    args.out.write_text(json.dumps({"machine": machine, "jobs": args.jobs, "cases": rows}, indent=2) + "\n")
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
