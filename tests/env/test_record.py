"""Recording episodes (``hadq_env.record``): GIF frame count, size, pixels and timing exactly,
MP4 where imageio's ffmpeg plugin is installed, and the errors for what cannot be written."""

from __future__ import annotations

import re
import sys

import imageio.v3 as iio
import numpy as np
import pytest
from gymnasium.error import DependencyNotInstalled
from PIL import Image

import hadq_env.record
from hadq_env import Scenario, rescue_v0, scenarios
from hadq_env.record import episode_frames, random_joint_policy, record_episode, write_video

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
CORRIDOR = scenarios.MAPS_DIR / "corridor.toml"

# 2 x 6: H walks the top row to the exit, M the bottom row and then up.
MAP = """
H....@
M.....
"""


def make_env(render_mode: str | None = "rgb_array"):
    return rescue_v0.parallel_env(Scenario.from_ascii(MAP, shaping=0.0), render_mode=render_mode)


def to_the_exit(observations, infos):
    """H right; M right, then up at the last column."""
    return {a: UP if a == "M_0" and infos[a]["position"][1] == 5 else RIGHT for a in observations}


def test_the_policy_sees_only_the_agents_that_act():
    seen = []

    def policy(observations, infos):
        seen.append(sorted(observations))
        assert observations.keys() == infos.keys()
        return to_the_exit(observations, infos)

    episode_frames(make_env(), policy)
    assert seen == [["H_0", "M_0"]] * 5 + [["M_0"]]  # H has left after step 5


def gif_durations(path) -> list[int]:
    with Image.open(path) as im:
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
    return durations


def test_gif_has_every_frame_exactly(tmp_path):
    env = make_env()
    rec = record_episode(env, to_the_exit, tmp_path / "episode.gif", fps=5, seed=0)
    assert rec.path == tmp_path / "episode.gif"
    assert (rec.fps, rec.steps, rec.returns) == (5.0, 6, {"H_0": 96.0, "M_0": 95.0})
    frames = iio.imread(rec.path, index=None)
    assert frames.shape == (7, 80, 240, 3)  # reset + 6 steps; 2 x 6 cells of 40 px
    expected, _ = episode_frames(make_env(), to_the_exit, seed=0)
    np.testing.assert_array_equal(frames, np.stack(expected))  # no colour lost in the palette
    assert gif_durations(rec.path) == [200] * 7
    assert iio.immeta(rec.path, index=None)["loop"] == 0


def wait_then_go():
    """Two steps in which nothing moves (H bumps into the top, M is blocked by H), then
    :func:`to_the_exit`."""
    calls = []

    def policy(observations, infos):
        calls.append(1)
        return dict.fromkeys(observations, UP) if len(calls) <= 2 else to_the_exit(observations, infos)

    return policy


def test_identical_frames_are_merged_with_their_time(tmp_path):
    frames, _ = episode_frames(make_env(), wait_then_go(), seed=0)
    assert len(frames) == 9
    np.testing.assert_array_equal(frames[0], frames[2])
    rec = record_episode(make_env(), wait_then_go(), tmp_path / "wait.gif", fps=10)
    assert rec.steps == 8
    assert iio.imread(rec.path, index=None).shape == (7, 80, 240, 3)
    assert gif_durations(rec.path) == [300] + [100] * 6  # 9 frames' worth of time


def test_default_fps_and_max_steps(tmp_path):
    env = make_env()
    rec = record_episode(env, to_the_exit, tmp_path / "short.gif", max_steps=2)
    assert (rec.fps, rec.steps) == (10.0, 2)
    assert env.agents == ["H_0", "M_0"]  # stopped early
    assert iio.imread(rec.path, index=None).shape == (3, 80, 240, 3)
    assert gif_durations(rec.path) == [100, 100, 100]


def test_random_joint_policy_is_seeded(tmp_path):
    env = rescue_v0.parallel_env("experiment2", render_mode="rgb_array", max_cycles=12)
    first = record_episode(env, random_joint_policy(env, seed=3), tmp_path / "a.gif", seed=3)
    second = record_episode(env, random_joint_policy(env, seed=3), tmp_path / "b.gif", seed=3)
    assert first.returns == second.returns
    assert first.steps == 12
    assert (tmp_path / "a.gif").read_bytes() == (tmp_path / "b.gif").read_bytes()


def test_mp4_where_the_codec_is_installed(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    rec = record_episode(make_env(), to_the_exit, tmp_path / "episode.mp4", fps=5, seed=0)
    frames = iio.imread(rec.path, index=None, plugin="FFMPEG")
    assert frames.shape == (7, 80, 240, 3)


def test_mp4_without_the_codec_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    frames = [np.zeros((40, 80, 3), np.uint8)]
    with pytest.raises(DependencyNotInstalled, match="pip install imageio-ffmpeg"):
        write_video(frames, tmp_path / "x.mp4", fps=10)


def test_without_imageio_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio.v3", None)
    with pytest.raises(DependencyNotInstalled, match=re.escape('pip install "hadq-env[record]"')):
        write_video([np.zeros((40, 80, 3), np.uint8)], tmp_path / "x.gif", fps=10)


def test_bad_requests_name_the_problem(tmp_path):
    with pytest.raises(
        ValueError, match=r"cannot write 'episode\.avi': the file name must end in \.gif or \.mp4"
    ):
        record_episode(make_env(), to_the_exit, tmp_path / "episode.avi")
    with pytest.raises(ValueError, match="render_mode='rgb_array', got 'ansi'"):
        record_episode(make_env("ansi"), to_the_exit, tmp_path / "episode.gif")
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "x.gif", fps=10)
    with pytest.raises(ValueError, match="fps must be positive, got 0"):
        write_video([np.zeros((40, 80, 3), np.uint8)], tmp_path / "x.gif", fps=0)
    assert not list(tmp_path.iterdir())


def test_module_docstring_example_and_command_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    example = re.search(r"```python\n(.*?)```", hadq_env.record.__doc__ or "", re.S)
    assert example
    exec(compile(example.group(1), "hadq_env.record docstring", "exec"), {})
    assert iio.imread(tmp_path / "episode.gif", index=None).shape[1:] == (400, 400, 3)
    assert (
        hadq_env.record.main([str(CORRIDOR), "out.gif", "--seed", "1", "--max-steps", "4", "--fps", "4"]) == 0
    )
    out = capsys.readouterr().out
    assert re.fullmatch(r"wrote out\.gif: 4 steps at 4 fps, returns H_0 [-+]\d+, M_0 [-+]\d+\n", out)
    assert iio.imread(tmp_path / "out.gif", index=None).shape[1:] == (120, 280, 3)
    assert gif_durations(tmp_path / "out.gif")[-1] == 250
