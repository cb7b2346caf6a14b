"""The docs stay true: the env card (hadq_env/rescue_v0.md, the module docstring of
``rescue_v0``) matches the code row by row, the TOML schema lists every key with its default,
the shipped example scenarios load and run, and every Python snippet in README.md and docs/
executes."""

from __future__ import annotations

import ast
import dataclasses
import importlib.util
import inspect
import pydoc
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pettingzoo import ParallelEnv

from hadq_env import AgentType, Event, Rewards, Scenario, TargetKind, WorldEvent, rescue_v0, scenarios

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
CARD_FILE = ROOT / "hadq_env" / "rescue_v0.md"
SCENARIOS_DOC = ROOT / "docs" / "scenarios.md"
NO_DEFAULT = ("required", "derived")
CARD = rescue_v0.__doc__ or ""


def section(source: Path | str, title: str, level: int = 2) -> str:
    """The text under the heading ``title`` up to the next heading of the same or a higher level,
    in a file or (for the env card) a string."""
    text = source.read_text(encoding="utf-8") if isinstance(source, Path) else source
    name = source.name if isinstance(source, Path) else "the env card"
    marks = "#" * level
    match = re.search(rf"^{marks} {re.escape(title)}\n(.*?)(?=^#{{1,{level}}} |\Z)", text, re.S | re.M)
    assert match, f"{name}: no section {marks} {title}"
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


# ---------------------------------------------------------------------- the env card


def test_env_card_is_the_module_docstring():
    assert CARD.startswith("# Rescue\n")
    assert CARD_FILE.read_text(encoding="utf-8") == CARD
    assert "| Import" in pydoc.render_doc(rescue_v0, renderer=pydoc.plaintext)


def test_env_card_links_resolve_from_its_folder():
    """The card lives in hadq_env/: its links to the docs and the pictures go through ``../docs/``."""
    targets = [t for t in re.findall(r"\]\(([^)#\s]+)(?:#[\w-]+)?\)", CARD) if "://" not in t]
    assert targets
    missing = [t for t in targets if not (CARD_FILE.parent / t).exists()]
    assert not missing, f"hadq_env/rescue_v0.md links to missing files: {missing}"


def header_rows() -> dict[str, list[str]]:
    """The card's first table: row name -> values (``Agents`` has two rows)."""
    rows: dict[str, list[str]] = {}
    for line in CARD.split("\n## ", 1)[0].splitlines():
        match = re.match(r"^\| ([A-Za-z ]+?)\s*\| (.*?)\s*\|$", line)
        if match:
            rows.setdefault(match.group(1), []).append(match.group(2))
    return rows


def value_range(space) -> str:
    low, high = np.unique(space.low), np.unique(space.high)
    assert len(low) == len(high) == 1, "one range for every entry"
    return f"[{low[0]:g}, {high[0]:g}]"


def test_env_card_header_matches_the_default_env():
    env = rescue_v0.parallel_env()
    action_space = env.action_space("H_0")
    obs_space = env.observation_space("H_0")
    rows = header_rows()
    assert list(rows) == [
        "Import", "Actions", "Parallel API", "Manual Control", "Agents", "Action Shape", "Action Values",
        "Observation Shape", "Observation Values", "State Shape", "State Values",
    ]  # fmt: skip
    assert rows["Import"] == ["`from hadq_env import rescue_v0`"]
    imported: dict[str, object] = {}
    exec(unticked(rows["Import"][0]), imported)
    assert imported["rescue_v0"] is rescue_v0
    assert rows["Actions"] == [type(action_space).__name__] == ["Discrete"]
    assert rows["Parallel API"] == ["Yes"]
    assert isinstance(env, ParallelEnv)
    has_play = importlib.util.find_spec("hadq_env.play") is not None
    assert rows["Manual Control"] == ["Yes" if has_play else "No"]
    assert rows["Agents"] == [f"`agents= {env.possible_agents}`", str(len(env.possible_agents))]
    assert rows["Action Shape"] == [str(action_space.shape)] == ["()"]
    stay_space = rescue_v0.parallel_env(allow_stay=True).action_space("H_0")
    assert rows["Action Values"] == [f"{action_space} ({stay_space} with `allow_stay=True`)"]
    assert rows["Observation Shape"] == [str(obs_space.shape)]
    assert rows["Observation Values"] == [value_range(obs_space)]
    assert rows["State Shape"] == [str(env.state_space.shape)]
    assert rows["State Values"] == [value_range(env.state_space)]


