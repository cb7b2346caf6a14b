"""The paper's presets on the paper map, and :func:`resolve`, which turns what every env
front accepts (a preset name, a shipped map's name, a ``.toml`` path or a Scenario, plus
field overrides) into a :class:`~hadq_env.scenario.Scenario`.

The paper's figure of the scene is not available, so the 10 x 10 map is ours: starts
top-left, exit bottom-right, walls between them, one target of each kind.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hadq_env.scenario import Scenario

__all__ = [
    "MAPS_DIR",
    "PAPER_MAP",
    "PRESETS",
    "experiment1",
    "experiment2",
    "experiment3",
    "get",
    "resolve",
    "shipped_maps",
]

MAPS_DIR = Path(__file__).parent / "maps"
"""The example scenario files shipped with the package (load one by name or by path)."""

PAPER_MAP = """\
H.........
M...#.....
....#..h..
.m..#.....
....###...
.........x
..#....#..
.h#..m.#..
..#....#..
.........@
"""


def _without(text: str, kinds: str) -> str:
    return "".join("." if ch in kinds else ch for ch in text)


def experiment1(**fields: Any) -> Scenario:
    """Paper Experiment 1, homogeneous: any agent clears ``h``/``m`` for 7; ``x`` joint (10)."""
    fields.setdefault("name", "experiment1")
    return Scenario.from_ascii(PAPER_MAP, rule="homogeneous", homogeneous_reward=7, joint_reward=10, **fields)


def experiment2(**fields: Any) -> Scenario:
    """Paper Experiment 2 (Table I), heterogeneous: own kind 10, the other's 4 (partial
    help), ``x`` joint (10). The paper's eqs. 2-3 say 5 for partial help; pass
    ``partial_reward=5`` to :meth:`Scenario.from_ascii` for that reading."""
    fields.setdefault("name", "experiment2")
    return Scenario.from_ascii(PAPER_MAP, own_reward=10, partial_reward=4, joint_reward=10, **fields)


def experiment3(n_targets: int = 6, layout_seed: int = 0, **fields: Any) -> Scenario:
    """Paper Experiment 3 (Table II): the paper map without its ``h``/``m``, ``x`` kept, and
    ``ceil(n/2)`` ``h`` plus ``floor(n/2)`` ``m`` placed at random with ``layout_seed``;
    rewards as experiment 2."""
    if isinstance(n_targets, numbers.Integral) and not isinstance(n_targets, bool):
        n_targets = int(n_targets)
    if isinstance(n_targets, bool) or not isinstance(n_targets, int) or n_targets < 0:
        raise ValueError(f"experiment3: n_targets must be a non-negative integer, got {n_targets!r}")
    fields.setdefault("name", f"experiment3-{n_targets}")
    return Scenario.from_ascii(
        _without(PAPER_MAP, "hm"),
        own_reward=10,
        partial_reward=4,
        joint_reward=10,
        target_kinds={"h": {"clear_by": ("H",)}, "m": {"clear_by": ("M",)}},
        random_targets={"h": math.ceil(n_targets / 2), "m": n_targets // 2},
        layout_seed=layout_seed,
        **fields,
    )


PRESETS: dict[str, Callable[..., Scenario]] = {
    "experiment1": experiment1,
    "experiment2": experiment2,
    "experiment3": experiment3,
}


def get(name: str) -> Scenario:
    """A preset by name."""
    if name not in PRESETS:
        raise ValueError(_not_a_preset(name))
    return PRESETS[name]()


def shipped_maps() -> tuple[str, ...]:
    """The names of the scenario files shipped in :data:`MAPS_DIR` (without ``.toml``),
    sorted: each is accepted by name wherever a scenario is (``parallel_env("aftershock")``)."""
    return tuple(sorted(p.stem for p in MAPS_DIR.glob("*.toml")))


def _shown(name: str) -> str:
    lines = name.strip().splitlines() or [name]
    return repr(lines[0][:40]) + ("..." if len(lines) > 1 or len(lines[0]) > 40 else "")


def _choices() -> str:
    return f"presets: {', '.join(PRESETS)}; shipped maps: {', '.join(shipped_maps())}"


def _not_a_preset(name: str) -> str:
    """Why ``name`` is no preset (what :func:`get` takes)."""
    return f"unknown scenario preset {_shown(name)}{_close(name, PRESETS)}; presets: {', '.join(PRESETS)}"


def _close(name: str, known: Any) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _names_no_scenario(name: str) -> str:
    """Why the string ``name`` names no scenario: TOML text, a file whose name does not end in
    ``.toml``, a ``.toml`` file that does not exist, or an unknown name; long text is cut to
    its first line's start."""
    lines = name.strip().splitlines() or [name]
    shown = _shown(name)
    if len(lines) > 1 or ("=" in name and "/" not in name and "\\" not in name):
        return (
            f"scenario {shown} looks like TOML text, not a preset name, a shipped map's name or a "
            "path ending in .toml: pass Scenario.from_toml(text)"
        )
    stem = name.removesuffix(".toml")
    close = _close(stem, [*PRESETS, *shipped_maps()])
    if name.endswith(".toml"):
        return f"scenario file {shown} not found, and it is no shipped map{close}; {_choices()}"
    if Path(name).suffix or "/" in name or "\\" in name:
        return (
            f"scenario {shown} is not a preset or shipped map name ({_choices()}), and scenario "
            "files must end in .toml"
        )
    return f"unknown scenario {shown}{close}; {_choices()}"


