"""TOML in and out: a scenario read from a ``.toml`` file or TOML text, each error naming
the file and the key, and written back as TOML text with every field explicit."""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hadq_env._checks import is_int
from hadq_env.scenario.derive import DERIVATION_KEYS
from hadq_env.scenario.parts import DERIVED_CLEAR_BY, TargetKind
from hadq_env.scenario.validation import did_you_mean

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib

if TYPE_CHECKING:
    from hadq_env.scenario.model import Scenario

__all__ = ["from_toml", "to_toml"]


def from_toml(cls: type[Scenario], source: str | Path) -> Scenario:
    """:meth:`Scenario.from_toml`: the file or text read, then built as :meth:`Scenario.from_ascii`
    builds a text map (missing kinds and rewards derived); errors name the file and the key."""
    where, text = _read_toml_source(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{where}: malformed TOML: {err}") from None
    return _scenario_from_mapping(cls, data, where)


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


def _scenario_from_mapping(cls: type[Scenario], data: Mapping[str, Any], where: str) -> Scenario:
    """The scenario of a TOML document: its tables checked, then built by ``from_ascii``."""
    data = dict(data)
    fields = frozenset(f.name for f in dataclasses.fields(cls))
    known = fields - {"target_kinds", "agent_types"} | {"targets", "agents", *DERIVATION_KEYS}
    for key in data:
        if key not in known:
            raise ValueError(f"{where}: unknown key {key!r}{did_you_mean(key, known, quote=True)}")
    if "layout" not in data:
        raise ValueError(f"{where}: missing key 'layout' (the text map)")
    layout = data.pop("layout")
    if isinstance(layout, list) and all(isinstance(r, str) for r in layout):
        layout = "\n".join(layout)
    if not isinstance(layout, str):
        raise ValueError(f"{where}: key 'layout' must be a string or a list of strings")
    derivation = {k: data.pop(k) for k in DERIVATION_KEYS if k in data}
    kinds = _target_kinds(data.pop("targets", {}), where)
    agents = data.pop("agents", {})
    if not isinstance(agents, dict) or not all(isinstance(v, dict) for v in agents.values()):
        raise ValueError(f"{where}: key 'agents' must be a table of [agents.<type>] tables")
    if agents:
        data["agent_types"] = agents
    if "terrain" in data and not isinstance(data["terrain"], dict):
        raise ValueError(f"{where}: key 'terrain' must be a table of character = name")
    rewards = data.pop("rewards", {})
    _check_rewards(rewards, where)
    if "random_targets" in data and not isinstance(data["random_targets"], dict):
        raise ValueError(f"{where}: key 'random_targets' must be a table of kind = count")
    try:
        return cls.from_ascii(layout, **derivation, target_kinds=kinds, rewards=rewards, **data)
    except (ValueError, TypeError) as err:
        raise ValueError(f"{where}: {err}") from None


def _target_kinds(targets: Any, where: str) -> dict[str, TargetKind]:
    """The ``[targets.<kind>]`` tables as target kinds."""
    if not isinstance(targets, dict):
        raise ValueError(f"{where}: key 'targets' must be a table of [targets.<kind>] tables")
    kinds: dict[str, TargetKind] = {}
    for kind, spec in targets.items():
        if not isinstance(spec, dict):
            raise ValueError(f"{where}: key 'targets.{kind}' must be a table")
        kinds[kind] = _target_kind(kind, spec, where)
    return kinds


def _target_kind(kind: str, spec: dict[str, Any], where: str) -> TargetKind:
    """One ``[targets.<kind>]`` table as a target kind, each error naming its key."""
    kind_keys = {"clear_by", "needs", "order", "within", "blocking"}
    extra = sorted(set(spec) - kind_keys)
    if extra:
        hint = did_you_mean(extra[0], kind_keys, quote=True)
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
            if not is_int(count) or count < 1:
                raise ValueError(
                    f"{where}: key 'targets.{kind}.needs.{t}' must be a positive integer, got {count!r}"
                )
    elif not is_int(needs) or needs < 1:
        raise ValueError(
            f"{where}: key 'targets.{kind}.needs' must be a positive integer or a table of "
            f"type = count, got {needs!r}"
        )
    within = spec.get("within")
    if within is not None and (not is_int(within) or within < 1):
        raise ValueError(f"{where}: key 'targets.{kind}.within' must be an integer >= 1, got {within!r}")
    blocking = spec.get("blocking", False)
    if not isinstance(blocking, bool):
        raise ValueError(f"{where}: key 'targets.{kind}.blocking' must be true or false, got {blocking!r}")
    clear_by = tuple(spec["clear_by"]) if "clear_by" in spec else DERIVED_CLEAR_BY
    try:
        return TargetKind(clear_by, needs, order=order, within=within, blocking=blocking)
    except ValueError as err:
        raise ValueError(f"{where}: key 'targets.{kind}': {err}") from None


def _check_rewards(rewards: Any, where: str) -> None:
    """The ``[rewards]`` table: known keys, and ``find`` a table of ``[rewards.find.<type>]``."""
    if not isinstance(rewards, dict):
        raise ValueError(f"{where}: key 'rewards' must be a table")
    reward_keys = {"step", "bump", "collision", "exit", "find", "discover"}
    for key in rewards:
        if key not in reward_keys:
            raise ValueError(
                f"{where}: unknown key 'rewards.{key}'{did_you_mean(key, reward_keys, quote=True)}"
            )
    if not isinstance(rewards.get("find", {}), dict):
        raise ValueError(f"{where}: key 'rewards.find' must be a table of [rewards.find.<type>] tables")
    for t, row in rewards.get("find", {}).items():
        if not isinstance(row, dict):
            raise ValueError(f"{where}: key 'rewards.find.{t}' must be a table of kind = reward")


# ---------------------------------------------------------------------- out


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


def to_toml(scn: Scenario) -> str:
    """The scenario as TOML text with every field explicit."""
    import tomli_w

    data: dict[str, Any] = {
        "name": scn.name,
        "layout": "\n".join(scn.layout) + "\n",
    }
    for f in dataclasses.fields(scn):
        if f.name in _TOML_TABLES:
            continue
        if getattr(scn, f.name) is not None:  # TOML has no null: an omitted key is None
            data[f.name] = getattr(scn, f.name)
    if scn.random_targets:
        data["random_targets"] = dict(scn.random_targets)
    data["targets"] = {k: _kind_to_toml(v) for k, v in scn.target_kinds.items()}
    data["rewards"] = {
        "step": scn.rewards.step,
        "bump": scn.rewards.bump,
        "collision": scn.rewards.collision,
        "exit": scn.rewards.exit,
        "find": {t: dict(row) for t, row in scn.rewards.find.items()},
    }
    # The capability fields are written only when set, so a scenario without them has the
    # TOML text (and the stored runs' digests) it had before they existed.
    if scn.rewards.discover:
        data["rewards"]["discover"] = scn.rewards.discover
    if scn.hidden_targets:
        data["hidden_targets"] = True
    if scn.terrain:
        data["terrain"] = dict(scn.terrain)
    if scn.agent_types:
        data["agents"] = {t: spec.to_dict() for t, spec in scn.agent_types.items()}
    if scn.events:
        data["events"] = [ev.to_dict() for ev in scn.events]
    return tomli_w.dumps(data, multiline_strings=True)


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
