"""The ``ray`` backend of the baseline experiments (``[ray]`` extra).

Run by ``.ci/stages/30-integrations`` in its own venv:
``pytest -m integration tests/integration/test_ray_backend.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
TINY = ["--seeds", "3", "--episodes", "30", "--no-progress"]


def experiment(*args: str) -> str:
    """Run ``python -m baselines.experiment2`` from the checkout; return what it printed."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "baselines.experiment2", *TINY, *args]
    done = subprocess.run(cmd, cwd=ROOT, env=env, check=True, capture_output=True, text=True, timeout=600)
    return done.stdout


def runs(out: Path) -> dict[str, dict]:
    """Every saved run file: its spec and result (not its provenance: backend, wall time)."""
    found = {}
    for path in sorted((out / "runs").rglob("*.json")):
        data = json.loads(path.read_text())
        found[str(path.relative_to(out))] = {"spec": data["spec"], "result": data["result"]}
    return found


def test_ray_results_are_identical_to_the_scalar_backend_and_resume(tmp_path):
    scalar, on_ray = tmp_path / "scalar", tmp_path / "ray"
    experiment("--backend", "scalar", "--jobs", "1", "--out", str(scalar))
    printed = experiment("--backend", "ray", "--jobs", "2", "--out", str(on_ray))
    assert "trained 3 runs, reused 0" in printed
    expected = runs(scalar)
    assert len(expected) == 3
    assert runs(on_ray) == expected  # same files (same spec digests), bit-identical results
    meta = json.loads(next((on_ray / "runs").rglob("*.json")).read_text())["meta"]
    assert meta["backend"] == "ray"
    # Resuming: a second call on Ray trains nothing; one more seed trains only that seed.
    assert "trained 0 runs, reused 3" in experiment("--backend", "ray", "--jobs", "2", "--out", str(on_ray))
    more = experiment("--backend", "ray", "--jobs", "2", "--out", str(on_ray), "--seeds", "4")
    assert "trained 1 runs, reused 3" in more
    # and runs saved by one backend are reused by the other
    assert "trained 0 runs, reused 4" in experiment(
        "--backend", "scalar", "--out", str(on_ray), "--seeds", "4"
    )


def test_address_joins_a_running_cluster(tmp_path):
    """``--address`` joins the Ray instance this test started (and leaves it running); the
    results are again those of the scalar backend."""
    import ray

    scalar = tmp_path / "scalar"
    experiment("--backend", "scalar", "--jobs", "1", "--out", str(scalar))

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        address = ray.get_runtime_context().gcs_address
        out = tmp_path / "cluster"
        printed = experiment("--backend", "ray", "--address", address, "--out", str(out))
        assert "trained 3 runs, reused 0" in printed
        assert runs(out) == runs(scalar)
        jobs = ray._private.state.jobs()  # this test's driver and the experiment's, now finished
        assert sorted(bool(job["IsDead"]) for job in jobs) == [False, True]
    finally:
        ray.shutdown()


def test_docs_command_runs(doc_command, tmp_path):
    out = tmp_path / "out"
    doc_command("ray-cli", out)
    assert (out / "report.md").is_file()
    assert len(runs(out)) == 2
    assert {json.loads(p.read_text())["meta"]["backend"] for p in (out / "runs").rglob("*.json")} == {"ray"}
