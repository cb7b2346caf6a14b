"""Saving and finding finished runs in ``--out``: the one store of every tabular command.

Each run is one JSON file ``<folder>/<name>_<hash>.json`` holding its spec (everything its
result depends on), its result and the provenance (package versions, git commit, backend,
wall time). ``<hash>`` is a digest of the spec, so a run made with other settings is never
mistaken for this one. :func:`write_json` writes a temporary file, flushes it to the disk
(``fsync``) and moves it into place with ``os.replace``: a run file either exists whole or
not at all, even after a power cut, and a killed call loses only the runs in progress. JSON
floats are written with ``repr``, which round-trips IEEE doubles exactly.

The paper's runs (:class:`~baselines.tabular.runs.RunSpec`) live in
``runs/<experiment>/<key>/seed-<seed>_<hash>.json`` (:func:`save_run`, :func:`load_run`); the
studies keep theirs through :func:`spec_path`, :func:`write_json` and :func:`read_run` too.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import platform
import subprocess
import tempfile
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from baselines.tabular.runs import RunResult, RunSpec

__all__ = [
    "load_meta",
    "load_run",
    "provenance",
    "read_run",
    "run_path",
    "save_run",
    "spec_identity",
    "spec_path",
    "write_json",
]

FORMAT = 2  # 2: per-episode exits saved


def spec_identity(spec: RunSpec, learner: str) -> dict[str, Any]:
    """Everything a result depends on, as plain JSON data."""
    return {
        "format": FORMAT,
        "experiment": spec.experiment,
        "key": spec.key,
        "seed": spec.seed,
        "episodes": spec.episodes,
        "config": spec.config.to_dict(),
        "learner": learner,
        "scenario_toml": spec.scenario_toml,
    }


def spec_path(folder: Path, name: str, identity: dict[str, Any]) -> Path:
    """``folder/<name>_<digest of identity>.json``."""
    blob = json.dumps(identity, sort_keys=True).encode()
    digest = hashlib.sha256(blob).hexdigest()[:12]
    return Path(folder) / f"{name}_{digest}.json"


def run_path(out: Path, spec: RunSpec, learner: str) -> Path:
    return spec_path(
        Path(out) / "runs" / spec.experiment / spec.key, f"seed-{spec.seed}", spec_identity(spec, learner)
    )


def write_json(path: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` to ``path`` atomically and durably (temporary file, fsync, rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(data))  # one ``dumps``: ``json.dump`` writes in small chunks, slower
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_run(path: Path, identity: dict[str, Any]) -> dict[str, Any] | None:
    """The saved ``{"spec", "result", "meta"}`` at ``path``, or None if there is none or it was
    made with another spec (a digest collision)."""
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: unreadable run file ({err}); delete it or rerun with --force") from None
    return data if data.get("spec") == identity else None


def save_run(
    out: Path, spec: RunSpec, result: RunResult, learner: str, backend: str, extra: dict[str, Any]
) -> Path:
    """Write one run atomically; ``extra`` is the call's provenance (versions, commit)."""
    # The result's fields as they are (``asdict`` would deep-copy every list).
    fields = {f.name: getattr(result, f.name) for f in dataclasses.fields(result)}
    data = {
        "spec": spec_identity(spec, learner),
        "result": {k: v for k, v in fields.items() if k not in ("q_tables", "wall_time")},
        "meta": {**extra, "backend": backend, "wall_time_s": result.wall_time},
    }
    return write_json(run_path(out, spec, learner), data)


def load_run(out: Path, spec: RunSpec, learner: str) -> RunResult | None:
    """The saved result of ``spec``, or None if it has not been run (or the file does not
    match the spec, e.g. a digest collision)."""
    data = read_run(run_path(out, spec, learner), spec_identity(spec, learner))
    if data is None:
        return None
    r = data["result"]
    return RunResult(
        totals=[float(x) for x in r["totals"]],
        lengths=[int(x) for x in r["lengths"]],
        exits=[int(x) for x in r["exits"]],
        greedy_total=float(r["greedy_total"]),
        greedy_length=int(r["greedy_length"]),
        greedy_trajectory=[[(int(a), int(b)) for a, b in path_] for path_ in r["greedy_trajectory"]],
        greedy_events=[[int(e) for e in ev] for ev in r["greedy_events"]],
        agents=list(r["agents"]),
        wall_time=float(data["meta"].get("wall_time_s", 0.0)),
    )


@cache
def provenance() -> dict[str, Any]:
    """Package versions and the git commit of the checkout the baselines run from."""
    versions = {}
    for dist in ("hadq-env", "pettingzoo", "gymnasium", "numpy"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = "not installed"
    versions["python"] = platform.python_version()
    return {"versions": versions, "git_commit": git_commit()}


def git_commit() -> str:
    """``git rev-parse HEAD`` of this checkout (``+dirty`` if it has uncommitted changes), or
    ``"unknown"`` outside a git checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if status else "") if head else "unknown"


def load_meta(out: Path, spec: RunSpec, learner: str) -> dict[str, Any]:
    """The provenance saved beside a run (versions, git commit, backend, wall time)."""
    path = run_path(out, spec, learner)
    try:
        meta = json.loads(path.read_text()).get("meta", {})
    except (OSError, json.JSONDecodeError):
        return {}
    return dict(meta) if isinstance(meta, dict) else {}
