"""Record an episode to an animated GIF or an MP4 video, for a paper, a talk or a README.

```python
from hadq_env import rescue_v0
from hadq_env.record import random_joint_policy, record_episode

env = rescue_v0.parallel_env("experiment2", render_mode="rgb_array")
record_episode(env, random_joint_policy(env, seed=0), "episode.gif", seed=0)
```

Any policy works: a callable that takes the ``observations`` and ``infos`` of the agents in
``env.agents`` (those that must act) and returns their actions, for any PettingZoo ``ParallelEnv``
created with ``render_mode="rgb_array"``. The frames are written by imageio, an optional
extra: ``pip install "hadq-env[record]"`` for GIF (through Pillow), and imageio's ffmpeg
plugin (``pip install imageio-ffmpeg``) for MP4. A GIF keeps the frames exactly (the
renderer's few colours fit the GIF palette); it merges identical consecutive frames into one
that is shown as long as they were (e.g. while every agent bumps into a wall), so it can
have fewer frames than the episode, never a different timing. A GIF loops forever.

``python -m hadq_env.record SCENARIO OUT.gif`` records an episode of random actions.
:func:`record_episode` and the command check the output path (a ``.gif`` or ``.mp4`` name
in an existing, writable directory) and that imageio is installed before they play.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "Policy",
    "Recording",
    "episode_frames",
    "random_joint_policy",
    "random_policy",
    "record_episode",
    "write_video",
]

Policy = Callable[[Mapping[str, Any], Mapping[str, Any]], Mapping[str, Any]]
"""``policy(observations, infos) -> actions``: one action for every agent in ``env.agents``."""

FORMATS = (".gif", ".mp4")


@dataclass(frozen=True)
class Recording:
    """What :func:`record_episode` wrote: the file, its frame rate, the episode's length
    (``steps``; ``steps + 1`` frames were drawn) and every agent's return."""

    path: Path
    fps: float
    steps: int
    returns: dict[str, float]


def random_joint_policy(env: Any, seed: int | None = None) -> Policy:
    """The joint action of every live agent per call, each uniformly random (``Discrete``
    action spaces), drawn from one generator seeded with ``seed``."""
    rng = np.random.default_rng(seed)

    def policy(observations: Mapping[str, Any], infos: Mapping[str, Any]) -> dict[str, Any]:
        return {a: int(rng.integers(env.action_space(a).n)) for a in env.agents}

    return policy


random_policy = random_joint_policy
"""The former name of :func:`random_joint_policy`, kept for existing scripts."""


def episode_frames(
    env: Any, policy: Policy, *, seed: int | None = None, max_steps: int | None = None
) -> tuple[list[np.ndarray], dict[str, float]]:
    """Play one episode (``reset(seed=seed)`` until every agent is done, or ``max_steps``
    steps) and return its ``rgb_array`` frames, the reset's first, and the agents' returns."""
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError(
            f"record: the env must be created with render_mode='rgb_array', got {env.render_mode!r}"
        )
    observations, infos = env.reset(seed=seed)
    frames = [_frame(env.render(), 0)]
    returns = dict.fromkeys(env.possible_agents, 0.0)
    steps = 0
    while env.agents and (max_steps is None or steps < max_steps):
        live = env.agents  # the policy sees only the agents it must act for
        actions = policy({a: observations[a] for a in live}, {a: infos[a] for a in live})
        observations, rewards, _terminations, _truncations, infos = env.step(actions)
        steps += 1
        for agent, reward in rewards.items():
            returns[agent] += float(reward)
        frames.append(_frame(env.render(), steps))
    return frames, returns


def write_video(frames: Sequence[np.ndarray], path: str | Path, *, fps: float) -> Path:
    """Write ``uint8 (height, width, 3)`` frames to ``path``, a ``.gif`` or ``.mp4`` file."""
    path = _checked_path(path)
    suffix = path.suffix.lower()
    if not frames:
        raise ValueError("record: no frames to write")
    if fps <= 0:
        raise ValueError(f"record: fps must be positive, got {fps}")
    iio = _imageio(suffix)
    stack = np.stack(frames)
    if suffix == ".gif":
        iio.imwrite(path, stack, extension=".gif", duration=1000 / fps, loop=0)
        return path
    # macro_block_size=1: any frame size (40 px cells are a multiple of 8 anyway, but other
    # envs' frames may not be), instead of imageio resizing the frames.
    iio.imwrite(path, stack, extension=".mp4", fps=fps, codec="libx264", macro_block_size=1)
    return path


