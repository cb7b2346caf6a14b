"""The :class:`Scenario`: one rescue world as frozen, validated data (its map, agent types,
target kinds, rewards and events). Its constructors check it (:mod:`.validation`), read and
write TOML (:mod:`.toml_io`) and draw its layouts (:mod:`.layout`); the rules that act on it
live in :mod:`hadq_env.core`."""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from hadq_env.scenario import toml_io
from hadq_env.scenario.derive import DERIVATION_KEYS, check_spawned_kinds, derive, map_lines, spawned_kinds
from hadq_env.scenario.layout import draw_layout, parse_map
from hadq_env.scenario.parts import (
    AgentType,
    DerivationRule,
    JointPayout,
    Layout,
    LayoutMode,
    RewardMode,
    Rewards,
    TargetKind,
    WorldEvent,
    event_count,
    number,
    plain,
)
from hadq_env.scenario.validation import (
    as_agent_type,
    as_event,
    check_events,
    check_fields,
    did_you_mean,
    warn_idle_agent_types,
)

__all__ = ["LAYOUT_CACHE", "Scenario"]

LAYOUT_CACHE = 256


@dataclass(frozen=True)
class Scenario:
    """One rescue world. Build it with :meth:`from_ascii`, :meth:`from_toml` or a preset
    from :mod:`hadq_env.scenarios`; change it with :meth:`replace`."""

    layout: tuple[str, ...]
    target_kinds: Mapping[str, TargetKind]
    rewards: Rewards
    shaping: float = 1.0
    random_targets: Mapping[str, int] = field(default_factory=dict)
    layout_seed: int = 0
    max_cycles: int = 200
    allow_stay: bool = False
    joint_payout: JointPayout = "clear"
    partial_once: bool = True
    exit_requires_clear: bool = False
    reward_mode: RewardMode = "individual"
    name: str = "custom"
    layout_mode: LayoutMode = "fixed"
    num_layouts: int | None = None
    start_layout: int = 0
    random_obstacles: float = 0.0
    events: tuple[WorldEvent, ...] = ()
    terrain: Mapping[str, str] = field(default_factory=dict)
    agent_types: Mapping[str, AgentType] = field(default_factory=dict)
    hidden_targets: bool = False

    def __hash__(self) -> int:
        """Equal scenarios hash equal (the mappings are hashed as sorted items)."""
        mappings = ("target_kinds", "random_targets", "terrain", "agent_types")
        items = tuple(tuple(sorted(getattr(self, name).items())) for name in mappings)
        values = [getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in mappings]
        return hash((*items, *values))

    def __post_init__(self) -> None:
        layout = self.layout
        if isinstance(layout, str):
            layout = map_lines(layout)
        object.__setattr__(self, "layout", tuple(str(row) for row in layout))
        kinds = {
            str(k): v if isinstance(v, TargetKind) else TargetKind(**dict(v))
            for k, v in dict(self.target_kinds).items()
        }
        object.__setattr__(self, "target_kinds", kinds)
        if not isinstance(self.rewards, Rewards):
            object.__setattr__(self, "rewards", Rewards(**dict(self.rewards)))
        if not isinstance(self.random_targets, Mapping):
            raise ValueError(
                f"random_targets must be a table of kind -> count, got {type(self.random_targets).__name__}"
            )
        object.__setattr__(self, "random_targets", {k: plain(v) for k, v in self.random_targets.items()})
        object.__setattr__(self, "shaping", number(self.shaping, "shaping"))
        for name in (
            "max_cycles",
            "layout_seed",
            "allow_stay",
            "partial_once",
            "exit_requires_clear",
            "num_layouts",
            "start_layout",
        ):
            object.__setattr__(self, name, plain(getattr(self, name)))
        if isinstance(self.random_obstacles, numbers.Real) and not isinstance(self.random_obstacles, bool):
            object.__setattr__(self, "random_obstacles", float(self.random_obstacles))
        events = self.events
        if isinstance(events, (list, tuple)):
            events = tuple(as_event(ev, k) for k, ev in enumerate(events))
        else:
            raise ValueError(f"events must be a list of events, got {type(events).__name__}")
        object.__setattr__(self, "events", events)
        if not isinstance(self.terrain, Mapping):
            raise ValueError(
                f"terrain must be a table of map character -> name, got {type(self.terrain).__name__}"
            )
        object.__setattr__(self, "terrain", dict(self.terrain))
        if not isinstance(self.agent_types, Mapping):
            raise ValueError(
                "agent_types must be a table of agent type -> AgentType, "
                f"got {type(self.agent_types).__name__}"
            )
        object.__setattr__(
            self, "agent_types", {str(t): as_agent_type(v, str(t)) for t, v in self.agent_types.items()}
        )
        object.__setattr__(self, "hidden_targets", plain(self.hidden_targets))
        check_fields(self)
        check_events(self)
        _ = self.parsed  # places random targets and checks reachability now
        warn_idle_agent_types(self)

    # ------------------------------------------------------------------ construction

    @classmethod
    def from_ascii(
        cls,
        text: str,
        *,
        rule: DerivationRule = "heterogeneous",
        own_reward: float = 10,
        partial_reward: float = 5,
        joint_reward: float = 10,
        homogeneous_reward: float = 7,
        **fields: Any,
    ) -> Scenario:
        """Build a scenario from a text map, deriving target kinds and rewards that are not
        given (docs/scenarios.md). Other keywords set :class:`Scenario` fields."""
        unknown = sorted(set(fields) - _FIELD_NAMES)
        if unknown:
            known = _FIELD_NAMES | set(DERIVATION_KEYS)
            named = ", ".join(name + did_you_mean(name, known) for name in unknown)
            raise TypeError(f"Scenario.from_ascii() got unknown keyword(s): {named}")
        layout = map_lines(text)
        rewards = fields.pop("rewards", None)
        if isinstance(rewards, Rewards):
            rewards = dataclasses.asdict(rewards)
        given_kinds = fields.pop("target_kinds", {})
        if isinstance(given_kinds, Mapping):
            check_spawned_kinds(
                fields.get("events", ()), layout, given_kinds, fields.get("random_targets", {})
            )
        kinds, rewards_obj = derive(
            layout,
            given_kinds=given_kinds,
            given_rewards=dict(rewards or {}),
            random_targets=fields.get("random_targets", {}),
            spawned=spawned_kinds(fields.get("events", ())),
            rule=rule,
            own_reward=own_reward,
            partial_reward=partial_reward,
            joint_reward=joint_reward,
            homogeneous_reward=homogeneous_reward,
        )
        return cls(layout=layout, target_kinds=kinds, rewards=rewards_obj, **fields)

    @classmethod
    def from_toml(cls, source: str | Path) -> Scenario:
        """Load a scenario from a ``.toml`` file path or from TOML text (what
        :meth:`to_toml` returns). Missing kinds and rewards are derived as in
        :meth:`from_ascii`; errors name the file and the key."""
        return toml_io.from_toml(cls, source)

    def to_toml(self) -> str:
        """The scenario as TOML text with every field explicit."""
        return toml_io.to_toml(self)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed; an unknown field is a ``TypeError`` naming it."""
        unknown = sorted(set(changes) - _FIELD_NAMES)
        if unknown:
            named = ", ".join(name + did_you_mean(name, _FIELD_NAMES) for name in unknown)
            raise TypeError(f"Scenario has no field(s): {named}")
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ derived data

    @cached_property
    def _base(self) -> tuple[Layout, np.ndarray]:
        """The map parsed and validated, with its fixed targets only, and its reachable cells."""
        return parse_map(self)

    @cached_property
    def parsed(self) -> Layout:
        """The fixed layout: random obstacles, then random targets, drawn once with
        ``numpy.random.default_rng(layout_seed)``. In ``"per_episode"`` mode it is the
        representative layout that spaces and checks are built from, without random
        obstacles (a draw that fails does so at the reset that plays it)."""
        base, reach = self._base
        rng = np.random.default_rng(self.layout_seed)
        return draw_layout(self, base, reach, rng, "", with_obstacles=self.layout_mode == "fixed")

    @cached_property
    def _layouts(self) -> dict[int, Layout]:
        return {}

    def __getstate__(self) -> dict[str, Any]:
        """Pickle the fields only: derived data (parsed layouts, built worlds) is rebuilt on use."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def layout_at(self, index: int) -> Layout:
        """Layout ``index`` of a ``"per_episode"`` scenario: a pure function of the scenario
        and ``index``, drawn (random obstacles, then random targets) with
        ``numpy.random.default_rng(numpy.random.SeedSequence([layout_seed, index]))``.
        No valid draw is a ``ValueError``; results are cached."""
        layouts = self._layouts
        if index not in layouts:
            if len(layouts) >= LAYOUT_CACHE:
                layouts.pop(next(iter(layouts)))
            base, reach = self._base
            rng = np.random.default_rng(np.random.SeedSequence([self.layout_seed, index]))
            layouts[index] = draw_layout(self, base, reach, rng, f" (layout {index})")
        return layouts[index]

    @property
    def agent_ids(self) -> tuple[str, ...]:
        """``possible_agents``: ``"{type}_{i}"`` in reading order of the start cells, then
        one per possible ``join``, in event order, numbered on after that type's agents."""
        counts: dict[str, int] = {}
        ids = []
        for t in self._base[0].agent_types:
            ids.append(f"{t}_{counts.get(t, 0)}")
            counts[t] = counts.get(t, 0) + 1
        for ev in self.events:
            if ev.kind == "join" and isinstance(ev.agent_type, str):
                t = ev.agent_type
                for _ in range(1 if ev.at is not None else event_count(ev)):
                    ids.append(f"{t}_{counts.get(t, 0)}")
                    counts[t] = counts.get(t, 0) + 1
        return tuple(ids)

    @property
    def typed(self) -> bool:
        """Terrain or agent types are given: reachability is checked per type (docs/rules.md)."""
        return bool(self.terrain or self.agent_types)

    def passes(self, agent_type: str) -> tuple[str, ...]:
        """The terrain characters (and ``"#"``) that agents of ``agent_type`` may enter."""
        spec = self.agent_types.get(agent_type)
        return spec.passes if spec is not None else ()

    def sense_radius(self, agent_type: str) -> int | None:
        """The Chebyshev radius at which ``agent_type`` senses hidden targets (None: everywhere)."""
        spec = self.agent_types.get(agent_type)
        return spec.sense_radius if spec is not None else None

    @property
    def kinds(self) -> tuple[str, ...]:
        """Target kinds in sorted order (the order of observation and state channels)."""
        return tuple(sorted(self.target_kinds))

    def ascii(self) -> str:
        """The map with random targets drawn in, as text."""
        p = self.parsed
        grid = [list(row) for row in self.layout]
        for (r, c), k in zip(p.targets, p.target_kinds, strict=True):
            grid[r][c] = k
        return "\n".join("".join(row) for row in grid)


_FIELD_NAMES = frozenset(f.name for f in dataclasses.fields(Scenario))
