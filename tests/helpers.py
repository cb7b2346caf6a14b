"""Shared helpers for the rule tests: build an env from a text map and step it by agent id.

Tests use only the public API (``Scenario.from_ascii`` and ``rescue_v0.parallel_env``) so that
they check what a user sees; positions are read from ``infos[agent]["position"]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hadq_env import Event, Scenario, rescue_v0
from hadq_env.env import RescueParallelEnv

UP, DOWN, LEFT, RIGHT, STAY = 0, 1, 2, 3, 4


@dataclass
class Step:
    """One step's results, keyed by agent id."""

    obs: dict[str, Any]
    rewards: dict[str, float]
    terminated: dict[str, bool]
    truncated: dict[str, bool]
    infos: dict[str, dict[str, Any]]

    def pos(self, agent: str) -> tuple[int, int]:
        p = self.infos[agent]["position"]
        return int(p[0]), int(p[1])

    def event(self, agent: str) -> Event:
        return self.infos[agent]["event"]


class Runner:
    """An env built from a text map, reset, with a terse ``step(H_0=RIGHT, ...)``."""

    def __init__(
        self, text: str, *, obs_mode: str = "position", view_radius: int | None = None, **fields: Any
    ) -> None:
        fields.setdefault("shaping", 0.0)
        self.scenario = Scenario.from_ascii(text, **fields)
        self.env: RescueParallelEnv = rescue_v0.parallel_env(
            scenario=self.scenario, obs_mode=obs_mode, view_radius=view_radius
        )
        self.obs, self.infos = self.env.reset(seed=0)

    def step(self, **actions: int) -> Step:
        result = Step(*self.env.step(actions))
        self.obs, self.infos = result.obs, result.infos
        return result

    def pos(self, agent: str) -> tuple[int, int]:
        p = self.infos[agent]["position"]
        return int(p[0]), int(p[1])

    def present_targets(self) -> list[tuple[int, int, str]]:
        """(row, col, kind) of every target present, read from the global state."""
        scn = self.env.scenario
        state = self.env.state()
        first = 2 + len(scn.terrain) + len(scn.parsed.types)
        found = []
        for k, kind in enumerate(scn.kinds):
            for r, c in zip(*np.nonzero(state[first + k]), strict=True):
                found.append((int(r), int(c), kind))
        return sorted(found)


def random_map(rng: np.random.Generator, *, max_agents: int = 4, max_targets: int = 3) -> str:
    """A random valid text map: a non-square grid, some obstacles, agents, one exit and targets
    in one connected region (tries again until ``Scenario.from_ascii`` accepts it)."""
    while True:
        rows = int(rng.integers(2, 6))
        cols = int(rng.integers(2, 7))
        if rows == cols:
            cols += 1
        grid = [["#" if rng.random() < 0.2 else "." for _ in range(cols)] for _ in range(rows)]
        free = [(r, c) for r in range(rows) for c in range(cols) if grid[r][c] == "."]
        if len(free) < 2:
            continue
        seed_cell = free[int(rng.integers(len(free)))]
        region, frontier = {seed_cell}, [seed_cell]
        while frontier:
            r, c = frontier.pop()
            for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= nr < rows and 0 <= nc < cols and grid[nr][nc] == "." and (nr, nc) not in region:
                    region.add((nr, nc))
                    frontier.append((nr, nc))
        cells = sorted(region)
        if len(cells) < 2:
            continue
        n_agents = int(rng.integers(1, min(max_agents, len(cells) - 1) + 1))
        n_targets = int(rng.integers(0, min(max_targets, len(cells) - 1 - n_agents) + 1))
        picks = rng.permutation(len(cells))[: 1 + n_agents + n_targets]
        er, ec = cells[int(picks[0])]
        grid[er][ec] = "@"
        for k in picks[1 : 1 + n_agents]:
            r, c = cells[int(k)]
            grid[r][c] = "HMR"[int(rng.integers(3))]
        for k in picks[1 + n_agents :]:
            r, c = cells[int(k)]
            grid[r][c] = "hmrx"[int(rng.integers(4))]
        text = "\n".join("".join(row) for row in grid)
        try:
            Scenario.from_ascii(text)
        except ValueError:
            continue  # e.g. a target reachable only through the exit
        return text
