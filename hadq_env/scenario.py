"""Scenarios: the map, agent types, target kinds and rewards of one rescue world.

A :class:`Scenario` is plain, frozen data. It is validated when it is built, so an
invalid world cannot exist, and it round-trips through TOML so every result can store
the exact world it was made with. The rules that act on it live in :mod:`hadq_env.core`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import string
import sys
import warnings
from collections import deque
from collections.abc import Collection, Iterable, Mapping
from dataclasses import KW_ONLY, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib

__all__ = [
    "EVENT_KINDS",
    "AgentType",
    "IdleAgentTypeWarning",
    "Layout",
    "Rewards",
    "Scenario",
    "TargetKind",
    "WorldEvent",
    "idle_agent_types",
]

OBSTACLE = "#"
FREE = "."
EXIT = "@"

JointPayout = Literal["clear", "visit"]
LayoutMode = Literal["fixed", "per_episode"]
EVENT_KINDS = ("spawn", "debris", "open", "join", "leave")
MAX_OBSTACLE_DRAWS = 100
LAYOUT_CACHE = 256
RewardMode = Literal["individual", "team"]
DerivationRule = Literal["heterogeneous", "homogeneous"]

_DERIVATION_KEYS = ("rule", "own_reward", "partial_reward", "joint_reward", "homogeneous_reward")


_DERIVED_NEEDS: Any = object()  # ``needs`` not given: ``len(order)``, else 1
_DERIVED_CLEAR_BY: Any = object()  # ``clear_by`` not given: the keys of a ``needs`` mapping


class TypeCounts(Mapping[str, int]):
    """A read-only mapping agent type -> count (a ``needs`` per type), kept in sorted key
    order and hashed as its sorted items, so that a :class:`TargetKind` holding it (and the
    :class:`Scenario` holding that) stays hashable."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, int]) -> None:
        self._items = dict(sorted((str(k), _plain(v)) for k, v in items.items()))

    def __getitem__(self, key: str) -> int:
        return self._items[key]

    def __iter__(self) -> Any:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(tuple(self._items.items()))

    def __repr__(self) -> str:
        return repr(self._items)


@dataclass(frozen=True)
class TargetKind:
    """Who clears a target kind: the agent types whose visits count, how many distinct such
    agents must have stepped on a target before it is removed (a number, or a mapping
    type -> count: that many distinct agents of each listed type), and optionally in which
    order (``order``), within how many steps of the first counted visit (``within``), and
    whether the target is rubble that blocks its cell until removed (``blocking``)."""

    clear_by: tuple[str, ...] = _DERIVED_CLEAR_BY
    needs: int | Mapping[str, int] = _DERIVED_NEEDS
    _: KW_ONLY
    order: tuple[str, ...] = ()
    within: int | None = None
    blocking: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.order, str) or not isinstance(self.order, (tuple, list)):
            raise ValueError(f"order must be a sequence of agent types, got {self.order!r}")
        object.__setattr__(self, "order", tuple(self.order))
        if isinstance(self.needs, Mapping):
            needs = TypeCounts(self.needs)
            for t, count in needs.items():
                if not _is_int(count) or count < 1:
                    raise ValueError(
                        f"needs.{t}: must be a positive integer (agents of type {t!r}), got {count!r}"
                    )
            if not needs:
                raise ValueError("needs: a mapping of agent type -> count names no agent type")
            if self.order:
                raise ValueError(
                    "needs: a mapping of agent type -> count cannot be combined with order "
                    "(an order already says which types visit, in sequence)"
                )
            object.__setattr__(self, "needs", needs)
            given = self.clear_by
            if given is not _DERIVED_CLEAR_BY and (isinstance(given, str) or sorted(given) != list(needs)):
                raise ValueError(f"clear_by {given!r} must be the types of needs {list(needs)} (or left out)")
            object.__setattr__(self, "clear_by", tuple(needs))  # in the sorted order of needs
        elif self.clear_by is _DERIVED_CLEAR_BY:
            object.__setattr__(self, "clear_by", ())  # reported by the scenario: clears nobody
        object.__setattr__(self, "clear_by", tuple(self.clear_by))
        if self.needs is _DERIVED_NEEDS:
            object.__setattr__(self, "needs", len(self.order) or 1)
        object.__setattr__(self, "needs", _plain(self.needs))
        object.__setattr__(self, "within", _plain(self.within))
        object.__setattr__(self, "blocking", _plain(self.blocking))

    @property
    def total_needs(self) -> int:
        """How many distinct agents make counted visits before the target is removed: ``needs``,
        or the sum of a per-type mapping (payouts, events and derived rewards use this)."""
        needs = self.needs
        return sum(needs.values()) if isinstance(needs, Mapping) else needs


@dataclass(frozen=True)
class AgentType:
    """What one agent type can do beyond clearing targets: the terrain characters it may enter
    (``passes``; ``"#"`` crosses obstacles and debris) and the Chebyshev distance at which it
    senses hidden targets (``sense_radius``; ``None``: the whole grid)."""

    _: KW_ONLY
    passes: tuple[str, ...] = ()
    sense_radius: int | None = None

    def __post_init__(self) -> None:
        passes = self.passes
        if isinstance(passes, str) or not isinstance(passes, (tuple, list)):
            raise ValueError(f"passes must be a list of terrain characters (or '#'), got {passes!r}")
        for ch in passes:
            if not isinstance(ch, str) or len(ch) != 1:
                raise ValueError(f"passes: {ch!r} is not one map character")
        if len(set(passes)) != len(passes):
            raise ValueError(f"passes: {list(passes)} names a character twice")
        object.__setattr__(self, "passes", tuple(passes))
        radius = _plain(self.sense_radius)
        if radius is not None and (not _is_int(radius) or radius < 0):
            raise ValueError(f"sense_radius must be a non-negative integer or None, got {radius!r}")
        object.__setattr__(self, "sense_radius", radius)

    def to_dict(self) -> dict[str, Any]:
        """The keys that are set, as in a TOML ``[agents.<T>]`` table."""
        data: dict[str, Any] = {"passes": list(self.passes)}
        if self.sense_radius is not None:
            data["sense_radius"] = self.sense_radius
        return data


@dataclass(frozen=True)
class Rewards:
    """Per-step rewards (docs/rules.md). ``find[type][kind]`` pays a counted or partial
    visit of an agent of ``type`` to a target of ``kind``."""

    step: float = -1.0
    bump: float = -50.0
    collision: float = -10.0
    exit: float = 100.0
    find: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    discover: float = 0.0  # to each agent that sees a hidden target in the step it is discovered

    def __post_init__(self) -> None:
        for name in ("step", "bump", "collision", "exit", "discover"):
            object.__setattr__(self, name, _number(getattr(self, name), f"rewards.{name}"))
        find = {
            str(t): {str(k): _number(v, f"rewards.find.{t}.{k}") for k, v in row.items()}
            for t, row in dict(self.find).items()
        }
        object.__setattr__(self, "find", find)

    def __hash__(self) -> int:
        find = tuple((t, tuple(sorted(row.items()))) for t, row in sorted(self.find.items()))
        return hash((self.step, self.bump, self.collision, self.exit, find, self.discover))


