"""The commands as a user runs them, each in a subprocess: a mistake in the arguments prints
its message and exits with status 2, a missing optional library names the extra to install
and exits with status 1, never with a traceback; and the library helpers that need an extra
say which."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from gymnasium.error import DependencyNotInstalled

from hadq_env import Scenario, integrations, rescue_v0
from hadq_env.record import record_episode

ROOT = Path(__file__).resolve().parents[2]


def run(module: str, *args: str, block: tuple[str, ...] = ()) -> subprocess.CompletedProcess[str]:
    """``python -m module args`` from the checkout, with the modules of ``block`` made
    unimportable (as if not installed)."""
    code = (
        "import runpy, sys\n"
        f"for name in {block!r}:\n"
        "    sys.modules[name] = None\n"
        f"sys.argv = [{module!r}, *{list(args)!r}]\n"
        f"runpy.run_module({module!r}, run_name='__main__', alter_sys=True)\n"
    )
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    return subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def bad_toml(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("maps") / "bad.toml"
    path.write_text('layout = ["H..?", "...@"]\n', encoding="utf-8")
    return path


def usage_error(proc: subprocess.CompletedProcess[str], prog: str, message: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"usage: {prog} ")
    assert proc.stderr.endswith(f"{prog}: error: {message}\n"), proc.stderr
    assert proc.stdout == ""


@pytest.mark.parametrize("module", ["hadq_env.play", "hadq_env.record"])
def test_unknown_scenario(module: str) -> None:
    args = ["nosuchmap"] if module == "hadq_env.play" else ["nosuchmap", "out.gif"]
    usage_error(
        run(module, *args),
        f"python -m {module}",
        "unknown scenario 'nosuchmap'; presets: experiment1, experiment2, experiment3; shipped maps: "
        "aftershock, collapsed_building, corridor, detour, flood, joint, large_three_types, level_set, "
        "ordered_exit, rubble, scout, stretcher",
    )


@pytest.mark.parametrize("module", ["hadq_env.play", "hadq_env.record"])
def test_bad_map_character_in_a_toml_file(module: str, bad_toml: Path) -> None:
    args = [str(bad_toml)] if module == "hadq_env.play" else [str(bad_toml), "out.gif"]
    proc = run(module, *args)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert (
        f"python -m {module}: error: {bad_toml}: map row 0, column 3: unknown map character '?'"
        in proc.stderr
    )


@pytest.mark.parametrize("name", ["corridor", "corridor.toml"])
def test_record_a_shipped_map_by_name(name: str, tmp_path: Path) -> None:
    out = tmp_path / "corridor.gif"
    proc = run("hadq_env.record", name, str(out), "--max-steps", "2")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"wrote {out}: 2 steps at 10 fps, returns H_0 ")
    assert out.stat().st_size > 0


def test_record_a_misspelt_shipped_map(tmp_path: Path) -> None:
    usage_error(
        run("hadq_env.record", "aftershok.toml", str(tmp_path / "x.gif")),
        "python -m hadq_env.record",
        "scenario file 'aftershok.toml' not found, and it is no shipped map (did you mean 'aftershock'?); "
        "presets: experiment1, experiment2, experiment3; shipped maps: aftershock, collapsed_building, "
        "corridor, detour, flood, joint, large_three_types, level_set, ordered_exit, rubble, scout, "
        "stretcher",
    )


def test_play_unknown_obs_mode() -> None:
    usage_error(
        run("hadq_env.play", "--obs", "postion"),
        "python -m hadq_env.play",
        "argument --obs: invalid choice: 'postion' (choose from 'flat', 'grid', 'position', "
        "'position_targets')",
    )


def test_play_bad_override() -> None:
    usage_error(
        run("hadq_env.play", "--max-cycles", "0"),
        "python -m hadq_env.play",
        "max_cycles must be a positive integer, got 0",
    )


@pytest.mark.parametrize(
    ("out", "message"),
    [
        (
            "{tmp}/nodir/x.gif",
            "record: cannot write '{tmp}/nodir/x.gif': there is no directory '{tmp}/nodir'",
        ),
        ("{tmp}/x.avi", "record: cannot write 'x.avi': the file name must end in .gif or .mp4"),
        ("{tmp}/folder.gif", "record: cannot write '{tmp}/folder.gif': it is a directory"),
    ],
)
def test_record_checks_the_output_path(tmp_path: Path, out: str, message: str) -> None:
    (tmp_path / "folder.gif").mkdir()
    proc = run("hadq_env.record", "experiment2", out.format(tmp=tmp_path))
    usage_error(proc, "python -m hadq_env.record", message.format(tmp=tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.gif"]


def test_record_checks_the_path_before_playing(tmp_path: Path) -> None:
    played = []

    def policy(observations: object, infos: object) -> dict[str, int]:
        played.append(1)
        return {"H_0": 0}

    env = rescue_v0.parallel_env(Scenario.from_ascii("H.@"), render_mode="rgb_array")
    with pytest.raises(ValueError, match=r"there is no directory '.*nodir'"):
        record_episode(env, policy, tmp_path / "nodir" / "x.gif")
    assert played == []


def test_record_without_imageio_names_the_extra(tmp_path: Path) -> None:
    proc = run("hadq_env.record", "experiment2", str(tmp_path / "x.gif"), block=("imageio", "imageio.v3"))
    assert proc.returncode == 1
    assert (
        proc.stderr
        == 'python -m hadq_env.record: recording needs imageio: run `pip install "hadq-env[record]"`\n'
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("script", "block", "missing", "extra"),
    [
        ("sb3_ppo", ("stable_baselines3",), "stable_baselines3", "sb3"),
        ("torchrl_ippo", ("torchrl",), "torchrl", "torchrl"),
        ("rllib_ppo", ("ray",), "ray", "rllib"),
    ],
)
def test_deep_rl_script_without_its_library_names_the_extra(
    script: str, block: tuple[str, ...], missing: str, extra: str, tmp_path: Path
) -> None:
    proc = run(f"baselines.{script}", "--out", str(tmp_path / "out"), block=block)
    assert proc.returncode == 1
    assert proc.stderr == (
        f"python -m baselines.{script} needs {missing}, which is not installed: "
        f'run `pip install "hadq-env[{extra}]"`\n'
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("name", "blocked", "extra"),
    [
        ("torchrl_env", "torchrl", "torchrl"),
        ("sb3_vec_env", "supersuit", "sb3"),
        ("rllib_env", "ray", "rllib"),
        ("benchmarl_task", "benchmarl", "benchmarl"),
    ],
)
def test_integration_helper_without_its_library_names_the_extra(
    name: str, blocked: str, extra: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, blocked, None)
    helper = getattr(integrations, name)
    with pytest.raises(DependencyNotInstalled) as caught:
        helper() if name in ("rllib_env", "benchmarl_task") else helper(rescue_v0.parallel_env())
    assert str(caught.value) == (
        f'{name} needs {blocked}, which is not installed: run `pip install "hadq-env[{extra}]"`'
    )
