"""Plain-Python reference: the least a 2-agent grid step returning PettingZoo dicts costs.

Movement on a 10 x 10 grid with bounds and obstacles, same-cell collisions, the cell
index as observation, per-agent dicts out. No targets, exit or events: it bounds what a
dict-in/dict-out ParallelEnv step in pure Python can cost, not what our rules cost.
"""

from __future__ import annotations

from typing import Any

from gymnasium.spaces import Discrete

MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))


class PlainGrid:
    """Two agents on a grid, simultaneous moves, blocked when both want the same cell."""

    def __init__(self, rows: int = 10, cols: int = 10, max_cycles: int = 200) -> None:
        self.rows, self.cols, self.max_cycles = rows, cols, max_cycles
        self.possible_agents = ["a_0", "a_1"]
        walls = {(1, 4), (2, 4), (3, 4), (4, 4), (4, 5), (4, 6), (6, 2), (7, 2), (8, 2), (6, 7), (7, 7)}
        self.next_cell: list[list[int]] = []
        for r in range(rows):
            for c in range(cols):
                row = []
                for dr, dc in MOVES:
                    nr, nc = r + dr, c + dc
                    ok = 0 <= nr < rows and 0 <= nc < cols and (nr, nc) not in walls
                    row.append(nr * cols + nc if ok else -1)
                self.next_cell.append(row)
        self.starts = [0, cols]
        self.pos = list(self.starts)
        self.t = 0
        self.agents: list[str] = []
        self._space = Discrete(4)

    def action_space(self, agent: str) -> Discrete:
        return self._space

    def reset(self, seed: int | None = None) -> tuple[dict[str, int], dict[str, dict[str, Any]]]:
        self.pos = list(self.starts)
        self.t = 0
        self.agents = self.possible_agents.copy()
        return {a: self.pos[i] for i, a in enumerate(self.agents)}, {a: {} for a in self.agents}

    def step(self, actions: dict[str, int]) -> tuple[dict, dict, dict, dict, dict]:
        pos = self.pos
        dest = [self.next_cell[pos[i]][actions[a]] for i, a in enumerate(self.possible_agents)]
        rewards = [-1.0, -1.0]
        for i in (0, 1):
            if dest[i] < 0:
                dest[i] = pos[i]
                rewards[i] = -50.0
        if dest[0] == dest[1]:
            dest = list(pos)
            rewards = [-10.0, -10.0]
        self.pos = dest
        self.t += 1
        trunc = self.t >= self.max_cycles
        agents = self.possible_agents
        obs = {a: dest[i] for i, a in enumerate(agents)}
        rew = {a: rewards[i] for i, a in enumerate(agents)}
        term = {a: False for a in agents}
        truncs = {a: trunc for a in agents}
        infos: dict[str, dict[str, Any]] = {a: {} for a in agents}
        if trunc:
            self.agents = []
        return obs, rew, term, truncs, infos
