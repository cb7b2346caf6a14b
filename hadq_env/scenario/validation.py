"""Validation: every check that a scenario's fields, map and events make one valid world,
each error naming the problem and where it is (the field, ``events[k].key``, the map row and
column), and the warning about agent types that clear nothing."""

from __future__ import annotations

import dataclasses
import difflib
import string
import warnings
from collections.abc import Collection, Iterable, Mapping
from typing import TYPE_CHECKING, Any

from hadq_env._checks import is_int
from hadq_env.scenario.parts import (
    EVENT_KINDS,
    EXIT,
    FREE,
    OBSTACLE,
    AgentType,
    Layout,
    TargetKind,
    WorldEvent,
)

if TYPE_CHECKING:
    from hadq_env.scenario.model import Scenario

__all__ = [
    "IdleAgentTypeWarning",
    "as_agent_type",
    "as_event",
    "check_events",
    "check_fields",
    "check_map_rules",
    "did_you_mean",
    "idle_agent_types",
    "joiner_types",
    "warn_idle_agent_types",
]


def check_fields(scn: Scenario) -> None:
    """The scalar fields, then the terrain, kinds and random targets: each error names the field."""
    if not isinstance(scn.max_cycles, int) or isinstance(scn.max_cycles, bool) or scn.max_cycles < 1:
        raise ValueError(f"max_cycles must be a positive integer, got {scn.max_cycles!r}")
    if not isinstance(scn.layout_seed, int) or isinstance(scn.layout_seed, bool) or scn.layout_seed < 0:
        raise ValueError(f"layout_seed must be a non-negative integer, got {scn.layout_seed!r}")
    if not isinstance(scn.name, str):
        raise ValueError(f"name must be a string, got {scn.name!r}")
    if scn.joint_payout not in ("clear", "visit"):
        raise ValueError(f"joint_payout must be 'clear' or 'visit', got {scn.joint_payout!r}")
    if scn.reward_mode not in ("individual", "team"):
        raise ValueError(f"reward_mode must be 'individual' or 'team', got {scn.reward_mode!r}")
    for name in ("allow_stay", "partial_once", "exit_requires_clear", "hidden_targets"):
        if not isinstance(getattr(scn, name), bool):
            raise ValueError(f"{name} must be true or false, got {getattr(scn, name)!r}")
    if scn.layout_mode not in ("fixed", "per_episode"):
        raise ValueError(f"layout_mode must be 'fixed' or 'per_episode', got {scn.layout_mode!r}")
    if scn.num_layouts is not None:
        if not is_int(scn.num_layouts) or scn.num_layouts < 1:
            raise ValueError(f"num_layouts must be a positive integer or None, got {scn.num_layouts!r}")
        if scn.layout_mode == "fixed":
            raise ValueError("num_layouts: needs layout_mode='per_episode' (a fixed layout has no level set)")
    if not is_int(scn.start_layout) or scn.start_layout < 0:
        raise ValueError(f"start_layout must be a non-negative integer, got {scn.start_layout!r}")
    _check_tables(scn)


def _check_tables(scn: Scenario) -> None:
    """The terrain characters, the target kinds and the random targets of :func:`check_fields`."""
    for ch, tname in scn.terrain.items():
        if not isinstance(ch, str) or len(ch) != 1 or not _is_terrain_char(ch):
            raise ValueError(
                f"terrain: {ch!r} cannot be a terrain character (one printable ASCII character that "
                "is not a letter, a digit, '.', '#', '@' or a space)"
            )
        if not isinstance(tname, str) or not tname:
            raise ValueError(f"terrain.{ch}: the terrain's name must be a non-empty string, got {tname!r}")
    obstacles = scn.random_obstacles
    if not isinstance(obstacles, float) or not 0.0 <= obstacles < 1.0:
        raise ValueError(f"random_obstacles must be a number in [0, 1), got {obstacles!r}")
    for kind, spec in scn.target_kinds.items():
        if len(kind) != 1 or kind not in string.ascii_lowercase:
            raise ValueError(f"target kind {kind!r}: kinds are single lowercase letters")
        if isinstance(spec.needs, Mapping):
            continue  # checked when built; its types are checked against the map
        if not isinstance(spec.needs, int) or isinstance(spec.needs, bool) or spec.needs < 1:
            raise ValueError(f"target kind {kind!r}: needs must be a positive integer, got {spec.needs!r}")
        _check_order(kind, spec)
    for kind, count in scn.random_targets.items():
        if kind not in scn.target_kinds:
            raise ValueError(f"random_targets: kind {kind!r} has no rule in target_kinds")
        if not is_int(count) or count < 0:
            raise ValueError(f"random_targets.{kind}: count must be a non-negative integer, got {count!r}")


