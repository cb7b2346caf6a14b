"""Scenarios: the map, agent types, target kinds and rewards of one rescue world.

A :class:`Scenario` is plain, frozen data. It is validated when it is built, so an
invalid world cannot exist, and it round-trips through TOML so every result can store
the exact world it was made with. The rules that act on it live in :mod:`hadq_env.core`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import string
import sys
from collections import deque
from collections.abc import Mapping
from dataclasses import KW_ONLY, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib

__all__ = ["Layout", "Rewards", "Scenario", "TargetKind"]

OBSTACLE = "#"
FREE = "."
EXIT = "@"

JointPayout = Literal["clear", "visit"]
RewardMode = Literal["individual", "team"]
DerivationRule = Literal["heterogeneous", "homogeneous"]

_DERIVATION_KEYS = ("rule", "own_reward", "partial_reward", "joint_reward", "homogeneous_reward")


_DERIVED_NEEDS: Any = object()  # ``needs`` not given: ``len(order)``, else 1


@dataclass(frozen=True)
class TargetKind:
    """Who clears a target kind: the agent types whose visits count, how many distinct such
    agents must have stepped on a target before it is removed, and optionally in which
    order (``order``), within how many steps of the first counted visit (``within``), and
    whether the target is rubble that blocks its cell until removed (``blocking``)."""

    clear_by: tuple[str, ...]
    needs: int = _DERIVED_NEEDS
    _: KW_ONLY
    order: tuple[str, ...] = ()
    within: int | None = None
    blocking: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "clear_by", tuple(self.clear_by))
        if isinstance(self.order, str) or not isinstance(self.order, (tuple, list)):
            raise ValueError(f"order must be a sequence of agent types, got {self.order!r}")
        object.__setattr__(self, "order", tuple(self.order))
        if self.needs is _DERIVED_NEEDS:
            object.__setattr__(self, "needs", len(self.order) or 1)
        object.__setattr__(self, "needs", _plain(self.needs))
        object.__setattr__(self, "within", _plain(self.within))
        object.__setattr__(self, "blocking", _plain(self.blocking))


@dataclass(frozen=True)
class Rewards:
    """Per-step rewards (docs/rules.md). ``find[type][kind]`` pays a counted or partial
    visit of an agent of ``type`` to a target of ``kind``."""

    step: float = -1.0
    bump: float = -50.0
    collision: float = -10.0
    exit: float = 100.0
    find: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("step", "bump", "collision", "exit"):
            object.__setattr__(self, name, _number(getattr(self, name), f"rewards.{name}"))
        find = {
            str(t): {str(k): _number(v, f"rewards.find.{t}.{k}") for k, v in row.items()}
            for t, row in dict(self.find).items()
        }
        object.__setattr__(self, "find", find)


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
        for name in ("max_cycles", "layout_seed", "allow_stay", "partial_once", "exit_requires_clear"):
            object.__setattr__(self, name, _plain(getattr(self, name)))
        self._validate()
        _ = self.parsed  # places random targets and checks reachability now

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
            raise TypeError(f"Scenario.from_ascii() got unknown keyword(s): {', '.join(unknown)}")
        layout = _map_lines(text)
        rewards = fields.pop("rewards", None)
        if isinstance(rewards, Rewards):
            rewards = dataclasses.asdict(rewards)
        kinds, rewards_obj = _derive(
            layout,
            given_kinds=fields.pop("target_kinds", {}),
            given_rewards=dict(rewards or {}),
            random_targets=fields.get("random_targets", {}),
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
            if f.name in ("name", "layout", "target_kinds", "rewards", "random_targets"):
                continue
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
        return tomli_w.dumps(data, multiline_strings=True)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed; an unknown field is a ``TypeError`` naming it."""
        unknown = sorted(set(changes) - _FIELD_NAMES)
        if unknown:
            raise TypeError(f"Scenario has no field(s): {', '.join(unknown)}")
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ derived data

    @cached_property
    def parsed(self) -> Layout:
        """The map parsed, with random targets placed (drawn once with ``layout_seed``)."""
        return _parse_layout(self)

    @property
    def agent_ids(self) -> tuple[str, ...]:
        """``possible_agents``: ``"{type}_{i}"`` in reading order of the start cells."""
        counts: dict[str, int] = {}
        ids = []
        for t in self.parsed.agent_types:
            ids.append(f"{t}_{counts.get(t, 0)}")
            counts[t] = counts.get(t, 0) + 1
        return tuple(ids)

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
        for name in ("allow_stay", "partial_once", "exit_requires_clear"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        for kind, spec in self.target_kinds.items():
            if len(kind) != 1 or kind not in string.ascii_lowercase:
                raise ValueError(f"target kind {kind!r}: kinds are single lowercase letters")
            if not isinstance(spec.needs, int) or isinstance(spec.needs, bool) or spec.needs < 1:
                raise ValueError(
                    f"target kind {kind!r}: needs must be a positive integer, got {spec.needs!r}"
                )
            _validate_order(kind, spec)
        for kind, count in self.random_targets.items():
            if kind not in self.target_kinds:
                raise ValueError(f"random_targets: kind {kind!r} has no rule in target_kinds")
            if not isinstance(count, int) or isinstance(count, bool) or count < 0:
                raise ValueError(
                    f"random_targets.{kind}: count must be a non-negative integer, got {count!r}"
                )


_FIELD_NAMES = frozenset(f.name for f in dataclasses.fields(Scenario))


def _kind_to_toml(kind: TargetKind) -> dict[str, Any]:
    """A ``[targets.<kind>]`` table: ``clear_by`` and ``needs`` always, the others when set."""
    table: dict[str, Any] = {"clear_by": list(kind.clear_by), "needs": kind.needs}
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
    if within is not None and (not isinstance(within, int) or isinstance(within, bool) or within < 1):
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
    """Split a text map into rows, dropping blank leading/trailing lines and indentation
    common to all rows."""
    lines = [line.rstrip() for line in str(text).splitlines()]
    while lines and not lines[0].strip():
        lines.pop(0)
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise ValueError("map: the map is empty")
    indent = min(len(line) - len(line.lstrip()) for line in lines)
    return tuple(line[indent:] for line in lines)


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
    present = list(dict.fromkeys([*kind_list, *random_targets, *kinds]))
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
            elif isinstance(spec.needs, int) and spec.needs >= 2:  # a bad needs is reported later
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


def _parse_layout(scn: Scenario) -> Layout:
    layout = scn.layout
    if not layout:
        raise ValueError("map: the map is empty")
    width = len(layout[0])
    for r, row in enumerate(layout):
        if len(row) != width:
            raise ValueError(f"map row {r}: ragged rows, length {len(row)} but row 0 has length {width}")
    allowed = set(OBSTACLE + FREE + EXIT + string.ascii_letters)
    obstacles = np.zeros((len(layout), width), dtype=bool)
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
    for k in dict.fromkeys(tkinds):
        if k not in scn.target_kinds:
            where = targets[tkinds.index(k)]
            raise ValueError(
                f"map row {where[0]}, column {where[1]}: target kind {k!r} has no rule in target_kinds"
            )
    for k, spec in scn.target_kinds.items():
        if not spec.clear_by:
            raise ValueError(f"target kind {k!r}: clear_by names no agent type")
        for t in spec.clear_by:
            if t not in type_set:
                raise ValueError(
                    f"target kind {k!r}: clear_by names agent type {t!r}, which is not on the map"
                )
        for t in dict.fromkeys(spec.order):
            wanted, have = spec.order.count(t), types.count(t)
            if wanted > have:
                raise ValueError(
                    f"target kind {k!r}: order needs {wanted} distinct agent(s) of type {t!r} "
                    f"but the map has only {have}"
                )
        able = sum(1 for t in types if t in spec.clear_by)
        if spec.needs > able:
            raise ValueError(
                f"target kind {k!r}: needs={spec.needs} but only {able} agent(s) on the map can clear it"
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
    total_random = sum(scn.random_targets.values())
    if total_random:
        taken = set(starts) | set(targets) | {exits[0]}
        free = [
            (r, c)
            for r in range(rows)
            for c in range(cols)
            if not obstacles[r, c] and (r, c) not in taken and reach[r, c]
        ]
        if total_random > len(free):
            raise ValueError(
                f"random_targets: {total_random} random targets but only {len(free)} free reachable cells"
            )
        rng = np.random.default_rng(scn.layout_seed)
        cells = rng.choice(len(free), size=total_random, replace=False)
        kinds_drawn = [k for k in sorted(scn.random_targets) for _ in range(scn.random_targets[k])]
        for idx, k in zip(cells, kinds_drawn, strict=True):
            targets.append(free[int(idx)])
            tkinds.append(k)
        order = sorted(range(len(targets)), key=lambda i: targets[i])
        targets = [targets[i] for i in order]
        tkinds = [tkinds[i] for i in order]
    if not reach[exits[0]]:
        raise ValueError(
            f"map: the exit at row {exits[0][0]}, column {exits[0][1]} is unreachable from every start"
        )
    for (r, c), k in zip(targets, tkinds, strict=True):
        if not reach[r, c]:
            raise ValueError(f"map row {r}, column {c}: target {k!r} is unreachable from every start")
    return Layout(
        rows=rows,
        cols=cols,
        obstacles=obstacles,
        exit=exits[0],
        agent_starts=tuple(starts),
        agent_types=tuple(types),
        targets=tuple(targets),
        target_kinds=tuple(tkinds),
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
    known = _FIELD_NAMES - {"target_kinds"} | {"targets", *_DERIVATION_KEYS}
    for key in data:
        if key not in known:
            raise ValueError(f"{where}: unknown key {key!r}")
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
        extra = set(spec) - {"clear_by", "needs", "order", "within", "blocking"}
        if extra:
            raise ValueError(f"{where}: unknown key 'targets.{kind}.{sorted(extra)[0]}'")
        if "clear_by" not in spec:
            raise ValueError(f"{where}: missing key 'targets.{kind}.clear_by'")
        for key in ("clear_by", "order"):
            value = spec.get(key, [])
            if not isinstance(value, list) or not all(isinstance(t, str) for t in value):
                raise ValueError(f"{where}: key 'targets.{kind}.{key}' must be a list of agent types")
        order = tuple(spec.get("order", ()))
        needs = spec.get("needs", len(order) or 1)
        if not isinstance(needs, int) or isinstance(needs, bool) or needs < 1:
            raise ValueError(f"{where}: key 'targets.{kind}.needs' must be a positive integer, got {needs!r}")
        within = spec.get("within")
        if within is not None and (not isinstance(within, int) or isinstance(within, bool) or within < 1):
            raise ValueError(f"{where}: key 'targets.{kind}.within' must be an integer >= 1, got {within!r}")
        blocking = spec.get("blocking", False)
        if not isinstance(blocking, bool):
            raise ValueError(
                f"{where}: key 'targets.{kind}.blocking' must be true or false, got {blocking!r}"
            )
        kinds[kind] = TargetKind(
            tuple(spec["clear_by"]), needs, order=order, within=within, blocking=blocking
        )
    rewards = data.pop("rewards", {})
    if not isinstance(rewards, dict):
        raise ValueError(f"{where}: key 'rewards' must be a table")
    reward_keys = {"step", "bump", "collision", "exit", "find"}
    for key in rewards:
        if key not in reward_keys:
            raise ValueError(f"{where}: unknown key 'rewards.{key}'")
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
