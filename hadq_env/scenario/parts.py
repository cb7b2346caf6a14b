"""The parts a :class:`~hadq_env.scenario.Scenario` is made of: target kinds, agent types,
rewards, world events and the parsed map (:class:`Layout`), each frozen and hashable, with the
map's characters and the value coercions the parts and the scenario share."""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Literal

import numpy as np

from hadq_env._checks import is_int

__all__ = [
    "DERIVED_CLEAR_BY",
    "EVENT_KINDS",
    "EXIT",
    "FREE",
    "OBSTACLE",
    "AgentType",
    "DerivationRule",
    "JointPayout",
    "Layout",
    "LayoutMode",
    "RewardMode",
    "Rewards",
    "TargetKind",
    "TypeCounts",
    "WorldEvent",
    "event_count",
    "number",
    "plain",
]

OBSTACLE = "#"
FREE = "."
EXIT = "@"

JointPayout = Literal["clear", "visit"]
LayoutMode = Literal["fixed", "per_episode"]
EVENT_KINDS = ("spawn", "debris", "open", "join", "leave")
RewardMode = Literal["individual", "team"]
DerivationRule = Literal["heterogeneous", "homogeneous"]

_DERIVED_NEEDS: Any = object()  # ``needs`` not given: ``len(order)``, else 1

DERIVED_CLEAR_BY: Any = object()  # ``clear_by`` not given: the keys of a ``needs`` mapping


class TypeCounts(Mapping[str, int]):
    """A read-only mapping agent type -> count (a ``needs`` per type), kept in sorted key
    order and hashed as its sorted items, so that a :class:`TargetKind` holding it (and the
    :class:`Scenario` holding that) stays hashable."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, int]) -> None:
        self._items = dict(sorted((str(k), plain(v)) for k, v in items.items()))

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

    clear_by: tuple[str, ...] = DERIVED_CLEAR_BY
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
                if not is_int(count) or count < 1:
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
            if given is not DERIVED_CLEAR_BY and (isinstance(given, str) or sorted(given) != list(needs)):
                raise ValueError(f"clear_by {given!r} must be the types of needs {list(needs)} (or left out)")
            object.__setattr__(self, "clear_by", tuple(needs))  # in the sorted order of needs
        elif self.clear_by is DERIVED_CLEAR_BY:
            object.__setattr__(self, "clear_by", ())  # reported by the scenario: clears nobody
        object.__setattr__(self, "clear_by", tuple(self.clear_by))
        if self.needs is _DERIVED_NEEDS:
            object.__setattr__(self, "needs", len(self.order) or 1)
        object.__setattr__(self, "needs", plain(self.needs))
        object.__setattr__(self, "within", plain(self.within))
        object.__setattr__(self, "blocking", plain(self.blocking))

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
        radius = plain(self.sense_radius)
        if radius is not None and (not is_int(radius) or radius < 0):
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
            object.__setattr__(self, name, number(getattr(self, name), f"rewards.{name}"))
        find = {
            str(t): {str(k): number(v, f"rewards.find.{t}.{k}") for k, v in row.items()}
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
            object.__setattr__(self, name, plain(getattr(self, name)))
        if isinstance(self.rate, numbers.Real) and not isinstance(self.rate, (bool, np.bool_)):
            object.__setattr__(self, "rate", float(self.rate))
        if self.cell is not None and isinstance(self.cell, (list, tuple, np.ndarray)):
            object.__setattr__(self, "cell", tuple(plain(v) for v in self.cell))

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


def plain(value: Any) -> Any:
    """NumPy integers and booleans (from a sweep, say) as Python ones, so that validation
    accepts them and TOML can write them; anything else unchanged, for validation to judge."""
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return int(value)
    return value


def number(value: Any, where: str) -> float:
    """``value`` as a finite float; else an error naming ``where``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{where} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{where} must be finite, got {value!r}")
    return float(value)


def event_count(ev: WorldEvent) -> int:
    """How many times a ``rate`` event may fire (0 for a bad ``count``, reported elsewhere)."""
    return ev.count if is_int(ev.count) and ev.count is not None and ev.count > 0 else 0