def _is_terrain_char(ch: str) -> bool:
    """One printable ASCII character that is not alphanumeric, ``.``, ``#``, ``@`` or a space."""
    return ch in string.punctuation and ch not in (OBSTACLE, FREE, EXIT)


def as_agent_type(value: Any, t: str) -> AgentType:
    """An ``agent_types`` value (an :class:`AgentType` or a table of its keys) as an AgentType."""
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


def did_you_mean(name: str, known: Iterable[str], *, quote: bool = False) -> str:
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


def warn_idle_agent_types(scenario: Scenario, declared: Collection[str] = ()) -> None:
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


def _check_order(kind: str, spec: TargetKind) -> None:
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
    if within is not None and (not is_int(within) or within < 1):
        raise ValueError(f"target kind {kind!r}: within must be an integer >= 1 or None, got {within!r}")
    if not isinstance(spec.blocking, bool):
        raise ValueError(f"target kind {kind!r}: blocking must be true or false, got {spec.blocking!r}")


_EVENT_KEYS = frozenset(f.name for f in dataclasses.fields(WorldEvent))
_KIND_KEYS = {
    "spawn": {"target", "cell"},
    "debris": {"cell"},
    "open": {"cell"},
    "join": {"agent_type", "cell"},
    "leave": {"agent"},
}


def as_event(value: Any, k: int) -> WorldEvent:
    """``events[k]`` (a :class:`WorldEvent` or a table of its keys) as a WorldEvent."""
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


def joiner_types(scn: Scenario, known: set[str]) -> list[str]:
    """The type of every agent a ``join`` event can bring (one per possible firing)."""
    return [
        ev.agent_type
        for ev in scn.events
        if ev.kind == "join" and ev.agent_type in known
        for _ in range(ev.count if ev.rate is not None and isinstance(ev.count, int) else 1)
    ]


def check_events(scn: Scenario) -> None:
    """Every event's keys, named ``events[k].key`` in errors."""
    p = scn._base[0]
    for k, ev in enumerate(scn.events):
        where = f"events[{k}]"
        if ev.kind not in EVENT_KINDS:
            raise ValueError(f"{where}.kind: unknown kind {ev.kind!r} (use {', '.join(EVENT_KINDS)})")
        for key in ("target", "agent_type", "agent", "cell"):
            if getattr(ev, key) is not None and key not in _KIND_KEYS[ev.kind]:
                raise ValueError(f"{where}.{key}: not a key of a {ev.kind!r} event")
        _check_timing(where, ev)
        if ev.cell is not None:
            _check_cell(scn, p, where, ev.cell)
        _check_subject(scn, p, where, ev)


