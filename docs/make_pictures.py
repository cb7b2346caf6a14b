"""Regenerate the README's two pictures and the env card's example maps, from a checkout with
the ``[record]`` extra:

    python docs/make_pictures.py

- ``docs/figures/experiment2.png``: the default scenario (``"experiment2"``, the paper's map)
  at reset, as ``render_mode="rgb_array"`` draws it.
- ``docs/figures/experiment2_greedy.gif``: one greedy episode of the paper's independent
  tabular Q-learners (``baselines.qlearning``, paper hyper-parameters) after 3000 training
  episodes with seed 0, at 4 frames per second, holding the last frame for a second.
- ``docs/figures/map_<name>.png``: every example file ``hadq_env/maps/<name>.toml`` at reset,
  for the env card (``docs/rescue.md``).

All are deterministic: running the command again gives the same pixels, and
``tests/test_docs.py`` checks that the files are what this script draws.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # baselines/ runs from a checkout (it is not installed)
    sys.path.insert(0, str(ROOT))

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


def reset_frame(scenario: str | Path = "experiment2") -> np.ndarray:
    env = rescue_v0.parallel_env(scenario, render_mode="rgb_array")
    env.reset(seed=SEED)
    return np.asarray(env.render())


def map_pictures() -> dict[Path, Path]:
    """Example file -> its picture."""
    return {path: FIGURES / f"map_{path.stem}.png" for path in sorted(scenarios.MAPS_DIR.glob("*.toml"))}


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


def main() -> int:
    FIGURES.mkdir(parents=True, exist_ok=True)
    frames = greedy_frames()
    iio.imwrite(FRAME, reset_frame(), extension=".png", optimize=True)
    write_video(frames + [frames[-1]] * HOLD, EPISODE, fps=FPS)
    for source, picture in map_pictures().items():
        iio.imwrite(picture, reset_frame(source), extension=".png", optimize=True)
    for path in (FRAME, EPISODE, *map_pictures().values()):
        print(f"{path.relative_to(ROOT)}: {path.stat().st_size} bytes")
    print(f"greedy episode: {len(frames) - 1} steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
