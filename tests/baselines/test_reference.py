"""The reference policies ``leave`` and ``planner`` (baselines/benchmark/planner.py and
reference.py) and the ladder tasks they rank (no torch)."""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np
import pytest

from baselines.benchmark.algos import ALGOS
from baselines.benchmark.evaluation import EVAL_SEED_OFFSET, evaluate, random_legal_actions
from baselines.benchmark.planner import leave_actions, planner_actions
from baselines.benchmark.reference import (
    MirrorDiverged,
    leave_policy,
    planner_policy,
    train_leave,
    train_planner,
)
from baselines.benchmark.tasks import MISSION, TASKS
from hadq_env import rescue_v0
from hadq_env.core import Event
from hadq_env.scenario import Scenario
from hadq_env.scenarios import MAPS_DIR

LADDER = ("detour", "joint", "rubble", "scout")
SEED = EVAL_SEED_OFFSET  # the evaluation seed of a run with seed 0

# Tasks whose rewards pay walking straight out more than the planner's full rescue: their
# rewards are the paper's or the task's own and stay as they are (docs/reference_policies.md).


def _mean(records: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in records]))


def test_the_reference_policies_are_registered_without_torch() -> None:
    names = list(ALGOS)
    assert names.index("leave") == names.index("random") + 1
    assert names.index("planner") == names.index("random") + 2
    for name in ("leave", "planner"):
        assert not ALGOS[name].needs_torch
        assert ALGOS[name].config() == {}
    assert set(LADDER) <= set(TASKS)
    for name in LADDER:
        task = TASKS[name]
        assert (task.eval_every * 5, task.tabular, task.overrides) == (task.budget, True, MISSION)
        assert task.budget <= 120_000  # small maps: a small budget
        scn = task.train_scenario()
        assert len(scn.agent_ids) in (2, 3)
        assert 60 <= scn.max_cycles <= 100


@pytest.mark.parametrize("name", ["experiment2", *LADDER])
def test_the_planner_rescues_everyone_and_leaves(name: str) -> None:
    task = TASKS[name]
    records = evaluate(task, planner_policy(task, SEED), seed=SEED, episodes=8)
    assert [r["success"] for r in records] == [True] * 8
    assert [r["rescue_rate"] for r in records] == [1.0] * 8


def _shortest_exit_paths(task_name: str) -> list[int]:
    """Per map agent, the length of its shortest path to the exit (a BFS of its own, on maps
    without terrain or rubble on the way)."""
    p = TASKS[task_name].eval_scenario().parsed
    rows, cols = p.rows, p.cols
    dist = {p.exit: 0}
    queue = deque([p.exit])
    while queue:
        r, c = queue.popleft()
        for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= nr < rows and 0 <= nc < cols and not p.obstacles[nr, nc] and (nr, nc) not in dist:
                dist[nr, nc] = dist[r, c] + 1
                queue.append((nr, nc))
    return [dist[tuple(s)] for s in p.agent_starts]


@pytest.mark.parametrize("name", ["experiment2", "corridor", *LADDER])
def test_leave_walks_everyone_out_by_shortest_paths(name: str) -> None:
    task = dataclasses.replace(TASKS[name], overrides={})  # the map's own rules: the exit open
    longest = max(_shortest_exit_paths(name))
    # Stepping onto the open exit is the step that leaves: no extra step.
    for record in evaluate(task, leave_policy(task, SEED), seed=SEED, episodes=8):
        assert record["makespan"] == longest
    env = rescue_v0.parallel_env(task.eval_scenario())
    env.reset(seed=SEED)
    events = {}
    while env.agents:
        _, _, terminated, _, infos = env.step(leave_actions(env))
        events.update({a: infos[a]["event"] for a, done in terminated.items() if done})
    assert events == {a: Event.EXIT for a in env.possible_agents}


@pytest.mark.parametrize("name", LADDER)
def test_leave_waits_at_the_missions_closed_exit(name: str) -> None:
    task = TASKS[name]
    assert task.train_scenario().exit_requires_clear
    records = evaluate(task, leave_policy(task, SEED), seed=SEED, episodes=4)
    cycles = task.eval_scenario().max_cycles
    assert [(r["rescue_rate"], r["success"], r["makespan"]) for r in records] == [(0.0, False, cycles)] * 4


@pytest.mark.parametrize("name", list(TASKS))
def test_neither_policy_collides_or_bumps(name: str) -> None:
    for seed in range(SEED, SEED + 3):
        for plan in (leave_actions, planner_actions):
            env = rescue_v0.parallel_env(TASKS[name].eval_scenario())
            env.reset(seed=seed)
            while env.agents:
                _, _, _, _, infos = env.step(plan(env))
                for info in infos.values():
                    assert info["event"] not in (Event.COLLISION, Event.BUMP), (seed, plan.__name__)


