"""The batched engine: every environment of a batch stepped at once, phase by phase.

:class:`Batch` holds the state of all environments as arrays and steps them with the
phases of docs/rules.md "One step", under the core's names and in its order, each one
method called from :meth:`Batch.step`: 1 :meth:`~Batch.intents` (with
:meth:`~Batch.work_on_rubble`), 2 :meth:`~Batch.resolve_collisions`, 3 :meth:`~Batch.move`,
4 :meth:`~Batch.visit_targets`, 5 :meth:`~Batch.reach_exit`, 6 :meth:`~Batch.payouts`,
7 :meth:`~Batch.apply_world_events` (:mod:`hadq_env.vector.world_events`) and 8
:meth:`~Batch.end_of_step` (the step counter, expired windows, discovery of hidden targets,
the end of the episode). Phase 7's events are those due at the end of this step (its
number, ``t + 1``); phase 8 then advances the counter to it.
Agents move through the cells their own type passes (terrain, and obstacles for a type that
passes "#"), and a kind's ``needs`` may count per type.
No phase loops over environments: only the setup of the environments that reset (their
episode generators and layouts) and the choice of the cell of a due random ``debris``
event go env by env, over just those environments.

Agent arrays are ``(n_agents, num_envs)`` so that operations over agents run along long
contiguous rows; target arrays are ``(num_envs, slots + 1)``, the last slot never present.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium.utils import seeding

from hadq_env import core
from hadq_env.core import Event
from hadq_env.vector import world_events
from hadq_env.vector._util import any_true
from hadq_env.vector.collisions import CollisionTable
from hadq_env.vector.tables import LayoutBank, Tables, impassable

__all__ = ["Batch"]

_MOVE = np.array(Event.MOVE, np.int8)  # 0-d constants: numpy converts a scalar operand on every call
_STAY = np.array(Event.STAY, np.int8)
_BUMP = np.array(Event.BUMP, np.int8)
_COLLISION = np.array(Event.COLLISION, np.int8)
_CLEAR = np.array(Event.CLEAR, np.int8)
_PARTIAL = np.array(Event.PARTIAL, np.int8)
_VISIT = np.array(Event.VISIT, np.int8)
_EXIT = np.array(Event.EXIT, np.int8)
_INACTIVE = np.array(Event.INACTIVE, np.int8)
_ZERO = np.array(0, np.int64)


class Batch:
    """The state of every environment of a batch, and the phases that step it."""

    def __init__(self, tables: Tables, fixed_roster: bool, seed: int | None) -> None:
        self.tables = tb = tables
        self.fixed_roster = fixed_roster
        self.seed = seed
        n, e, t1 = tb.n_agents, len(tb.env_scenario), tb.n_slots + 1
        self.num_envs = e
        self.rngs: list[np.random.Generator | None] = [None] * e
        env_scn = tb.env_scenario
        # Per-env constants.
        self.env_cell = np.arange(e, dtype=np.int64)[None, :] * tb.n_cells  # (1, E)
        self.agent_of = np.repeat(np.arange(n, dtype=np.int64), e)  # of flat ``agent * E + env``
        self.env_of = np.tile(np.arange(e, dtype=np.int64), n)
        self.ev = {
            name: getattr(tb, f"ev_{name}")[env_scn]
            for name in ("kind", "at", "rate", "count", "until", "cell", "slot", "leave_agent", "leave_type")
        }
        self.inactive_action = core.STAY if tb.n_actions > core.STAY else 0
        self._allocate(n, e, t1)
        self._setup_sensing()
        # Moves per type: each agent's offset into the per-type tables.
        self._agent_over = tb.type_over[tb.agent_type][:, None]  # (N, 1)
        self._agent_block = (tb.agent_type * tb.n_cells)[:, None]  # (N, 1) into ``type_block`` flat
        self._agent_next = (tb.agent_type * tb.n_cells * tb.n_actions)[:, None]  # into ``type_static_next``
        self._type_block = tb.type_block.reshape(-1)
        self._setup_layouts()
        self._collisions = CollisionTable(n, e, tb.n_cells)
        self._n_actions = np.array(tb.n_actions, np.int64)
        self._exit = np.array(tb.exit_cell, np.int64)
        self._max_cycles = np.array(tb.max_cycles, np.int64)

    def _allocate(self, n: int, e: int, t1: int) -> None:
        """The state arrays (filled by ``reset_envs``) of ``n`` agents, ``e`` envs, ``t1`` slots."""
        tb = self.tables
        self.pos = np.zeros((n, e), np.int64)
        self.active = np.zeros((n, e), bool)  # on the grid and in the episode
        self.on_grid = np.zeros((n, e), bool)
        self.exited = np.zeros((n, e), bool)
        self.joined = np.zeros((n, e), bool)
        self.events = np.zeros((n, e), np.int8)
        self.t = np.zeros(e, np.int64)
        self.layout = np.full(e, -1, np.int64)
        self.obstacle = np.zeros(e * tb.n_cells, bool)  # flat env-cell
        self.cell_slot = np.full(e * tb.n_cells, tb.n_slots, np.int64)
        self.cell_present = np.zeros(e * tb.n_cells, bool)
        self.cell_rubble = np.zeros(e * tb.n_cells, bool)
        self.target_cell = np.zeros((e, t1), np.int64)
        self.target_kind = np.full((e, t1), tb.counts_for.shape[1] - 1, np.int64)
        self.present = np.zeros((e, t1), bool)
        self.visitors = np.zeros((e, t1, n), bool)
        self.helpers = np.zeros((e, t1, n), bool)
        self.vcount = np.zeros((e, t1), np.int64)
        self.deadline = np.zeros((e, t1), np.int64)  # last step of an open window, 0: none
        # Per (env, slot, agent), flat: whether the agent's visit counts and what it pays;
        # per (env, slot): the visits it needs (remade when an env's layout changes).
        self.counts_at = np.zeros(e * t1 * n, bool)
        self.find_at = np.zeros(e * t1 * n, np.float64)
        self.needs_at = np.ones(e * t1, np.int64)
        k = max(tb.n_world_events, 1)
        self.fired = np.zeros((e, k), np.int64)
        self.waiting = np.zeros((e, k), bool)
        self.uniforms = np.zeros((e, k, tb.max_cycles + 1, 2), np.float64) if tb.n_world_events else None
        self.needs_reset = np.zeros(e, bool)
        self.no_discoveries = np.zeros((e, n), np.int64)  # the ``discovered`` info: no hidden targets
        self.no_discoveries.setflags(write=False)
        # Hidden targets: the slots the team has discovered, and what each agent found in this step.
        self.discovered = np.zeros((e, t1), bool)
        self.found = np.zeros((n, e), np.int64)

    def _setup_sensing(self) -> None:
        """Hidden targets: each agent's sensing radius and, on small grids, a distance table."""
        tb = self.tables
        self._agent_sense = tb.sense[tb.agent_type][:, None]  # (N, 1)
        self._chebyshev = None  # (cells * cells,) the Chebyshev distance of two cells, on small grids
        if tb.hidden and tb.n_cells <= 1024:
            r, c = np.divmod(np.arange(tb.n_cells), tb.cols)
            far = np.maximum(np.abs(r[:, None] - r[None, :]), np.abs(c[:, None] - c[None, :]))
            self._chebyshev = far.reshape(-1).astype(np.int64)

    def _setup_layouts(self) -> None:
        """The layout bank, the rows of the fixed layouts and what a reset has to do; gives
        every env its fixed layout."""
        tb = self.tables
        n, e, env_scn = tb.n_agents, self.num_envs, tb.env_scenario
        # Resets: which scenarios draw their episodes, the fixed layouts' rows.
        self._draws = tb.per_episode | (np.asarray([len(w.world_events) for w in tb.worlds]) > 0)
        self._bank = LayoutBank(tb)
        fixed = self._bank.fixed
        self._fixed_present = self._bank.present[fixed]
        self._fixed_cell_present = np.take_along_axis(self._fixed_present, self._bank.cell_slot[fixed], 1)
        # Whether a reset has more to do than replay fixed layouts (draws, rubble, windows, joiners).
        self._any_draws = bool(self._draws[env_scn].any()) or tb.has_rubble or tb.has_within
        self._any_draws |= tb.n_map_agents < n
        self._single = len(tb.scenarios) == 1
        self._env_layout = fixed[env_scn]  # per env: its layout's index in the bank
        self.env_world = [tb.worlds[s] for s in env_scn.tolist()]  # per env: the layout it plays
        self.cell_mask = np.zeros(e * tb.n_cells, np.int64)  # per env-cell: the action mask, 8 int8 packed
        self._bank.copy_to(self, np.arange(e), self._env_layout)
        self._on_map = (np.arange(n) < tb.n_map_agents)[:, None]
        self._reset_events = np.where(self._on_map, Event.NONE, Event.INACTIVE).astype(np.int8)
        self._remake_lookups(np.arange(e))

    # ------------------------------------------------------------------ episodes

    def reset_envs(self, mask: np.ndarray, seeds: Sequence[int | None] | None) -> None:
        """Start a new episode in each env of ``mask``. An env whose scenario has world
        events or per-episode layouts draws its episode from its generator, as
        :func:`hadq_env.core.draw_episode` says (layout, then event entropy): env ``e``'s
        generator is ``seeding.np_random(seeds[e])`` when ``seeds`` is given (or at its first
        episode, from the constructor's seed plus ``e`` or fresh entropy), else it goes on.
        Other envs replay their fixed layout, which draws nothing that could matter."""
        if self.tables.hidden:
            mask = mask.copy()  # it may be ``needs_reset``, which the reset clears
        if not self._any_draws:
            self._replay(mask)
            if self.tables.hidden:
                self.discovered[mask] = False
                self.discover(mask, None)
            return
        tb = self.tables
        envs = mask.nonzero()[0]
        ids = self._env_layout[envs]  # a copy: the fixed envs keep their layout
        drawn = self._draws[tb.env_scenario[envs]].nonzero()[0]
        for j in drawn.tolist():  # the episode generators and layouts: per resetting env
            e = int(envs[j])
            if seeds is not None:
                self.rngs[e], _ = seeding.np_random(seeds[e])
            elif self.rngs[e] is None:
                self.rngs[e], _ = seeding.np_random(None if self.seed is None else self.seed + e)
            rng = self.rngs[e]
            assert rng is not None
            s = int(tb.env_scenario[e])
            scn = tb.scenarios[s]
            index, entropy = core.draw_episode(scn, rng)
            world = tb.worlds[s] if index < 0 else core.world_at(scn, index)
            self.env_world[e] = world
            ids[j] = self._bank.index(s, world)
            if world.world_events:
                assert self.uniforms is not None
                self.uniforms[e, : len(world.world_events)] = core.world_event_stream(world, entropy)
        self._bank.copy_to(self, envs, ids)
        self._env_layout[envs] = ids
        self._reset_common(envs)
        if len(drawn):
            self._remake_lookups(envs[drawn])
        if tb.hidden:
            self.discovered[envs] = False
            self.discover(mask, None)  # after the events at reset; reset pays nothing

    def _replay(self, m: np.ndarray) -> None:
        """:meth:`reset_envs` of a batch whose envs all replay their fixed layout, without
        world events (the common case, so a fast path): agent-major arrays by masked
        copies along their rows, env-major ones by the indices of the envs that reset."""
        np.copyto(self.pos, self.tables.starts[:, None], where=m)
        self.active |= m
        self.on_grid |= m
        np.copyto(self.exited, False, where=m)
        np.copyto(self.events, _ZERO, where=m)  # Event.NONE
        np.putmask(self.t, m, _ZERO)
        e = m.nonzero()[0]
        if self._single:
            self.present[e] = self._fixed_present[0]
            self.cell_present.reshape(self.num_envs, -1)[e] = self._fixed_cell_present[0]
        else:
            s = self.tables.env_scenario[e]
            self.present[e] = self._fixed_present[s]
            self.cell_present.reshape(self.num_envs, -1)[e] = self._fixed_cell_present[s]
        self.visitors[e] = False
        self.helpers[e] = False
        self.vcount[e] = 0
        self.needs_reset[e] = False

    def _reset_common(self, envs: np.ndarray) -> None:
        """What every reset does alike, for the envs ``envs`` (indices), after their rows."""
        tb = self.tables
        self.pos[:, envs] = tb.starts[:, None]
        on_map = self._on_map
        self.active[:, envs] = on_map
        self.on_grid[:, envs] = on_map
        self.joined[:, envs] = on_map
        self.exited[:, envs] = False
        self.events[:, envs] = self._reset_events
        self.t[envs] = 0
        self.visitors[envs] = False
        self.helpers[envs] = False
        self.vcount[envs] = 0
        self.needs_reset[envs] = False
        if tb.has_within:
            self.deadline[envs] = 0
        cell_rows = self.cell_present.reshape(self.num_envs, tb.n_cells)
        slot = self.cell_slot.reshape(self.num_envs, tb.n_cells)[envs]
        present_cell = np.take_along_axis(self.present[envs], slot, axis=1)
        cell_rows[envs] = present_cell
        if tb.has_rubble:
            kind = np.take_along_axis(self.target_kind[envs], slot, axis=1)
            self.cell_rubble.reshape(self.num_envs, tb.n_cells)[envs] = present_cell & tb.blocking[kind]
        if tb.n_world_events:
            self.fired[envs] = 0
            self.waiting[envs] = False
            rewards = np.zeros((tb.n_agents, self.num_envs))
            mask = np.zeros(self.num_envs, bool)
            mask[envs] = True
            world_events.apply(self, mask, rewards, Event.NONE, self.t)

    def refresh_masks(self, env: np.ndarray, cell: np.ndarray) -> None:
        """After debris fell on, or an obstacle opened at, ``cell`` of ``env`` (pairs): the
        action masks of that cell and the cells next to it."""
        tb = self.tables
        a = tb.n_actions
        geo = tb.geo_next.reshape(tb.n_cells, a)
        near = np.concatenate([cell[:, None], geo[cell, :4]], axis=1)  # (P, 5), -1 off the grid
        env5 = np.repeat(env, 5)
        near = near.reshape(-1)
        keep = near >= 0
        env5, near = env5[keep], near[keep]
        dest = geo[near]  # (Q, A)
        walled = self.obstacle[np.maximum(dest, 0) + env5[:, None] * tb.n_cells]
        masks = np.zeros((len(near), 8), np.int8)
        masks[:, :a] = core.moves_mask(dest, walled)
        self.cell_mask[env5 * tb.n_cells + near] = masks.view(np.int64).reshape(-1)

    def _remake_lookups(self, envs: np.ndarray) -> None:
        """Per (env, slot, agent): counts and pays, per (env, slot): needs, for ``envs``."""
        tb = self.tables
        n, t1 = tb.n_agents, tb.n_slots + 1
        kind = self.target_kind[envs]  # (k, t1)
        counts = tb.counts_for[tb.agent_type[None, None, :], kind[:, :, None]]
        find = tb.find[tb.agent_type[None, None, :], kind[:, :, None]]
        self.counts_at.reshape(-1, t1, n)[envs] = counts
        self.find_at.reshape(-1, t1, n)[envs] = find
        self.needs_at.reshape(-1, t1)[envs] = tb.needs[kind]

    # ------------------------------------------------------------------ rules the phases share

    def walled(self, dest: np.ndarray) -> np.ndarray:
        """Whether each agent may not enter its cell ``dest`` (agent-major ``(N, E)`` or
        ``(N, E, A)``; -1 off the grid, read as cell 0): an obstacle (debris included) unless
        its type passes "#", or terrain its type does not pass
        (:func:`~hadq_env.vector.tables.impassable`)."""
        if dest.ndim == 2:
            env_cell, over, block = self.env_cell, self._agent_over, self._agent_block
        else:
            env_cell, over, block = (
                self.env_cell[:, :, None],
                self._agent_over[:, :, None],
                self._agent_block[:, :, None],
            )
        at = np.maximum(dest, _ZERO)
        obstacle = self.obstacle[at + env_cell]
        if not self.tables.moves_by_type:
            return obstacle
        return impassable(obstacle, over, self._type_block[at + block])

    def visit_counts(self, slot: np.ndarray) -> np.ndarray:
        """Whether each agent's visit to target slot ``slot`` of its env (agent-major ``(N, E)``
        or ``(N, E, A)``) would count: a move into rubble it cannot clear is a bump."""
        tb = self.tables
        extra = (1,) * (slot.ndim - 2)
        e = np.arange(self.num_envs).reshape(1, -1, *extra)
        agent = np.arange(tb.n_agents).reshape(-1, 1, *extra)
        return self.counts_at[((e * (tb.n_slots + 1) + slot) * tb.n_agents) + agent]

    def exit_open(self) -> np.ndarray:
        """(E,): with ``exit_requires_clear``, whether no target is present (else always open)."""
        return ~np.logical_or.reduce(self.present, axis=1)

    # ------------------------------------------------------------------ one step

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every env one step with agent-major checked ``actions`` (N, E), phase by
        phase as docs/rules.md "One step" says; the envs whose episode ended in the previous
        step are reset instead (their actions ignored, reward 0, no flag). Returns
        agent-major ``(rewards, terminated, truncated)``."""
        resetting = self.needs_reset
        act = self.active  # who takes part: the agents on the grid at the start of the step
        idx = self.pos * self._n_actions + actions  # each agent's entry in the move tables
        dest, bump, mover, stay, workers = self.intents(idx, act)
        moving, collided = self.resolve_collisions(act, dest, mover, bump)
        events = self.move(act, dest, moving, bump, stay, workers, collided)
        paid, extra = self.visit_targets(moving, workers, act, events)
        on_exit = self.reach_exit(act, moving, events)
        rewards = self.payouts(idx, act, events, moving, paid, extra)
        took_part = act.copy() if self.tables.hidden and self.tables.team else act  # joins change it
        recalled = self.apply_world_events(rewards, resetting)
        rewards, terminated, truncated = self.end_of_step(rewards, took_part, on_exit, recalled, resetting)
        if any_true(resetting):
            self.reset_envs(resetting, None)
        return rewards, terminated, truncated

    def intents(
        self, idx: np.ndarray, act: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Phase 1: ``(dest, bump, mover, stay, workers)``. ``dest`` is each agent's wanted
        cell (-1: a bump), ``workers`` the agents whose move into present rubble of a kind
        they clear is work on it from where they stand (``None``: nobody)."""
        tb = self.tables
        if tb.per_env_obstacles:  # obstacles differ or change: each env's own
            dest = tb.geo_next[idx]
            dest = np.where((dest >= _ZERO) & ~self.walled(dest), dest, -1)
        elif tb.moves_by_type:  # fixed obstacles: the moves compiled per type (a fast path)
            dest = tb.type_static_next[idx + self._agent_next]
        else:  # fixed obstacles: the moves compiled once (a fast path)
            dest = tb.static_next[idx]
        bump = (dest < _ZERO) & act
        mover = act ^ bump  # bumps are active agents
        stay = None
        if tb.allow_stay:
            stay = (dest == self.pos) & act
            mover ^= stay  # as are stays, and a stay is no bump
        if tb.has_rubble and any_true(self.cell_rubble):
            return self.work_on_rubble(dest, bump, mover, stay)
        return dest, bump, mover, stay, None

    def work_on_rubble(
        self, dest: np.ndarray, bump: np.ndarray, mover: np.ndarray, stay: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Part of phase 1: a move into present rubble is a bump for an agent whose visit
        would not count, and work on it from where the agent stands for one whose would."""
        into = mover & self.cell_rubble[np.maximum(dest, 0) + self.env_cell]
        if not any_true(into):
            return dest, bump, mover, stay, None
        slot = self.cell_slot[np.maximum(dest, 0) + self.env_cell]
        can = self.visit_counts(slot)
        workers = into & can
        bump = bump | (into & ~can)
        mover = mover & ~into
        dest = np.where(into, -1, dest)
        self._work_slot = slot
        return dest, bump, mover, stay, workers if any_true(workers) else None

    def resolve_collisions(
        self, act: np.ndarray, dest: np.ndarray, mover: np.ndarray, bump: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Phase 2, ``(moving, collided)``: movers that stay unblocked after same-cell, swap
        and into-a-stationary-occupant conflicts are resolved to a fixed point, and every
        agent that collides (blocked, or run into while standing still without bumping).
        Moves onto the exit, open at the start of the step, are not checked.

        No pair of agents is compared: see :class:`~hadq_env.vector.collisions.CollisionTable`."""
        if self.tables.n_agents == 1:
            return mover, None
        if self.tables.exit_requires_clear:
            checked = mover & ~((dest == self._exit) & self.exit_open())
        else:
            checked = mover & (dest != self._exit)
        table = self._collisions
        want, here, dup, wanter, first = table.claim(act, self.pos, dest, checked)
        wanted = wanter >= first
        has_dup = any_true(dup)
        if not (has_dup or any_true(wanted)):
            return mover, None
        return table.block(mover, bump, want, here, dup if has_dup else None, wanter, wanted, first)

    def move(
        self,
        act: np.ndarray,
        dest: np.ndarray,
        moving: np.ndarray,
        bump: np.ndarray,
        stay: np.ndarray | None,
        workers: np.ndarray | None,
        collided: np.ndarray | None,
    ) -> np.ndarray:
        """Phase 3: unblocked agents move; returns the events so far (``events``, which the
        later phases update in place)."""
        self.pos = np.where(moving, dest, self.pos)
        events = moving.view(np.int8) * _MOVE  # the masks are disjoint
        events += bump.view(np.int8) * _BUMP
        if stay is not None:
            events += stay.view(np.int8) * _STAY
        if workers is not None:
            events += workers.view(np.int8) * _STAY
        if collided is not None:
            np.putmask(events, collided, _COLLISION)
        events += (~act).view(np.int8) * _INACTIVE
        self.events = events
        return events

    def visit_targets(
        self, moving: np.ndarray, workers: np.ndarray | None, act: np.ndarray, events: np.ndarray
    ) -> tuple[tuple[np.ndarray, np.ndarray] | None, np.ndarray | None]:
        """Phase 4: counted visits, removals and partial help of the movers that reached a
        present target and of the rubble workers, in ``possible_agents`` order per target.
        Updates the targets and ``events``; returns the flat indices and find rewards of
        paid visits, and the joint payouts (agent-major), if any.

        Only rubble is visited by several agents in one step (a cell takes one mover); its
        visits go in rounds, the ``r``-th visitor of every target in round ``r``."""
        here = self.pos + self.env_cell
        hit = self.cell_present[here] & moving
        if workers is None:
            if not any_true(hit):
                return None, None
            flat = hit.reshape(-1).nonzero()[0]
            return self._visit_round(flat, self.cell_slot[here.reshape(-1)[flat]], act, events, first=True)
        flat = hit.reshape(-1).nonzero()[0]
        slot = self.cell_slot[here.reshape(-1)[flat]]
        w_flat = workers.reshape(-1).nonzero()[0]
        flat = np.concatenate([flat, w_flat])
        slot = np.concatenate([slot, self._work_slot.reshape(-1)[w_flat]])
        et = self.env_of[flat] * (self.tables.n_slots + 1) + slot
        order = np.lexsort((self.agent_of[flat], et))
        et_sorted = et[order]
        start = np.r_[True, et_sorted[1:] != et_sorted[:-1]]
        rank = np.arange(len(order)) - np.maximum.accumulate(np.where(start, np.arange(len(order)), 0))
        paid: list[tuple[np.ndarray, np.ndarray]] = []
        extra: np.ndarray | None = None
        for r in range(int(rank.max()) + 1):
            sel = order[rank == r]
            r_paid, r_extra = self._visit_round(flat[sel], slot[sel], act, events, first=r == 0)
            if r_paid is not None:
                paid.append(r_paid)
            if r_extra is not None:
                extra = r_extra if extra is None else extra + r_extra
        if not paid:
            return None, extra
        return (np.concatenate([p[0] for p in paid]), np.concatenate([p[1] for p in paid])), extra

    def _visit_round(
        self, flat: np.ndarray, slot: np.ndarray, act: np.ndarray, events: np.ndarray, first: bool
    ) -> tuple[tuple[np.ndarray, np.ndarray] | None, np.ndarray | None]:
        """Visits of the agents ``flat`` (``agent * num_envs + env``) to present slots
        ``slot``, at most one per target (``first``: the targets are known present)."""
        tb = self.tables
        hi, he = self.agent_of[flat], self.env_of[flat]
        et = he * (tb.n_slots + 1) + slot
        seen = et * tb.n_agents + hi  # into visitors, helpers, counts_at and find_at: (env, target, agent)
        new_visit, partial = self._counted(hi, et, seen, first)
        if not (any_true(new_visit) or any_true(partial)):
            return None, None  # only repeated visits: nothing changes, nothing is paid
        vcount = self.vcount.reshape(-1)
        if tb.has_within:
            kind = self.target_kind.reshape(-1)[et]
            opens = new_visit & (vcount[et] == 0) & (tb.within[kind] > 0)
            self.deadline.reshape(-1)[et[opens]] = self.t[he[opens]] + 1 + tb.within[kind[opens]]
        self.visitors.reshape(-1)[seen[new_visit]] = True
        vcount[et[new_visit]] += 1  # distinct targets: each at most once
        needs = self.needs_at[et]
        cleared = new_visit & (vcount[et] >= needs)
        if any_true(cleared):
            self._remove(et[cleared], he[cleared])
        visit = new_visit & ~cleared
        self.helpers.reshape(-1)[seen[partial]] = True
        flat_events = events.reshape(-1)
        before = flat_events[flat]  # a visit that does not count keeps its move, stay or collision
        flat_events[flat] = np.where(
            cleared, _CLEAR, np.where(visit, _VISIT, np.where(partial, _PARTIAL, before))
        )
        paid = cleared | partial
        if tb.visit_pays:
            paid |= visit
        joint = cleared & (needs > 1)
        extra = (
            self._joint_payouts(he[joint], et[joint], hi[joint], act)
            if tb.joint_clear and any_true(joint)
            else None
        )
        return (flat[paid], self.find_at[seen[paid]]), extra

    def _counted(
        self, hi: np.ndarray, et: np.ndarray, seen: np.ndarray, first: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(new_visit, partial)`` of visits by agents ``hi`` to targets ``et``: a first
        counted visit (its type counts, in the kind's order, while its type's count is not
        met), or partial help (with ``partial_once``: the agent's first)."""
        tb = self.tables
        counts = self.counts_at[seen]
        new_visit = counts & ~self.visitors.reshape(-1)[seen]
        partial = ~counts
        if not first:  # rubble removed by an earlier visitor leaves the others as they are
            live = self.present.reshape(-1)[et]
            new_visit &= live
            partial &= live
        if tb.has_order:
            next_type = tb.order[self.target_kind.reshape(-1)[et], self.vcount.reshape(-1)[et]]
            new_visit &= (next_type < 0) | (next_type == tb.agent_type[hi])
        if tb.has_type_needs:  # a needs mapping: the visit counts while its type's count is not met
            ty = tb.agent_type[hi]
            same_type = tb.agent_type[None, :] == ty[:, None]  # (V, N)
            of_type = (self.visitors.reshape(-1, tb.n_agents)[et] & same_type).sum(axis=1)
            new_visit &= of_type < tb.type_need[self.target_kind.reshape(-1)[et], ty]
        if tb.partial_once:
            partial &= ~self.helpers.reshape(-1)[seen]
        return new_visit, partial

    def _joint_payouts(self, je: np.ndarray, jt: np.ndarray, ji: np.ndarray, act: np.ndarray) -> np.ndarray:
        """(N, E): the ``clear`` joint payouts of joint targets ``jt`` removed by agents ``ji``
        in envs ``je``: every other counted visitor still in the episode gets its find reward."""
        n = self.tables.n_agents
        others = self.visitors.reshape(-1, n)[jt] & act[:, je].T
        others[np.arange(len(je)), ji] = False
        pay = np.where(others, self.find_at.reshape(-1, n)[jt], 0.0)
        extra = np.zeros((self.num_envs, n), np.float64)
        np.add.at(extra, je, pay)
        return extra.T

    def reach_exit(self, act: np.ndarray, moving: np.ndarray, events: np.ndarray) -> np.ndarray:
        """Phase 5: the movers on the exit, if it is open now (after this step's removals),
        leave the grid (``EXIT``); returns them (agent-major mask)."""
        on_exit = (self.pos == self._exit) & moving
        if self.tables.exit_requires_clear:
            on_exit &= self.exit_open()
        if any_true(on_exit):
            np.putmask(events, on_exit, _EXIT)
            self.active = act & ~on_exit
            self.on_grid &= ~on_exit
            self.exited |= on_exit
        return on_exit

    def payouts(
        self,
        idx: np.ndarray,
        act: np.ndarray,
        events: np.ndarray,
        moving: np.ndarray,
        paid: tuple[np.ndarray, np.ndarray] | None,
        extra: np.ndarray | None,
    ) -> np.ndarray:
        """Phase 6: the base reward of each outcome (``paid``: the find rewards of paid
        visits) with distance shaping, the joint payouts ``extra``, and the team sum over the
        agents that took part (with hidden targets it comes after discovery, in phase 8)."""
        tb = self.tables
        base = tb.event_reward[events]
        if paid is not None:
            base.reshape(-1)[paid[0]] = paid[1]
        if tb.shaping:
            base += tb.shaping_move[idx] * moving
        rewards = base if extra is None else extra + base
        if tb.team and not tb.hidden:
            rewards = np.where(act, rewards.sum(axis=0), 0.0)
        return rewards

    def apply_world_events(self, rewards: np.ndarray, resetting: np.ndarray) -> np.ndarray | None:
        """Phase 7: the world events due at the end of this step (step ``t + 1``: the counter
        advances in phase 8) in the envs whose episode goes on; returns the agents recalled."""
        if not self.tables.n_world_events:
            return None
        t = self.t + 1
        going_on = ~(self.episode_over(t) | resetting)
        if not any_true(going_on):
            return None
        return world_events.apply(self, going_on, rewards, Event.JOIN, t)

    def end_of_step(
        self,
        rewards: np.ndarray,
        took_part: np.ndarray,
        on_exit: np.ndarray,
        recalled: np.ndarray | None,
        resetting: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Phase 8, ``(rewards, terminated, truncated)``: the step counter advances, timed
        targets whose window ended lose their progress, hidden targets are discovered (after
        the world events, so a spawned target can be found in the step it appears; their
        reward comes before the team sum, which with hidden targets is taken here, over the
        agents that took part), and truncation and the end of the episode are decided."""
        tb = self.tables
        self.t += 1
        if tb.has_within:
            self.expire_windows()
        if tb.hidden:
            self.discover(~resetting, rewards)
            if tb.team:
                rewards = np.where(took_part, rewards.sum(axis=0), 0.0)
        terminated, truncated = self._done(on_exit, recalled, resetting)
        return rewards, terminated, truncated

    def discover(self, envs: np.ndarray, rewards: np.ndarray | None) -> None:
        """Hidden targets, in the envs of mask ``envs``: every present, undiscovered target
        within the sensing radius (Chebyshev) of an agent on the grid is discovered for the
        whole team, for good. ``found`` counts the targets each agent sees in this step; each
        adds ``rewards.discover`` to its reward in ``rewards`` (``None``: at reset, nothing is
        paid; a joiner is paid nothing in its join step). The other envs' counts are kept."""
        tb = self.tables
        found = np.zeros_like(self.found)
        hidden = self.present & ~self.discovered
        hidden &= envs[:, None]
        if any_true(hidden):
            he, ht = hidden.nonzero()  # (env, slot) pairs, by env
            cell = self.target_cell[he, ht]
            pos = self.pos[:, he]  # (N, P)
            sense = self._agent_sense
            if self._chebyshev is not None:
                seen = self._chebyshev[pos * tb.n_cells + cell] <= sense
            else:
                cols = tb.cols
                seen = np.abs(pos // cols - cell // cols) <= sense
                seen &= np.abs(pos % cols - cell % cols) <= sense
            seen &= self.on_grid[:, he]
            self.discovered[he, ht] |= seen.any(axis=0)
            first = np.r_[True, he[1:] != he[:-1]].nonzero()[0]  # each env's first pair
            found[:, he[first]] = np.add.reduceat(seen.view(np.int8), first, axis=1, dtype=np.int64)
            if rewards is not None and tb.discover_reward:
                pay = found * tb.discover_reward
                pay[self.events == Event.JOIN] = 0.0
                rewards += pay
        np.copyto(self.found, found, where=envs[None, :])

    def _remove(self, et: np.ndarray, env: np.ndarray) -> None:
        """Remove the targets ``et`` (flat ``env * (slots + 1) + slot``) of envs ``env``."""
        tb = self.tables
        self.present.reshape(-1)[et] = False
        cell = self.target_cell.reshape(-1)[et] + env * tb.n_cells
        self.cell_present[cell] = False
        if tb.has_rubble:
            self.cell_rubble[cell] = False
        if tb.has_within:
            self.deadline.reshape(-1)[et] = 0

    def expire_windows(self) -> None:
        """A timed target not removed by the last step of its window loses its progress
        (its counted visitors are forgotten; partial help stays paid)."""
        late = (self.deadline > 0) & (self.t[:, None] >= self.deadline)
        if any_true(late):
            self.visitors[late] = False
            self.vcount[late] = 0
            self.deadline[late] = 0

    def episode_over(self, t: np.ndarray | None = None) -> np.ndarray:
        """(E,): after ``max_cycles`` steps (``t``: the step counter, default ``self.t``); or
        no agent on the grid (fixed roster: and no join can still happen; dynamic roster:
        pending joins are dropped)."""
        t = self.t if t is None else t
        over = t >= self._max_cycles
        nobody = ~np.logical_or.reduce(self.active, axis=0)
        if self.fixed_roster and self.tables.n_world_events:
            nobody &= ~world_events.join_pending(self, t)
        return over | nobody

    def _done(
        self, on_exit: np.ndarray, recalled: np.ndarray | None, resetting: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Phase 8's flags, ``(terminated, truncated)``. Dynamic roster: an agent that exited
        is terminated, a recalled one truncated, and at the end every agent still in the
        episode is truncated. Fixed roster: nobody is done before the end; then every agent
        that exited is terminated and every other one truncated, in the same step."""
        over = self.episode_over() & ~resetting
        ended = any_true(over)
        if self.fixed_roster:
            if ended:
                terminated = self.exited & over
                truncated = ~self.exited & over
            else:
                terminated = np.zeros_like(on_exit)
                truncated = np.zeros_like(on_exit)
        else:
            terminated = on_exit
            truncated = self.active & over if ended else np.zeros_like(on_exit)
            if recalled is not None:
                truncated = truncated | recalled
        if ended:
            self.active = self.active & ~over
        self.needs_reset = over
        return terminated, truncated
