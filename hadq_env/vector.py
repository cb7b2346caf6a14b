"""A batched rescue world: ``num_envs`` copies stepped in lockstep with numpy.

:class:`RescueVectorEnv` applies the rules of :mod:`hadq_env.core` (docs/rules.md) to
every environment at once. It reads the same static tables (:class:`hadq_env.core.World`:
``next_cell``, ``target_cell``, ``target_kind``, ``counts_for``, ``needs``, ``find``,
``distance``, ``action_mask``) as numpy views and returns the same
:class:`~hadq_env.core.Event` codes; ``tests/test_vector.py`` checks it step for step
against ``rescue_v0.parallel_env`` over random scenarios.

Autoreset follows Gymnasium's ``AutoresetMode.NEXT_STEP``: the step in which the last
agent of an environment terminates or truncates returns that environment's final
observation; the *next* ``step`` call ignores its actions for that environment, resets
it and returns the reset observation with reward 0, ``terminated = truncated = False``
and the reset infos (``event`` = ``Event.NONE``). See ``docs/performance.md``.

Scenarios with world events, per-episode layouts or ordered, timed or blocking target
kinds (the dynamic world) are stepped with
the fixed-roster semantics of ``rescue_v0.parallel_env(..., roster="fixed")``: every agent
keeps its row, agents off the grid are ``INACTIVE``, and an environment's episode ends when
no agent is active and no join is pending, or at ``max_cycles``. Each environment is an
episode of :mod:`hadq_env.core`, stepped in turn (a Python loop, not numpy), and draws its
randomness as that ParallelEnv does: sub-env ``e`` owns a generator
``gymnasium.utils.seeding.np_random(seed + e)``, made at the first reset from the reset's
``seed`` (else the constructor's, else fresh entropy) and remade by every
``reset(seed=...)``; each of its episodes, the autoresets included, draws from it the layout
index (per-episode layouts only) and then the event-stream entropy, as ``reset()`` without
a seed does. So sub-env ``e`` plays exactly the episodes of a ParallelEnv reset first with
``seed + e`` and then without a seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from hadq_env import core
from hadq_env.core import STAY, Event, State, World
from hadq_env.observations import MAX_MASKED_TARGETS, ObservationEncoder, grid_channels, static_grid
from hadq_env.scenario import Scenario
from hadq_env.scenarios import resolve as resolve_scenario

__all__ = ["VECTOR_OBS_MODES", "RescueVectorEnv", "compatible"]

VECTOR_OBS_MODES = ("position", "position_targets", "flat", "grid")

try:  # gymnasium >= 1.1 names the autoreset modes
    from gymnasium.vector import AutoresetMode

    _NEXT_STEP: Any = AutoresetMode.NEXT_STEP
except ImportError:  # pragma: no cover - gymnasium 1.0
    _NEXT_STEP = "NextStep"

_E_NONE = int(Event.NONE)
_E_MOVE = int(Event.MOVE)
_E_STAY = int(Event.STAY)
_E_BUMP = int(Event.BUMP)
_E_COLLISION = int(Event.COLLISION)
_E_CLEAR = int(Event.CLEAR)
_E_PARTIAL = int(Event.PARTIAL)
_E_VISIT = int(Event.VISIT)
_E_EXIT = int(Event.EXIT)
# The same as 0-d arrays for the numpy step (numpy converts a scalar operand on every call).
_MOVE_8 = np.array(_E_MOVE, np.int8)
_STAY_8 = np.array(_E_STAY, np.int8)
_BUMP_8 = np.array(_E_BUMP, np.int8)
_COLLISION_8 = np.array(_E_COLLISION, np.int8)
_CLEAR_8 = np.array(_E_CLEAR, np.int8)
_PARTIAL_8 = np.array(_E_PARTIAL, np.int8)
_VISIT_8 = np.array(_E_VISIT, np.int8)
_EXIT_8 = np.array(_E_EXIT, np.int8)
_ZERO = np.array(0, np.int64)

# Fields that every scenario of a batch must share; the targets, and who a kind counts for,
# how many it needs and what it pays, may differ.
_SHARED_WORLD = (
    "rows",
    "cols",
    "n_actions",
    "types",
    "kinds",
    "agent_type",
    "starts",
    "exit_cell",
    "obstacle",
    "distance",
)
_SHARED_SCENARIO = (
    "shaping",
    "max_cycles",
    "allow_stay",
    "joint_payout",
    "partial_once",
    "exit_requires_clear",
    "reward_mode",
)


class RescueVectorEnv:
    """``num_envs`` rescue worlds in lockstep; arrays are ``(num_envs, n_agents, ...)``
    with agents in ``possible_agents`` order.

    ``scenario`` is what ``rescue_v0.parallel_env`` accepts, or a sequence of them with
    one per environment: they must share the map, agents, kind names and rules and may
    differ in their targets (experiment 3's target counts), which are padded to the largest
    count with targets that are never present, and in their kinds' ``clear_by``, ``needs``
    and find rewards (experiment 1's homogeneous kinds next to experiment 2's). A batch with
    world events or per-episode layouts is stepped env by env by the core with the fixed
    roster (module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"name": "rescue_v0_vector", "autoreset_mode": _NEXT_STEP}
    # Dynamic state, one row per environment.
    _pos: np.ndarray
    _active: np.ndarray
    _on_grid: np.ndarray
    _present: np.ndarray
    _visitors: np.ndarray
    _helpers: np.ndarray
    _vcount: np.ndarray
    _t: np.ndarray
    _events: np.ndarray
    _cell_present: np.ndarray
    _pos_env: np.ndarray
    _needs_reset: np.ndarray

    def __init__(
        self,
        scenario: str | Path | Scenario | Sequence[str | Path | Scenario],
        num_envs: int,
        *,
        obs_mode: str = "position",
        seed: int | None = None,
        **overrides: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"RescueVectorEnv: num_envs must be a positive integer, got {num_envs!r}")
        if obs_mode not in VECTOR_OBS_MODES:
            raise ValueError(
                f"RescueVectorEnv: obs_mode must be one of {', '.join(VECTOR_OBS_MODES)}; got {obs_mode!r}"
            )
        self.num_envs = n_envs = int(num_envs)
        self.obs_mode = obs_mode
        scns, env_scn = _resolve_batch(scenario, n_envs, overrides)
        self._core: _CoreBatch | None = None
        if any(_is_dynamic(item) for item in scns):
            self._init_core(scns, env_scn, seed)
            return
        worlds = [World.from_scenario(s) for s in scns]
        _check_compatible(worlds)
        self.scenarios: tuple[Scenario, ...] = tuple(scns)
        self.worlds: tuple[World, ...] = tuple(worlds)
        self.scenario = scns[0]
        self.world = w = worlds[0]
        self.possible_agents: list[str] = list(self.scenario.agent_ids)
        self.n_agents = n = w.n_agents
        self.n_actions = w.n_actions
        self.n_cells = w.n_cells
        self.n_targets_max = n_t = max(x.n_targets for x in worlds)
        if obs_mode == "position_targets" and n_t > MAX_MASKED_TARGETS:
            raise ValueError(
                f"RescueVectorEnv: obs_mode 'position_targets' supports at most {MAX_MASKED_TARGETS} "
                f"targets; scenario {scns[[x.n_targets for x in worlds].index(n_t)].name!r} has {n_t}"
            )
        scn = self.scenario
        n_cells = w.n_cells

        # Static tables: numpy views of the World tuples.
        self._next = np.asarray(w.next_cell, np.int64).reshape(-1)  # cell * n_actions + action
        self._dist = np.asarray(w.distance, np.float64)
        self._agent_type = np.asarray(w.agent_type, np.int64)
        # Who a kind counts for, how many it needs and what it pays may differ between the
        # scenarios of a batch: kinds are numbered ``scenario * n_kinds + kind`` below, and a
        # last kind that nothing counts for stands in for a world without kinds.
        n_kinds, n_types = len(w.kinds), len(w.types)
        self._counts_for = np.concatenate(
            [np.asarray(x.counts_for, bool).reshape(n_types, n_kinds) for x in worlds]
            + [np.zeros((n_types, 1), bool)],
            axis=1,
        )
        self._needs = np.concatenate([np.asarray(x.needs, np.int64) for x in worlds] + [np.ones(1, np.int64)])
        self._find = np.concatenate(
            [np.asarray(x.find, np.float64).reshape(n_types, n_kinds) for x in worlds]
            + [np.zeros((n_types, 1))],
            axis=1,
        )
        self._starts = np.asarray(w.starts, np.int64)
        # Shaping per (cell, action) of a move: +shaping nearer the exit, -shaping farther.
        nxt = np.asarray(w.next_cell, np.int64)
        d0, d1 = self._dist[:, None], self._dist[np.maximum(nxt, 0)]
        sign = np.where(nxt < 0, 0.0, (d1 < d0).astype(np.float64) - (d1 > d0))
        self._shaping_move = (float(scn.shaping) * sign).reshape(-1)
        # Info rows gathered as one machine word per cell ([row, col] as complex128 and
        # the action mask as int32 when it has 4 entries), then viewed back.
        cell_rc = np.stack(np.divmod(np.arange(n_cells, dtype=np.int64), w.cols), axis=1)
        self._cell_rc = np.ascontiguousarray(cell_rc).view(np.complex128).reshape(-1)
        mask = np.array([w.action_mask(c) for c in range(n_cells)], np.int8)
        if mask.shape[1] == 4:
            self._cell_mask: np.ndarray = mask.view(np.int32).reshape(-1)
        else:
            padded = np.zeros((n_cells, 8), np.int8)
            padded[:, : mask.shape[1]] = mask
            self._cell_mask = padded.view(np.int64).reshape(-1)
        # Per scenario: the target on each cell (n_t = "none", a column never present),
        # each target's kind (numbered per scenario) and cell, and which targets exist.
        s_count = len(worlds)
        self._cell_target = np.full((s_count, n_cells), n_t, np.int64)
        own_kind = np.zeros((s_count, n_t + 1), np.int64)  # the kind in its scenario's kinds
        self._target_cell = np.zeros((s_count, n_t + 1), np.int64)
        self._init_present = np.zeros((s_count, n_t + 1), bool)
        for s, ws in enumerate(worlds):
            for j, cell in enumerate(ws.target_cell):
                self._cell_target[s, cell] = j
                own_kind[s, j] = ws.target_kind[j]
                self._target_cell[s, j] = cell
                self._init_present[s, j] = True
        self._target_kind = np.arange(s_count, dtype=np.int64)[:, None] * n_kinds + own_kind
        self._env_scn = env_scn  # (E,) scenario index
        self.env_scenario = env_scn.copy()  # per env: its index into ``scenarios``
        self.env_scenario.setflags(write=False)
        self._single = s_count == 1
        self._init_cell_present = self._cell_target < n_t  # (S, cells)
        self._env_init_present = self._init_present[env_scn]  # (E, n_t + 1)
        self._env_cell = np.arange(n_envs, dtype=np.int64)[None, :] * n_cells  # (1, E)
        self._bits = (1 << np.arange(n_t, dtype=np.int64)) * n_cells
        # Flat lookups, one indexing each: env-cell ``env * n_cells + cell`` plus
        # ``_scenario_shift[env]`` is the cell's index into ``_cell_target`` flat; per target
        # ``env * (n_t + 1) + j``, the visits it needs; per (env, target, agent), whether the
        # agent's visit counts and what it pays.
        self._scenario_shift = (env_scn - np.arange(n_envs)) * n_cells
        kind_at = self._target_kind[env_scn]  # (E, n_t + 1)
        self._needs_at = self._needs[kind_at].reshape(-1)
        by_agent = (self._agent_type[None, None, :], kind_at[:, :, None])
        self._counts_at = self._counts_for[by_agent].reshape(-1)
        self._find_at = self._find[by_agent].reshape(-1)
        # Agent and env of a flat agent index ``agent * num_envs + env``.
        self._agent_of = np.repeat(np.arange(n, dtype=np.int64), n_envs)
        self._env_of = np.tile(np.arange(n_envs, dtype=np.int64), n)

        # Rules as numbers.
        rw = scn.rewards
        table = np.full(9, rw.step, np.float64)
        table[_E_NONE] = 0.0
        table[_E_BUMP] = rw.bump
        table[_E_COLLISION] = rw.collision
        table[_E_EXIT] = rw.exit
        self._event_reward = table
        self._shaping = bool(scn.shaping)
        # Speed trick: constants as 0-d arrays, which numpy does not convert on every call.
        self._max_cycles = np.array(scn.max_cycles, np.int64)
        self._exit = np.array(w.exit_cell, np.int64)
        self._n_actions_0d = np.array(w.n_actions, np.int64)
        self._n_actions_u64 = np.array(w.n_actions, np.uint64)
        self._stay_allowed = scn.allow_stay
        self._exit_requires_clear = scn.exit_requires_clear
        self._partial_once = scn.partial_once
        self._joint_clear = scn.joint_payout == "clear"
        self._visit_pays = scn.joint_payout == "visit"
        self._team = scn.reward_mode == "team"

        # Observation layout (the ``grid`` channels of hadq_env.observations).
        self._n_types = len(w.types)
        self._n_channels = len(grid_channels(w))
        self._static = static_grid(w).reshape(self._n_channels, n_cells)
        self._target_channel = 3 + self._n_types + own_kind  # (S, n_t + 1)
        self._visited_channel = self._n_channels - 1

        # Spaces.
        self.single_action_space = spaces.Discrete(w.n_actions)
        self.action_space = spaces.MultiDiscrete(np.full((n_envs, n), w.n_actions, np.int64), seed=seed)
        self.single_observation_space: spaces.Space[Any]
        self.observation_space: spaces.Space[Any]
        if obs_mode == "position":
            self.single_observation_space = spaces.Discrete(n_cells)
            self.observation_space = spaces.MultiDiscrete(np.full((n_envs, n), n_cells, np.int64))
        elif obs_mode == "position_targets":
            size = n_cells * 2**n_t
            self.single_observation_space = spaces.Discrete(size)
            self.observation_space = spaces.MultiDiscrete(np.full((n_envs, n), size, np.int64))
        else:
            shape: tuple[int, ...] = (self._n_channels, w.rows, w.cols)
            if obs_mode == "flat":
                shape = (self._n_channels * n_cells,)
            self.single_observation_space = spaces.Box(0.0, 1.0, shape, np.float32)
            self.observation_space = spaces.Box(0.0, 1.0, (n_envs, n, *shape), np.float32)
        self.single_observation_space.seed(seed)
        self.observation_space.seed(seed)

        self._eidx = np.arange(n_envs, dtype=np.int64)[:, None]
        self._aidx = np.arange(n, dtype=np.int64)[None, :]
        self._not_self = ~np.eye(n, dtype=bool)
        # The collision table (see _resolve): per env * n_cells + cell, then one slot per
        # agent for agents that want no cell, then one that nobody writes.
        index_type = np.int8 if n < 2**5 else np.int16 if n < 2**13 else np.int32
        self._wanter = np.full(n_envs * n_cells + n * n_envs + 1, -1, index_type)
        self._stamp_max = int(np.iinfo(index_type).max) - n
        self._stamp = -n
        self._n_envs = np.array(n_envs, np.int64)
        self._agent_row = np.repeat(np.arange(n, dtype=index_type)[:, None], n_envs, axis=1)
        self._own_slot = n_envs * n_cells + np.arange(n * n_envs, dtype=np.int64).reshape(n, n_envs)
        self._nobody = np.array(-1, np.int64)  # the table's last slot, which nobody writes
        self._alloc_state()
        self._reset_all()

    def _init_core(self, scns: list[Scenario], env_scn: np.ndarray, seed: int | None) -> None:
        """A dynamic batch: every environment stepped by the core (see :class:`_CoreBatch`)."""
        batch = self._core = _CoreBatch(scns, env_scn, self.obs_mode, seed)
        n_envs = self.num_envs
        self.scenarios = tuple(scns)
        self.worlds = tuple(batch.worlds)
        self.scenario, self.world = scns[0], batch.world
        self.possible_agents = list(self.scenario.agent_ids)
        self.n_agents = n = batch.world.n_agents
        self.n_actions = batch.world.n_actions
        self.n_cells = batch.world.n_cells
        self.n_targets_max = batch.world.n_targets
        self.env_scenario = env_scn.copy()
        self.env_scenario.setflags(write=False)
        self.single_action_space = spaces.Discrete(self.n_actions)
        self.action_space = spaces.MultiDiscrete(np.full((n_envs, n), self.n_actions, np.int64), seed=seed)
        self.single_observation_space = batch.space
        if isinstance(batch.space, spaces.Discrete):
            self.observation_space = spaces.MultiDiscrete(np.full((n_envs, n), int(batch.space.n), np.int64))
        else:
            shape = (n_envs, n, *(batch.space.shape or ()))
            self.observation_space = spaces.Box(0.0, 1.0, shape, np.float32)
        self.single_observation_space.seed(seed)
        self.observation_space.seed(seed)
        batch.reset(None)
        batch.pristine = True

    # ------------------------------------------------------------------ API

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        """Reset every environment. The rules are deterministic: ``seed`` only seeds the
        action and observation spaces (``action_space.sample()``)."""
        if seed is not None:
            self.action_space.seed(seed)
            self.observation_space.seed(seed)
            self.single_observation_space.seed(seed)
        if self._core is not None:
            self._core.reset(seed)
            return self._core.observe(), self._core.infos()
        self._reset_all()
        return self._observe(), self._infos()

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every environment one step; ``actions`` is an integer array
        ``(num_envs, n_agents)``. Done agents ignore their actions, and an environment
        whose agents were all done after the previous step is reset instead (NEXT_STEP).

        Internally agent arrays are ``(n_agents, num_envs)`` so that every operation
        over agents runs along long contiguous rows."""
        if self._core is not None:
            rewards, terminated, truncated = self._core.step(self._check_shape(actions), self.possible_agents)
            return self._core.observe(), rewards, terminated, truncated, self._core.infos()
        rewards, on_exit, truncated = self._advance(self._check_actions(actions).T)
        return (
            self._observe(),
            _env_major(rewards, np.float32),
            _env_major(on_exit),
            _env_major(truncated),
            self._infos(),
        )

    def step_agent_major(
        self, actions: Any, *, reset_ended: bool = False
    ) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, Any]:
        """:meth:`step` for learners that keep agent-major arrays: ``actions`` is an integer
        array ``(n_agents, num_envs)``, checked as in :meth:`step`, and the result is
        ``(observations, rewards, terminated, truncated, final_observations)`` with
        ``n_agents`` first (observations ``(n_agents, num_envs, ...)``, rewards in float64)
        and no infos. Building the env-major copies and the infos costs a batched learner a
        fifth of its step; the arrays returned are fresh, and the rules are those of
        :meth:`step`.

        With ``reset_ended=True`` an environment whose episode ends in this step is reset at
        once (Gymnasium's ``SAME_STEP`` autoreset, for this call): ``observations`` holds its
        reset observation, ``final_observations`` the one its episode ended in, and the next
        call steps it normally. Otherwise ``final_observations`` is ``observations`` and an
        ended environment resets in the next call, as in :meth:`step`."""
        a = np.asarray(actions)
        if self._core is not None:
            core_batch = self._core
            rewards, terminated, truncated = core_batch.step(
                self._check_shape(a.T, "(n_agents, num_envs)"), self.possible_agents
            )
            final = obs = np.swapaxes(core_batch.observe(), 0, 1)
            if reset_ended and core_batch.needs_reset.any():
                core_batch.reset_ended()
                obs = np.swapaxes(core_batch.observe(), 0, 1)
            return obs, rewards.T.astype(np.float64), terminated.T, truncated.T, final
        rewards, on_exit, truncated = self._advance(self._check_actions(a.T, "(n_agents, num_envs)").T)
        final = obs = self._observe_agent_major()
        if reset_ended and _any(self._needs_reset):
            self._reset_envs(self._needs_reset)
            self._needs_reset = np.zeros(self.num_envs, bool)
            obs = self._observe_agent_major()
        return obs, rewards, on_exit, truncated, final

    def _observe_agent_major(self) -> np.ndarray:
        if self.obs_mode == "position":
            return self._pos.copy()
        if self.obs_mode == "position_targets":
            return self._pos + (self._present[:, :-1] @ self._bits)[None, :]
        return np.swapaxes(self._observe(), 0, 1)

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of the rules for agent-major checked actions ``(n_agents, num_envs)``;
        returns agent-major ``(rewards, terminated, truncated)``."""
        idx = self._pos * self._n_actions_0d + actions
        act = self._active
        pos = self._pos
        resetting = self._needs_reset

        # 1. Bumps and stays; the rest want to move.
        dest = self._next[idx]
        bump = (dest < _ZERO) & act
        mover = act ^ bump  # bumps are active agents
        if self._stay_allowed:
            stay = (dest == pos) & act
            mover ^= stay  # as are stays, and a stay is no bump
        else:
            stay = None

        # 2. Collisions to a fixed point; moves onto an open exit never conflict.
        if self._exit_requires_clear:
            open_before = ~np.logical_or.reduce(self._present, axis=1)
            checked = mover & ~((dest == self._exit) & open_before)
        else:
            checked = mover & (dest != self._exit)
        moving, collided = self._resolve(pos, act, dest, mover, checked, bump)

        # 3. Unblocked agents move.
        new_pos = np.where(moving, dest, pos)
        events = moving.view(np.int8) * _MOVE_8  # the masks are disjoint
        events += bump.view(np.int8) * _BUMP_8
        if stay is not None:
            events += stay.view(np.int8) * _STAY_8
        if collided is not None:
            np.putmask(events, collided, _COLLISION_8)

        # 4. Targets: only agents that moved onto a present target matter.
        new_here = new_pos + self._env_cell
        hit = self._cell_present[new_here] & moving
        paid = extra = None
        if _any(hit):
            paid, extra = self._targets(hit.reshape(-1).nonzero()[0], new_here, act, events)

        # 5. Exit.
        on_exit = (new_pos == self._exit) & moving
        if self._exit_requires_clear:
            on_exit &= ~np.logical_or.reduce(self._present, axis=1)
        exits = _any(on_exit)
        if exits:
            np.putmask(events, on_exit, _EXIT_8)

        # Base rewards by outcome, then distance shaping.
        base = self._event_reward[events]
        if paid is not None:
            base.reshape(-1)[paid[0]] = paid[1]
        if self._shaping:
            base += self._shaping_move[idx] * moving
        rewards = base if extra is None else extra + base
        if self._team:
            rewards = np.where(act, rewards.sum(axis=0), 0.0)

        # 6. Truncation.
        t = self._t
        t += 1
        late = t >= self._max_cycles
        if _any(late):
            truncated = act & ~on_exit & late
            done = on_exit | truncated
        else:
            truncated = np.zeros(act.shape, bool)
            done = on_exit
        self._active = act & ~done
        if exits:
            self._on_grid = self._on_grid & ~on_exit
        self._pos = new_pos
        self._events = events
        if _any(resetting):
            self._reset_envs(resetting)
        self._needs_reset = ~_any_agent(self._active)
        return rewards, on_exit, truncated

    def close(self) -> None:
        """Nothing to release; present for the vector-env protocol."""

    @property
    def active(self) -> np.ndarray:
        """``(num_envs, n_agents)`` bool: agents still in their episode (a copy)."""
        if self._core is not None:
            return np.array([state.active for state in self._core.states], bool)
        return _env_major(self._active)

    # ------------------------------------------------------------------ rules

    def _resolve(
        self,
        pos: np.ndarray,
        act: np.ndarray,
        dest: np.ndarray,
        mover: np.ndarray,
        checked: np.ndarray,
        bump: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(moving, collided): movers that stay unblocked after same-cell, swap and
        into-a-stationary-occupant conflicts are resolved to a fixed point, and every
        agent that collides (blocked, or run into while standing still without bumping).

        No pair of agents is compared. Cells are keyed ``env * n_cells + cell`` and one
        table, filled by one scatter, says which agent of the env wants each cell this
        step (entries are ``stamp + agent index``, so entries of earlier steps read as
        "nobody" and the table is never cleared; agents that want no cell write a slot of
        their own). Reading it back at the wanted cells finds the cells wanted twice;
        reading it at the agents' own cells finds who wants to move into each agent. The
        blocked chains then grow from a frontier over the few agents involved: each round
        looks up only the agents that just became stationary."""
        n = self.n_agents
        if n == 1:
            return mover, None
        table = self._wanter
        stamp = self._stamp + n
        if stamp > self._stamp_max:  # the entries would overflow: forget every earlier step
            table.fill(-1)
            stamp = 0
        self._stamp = stamp
        first = np.array(stamp, table.dtype)  # 0-d: see the speed trick on the constants
        mine = self._agent_row + first
        want = np.where(checked, dest + self._env_cell, self._own_slot)
        table[want] = mine
        dup = table[want] != mine  # another agent wrote the same cell after it
        here = np.where(act, pos + self._env_cell, self._nobody)
        wanter = table[here]
        wanted = wanter >= first
        has_dup = _any(dup)
        if not (has_dup or _any(wanted)):
            return mover, None
        # Agents are numbered ``i * num_envs + env`` from here on.
        want, here = want.reshape(-1), here.reshape(-1)
        occupied = wanted.reshape(-1).nonzero()[0]  # agents whose cell another agent wants
        w = (wanter.reshape(-1)[occupied] - first) * self._n_envs + self._env_of[occupied]
        wanted_by = np.empty(here.size, np.int64)
        wanted_by.fill(-1)
        wanted_by[occupied] = w
        blocked = np.zeros(here.size, bool)
        if has_dup:
            loser = dup.reshape(-1).nonzero()[0]
            blocked[loser] = True
            blocked[(table[want[loser]] - first) * self._n_envs + self._env_of[loser]] = True  # the one left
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
        if not _any(blocked):
            return moving.reshape(mover.shape), None
        # An agent standing still (not bumping) that another wanted to move into is run
        # into: every agent that wanted its cell is blocked by now.
        blocked[occupied[still & ~bump.reshape(-1)[occupied]]] = True
        return moving.reshape(mover.shape), blocked.reshape(mover.shape)

    def _targets(
        self, hit: np.ndarray, here: np.ndarray, act: np.ndarray, events: np.ndarray
    ) -> tuple[tuple[np.ndarray, np.ndarray] | None, np.ndarray | None]:
        """Counted visits, clears and partial help of the agents ``hit`` (flat indices
        ``agent * num_envs + env``, each on a distinct present target of its env; ``here``:
        every agent's env-cell). Updates the target state and ``events``; returns the flat
        indices and find rewards of paid visits, and the joint payouts.

        Everything is indexed flat (env-cell, ``env * (n_t + 1) + target``, and that times
        ``n_agents`` plus the agent) so that each lookup is one indexing."""
        n, n_envs = self.n_agents, self.num_envs
        hi, he = self._agent_of[hit], self._env_of[hit]
        cell = here.reshape(-1)[hit]  # env-cells
        et = he * (self.n_targets_max + 1) + self._cell_target.reshape(-1)[cell + self._scenario_shift[he]]
        seen = et * n + hi  # into _visitors, _helpers, _counts_at and _find_at: (env, target, agent)
        counts = self._counts_at[seen]
        visitors = self._visitors.reshape(-1)
        new_visit = counts & ~visitors[seen]
        partial = ~counts
        helpers = self._helpers.reshape(-1)
        if self._partial_once:
            partial &= ~helpers[seen]
        if not (_any(new_visit) or _any(partial)):
            return None, None  # only repeated visits: nothing changes, nothing is paid
        visitors[seen[new_visit]] = True
        vcount = self._vcount.reshape(-1)
        vcount[et[new_visit]] += 1  # distinct targets: each at most once
        needs = self._needs_at[et]
        cleared = new_visit & (vcount[et] >= needs)
        self._present.reshape(-1)[et[cleared]] = False
        self._cell_present[cell[cleared]] = False
        visit = new_visit & ~cleared
        helpers[seen[partial]] = True
        code = np.where(cleared, _CLEAR_8, np.where(visit, _VISIT_8, np.where(partial, _PARTIAL_8, _MOVE_8)))
        events.reshape(-1)[hit] = code
        paid = cleared | partial
        if self._visit_pays:
            paid |= visit
        value = self._find_at[seen]
        extra = None
        joint = cleared & (needs > 1)
        if self._joint_clear and _any(joint):
            je, jt, ji = he[joint], et[joint], hi[joint]
            others = self._visitors.reshape(-1, n)[jt] & act[:, je].T
            others[np.arange(len(je)), ji] = False
            pay = np.where(others, self._find_at.reshape(-1, n)[jt], 0.0)
            extra_t = np.zeros((n_envs, n), np.float64)
            np.add.at(extra_t, je, pay)
            extra = extra_t.T
        return (hit[paid], value[paid]), extra

    # ------------------------------------------------------------------ state

    def _alloc_state(self) -> None:
        e, n, t1 = self.num_envs, self.n_agents, self.n_targets_max + 1
        self._pos = np.zeros((n, e), np.int64)
        self._active = np.zeros((n, e), bool)
        self._on_grid = np.zeros((n, e), bool)
        self._present = np.zeros((e, t1), bool)
        self._cell_present = np.zeros(e * self.n_cells, bool)
        self._visitors = np.zeros((e, t1, n), bool)
        self._helpers = np.zeros((e, t1, n), bool)
        self._vcount = np.zeros((e, t1), np.int64)
        self._t = np.zeros(e, np.int64)
        self._events = np.zeros((n, e), np.int8)
        self._needs_reset = np.zeros(e, bool)

    def _reset_all(self) -> None:
        self._pos = np.repeat(self._starts[:, None], self.num_envs, axis=1)
        self._active = np.ones_like(self._active)
        self._on_grid = np.ones_like(self._on_grid)
        self._present = self._env_init_present.copy()
        self._cell_present = self._init_cell_present[self._env_scn].reshape(-1)
        self._visitors = np.zeros_like(self._visitors)
        self._helpers = np.zeros_like(self._helpers)
        self._vcount = np.zeros_like(self._vcount)
        self._t = np.zeros_like(self._t)
        self._events = np.zeros_like(self._events)
        self._needs_reset = np.zeros_like(self._needs_reset)

    def _reset_envs(self, m: np.ndarray) -> None:
        """Reset the environments in mask ``m`` (arrays of this step, not yet returned).
        A speed trick: the agent-major arrays by masked copies along their rows, the
        env-major ones by the indices of the envs that reset (each the cheaper way)."""
        np.copyto(self._pos, self._starts[:, None], where=m)
        self._active |= m
        self._on_grid |= m
        np.copyto(self._events, _ZERO, where=m)  # Event.NONE
        np.putmask(self._t, m, _ZERO)
        e = m.nonzero()[0]
        self._present[e] = self._env_init_present[e]
        cells = self._init_cell_present[0] if self._single else self._init_cell_present[self._env_scn[e]]
        self._cell_present.reshape(self.num_envs, self.n_cells)[e] = cells
        self._visitors[e] = False
        self._helpers[e] = False
        self._vcount[e] = 0

    def _check_shape(self, actions: Any, layout: str = "(num_envs, n_agents)") -> np.ndarray:
        """``actions`` as an int64 ``(num_envs, n_agents)`` array, or a ValueError (``layout``:
        how the caller's array is laid out, for the message)."""
        a = np.asarray(actions)
        shape = (self.num_envs, self.n_agents)
        if a.shape != shape:
            given = a.shape if layout == "(num_envs, n_agents)" else a.shape[::-1]
            expected = shape if layout == "(num_envs, n_agents)" else shape[::-1]
            raise ValueError(
                f"RescueVectorEnv.step: actions must have shape {expected} {layout}, got {given}"
            )
        if a.dtype != np.int64:
            if a.dtype == bool or not np.issubdtype(a.dtype, np.integer):
                raise ValueError(f"RescueVectorEnv.step: actions must be integers, got dtype {a.dtype}")
            a = a.astype(np.int64)
        return a

    def _check_actions(self, actions: Any, layout: str = "(num_envs, n_agents)") -> np.ndarray:
        a = self._check_shape(actions, layout)
        if _any(a.view(np.uint64) >= self._n_actions_u64):  # negatives wrap to huge values
            live = (self._active & ~self._needs_reset).T
            bad = live & ((a < 0) | (a >= self.n_actions))
            if bad.any():
                e, i = (int(x[0]) for x in np.nonzero(bad))
                raise ValueError(
                    f"RescueVectorEnv.step: action for agent {self.possible_agents[i]!r} in env {e} is out "
                    f"of range: {int(a[e, i])} not in [0, {self.n_actions})"
                )
            a = np.where(live, a, 0)
        return a

    # ------------------------------------------------------------------ observations

    def _observe(self) -> np.ndarray:
        self._pos_env = pos = _env_major(self._pos)  # (E, N), shared with infos
        if self.obs_mode == "position":
            return pos.copy()
        if self.obs_mode == "position_targets":
            return pos + (self._present[:, :-1] @ self._bits)[:, None]
        flat = self._grids(pos)
        if self.obs_mode == "flat":
            return flat
        w = self.world
        return flat.reshape(self.num_envs, self.n_agents, self._n_channels, w.rows, w.cols)

    def _grids(self, pos: np.ndarray) -> np.ndarray:
        """The ``grid`` observation of every agent, flattened: ``(E, N, C * cells)``."""
        e, n, c, cells = self.num_envs, self.n_agents, self._n_channels, self.n_cells
        obs = np.empty((e, n, c, cells), np.float32)
        obs[...] = self._static
        eidx, aidx = self._eidx, self._aidx
        obs[eidx, aidx, 2, pos] = 1.0
        if n > 1:
            # Agent j as seen by agent i != j, while j is on the grid.
            show = self._on_grid.T[:, None, :] & self._not_self[None, :, :]
            se, si, sj = np.nonzero(show)
            obs[se, si, 3 + self._agent_type[sj], pos[se, sj]] = 1.0
        pe, pt = np.nonzero(self._present[:, :-1])
        if len(pe):
            s = 0 if self._single else self._env_scn[pe]
            cell = self._target_cell[s, pt]
            obs[pe, :, self._target_channel[s, pt], cell] = 1.0
            seen = self._visitors[pe, pt, :] | self._helpers[pe, pt, :]
            k, vi = np.nonzero(seen)
            obs[pe[k], vi, self._visited_channel, cell[k]] = 1.0
        return obs.reshape(e, n, c * cells)

    def _infos(self) -> dict[str, np.ndarray]:
        pos = self._pos_env
        e, n = pos.shape
        return {
            "position": self._cell_rc.take(pos).view(np.int64).reshape(e, n, 2),
            "event": _env_major(self._events),
            "action_mask": self._cell_mask.take(pos).view(np.int8).reshape(e, n, -1)[:, :, : self.n_actions],
            "active": _env_major(self._on_grid).view(np.int8),
            "layout": np.full((e, n), -1, np.int64),
            "discovered": self._no_discoveries(e, n),
        }

    def _no_discoveries(self, e: int, n: int) -> np.ndarray:
        """The ``discovered`` info of a batch without hidden targets: zeros, made once and
        read-only (speed trick: no allocation per step)."""
        zeros: np.ndarray | None = self.__dict__.get("_zero_discovered")
        if zeros is None or zeros.shape != (e, n):
            zeros = np.zeros((e, n), np.int64)
            zeros.setflags(write=False)
            self._zero_discovered = zeros
        return zeros


def _any_agent(a: np.ndarray) -> np.ndarray:
    """``a.any(axis=0)`` of an agent-major bool array; a speed trick: for a few agents, ors
    of the rows cost half the reduction."""
    if len(a) > 4 or len(a) == 1:
        return np.logical_or.reduce(a, axis=0)
    out = a[0] | a[1]
    for row in a[2:]:
        out |= row
    return out


def _any(a: np.ndarray) -> bool:
    """``a.any()`` for a bool array; a speed trick: ``count_nonzero`` skips the reduction
    machinery and costs about a third on the small arrays of a step."""
    return bool(np.count_nonzero(a))


_LAYOUT_CACHE = 256  # per-episode layouts kept built, shared by the envs of a batch


def _env_major(a: np.ndarray, dtype: Any = None) -> np.ndarray:
    """A fresh ``(num_envs, n_agents)`` copy of an internal ``(n_agents, num_envs)`` array.
    A speed trick: with few agents and many envs, one strided copy per agent is about four
    times faster than numpy's generic transposing copy."""
    n, e = a.shape
    if n > 4 or e < 256:
        return np.array(a.T, dtype=dtype, order="C")
    out = np.empty((e, n), dtype or a.dtype)
    for i in range(n):
        out[:, i] = a[i]
    return out


def _resolve_batch(
    scenario: Any, n_envs: int, overrides: dict[str, Any]
) -> tuple[list[Scenario], np.ndarray]:
    """Distinct scenarios and each environment's index into them."""
    if isinstance(scenario, (str, Path, Scenario)):
        return [resolve_scenario(scenario, overrides)], np.zeros(n_envs, np.int64)
    if not isinstance(scenario, Sequence):
        kind = type(scenario).__name__
        raise ValueError(
            "RescueVectorEnv: scenario must be a preset name, a .toml path, a Scenario or a sequence "
            f"of them (one per env), got {kind}"
        )
    items = list(scenario)
    if len(items) != n_envs:
        raise ValueError(
            f"RescueVectorEnv: got {len(items)} scenarios for num_envs={n_envs}; give one per env"
        )
    distinct: dict[Scenario, int] = {}  # Scenarios are hashable: equal ones share an index
    by_id: dict[int, int] = {}
    index = np.zeros(n_envs, np.int64)
    for e, item in enumerate(items):
        key = id(item)
        if key not in by_id:
            by_id[key] = distinct.setdefault(resolve_scenario(item, overrides), len(distinct))
        index[e] = by_id[key]
    return list(distinct), index


def compatible(a: Scenario | World, b: Scenario | World) -> bool:
    """Whether two scenarios can share one RescueVectorEnv (they differ at most in their
    targets and in what their kinds count for, need and pay)."""
    try:
        _check_compatible([x if isinstance(x, World) else World.from_scenario(x) for x in (a, b)])
    except ValueError:
        return False
    return True


def _is_dynamic(scn: Scenario) -> bool:
    """World events, per-episode layouts, ordered, timed, blocking or per-type joint target
    kinds, terrain, agent types or hidden targets: stepped by the core, with the fixed roster."""
    special = any(
        k.order or k.within is not None or k.blocking or not isinstance(k.needs, int)
        for k in scn.target_kinds.values()
    )
    capabilities = bool(scn.terrain or scn.agent_types or scn.hidden_targets)
    return bool(scn.events) or scn.layout_mode != "fixed" or special or capabilities


def _check_compatible(worlds: list[World]) -> None:
    first = worlds[0]
    for s, w in enumerate(worlds[1:], start=1):
        pairs = [(name, getattr(w, name), getattr(first, name)) for name in _SHARED_WORLD]
        pairs += [(n, getattr(w.scenario, n), getattr(first.scenario, n)) for n in _SHARED_SCENARIO]
        pairs += [
            (f"rewards.{n}", getattr(w.scenario.rewards, n), getattr(first.scenario.rewards, n))
            for n in ("step", "bump", "collision", "exit")
        ]
        for name, value, expected in pairs:
            if value != expected:
                raise ValueError(
                    f"RescueVectorEnv: scenario {w.scenario.name!r} (distinct scenario {s}) differs from "
                    f"{first.scenario.name!r} in {name}; a batch may differ only in its targets and in "
                    "its kinds' clear_by, needs and find rewards"
                )


class _CoreBatch:
    """The sub-environments of a dynamic batch (world events, per-episode layouts, ordered,
    timed or blocking kinds), each
    an episode of :mod:`hadq_env.core` stepped in turn with the fixed-roster semantics, its
    results packed into the arrays of :class:`RescueVectorEnv`. A Python loop over the
    environments: the rules of the dynamic world (eligible cells, reachability of debris,
    waiting events, joins and recalls) stay in one place, the core."""

    def __init__(self, scns: list[Scenario], env_scn: np.ndarray, obs_mode: str, seed: int | None) -> None:
        self.scenarios = scns
        self.env_scn = env_scn
        self.obs_mode = obs_mode
        self.num_envs = n_envs = len(env_scn)
        self.seed = seed
        self.worlds = [World.from_scenario(s) for s in scns]  # each scenario's representative layout
        first = self.worlds[0]
        for s, w in enumerate(self.worlds[1:], start=1):
            for name in ("rows", "cols", "n_actions", "types", "kinds", "agent_type", "n_targets"):
                if getattr(w, name) != getattr(first, name):
                    raise ValueError(
                        f"RescueVectorEnv: scenario {w.scenario.name!r} (distinct scenario {s}) differs from "
                        f"{first.scenario.name!r} in {name}; a dynamic batch must share its arrays' shapes"
                    )
        self.world = first
        self.encoders = [ObservationEncoder(self.worlds[int(s)], obs_mode) for s in env_scn]
        self.space = self.encoders[0].space
        self._layouts: dict[tuple[int, int], World] = {}
        self.rngs: list[np.random.Generator | None] = [None] * n_envs
        self.env_world: list[World] = [self.worlds[int(s)] for s in env_scn]
        self.states: list[State] = []
        self.needs_reset = np.zeros(n_envs, bool)
        only = STAY if first.n_actions > STAY else 0
        self.inactive_mask = np.array([int(a == only) for a in range(first.n_actions)], np.int8)
        self.pristine = False

    def reset(self, seed: int | None) -> None:
        """Start every environment's episode: sub-env ``e``'s generator is seeded with
        ``seed + e`` (``seed``: this call's, else the constructor's at the first reset, else
        fresh entropy); without a seed each continues its own generator. Right after
        construction, ``reset()`` without a seed keeps the episodes already drawn."""
        if seed is None and self.pristine:
            self.pristine = False
            return
        base = seed if seed is not None else self.seed if not self.states else None
        self.states = [self._reset_env(e, base) for e in range(self.num_envs)]
        self.needs_reset[:] = False
        self.pristine = False

    def _reset_env(self, e: int, base: int | None) -> State:
        """A new episode of env ``e``, drawn as ``parallel_env(...).reset(seed=base + e)``
        would (``base`` None: the env's own generator goes on)."""
        if base is not None or self.rngs[e] is None:
            self.rngs[e], _ = seeding.np_random(None if base is None else base + e)
        rng = self.rngs[e]
        assert rng is not None
        s = int(self.env_scn[e])
        scn = self.scenarios[s]
        world = self.worlds[s]
        if scn.layout_mode == "per_episode":
            if scn.num_layouts is None:
                index = int(rng.integers(2**24))
            else:
                index = scn.start_layout + int(rng.integers(scn.num_layouts))
            world = self._layout(s, index)
        entropy = int(rng.integers(2**63))
        self.env_world[e] = world
        self.encoders[e].set_world(world)  # also on the same layout: forget the last episode's changes
        return core.reset(world, entropy, fixed_roster=True)

    def _layout(self, s: int, index: int) -> World:
        key = (s, index)
        world = self._layouts.get(key)
        if world is None:
            if len(self._layouts) >= _LAYOUT_CACHE:
                self._layouts.pop(next(iter(self._layouts)))
            scn = self.scenarios[s]
            world = self._layouts[key] = World.from_scenario(scn, scn.layout_at(index), index)
        return world

    def step(
        self, actions: np.ndarray, possible_agents: list[str]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of every environment (a reset for those that ended in the previous
        step); returns ``(rewards, terminated, truncated)``, each ``(num_envs, n_agents)``."""
        n_envs, n = actions.shape
        rewards = np.zeros((n_envs, n), np.float32)
        terminated = np.zeros((n_envs, n), bool)
        truncated = np.zeros((n_envs, n), bool)
        n_actions = self.world.n_actions
        for e in range(n_envs):  # validate first, so that a bad action changes nothing
            if self.needs_reset[e]:
                continue
            active = self.states[e].active
            for i in range(n):
                if active[i] and not 0 <= actions[e, i] < n_actions:
                    raise ValueError(
                        f"RescueVectorEnv.step: action for agent {possible_agents[i]!r} in env {e} is out "
                        f"of range: {int(actions[e, i])} not in [0, {n_actions})"
                    )
        rows = actions.tolist()
        for e in range(n_envs):
            if self.needs_reset[e]:
                self.states[e] = self._reset_env(e, None)
                self.needs_reset[e] = False
                continue
            state = self.states[e]
            r, term, trunc = core.step(self.env_world[e], state, rows[e])
            rewards[e] = r
            terminated[e] = term
            truncated[e] = trunc
            self.needs_reset[e] = state.over
        return rewards, terminated, truncated

    def reset_ended(self) -> None:
        """Reset at once the environments whose episode ended in the last step."""
        for e in np.flatnonzero(self.needs_reset):
            self.states[e] = self._reset_env(int(e), None)
            self.needs_reset[e] = False

    def observe(self) -> np.ndarray:
        space = self.space
        shape = (self.num_envs, len(self.states[0].pos), *(space.shape or ()))
        obs = np.zeros(shape, space.dtype)
        for e, state in enumerate(self.states):
            encode = self.encoders[e].encode
            for i in range(len(state.pos)):
                if state.on_grid[i] or state.events[i] != Event.INACTIVE:
                    obs[e, i] = encode(state, i)
                elif self.obs_mode in ("position", "position_targets"):
                    obs[e, i] = encode(state, i)  # its cell (position_targets: with the targets)
        return obs

    def infos(self) -> dict[str, np.ndarray]:
        n_envs, n = self.num_envs, len(self.states[0].pos)
        cols = self.world.cols
        position = np.zeros((n_envs, n, 2), np.int64)
        event = np.zeros((n_envs, n), np.int8)
        mask = np.zeros((n_envs, n, self.world.n_actions), np.int8)
        active = np.zeros((n_envs, n), np.int8)
        layout = np.zeros((n_envs, n), np.int64)
        discovered = np.zeros((n_envs, n), np.int64)
        for e, state in enumerate(self.states):
            layout[e] = self.env_world[e].layout_index
            discovered[e] = state.found  # zeros without hidden targets
            for i, cell in enumerate(state.pos):
                position[e, i] = divmod(cell, cols)
                event[e, i] = state.events[i]
                active[e, i] = state.on_grid[i]
                if not state.on_grid[i] and state.events[i] == Event.INACTIVE:
                    mask[e, i] = self.inactive_mask
                else:
                    mask[e, i] = core.action_mask(self.env_world[e], state, i)
        return {
            "position": position,
            "event": event,
            "action_mask": mask,
            "active": active,
            "layout": layout,
            "discovered": discovered,
        }
