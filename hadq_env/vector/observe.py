"""Observations, action masks and ``state()`` of a whole batch, as ``hadq_env.observations`` and
the ParallelEnv build them for one environment. Rows of agents not on the grid (not yet
joined, or gone in an earlier step) are those of an inactive fixed-roster agent: a zero
observation (``position`` modes: the last or entry cell), event ``INACTIVE`` and one legal
action."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hadq_env import core
from hadq_env.core import Event

if TYPE_CHECKING:
    from hadq_env.vector.engine import Batch

__all__ = ["Egocentric", "action_masks", "grids", "position_targets", "shown", "state"]


def shown(b: Batch) -> np.ndarray:
    """(N, E): the agents whose row is an observation of their own: on the grid, or gone in
    this step (exited or recalled)."""
    return b.on_grid | (b.events != Event.INACTIVE)


def position_targets(b: Batch) -> np.ndarray:
    """(N, E): ``cell + n_cells * mask``, bit ``j`` of ``mask`` set while slot ``j`` is present
    (with hidden targets: present and discovered)."""
    bits = (1 << np.arange(b.tables.n_slots, dtype=np.int64)) * b.tables.n_cells
    return b.pos + (_shown_targets(b) @ bits)[None, :]


def _shown_targets(b: Batch) -> np.ndarray:
    """(E, slots): the targets observations show: present (and discovered, when hidden)."""
    present = b.present[:, :-1]
    return present & b.discovered[:, :-1] if b.tables.hidden else present


def grids(b: Batch, show: np.ndarray | None) -> np.ndarray:
    """The ``grid`` observation of every agent, flattened: ``(E, N, C * cells)`` float32.
    ``show``: the rows to draw (``None``: all of them)."""
    tb = b.tables
    e, n, cells = b.num_envs, tb.n_agents, tb.n_cells
    ch = tb.grid_channels
    c = len(ch)
    obs = np.zeros((e, n, c, cells), np.float32)
    obs[:, :, ch.obstacles, :] = _walls(b)[:, None, :]
    for z in range(tb.n_terrain):
        obs[:, :, ch.terrain + z, :] = tb.terrain == z + 1
    obs[:, :, ch.exit, tb.exit_cell] = 1.0
    pos = b.pos.T  # (E, N)
    eidx = np.arange(e)[:, None]
    obs[eidx, np.arange(n)[None, :], ch.own, pos] = 1.0
    if n > 1:
        # Agent j as seen by agent i != j, while j is on the grid.
        see = b.on_grid.T[:, None, :] & ~np.eye(n, dtype=bool)[None, :, :]
        se, si, sj = np.nonzero(see)
        obs[se, si, ch.agents + tb.agent_type[sj], pos[se, sj]] = 1.0
    pe, pt = np.nonzero(_shown_targets(b))
    if len(pe):
        cell = b.target_cell[pe, pt]
        kind = b.target_kind[pe, pt] % tb.n_kinds
        obs[pe, :, ch.targets + kind, cell] = 1.0
        seen = b.visitors[pe, pt, :] | b.helpers[pe, pt, :]
        k, vi = np.nonzero(seen)
        obs[pe[k], vi, ch.visited, cell[k]] = 1.0
    if show is not None:
        obs[~show.T] = 0.0
    return obs.reshape(e, n, c * cells)


class Egocentric:
    """The egocentric ``grid`` view of every agent (``view_radius`` r): the window of
    ``2r+1`` x ``2r+1`` cells centred on the agent, cells off the grid walls, as
    :class:`hadq_env.observations.ObservationEncoder` builds it for one agent. The only dense
    channels, the walls (one padded plane per env) and the terrain (one for the batch), are
    cut out by one fancy indexing each; the exit, the targets, the agents (itself in
    ``self``, the others by type) and its visits are sparse writes at their offsets from the
    agent, kept where they fall inside its window."""

    def __init__(self, b: Batch, radius: int) -> None:
        tb = b.tables
        self.radius = r = radius
        self.side = 2 * r + 1
        z = tb.n_terrain
        self.channels = ch = tb.grid_channels
        self.n_channels = len(ch)
        rows, cols = tb.rows, tb.cols
        self._walls = np.ones((b.num_envs, rows + 2 * r, cols + 2 * r), np.float32)  # off the grid: 1
        # Terrain never changes: every agent's window of it, per cell (rows, cols, z, side, side).
        terrain = np.zeros((z, rows + 2 * r, cols + 2 * r), np.float32)
        plain = np.asarray(tb.terrain).reshape(rows, cols)
        for k in range(z):
            terrain[k, r : r + rows, r : r + cols] = plain == k + 1
        windows = np.lib.stride_tricks.sliding_window_view(terrain, (self.side, self.side), axis=(1, 2))
        self._terrain = np.ascontiguousarray(np.moveaxis(windows, 0, 2)) if z else None
        self._exit = divmod(int(tb.exit_cell), cols)
        # Agent j as seen by agent i != j: the (i, j) pairs and j's channel.
        self._pi, self._pj = np.nonzero(~np.eye(tb.n_agents, dtype=bool))
        self._pair_channel = ch.agents + tb.agent_type[self._pj]

    def __call__(self, b: Batch, show: np.ndarray | None) -> np.ndarray:
        """``(E, N, C, 2r+1, 2r+1)`` float32; ``show``: the rows to draw (``None``: all)."""
        tb = b.tables
        e, n, r, side, cols = b.num_envs, tb.n_agents, self.radius, self.side, tb.cols
        z, ch = tb.n_terrain, self.channels
        eidx = np.arange(e)[:, None]
        pr, pc = np.divmod(b.pos.T, cols)  # (E, N)
        obs = np.zeros((e, n, self.n_channels, side, side), np.float32)
        walls = self._walls
        walls[:, r : r + tb.rows, r : r + cols] = _walls(b).reshape(e, tb.rows, cols)
        wall_windows = np.lib.stride_tricks.sliding_window_view(walls, (side, side), axis=(1, 2))
        obs[:, :, ch.obstacles] = wall_windows[eidx, pr, pc]
        if self._terrain is not None:
            obs[:, :, ch.terrain : ch.terrain + z] = self._terrain[pr, pc]
        # The exit, then the agent itself at the centre.
        er, ec = self._exit[0] - pr + r, self._exit[1] - pc + r
        inside = (er >= 0) & (er < side) & (ec >= 0) & (ec < side)
        ie, ii = np.nonzero(inside)
        obs[ie, ii, ch.exit, er[ie, ii], ec[ie, ii]] = 1.0
        obs[:, :, ch.own, r, r] = 1.0
        if n > 1:  # the others on the grid, by type
            pi, pj = self._pi, self._pj
            dr = pr[:, pj] - pr[:, pi] + r  # (E, pairs): j's row in i's window
            dc = pc[:, pj] - pc[:, pi] + r
            see = b.on_grid.T[:, pj] & (dr >= 0) & (dr < side) & (dc >= 0) & (dc < side)
            se, sk = np.nonzero(see)
            obs[se, pi[sk], self._pair_channel[sk], dr[se, sk], dc[se, sk]] = 1.0
        pe, pt = np.nonzero(_shown_targets(b))
        if len(pe):  # the targets shown, and the ones each agent visited
            tr, tc = np.divmod(b.target_cell[pe, pt], cols)
            dr = tr[:, None] - pr[pe] + r  # (targets, N)
            dc = tc[:, None] - pc[pe] + r
            inside = (dr >= 0) & (dr < side) & (dc >= 0) & (dc < side)
            k, i = np.nonzero(inside)
            kind = ch.targets + b.target_kind[pe, pt] % tb.n_kinds
            obs[pe[k], i, kind[k], dr[k, i], dc[k, i]] = 1.0
            seen = inside & (b.visitors[pe, pt, :] | b.helpers[pe, pt, :])
            k, i = np.nonzero(seen)
            obs[pe[k], i, ch.visited, dr[k, i], dc[k, i]] = 1.0
        if show is not None:
            obs[~show.T] = 0.0
        return obs


def _walls(b: Batch) -> np.ndarray:
    """(E, cells) float32: obstacles, debris and present rubble."""
    walls = b.obstacle.reshape(b.num_envs, -1)
    if b.tables.has_rubble:
        walls = walls | b.cell_rubble.reshape(b.num_envs, -1)
    return walls.astype(np.float32)


def state(b: Batch) -> np.ndarray:
    """``(E, C_s, rows, cols)`` float32: each env's ``state()``."""
    tb = b.tables
    e, cells = b.num_envs, tb.n_cells
    ch = tb.state_channels
    out = np.zeros((e, len(ch), cells), np.float32)
    out[:, ch.obstacles] = _walls(b)
    for z in range(tb.n_terrain):
        out[:, ch.terrain + z] = tb.terrain == z + 1
    out[:, ch.exit, tb.exit_cell] = 1.0
    ai, ae = np.nonzero(b.on_grid)
    out[ae, ch.agents + tb.agent_type[ai], b.pos[ai, ae]] = 1.0
    pe, pt = np.nonzero(b.present[:, :-1])
    out[pe, ch.targets + b.target_kind[pe, pt] % tb.n_kinds, b.target_cell[pe, pt]] = 1.0
    if ch.discovered is not None:  # present targets the team has found
        de, dt = np.nonzero(_shown_targets(b))
        out[de, ch.discovered, b.target_cell[de, dt]] = 1.0
    return out.reshape(e, -1, tb.rows, tb.cols)


def action_masks(b: Batch, show: np.ndarray) -> np.ndarray:
    """(E, N, A) int8: 1 for each action that is not a bump (``stay`` always 1), through the
    cells the agent's type passes; a move into present rubble of a kind the agent cannot
    clear is a bump; one legal action off the grid."""
    tb = b.tables
    a = tb.n_actions
    dest = tb.geo_next.reshape(tb.n_cells, a)[b.pos]  # (N, E, A)
    blocked = b.walled(dest)
    if tb.has_rubble:
        here = np.maximum(dest, 0) + b.env_cell[:, :, None]
        rubble = b.cell_rubble[here]
        if rubble.any():
            blocked |= rubble & ~b.visit_counts(b.cell_slot[here])
    mask = core.moves_mask(
        dest, blocked
    )  # ``stay`` leads to the agent's own cell: 1 unless debris fell there
    inactive = np.zeros(a, np.int8)
    inactive[b.inactive_action] = 1
    mask[~show] = inactive
    return np.ascontiguousarray(mask.transpose(1, 0, 2))
