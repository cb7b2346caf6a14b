"""Shared helpers for the rule tests: build an env from a text map and step it by agent id.

Tests use only the public API (``Scenario.from_ascii`` and ``rescue_v0.parallel_env``) so that
they check what a user sees; positions are read from ``infos[agent]["position"]``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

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

    def __init__(self, text: str, *, obs_mode: str = "position", **fields: Any) -> None:
        fields.setdefault("shaping", 0.0)
        self.scenario = Scenario.from_ascii(text, **fields)
        self.env: RescueParallelEnv = rescue_v0.parallel_env(scenario=self.scenario, obs_mode=obs_mode)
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
        first = 2 + len(scn.parsed.types)
        found = []
        for k, kind in enumerate(scn.kinds):
            for r, c in zip(*np.nonzero(state[first + k]), strict=True):
                found.append((int(r), int(c), kind))
        return sorted(found)
