"""The machinery of phase 2 for a whole batch: who wants which cell, without comparing pairs.

:meth:`hadq_env.vector.engine.Batch.resolve_collisions` states the rule (which moves are
checked, when nothing can conflict); :class:`CollisionTable` finds the conflicts. Cells are
keyed ``env * n_cells + cell`` and one table, filled by one scatter, says which agent of
the env wants each cell this step (:meth:`CollisionTable.claim`). Reading it back at the
wanted cells finds the cells wanted twice; reading it at the agents' own cells finds who
wants to move into each agent. The blocked chains then grow from a frontier over the few
agents involved (:meth:`CollisionTable.block`).
"""

from __future__ import annotations

import numpy as np

from hadq_env.vector._util import any_true

__all__ = ["CollisionTable"]


class CollisionTable:
    """The table of wanted cells of a batch of ``num_envs`` envs of ``n_cells`` cells and
    ``n_agents`` agents (agent-major arrays ``(n_agents, num_envs)``)."""

    def __init__(self, n_agents: int, num_envs: int, n_cells: int) -> None:
        n, e = n_agents, num_envs
        index_type = np.int8 if n < 2**5 else np.int16 if n < 2**13 else np.int32
        self._n = n
        self._wanter = np.full(e * n_cells + n * e + 1, -1, index_type)
        self._stamp_max = int(np.iinfo(index_type).max) - n
        self._stamp = -n
        self._n_envs = np.array(e, np.int64)
        self._env_cell = np.arange(e, dtype=np.int64)[None, :] * n_cells  # (1, E)
        self._env_of = np.tile(np.arange(e, dtype=np.int64), n)  # of flat ``agent * E + env``
        self._agent_row = np.repeat(np.arange(n, dtype=index_type)[:, None], e, axis=1)
        self._own_slot = e * n_cells + np.arange(n * e, dtype=np.int64).reshape(n, e)
        self._nobody = np.array(-1, np.int64)

    def claim(
        self, act: np.ndarray, pos: np.ndarray, dest: np.ndarray, checked: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One scatter into the table: ``(want, here, dup, wanter, first)``, each agent's key
        of its wanted cell (agents whose move is not ``checked``: a slot of their own) and of
        its own cell ``pos`` (inactive agents: nobody's), whether another agent claimed its
        wanted cell after it, the entry at its own cell (who wants to move into it), and this
        step's first stamp. Entries are ``stamp + agent index``, so entries of earlier steps
        read as "nobody" and the table is never cleared."""
        table = self._wanter
        stamp = self._stamp + self._n
        if stamp > self._stamp_max:  # the entries would overflow: forget every earlier step
            table.fill(-1)
            stamp = 0
        self._stamp = stamp
        first = np.array(stamp, table.dtype)
        mine = self._agent_row + first
        want = np.where(checked, dest + self._env_cell, self._own_slot)
        table[want] = mine
        dup = table[want] != mine  # another agent wrote the same cell after it
        here = np.where(act, pos + self._env_cell, self._nobody)
        return want, here, dup, table[here], first

    def block(
        self,
        mover: np.ndarray,
        bump: np.ndarray,
        want: np.ndarray,
        here: np.ndarray,
        dup: np.ndarray | None,
        wanter: np.ndarray,
        wanted: np.ndarray,
        first: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """``(moving, collided)`` once some cell is wanted twice (``dup``) or some agent's cell
        is ``wanted``: same cells, swaps, then "blocked" from every agent that stands still
        outwards."""
        table = self._wanter
        env_of = self._env_of
        # Agents are numbered ``i * num_envs + env`` from here on.
        want, here = want.reshape(-1), here.reshape(-1)
        occupied = wanted.reshape(-1).nonzero()[0]  # agents whose cell another agent wants
        w = (wanter.reshape(-1)[occupied] - first) * self._n_envs + env_of[occupied]
        wanted_by = np.empty(here.size, np.int64)
        wanted_by.fill(-1)
        wanted_by[occupied] = w
        blocked = np.zeros(here.size, bool)
        if dup is not None:
            loser = dup.reshape(-1).nonzero()[0]
            blocked[loser] = True
            blocked[(table[want[loser]] - first) * self._n_envs + env_of[loser]] = True  # the one left
        # Swaps among checked movers (one leaving through the open exit does not count).
        swap = want[occupied] == here[w]
        blocked[occupied[swap]] = True
        blocked[w[swap]] = True
        moving = mover.reshape(-1) & ~blocked
        # Moves into a cell whose occupant stays put, from the stationary agents outwards.
        still = ~moving[occupied]
        frontier = w[still]
        while len(frontier):
            frontier = frontier[moving[frontier]]
            moving[frontier] = False
            blocked[frontier] = True
            frontier = wanted_by[frontier]
            frontier = frontier[frontier >= 0]
        if not any_true(blocked):
            return moving.reshape(mover.shape), None
        # An agent standing still (not bumping) that another wanted to move into is run
        # into: every agent that wanted its cell is blocked by now.
        blocked[occupied[still & ~bump.reshape(-1)[occupied]]] = True
        return moving.reshape(mover.shape), blocked.reshape(mover.shape)
