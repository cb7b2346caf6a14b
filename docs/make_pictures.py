"""Regenerate every picture under ``docs/figures/`` that is not a report output, from a
checkout with the ``[record]`` extra:

    python docs/make_pictures.py

(The ``fig*.png`` there are copied from the reports of ``baselines``; see
``docs/reproduction.md`` and ``docs/experiments.md``.)

- ``docs/figures/experiment2.png``: the default scenario (``"experiment2"``, the paper's map)
  at reset, as ``render_mode="rgb_array"`` draws it.
- ``docs/figures/experiment2_greedy.gif``: one greedy episode of the paper's independent
  tabular Q-learners (``baselines.qlearning``, paper hyper-parameters) after 3000 training
  episodes with seed 0, at 4 frames per second, holding the last frame for a second.
- ``docs/figures/planner_experiment2.gif`` and ``planner_joint.gif``: one episode of the
  reference planner (``baselines.benchmark.planner``, no training) on ``"experiment2"`` and
  on ``joint.toml`` from ``reset(seed=0)``, at 4 frames per second, holding the last frame
  for a second (``python docs/make_pictures.py planner`` draws only these two).
- ``docs/figures/map_<name>.png``: every example file ``hadq_env/maps/<name>.toml`` at reset,
  with the legend strip (``render_legend=True``), for the env card (``hadq_env/rescue_v0.md``).
- ``docs/figures/aftershock.png``: ``aftershock.toml`` (``roster="fixed"``) after 45 random
  steps from ``reset(seed=2)``, the actions drawn by ``numpy.random.default_rng(0)``, with
  the legend strip.
- ``docs/figures/level_set.png``: layouts 0, 1 and 2 of ``level_set.toml`` side by side,
  16 px of white between them.

The still pictures are palette PNGs (the renderer's few colours, exactly). All are
deterministic: running the command again gives the same pixels, and ``tests/project/test_docs.py``
checks that every file is what this script draws.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # baselines/ runs from a checkout (it is not installed)
    sys.path.insert(0, str(ROOT))

from baselines.benchmark.planner import planner_actions  # noqa: E402
from baselines.tabular.qlearning import QConfig, greedy_rollout, train  # noqa: E402
from hadq_env import rescue_v0, scenarios  # noqa: E402
from hadq_env.record import episode_frames, write_video  # noqa: E402

FIGURES = ROOT / "docs" / "figures"
FRAME = FIGURES / "experiment2.png"
EPISODE = FIGURES / "experiment2_greedy.gif"
EPISODES = 3000
SEED = 0
FPS = 4
HOLD = 4  # extra copies of the last frame: a one-second pause before the GIF loops
AFTERSHOCK = FIGURES / "aftershock.png"
AFTERSHOCK_STEPS = 45
LEVEL_SET = FIGURES / "level_set.png"
LEVEL_SET_LAYOUTS = (0, 1, 2)
LEVEL_SET_GAP = 16  # px of white between two layouts
PLANNER_EPISODES: dict[Path, str | Path] = {
    FIGURES / "planner_experiment2.gif": "experiment2",
    FIGURES / "planner_joint.gif": scenarios.MAPS_DIR / "joint.toml",
}
"""Each planner GIF -> the scenario it plays."""
REPORT_OUTPUTS = "fig*.png"  # under FIGURES: copied from the baselines' reports, not drawn here


def reset_frame(scenario: str | Path = "experiment2", *, legend: bool = False) -> np.ndarray:
    env = rescue_v0.parallel_env(scenario, render_mode="rgb_array", render_legend=legend)
    env.reset(seed=SEED)
    return np.asarray(env.render())


def map_pictures() -> dict[Path, Path]:
    """Example file -> its picture."""
    return {path: FIGURES / f"map_{path.stem}.png" for path in sorted(scenarios.MAPS_DIR.glob("*.toml"))}


def aftershock_frame() -> np.ndarray:
    """The dynamic world in mid-episode: debris, a spawned victim, an opened wall, a joiner."""
    env = rescue_v0.parallel_env(
        scenarios.MAPS_DIR / "aftershock.toml", render_mode="rgb_array", roster="fixed", render_legend=True
    )
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(AFTERSHOCK_STEPS):
        env.step({a: int(rng.integers(4)) for a in env.agents})
    return np.asarray(env.render())


def level_set_frame() -> np.ndarray:
    """A few layouts of the level set, left to right."""
    env = rescue_v0.parallel_env(scenarios.MAPS_DIR / "level_set.toml", render_mode="rgb_array")
    frames = []
    for layout in LEVEL_SET_LAYOUTS:
        env.reset(seed=SEED, options={"layout": layout})
        frames.append(np.asarray(env.render()))
    gap = np.full((frames[0].shape[0], LEVEL_SET_GAP, 3), 255, np.uint8)
    return np.concatenate([part for f in frames for part in (gap, f)][1:], axis=1)


def still_pictures() -> dict[Path, Callable[[], np.ndarray]]:
    """Every still picture this script draws -> the function that draws it."""
    pictures: dict[Path, Callable[[], np.ndarray]] = {FRAME: reset_frame}
    for source, picture in map_pictures().items():
        pictures[picture] = partial(reset_frame, source, legend=True)
    pictures[AFTERSHOCK] = aftershock_frame
    pictures[LEVEL_SET] = level_set_frame
    return pictures


def write_png(frame: np.ndarray, path: Path) -> None:
    """``frame`` as a palette PNG: the renderer's few colours, each kept exactly."""
    colours, index = np.unique(frame.reshape(-1, 3), axis=0, return_inverse=True)
    if len(colours) > 256:
        raise ValueError(f"{path.name}: {len(colours)} colours do not fit a palette PNG")
    height, width = frame.shape[:2]
    image = Image.frombytes("P", (width, height), index.astype(np.uint8).tobytes())
    image.putpalette(colours.astype(np.uint8).tobytes())
    image.save(path, optimize=True)


