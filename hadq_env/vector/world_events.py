"""Phase 7 for a whole batch: the world events due at the end of a step, applied at once to
every environment where they are due, in the order of ``scenario.events`` (the contract of
:func:`hadq_env.core.apply_world_events`)."""

from __future__ import annotations

import numpy as np

from hadq_env.core import Event
from hadq_env.graph import neighbours, pieces
from hadq_env.vector.batch_state import BatchState
from hadq_env.vector.debris import debris_eligible
from hadq_env.vector.tables import EVENT_CODES, NEVER, impassable

__all__ = ["apply", "join_pending"]

_SPAWN, _DEBRIS, _OPEN, _JOIN, _LEAVE = (EVENT_CODES[k] for k in ("spawn", "debris", "open", "join", "leave"))


def apply(
    b: BatchState, envs: np.ndarray, rewards: np.ndarray, join_event: Event, t: np.ndarray
) -> np.ndarray | None:
    """Apply the events due at the end of step ``t`` (per env) in the envs of mask ``envs``
    (``t = 0``: at reset); joiners get ``join_event`` and reward 0 in ``rewards``. Returns
    the agents recalled in this step (agent-major mask), or ``None``."""
    tb = b.tables
    ev = b.ev
    every = np.arange(b.num_envs)
    recalled: np.ndarray | None = None
    joined = np.zeros_like(b.active)  # joined in this step: a ``leave`` by type skips them
    for k in range(tb.n_world_events):
        ok = envs & (b.fired[:, k] < ev["count"][:, k])
        if not ok.any():
            continue
        due = b.waiting[:, k] | (ev["at"][:, k] == t)
        rate = ev["rate"][:, k]
        by_rate = ok & (rate >= 0) & (t >= 1) & (t <= ev["until"][:, k])
        if by_rate.any():
            assert b.uniforms is not None
            u = b.uniforms[every, k, np.minimum(t, tb.max_cycles), 0]
            due |= by_rate & (u < rate)
        due &= ok
        if not due.any():
            continue
        es = due.nonzero()[0]
        codes = ev["kind"][es, k]
        for code in np.unique(codes).tolist():
            sub = es[codes == code]
            if code == _LEAVE:
                recalled = _leave(b, k, sub, joined, recalled)
            else:
                _place(b, k, code, sub, t, rewards, joined, join_event)
    return recalled


def _leave(
    b: BatchState, k: int, envs: np.ndarray, joined: np.ndarray, recalled: np.ndarray | None
) -> np.ndarray | None:
    """Recall, in each of ``envs``, the named agent if it is on the grid, or the
    highest-numbered agent of the type on the grid that did not join in this step."""
    tb = b.tables
    by_id = b.ev["leave_agent"][envs, k]
    by_type = b.ev["leave_type"][envs, k]
    candidates = (tb.agent_type[:, None] == by_type[None, :]) & b.active[:, envs] & ~joined[:, envs]
    highest = tb.n_agents - 1 - np.argmax(candidates[::-1], axis=0)
    chosen = np.where(candidates.any(axis=0), highest, -1)
    named = by_id >= 0
    chosen[named] = np.where(b.active[by_id[named], envs[named]], by_id[named], -1)
    b.fired[envs, k] += 1  # applied, whether or not an agent was on the grid
    go = chosen >= 0
    agent, env = chosen[go], envs[go]
    if len(env):
        b.active[agent, env] = False
        b.on_grid[agent, env] = False
        b.events[agent, env] = Event.LEAVE
        if recalled is None:
            recalled = np.zeros_like(b.active)
        recalled[agent, env] = True
    return recalled


