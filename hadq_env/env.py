"""The PettingZoo ParallelEnv: a thin adapter over :mod:`hadq_env.core`.

It turns agent-id dicts into the core's per-index lists and back, checks actions, and
builds observations, infos and renders. No rule of the world is decided here.
"""

from __future__ import annotations

import dataclasses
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
    """The heterogeneous rescue grid as a PettingZoo ParallelEnv (see ``docs/rescue.md``)."""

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
        **overrides: Any,
    ) -> None:
        EzPickle.__init__(
            self,
            scenario=scenario,
            obs_mode=obs_mode,
            view_radius=view_radius,
            render_mode=render_mode,
            roster=roster,
            mask_in_obs=mask_in_obs,
            **overrides,
        )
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
        self.np_random: np.random.Generator | None = None
        self._build(self.scenario)
        self._window: Any = None

    def _build(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.world = World.from_scenario(scenario)
        self._worlds: dict[int, World] = {}  # per-episode layouts played so far (a few kept)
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
        self._rubble_masks: dict[tuple[int, ...], np.ndarray] = {}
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
        self._tables_of(world, world.next_cell)

    def _tables_of(self, world: World, next_cell: Any, version: int = 0, type_next_cell: Any = None) -> None:
        """Per-cell action masks and info templates for the move table ``next_cell`` (the
        world's, or the state's after debris fell or an obstacle opened: ``version`` is the
        state's count of such changes, as the state changes its table in place), and the
        per-type masks of a world whose types pass different cells (``type_next_cell``)."""
        self._tables_source = next_cell
        self._tables_version = version
        self._mask_info = [
            _frozen(np.array([int(d != core.NO_CELL) for d in dests], np.int8)) for dests in next_cell
        ]
        tables = world.type_next_cell if type_next_cell is None else type_next_cell
        self._type_masks = [
            [_frozen(np.array([int(d != core.NO_CELL) for d in dests], np.int8)) for dests in table]
            for table in tables
        ]
        # Per agent, its type's masks, when types pass different cells and infos hold masks.
        typed = world.typed and not self.mask_in_obs
        self._agent_masks = [self._type_masks[t] for t in world.agent_type] if typed else []
        self._cell_info: list[dict[str, Any]] = [
            {
                "position": self._position_info[c],
                "action_mask": self._mask_info[c],
                "event": Event.NONE,
                "active": _ON_GRID,
                "layout": world.layout_index,
                "discovered": 0,
            }
            for c in range(world.n_cells)
        ]
        if self.mask_in_obs:  # the mask is in the observation, so not in the infos too
            for info in self._cell_info:
                del info["action_mask"]

    # ------------------------------------------------------------------ PettingZoo API

    @property
    def max_cycles(self) -> int:
        return self.scenario.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        """Change the truncation horizon (``parallel_api_test`` sets it); spaces are kept, and
        a pickled or copied env keeps the new value."""
        self.scenario = self.scenario.replace(max_cycles=value)
        self.world = dataclasses.replace(self.world, scenario=self.scenario)
        self._worlds = {}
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
        scn = self.scenario
        chosen = options.get("layout") if options else None
        if scn.layout_mode == "per_episode":
            if scn.num_layouts is None:
                index = int(self.np_random.integers(2**24))
            else:
                index = scn.start_layout + int(self.np_random.integers(scn.num_layouts))
            if chosen is not None:
                index = _layout_option(chosen)
            world = self._world_at(index)
        else:
            if chosen is not None:
                raise ValueError(
                    "reset(options={'layout': ...}) needs layout_mode='per_episode'; this scenario's "
                    "layout is fixed"
                )
            world = self._world_at(-1)
        entropy = int(self.np_random.integers(2**63))
        if world is not self.world:
            self._use_world(world)
        else:  # the same layout: forget the last episode's debris, opened walls and spawns
            self._encoder.set_world(world)
        self._state = core.reset(world, entropy, fixed_roster=self.roster == "fixed")
        new = self._state  # tables of its move table (debris may fall or a wall open at reset)
        if new.next_cell is not self._tables_source or new.version != self._tables_version:
            self._tables_of(world, new.next_cell, new.version, new.type_next_cell)
        self._started = True
        state = self._state
        if self.roster == "fixed":
            agents = self.possible_agents.copy()
        else:
            agents = [a for i, a in enumerate(self.possible_agents) if state.active[i]]
        self._set_live(agents)
        index_of = self._index
        observations = {a: self._observation(index_of[a]) for a in self.agents}
        infos = {a: self._info(index_of[a]) for a in self.agents}
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def _world_at(self, index: int) -> World:
        """The world of layout ``index`` (-1: the fixed layout), built once and kept while
        a few others are played."""
        if index < 0:
            return self.world
        world = self._worlds.get(index)
        if world is None:
            if len(self._worlds) >= _WORLD_CACHE:
                self._worlds.pop(next(iter(self._worlds)))
            layout = self.scenario.layout_at(index)
            world = self._worlds[index] = World.from_scenario(self.scenario, layout, index)
        return world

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
            if state.version != self._tables_version:  # debris fell, an obstacle opened, a target spawned
                self._tables_of(self.world, state.next_cell, state.version, state.type_next_cell)
            if self.roster == "dynamic" and Event.JOIN in state.events:
                reported = live + [a for a in self.possible_agents if state.events[index[a]] == Event.JOIN]
        pos, events, on_grid = state.pos, state.events, state.on_grid
        cell_obs, encode = self._cell_obs, self._encode
        cell_info = self._cell_info
        obs: dict[str, Any] = {}
        infos: dict[str, dict[str, Any]] = {}
        rew: dict[str, float] = {}
        for a in reported:
            i = index[a]
            c = pos[i]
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
            rew[a] = rewards[i]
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
        frame = render.rgb_array(self.world, self._state)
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

    # ------------------------------------------------------------------ helpers

    @property
    def core_state(self) -> State:
        """The core's state of the current episode (read it, do not change it)."""
        return self._state

    def _observation(self, i: int) -> Any:
        state = self._state
        if not state.on_grid[i] and state.events[i] == Event.INACTIVE:
            obs = self._inactive(i)[0]
        else:
            obs = self._encoder.encode(state, i)
        if self.mask_in_obs:
            return {"observation": obs, "action_mask": self._mask_of(i)}
        return obs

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
        mask = core.action_mask(self.world, state, i)
        cached = self._rubble_masks.get(mask)
        if cached is None:
            cached = self._rubble_masks[mask] = _frozen(np.array(mask, np.int8))
        return cached

    def _info(self, i: int) -> dict[str, Any]:
        state = self._state
        if not state.on_grid[i] and state.events[i] == Event.INACTIVE:
            return self._inactive(i)[1]
        info = self._cell_info[state.pos[i]].copy()
        info["event"] = Event(state.events[i])
        if (state.rubble or self.world.typed) and "action_mask" in info:
            info["action_mask"] = self._mask_of(i)
        info["discovered"] = state.found[i] if self.world.hidden else 0
        if not state.on_grid[i]:
            info["active"] = _OFF_GRID
        return info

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
            value = _as_action(action)
            if value is None:
                raise ValueError(
                    f"action for agent {agent!r} must be an integer in [0, {n_actions}), got {action!r} "
                    f"of type {type(action).__name__}"
                )
            if not 0 <= value < n_actions:
                raise ValueError(
                    f"action for agent {agent!r} is out of range: {value} not in [0, {n_actions})"
                )
            indices[self._index[agent]] = value
        missing = [a for a in acting if a not in actions]
        if missing:
            raise ValueError(f"missing action for live agent(s): {', '.join(missing)}")
        return indices


_PLAIN_INTS = frozenset({int, np.int64, np.int32, np.intp})
_INACTIVE = Event.INACTIVE
_ON_GRID, _OFF_GRID = np.int8(1), np.int8(0)  # the ``active`` info values
_WORLD_CACHE = 64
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


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array
