"""Per-episode layouts and level sets (docs/rules.md): the layout index drawn from the reset
seed, layout ``i`` a pure function of the scenario and ``i``, ``options["layout"]``,
``infos["layout"]``, random obstacles that keep every target and the exit reachable."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils import seeding

from hadq_env import Scenario, graph, rescue_v0
from hadq_env.env import RescueParallelEnv

MAP = """
H.......
M.......
........
.......@
"""


def level_set(**fields: object) -> Scenario:
    fields.setdefault("random_targets", {"h": 2, "m": 1})
    fields.setdefault("random_obstacles", 0.25)
    return Scenario.from_ascii(MAP, layout_mode="per_episode", **fields)


def targets_of(env: RescueParallelEnv) -> list[int]:
    return list(env.core_state.target_cell)


def expected_layout(scn: Scenario, index: int) -> tuple[list[int], list[tuple[int, int]]]:
    """Layout ``index`` by the documented rule, on MAP (no fixed targets): obstacles on
    ``int(density * candidates)`` cells drawn without replacement among the free cells that
    are not a start or the exit, redrawn until the exit is reachable; then the random targets
    uniformly among the free reachable cells (kinds in alphabetical order), numbered in
    reading order."""
    rng = np.random.default_rng(np.random.SeedSequence([scn.layout_seed, index]))
    base = np.zeros((4, 8), bool)
    starts, exit_cell = [(0, 0), (1, 0)], (3, 7)
    candidates = [(r, c) for r in range(4) for c in range(8) if (r, c) not in (*starts, exit_cell)]
    while True:
        grid = base.copy()
        for k in rng.choice(len(candidates), size=int(scn.random_obstacles * len(candidates)), replace=False):
            grid[candidates[int(k)]] = True
        reach = graph.reachable(grid, starts, exit_cell)
        if reach[exit_cell]:
            break
    free = [cell for cell in candidates if not grid[cell] and reach[cell]]
    picks = rng.choice(len(free), size=3, replace=False)
    targets = sorted(free[int(k)] for k in picks)
    obstacles = [r * 8 + c for r in range(4) for c in range(8) if grid[r, c]]
    return obstacles, targets


def test_layout_index_is_drawn_from_the_reset_seed() -> None:
    scn = level_set(num_layouts=50, start_layout=100)
    env = rescue_v0.parallel_env(scn)
    _, infos = env.reset(seed=4)
    rng, _ = seeding.np_random(4)
    expected = 100 + int(rng.integers(50))
    assert infos["H_0"]["layout"] == expected
    assert env.world.layout_index == expected
    first = (targets_of(env), env.world.obstacle)
    env.reset(seed=4)
    assert (targets_of(env), env.world.obstacle) == first


def test_layout_i_does_not_depend_on_the_resets_before_it() -> None:
    scn = level_set()
    a = rescue_v0.parallel_env(scn)
    b = rescue_v0.parallel_env(scn)
    a.reset(seed=0, options={"layout": 7})
    for seed in range(5):
        b.reset(seed=seed)
    b.reset(options={"layout": 7})
    assert a.world.obstacle == b.world.obstacle
    assert targets_of(a) == targets_of(b)
    obstacles, targets = expected_layout(scn, 7)
    assert [c for c in range(32) if a.world.obstacle[c]] == obstacles
    assert list(scn.layout_at(7).targets) == targets
    assert a.world.target_cell == tuple(r * 8 + c for r, c in targets)


def test_unlimited_layouts_draw_an_index_below_2_to_the_24() -> None:
    env = rescue_v0.parallel_env(level_set())
    _, infos = env.reset(seed=1)
    rng, _ = seeding.np_random(1)
    assert infos["M_0"]["layout"] == int(rng.integers(2**24))


def test_the_layout_option_does_not_change_the_event_stream() -> None:
    from hadq_env import WorldEvent

    scn = level_set(events=[WorldEvent("debris", rate=0.5, count=2)])
    a = rescue_v0.parallel_env(scn)
    b = rescue_v0.parallel_env(scn)
    a.reset(seed=3)
    b.reset(seed=3, options={"layout": 12345})
    assert a.core_state.uniforms == b.core_state.uniforms


def test_fixed_mode_reports_layout_minus_one_and_rejects_the_option() -> None:
    env = rescue_v0.parallel_env("experiment3")
    _, infos = env.reset(seed=0)
    assert {i["layout"] for i in infos.values()} == {-1}
    with pytest.raises(ValueError, match="needs layout_mode='per_episode'"):
        env.reset(options={"layout": 3})


def test_fixed_mode_random_obstacles_are_drawn_once_with_the_layout_seed() -> None:
    scn = Scenario.from_ascii(MAP, random_obstacles=0.3, random_targets={"h": 1}, layout_seed=5)
    env = rescue_v0.parallel_env(scn)
    env.reset(seed=0)
    first = env.world.obstacle
    env.reset(seed=1)
    assert env.world.obstacle == first
    assert sum(first) == int(0.3 * (32 - 3))


def test_random_obstacles_keep_every_target_and_the_exit_reachable() -> None:
    scn = level_set(random_obstacles=0.5)
    for i in range(30):
        layout = scn.layout_at(i)
        reach = graph.reachable(layout.obstacles, list(layout.agent_starts), layout.exit)
        assert reach[layout.exit]
        assert all(reach[cell] for cell in layout.targets)
        assert not any(layout.obstacles[cell] for cell in (*layout.agent_starts, layout.exit))


def test_other_option_keys_are_ignored() -> None:
    env = rescue_v0.parallel_env(level_set(num_layouts=3))
    env.reset(seed=0, options={"something": 1})


def test_bad_layout_option() -> None:
    env = rescue_v0.parallel_env(level_set())
    with pytest.raises(ValueError, match=r"options\['layout'\] must be a non-negative integer"):
        env.reset(options={"layout": -1})
