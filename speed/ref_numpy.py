"""Minimal numpy batched reference: what a bare batched grid step costs.

``num_envs`` 10 x 10 grids with ``n_agents`` agents each: movement through a next-cell
table (bounds and obstacles), same-cell collisions, positions as observation, rewards,
dones and truncation with reset. No swaps, no occupants, targets, exit, events or infos:
it bounds from above what our full rules can reach with the same numpy primitives.
"""

from __future__ import annotations

import numpy as np

MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))


class NumpyGrid:
    """A batch of grids stepped at once; ``step(actions (E, N))`` as RescueVectorEnv."""

    def __init__(
        self, num_envs: int, n_agents: int = 2, rows: int = 10, cols: int = 10, max_cycles: int = 200
    ) -> None:
        walls = np.zeros((rows, cols), bool)
        for r, c in ((1, 4), (2, 4), (3, 4), (4, 4), (4, 5), (4, 6), (6, 2), (7, 2), (8, 2), (6, 7), (7, 7)):
            if r < rows and c < cols:
                walls[r, c] = True
        nxt = np.full((rows * cols, 4), -1, np.int64)
        for r in range(rows):
            for c in range(cols):
                for a, (dr, dc) in enumerate(MOVES):
                    nr, nc = r + dr, c + dc
                    if 0 <= nr < rows and 0 <= nc < cols and not walls[nr, nc]:
                        nxt[r * cols + c, a] = nr * cols + nc
        self.next_flat = nxt.reshape(-1)
        self.num_envs, self.n_agents, self.max_cycles = num_envs, n_agents, max_cycles
        free = np.flatnonzero(~walls.reshape(-1))
        self.starts = free[:n_agents].astype(np.int64)
        self.not_self = ~np.eye(n_agents, dtype=bool)
        self.pos = np.broadcast_to(self.starts, (num_envs, n_agents)).copy()
        self.t = np.zeros(num_envs, np.int64)

    def reset(self) -> np.ndarray:
        self.pos = np.broadcast_to(self.starts, (self.num_envs, self.n_agents)).copy()
        self.t[:] = 0
        return self.pos.copy()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        dest = self.next_flat[self.pos * 4 + actions]
        bump = dest < 0
        dest = np.where(bump, self.pos, dest)
        same = ((dest[:, :, None] == dest[:, None, :]) & self.not_self).any(axis=2) & ~bump
        new = np.where(same, self.pos, dest)
        rewards = np.where(bump, -50.0, np.where(same, -10.0, -1.0)).astype(np.float32)
        self.t += 1
        done = self.t >= self.max_cycles
        truncated = np.repeat(done[:, None], self.n_agents, axis=1)
        if done.any():
            new[done] = self.starts
            self.t[done] = 0
        self.pos = new
        return new.copy(), rewards, np.zeros_like(truncated), truncated