def test_env_card_outcome_table_matches_the_code():
    """Every row of the reward-by-outcome table: its events, its reward field and its default."""
    rows = [
        [c.strip() for c in line.strip("|").split("|")]
        for line in section(CARD, "Rewards").splitlines()
        if line.startswith("| ") and line.count("|") == 5 and not line.startswith("| outcome")
    ]
    assert len(rows) == 7
    defaults = Rewards()
    experiment2 = scenarios.experiment2().rewards.find
    derivation = inspect.signature(Scenario.from_ascii).parameters
    events: set[Event] = set()
    for _outcome, event_cell, reward, default in rows:
        names = re.findall(r"`(\w+)`", event_cell)
        assert names, event_cell
        events.update(Event[name] for name in names)
        field = re.fullmatch(r"`rewards\.(\w+)(?:\[type\]\[kind\])?`", reward)
        if field is None:
            assert reward == "see `joint_payout`"
            assert default == "10"
            assert float(default) == derivation["joint_reward"].default == experiment2["H"]["x"]
        elif field.group(1) == "find":
            if names == ["CLEAR"]:
                assert default == "10 (own kind)"
                assert derivation["own_reward"].default == experiment2["H"]["h"] == 10
            else:
                assert names == ["PARTIAL"]
                assert default == "5 (`from_ascii`), 4 (`experiment2`)"
                assert derivation["partial_reward"].default == 5
                assert experiment2["H"]["m"] == experiment2["M"]["h"] == 4
        else:
            assert float(default) == getattr(defaults, field.group(1)), reward
    assert events == set(Event) - {Event.NONE, Event.JOIN, Event.LEAVE, Event.INACTIVE}
    rewards_text = section(CARD, "Rewards")
    for event, paid in ((Event.JOIN, "0"), (Event.LEAVE, "keeps that step's reward"), (Event.INACTIVE, "0")):
        pattern = paid.replace(" ", r"\s+") + rf"(\s+in\s+that\s+step)?\s+\(`{event.name}`\)"
        assert re.search(pattern, rewards_text), event.name


def test_env_card_infos_table_matches_the_code():
    rows = {
        m.group(1): [m.group(2).strip()]
        for m in re.finditer(r'^\| `"(\w+)"` \|(.*)\|$', section(CARD, "Infos"), re.M)
    }
    _, infos = rescue_v0.parallel_env().reset(seed=0)
    info = infos["H_0"]
    assert rows.keys() == info.keys()
    assert rows["position"][0].startswith("`np.int64` array")
    assert info["position"].dtype == np.int64
    assert info["position"].shape == (2,)
    assert rows["action_mask"][0].startswith("`np.int8` array of length `n_actions`")
    assert info["action_mask"].dtype == np.int8
    assert info["action_mask"].shape == (rescue_v0.parallel_env().action_space("H_0").n,)
    listed = re.findall(r"`([A-Z]+)`", rows["event"][0])
    assert listed == [e.name for e in Event]
    assert info["event"] is Event.NONE


def test_env_card_arguments_match_the_code():
    rows = table_rows(section(CARD, "Arguments"))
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
            assert_same(ast.literal_eval(unticked(cells[0])), actual, f"env card argument {name}")
    # rescue_v0.env and raw_env take the same arguments as parallel_env
    for fn in (rescue_v0.env, rescue_v0.raw_env):
        assert (
            inspect.signature(fn).parameters.keys()
            == inspect.signature(rescue_v0.parallel_env).parameters.keys()
        )


def test_env_card_signature_block_matches_the_code():
    block = re.search(r"``` python\n(rescue_v0\.parallel_env\(.*?\))\n", section(CARD, "Arguments"), re.S)
    assert block, "env card: no signature block for rescue_v0.parallel_env"
    call = ast.parse(block.group(1).replace("*, ", "").replace("**overrides", "_overrides=0"), mode="eval")
    assert isinstance(call.body, ast.Call)
    keywords = {k.arg: ast.literal_eval(k.value) for k in call.body.keywords}
    signature = inspect.signature(rescue_v0.parallel_env).parameters
    assert keywords.pop("_overrides") == 0
    assert keywords == {name: p.default for name, p in signature.items() if p.default is not p.empty}


def test_env_card_rewards_match_the_code():
    rows = table_rows(section(CARD, "Rewards"))
    fields = {f.name: f for f in dataclasses.fields(Rewards)}
    assert set(rows) == set(fields)
    for name, cells in rows.items():
        assert_same(ast.literal_eval(unticked(cells[0])), field_default(fields[name]), f"Rewards.{name}")


