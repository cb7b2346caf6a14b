"""The batch engine's faster paths equal the plain paths they stand for.

Each fast path is a named function of :mod:`hadq_env.vector`, and each test here runs it
beside the plain path on the same episodes: the reset that replays fixed layouts
(``Batch._replay``) and the general reset; the moves and masks compiled once over fixed
obstacles (``Tables.static_next``, ``type_static_next``) and those read per env
(``Batch.walled``); the vector env's packed mask tables and
:func:`hadq_env.vector.observe.action_masks`; discovery from the table of Chebyshev
distances and from the cells' coordinates; ``_env_major``'s strided copies and numpy's
transposing copy.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hadq_env import Scenario
from hadq_env.scenarios import MAPS_DIR
from hadq_env.vector import RescueVectorEnv, observe
from hadq_env.vector.env import _env_major
from tests.vector.strategies import capability_scenarios, scenario_batches

# What the rules read of a batch (``joined`` aside: the replay leaves it, and only world
# events, which never take the replay, read it).
STATE = (
    "pos", "active", "on_grid", "exited", "events", "t", "layout", "obstacle", "cell_slot",
    "cell_present", "cell_rubble", "target_cell", "target_kind", "present", "visitors",
    "helpers", "vcount", "deadline", "counts_at", "find_at", "needs_at", "discovered",
    "found", "cell_mask", "needs_reset",
)  # fmt: skip


def _plain(vec: RescueVectorEnv) -> RescueVectorEnv:
    """``vec`` on the plain paths: every reset the general one, moves and masks per env."""
    vec._batch._any_draws = True
    vec._tables = vec._batch.tables = dataclasses.replace(vec._tables, per_env_obstacles=True)
    return vec


def _same_state(fast: RescueVectorEnv, plain: RescueVectorEnv) -> None:
    for name in STATE:
        np.testing.assert_array_equal(getattr(fast._batch, name), getattr(plain._batch, name), err_msg=name)


def _masks_equal_the_plain_path(vec: RescueVectorEnv) -> None:
    b = vec._batch
    show = observe.shown(b)
    plain = np.ascontiguousarray(observe.action_masks(b, show))
    np.testing.assert_array_equal(vec._masks(vec._show()), plain)


def _run(fast: RescueVectorEnv, plain: RescueVectorEnv, steps: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for out_fast, out_plain in zip(fast.reset(seed=seed), plain.reset(seed=seed), strict=True):
        np.testing.assert_equal(out_fast, out_plain)
    for _ in range(steps):
        _same_state(fast, plain)
        _masks_equal_the_plain_path(fast)
        actions = rng.integers(0, fast.n_actions, (fast.num_envs, fast.n_agents))
        for out_fast, out_plain in zip(fast.step(actions), plain.step(actions), strict=True):
            np.testing.assert_equal(out_fast, out_plain)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(batch=scenario_batches(), seed=st.integers(0, 2**31))
def test_the_replay_reset_and_the_packed_masks_equal_the_plain_paths(
    batch: tuple[list[Scenario], bool], seed: int
) -> None:
    scns, _ = batch
    scns = [s.replace(max_cycles=6) for s in scns]  # episodes end, so envs reset inside the run
    fast = RescueVectorEnv(scns, len(scns), obs_mode="grid")
    plain = _plain(RescueVectorEnv(scns, len(scns), obs_mode="grid"))
    _run(fast, plain, 14, seed)


@settings(max_examples=25, deadline=None)
@given(scn=capability_scenarios(), n_envs=st.integers(1, 3), seed=st.integers(0, 2**31))
def test_fast_paths_with_capabilities(scn: Scenario, n_envs: int, seed: int) -> None:
    scn = scn.replace(max_cycles=6)
    try:
        fast = RescueVectorEnv(scn, n_envs, obs_mode="position")
    except ValueError:
        assume(False)  # no valid layout drawn
    plain = _plain(RescueVectorEnv(scn, n_envs, obs_mode="position"))
    plain._batch._chebyshev = None  # discovery from the cells' coordinates
    _run(fast, plain, 14, seed)


def test_discovery_from_the_distance_table_equals_the_coordinates() -> None:
    flood = Scenario.from_toml(MAPS_DIR / "flood.toml")
    fast = RescueVectorEnv(flood, 8, obs_mode="position")
    plain = RescueVectorEnv(flood, 8, obs_mode="position")
    assert fast._batch._chebyshev is not None
    plain._batch._chebyshev = None
    _run(fast, plain, 60, 3)


@given(n=st.integers(1, 6), e=st.sampled_from([1, 3, 255, 256, 300]))
def test_env_major_equals_the_transposing_copy(n: int, e: int) -> None:
    a = np.arange(n * e, dtype=np.int64).reshape(n, e) % 7
    np.testing.assert_array_equal(_env_major(a), np.array(a.T, order="C"))
    np.testing.assert_array_equal(_env_major(a, np.float32), np.array(a.T, np.float32, order="C"))