@dataclass(frozen=True)
class WorldEvent:
    """Something that happens to the world during an episode (docs/rules.md): a target
    appears (``spawn``), a free cell becomes an obstacle (``debris``) or an obstacle free
    (``open``), an agent enters (``join``) or is recalled (``leave``). It fires at the end
    of step ``at`` (``at=0``: at reset), or with probability ``rate`` at the end of every
    step, at most ``count`` times, up to step ``until``."""

    kind: str
    at: int | None = None
    rate: float | None = None
    count: int | None = None
    until: int | None = None
    target: str | None = None
    agent_type: str | None = None
    agent: str | None = None
    cell: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        for name in ("at", "count", "until"):
            object.__setattr__(self, name, _plain(getattr(self, name)))
        if isinstance(self.rate, numbers.Real) and not isinstance(self.rate, (bool, np.bool_)):
            object.__setattr__(self, "rate", float(self.rate))
        if self.cell is not None and isinstance(self.cell, (list, tuple, np.ndarray)):
            object.__setattr__(self, "cell", tuple(_plain(v) for v in self.cell))

    def to_dict(self) -> dict[str, Any]:
        """The keys that are set, as in a TOML ``[[events]]`` table."""
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        data = {k: v for k, v in data.items() if v is not None}
        if "cell" in data:
            data["cell"] = list(data["cell"])
        return data