def record_episode(
    env: Any,
    policy: Policy,
    path: str | Path,
    *,
    fps: float | None = None,
    seed: int | None = None,
    max_steps: int | None = None,
) -> Recording:
    """Play one episode of ``env`` with ``policy`` and write it to ``path`` (``.gif`` or
    ``.mp4``) at ``fps`` frames per second (default ``env.metadata["render_fps"]``)."""
    rate = float(fps if fps is not None else env.metadata.get("render_fps", 10))
    _imageio(_checked_path(path).suffix.lower())  # before the episode is played
    frames, returns = episode_frames(env, policy, seed=seed, max_steps=max_steps)
    written = write_video(frames, path, fps=rate)
    return Recording(path=written, fps=rate, steps=len(frames) - 1, returns=returns)


def _frame(frame: Any, step: int) -> np.ndarray:
    array = np.asarray(frame)
    if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3:
        raise ValueError(
            f"record: render() at step {step} gave {array.dtype} {array.shape}, not uint8 (height, width, 3)"
        )
    return array


def _checked_path(path: str | Path) -> Path:
    """``path`` if a video can be written there (a ``.gif`` or ``.mp4`` name in an existing,
    writable directory), checked before an episode is played; else a ValueError saying why."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise ValueError(f"record: cannot write {path.name!r}: the file name must end in .gif or .mp4")
    folder = path.parent
    if not folder.is_dir():
        raise ValueError(f"record: cannot write {str(path)!r}: there is no directory {str(folder)!r}")
    if path.is_dir():
        raise ValueError(f"record: cannot write {str(path)!r}: it is a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"record: cannot write {str(path)!r}: the directory is not writable")
    return path


def _imageio(suffix: str = ".gif") -> Any:
    """imageio's v3 API, with the ffmpeg plugin for ``.mp4``; if missing, what to install."""
    try:
        import imageio.v3 as iio
    except ImportError as err:
        raise _missing('recording needs imageio: run `pip install "hadq-env[record]"`') from err
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401  (imageio's MP4 writer)
        except ImportError as err:
            raise _missing("MP4 needs imageio's ffmpeg plugin: run `pip install imageio-ffmpeg`") from err
    return iio


def _missing(message: str) -> Exception:
    from gymnasium.error import DependencyNotInstalled

    return DependencyNotInstalled(message)


def main(argv: Sequence[str] | None = None) -> int:
    """The command: a mistake in the arguments (an unknown scenario, a bad map or TOML file,
    an output path that cannot be written) prints its message and exits with status 2, a
    missing optional library with status 1; both before the episode is played."""
    parser = argparse.ArgumentParser(
        prog="python -m hadq_env.record", description="Record an episode of random actions."
    )
    parser.add_argument(
        "scenario", help="a preset name, a shipped map's name (aftershock, ...) or a .toml file"
    )
    parser.add_argument("out", help="the .gif or .mp4 file to write")
    parser.add_argument("--seed", type=int, default=0, help="seed of the reset and the actions (0)")
    parser.add_argument("--fps", type=float, default=None, help="frames per second (render_fps, 10)")
    parser.add_argument("--max-steps", type=int, default=None, help="stop after this many steps")
    args = parser.parse_args(argv)
    from gymnasium.error import DependencyNotInstalled

    from hadq_env import rescue_v0

    try:
        out = _checked_path(args.out)
        env = rescue_v0.parallel_env(args.scenario, render_mode="rgb_array")
    except (ValueError, TypeError) as err:
        parser.error(str(err))
    try:
        _imageio(out.suffix.lower())
    except DependencyNotInstalled as err:
        raise SystemExit(f"{parser.prog}: {err}") from None
    rec = record_episode(
        env,
        random_joint_policy(env, args.seed),
        args.out,
        fps=args.fps,
        seed=args.seed,
        max_steps=args.max_steps,
    )
    returns = ", ".join(f"{a} {r:+g}" for a, r in rec.returns.items())
    print(f"wrote {rec.path}: {rec.steps} steps at {rec.fps:g} fps, returns {returns}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
