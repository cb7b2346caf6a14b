"""The PettingZoo ParallelEnv: a thin adapter over :mod:`hadq_env.core`.

It turns agent-id dicts into the core's per-index lists and back, checks actions, and
builds observations, infos and renders. No rule of the world is decided here.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle, seeding
from pettingzoo import ParallelEnv

from hadq_env import core
from hadq_env.core import STAY, Event, State, World
from hadq_env.observations import ObservationEncoder, global_state, state_space
from hadq_env.scenario import Scenario
from hadq_env.scenarios import resolve as resolve_scenario

__all__ = ["ROSTERS", "RescueParallelEnv", "resolve_scenario"]

RENDER_MODES = ("human", "rgb_array", "ansi")


class RescueParallelEnv(ParallelEnv, EzPickle):
    """The heterogeneous rescue grid as a PettingZoo ParallelEnv (see ``hadq_env/rescue_v0.md``)."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "rescue_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str | Path | Scenario = "experiment2",
        *,
        obs_mode: str = "flat",
        view_radius: int | None = None,
        render_mode: str | None = None,
        roster: str = "dynamic",
        mask_in_obs: bool = False,
        render_legend: bool = False,
        **overrides: Any,
    ) -> None:
        # A pickle rebuilds the env from its arguments: the named ones are read off this
        # signature (the one place they are written), then the scenario overrides.
        named = locals()
        keywords = [k for k in inspect.signature(RescueParallelEnv).parameters if k != "overrides"]
        EzPickle.__init__(self, **{k: named[k] for k in keywords}, **overrides)
        if not isinstance(render_legend, (bool, np.bool_)):
            raise ValueError(f"render_legend must be True or False, got {render_legend!r}")
        if not isinstance(mask_in_obs, (bool, np.bool_)):
            raise ValueError(f"mask_in_obs must be True or False, got {mask_in_obs!r}")
        if roster not in ROSTERS:
            raise ValueError(f"roster must be one of {', '.join(ROSTERS)}; got {roster!r}")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be None or one of {', '.join(RENDER_MODES)}; got {render_mode!r}"
            )
        self.scenario = resolve_scenario(scenario, overrides)
        self.obs_mode = obs_mode
        self.view_radius = view_radius
        self.render_mode = render_mode
        self.roster = roster
        self.mask_in_obs = bool(mask_in_obs)
        self.render_legend = bool(render_legend)
        self.np_random: np.random.Generator | None = None
        self._build(self.scenario)
        self._window: Any = None

    def _build(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.world = self._fixed_world = World.from_scenario(scenario)
        self._encoder = ObservationEncoder(self.world, self.obs_mode, self.view_radius)
        self._encode = self._encoder.encode  # speed trick: bound once, not on every step
        self.possible_agents = list(scenario.agent_ids)
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._action_space = spaces.Discrete(self.world.n_actions)
        self._state_space = state_space(self.world)
        w = self.world
        self._observation_space: spaces.Space[Any] = self._encoder.space
        if self.mask_in_obs:
            self._observation_space = spaces.Dict(
                {
                    "observation": self._encoder.space,
                    "action_mask": spaces.Box(0, 1, (w.n_actions,), np.int8),
                }
            )
        self._position_info = [_frozen(np.array(divmod(c, w.cols), np.int64)) for c in range(w.n_cells)]
        # An inactive agent may send exactly one action: stay, or 0 without ``allow_stay``.
        only = STAY if w.n_actions > STAY else 0
        self._inactive_mask = _frozen(np.array([int(a == only) for a in range(w.n_actions)], np.int8))
        self._zero_obs = np.zeros(self._encoder.space.shape or (), self._encoder.space.dtype)
        self._started = False
        self._rubble_masks: dict[tuple[Any, ...], np.ndarray] = {}  # (moves, rubble bumps) -> mask
        self._masks: dict[bytes, np.ndarray] = {}  # each distinct action mask, frozen
        self._world_tables: dict[World, _Tables] = {}  # per world: masks, info templates, masks per type
        self._type_masks: list[list[np.ndarray]] = []
        self._agent_masks: list[list[np.ndarray]] = []
        self._mask_info: list[np.ndarray] = []
        self._cell_info: list[dict[str, Any]] = []
        # numpy scalars are immutable, so the ``position`` observation of each cell is made once.
        self._cell_obs = [np.int64(c) for c in range(w.n_cells)] if self.obs_mode == "position" else None
        # Every valid action value (int or numpy integer, by hash and equality) -> its int.
        self._valid_actions = {a: a for a in range(w.n_actions)}
        self._has_events = bool(scenario.events)
        self._set_live(self.agents)
        self._use_world(w)
        self._state: State = core.reset(w, fixed_roster=self.roster == "fixed")

    def _use_world(self, world: World) -> None:
        """Play ``world`` (a layout of the scenario): the encoder and the per-cell info
        templates that ``step`` copies and completes with the event (never returned)."""
        self.world = world
        self._capable = world.typed or world.hidden
        self._encoder.set_world(world)
        self._tables_of(world)

    def _tables_of(self, world: World) -> None:
        """Per-cell action masks and info templates of ``world``'s move tables (and the masks
        per type of a world whose types pass different cells), built once per world and kept
        with the last layouts played; :meth:`_follow_walls` then follows the episode's debris
        and openings."""
        self._seen_next_cell = world.next_cell  # the move table the masks below show
        self._own_tables = False  # the lists below are the world's, kept for its next episodes
        kept = self._world_tables.get(world)
        if kept is None:
            mask_info = self._masks_of(world.next_cell)
            type_masks = [self._masks_of(table) for table in world.type_next_cell]
            cell_info = [
                {
                    "position": self._position_info[c],
                    "action_mask": mask_info[c],
                    "event": Event.NONE,
                    "active": _ON_GRID,
                    "layout": world.layout_index,
                    "discovered": 0,
                }
                for c in range(world.n_cells)
            ]
            if self.mask_in_obs:  # the mask is in the observation, so not in the infos too
                for info in cell_info:
                    del info["action_mask"]
            if len(self._world_tables) >= core.WORLD_CACHE:
                self._world_tables.pop(next(iter(self._world_tables)))
            kept = self._world_tables[world] = (mask_info, cell_info, type_masks)
        self._mask_info, self._cell_info, self._type_masks = kept
        # Per agent, its type's masks, when types pass different cells and infos hold masks.
        typed = world.typed and not self.mask_in_obs
        self._agent_masks = [self._type_masks[t] for t in world.agent_type] if typed else []

    def _masks_of(self, table: Sequence[Sequence[int]]) -> list[np.ndarray]:
        """The frozen action masks (:func:`core.moves_mask`) of the rows of a move table."""
        return [self._frozen_mask(mask) for mask in core.moves_mask(table)]

    def _frozen_mask(self, mask: np.ndarray) -> np.ndarray:
        """``mask`` as the one frozen array kept for its values (the env returns those)."""
        key = mask.tobytes()
        frozen = self._masks.get(key)
        if frozen is None:
            frozen = self._masks[key] = _frozen(mask.copy())
        return frozen

    def _follow_walls(self, state: State) -> None:
        """The masks and info templates of the cells whose moves changed since the last call
        (debris fell or an obstacle opened: the core made new rows for them). The world's own
        tables stay as they are: the first change of an episode copies them."""
        seen, self._seen_next_cell = self._seen_next_cell, state.next_cell
        if not self._own_tables:
            self._own_tables = True
            self._mask_info = list(self._mask_info)
            self._cell_info = list(self._cell_info)
            self._type_masks = [list(t) for t in self._type_masks]
            if self._agent_masks:
                self._agent_masks = [self._type_masks[t] for t in self.world.agent_type]
        for cell, row in enumerate(state.next_cell):
            if row is not seen[cell]:
                mask = self._mask_info[cell] = self._frozen_mask(core.moves_mask(row))
                for ty, table in enumerate(state.type_next_cell):
                    self._type_masks[ty][cell] = self._frozen_mask(core.moves_mask(table[cell]))
                info = dict(self._cell_info[cell])
                if "action_mask" in info:
                    info["action_mask"] = mask
                self._cell_info[cell] = info

    # ------------------------------------------------------------------ PettingZoo API

    @property
    def max_cycles(self) -> int:
        return self.scenario.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        """Change the truncation horizon (``parallel_api_test`` sets it); spaces are kept, and
        a pickled or copied env keeps the new value."""
        self.scenario = self.scenario.replace(max_cycles=value)
        self.world = self._fixed_world = dataclasses.replace(self._fixed_world, scenario=self.scenario)
        self._use_world(self.world)
        self._ezpickle_kwargs = {**self._ezpickle_kwargs, "max_cycles": value}

    @property
    def state_space(self) -> spaces.Box:
        return self._state_space

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        self._check_agent_id(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Discrete:
        self._check_agent_id(agent)
        return self._action_space

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """A new episode. From ``np_random`` (seeded by ``seed``, else continued), in this
        order: the layout index (``"per_episode"`` mode only; ``options["layout"]``
        overrides it, the draw still happens), then the entropy of the event stream."""
        if seed is not None or self.np_random is None:
            self.np_random, _ = seeding.np_random(seed)
        if seed is not None:
            self._action_space.seed(seed)
            self._observation_space.seed(seed)
        chosen = options.get("layout") if options else None
        index, entropy = core.draw_episode(
            self.scenario, self.np_random, None if chosen is None else _layout_option(chosen)
        )
        world = self._world_at(index)
        if world is not self.world:
            self._use_world(world)
        else:  # the same layout: forget the last episode's debris, opened walls and spawns
            self._encoder.set_world(world)
        self._state = core.reset(world, entropy, fixed_roster=self.roster == "fixed")
        new = self._state  # tables of its move table (debris may fall or a wall open at reset)
        self._tables_of(world)  # the same layout: forget the last episode's debris and openings
        if new.next_cell is not self._seen_next_cell:
            self._follow_walls(new)
        self._started = True
        state = self._state
        if self.roster == "fixed":
            agents = self.possible_agents.copy()
        else:
            agents = [a for i, a in enumerate(self.possible_agents) if state.active[i]]
        self._set_live(agents)
        observations, infos, _ = self._report(self.agents, None)
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def _world_at(self, index: int) -> World:
        """The world of layout ``index`` (-1: the fixed layout, the scenario's own)."""
        if index < 0:
            return self._fixed_world
        return core.world_at(self.scenario, index)

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]]:
        live = self.agents
        if self._live_source is not live:  # env.agents was replaced from outside
            self._set_live(live)
        if not live:
            self._check_finished_step(actions)
            return {}, {}, {}, {}, {}
        index = self._index
        state = self._state
        # Fast path for the actions: one plain integer in range for every live agent (a dict
        # lookup in ``_valid_actions`` checks the range and converts). Anything else, errors
        # and inactive agents' actions included, takes the checking path.
        indices: list[int] | None = None
        if type(actions) is dict and len(actions) == len(live):
            indices = [0] * len(index)
            valid = self._valid_actions
            try:  # speed trick: a missing agent or an action out of range raises, not checked twice
                for agent in live:
                    action = actions[agent]
                    if type(action) not in _PLAIN_INTS:
                        indices = None
                        break
                    indices[index[agent]] = valid[action]
            except KeyError:
                indices = None
        if indices is None:
            indices = self._checked_actions(actions)

        rewards, terminated, truncated = core.step(self.world, state, indices)

        reported = live
        if self._has_events:
            if state.next_cell is not self._seen_next_cell:  # debris fell or an obstacle opened
                self._follow_walls(state)
            if self.roster == "dynamic" and Event.JOIN in state.events:
                reported = live + [a for a in self.possible_agents if state.events[index[a]] == Event.JOIN]
        obs, infos, rew = self._report(reported, rewards)
        if True in terminated or True in truncated or reported is not live:
            term = {a: terminated[index[a]] for a in reported}
            trunc = {a: truncated[index[a]] for a in reported}
            if state.over:
                self._set_live([])
            elif self.roster == "dynamic":
                self._set_live([a for a in self.possible_agents if state.active[index[a]]])
        else:  # nobody finished or joined: copies of one all-False dict
            term = self._live_false.copy()
            trunc = self._live_false.copy()
        if self.render_mode == "human":
            self.render()
        return obs, rew, term, trunc, infos

    def state(self) -> np.ndarray:
        return global_state(self.world, self._state)

    def render(self) -> Any:
        from hadq_env import render

        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("You are calling render() without specifying a render_mode.")
            return None
        if self.render_mode == "ansi":
            return render.ansi(self.world, self._state)
        frame = render.rgb_array(self.world, self._state, legend=self.render_legend)
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = render.Window(frame.shape[1], frame.shape[0], int(self.metadata["render_fps"]))
        self._window.show(frame)
        return None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None

    def __deepcopy__(self, memo: dict[int, Any]) -> RescueParallelEnv:
        """The env at the same moment of the same episode (core state, ``np_random``, the
        spaces' generators, step count, ``agents``), which then steps independently of this
        one: look-ahead and tree search copy an env mid-episode. The scenario, the compiled
        worlds and the read-only info arrays never change, so the copy shares them; no
        window is copied. Pickling instead makes a fresh env from the arguments (EzPickle)."""
        shared: list[Any] = [self.scenario, self.world, self._fixed_world, self._inactive_mask]
        shared += [*self._position_info, *self._masks.values(), *self._rubble_masks.values()]
        for value in shared:
            memo[id(value)] = value
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        for name, value in self.__dict__.items():
            new.__dict__[name] = None if name == "_window" else copy.deepcopy(value, memo)
        return new

    # ------------------------------------------------------------------ helpers

    @property
    def core_state(self) -> State:
        """The core's state of the current episode (read it, do not change it)."""
        return self._state

    def _report(
        self, reported: list[str], rewards: list[float] | None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]], dict[str, float]]:
        """The observations, infos and (after a step, from the core's ``rewards``) rewards of
        ``reported``: the one builder of them for reset and step (speed trick: per-cell
        templates copied, masks per type and rubble in passes of their own)."""
        state, index = self._state, self._index
        pos, events, on_grid = state.pos, state.events, state.on_grid
        cell_obs, encode = self._cell_obs, self._encode
        cell_info = self._cell_info
        obs: dict[str, Any] = {}
        infos: dict[str, dict[str, Any]] = {}
        rew: dict[str, float] = {}
        for a in reported:
            i = index[a]
            c = pos[i]
            if rewards is not None:
                rew[a] = rewards[i]
            if on_grid[i]:
                obs[a] = cell_obs[c] if cell_obs is not None else encode(state, i)
                infos[a] = info = cell_info[c].copy()
                info["event"] = events[i]
            elif events[i] != Event.INACTIVE:  # exited or recalled in this step
                obs[a] = cell_obs[c] if cell_obs is not None else encode(state, i)
                infos[a] = info = cell_info[c].copy()
                info["event"] = events[i]
                info["active"] = _OFF_GRID
            else:
                obs[a], infos[a] = self._inactive(i)
        if self.mask_in_obs:
            for a in reported:
                obs[a] = {"observation": obs[a], "action_mask": self._mask_of(index[a])}
        elif state.rubble:  # per type next to rubble (speed trick: a pass of its own, rubble is rare)
            for a in reported:
                infos[a]["action_mask"] = self._mask_of(index[a])
        if self._capable:  # masks per type and discoveries (speed trick: written out, one check)
            if self._agent_masks and not state.rubble:  # with rubble the pass above did it
                agent_masks = self._agent_masks
                for a in reported:
                    i = index[a]
                    if on_grid[i] or events[i] is not _INACTIVE:
                        infos[a]["action_mask"] = agent_masks[i][pos[i]]
            found = state.found
            if self.world.hidden and any(found):  # the templates say 0
                for a in reported:
                    infos[a]["discovered"] = found[index[a]]
        return obs, infos, rew

    def _mask_of(self, i: int) -> np.ndarray:
        """Agent ``i``'s action mask: one allowed action while inactive, else its cell's, or
        per type while rubble is present (a move into rubble it cannot clear is a bump)."""
        state = self._state
        if not state.on_grid[i] and state.events[i] == Event.INACTIVE:
            return self._inactive_mask
        if not state.rubble:
            if self.world.typed:
                return self._type_masks[self.world.agent_type[i]][state.pos[i]]
            return self._mask_info[state.pos[i]]
        dests = core.agent_moves(self.world, state, i)
        bumps = core.rubble_bumps(self.world, state, i, dests)
        cached = self._rubble_masks.get((dests, bumps))
        if cached is None:
            cached = self._rubble_masks[dests, bumps] = self._frozen_mask(core.moves_mask(dests, bumps))
        return cached

    def _inactive(self, i: int) -> tuple[Any, dict[str, Any]]:
        """Observation and info of an agent off the grid in the fixed roster: zeros (in the
        ``position`` modes its cell: the last one, or its entry cell before it joins), one
        allowed action, event ``INACTIVE``."""
        cell = self._state.pos[i]
        obs: Any
        if self.obs_mode == "position":
            obs = np.int64(cell)
        elif self.obs_mode == "position_targets":
            obs = self._encoder.encode(self._state, i)
        else:
            obs = self._zero_obs.copy()
        info = {
            "position": self._position_info[cell],
            "action_mask": self._inactive_mask,
            "event": Event.INACTIVE,
            "active": _OFF_GRID,
            "layout": self.world.layout_index,
            "discovered": 0,
        }
        if self.mask_in_obs:
            del info["action_mask"]
        return obs, info

    def _check_agent_id(self, agent: str) -> None:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents are {', '.join(self.possible_agents)}")

    def _set_live(self, agents: list[str]) -> None:
        """Make ``agents`` the live agents, with what ``step`` derives from them."""
        self.agents = agents
        self._live_source = agents
        self._live_false = dict.fromkeys(agents, False)

    def _check_finished_step(self, actions: Any) -> None:
        """A step with no live agent: before ``reset()`` an error, after the episode's end a
        no-op that still rejects what is never valid (not a dict, unknown names)."""
        if not isinstance(actions, dict):
            raise ValueError(f"step() takes a dict of agent id -> action, got {type(actions).__name__}")
        for agent in actions:
            if agent not in self._index:
                raise ValueError(f"action for agent {agent!r}, which is not an agent of this env")
        if not self._started:
            first = next(iter(actions), None)
            first = f"action for agent {first!r}, which is not in env.agents " if first else ""
            raise ValueError(f"step() before reset(): {first}(reset() was not called)")

    def _checked_actions(self, actions: dict[str, Any]) -> list[int]:
        """The per-index actions of the live agents, validated. Actions for agents of
        ``possible_agents`` that are not live are ignored unvalidated, as PettingZoo's own
        conversions do, because many libraries send an action for every possible agent."""
        if not isinstance(actions, dict):
            raise ValueError(f"step() takes a dict of agent id -> action, got {type(actions).__name__}")
        n_actions = self.world.n_actions
        indices = [0] * len(self.possible_agents)
        acting = [a for a in self.agents if self._state.active[self._index[a]]]
        live = set(acting)
        for agent in actions:
            if agent not in self._index:
                raise ValueError(f"action for agent {agent!r}, which is not an agent of this env")
        for agent, action in actions.items():
            if agent not in live:
                continue  # done, not joined yet, or inactive: ignored, whatever it is
            indices[self._index[agent]] = _checked_action(agent, action, n_actions)
        missing = [a for a in acting if a not in actions]
        if missing:
            raise ValueError(f"missing action for live agent(s): {', '.join(missing)}")
        return indices

    def _check_action(self, agent: str, action: Any) -> None:
        """Check one agent's action as ``step`` will (the AEC env checks each turn's action
        in the call that passes it): agents not acting in the next step are ignored."""
        if type(action) in _PLAIN_INTS and action in self._valid_actions:
            return  # speed trick: an integer in range is valid for every agent
        i = self._index.get(agent)
        if i is not None and agent in self.agents and self._state.active[i]:
            _checked_action(agent, action, self.world.n_actions)