def _place(
    b: BatchState,
    k: int,
    code: int,
    envs: np.ndarray,
    t: np.ndarray,
    rewards: np.ndarray,
    joined: np.ndarray,
    join_event: Event,
) -> None:
    """A ``spawn``, ``debris``, ``open`` or ``join`` due in ``envs``: on its fixed cell where
    that is eligible (elsewhere it waits), or on a random eligible cell (none: skipped)."""
    cell = b.ev["cell"][envs, k]
    fixed = cell >= 0
    go_env: list[np.ndarray] = []
    go_cell: list[np.ndarray] = []
    if fixed.any():
        fe, fc = envs[fixed], cell[fixed]
        eligible = _fixed_eligible(b, code, fe, fc)
        b.waiting[fe[~eligible], k] = True
        go_env.append(fe[eligible])
        go_cell.append(fc[eligible])
    if not fixed.all():
        re, rc = _random_cells(b, k, code, envs[~fixed], t)
        go_env.append(re)
        go_cell.append(rc)
    env = np.concatenate(go_env)
    if len(env):
        _put(b, k, code, env, np.concatenate(go_cell), rewards, joined, join_event)


def _fixed_eligible(b: BatchState, code: int, envs: np.ndarray, cell: np.ndarray) -> np.ndarray:
    """Whether each event's fixed ``cell`` in ``envs`` is eligible now (an ``open`` always is:
    on a free cell it applies and does nothing)."""
    tb = b.tables
    if code == _OPEN:
        return np.ones(len(envs), bool)
    at = envs * tb.n_cells + cell
    agent_on = ((b.pos[:, envs] == cell[None, :]) & b.on_grid[:, envs]).any(axis=0)
    eligible = ~b.obstacle[at] & ~agent_on & ~b.cell_present[at]
    if code != _JOIN:
        eligible &= (cell != tb.exit_cell) & ~tb.entry[cell]
    return eligible