def test_env_card_observation_shapes_match_the_code():
    rows = [
        line for line in section(CARD, "Observation Space").splitlines() if re.match(r'^\| `"\w+"`', line)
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
        assert documented == actual, f"env card obs_mode {mode} (view_radius={radius})"


# ---------------------------------------------------------------------- docs/scenarios.md


def test_toml_schema_lists_every_key_with_its_default():
    top = table_rows(section(SCENARIOS_DOC, "Top-level keys", level=3))
    # target_kinds, rewards, terrain and agent_types are the [targets.<kind>], [rewards],
    # [terrain] and [agents.<type>] tables below
    tables = ("target_kinds", "rewards", "terrain", "agent_types")
    fields = {f.name: f for f in dataclasses.fields(Scenario) if f.name not in tables}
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
    assert targets["clear_by"][1] == "required unless `needs` is a table"

    agents = table_rows(section(SCENARIOS_DOC, "`[terrain]` and `[agents.<type>]`", level=3))
    assert list(agents) == [f.name for f in dataclasses.fields(AgentType)]
    assert tomllib.loads(f"v = {unticked(agents['passes'][1])}")["v"] == list(AgentType().passes)
    assert agents["sense_radius"][1] == "omitted"
    assert AgentType().sense_radius is None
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


DOCS_INDEX = ROOT / "docs" / "README.md"
RULES = ROOT / "docs" / "rules.md"


@pytest.mark.parametrize("path", [README, DOCS_INDEX, CARD_FILE, SCENARIOS_DOC, RULES], ids=lambda p: p.name)
def test_python_snippets_run(path, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # snippets that write files (a recorded GIF) write them here
    blocks = python_blocks(path)
    assert blocks, f"{path.name} has no python snippet"
    for i, code in enumerate(blocks):
        exec(compile(code, f"{path.name} snippet {i}", "exec"), {"__name__": "__doc_snippet__"})
    capsys.readouterr()


HOW_TO_PAGES = sorted(
    [CARD_FILE, *(p for p in (ROOT / "docs").glob("*.md") if p.name not in ("benchmark.md", "README.md"))]
)


@pytest.mark.parametrize("path", HOW_TO_PAGES, ids=lambda p: p.name)
def test_every_page_opens_with_what_a_user_does(path):
    """Before its first section a page says how to do its thing, with a command or a snippet."""
    text = path.read_text(encoding="utf-8").split("\n## ", 1)[0]
    assert "How to" in text, f"{path.name}: no 'How to' before the first section"
    assert re.search(r"```(python|sh)\n", text), (
        f"{path.name}: no command or snippet before the first section"
    )


@pytest.mark.parametrize("name", ["integrations.md", "performance.md"])
def test_how_to_snippets_run(name, capsys, tmp_path, monkeypatch):
    """The opening snippets of pages whose other snippets need optional libraries or long runs."""
    monkeypatch.chdir(tmp_path)
    text = (ROOT / "docs" / name).read_text(encoding="utf-8")
    blocks = re.findall(r"<!-- test: how-to -->\n```python\n(.*?)```", text, re.S)
    assert len(blocks) == 1, name
    exec(compile(blocks[0], f"{name} how-to", "exec"), {"__name__": "__doc_snippet__"})
    capsys.readouterr()


def test_docs_index_routes_to_every_page_and_the_readme_links_it():
    index = DOCS_INDEX.read_text(encoding="utf-8")
    page_link = r"\]\(((?:\.\./hadq_env/)?[\w.]+\.md)"
    linked = set(re.findall(page_link + r"(?:#[\w-]+)?\)", index))
    pages = {p.name for p in (ROOT / "docs").glob("*.md")} - {"README.md"}
    assert linked == pages | {"../hadq_env/rescue_v0.md"}
    assert "(docs/README.md)" in README.read_text(encoding="utf-8")
    for page, anchor in re.findall(page_link + r"#([\w-]+)\)", index):
        headings = re.findall(r"^#+ (.+)$", (ROOT / "docs" / page).read_text(encoding="utf-8"), re.M)
        slugs = {re.sub(r"[^\w\- ]", "", h).strip().lower().replace(" ", "-") for h in headings}
        assert anchor in slugs, f"docs/README.md: no section #{anchor} in {page}"


def test_readme_quickstart_prints_what_its_comments_say(capsys):
    text = README.read_text(encoding="utf-8")
    quickstart = re.search(r"<!-- test: quickstart -->\n```python\n(.*?)```", text, re.S)
    assert quickstart, "README.md: no quickstart block"
    exec(compile(quickstart.group(1), "README quickstart", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[-2:] == ["10", "Box(0.0, 1.0, (9, 4, 8), float32)"]


def load_pictures_script():
    spec = importlib.util.spec_from_file_location("make_pictures", ROOT / "docs" / "make_pictures.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_opens_with_the_pictures():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "# hadq-env"
    assert re.fullmatch(r"!\[[^]]+\]\(docs/figures/experiment2\.png\)", lines[2])
    assert re.fullmatch(r"!\[[^]]+\]\(docs/figures/experiment2_greedy\.gif\)", lines[3])
    caption = " ".join(lines[5:8])
    assert "`python docs/make_pictures.py`" in caption
    assert "after 3000 training episodes (seed 0)" in caption
    for name in ("experiment2.png", "experiment2_greedy.gif"):
        size = (ROOT / "docs" / "figures" / name).stat().st_size
        assert 0 < size < 300_000, f"docs/figures/{name}: {size} bytes"


def test_readme_pictures_are_what_the_command_draws():
    """The committed pictures are the script's output with today's renderer and learner: when
    this fails after a change to either, run ``python docs/make_pictures.py``."""
    import imageio.v3 as iio
    from PIL import Image

    pictures = load_pictures_script()
    assert (pictures.EPISODES, pictures.SEED) == (3000, 0)  # as the README's caption says
    np.testing.assert_array_equal(iio.imread(pictures.FRAME), pictures.reset_frame())  # no legend
    frames = pictures.greedy_frames()
    distinct = [f for i, f in enumerate(frames) if i == 0 or not np.array_equal(f, frames[i - 1])]
    np.testing.assert_array_equal(iio.imread(pictures.EPISODE, index=None), np.stack(distinct))
    assert len(distinct) == len(frames) == 19  # 18 steps, every one changes the picture
    with Image.open(pictures.EPISODE) as gif:
        durations = []
        for i in range(gif.n_frames):
            gif.seek(i)
            durations.append(gif.info["duration"])
    step = 1000 // pictures.FPS
    assert durations == [step] * 18 + [step * (1 + pictures.HOLD)]


def test_planner_episodes_are_what_the_command_draws():
    """The reference planner's GIFs (docs/reference_policies.md): when this fails after a
    change to the renderer or the planner, run ``python docs/make_pictures.py planner``."""
    import imageio.v3 as iio

    pictures = load_pictures_script()
    text = (ROOT / "docs" / "reference_policies.md").read_text(encoding="utf-8")
    for path, scenario in pictures.PLANNER_EPISODES.items():
        assert f"](figures/{path.name})" in text
        assert 0 < path.stat().st_size < 300_000, f"{path.name}: {path.stat().st_size} bytes"
        frames = pictures.planner_frames(scenario)
        distinct = [f for i, f in enumerate(frames) if i == 0 or not np.array_equal(f, frames[i - 1])]
        np.testing.assert_array_equal(iio.imread(path, index=None), np.stack(distinct), err_msg=path.name)


def test_env_card_pictures_every_example_map():
    import imageio.v3 as iio

    pictures = load_pictures_script()
    picture = r"!\[[^]]+\]\(\.\./docs/figures/(map_\w+\.png)\)"
    shown = re.findall(r"^- `(\w+\.toml)`.*?" + picture, section(CARD, "Example maps"), re.S | re.M)
    made = pictures.map_pictures()
    assert [(s.name, p.name) for s, p in made.items()] == shown
    assert sorted(s.name for s in made) == sorted(p.name for p in scenarios.MAPS_DIR.glob("*.toml"))
    for source, picture in made.items():
        assert iio.imread(picture).shape[0] == 40 * len(Scenario.from_toml(source).layout) + 64  # legend


def test_every_picture_in_docs_figures_is_what_make_pictures_draws_or_a_report_output():
    """Pixel for pixel: when this fails after a change to the renderer, run
    ``python docs/make_pictures.py`` (the GIF is checked by the README test above)."""
    import imageio.v3 as iio

    pictures = load_pictures_script()
    figures = ROOT / "docs" / "figures"
    stills = pictures.still_pictures()
    reports = set(figures.glob(pictures.REPORT_OUTPUTS))
    episodes = {pictures.EPISODE, *pictures.PLANNER_EPISODES}
    assert not reports & {*stills, *episodes}
    assert set(figures.iterdir()) == {*stills, *episodes, *reports}  # nothing else lives there
    sources = "\n".join(p.read_text(encoding="utf-8") for p in (ROOT / "baselines").rglob("*.py"))
    for report in reports:
        assert f'"{report.name}"' in sources, f"{report.name}: no baselines report writes it"
    assert {p.name for p in stills} >= {"experiment2.png", "aftershock.png", "level_set.png"}
    for path, draw in stills.items():
        assert path.stat().st_size < 20_000, f"{path.name}: {path.stat().st_size} bytes"
        np.testing.assert_array_equal(iio.imread(path), draw(), err_msg=path.name)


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
    assert {"corridor.toml", "large_three_types.toml", "ordered_exit.toml"} <= set(names)
    documented = table_rows(section(SCENARIOS_DOC, "Example files shipped with the package", level=3))
    assert sorted(documented) == names


@pytest.mark.parametrize("name", sorted(p.stem for p in scenarios.MAPS_DIR.glob("*.toml")))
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