_Tables = tuple[list[np.ndarray], list[dict[str, Any]], list[list[np.ndarray]]]
_PLAIN_INTS = frozenset({int, np.int64, np.int32, np.intp})
_INACTIVE = Event.INACTIVE
_ON_GRID, _OFF_GRID = np.int8(1), np.int8(0)  # the ``active`` info values
ROSTERS = ("dynamic", "fixed")


def _layout_option(value: Any) -> int:
    """``reset(options={"layout": i})``: a non-negative integer."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"options['layout'] must be a non-negative integer (a layout index), got {value!r}")
    return int(value)


def _as_action(action: Any) -> int | None:
    """The integer an action stands for, or None if it is not an integer."""
    if isinstance(action, (bool, np.bool_)):
        return None
    if isinstance(action, (int, np.integer)):
        return int(action)
    if isinstance(action, np.ndarray) and action.size == 1 and np.issubdtype(action.dtype, np.integer):
        return int(action.reshape(()))
    return None


def _checked_action(agent: str, action: Any, n_actions: int) -> int:
    """The integer of ``agent``'s ``action``; a ValueError naming both if it is not one in range."""
    value = _as_action(action)
    if value is None:
        raise ValueError(
            f"action for agent {agent!r} must be an integer in [0, {n_actions}), got {action!r} "
            f"of type {type(action).__name__}"
        )
    if not 0 <= value < n_actions:
        raise ValueError(f"action for agent {agent!r} is out of range: {value} not in [0, {n_actions})")
    return value


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array