def _check_timing(where: str, ev: WorldEvent) -> None:
    """When an event fires: exactly one of ``at`` (once) and ``rate`` (with ``count`` and
    maybe ``until``)."""
    if (ev.at is None) == (ev.rate is None):
        raise ValueError(f"{where}: give exactly one of 'at' (a step) and 'rate' (a probability per step)")
    if ev.at is not None:
        if not is_int(ev.at) or ev.at < 0:
            raise ValueError(f"{where}.at: must be a non-negative integer (a step), got {ev.at!r}")
        if ev.count is not None or ev.until is not None:
            key = "count" if ev.count is not None else "until"
            raise ValueError(f"{where}.{key}: only with 'rate' (an 'at' event fires once)")
        if ev.kind == "leave" and ev.at == 0:
            raise ValueError(f"{where}.at: a 'leave' cannot fire at reset (at=0)")
        return
    rate = ev.rate
    if not isinstance(rate, float) or not 0.0 <= rate <= 1.0:
        raise ValueError(f"{where}.rate: must be a number in [0, 1], got {rate!r}")
    if ev.count is None:
        raise ValueError(f"{where}.count: required with 'rate' (at most this many times)")
    if not is_int(ev.count) or ev.count < 1:
        raise ValueError(f"{where}.count: must be a positive integer, got {ev.count!r}")
    if ev.until is not None and (not is_int(ev.until) or ev.until < 1):
        raise ValueError(f"{where}.until: must be a positive integer (a step), got {ev.until!r}")


def _check_cell(scn: Scenario, p: Layout, where: str, cell: Any) -> None:
    """An event's ``cell``: a plain cell of the grid."""
    if not isinstance(cell, tuple) or len(cell) != 2 or not all(is_int(v) for v in cell):
        raise ValueError(f"{where}.cell: must be [row, col], got {cell!r}")
    if not (0 <= cell[0] < p.rows and 0 <= cell[1] < p.cols):
        raise ValueError(f"{where}.cell: {list(cell)} is outside the {p.rows} x {p.cols} grid")
    if p.terrain is not None and p.terrain[cell]:
        ch = str(p.terrain[cell])
        raise ValueError(
            f"{where}.cell: {list(cell)} is terrain {ch!r} ({scn.terrain[ch]}); events use plain cells"
        )


def _check_subject(scn: Scenario, p: Layout, where: str, ev: WorldEvent) -> None:
    """What the event acts on: a known target kind (``spawn``), agent type (``join``), or
    agent or type (``leave``)."""
    types = p.types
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


# ---------------------------------------------------------------------- the rules against the map


def check_map_rules(scn: Scenario, base: Layout) -> None:
    """The agent types, target kinds and find-rewards against the agents and targets of the
    map (``base``: as read, before random obstacles and targets)."""
    types, targets, tkinds = list(base.agent_types), base.targets, base.target_kinds
    type_set = set(types)
    _check_agent_types(scn, type_set)
    for k in dict.fromkeys(tkinds):
        if k not in scn.target_kinds:
            where = targets[tkinds.index(k)]
            raise ValueError(
                f"map row {where[0]}, column {where[1]}: target kind {k!r} has no rule in target_kinds"
            )
    for k, spec in scn.target_kinds.items():
        _check_kind_on_map(scn, k, spec, types)
    _check_find_rewards(scn, types)


def _check_agent_types(scn: Scenario, type_set: set[str]) -> None:
    """Each declared agent type is on the map and passes only '#' or declared terrain."""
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


def _check_kind_on_map(scn: Scenario, k: str, spec: TargetKind, types: list[str]) -> None:
    """A kind's ``needs``, ``clear_by`` and ``order`` name types on the map, and enough agents
    (the map's and the joiners') exist to clear it."""
    type_set = set(types)
    if isinstance(spec.needs, Mapping):
        every = [*types, *joiner_types(scn, type_set)]
        for t, count in spec.needs.items():
            if t not in type_set:
                raise ValueError(f"target kind {k!r}: needs names agent type {t!r}, which is not on the map")
            if count > every.count(t):
                raise ValueError(
                    f"target kind {k!r}: needs.{t}={count} but the map and its joiners have only "
                    f"{every.count(t)} agent(s) of type {t!r}"
                )
    if not spec.clear_by:
        raise ValueError(f"target kind {k!r}: clear_by names no agent type")
    for t in spec.clear_by:
        if t not in type_set:
            raise ValueError(f"target kind {k!r}: clear_by names agent type {t!r}, which is not on the map")
    every = [*types, *joiner_types(scn, type_set)]  # every agent that can ever be on the grid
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


def _check_find_rewards(scn: Scenario, types: list[str]) -> None:
    """``rewards.find`` names only known types and kinds, and pays every type on every kind."""
    type_set = set(types)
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