def _load(source: str | Path) -> Scenario:
    """The scenario a string or a path names. A :class:`~pathlib.Path` is always a path. A
    string is, in this order: a path, if it ends in ``.toml`` and that file exists (so a
    file of yours beats a shipped map of the same name); a preset name; a shipped map's name,
    with or without ``.toml``; a path with a folder (``maps/x.toml``), whose read error is
    reported; otherwise the error lists the presets and shipped maps."""
    if isinstance(source, Path):
        return _from_file(source)
    if source.endswith(".toml") and "\n" not in source and Path(source).is_file():
        return Scenario.from_toml(Path(source))
    if source in PRESETS:
        return get(source)
    stem = source.removesuffix(".toml")
    if stem in shipped_maps():
        return Scenario.from_toml(MAPS_DIR / f"{stem}.toml")
    if source.endswith(".toml") and ("/" in source or "\\" in source) and "\n" not in source:
        return _from_file(Path(source))
    raise ValueError(_names_no_scenario(source))


def _from_file(path: Path) -> Scenario:
    """``path`` read; a missing file named like a shipped map says the name loads it."""
    if not path.exists() and path.stem in shipped_maps():
        raise ValueError(
            f"{path}: cannot read scenario file: no such file (the shipped map {path.stem!r} "
            f"is loaded by its name: {path.stem!r})"
        )
    return Scenario.from_toml(path)


def resolve(scenario: str | Path | Scenario, overrides: dict[str, Any]) -> Scenario:
    """A preset name, a shipped map's name (with or without ``.toml``), a ``.toml`` path or
    a :class:`Scenario`, with field overrides applied (what every env front accepts; see
    :func:`_load` for which a string is). An unknown override is a ``TypeError`` naming it."""
    if isinstance(scenario, Scenario):
        base = scenario
    elif isinstance(scenario, (str, Path)):
        base = _load(scenario)
    else:
        kind = type(scenario).__name__
        raise ValueError(
            "scenario must be a preset name, a shipped map's name, a path to a .toml file or a "
            f"Scenario, got {kind}"
        )
    if not overrides:
        return base
    try:
        return base.replace(**overrides)
    except TypeError as err:
        raise TypeError(
            f"rescue_v0: unexpected keyword argument(s): {err}".replace("Scenario has no field(s): ", "")
        ) from None
