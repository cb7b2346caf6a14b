"""The paper's presets on the paper map, and :func:`resolve`, which turns what every env
front accepts (a preset name, a ``.toml`` path or a Scenario, plus field overrides) into a
:class:`~hadq_env.scenario.Scenario`.

The paper's figure of the scene is not available, so the 10 x 10 map is ours: starts
top-left, exit bottom-right, walls between them, one target of each kind.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hadq_env.scenario import Scenario

__all__ = ["MAPS_DIR", "PAPER_MAP", "PRESETS", "experiment1", "experiment2", "experiment3", "get", "resolve"]

MAPS_DIR = Path(__file__).parent / "maps"
"""The example scenario files shipped with the package (load one by path)."""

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


def _not_a_preset(name: str) -> str:
    """Why ``name`` names no scenario: TOML text, a file whose name does not end in ``.toml``,
    or an unknown preset; long text is cut to its first line's start."""
    presets = ", ".join(PRESETS)
    lines = name.strip().splitlines() or [name]
    shown = repr(lines[0][:40]) + ("..." if len(lines) > 1 or len(lines[0]) > 40 else "")
    if len(lines) > 1 or ("=" in name and "/" not in name and "\\" not in name):
        return (
            f"scenario {shown} looks like TOML text, not a preset name ({presets}) or a path ending "
            "in .toml: pass Scenario.from_toml(text)"
        )
    if Path(name).suffix or "/" in name or "\\" in name:
        return f"scenario {shown} is not a preset name ({presets}), and scenario files must end in .toml"
    return f"unknown scenario preset {shown}; presets: {presets}"


def resolve(scenario: str | Path | Scenario, overrides: dict[str, Any]) -> Scenario:
    """A preset name, a ``.toml`` path or a :class:`Scenario`, with field overrides applied
    (what every env front accepts). An unknown override is a ``TypeError`` naming it."""
    if isinstance(scenario, Scenario):
        base = scenario
    elif isinstance(scenario, Path) or (isinstance(scenario, str) and scenario.endswith(".toml")):
        base = Scenario.from_toml(Path(scenario))
    elif isinstance(scenario, str):
        base = get(scenario)
    else:
        kind = type(scenario).__name__
        raise ValueError(f"scenario must be a preset name, a path to a .toml file or a Scenario, got {kind}")
    if not overrides:
        return base
    try:
        return base.replace(**overrides)
    except TypeError as err:
        raise TypeError(
            f"rescue_v0: unexpected keyword argument(s): {err}".replace("Scenario has no field(s): ", "")
        ) from None
