"""Shared fixtures of the integration tests: the tiny corridor and the doc examples.

The corridor (``CORRIDOR_MAP``, no targets, no distance shaping, 20 steps)::

    H....@
    M.....

Its optimal return, by hand: ``H_0`` walks right, 4 moves at -1 and the exit at +100:
96. ``M_0`` needs 6 moves (5 right, then up onto the exit; or up once it is free, then
right): 5 moves at -1 and the exit at +100: 95. The two paths never meet (``H_0`` is one
cell ahead of ``M_0`` on the row above), so the team optimum is 96 + 95 = 191, and the
agents finish at different steps (5 and 6). A uniformly random policy bumps into the
boundary (-50) about half the time: about -730 on average; random among legal moves
(the ``action_mask``) about -20.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hadq_env import Scenario

CORRIDOR_MAP = """
H....@
M.....
"""
OPTIMAL_RETURN = 191.0
ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "integrations.md"


@pytest.fixture
def corridor() -> Scenario:
    return Scenario.from_ascii(CORRIDOR_MAP, shaping=0.0, max_cycles=20, name="corridor6")


@pytest.fixture
def corridor_toml(tmp_path: Path, corridor: Scenario) -> Path:
    """The corridor as a scenario file, to drive the scripts through their command line."""
    path = tmp_path / "corridor6.toml"
    path.write_text(corridor.to_toml(), encoding="utf-8")
    return path


@pytest.fixture
def assert_beats_random() -> Callable[[dict[str, Any]], float]:
    """Checks a script's results: the learned greedy policy's mean return is at most the
    optimum and far above both random policies' (by 100 over random-legal, 300 over
    uniform random). Returns the learned mean return."""

    def check(results: dict[str, Any]) -> float:
        ev = results["evaluation"]
        learned = float(ev["learned"]["mean_return"])
        assert learned <= OPTIMAL_RETURN, ev
        assert learned >= ev["random_legal"]["mean_return"] + 100, ev
        assert learned >= ev["random"]["mean_return"] + 300, ev
        return learned

    return check


@pytest.fixture
def doc_examples() -> Callable[[str], list[str]]:
    """The python blocks of docs/integrations.md tagged ``<!-- test: TAG -->``."""

    def blocks(tag: str) -> list[str]:
        text = DOCS.read_text(encoding="utf-8")
        found = re.findall(rf"<!-- test: {re.escape(tag)} -->\n```python\n(.*?)```", text, re.S)
        assert found, f"{DOCS.name}: no python block tagged {tag!r}"
        return found

    return blocks


@pytest.fixture
def doc_command() -> Callable[[str, Path], None]:
    """Runs the one-line shell command of docs/integrations.md tagged ``<!-- test: TAG -->``
    from the repository root, with ``--out`` redirected to a temporary directory."""

    def run(tag: str, out: Path) -> None:
        text = DOCS.read_text(encoding="utf-8")
        found = re.findall(rf"<!-- test: {re.escape(tag)} -->\n```sh\n(.*?)\n```", text, re.S)
        assert len(found) == 1, f"{DOCS.name}: expected one sh block tagged {tag!r}"
        argv = shlex.split(found[0])
        assert argv[:2] == ["python", "-m"], argv
        subprocess.run([sys.executable, *argv[1:], "--out", str(out)], cwd=ROOT, check=True, timeout=900)

    return run
