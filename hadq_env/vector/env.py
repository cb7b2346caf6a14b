"""The facade: :class:`RescueVectorEnv`, a Gymnasium-style vector env over one batched engine."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar, NoReturn

import numpy as np
from gymnasium import spaces

from hadq_env import core
from hadq_env._checks import is_int
from hadq_env.core import World
from hadq_env.env import RENDER_MODES, ROSTERS
from hadq_env.observations import MAX_MASKED_TARGETS, OBS_MODES, check_view_radius
from hadq_env.scenario import Scenario
from hadq_env.scenarios import resolve as resolve_scenario
from hadq_env.vector import observe
from hadq_env.vector._util import any_true
from hadq_env.vector.engine import Batch
from hadq_env.vector.tables import compile_tables

__all__ = ["ROSTERS", "VECTOR_OBS_MODES", "VECTOR_RENDER_MODES", "RescueVectorEnv"]

VECTOR_OBS_MODES = OBS_MODES  # the public name of the one tuple: every mode of the ParallelEnv
VECTOR_RENDER_MODES = tuple(m for m in RENDER_MODES if m != "human")  # the ParallelEnv's but a window

try:  # gymnasium >= 1.1 names the autoreset modes
    from gymnasium.vector import AutoresetMode

    _NEXT_STEP: Any = AutoresetMode.NEXT_STEP
except ImportError:  # pragma: no cover - gymnasium 1.0
    _NEXT_STEP = "NextStep"


class RescueVectorEnv:
    """``num_envs`` rescue worlds in lockstep; arrays are ``(num_envs, n_agents, ...)``
    with agents in ``possible_agents`` order (see the package docstring).

    ``scenario`` is what ``rescue_v0.parallel_env`` accepts, or a sequence of them with one
    per environment: they must share the map size, agents, kind names and rules, and may
    differ in their targets (padded to the largest count with targets that are never
    present), obstacles, world events, layouts and in their kinds' ``clear_by``, ``needs``,
    order, timing and find rewards (terrain, agent types' capabilities, ``hidden_targets``
    and ``rewards.discover`` are shared). ``obs_mode`` and ``view_radius`` (the egocentric
    window of ``flat`` and ``grid``) are the ParallelEnv's, with its defaults (``"flat"``,
    the whole grid). ``roster`` has the ParallelEnv's meaning: ``"dynamic"``
    flags an agent done in the step it leaves, ``"fixed"`` holds every flag back until the
    episode ends for all. ``seed`` seeds the spaces and the environments' episode
    generators (env ``e``: ``seed + e``)."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "rescue_v0_vector",
        "autoreset_mode": _NEXT_STEP,
        "render_modes": list(VECTOR_RENDER_MODES),
        "render_fps": 10,
    }

    def __init__(
        self,
        scenario: str | Path | Scenario | Sequence[str | Path | Scenario],
        num_envs: int,
        *,
        obs_mode: str = "flat",
        view_radius: int | None = None,
        render_mode: str | None = None,
        roster: str = "dynamic",
        seed: int | None = None,
        render_legend: bool = False,
        **overrides: Any,
    ) -> None:
        radius = _check_arguments(num_envs, obs_mode, view_radius, render_mode, roster, render_legend)
        self.num_envs = n_envs = int(num_envs)
        self.obs_mode = obs_mode
        self.view_radius = radius
        self.render_mode = render_mode
        self.render_legend = bool(render_legend)
        self.roster = roster
        scns, env_scn = _resolve_batch(scenario, n_envs, overrides)
        self._tables = tb = compile_tables(scns, env_scn)
        self.scenarios: tuple[Scenario, ...] = tb.scenarios
        self.worlds = tb.worlds
        self.scenario, self.world = scns[0], tb.worlds[0]
        self.possible_agents: list[str] = list(self.scenario.agent_ids)
        self.n_agents = tb.n_agents
        self.n_actions = tb.n_actions
        self.n_cells = tb.n_cells
        self.n_targets_max = tb.n_slots
        self.env_scenario = env_scn.copy()  # per env: its index into ``scenarios``
        self.env_scenario.setflags(write=False)
        if obs_mode == "position_targets" and tb.n_slots > MAX_MASKED_TARGETS:
            counts = [w.n_targets for w in tb.worlds]
            raise ValueError(
                f"RescueVectorEnv: obs_mode 'position_targets' supports at most {MAX_MASKED_TARGETS} "
                f"targets; scenario {scns[counts.index(tb.n_slots)].name!r} has {tb.n_slots}"
            )
        self._make_spaces(seed)
        self._make_info_tables()
        self._batch = Batch(tb, roster == "fixed", seed)
        self._egocentric = observe.Egocentric(self._batch, radius) if radius is not None else None
        self._batch.reset_envs(np.ones(n_envs, bool), None)
        self._pristine = True  # the episodes drawn at construction are the first reset's
        self._started = False  # ``step`` before the first ``reset`` is an error, as in Gymnasium
        self._ended = np.zeros(n_envs, bool)

    def _make_spaces(self, seed: int | None) -> None:
        """The action, observation and state spaces (one env's and the batch's)."""
        tb, n_envs, n, radius = self._tables, self.num_envs, self.n_agents, self.view_radius
        self.single_action_space = spaces.Discrete(tb.n_actions)
        self.action_space = spaces.MultiDiscrete(np.full((n_envs, n), tb.n_actions, np.int64), seed=seed)
        self.single_observation_space: spaces.Space[Any]
        self.observation_space: spaces.Space[Any]
        self._n_channels = len(tb.grid_channels)
        if self.obs_mode in ("position", "position_targets"):
            size = tb.n_cells * (2**tb.n_slots if self.obs_mode == "position_targets" else 1)
            self.single_observation_space = spaces.Discrete(size)
            self.observation_space = spaces.MultiDiscrete(np.full((n_envs, n), size, np.int64))
        else:
            shape: tuple[int, ...] = (self._n_channels, tb.rows, tb.cols)
            if radius is not None:
                shape = (self._n_channels, 2 * radius + 1, 2 * radius + 1)
            self._grid_shape = shape
            if self.obs_mode == "flat":
                shape = (int(np.prod(shape)),)
            self.single_observation_space = spaces.Box(0.0, 1.0, shape, np.float32)
            self.observation_space = spaces.Box(0.0, 1.0, (n_envs, n, *shape), np.float32)
        self.single_observation_space.seed(seed)
        self.observation_space.seed(seed)
        self.state_space = spaces.Box(0.0, 1.0, (len(tb.state_channels), tb.rows, tb.cols), np.float32)

    def _make_info_tables(self) -> None:
        """Info rows of the common case (obstacles never change, no rubble), packed for one
        ``take`` per step: per cell, [row, col] as one complex128 and the action mask as one
        int32 (4 actions) or int64 (8 int8); per (type, cell) over fixed obstacles the mask
        of moves per type, and each agent's offset into it."""
        tb = self._tables
        cell_rc = np.stack(np.divmod(np.arange(tb.n_cells, dtype=np.int64), tb.cols), axis=1)
        self._cell_rc = np.ascontiguousarray(cell_rc).view(np.complex128).reshape(-1)
        self._env_cells = np.arange(self.num_envs, dtype=np.int64)[:, None] * tb.n_cells
        mask = core.moves_mask(tb.static_next.reshape(tb.n_cells, tb.n_actions))
        padded = np.zeros((tb.n_cells, 8), np.int8)
        padded[:, : mask.shape[1]] = mask
        self._cell_mask = padded[:, :4].copy().view(np.int32).reshape(-1) if mask.shape[1] == 4 else None
        self._cell_mask8 = padded.view(np.int64).reshape(-1)
        type_mask = np.zeros((tb.n_types, tb.n_cells, 8), np.int8)
        type_mask[:, :, : tb.n_actions] = core.moves_mask(
            tb.type_static_next.reshape(tb.n_types, tb.n_cells, -1)
        )
        self._type_mask8 = type_mask.view(np.int64).reshape(-1)
        self._agent_cells = (tb.agent_type * tb.n_cells)[None, :]  # (1, N)

    # ------------------------------------------------------------------ API

    def reset(
        self, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict]:
        """Start a new episode in every environment. With an integer ``seed``, env ``e``'s
        episode generator is remade from ``seed + e`` and the spaces are seeded; with a list
        (one per env, as Gymnasium's vector envs take it), env ``e``'s from ``seed[e]`` (None:
        fresh entropy), the spaces untouched; without, each env goes on with its own (right
        after construction, the episodes already drawn from the constructor's ``seed`` are
        kept). ``options`` are ignored."""
        seeds: list[int | None] | None = None
        if isinstance(seed, Sequence):
            seeds = list(seed)
            if len(seeds) != self.num_envs or not all(s is None or is_int(s) for s in seeds):
                raise ValueError(
                    f"RescueVectorEnv.reset: seed must be an integer, None or a list of {self.num_envs} "
                    f"integers (or None), one per env; got {seed!r}"
                )
        elif seed is not None:
            if not is_int(seed):
                raise ValueError(f"RescueVectorEnv.reset: seed must be an integer, got {seed!r}")
            self.action_space.seed(seed)
            self.observation_space.seed(seed)
            self.single_observation_space.seed(seed)
            seeds = [int(seed) + e for e in range(self.num_envs)]
        if seeds is not None or not self._pristine:
            self._batch.reset_envs(np.ones(self.num_envs, bool), seeds)
        self._pristine = False
        self._started = True
        self._ended = np.zeros(self.num_envs, bool)
        return self._observe(), self._infos()

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every environment one step; ``actions`` is an integer array
        ``(num_envs, n_agents)``. Agents not in the episode ignore their actions, and an
        environment whose episode ended in the previous step is reset instead (NEXT_STEP).
        Before the first :meth:`reset` a ValueError: construction draws the first episodes
        but does not start them."""
        if not self._started:
            self._not_started("step")
        rewards, terminated, truncated = self._batch.step(self._check_actions(actions).T)
        self._ended = self._batch.needs_reset.copy()
        return (
            self._observe(),
            _env_major(rewards, np.float32),
            _env_major(terminated),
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
        if not self._started:
            self._not_started("step_agent_major")
        a = np.asarray(actions)
        b = self._batch
        rewards, terminated, truncated = b.step(self._check_actions(a.T, "(n_agents, num_envs)").T)
        self._ended = b.needs_reset.copy()
        final = obs = self._observe_agent_major()
        if reset_ended and any_true(b.needs_reset):
            b.reset_envs(b.needs_reset, None)
            obs = self._observe_agent_major()
        return obs, rewards, terminated, truncated, final

    def state(self) -> np.ndarray:
        """``(num_envs, C_s, rows, cols)`` float32: every environment's global ``state()``
        (obstacles, terrain, exit, one channel per agent type, one per target kind, with
        hidden targets the discovered ones), as
        ``parallel_env(...).state()`` returns it; its space is ``state_space`` (one env's)."""
        return observe.state(self._batch)

    def render(self) -> tuple[Any, ...] | None:
        """Every environment's frame, as Gymnasium's ``SyncVectorEnv`` returns its sub-envs'
        frames: a tuple with one per env, each what ``parallel_env(...).render()`` draws for
        that env's state (``"rgb_array"``: a ``uint8`` array, with ``render_legend`` the
        legend strip below; ``"ansi"``: the text map). Without a ``render_mode`` a warning and
        ``None``, as the ParallelEnv."""
        from hadq_env import render

        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("You are calling render() without specifying a render_mode.")
            return None
        frames: list[Any] = []
        for e in range(self.num_envs):
            world, state = self._core_state(e)
            if self.render_mode == "ansi":
                frames.append(render.ansi(world, state))
            else:
                frames.append(render.rgb_array(world, state, legend=self.render_legend))
        return tuple(frames)

    def _core_state(self, e: int) -> tuple[World, core.State]:
        """Env ``e``'s layout and the part of its state, as a :class:`hadq_env.core.State`,
        that the renderer reads (positions, who is on the grid, targets present, discovered
        and their counted visits, obstacles)."""
        b = self._batch
        world = b.env_world[e]
        nt = world.n_targets  # the env's own slots; the batch's padding is never present

        def bits(flags: np.ndarray) -> int:
            return sum(1 << int(j) for j in np.flatnonzero(flags))

        state = core.State(
            t=int(b.t[e]),
            pos=b.pos[:, e].tolist(),
            active=b.active[:, e].tolist(),
            on_grid=b.on_grid[:, e].tolist(),
            present=bits(b.present[e, :nt]),
            visitors=[bits(v) for v in b.visitors[e, :nt]],
            helpers=[bits(h) for h in b.helpers[e, :nt]],
            events=[core.Event(int(x)) for x in b.events[:, e]],
            target_cell=b.target_cell[e, :nt].tolist(),
            obstacle=b.obstacle.reshape(self.num_envs, -1)[e].tolist(),
            discovered=bits(b.discovered[e, :nt]) if self._tables.hidden else -1,
        )
        return world, state

    def close(self) -> None:
        """Nothing to release (no window); present for the vector-env protocol."""

    @property
    def episode_ended(self) -> np.ndarray:
        """``(num_envs,)`` bool: the environments whose episode ended in the last step (with
        the NEXT_STEP autoreset they reset in the next one; ``step_agent_major(...,
        reset_ended=True)`` has reset them already). With ``roster="dynamic"`` an agent that
        never joined gets no flag, so the flags seen so far do not tell when an episode
        ends; this does."""
        return self._ended.copy()

    @property
    def active(self) -> np.ndarray:
        """``(num_envs, n_agents)`` bool: agents on the grid and in their episode (a copy)."""
        return _env_major(self._batch.active)

    # ------------------------------------------------------------------ checks

    def _not_started(self, method: str) -> NoReturn:
        raise ValueError(f"RescueVectorEnv.{method}: {method}() before reset() (reset() was not called)")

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
        if any_true(a.view(np.uint64) >= np.uint64(self.n_actions)):  # negatives wrap to huge values
            b = self._batch
            live = (b.active & ~b.needs_reset).T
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

    def _show(self) -> np.ndarray | None:
        """The rows that show an observation of their own, or ``None`` if all of them do."""
        b = self._batch
        if not any_true(~b.on_grid):
            return None
        return observe.shown(b)

    def _observe(self) -> np.ndarray:
        b = self._batch
        if self.obs_mode == "position":
            return _env_major(b.pos)
        if self.obs_mode == "position_targets":
            return _env_major(observe.position_targets(b))
        if self._egocentric is not None:
            grid = self._egocentric(b, self._show())
            return grid.reshape(self.num_envs, self.n_agents, -1) if self.obs_mode == "flat" else grid
        flat = observe.grids(b, self._show())
        if self.obs_mode == "flat":
            return flat
        return flat.reshape(self.num_envs, self.n_agents, *self._grid_shape)

    def _observe_agent_major(self) -> np.ndarray:
        b = self._batch
        if self.obs_mode == "position":
            return b.pos.copy()
        if self.obs_mode == "position_targets":
            return observe.position_targets(b)
        return np.swapaxes(self._observe(), 0, 1)

    def action_masks(self) -> np.ndarray:
        """``(num_envs, n_agents, n_actions)`` int8: the action masks of the current state, as
        the infos of the last ``reset`` or ``step`` hold them (after ``step_agent_major(...,
        reset_ended=True)``, which returns no infos, the masks of the state it left, the reset
        state of the environments it reset)."""
        return self._masks(self._show())

    def _masks(self, show: np.ndarray | None) -> np.ndarray:
        b = self._batch
        pos = _env_major(b.pos)
        e, n = pos.shape
        tb = self._tables
        if (tb.has_rubble and any_true(b.cell_rubble)) or (tb.moves_by_type and tb.per_env_obstacles):
            return observe.action_masks(b, show if show is not None else np.ones_like(b.on_grid))
        if tb.moves_by_type:  # the masks of each agent's type
            at = pos + self._agent_cells
            mask = self._type_mask8.take(at).view(np.int8).reshape(e, n, 8)[:, :, : self.n_actions]
        elif tb.per_env_obstacles:  # each env's own masks per cell
            at = pos + self._env_cells
            mask = b.cell_mask.take(at).view(np.int8).reshape(e, n, 8)[:, :, : self.n_actions]
        elif self._cell_mask is not None:
            mask = self._cell_mask.take(pos).view(np.int8).reshape(e, n, 4)
        else:
            mask = self._cell_mask8.take(pos).view(np.int8).reshape(e, n, 8)[:, :, : self.n_actions]
        if show is not None:
            mask = mask.copy()
            inactive = np.zeros(self.n_actions, np.int8)
            inactive[b.inactive_action] = 1
            mask[~show.T] = inactive
        return mask

    def _infos(self) -> dict[str, np.ndarray]:
        b = self._batch
        pos = _env_major(b.pos)
        n = pos.shape[1]
        return {
            "position": self._cell_rc.take(pos).view(np.int64).reshape(*pos.shape, 2),
            "event": _env_major(b.events),
            "action_mask": self._masks(self._show()),
            "active": _env_major(b.on_grid).view(np.int8),
            "layout": np.repeat(b.layout[:, None], n, axis=1),
            "discovered": _env_major(b.found) if self._tables.hidden else b.no_discoveries,
        }


def _check_arguments(
    num_envs: Any, obs_mode: str, view_radius: Any, render_mode: str | None, roster: str, render_legend: Any
) -> int | None:
    """The constructor's checks (a ValueError naming the argument); returns ``view_radius``
    as an ``int`` (or ``None``: the whole grid)."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"RescueVectorEnv: num_envs must be a positive integer, got {num_envs!r}")
    if obs_mode not in OBS_MODES:
        raise ValueError(f"RescueVectorEnv: obs_mode must be one of {', '.join(OBS_MODES)}; got {obs_mode!r}")
    try:
        radius = check_view_radius(obs_mode, view_radius)
    except ValueError as err:
        raise ValueError(f"RescueVectorEnv: {err}") from None
    if roster not in ROSTERS:
        raise ValueError(f"RescueVectorEnv: roster must be one of {', '.join(ROSTERS)}; got {roster!r}")
    if render_mode is not None and render_mode not in VECTOR_RENDER_MODES:
        why = ""
        if render_mode == "human":
            why = " (a vector env opens no window; 'rgb_array' gives its frames)"
        raise ValueError(
            f"RescueVectorEnv: render_mode must be None or one of {', '.join(VECTOR_RENDER_MODES)}; "
            f"got {render_mode!r}{why}"
        )
    if not isinstance(render_legend, (bool, np.bool_)):
        raise ValueError(f"RescueVectorEnv: render_legend must be True or False, got {render_legend!r}")
    return radius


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