def greedy_frames() -> list[np.ndarray]:
    """Train the Q-learners, then record their greedy episode (ties to the lowest action, as
    ``greedy_rollout`` breaks them); checked against ``greedy_rollout``'s trajectory."""
    scenario = scenarios.experiment2()
    config = QConfig()
    tables = train(scenario, config, SEED, episodes=EPISODES).q_tables
    env = rescue_v0.parallel_env(scenario, obs_mode=config.obs_mode, render_mode="rgb_array")
    index = {a: i for i, a in enumerate(env.possible_agents)}
    cells: dict[str, list[tuple[int, int]]] = {a: [] for a in env.possible_agents}

    def greedy(observations: dict[str, Any], infos: dict[str, Any]) -> dict[str, int]:
        for a, info in infos.items():
            cells[a].append((int(info["position"][0]), int(info["position"][1])))
        return {a: int(np.argmax(tables[index[a]][int(obs)])) for a, obs in observations.items()}

    frames, _ = episode_frames(env, greedy, seed=SEED)
    expected = greedy_rollout(scenario, tables, config).trajectory
    for a, i in index.items():
        if cells[a] != expected[i][: len(cells[a])]:
            raise RuntimeError(f"the recorded episode of {a} differs from greedy_rollout's")
    return frames


def planner_frames(scenario: str | Path) -> list[np.ndarray]:
    """One episode of the reference planner on ``scenario`` from ``reset(seed=SEED)``."""
    env = rescue_v0.parallel_env(scenario, render_mode="rgb_array")
    frames, _ = episode_frames(env, lambda observations, infos: planner_actions(env), seed=SEED)
    return frames


def write_planner_episodes() -> None:
    for path, scenario in PLANNER_EPISODES.items():
        frames = planner_frames(scenario)
        write_video(frames + [frames[-1]] * HOLD, path, fps=FPS)
        print(f"{path.relative_to(ROOT)}: {path.stat().st_size} bytes, {len(frames) - 1} steps")


def main(argv: list[str] | None = None) -> int:
    FIGURES.mkdir(parents=True, exist_ok=True)
    if (argv if argv is not None else sys.argv[1:]) == ["planner"]:
        write_planner_episodes()
        return 0
    write_planner_episodes()
    frames = greedy_frames()
    write_video(frames + [frames[-1]] * HOLD, EPISODE, fps=FPS)
    for picture, draw in still_pictures().items():
        write_png(draw(), picture)
    for path in (EPISODE, *still_pictures()):
        print(f"{path.relative_to(ROOT)}: {path.stat().st_size} bytes")
    print(f"greedy episode: {len(frames) - 1} steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