@dataclass(frozen=True, eq=False)
class Layout:
    """The parsed text map: what stands where, with agents and targets in reading order."""

    rows: int
    cols: int
    obstacles: np.ndarray  # bool (rows, cols)
    exit: tuple[int, int]
    agent_starts: tuple[tuple[int, int], ...]
    agent_types: tuple[str, ...]  # one per agent
    targets: tuple[tuple[int, int], ...]  # fixed and random, in reading order
    target_kinds: tuple[str, ...]  # one per target
    terrain: np.ndarray | None = None  # str (rows, cols): the terrain character of each cell, "" for none

    @property
    def types(self) -> tuple[str, ...]:
        """Distinct agent types in order of first appearance."""
        return tuple(dict.fromkeys(self.agent_types))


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
            layout = _map_lines(layout)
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
        object.__setattr__(self, "random_targets", {k: _plain(v) for k, v in self.random_targets.items()})
        object.__setattr__(self, "shaping", _number(self.shaping, "shaping"))
        for name in (
            "max_cycles",
            "layout_seed",
            "allow_stay",
            "partial_once",
            "exit_requires_clear",
            "num_layouts",
            "start_layout",
        ):
            object.__setattr__(self, name, _plain(getattr(self, name)))
        if isinstance(self.random_obstacles, numbers.Real) and not isinstance(self.random_obstacles, bool):
            object.__setattr__(self, "random_obstacles", float(self.random_obstacles))
        events = self.events
        if isinstance(events, (list, tuple)):
            events = tuple(_as_event(ev, k) for k, ev in enumerate(events))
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
            self, "agent_types", {str(t): _as_agent_type(v, str(t)) for t, v in self.agent_types.items()}
        )
        object.__setattr__(self, "hidden_targets", _plain(self.hidden_targets))
        self._validate()
        _validate_events(self)
        _ = self.parsed  # places random targets and checks reachability now
        _warn_idle_agent_types(self)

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
            known = _FIELD_NAMES | set(_DERIVATION_KEYS)
            named = ", ".join(name + _did_you_mean(name, known) for name in unknown)
            raise TypeError(f"Scenario.from_ascii() got unknown keyword(s): {named}")
        layout = _map_lines(text)
        rewards = fields.pop("rewards", None)
        if isinstance(rewards, Rewards):
            rewards = dataclasses.asdict(rewards)
        given_kinds = fields.pop("target_kinds", {})
        if isinstance(given_kinds, Mapping):
            _check_spawned_kinds(
                fields.get("events", ()), layout, given_kinds, fields.get("random_targets", {})
            )
        kinds, rewards_obj = _derive(
            layout,
            given_kinds=given_kinds,
            given_rewards=dict(rewards or {}),
            random_targets=fields.get("random_targets", {}),
            spawned=_spawned_kinds(fields.get("events", ())),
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
        where, text = _read_toml_source(source)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise ValueError(f"{where}: malformed TOML: {err}") from None
        return _scenario_from_mapping(data, where)

    def to_toml(self) -> str:
        """The scenario as TOML text with every field explicit."""
        import tomli_w

        data: dict[str, Any] = {
            "name": self.name,
            "layout": "\n".join(self.layout) + "\n",
        }
        for f in dataclasses.fields(self):
            if f.name in _TOML_TABLES:
                continue
            if getattr(self, f.name) is not None:  # TOML has no null: an omitted key is None
                data[f.name] = getattr(self, f.name)
        if self.random_targets:
            data["random_targets"] = dict(self.random_targets)
        data["targets"] = {k: _kind_to_toml(v) for k, v in self.target_kinds.items()}
        data["rewards"] = {
            "step": self.rewards.step,
            "bump": self.rewards.bump,
            "collision": self.rewards.collision,
            "exit": self.rewards.exit,
            "find": {t: dict(row) for t, row in self.rewards.find.items()},
        }
        # The capability fields are written only when set, so a scenario without them has the
        # TOML text (and the stored runs' digests) it had before they existed.
        if self.rewards.discover:
            data["rewards"]["discover"] = self.rewards.discover
        if self.hidden_targets:
            data["hidden_targets"] = True
        if self.terrain:
            data["terrain"] = dict(self.terrain)
        if self.agent_types:
            data["agents"] = {t: spec.to_dict() for t, spec in self.agent_types.items()}
        if self.events:
            data["events"] = [ev.to_dict() for ev in self.events]
        return tomli_w.dumps(data, multiline_strings=True)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed; an unknown field is a ``TypeError`` naming it."""
        unknown = sorted(set(changes) - _FIELD_NAMES)
        if unknown:
            named = ", ".join(name + _did_you_mean(name, _FIELD_NAMES) for name in unknown)
            raise TypeError(f"Scenario has no field(s): {named}")
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ derived data

    @cached_property
    def _base(self) -> tuple[Layout, np.ndarray]:
        """The map parsed and validated, with its fixed targets only, and its reachable cells."""
        return _parse_map(self)

    @cached_property
    def parsed(self) -> Layout:
        """The fixed layout: random obstacles, then random targets, drawn once with
        ``numpy.random.default_rng(layout_seed)``. In ``"per_episode"`` mode it is the
        representative layout that spaces and checks are built from, without random
        obstacles (a draw that fails does so at the reset that plays it)."""
        base, reach = self._base
        rng = np.random.default_rng(self.layout_seed)
        return _draw_layout(self, base, reach, rng, "", with_obstacles=self.layout_mode == "fixed")

    @cached_property
    def _layouts(self) -> dict[int, Layout]:
        return {}

    def __getstate__(self) -> dict[str, Any]:
        """Pickle the fields only: derived data (parsed layouts, built worlds) is rebuilt on use."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @cached_property
    def _worlds(self) -> dict[int, Any]:
        """The worlds built from this scenario's layouts, kept by ``hadq_env.core.world_at``."""
        return {}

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
            layouts[index] = _draw_layout(self, base, reach, rng, f" (layout {index})")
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
                for _ in range(1 if ev.at is not None else _count(ev)):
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

    # ------------------------------------------------------------------ validation

    def _validate(self) -> None:
        if not isinstance(self.max_cycles, int) or isinstance(self.max_cycles, bool) or self.max_cycles < 1:
            raise ValueError(f"max_cycles must be a positive integer, got {self.max_cycles!r}")
        if (
            not isinstance(self.layout_seed, int)
            or isinstance(self.layout_seed, bool)
            or self.layout_seed < 0
        ):
            raise ValueError(f"layout_seed must be a non-negative integer, got {self.layout_seed!r}")
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {self.name!r}")
        if self.joint_payout not in ("clear", "visit"):
            raise ValueError(f"joint_payout must be 'clear' or 'visit', got {self.joint_payout!r}")
        if self.reward_mode not in ("individual", "team"):
            raise ValueError(f"reward_mode must be 'individual' or 'team', got {self.reward_mode!r}")
        for name in ("allow_stay", "partial_once", "exit_requires_clear", "hidden_targets"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.layout_mode not in ("fixed", "per_episode"):
            raise ValueError(f"layout_mode must be 'fixed' or 'per_episode', got {self.layout_mode!r}")
        if self.num_layouts is not None:
            if not _is_int(self.num_layouts) or self.num_layouts < 1:
                raise ValueError(f"num_layouts must be a positive integer or None, got {self.num_layouts!r}")
            if self.layout_mode == "fixed":
                raise ValueError(
                    "num_layouts: needs layout_mode='per_episode' (a fixed layout has no level set)"
                )
        if not _is_int(self.start_layout) or self.start_layout < 0:
            raise ValueError(f"start_layout must be a non-negative integer, got {self.start_layout!r}")
        for ch, tname in self.terrain.items():
            if not isinstance(ch, str) or len(ch) != 1 or not _is_terrain_char(ch):
                raise ValueError(
                    f"terrain: {ch!r} cannot be a terrain character (one printable ASCII character that "
                    "is not a letter, a digit, '.', '#', '@' or a space)"
                )
            if not isinstance(tname, str) or not tname:
                raise ValueError(
                    f"terrain.{ch}: the terrain's name must be a non-empty string, got {tname!r}"
                )
        obstacles = self.random_obstacles
        if not isinstance(obstacles, float) or not 0.0 <= obstacles < 1.0:
            raise ValueError(f"random_obstacles must be a number in [0, 1), got {obstacles!r}")
        for kind, spec in self.target_kinds.items():
            if len(kind) != 1 or kind not in string.ascii_lowercase:
                raise ValueError(f"target kind {kind!r}: kinds are single lowercase letters")
            if isinstance(spec.needs, Mapping):
                continue  # checked when built; its types are checked against the map
            if not isinstance(spec.needs, int) or isinstance(spec.needs, bool) or spec.needs < 1:
                raise ValueError(
                    f"target kind {kind!r}: needs must be a positive integer, got {spec.needs!r}"
                )
            _validate_order(kind, spec)
        for kind, count in self.random_targets.items():
            if kind not in self.target_kinds:
                raise ValueError(f"random_targets: kind {kind!r} has no rule in target_kinds")
            if not _is_int(count) or count < 0:
                raise ValueError(
                    f"random_targets.{kind}: count must be a non-negative integer, got {count!r}"
                )


_FIELD_NAMES = frozenset(f.name for f in dataclasses.fields(Scenario))
_TOML_TABLES = (
    "name",
    "layout",
    "target_kinds",
    "rewards",
    "random_targets",
    "events",
    "terrain",
    "agent_types",
    "hidden_targets",
)


def _is_terrain_char(ch: str) -> bool:
    """One printable ASCII character that is not alphanumeric, ``.``, ``#``, ``@`` or a space."""
    return ch in string.punctuation and ch not in (OBSTACLE, FREE, EXIT)


def _as_agent_type(value: Any, t: str) -> AgentType:
    if isinstance(value, AgentType):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"agent_types.{t}: an AgentType or a table of its keys, got {type(value).__name__}")
    unknown = sorted(set(value) - {"passes", "sense_radius"})
    if unknown:
        raise ValueError(f"agent_types.{t}.{unknown[0]}: unknown key (keys: passes, sense_radius)")
    try:
        return AgentType(**dict(value))
    except ValueError as err:
        raise ValueError(f"agent_types.{t}: {err}") from None


def _did_you_mean(name: str, known: Iterable[str], *, quote: bool = False) -> str:
    """`` (did you mean max_cycles?)`` when a name of ``known`` is close to ``name``, else ""."""
    close = difflib.get_close_matches(name, sorted(known), n=1)
    if not close:
        return ""
    return f" (did you mean {close[0]!r}?)" if quote else f" (did you mean {close[0]}?)"


class IdleAgentTypeWarning(UserWarning):
    """A scenario has an agent type that clears no target kind: often a typo in the map (an
    uppercase ``X`` for the target ``x`` makes an agent ``X_0`` of a new type)."""


def idle_agent_types(scenario: Scenario, declared: Collection[str] = ()) -> tuple[str, ...]:
    """The agent types (those on the map; joiners are of these) in no target kind's
    ``clear_by``, except those declared in ``scenario.agent_types`` or in ``declared``: a type
    meant to clear nothing (a scout, a carrier) is declared on purpose. A scenario without
    target kinds has none (nothing to clear, so nothing is idle)."""
    if not scenario.target_kinds:
        return ()
    clearing = {t for spec in scenario.target_kinds.values() for t in spec.clear_by}
    skip = {*declared, *scenario.agent_types}
    return tuple(t for t in scenario.parsed.types if t not in clearing and t not in skip)


def _warn_idle_agent_types(scenario: Scenario, declared: Collection[str] = ()) -> None:
    """Warn, when a scenario is built, about its :func:`idle_agent_types`."""
    idle = idle_agent_types(scenario, declared)
    if idle:
        names = ", ".join(repr(t) for t in idle)
        warnings.warn(
            f"scenario {scenario.name!r}: agent type(s) {names} clear no target kind (no kind's "
            "clear_by names it); in the map an uppercase letter is an agent and a lowercase one a "
            "target: is it a typo?",
            IdleAgentTypeWarning,
            stacklevel=4,
        )


def _kind_to_toml(kind: TargetKind) -> dict[str, Any]:
    """A ``[targets.<kind>]`` table: ``clear_by`` and ``needs`` always, the others when set."""
    needs = dict(kind.needs) if isinstance(kind.needs, Mapping) else kind.needs
    table: dict[str, Any] = {"clear_by": list(kind.clear_by), "needs": needs}
    if kind.order:
        table["order"] = list(kind.order)
    if kind.within is not None:
        table["within"] = kind.within
    if kind.blocking:
        table["blocking"] = True
    return table


def _validate_order(kind: str, spec: TargetKind) -> None:
    """The keys of an ordered, timed or blocking kind, each error naming the kind and key."""
    for t in spec.order:
        if t not in spec.clear_by:
            raise ValueError(
                f"target kind {kind!r}: order names agent type {t!r}, "
                f"which is not in clear_by {list(spec.clear_by)}"
            )
    if spec.order and spec.needs != len(spec.order):
        raise ValueError(
            f"target kind {kind!r}: needs={spec.needs} but order has {len(spec.order)} visits; "
            "they must be equal (leave needs out to derive it)"
        )
    within = spec.within
    if within is not None and (not _is_int(within) or within < 1):
        raise ValueError(f"target kind {kind!r}: within must be an integer >= 1 or None, got {within!r}")
    if not isinstance(spec.blocking, bool):
        raise ValueError(f"target kind {kind!r}: blocking must be true or false, got {spec.blocking!r}")


# ---------------------------------------------------------------------- helpers


def _plain(value: Any) -> Any:
    """NumPy integers and booleans (from a sweep, say) as Python ones, so that validation
    accepts them and TOML can write them; anything else unchanged, for validation to judge."""
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return int(value)
    return value


def _number(value: Any, where: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{where} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{where} must be finite, got {value!r}")
    return float(value)


def _map_lines(text: str) -> tuple[str, ...]:
    """Split a text map into rows, dropping blank leading/trailing lines, trailing whitespace
    and indentation common to all rows. Trailing whitespace that leaves a row shorter than
    the others is an error naming the row and the character (it was meant as a cell)."""
    raw = str(text).splitlines()
    while raw and not raw[0].strip():
        raw.pop(0)
    while raw and not raw[-1].strip():
        raw.pop()
    if not raw:
        raise ValueError("map: the map is empty")
    lines = [line.rstrip() for line in raw]
    indent = min(len(line) - len(line.lstrip()) for line in lines)
    rows = tuple(line[indent:] for line in lines)
    width = max(len(row) for row in rows)
    for r, (row, line) in enumerate(zip(rows, raw, strict=True)):
        tail = line[indent + len(row) :]
        if len(row) < width and tail:
            raise ValueError(
                f"map row {r}, column {len(row)}: trailing whitespace {tail[0]!r} is not a map "
                f"character, and without it the row is shorter than the others (use '.' for a free cell)"
            )
    return rows


def _scan(layout: tuple[str, ...]) -> tuple[list[str], list[str]]:
    """Agent types (one per start cell) and target kinds present on a map, reading order."""
    agents, kinds = [], []
    for row in layout:
        for ch in row:
            if ch in string.ascii_uppercase:
                agents.append(ch)
            elif ch in string.ascii_lowercase:
                kinds.append(ch)
    return agents, kinds


def _derive(
    layout: tuple[str, ...],
    *,
    given_kinds: Mapping[str, Any],
    given_rewards: Mapping[str, Any],
    random_targets: Mapping[str, int],
    spawned: tuple[str, ...] = (),
    rule: str,
    own_reward: float,
    partial_reward: float,
    joint_reward: float,
    homogeneous_reward: float,
) -> tuple[dict[str, TargetKind], Rewards]:
    """Fill in kinds and find-rewards that are not given, by the from_ascii rules."""
    if rule not in ("heterogeneous", "homogeneous"):
        raise ValueError(f"rule must be 'heterogeneous' or 'homogeneous', got {rule!r}")
    own_reward = _number(own_reward, "own_reward")
    partial_reward = _number(partial_reward, "partial_reward")
    joint_reward = _number(joint_reward, "joint_reward")
    homogeneous_reward = _number(homogeneous_reward, "homogeneous_reward")
    agent_list, kind_list = _scan(layout)
    types = list(dict.fromkeys(agent_list))
    kinds: dict[str, TargetKind] = {}
    for k, v in dict(given_kinds).items():
        kinds[str(k)] = v if isinstance(v, TargetKind) else TargetKind(**dict(v))
    present = list(dict.fromkeys([*kind_list, *random_targets, *spawned, *kinds]))
    derived_find: dict[str, dict[str, float]] = {t: {} for t in types}
    for k in present:
        own_type = k.upper()
        if k not in kinds:
            if own_type not in types:
                kinds[k] = TargetKind(tuple(types), needs=2)
            elif rule == "homogeneous":
                kinds[k] = TargetKind(tuple(types))
            else:
                kinds[k] = TargetKind((own_type,))
        # Rewards follow the kind's rule (given or derived), so a given kind with an unusual
        # clear_by still pays partial help to the types that cannot clear it.
        spec = kinds[k]
        for t in types:
            if t not in spec.clear_by:
                value = partial_reward
            elif isinstance(spec.total_needs, int) and spec.total_needs >= 2:  # a bad needs is reported later
                value = joint_reward
            elif rule == "homogeneous":
                value = homogeneous_reward
            else:
                value = own_reward
            derived_find[t][k] = value
    rewards = dict(given_rewards)
    given_find = rewards.pop("find", {}) or {}
    for t, row in dict(given_find).items():
        derived_find.setdefault(str(t), {}).update(dict(row))
    return kinds, Rewards(**rewards, find=derived_find)


def _spawned_kinds(events: Any) -> tuple[str, ...]:
    """The target kinds that ``spawn`` events bring, so that their rules and rewards are
    derived like those of the kinds on the map (bad events are reported later)."""
    return tuple(kind for _, kind in _spawns(events))


def _check_spawned_kinds(
    events: Any, layout: tuple[str, ...], given_kinds: Mapping[str, Any], random_targets: Any
) -> None:
    """A spawned kind must be known before rules are derived for it: on the map, among the
    random targets, declared in ``target_kinds`` or an agent type's own kind (``h`` for
    ``H``). Otherwise a typo (``"q"`` for ``"h"``) would become a new joint kind."""
    agent_list, kind_list = _scan(layout)
    randoms = list(random_targets) if isinstance(random_targets, Mapping) else []
    known = dict.fromkeys([*kind_list, *randoms, *map(str, given_kinds), *(t.lower() for t in agent_list)])
    for k, kind in _spawns(events):
        if kind not in known:
            choices = ", ".join(repr(x) for x in sorted(known))
            raise ValueError(
                f"events[{k}].target: spawn of unknown target kind {kind!r}: not on the map, not "
                f"declared in target_kinds and no agent type's own kind (did you mean one of {choices}? "
                "A new kind must be declared in target_kinds)"
            )


def _spawns(events: Any) -> list[tuple[int, str]]:
    """(index, kind) of every ``spawn`` event whose target is a lowercase letter."""
    kinds = []
    for k, ev in enumerate(events if isinstance(events, (list, tuple)) else ()):
        target = (
            ev.target if isinstance(ev, WorldEvent) else ev.get("target") if isinstance(ev, Mapping) else None
        )
        kind = ev.kind if isinstance(ev, WorldEvent) else ev.get("kind") if isinstance(ev, Mapping) else None
        if (
            kind == "spawn"
            and isinstance(target, str)
            and len(target) == 1
            and target in string.ascii_lowercase
        ):
            kinds.append((k, target))
    return kinds


def _parse_map(scn: Scenario) -> tuple[Layout, np.ndarray]:
    layout = scn.layout
    if not layout:
        raise ValueError("map: the map is empty")
    width = len(layout[0])
    for r, row in enumerate(layout):
        if len(row) != width:
            raise ValueError(f"map row {r}: ragged rows, length {len(row)} but row 0 has length {width}")
    allowed = set(OBSTACLE + FREE + EXIT + string.ascii_letters) | set(scn.terrain)
    obstacles = np.zeros((len(layout), width), dtype=bool)
    terrain = np.full((len(layout), width), "", dtype="<U1")
    exits, starts, types, targets, tkinds = [], [], [], [], []
    for r, row in enumerate(layout):
        for c, ch in enumerate(row):
            if ch not in allowed:
                raise ValueError(
                    f"map row {r}, column {c}: unknown map character {ch!r} "
                    "(use '#', '.', '@', an uppercase agent type or a lowercase target kind)"
                )
            if ch == OBSTACLE:
                obstacles[r, c] = True
            elif ch in scn.terrain:
                terrain[r, c] = ch
            elif ch == EXIT:
                exits.append((r, c))
            elif ch in string.ascii_uppercase:
                starts.append((r, c))
                types.append(ch)
            elif ch in string.ascii_lowercase:
                targets.append((r, c))
                tkinds.append(ch)
    if not exits:
        raise ValueError("map: no exit ('@')")
    if len(exits) > 1:
        raise ValueError(f"map: several exits ('@') at {exits}; a scenario has exactly one")
    if not starts:
        raise ValueError("map: no agent (an uppercase letter marks an agent's start cell)")
    type_set = set(types)
    for t, capability in scn.agent_types.items():
        if t not in type_set:
            raise ValueError(f"agent_types: unknown agent type {t!r} (types on the map: {sorted(type_set)})")
        for ch in capability.passes:
            if ch != OBSTACLE and ch not in scn.terrain:
                declared = ", ".join(repr(x) for x in sorted(scn.terrain)) or "none"
                raise ValueError(
                    f"agent_types.{t}.passes: {ch!r} is neither '#' nor a terrain character "
                    f"(declared in terrain: {declared})"
                )
    for k in dict.fromkeys(tkinds):
        if k not in scn.target_kinds:
            where = targets[tkinds.index(k)]
            raise ValueError(
                f"map row {where[0]}, column {where[1]}: target kind {k!r} has no rule in target_kinds"
            )
    for k, spec in scn.target_kinds.items():
        if isinstance(spec.needs, Mapping):
            every = [*types, *_joiner_types(scn, type_set)]
            for t, count in spec.needs.items():
                if t not in type_set:
                    raise ValueError(
                        f"target kind {k!r}: needs names agent type {t!r}, which is not on the map"
                    )
                if count > every.count(t):
                    raise ValueError(
                        f"target kind {k!r}: needs.{t}={count} but the map and its joiners have only "
                        f"{every.count(t)} agent(s) of type {t!r}"
                    )
        if not spec.clear_by:
            raise ValueError(f"target kind {k!r}: clear_by names no agent type")
        for t in spec.clear_by:
            if t not in type_set:
                raise ValueError(
                    f"target kind {k!r}: clear_by names agent type {t!r}, which is not on the map"
                )
        every = [*types, *_joiner_types(scn, type_set)]  # every agent that can ever be on the grid
        for t in dict.fromkeys(spec.order):
            wanted, have = spec.order.count(t), every.count(t)
            if wanted > have:
                raise ValueError(
                    f"target kind {k!r}: order needs {wanted} distinct agent(s) of type {t!r} "
                    f"but the map and its joiners have only {have}"
                )
        able = sum(1 for t in every if t in spec.clear_by)
        if spec.total_needs > able:
            raise ValueError(
                f"target kind {k!r}: needs={spec.total_needs} but only {able} agent(s) on the map can "
                "clear it (joiners included)"
            )
    for atype, find_row in scn.rewards.find.items():
        if atype not in type_set:
            raise ValueError(
                f"rewards.find: unknown agent type {atype!r} (types on the map: {sorted(type_set)})"
            )
        for k in find_row:
            if k not in scn.target_kinds:
                raise ValueError(f"rewards.find.{atype}: unknown target kind {k!r}")
    # Every type needs a reward on every kind, even one not on this map, so that a TOML file
    # (which derives missing rewards) reads back exactly this scenario.
    for t in dict.fromkeys(types):
        for k in scn.target_kinds:
            if k not in scn.rewards.find.get(t, {}):
                raise ValueError(f"rewards.find.{t}.{k}: no reward given for agent type {t!r} on kind {k!r}")

    rows, cols = obstacles.shape
    reach = _reachable(obstacles, starts, None if scn.exit_requires_clear else exits[0])
    base = Layout(
        rows=rows,
        cols=cols,
        obstacles=obstacles,
        exit=exits[0],
        agent_starts=tuple(starts),
        agent_types=tuple(types),
        targets=tuple(targets),
        target_kinds=tuple(tkinds),
        terrain=terrain if scn.terrain else None,
    )
    return base, reach


def _draw_layout(
    scn: Scenario,
    base: Layout,
    reach: np.ndarray,
    rng: np.random.Generator,
    which: str,
    with_obstacles: bool = True,
) -> Layout:
    """Random obstacles (redrawn until every target and the exit stay reachable), then random
    targets on free reachable cells, both from ``rng``; then the reachability checks."""
    obstacles = base.obstacles
    starts = list(base.agent_starts)
    exit_cell = base.exit
    through = None if scn.exit_requires_clear else exit_cell
    targets, tkinds = list(base.targets), list(base.target_kinds)
    rows, cols = base.rows, base.cols
    if scn.typed:
        return _draw_typed_layout(scn, base, rng, which, with_obstacles)
    if scn.random_obstacles > 0 and with_obstacles:
        kept = set(starts) | set(targets) | {exit_cell} | _event_cells(scn)
        candidates = [
            (r, c) for r in range(rows) for c in range(cols) if not obstacles[r, c] and (r, c) not in kept
        ]
        count = int(scn.random_obstacles * len(candidates))
        for _ in range(MAX_OBSTACLE_DRAWS):
            drawn = obstacles.copy()
            for idx in rng.choice(len(candidates), size=count, replace=False):
                drawn[candidates[int(idx)]] = True
            new_reach = _reachable(drawn, starts, through)
            if new_reach[exit_cell] and all(new_reach[cell] for cell in targets):
                obstacles, reach = drawn, new_reach
                break
        else:
            raise ValueError(
                f"random_obstacles: no draw{which} keeps every target and the exit reachable "
                f"after {MAX_OBSTACLE_DRAWS} tries; lower random_obstacles"
            )
    total_random = sum(scn.random_targets.values())
    if total_random:
        taken = set(starts) | set(targets) | {exit_cell}
        free = [
            (r, c)
            for r in range(rows)
            for c in range(cols)
            if not obstacles[r, c] and (r, c) not in taken and reach[r, c]
        ]
        if total_random > len(free):
            raise ValueError(
                f"random_targets: {total_random} random targets but only {len(free)} free reachable cells"
                + which
            )
        cells = rng.choice(len(free), size=total_random, replace=False)
        kinds_drawn = [k for k in sorted(scn.random_targets) for _ in range(scn.random_targets[k])]
        for idx, k in zip(cells, kinds_drawn, strict=True):
            targets.append(free[int(idx)])
            tkinds.append(k)
        order = sorted(range(len(targets)), key=lambda i: targets[i])
        targets = [targets[i] for i in order]
        tkinds = [tkinds[i] for i in order]
    if not reach[exit_cell]:
        raise ValueError(
            f"map: the exit at row {exit_cell[0]}, column {exit_cell[1]} is unreachable from every start"
        )
    for (r, c), k in zip(targets, tkinds, strict=True):
        if not reach[r, c]:
            raise ValueError(f"map row {r}, column {c}: target {k!r} is unreachable from every start")
    return dataclasses.replace(base, obstacles=obstacles, targets=tuple(targets), target_kinds=tuple(tkinds))


def _draw_typed_layout(
    scn: Scenario, base: Layout, rng: np.random.Generator, which: str, with_obstacles: bool
) -> Layout:
    """:func:`_draw_layout` with terrain or agent types: random obstacles and random targets on
    plain free cells only, each check per type (:func:`_typed_problem`); random targets drawn
    kind by kind (alphabetical), each among the cells enough of its clearing agents reach."""
    obstacles = base.obstacles
    terrain = base.terrain if base.terrain is not None else np.full(obstacles.shape, "", "<U1")
    targets, tkinds = list(base.targets), list(base.target_kinds)
    rows, cols = base.rows, base.cols
    plain = [(r, c) for r in range(rows) for c in range(cols) if not obstacles[r, c] and not terrain[r, c]]
    if scn.random_obstacles > 0 and with_obstacles:
        kept = set(base.agent_starts) | set(targets) | {base.exit} | _event_cells(scn)
        candidates = [cell for cell in plain if cell not in kept]
        count = int(scn.random_obstacles * len(candidates))
        for _ in range(MAX_OBSTACLE_DRAWS):
            drawn = obstacles.copy()
            for idx in rng.choice(len(candidates), size=count, replace=False):
                drawn[candidates[int(idx)]] = True
            if _typed_problem(scn, base, drawn, targets, tkinds) is None:
                obstacles = drawn
                break
        else:
            raise ValueError(
                f"random_obstacles: no draw{which} keeps every target reachable by the agents that clear "
                f"it and the exit by every agent type after {MAX_OBSTACLE_DRAWS} tries; "
                "lower random_obstacles"
            )
    if sum(scn.random_targets.values()):
        reach = _reach_by_agent(scn, base, obstacles)
        taken = set(base.agent_starts) | set(targets) | {base.exit}
        for k in sorted(scn.random_targets):
            count = scn.random_targets[k]
            if not count:
                continue
            spec = scn.target_kinds[k]
            free = [
                cell
                for cell in plain
                if not obstacles[cell] and cell not in taken and _enough_reach(scn, base, spec, reach, cell)
            ]
            if count > len(free):
                raise ValueError(
                    f"random_targets.{k}: {count} random targets but only {len(free)} free cells that enough "
                    f"of the agents clearing {k!r} can reach{which}"
                )
            for idx in rng.choice(len(free), size=count, replace=False):
                targets.append(free[int(idx)])
                tkinds.append(k)
                taken.add(free[int(idx)])
        order = sorted(range(len(targets)), key=lambda i: targets[i])
        targets = [targets[i] for i in order]
        tkinds = [tkinds[i] for i in order]
    problem = _typed_problem(scn, base, obstacles, targets, tkinds)
    if problem is not None:
        raise ValueError(problem + which)
    return dataclasses.replace(base, obstacles=obstacles, targets=tuple(targets), target_kinds=tuple(tkinds))


def _agent_sources(scn: Scenario, base: Layout, obstacles: np.ndarray) -> list[tuple[str, tuple[int, int]]]:
    """(type, cell) of every agent that can ever be on the grid: the map's agents at their
    starts, then each possible joiner at its entry cell (one on a wall is left out: it waits
    until an ``open`` frees its cell)."""
    sources = list(zip(base.agent_types, base.agent_starts, strict=True))
    for ev in scn.events:
        if ev.kind != "join" or ev.agent_type not in base.agent_types:
            continue
        cell = ev.cell if ev.cell is not None else base.agent_starts[base.agent_types.index(ev.agent_type)]
        if obstacles[cell] and OBSTACLE not in scn.passes(ev.agent_type):
            continue
        sources.extend([(ev.agent_type, cell)] * (1 if ev.at is not None else _count(ev)))
    return sources


def passable(scn: Scenario, agent_type: str, obstacles: np.ndarray, terrain: np.ndarray | None) -> np.ndarray:
    """bool (rows, cols): the cells agents of ``agent_type`` may enter: free cells, the terrain
    characters it passes, and obstacles if it passes ``"#"`` (the border never)."""
    passes = scn.passes(agent_type)
    cells = np.ones(obstacles.shape, bool) if OBSTACLE in passes else ~obstacles
    if terrain is not None:
        cells &= (terrain == "") | np.isin(terrain, [ch for ch in passes if ch != OBSTACLE])
    return cells


def _reach_by_agent(scn: Scenario, base: Layout, obstacles: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Per agent that can ever be on the grid, its type and the cells it can walk to through
    the cells its type passes (paths do not pass the open exit, as in :func:`_reachable`)."""
    through = None if scn.exit_requires_clear else base.exit
    grids: dict[str, np.ndarray] = {}
    cache: dict[tuple[str, tuple[int, int]], np.ndarray] = {}
    result = []
    for t, cell in _agent_sources(scn, base, obstacles):
        if (t, cell) not in cache:
            if t not in grids:
                grids[t] = ~passable(scn, t, obstacles, base.terrain)
            cache[(t, cell)] = _reachable(grids[t], [cell], through)
        result.append((t, cache[(t, cell)]))
    return result


def _enough_reach(
    scn: Scenario, base: Layout, spec: TargetKind, reach: list[tuple[str, np.ndarray]], cell: tuple[int, int]
) -> bool:
    """Whether as many distinct agents of the kind's clearing types reach ``cell`` as it needs
    (per type for a ``needs`` mapping or an ``order``, in all otherwise)."""
    needs = spec.needs
    if isinstance(needs, Mapping) or spec.order:
        per_type = needs if isinstance(needs, Mapping) else {t: spec.order.count(t) for t in spec.order}
        return all(sum(1 for t, r in reach if t == ty and r[cell]) >= n for ty, n in per_type.items())
    return sum(1 for t, r in reach if t in spec.clear_by and r[cell]) >= needs


def _typed_problem(
    scn: Scenario,
    base: Layout,
    obstacles: np.ndarray,
    targets: list[tuple[int, int]],
    tkinds: list[str],
) -> str | None:
    """What breaks the per-type reachability rule on this layout, or None: every target reached
    by as many distinct agents of its clearing types as it needs, the exit by some agent of
    each type. Rubble (a blocking target) counts as passable."""
    reach = _reach_by_agent(scn, base, obstacles)
    er, ec = base.exit
    for t in base.types:
        if not any(r[base.exit] for ty, r in reach if ty == t):
            return f"map: the exit at row {er}, column {ec} is unreachable for every agent of type {t!r}"
    for (r, c), k in zip(targets, tkinds, strict=True):
        spec = scn.target_kinds[k]
        if not _enough_reach(scn, base, spec, reach, (r, c)):
            return (
                f"map row {r}, column {c}: target {k!r} cannot be reached by enough of the agents that clear "
                f"it (needs {dict(spec.needs) if isinstance(spec.needs, Mapping) else spec.total_needs} "
                f"of types {list(spec.clear_by)}, through the cells each type passes)"
            )
    return None


def _event_cells(scn: Scenario) -> set[tuple[int, int]]:
    """Fixed cells of ``spawn`` and ``join`` events: random obstacles never cover them."""
    return {ev.cell for ev in scn.events if ev.cell is not None and ev.kind in ("spawn", "join")}


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _count(ev: WorldEvent) -> int:
    return ev.count if _is_int(ev.count) and ev.count is not None and ev.count > 0 else 0


_EVENT_KEYS = frozenset(f.name for f in dataclasses.fields(WorldEvent))
_KIND_KEYS = {
    "spawn": {"target", "cell"},
    "debris": {"cell"},
    "open": {"cell"},
    "join": {"agent_type", "cell"},
    "leave": {"agent"},
}


def _as_event(value: Any, k: int) -> WorldEvent:
    if isinstance(value, WorldEvent):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(
            f"events[{k}]: an event is a WorldEvent or a table of keys, got {type(value).__name__}"
        )
    unknown = sorted(set(value) - _EVENT_KEYS)
    if unknown:
        raise ValueError(f"events[{k}].{unknown[0]}: unknown key (keys: {', '.join(sorted(_EVENT_KEYS))})")
    if "kind" not in value:
        raise ValueError(f"events[{k}].kind: missing (one of {', '.join(EVENT_KINDS)})")
    return WorldEvent(**dict(value))


def _joiner_types(scn: Scenario, known: set[str]) -> list[str]:
    """The type of every agent a ``join`` event can bring (one per possible firing)."""
    return [
        ev.agent_type
        for ev in scn.events
        if ev.kind == "join" and ev.agent_type in known
        for _ in range(ev.count if ev.rate is not None and isinstance(ev.count, int) else 1)
    ]


def _validate_events(scn: Scenario) -> None:
    """Every event's keys, named ``events[k].key`` in errors."""
    p = scn._base[0]
    types = p.types
    for k, ev in enumerate(scn.events):
        where = f"events[{k}]"
        if ev.kind not in EVENT_KINDS:
            raise ValueError(f"{where}.kind: unknown kind {ev.kind!r} (use {', '.join(EVENT_KINDS)})")
        for key in ("target", "agent_type", "agent", "cell"):
            if getattr(ev, key) is not None and key not in _KIND_KEYS[ev.kind]:
                raise ValueError(f"{where}.{key}: not a key of a {ev.kind!r} event")
        if (ev.at is None) == (ev.rate is None):
            raise ValueError(
                f"{where}: give exactly one of 'at' (a step) and 'rate' (a probability per step)"
            )
        if ev.at is not None:
            if not _is_int(ev.at) or ev.at < 0:
                raise ValueError(f"{where}.at: must be a non-negative integer (a step), got {ev.at!r}")
            if ev.count is not None or ev.until is not None:
                key = "count" if ev.count is not None else "until"
                raise ValueError(f"{where}.{key}: only with 'rate' (an 'at' event fires once)")
            if ev.kind == "leave" and ev.at == 0:
                raise ValueError(f"{where}.at: a 'leave' cannot fire at reset (at=0)")
        else:
            rate = ev.rate
            if not isinstance(rate, float) or not 0.0 <= rate <= 1.0:
                raise ValueError(f"{where}.rate: must be a number in [0, 1], got {rate!r}")
            if ev.count is None:
                raise ValueError(f"{where}.count: required with 'rate' (at most this many times)")
            if not _is_int(ev.count) or ev.count < 1:
                raise ValueError(f"{where}.count: must be a positive integer, got {ev.count!r}")
            if ev.until is not None and (not _is_int(ev.until) or ev.until < 1):
                raise ValueError(f"{where}.until: must be a positive integer (a step), got {ev.until!r}")
        if ev.cell is not None:
            cell = ev.cell
            if not isinstance(cell, tuple) or len(cell) != 2 or not all(_is_int(v) for v in cell):
                raise ValueError(f"{where}.cell: must be [row, col], got {cell!r}")
            if not (0 <= cell[0] < p.rows and 0 <= cell[1] < p.cols):
                raise ValueError(f"{where}.cell: {list(cell)} is outside the {p.rows} x {p.cols} grid")
            if p.terrain is not None and p.terrain[cell]:
                ch = str(p.terrain[cell])
                raise ValueError(
                    f"{where}.cell: {list(cell)} is terrain {ch!r} ({scn.terrain[ch]}); "
                    "events use plain cells"
                )
        if ev.kind == "spawn":
            if ev.target is None:
                raise ValueError(f"{where}.target: required for 'spawn' (the target kind)")
            if ev.target not in scn.target_kinds:
                raise ValueError(
                    f"{where}.target: unknown target kind {ev.target!r} (kinds: {', '.join(scn.kinds)})"
                )
            entries = {*p.agent_starts, p.exit, *(e.cell for e in scn.events if e.kind == "join")}
            if scn.target_kinds[ev.target].blocking and ev.cell is not None and ev.cell in entries:
                raise ValueError(
                    f"{where}.cell: blocking kind {ev.target!r} cannot spawn on {list(ev.cell)}, "
                    "an agent's start or entry cell or the exit"
                )
        if ev.kind == "join":
            if ev.agent_type is None:
                raise ValueError(f"{where}.agent_type: required for 'join'")
            if ev.agent_type not in types:
                known = ", ".join(types)
                raise ValueError(
                    f"{where}.agent_type: unknown agent type {ev.agent_type!r} (types on the map: {known})"
                )
        if ev.kind == "leave":
            if ev.agent is None:
                raise ValueError(f"{where}.agent: required for 'leave' (an agent id or a type)")
            if ev.agent not in types and ev.agent not in scn.agent_ids:
                raise ValueError(
                    f"{where}.agent: {ev.agent!r} can never exist (agents: {', '.join(scn.agent_ids)})"
                )


def _reachable(
    obstacles: np.ndarray, starts: list[tuple[int, int]], exit_cell: tuple[int, int] | None
) -> np.ndarray:
    """Cells some agent can walk to. Agents leave at an open exit, so paths do not pass it;
    ``exit_cell=None`` (``exit_requires_clear``: a free cell while targets remain) lets them."""
    rows, cols = obstacles.shape
    seen = np.zeros_like(obstacles)
    queue = deque(starts)
    for s in starts:
        seen[s] = True
    while queue:
        r, c = queue.popleft()
        if (r, c) == exit_cell:
            continue
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < rows and 0 <= nc < cols and not obstacles[nr, nc] and not seen[nr, nc]:
                seen[nr, nc] = True
                queue.append((nr, nc))
    return seen


def _read_toml_source(source: str | Path) -> tuple[str, str]:
    """(where, text): a path is read; a string is a path if it is one line that names a
    ``.toml`` file or an existing file or has no '=' (paths like ``runs/seed=3/s.toml`` from
    sweep tools contain '='), otherwise TOML text."""
    if isinstance(source, Path) or (
        "\n" not in source and (source.endswith(".toml") or "=" not in source or Path(source).is_file())
    ):
        path = Path(source)
        try:
            return str(path), path.read_text(encoding="utf-8")
        except OSError as err:
            raise ValueError(f"{path}: cannot read scenario file: {err.strerror}") from None
    return "<toml text>", source


def _scenario_from_mapping(data: Mapping[str, Any], where: str) -> Scenario:
    data = dict(data)
    known = _FIELD_NAMES - {"target_kinds", "agent_types"} | {"targets", "agents", *_DERIVATION_KEYS}
    for key in data:
        if key not in known:
            raise ValueError(f"{where}: unknown key {key!r}{_did_you_mean(key, known, quote=True)}")
    if "layout" not in data:
        raise ValueError(f"{where}: missing key 'layout' (the text map)")
    layout = data.pop("layout")
    if isinstance(layout, list) and all(isinstance(r, str) for r in layout):
        layout = "\n".join(layout)
    if not isinstance(layout, str):
        raise ValueError(f"{where}: key 'layout' must be a string or a list of strings")
    derivation = {k: data.pop(k) for k in _DERIVATION_KEYS if k in data}
    targets = data.pop("targets", {})
    if not isinstance(targets, dict):
        raise ValueError(f"{where}: key 'targets' must be a table of [targets.<kind>] tables")
    kinds: dict[str, TargetKind] = {}
    for kind, spec in targets.items():
        if not isinstance(spec, dict):
            raise ValueError(f"{where}: key 'targets.{kind}' must be a table")
        kind_keys = {"clear_by", "needs", "order", "within", "blocking"}
        extra = sorted(set(spec) - kind_keys)
        if extra:
            hint = _did_you_mean(extra[0], kind_keys, quote=True)
            raise ValueError(f"{where}: unknown key 'targets.{kind}.{extra[0]}'{hint}")
        per_type = isinstance(spec.get("needs"), dict)
        if "clear_by" not in spec and not per_type:
            raise ValueError(f"{where}: missing key 'targets.{kind}.clear_by'")
        for key in ("clear_by", "order"):
            value = spec.get(key, [])
            if not isinstance(value, list) or not all(isinstance(t, str) for t in value):
                raise ValueError(f"{where}: key 'targets.{kind}.{key}' must be a list of agent types")
        order = tuple(spec.get("order", ()))
        needs = spec.get("needs", len(order) or 1)
        if per_type:
            for t, count in needs.items():
                if not _is_int(count) or count < 1:
                    raise ValueError(
                        f"{where}: key 'targets.{kind}.needs.{t}' must be a positive integer, got {count!r}"
                    )
        elif not _is_int(needs) or needs < 1:
            raise ValueError(
                f"{where}: key 'targets.{kind}.needs' must be a positive integer or a table of "
                f"type = count, got {needs!r}"
            )
        within = spec.get("within")
        if within is not None and (not _is_int(within) or within < 1):
            raise ValueError(f"{where}: key 'targets.{kind}.within' must be an integer >= 1, got {within!r}")
        blocking = spec.get("blocking", False)
        if not isinstance(blocking, bool):
            raise ValueError(
                f"{where}: key 'targets.{kind}.blocking' must be true or false, got {blocking!r}"
            )
        clear_by = tuple(spec["clear_by"]) if "clear_by" in spec else _DERIVED_CLEAR_BY
        try:
            kinds[kind] = TargetKind(clear_by, needs, order=order, within=within, blocking=blocking)
        except ValueError as err:
            raise ValueError(f"{where}: key 'targets.{kind}': {err}") from None
    agents = data.pop("agents", {})
    if not isinstance(agents, dict) or not all(isinstance(v, dict) for v in agents.values()):
        raise ValueError(f"{where}: key 'agents' must be a table of [agents.<type>] tables")
    if agents:
        data["agent_types"] = agents
    if "terrain" in data and not isinstance(data["terrain"], dict):
        raise ValueError(f"{where}: key 'terrain' must be a table of character = name")
    rewards = data.pop("rewards", {})
    if not isinstance(rewards, dict):
        raise ValueError(f"{where}: key 'rewards' must be a table")
    reward_keys = {"step", "bump", "collision", "exit", "find", "discover"}
    for key in rewards:
        if key not in reward_keys:
            raise ValueError(
                f"{where}: unknown key 'rewards.{key}'{_did_you_mean(key, reward_keys, quote=True)}"
            )
    if not isinstance(rewards.get("find", {}), dict):
        raise ValueError(f"{where}: key 'rewards.find' must be a table of [rewards.find.<type>] tables")
    for t, row in rewards.get("find", {}).items():
        if not isinstance(row, dict):
            raise ValueError(f"{where}: key 'rewards.find.{t}' must be a table of kind = reward")
    if "random_targets" in data and not isinstance(data["random_targets"], dict):
        raise ValueError(f"{where}: key 'random_targets' must be a table of kind = count")
    try:
        return Scenario.from_ascii(layout, **derivation, target_kinds=kinds, rewards=rewards, **data)
    except (ValueError, TypeError) as err:
        raise ValueError(f"{where}: {err}") from None
