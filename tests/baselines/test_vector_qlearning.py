"""The batched Q-learner (``--backend vector``) against the scalar one (``--backend scalar``)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from baselines.tabular.backends import BackendOptions, get_backend, run_spec
from baselines.tabular.qlearning import QConfig, _epsilon_greedy, greedy_rollout, train
from baselines.tabular.runs import RunSpec
from baselines.tabular.vector_qlearning import VECTOR, _batches, _TieBreak, train_batch
from hadq_env import Event, Scenario, scenarios
from hadq_env.scenarios import MAPS_DIR

SMALL = """
H.h#
M..m
#..@
"""

# 3 x 7. A joiner enters at (0, 6) (cell 6), which nobody on the map reaches in 4 steps, and
# acts there: up, left (the wall) and right bump, down moves closer to the exit.
JOIN_MAP = """
H.h..#.
.#...m.
M.....@
"""


def _late_h(at: int, max_cycles: int) -> Scenario:
    """JOIN_MAP with a third rescuer, H_1, joining at (0, 6) at the end of step ``at``."""
    join = {"kind": "join", "agent_type": "H", "at": at, "cell": [0, 6]}
    return Scenario.from_ascii(JOIN_MAP, max_cycles=max_cycles, events=(join,))


def test_same_runs_and_greedy_policy_as_the_scalar_learner_on_a_small_map() -> None:
    scn = Scenario.from_ascii(SMALL, max_cycles=40)
    config = QConfig(alpha=0.1)
    seeds = [0, 1, 2]
    batch = train_batch([scn] * 3, config, seeds, episodes=400)
    for r, seed in enumerate(seeds):
        scalar = train(scn, config, seed, episodes=400)
        # Same random stream, same rules: the same numbers, bit for bit.
        assert batch.totals[r] == scalar.totals
        assert batch.lengths[r] == scalar.lengths
        for mine, theirs in zip(batch.q_tables[r], scalar.q_tables, strict=True):
            assert np.array_equal(mine, theirs)
        ours = greedy_rollout(scn, batch.q_tables[r], config)
        ref = greedy_rollout(scn, scalar.q_tables, config)
        assert ours.trajectory == ref.trajectory
        assert ours.events == ref.events
    # And the policy it learned reaches the exit with both agents.
    greedy = greedy_rollout(scn, batch.q_tables[0], config)
    assert [events[-1] for events in greedy.events] == [Event.EXIT, Event.EXIT]


LEVEL_SET = Scenario.from_ascii(
    "H...\nM...\n...@",
    max_cycles=30,
    layout_mode="per_episode",
    num_layouts=20,
    random_targets={"h": 1, "m": 1},
    random_obstacles=0.1,
)
WORLD_EVENTS = Scenario.from_ascii(
    SMALL,
    max_cycles=40,
    events=(
        {"kind": "spawn", "rate": 0.1, "target": "h", "count": 2},
        {"kind": "debris", "rate": 0.05, "count": 2},
    ),
)


@pytest.mark.parametrize(
    "scn",
    [
        LEVEL_SET,
        WORLD_EVENTS,
        # Agents that join (at a fixed step and cell, and at a random step on M's start cell)
        # and one that is recalled: an agent draws and learns only while it is on the grid.
        Scenario.from_ascii(
            JOIN_MAP,
            max_cycles=30,
            events=(
                {"kind": "join", "agent_type": "H", "at": 8, "cell": [0, 6]},
                {"kind": "join", "agent_type": "M", "rate": 0.1, "count": 1},
                {"kind": "leave", "agent": "M_0", "at": 15},
            ),
        ),
        Scenario.from_toml(MAPS_DIR / "aftershock.toml"),
    ],
    ids=["level_set", "world_events", "joins", "aftershock"],
)
def test_runs_that_draw_episodes_are_the_scalar_learners(scn: Scenario) -> None:
    # Run r's layouts and world events come from its own seed, as the scalar learner's env
    # reset with that seed: the same numbers bit for bit, whatever the batch.
    config = QConfig(alpha=0.1)
    batch = train_batch([scn] * 2, config, [0, 5], episodes=60)
    for r, seed in enumerate([0, 5]):
        scalar = train(scn, config, seed, episodes=60)
        assert batch.totals[r] == scalar.totals
        assert batch.lengths[r] == scalar.lengths
        assert batch.exits[r] == scalar.exits
        for mine, theirs in zip(batch.q_tables[r], scalar.q_tables, strict=True):
            assert np.array_equal(mine, theirs)


def test_an_agent_whose_join_never_comes_keeps_an_all_zero_table() -> None:
    """Every episode ends at step 5, before the join due at step 6: H_1 never acts."""
    scn = _late_h(at=6, max_cycles=5)
    config = QConfig(alpha=0.1)
    batch = train_batch([scn] * 2, config, [0, 1], episodes=30)
    assert batch.agents == ["H_0", "M_0", "H_1"]
    for r, seed in enumerate([0, 1]):
        scalar = train(scn, config, seed, episodes=30)
        assert scalar.agents == batch.agents
        assert scalar.lengths == batch.lengths[r] == [5] * 30
        for tables in (scalar.q_tables, batch.q_tables[r]):
            assert np.array_equal(tables[2], np.zeros((21, 4)))
            assert np.count_nonzero(tables[0]) > 0
            assert np.count_nonzero(tables[1]) > 0
        for mine, theirs in zip(batch.q_tables[r], scalar.q_tables, strict=True):
            assert np.array_equal(mine, theirs)


def test_a_joiner_learns_only_from_the_steps_after_it_joined() -> None:
    """H_1 joins at the end of step 4 and acts in step 5, the last: one update per episode,
    always at its entry cell (its 4 steps off the grid leave nothing in its table)."""
    scn = _late_h(at=4, max_cycles=5)
    config = QConfig(alpha=0.1)
    # Seed 0: H_1's one pick (from an all-tied row) is up, a bump: reward -50, and the
    # bootstrap reads the row of the cell it stayed on, all zero before the update.
    expected = np.zeros((21, 4))
    expected[6, 0] = 0.1 * -50.0
    assert np.array_equal(train(scn, config, 0, episodes=1).q_tables[2], expected)
    assert np.array_equal(train_batch([scn], config, [0], episodes=1).q_tables[0][2], expected)
    batch = train_batch([scn] * 2, config, [0, 1], episodes=40)
    for r, seed in enumerate([0, 1]):
        scalar = train(scn, config, seed, episodes=40)
        for tables in (scalar.q_tables, batch.q_tables[r]):
            assert set(np.nonzero(tables[2])[0].tolist()) == {6}
        for mine, theirs in zip(batch.q_tables[r], scalar.q_tables, strict=True):
            assert np.array_equal(mine, theirs)


def test_refills_of_the_random_buffers_keep_each_stream(monkeypatch: pytest.MonkeyPatch) -> None:
    """Buffers of 6 uniforms for 2 agents: a refill in most steps, with 0 or 2 left unread."""
    from baselines.tabular import vector_qlearning

    monkeypatch.setattr(vector_qlearning, "_BLOCK", 6)
    scn = Scenario.from_ascii(SMALL, max_cycles=40)
    config = QConfig(alpha=0.1)
    batch = train_batch([scn] * 2, config, [5, 6], episodes=50)
    for r, seed in enumerate([5, 6]):
        assert batch.totals[r] == train(scn, config, seed, episodes=50).totals


def test_with_five_actions_the_padded_tables_give_the_same_runs() -> None:
    scn = Scenario.from_ascii(SMALL, max_cycles=40, allow_stay=True)
    config = QConfig(alpha=0.1)
    batch = train_batch([scn] * 2, config, [3, 4], episodes=200)
    for r, seed in enumerate([3, 4]):
        scalar = train(scn, config, seed, episodes=200)
        assert batch.totals[r] == scalar.totals
        for mine, theirs in zip(batch.q_tables[r], scalar.q_tables, strict=True):
            assert mine.shape == (12, 5)
            assert np.array_equal(mine, theirs)


@pytest.mark.parametrize("n_actions", range(1, 9))
def test_tie_break_picks_the_scalar_learners_action_for_every_tie_pattern(n_actions: int) -> None:
    """Every pattern of tied maxima, several draws each: the k-th tied action, k = int(u * n),
    and when exploring action int(u * n_actions)."""
    tie_break = _TieBreak(n_actions)
    rows, draws = [], []
    for pattern in range(1, 2**n_actions):
        for u in (0.0, 0.2, 0.5, 0.7, 0.999999):
            rows.append([1.0 if pattern >> a & 1 else -float(a + 1) for a in range(n_actions)])
            draws.append(u)
    values = np.full((len(rows), tie_break.width), -np.inf)
    values[:, :n_actions] = rows
    for explore in (False, True):
        flags = np.full((1, len(draws)), explore)
        got = tie_break.choose(values[None], np.array(draws)[None], flags)[0]
        for row, u, action in zip(rows, draws, got, strict=True):
            uniforms = SimpleNamespace(next=iter([0.0 if explore else 1.0, u]).__next__)
            expected = _epsilon_greedy(row, 0.5, uniforms)  # type: ignore[arg-type]
            assert action == expected, (row, u, explore)


def test_target_counts_share_one_batch_and_match_their_own_runs() -> None:
    config = QConfig(obs_mode="position_targets")
    scns = [scenarios.experiment3(n_targets=n, layout_seed=n) for n in (2, 5)]
    batch = train_batch(scns, config, [7, 8], episodes=30)
    for r, (scn, seed) in enumerate(zip(scns, [7, 8], strict=True)):
        scalar = train(scn, config, seed, episodes=30)
        assert batch.totals[r] == scalar.totals
        assert [t.shape for t in batch.q_tables[r]] == [t.shape for t in scalar.q_tables]


def _spec(experiment: str, key: str, scn: Scenario, seed: int, config: QConfig, episodes: int) -> RunSpec:
    return RunSpec(experiment, key, scn.to_toml(), seed, config, episodes)


def test_backend_is_registered_batches_compatible_specs_and_does_not_depend_on_batching() -> None:
    assert get_backend("vector") is VECTOR
    config = QConfig()
    e1, e2 = scenarios.experiment1(), scenarios.experiment2()
    specs = [_spec("experiment1", "homogeneous", e1, s, config, 3) for s in range(3)]
    specs += [_spec("experiment2", "heterogeneous", e2, s, config, 3) for s in range(3)]
    specs += [
        _spec("experiment3", f"targets-{n}", scenarios.experiment3(n, layout_seed=s), s, config, 3)
        for n in (2, 4)
        for s in range(2)
    ]
    # Experiment 3 is experiment 2's map and rules with other targets, and experiment 1 the
    # same with homogeneous kinds: they share a batch.
    batches = _batches(specs, max_batch=80)
    assert [[s.experiment for s in b] for b in batches] == [
        ["experiment1"] * 3 + ["experiment2"] * 3 + ["experiment3"] * 4,
    ]
    assert [len(b) for b in _batches(specs, max_batch=4)] == [4, 4, 2]
    many = [_spec("experiment2", "heterogeneous", e2, s, config, 3) for s in range(80)]
    assert [len(b) for b in _batches(many, max_batch=256, jobs=2)] == [40, 40]
    assert [len(b) for b in _batches(many, max_batch=256, jobs=4)] == [20, 20, 20, 20]
    assert [len(b) for b in _batches(many, max_batch=256, jobs=8)] == [20, 20, 20, 20]  # MIN_SPLIT
    assert [len(b) for b in _batches(many, max_batch=30, jobs=1)] == [27, 27, 26]
    # position_targets tables of experiment 3 with 8 targets (+ x): 100 * 2**9 states, so a
    # run's tables take 3.3 MB and at most 81 runs fit TABLE_BYTES (256 MiB).
    tabular = QConfig(obs_mode="position_targets")
    e3 = scenarios.experiment3(8, layout_seed=0)
    big = [_spec("experiment3", "targets-8", e3, s, tabular, 3) for s in range(100)]
    assert [len(b) for b in _batches(big, max_batch=256)] == [50, 50]
    together = dict(VECTOR.run(specs, BackendOptions(jobs=1)))
    alone = dict(VECTOR.run(specs[3:4], BackendOptions(jobs=1)))
    assert alone[specs[3]].totals == together[specs[3]].totals
    for spec in (specs[0], specs[3]):  # a homogeneous and a heterogeneous run of one batch
        scalar = run_spec(spec)
        assert together[spec].totals == scalar.totals
        assert together[spec].lengths == scalar.lengths
        assert together[spec].exits == scalar.exits
        assert together[spec].greedy_trajectory == scalar.greedy_trajectory


def _welch_t(a: list[float], b: list[float]) -> float:
    ma, mb = np.mean(a), np.mean(b)
    va, vb = np.var(a, ddof=1), np.var(b, ddof=1)
    return float((ma - mb) / math.sqrt(va / len(a) + vb / len(b)))


@pytest.mark.parametrize("scn", [LEVEL_SET, WORLD_EVENTS], ids=["level_set", "world_events"])
def test_the_greedy_episode_is_the_runs_own_on_worlds_that_draw(scn: Scenario) -> None:
    # The greedy episode resets with the run's seed: its layout and world events are the
    # same in both backends and in every call.
    specs = [_spec("study", "key", scn, seed, QConfig(alpha=0.1), 20) for seed in (0, 5)]
    vector = dict(VECTOR.run(specs, BackendOptions(jobs=1)))
    for spec in specs:
        scalar = run_spec(spec)
        assert vector[spec].greedy_trajectory == scalar.greedy_trajectory
        assert vector[spec].greedy_events == scalar.greedy_events
        assert vector[spec].greedy_total == scalar.greedy_total
        assert run_spec(spec).greedy_trajectory == scalar.greedy_trajectory


def test_learning_curves_are_statistically_indistinguishable_on_experiment2() -> None:
    """Disjoint seeds, so the two samples are independent: the mean per-episode total of the
    last 100 of 400 episodes (the curve is flat there) must not differ between backends
    (Welch |t| < 3), while the same statistic must flag a learner with epsilon 0.5."""
    scn = scenarios.experiment2()
    episodes, tail = 400, 100
    config = QConfig()
    scalar = [np.mean(train(scn, config, s, episodes=episodes).totals[-tail:]) for s in range(8)]
    vec_seeds = list(range(100, 108))
    vec = train_batch([scn] * 8, config, vec_seeds, episodes=episodes)
    vector = [np.mean(t[-tail:]) for t in vec.totals]
    assert abs(_welch_t(scalar, vector)) < 3.0
    noisy = train_batch([scn] * 8, QConfig(epsilon=0.5), vec_seeds, episodes=episodes)
    assert abs(_welch_t(scalar, [np.mean(t[-tail:]) for t in noisy.totals])) > 3.0


def test_exits_per_episode_agree_and_match_the_episode_ends() -> None:
    """Both learners count, per episode, the agents that reached the exit: never more than the
    agents, and exactly the agents whose episode did not run to the horizon."""
    scn = Scenario.from_ascii(SMALL, max_cycles=12)
    config = QConfig(alpha=0.1)
    batch = train_batch([scn, scn], config, [4, 5], episodes=60)
    for r, seed in enumerate([4, 5]):
        scalar = train(scn, config, seed, episodes=60)
        assert batch.exits[r] == scalar.exits
        assert len(scalar.exits) == 60
        for exited, length in zip(scalar.exits, scalar.lengths, strict=True):
            assert 0 <= exited <= 2
            if length < 12:
                assert exited == 2  # the episode ended early: both agents left through the exit
    assert 0 in scalar.exits or 1 in scalar.exits  # some early episodes hit the horizon
    assert 2 in scalar.exits