@pytest.mark.parametrize("name", list(TASKS))
def test_both_run_on_every_task(name: str) -> None:
    task = TASKS[name]
    for factory in (leave_policy, planner_policy):
        records = evaluate(task, factory(task, SEED), seed=SEED, episodes=2)
        assert len(records) == 2
        assert all(0.0 <= r["rescue_rate"] <= 1.0 for r in records)


def test_the_mirror_must_play_the_vector_envs_episode() -> None:
    task = TASKS["level_set"]  # every seed plays another layout
    with pytest.raises(MirrorDiverged, match="mirror"):
        evaluate(task, planner_policy(task, SEED), seed=SEED + 100, episodes=4)
    env = task.make_env(2, seed=SEED, evaluation=True)
    obs, infos = env.reset(seed=SEED)
    infos["position"] = infos["position"].copy()
    infos["position"][1, 0, 0] += 1
    with pytest.raises(MirrorDiverged, match="environment 1 at step 0"):
        planner_policy(task, SEED)(obs, infos, np.random.default_rng(0))


def test_a_policy_plays_its_evaluation_again_from_the_start() -> None:
    task = TASKS["aftershock"]
    policy = planner_policy(task, SEED)
    first = evaluate(task, policy, seed=SEED, episodes=3)
    assert evaluate(task, policy, seed=SEED, episodes=3) == first


def test_train_functions_evaluate_once_with_the_evaluation_seed() -> None:
    task = TASKS["corridor"]
    for train in (train_leave, train_planner):
        result = train(task, 0, 5000)
        assert result.train_env_steps == 0
        assert len(result.evals) == task.eval_episodes
        assert {e["policy"] for e in result.evals} == {"sampled"}
        assert {e["env_steps"] for e in result.evals} == {0}
    assert all(e["success"] for e in train_planner(task, 0, 0).evals)


def test_planner_actions_play_a_parallel_env() -> None:
    env = rescue_v0.parallel_env(TASKS["joint"].eval_scenario(), render_mode=None)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        actions = planner_actions(env)
        assert set(actions) == set(env.agents)
        env.step(actions)
        steps += 1
    assert not env.core_state.present
    assert all(env.core_state.exited)


@pytest.mark.parametrize("name", list(TASKS))
def test_rewards_rank_the_planner_above_walking_out(name: str) -> None:
    """The task's rewards rank the full rescue above walking straight out, discounted at
    0.99 and not (beyond the paper's experiment, with the mission's closed exit)."""
    task = TASKS[name]
    planner = evaluate(task, planner_policy(task, SEED), seed=SEED)
    leave = evaluate(task, leave_policy(task, SEED), seed=SEED)
    for key in ("return", "discounted_return"):
        assert _mean(planner, key) > _mean(leave, key), key


@pytest.mark.parametrize("name", LADDER)
def test_the_ladder_needs_more_than_walking_out(name: str) -> None:
    """Normalised between random (0) and the planner (1), walking out scores below 0.5."""
    task = TASKS[name]
    rescue = {
        label: _mean(evaluate(task, policy, seed=SEED), "rescue_rate")
        for label, policy in (
            ("random", random_legal_actions),
            ("leave", leave_policy(task, SEED)),
            ("planner", planner_policy(task, SEED)),
        )
    }
    assert rescue["planner"] == 1.0
    score = (rescue["leave"] - rescue["random"]) / (rescue["planner"] - rescue["random"])
    assert score < 0.5


ORDERED = """
name = "ordered"
layout = '''
H.....
M..#..
M..o.@
'''
max_cycles = 60
allow_stay = {stay}
exit_requires_clear = true

[targets.o]
order = ["M", "H", "M"]
clear_by = ["H", "M"]
{within}
"""


@pytest.mark.parametrize("stay", ["true", "false"])
@pytest.mark.parametrize("within", ["", "within = 4"])
def test_the_planner_keeps_order_windows_and_a_closed_exit(stay: str, within: str) -> None:
    """An ordered kind (M, then H, then another M), timed or not, behind an exit that opens
    only once it is removed, with and without a stay action."""
    scn = Scenario.from_toml(ORDERED.format(stay=stay, within=within))
    env = rescue_v0.parallel_env(scn)
    env.reset(seed=0)
    events = []
    while env.agents:
        _, _, _, _, infos = env.step(planner_actions(env))
        events.extend(info["event"] for info in infos.values())
    assert env.core_state.present == 0
    assert all(env.core_state.exited)
    assert Event.COLLISION not in events
    assert Event.BUMP not in events


def test_the_planner_plays_every_shipped_map() -> None:
    for path in sorted(MAPS_DIR.glob("*.toml")):
        env = rescue_v0.parallel_env(path)
        env.reset(seed=0)
        while env.agents:
            env.step(planner_actions(env))
        assert env.core_state.present == 0, path.name
        assert all(env.core_state.exited[: env.world.n_map_agents]), path.name
