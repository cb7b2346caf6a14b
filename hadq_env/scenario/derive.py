"""From a text map to a scenario's rows and its defaults: the map split into rows, and the
target kinds and find-rewards that :meth:`~hadq_env.scenario.Scenario.from_ascii` derives
when they are not given (docs/scenarios.md)."""

from __future__ import annotations

import string
from collections.abc import Mapping
from typing import Any

from hadq_env.scenario.parts import Rewards, TargetKind, WorldEvent, number

__all__ = ["DERIVATION_KEYS", "check_spawned_kinds", "derive", "map_lines", "spawned_kinds"]

DERIVATION_KEYS = ("rule", "own_reward", "partial_reward", "joint_reward", "homogeneous_reward")


def map_lines(text: str) -> tuple[str, ...]:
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


def derive(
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
    own_reward = number(own_reward, "own_reward")
    partial_reward = number(partial_reward, "partial_reward")
    joint_reward = number(joint_reward, "joint_reward")
    homogeneous_reward = number(homogeneous_reward, "homogeneous_reward")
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


def spawned_kinds(events: Any) -> tuple[str, ...]:
    """The target kinds that ``spawn`` events bring, so that their rules and rewards are
    derived like those of the kinds on the map (bad events are reported later)."""
    return tuple(kind for _, kind in _spawns(events))


def check_spawned_kinds(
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