def _random_cells(
    b: BatchState, k: int, code: int, envs: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(envs, cells)``: of the envs ``envs`` of a random-cell event, those with an eligible
    cell, and each one's ``eligible[int(u * len(eligible))]`` (cells in reading order)."""
    tb = b.tables
    if code == _OPEN:
        mask = b.obstacle.reshape(b.num_envs, tb.n_cells)[envs]
    else:
        mask = spawn_eligible(b, envs)
        if code == _DEBRIS:
            mask = debris_eligible(b, envs, mask)
        elif code == _SPAWN and tb.typed:
            slot = b.ev["slot"][envs, k] + b.fired[envs, k]
            mask = spawn_reachable(b, envs, b.target_kind[envs, slot], mask)
    count = mask.sum(axis=1)
    has = count > 0
    envs, mask, count = envs[has], mask[has], count[has]
    assert b.uniforms is not None
    u = b.uniforms[envs, k, np.minimum(t[envs], tb.max_cycles), 1]
    nth = (u * count).astype(np.int64)  # ``eligible[int(u * len(eligible))]``
    return envs, np.argmax(np.cumsum(mask, axis=1) > nth[:, None], axis=1)


def _put(
    b: BatchState,
    k: int,
    code: int,
    env: np.ndarray,
    cell: np.ndarray,
    rewards: np.ndarray,
    joined: np.ndarray,
    join_event: Event,
) -> None:
    """Event ``k`` applies on ``cell`` of ``env`` (pairs): the next target or agent of its
    slots appears there, or the cell becomes an obstacle (debris) or free (open)."""
    tb = b.tables
    b.waiting[env, k] = False
    slot = b.ev["slot"][env, k] + b.fired[env, k]
    b.fired[env, k] += 1
    at = env * tb.n_cells + cell
    if code == _SPAWN:
        b.target_cell[env, slot] = cell
        b.cell_slot[at] = slot
        b.present[env, slot] = True
        b.cell_present[at] = True
        if tb.has_rubble:
            b.cell_rubble[at] = tb.blocking[b.target_kind[env, slot]]
    elif code in (_DEBRIS, _OPEN):
        b.obstacle[at] = code == _DEBRIS
        b.refresh_masks(env, cell)
    else:  # join
        b.pos[slot, env] = cell
        b.active[slot, env] = True
        b.on_grid[slot, env] = True
        b.joined[slot, env] = True
        b.events[slot, env] = join_event
        rewards[slot, env] = 0.0
        joined[slot, env] = True


def spawn_eligible(b: BatchState, envs: np.ndarray) -> np.ndarray:
    """``(len(envs), cells)``: where a target may appear (or random debris fall): free, no
    agent on the grid, no present target, not the exit, not a start or an entry cell."""
    tb = b.tables
    n_cells = tb.n_cells
    free = ~b.obstacle.reshape(b.num_envs, n_cells)[envs]
    free &= ~b.cell_present.reshape(b.num_envs, n_cells)[envs]
    free &= ~tb.entry
    free[:, tb.exit_cell] = False
    if tb.n_terrain:
        free &= tb.terrain == 0  # events use plain cells only
    agent, row = np.nonzero(b.on_grid[:, envs])
    free[row, b.pos[agent, envs[row]]] = False
    return free


def passable(b: BatchState, envs: np.ndarray, ty: int) -> np.ndarray:
    """``(len(envs), cells)``: the cells agents of type ``ty`` may enter now (the current
    obstacles unless the type passes "#", not terrain it does not pass; present rubble
    counts as passable), as :func:`hadq_env.core.passable_cells`."""
    tb = b.tables
    obstacle = b.obstacle.reshape(b.num_envs, tb.n_cells)[envs]
    blocked = impassable(obstacle, tb.type_over[ty], tb.type_block[ty][None, :])
    return np.broadcast_to(~blocked, obstacle.shape)


def spawn_reachable(b: BatchState, envs: np.ndarray, kind: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Of ``candidates`` (``(len(envs), cells)``), the cells that enough agents on the grid of
    the clearing types of ``kind`` (per env, batch numbering) reach through the cells their
    types pass: per type for a ``needs`` mapping or an order, else in all
    (:func:`hadq_env.core.spawn_reachable`). One labelling of the grids per agent type."""
    tb = b.tables
    n_cells, exit_cell = tb.n_cells, tb.exit_cell
    by_type = tb.spawn_by_type[kind]  # (D,)
    total = np.zeros(candidates.shape, np.int64)  # clearing agents that reach each cell
    ok = np.ones(candidates.shape, bool)  # every type's count met (``by_type`` envs)
    rows = np.arange(len(envs))
    for ty in range(tb.n_types):
        counts = tb.counts_for[ty, kind]  # (D,)
        agents = (tb.agent_type == ty).nonzero()[0]
        src = b.on_grid[agents][:, envs] & counts[None, :]  # (n_ty, D)
        need = tb.spawn_need[kind, ty]  # (D,)
        if not src.any():
            ok &= ~(by_type & (need > 0))[:, None]
            continue
        walk = passable(b, envs, ty).copy()
        if not tb.exit_requires_clear:
            walk[:, exit_cell] = False  # paths do not pass the open exit
        label = pieces(walk, tb.rows, tb.cols)
        reach = np.zeros(candidates.shape, np.int64)
        for a, agent in enumerate(agents.tolist()):
            cell = b.pos[agent, envs]
            mine = label == label[rows, cell][:, None]
            on_exit = cell == exit_cell
            if not tb.exit_requires_clear and on_exit.any():  # it walks out of the exit
                near = np.zeros((len(envs), n_cells), bool)
                for c in neighbours(tb.rows, tb.cols)[exit_cell]:
                    near |= (label == label[:, c][:, None]) & walk[:, c][:, None]
                mine = np.where(on_exit[:, None], near, mine)
            reach += mine & src[a][:, None]
        total += reach
        ok &= ~(by_type & (need > 0))[:, None] | (reach >= need[:, None])
    enough = np.where(by_type[:, None], ok, total >= tb.needs[kind][:, None])
    return candidates & enough


def join_pending(b: BatchState, t: np.ndarray) -> np.ndarray:
    """(E,): a ``join`` that can still apply at the end of step ``t`` or a later one."""
    ev = b.ev
    t = t[:, None]
    left = (ev["kind"] == _JOIN) & (b.fired < ev["count"])
    at = ev["at"]
    by_at = (at != NEVER) & (t <= at) & (at <= b.tables.max_cycles - 1)
    by_rate = (ev["rate"] >= 0) & (ev["until"] >= t)
    return (left & (b.waiting | by_at | by_rate)).any(axis=1)
