"""The docs stay true: the env card's arguments, defaults and shapes match the code, the
TOML schema lists every key with its default, the shipped example scenarios load and run,
and every Python snippet in README.md and docs/ executes."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
import sys
from pathlib import Path
from typing import Any

import pytest

from hadq_env import Event, Rewards, Scenario, TargetKind, WorldEvent, rescue_v0, scenarios

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RESCUE = ROOT / "docs" / "rescue.md"
SCENARIOS_DOC = ROOT / "docs" / "scenarios.md"
NO_DEFAULT = ("required", "derived")


def section(path: Path, title: str, level: int = 2) -> str:
    """The text under the heading ``title`` up to the next heading of the same or a higher level."""
    text = path.read_text(encoding="utf-8")
    marks = "#" * level
    match = re.search(rf"^{marks} {re.escape(title)}\n(.*?)(?=^#{{1,{level}}} |\Z)", text, re.S | re.M)
    assert match, f"{path.name}: no section {marks} {title}"
    return match.group(1)


def table_rows(text: str) -> dict[str, list[str]]:
    """Rows of markdown tables whose first cell is one backticked name: name -> other cells."""
    rows: dict[str, list[str]] = {}
    for line in text.splitlines():
        match = re.match(r"^\| `([\w.]+)` \|(.*)\|\s*$", line)
        if match:
            name = match.group(1)
            assert name not in rows, f"{name!r} is listed twice"
            rows[name] = [cell.strip() for cell in match.group(2).split("|")]
    return rows


def unticked(cell: str) -> str:
    return cell[1:-1] if cell.startswith("`") and cell.endswith("`") else cell


def field_default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def assert_same(documented: Any, actual: Any, where: str) -> None:
    message = f"{where}: documented default {documented!r}, code default {actual!r}"
    assert documented == actual, message
    assert type(documented) is type(actual), message


# ---------------------------------------------------------------------- docs/rescue.md


def test_env_card_arguments_match_the_code():
    rows = table_rows(section(RESCUE, "Arguments"))
    params = {
        name: p
        for name, p in inspect.signature(rescue_v0.parallel_env).parameters.items()
        if p.kind is not inspect.Parameter.VAR_KEYWORD
    }
    fields = {f.name: f for f in dataclasses.fields(Scenario)}
    assert set(params).isdisjoint(fields)
    assert set(rows) == set(params) | set(fields), (
        f"undocumented: {sorted(set(params) | set(fields) - set(rows))}; "
        f"documented but not in the code: {sorted(set(rows) - set(params) - set(fields))}"
    )
    for name, cells in rows.items():
        actual = params[name].default if name in params else field_default(fields[name])
        if actual is dataclasses.MISSING:
            assert cells[0] in NO_DEFAULT, f"{name}: has no default in the code, doc says {cells[0]}"
        else:
            assert_same(ast.literal_eval(unticked(cells[0])), actual, f"rescue.md argument {name}")
    # rescue_v0.env and raw_env take the same arguments as parallel_env
    for fn in (rescue_v0.env, rescue_v0.raw_env):
        assert (
            inspect.signature(fn).parameters.keys()
            == inspect.signature(rescue_v0.parallel_env).parameters.keys()
        )


def test_env_card_signature_block_matches_the_code():
    block = re.search(r"``` python\n(rescue_v0\.parallel_env\(.*?\))\n", section(RESCUE, "Arguments"), re.S)
    assert block, "rescue.md: no signature block for rescue_v0.parallel_env"
    call = ast.parse(block.group(1).replace("*, ", "").replace("**overrides", "_overrides=0"), mode="eval")
    assert isinstance(call.body, ast.Call)
    keywords = {k.arg: ast.literal_eval(k.value) for k in call.body.keywords}
    signature = inspect.signature(rescue_v0.parallel_env).parameters
    assert keywords.pop("_overrides") == 0
    assert keywords == {name: p.default for name, p in signature.items() if p.default is not p.empty}


def test_env_card_rewards_match_the_code():
    rows = table_rows(section(RESCUE, "Rewards"))
    fields = {f.name: f for f in dataclasses.fields(Rewards)}
    assert set(rows) == set(fields)
    for name, cells in rows.items():
        assert_same(ast.literal_eval(unticked(cells[0])), field_default(fields[name]), f"Rewards.{name}")


def test_env_card_header_matches_the_default_env():
    env = rescue_v0.parallel_env()
    header = section(RESCUE, "Rescue", level=1)
    info: dict[str, list[str]] = {}
    for line in header.splitlines():
        match = re.match(r"^\| ([A-Za-z ]+?)\s*\| (.*?)\s*\|$", line)
        if match:
            info.setdefault(match.group(1), []).append(match.group(2))
    assert info["Import"] == ["`from hadq_env import rescue_v0`"]
    assert info["Agents"] == [f"`agents= {env.possible_agents}`", str(len(env.possible_agents))]
    assert info["Parallel API"] == ["Yes"]
    assert info["Observation Shape"] == [str(env.observation_space("H_0").shape)]
    assert info["State Shape"] == [str(env.state_space.shape)]
    assert info["Action Values"][0].startswith(str(env.action_space("H_0")))
    assert str(rescue_v0.parallel_env(allow_stay=True).action_space("H_0")) in info["Action Values"][0]


def test_env_card_observation_shapes_match_the_code():
    rows = [
        line for line in section(RESCUE, "Observation Space").splitlines() if re.match(r'^\| `"\w+"`', line)
    ]
    assert len(rows) == 6
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        mode = re.findall(r'`"(\w+)"`', cells[0])[0]
        radius = 2 if "view_radius" in cells[0] else None
        if radius is not None:
            assert "`r=2`" in cells[-1]
        space = rescue_v0.parallel_env(obs_mode=mode, view_radius=radius).observation_space("H_0")
        documented = re.findall(r"`([^`]+)`", cells[-1])[0]
        actual = str(space.shape) if mode in ("flat", "grid") else str(space)
        assert documented == actual, f"rescue.md obs_mode {mode} (view_radius={radius})"


# ---------------------------------------------------------------------- docs/scenarios.md


def test_toml_schema_lists_every_key_with_its_default():
    top = table_rows(section(SCENARIOS_DOC, "Top-level keys", level=3))
    # target_kinds and rewards are the [targets.<kind>] and [rewards] tables below
    fields = {f.name: f for f in dataclasses.fields(Scenario) if f.name not in ("target_kinds", "rewards")}
    derivation = {
        name: p.default
        for name, p in inspect.signature(Scenario.from_ascii).parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    }
    assert set(top) == set(fields) | set(derivation)
    for name, (_type, default, *_rest) in top.items():
        actual = derivation[name] if name in derivation else field_default(fields[name])
        if isinstance(actual, tuple):
            actual = list(actual)  # a TOML array
        if actual is dataclasses.MISSING:
            assert default in NO_DEFAULT, name
        elif actual is None:
            assert default == "omitted", name  # TOML has no null
        else:
            documented = tomllib.loads(f"v = {unticked(default)}")["v"]
            assert documented == actual, name
            assert isinstance(documented, bool) == isinstance(actual, bool), name

    events = table_rows(section(SCENARIOS_DOC, "`[[events]]`", level=3))
    assert list(events) == [f.name for f in dataclasses.fields(WorldEvent)]
    for name, (_type, default, *_rest) in events.items():
        expected = field_default(next(f for f in dataclasses.fields(WorldEvent) if f.name == name))
        assert default == ("required" if expected is dataclasses.MISSING else "omitted"), name

    targets = table_rows(section(SCENARIOS_DOC, "`[targets.<kind>]`", level=3))
    assert targets.keys() == {f.name for f in dataclasses.fields(TargetKind)}
    assert targets["clear_by"][1] == "required"
    assert tomllib.loads(f"v = {unticked(targets['needs'][1])}")["v"] == TargetKind(("H",)).needs

    rewards = table_rows(section(SCENARIOS_DOC, "`[rewards]` and `[rewards.find.<type>]`", level=3))
    reward_fields = {f.name: f for f in dataclasses.fields(Rewards) if f.name != "find"}
    assert rewards.keys() == reward_fields.keys()
    for name, (_type, default, *_rest) in rewards.items():
        assert tomllib.loads(f"v = {unticked(default)}")["v"] == field_default(reward_fields[name]), name


def test_derivation_keys_in_from_ascii_section_match_the_signature():
    rows = table_rows(section(SCENARIOS_DOC, "`Scenario.from_ascii`"))
    signature = inspect.signature(Scenario.from_ascii).parameters
    keyword_only = {n: p.default for n, p in signature.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}
    assert rows.keys() == keyword_only.keys()
    for name, cells in rows.items():
        assert_same(ast.literal_eval(unticked(cells[0])), keyword_only[name], f"from_ascii {name}")


def test_toml_examples_in_the_docs_load():
    blocks = re.findall(r"```toml\n(.*?)```", SCENARIOS_DOC.read_text(encoding="utf-8"), re.S)
    assert blocks
    for text in blocks:
        scn = Scenario.from_toml(text)
        assert Scenario.from_toml(scn.to_toml()) == scn


# ---------------------------------------------------------------------- snippets


def python_blocks(path: Path) -> list[str]:
    """Every ```python block, except those right after a ``<!-- test: skip -->`` comment."""
    text = path.read_text(encoding="utf-8")
    return [
        m.group(2)
        for m in re.finditer(r"(<!-- test: skip -->\n)?```python\n(.*?)```", text, re.S)
        if not m.group(1)
    ]


@pytest.mark.parametrize("path", [README, RESCUE, SCENARIOS_DOC], ids=lambda p: p.name)
def test_python_snippets_run(path, capsys):
    blocks = python_blocks(path)
    assert blocks, f"{path.name} has no python snippet"
    for i, code in enumerate(blocks):
        exec(compile(code, f"{path.name} snippet {i}", "exec"), {"__name__": "__doc_snippet__"})
    capsys.readouterr()


def test_readme_quickstart_prints_what_its_comments_say(capsys):
    text = README.read_text(encoding="utf-8")
    quickstart = re.search(r"<!-- test: quickstart -->\n```python\n(.*?)```", text, re.S)
    assert quickstart, "README.md: no quickstart block"
    exec(compile(quickstart.group(1), "README quickstart", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[-2:] == ["10", "Box(0.0, 1.0, (9, 4, 8), float32)"]


def test_readme_fresh_clone_commands():
    text = README.read_text(encoding="utf-8")
    assert (
        'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[baselines]" '
        "&& python -m baselines.reproduce" in text
    )
    assert 'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test,dev]" && pytest' in text


# ---------------------------------------------------------------------- example scenario files


def test_example_scenario_files_are_shipped():
    names = sorted(p.name for p in scenarios.MAPS_DIR.glob("*.toml"))
    assert names == [
        "aftershock.toml",
        "corridor.toml",
        "large_three_types.toml",
        "level_set.toml",
        "ordered_exit.toml",
    ]
    documented = table_rows(section(SCENARIOS_DOC, "Example files shipped with the package", level=3))
    assert sorted(documented) == names


@pytest.mark.parametrize("name", ["aftershock", "corridor", "large_three_types", "level_set", "ordered_exit"])
def test_example_scenario_loads_and_runs(name):
    path = scenarios.MAPS_DIR / f"{name}.toml"
    scn = Scenario.from_toml(path)
    assert scn.name == name
    assert Scenario.from_toml(scn.to_toml()) == scn
    for source in (path, str(path)):
        env = rescue_v0.parallel_env(scenario=source, max_cycles=30)
        assert env.scenario == scn.replace(max_cycles=30)
        env.reset(seed=1)
        steps = 0
        while env.agents:
            env.step({a: env.action_space(a).sample() for a in env.agents})
            steps += 1
        assert steps <= 30


def test_large_three_types_scenario():
    scn = Scenario.from_toml(scenarios.MAPS_DIR / "large_three_types.toml")
    assert (scn.parsed.rows, scn.parsed.cols) == (12, 16)
    assert scn.agent_ids == ("H_0", "M_0", "D_0")
    assert scn.target_kinds["d"] == TargetKind(("D",))
    assert scn.target_kinds["x"] == TargetKind(("H", "M", "D"), needs=2)
    assert scn.rewards.find["D"] == {"d": 10.0, "h": 5.0, "m": 5.0, "x": 15.0}


def test_ordered_exit_scenario_keeps_the_exit_closed():
    scn = Scenario.from_toml(scenarios.MAPS_DIR / "ordered_exit.toml")
    assert scn.exit_requires_clear
    assert scn.allow_stay
    assert scn.reward_mode == "team"
    assert scn.rewards == Rewards(
        -1, -20, -5, 50, {"H": {"h": 10, "m": 5, "x": 20}, "M": {"h": 5, "m": 10, "x": 20}}
    )
    env = rescue_v0.parallel_env(scn)
    env.reset()
    path = [3, 3, 3, 3, 1, 1, 3, 3, 0, 3]  # H: right x4, down x2, right x2 (over x), up, right
    for action in path:
        _, _, terms, _, infos = env.step({"H_0": action, "M_0": 4})
    assert tuple(infos["H_0"]["position"]) == (1, 7)  # on the exit cell
    assert not terms["H_0"]
    assert env.agents == ["H_0", "M_0"]  # targets remain, so the exit is closed


def test_aftershock_scenario_has_every_kind_of_event() -> None:
    scn = Scenario.from_toml(scenarios.MAPS_DIR / "aftershock.toml")
    assert [ev.kind for ev in scn.events] == ["debris", "spawn", "spawn", "open", "join", "leave"]
    assert scn.agent_ids == ("H_0", "M_0", "H_1")
    env = rescue_v0.parallel_env(scn, obs_mode="position", roster="fixed")
    env.reset(seed=2)
    seen: dict[str, list[tuple[int, Event]]] = {a: [] for a in env.possible_agents}
    t = 0
    while env.agents:  # everybody walks down the left column and stays there
        _, _, terms, truncs, infos = env.step(dict.fromkeys(env.agents, 1))
        t += 1
        for a, info in infos.items():
            if info["event"] in (Event.JOIN, Event.LEAVE):
                seen[a].append((t, info["event"]))
    assert seen == {"H_0": [], "M_0": [(80, Event.LEAVE)], "H_1": [(25, Event.JOIN)]}
    assert t == 150
    assert terms == dict.fromkeys(env.possible_agents, False)
    assert truncs == dict.fromkeys(env.possible_agents, True)
    assert 0 < env.core_state.fired[0] <= 5  # debris
    assert env.core_state.fired[2:4] == [1, 1]  # the m victim and the opened wall


def test_level_set_scenario_draws_from_its_level_set() -> None:
    scn = Scenario.from_toml(scenarios.MAPS_DIR / "level_set.toml")
    assert (scn.layout_mode, scn.num_layouts, scn.start_layout) == ("per_episode", 200, 0)
    env = rescue_v0.parallel_env(scn)
    seen = set()
    for seed in range(20):
        _, infos = env.reset(seed=seed)
        seen.add(infos["H_0"]["layout"])
    assert seen <= set(range(200))
    assert len(seen) > 10
