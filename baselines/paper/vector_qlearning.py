"""Batched independent tabular Q-learning: many runs learn at once on one RescueVectorEnv.

The algorithm is the scalar learner's (:mod:`baselines.paper.qlearning`), run for ``R`` runs in
lockstep: run ``r`` owns environment ``r`` of a :class:`~hadq_env.vector.RescueVectorEnv`,
its Q-tables ``q[r]`` (``(n_agents, n_states, n_actions)``) and its own
``numpy.random.default_rng(seed)``. Each step every live agent of every run picks an
epsilon-greedy action (probability ``epsilon`` of a uniformly random action, else greedy
with ties broken at random), all environments step, and every live agent updates

    Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))

without the bootstrap term when it terminated and with it when it was truncated.

A run consumes its random stream exactly as the scalar learner does (two uniforms per live
agent per step, agents in order), and the environments implement the same rules, so a run
here reproduces the scalar run of the same seed bit for bit whenever the rewards are exact
in float32 (every preset: integer rewards and shaping 1). Runs that differ only in their
targets (experiment 3's target counts and layouts) or in their kinds' ``clear_by``, ``needs``
and find rewards (experiment 1 next to experiment 2) share one batched environment.

The ``vector`` backend (``--backend vector``) groups the specs it is given into batches,
trains the batches in ``--jobs`` worker processes and evaluates each run's greedy policy
with the scalar :func:`~baselines.paper.qlearning.greedy_rollout`.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context

import numpy as np

from baselines.paper.backends import Backend, BackendOptions
from baselines.paper.qlearning import greedy_rollout
from baselines.paper.runs import QConfig, RunResult, RunSpec
from hadq_env.core import World
from hadq_env.scenario import Scenario
from hadq_env.vector import RescueVectorEnv, compatible

__all__ = [
    "MAX_BATCH",
    "MIN_SPLIT",
    "TABLE_BYTES",
    "VECTOR",
    "BatchResult",
    "exact_in_float32",
    "groups",
    "run_batch",
    "train_batch",
]

# Runs per batched environment. A lockstep step costs about 160 us plus 1.4 us per run on a
# 2-core laptop, so batches are made as large as possible and split only to feed every job.
MAX_BATCH = 256
MIN_SPLIT = 16
TABLE_BYTES = 256 * 2**20  # Q-tables of one batch at most (position_targets tables are large)
_BLOCK = 8192  # uniforms drawn per refill of a run's buffer


@dataclass
class BatchResult:
    """What :func:`train_batch` produced, one entry per run."""

    totals: list[list[float]]  # [run][episode]: reward summed over agents and steps
    lengths: list[list[int]]  # [run][episode]: joint steps
    exits: list[list[int]]  # [run][episode]: agents that reached the exit
    q_tables: list[list[np.ndarray]]  # [run][agent]: (n_states, n_actions) float64
    agents: list[str]


def train_batch(
    scenarios: Sequence[Scenario], config: QConfig, seeds: Sequence[int], *, episodes: int
) -> BatchResult:
    """Train ``len(seeds)`` independent runs at once; run ``r`` learns on ``scenarios[r]``
    with ``numpy.random.default_rng(seeds[r])`` for ``episodes`` episodes."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"train_batch: episodes must be a positive integer, got {episodes!r}")
    if len(scenarios) != len(seeds) or not seeds:
        raise ValueError(f"train_batch: got {len(scenarios)} scenarios for {len(seeds)} seeds")
    n_runs = len(seeds)
    env = RescueVectorEnv(list(scenarios), n_runs, obs_mode=config.obs_mode)
    n_agents, n_actions = env.n_agents, env.n_actions
    n_states = int(env.single_observation_space.n)  # type: ignore[attr-defined]
    # Action-major tables: q[a, (r * n_agents + i) * n_states + s], so that the max and the
    # ties over actions are elementwise operations on long rows.
    q = np.zeros((n_actions, n_runs * n_agents * n_states), np.float64)
    base_row = (np.arange(n_runs)[:, None] * n_agents + np.arange(n_agents)[None, :]) * n_states
    alpha, gamma, epsilon = config.alpha, config.gamma, config.epsilon

    q_flat = q.reshape(-1)  # a view: q[a, row] is q_flat[a * n_rows + row]
    n_rows = q.shape[1]

    rngs = [np.random.default_rng(s) for s in seeds]
    buf = np.stack([g.random(_BLOCK) for g in rngs])
    buf_flat = buf.reshape(-1)  # a view; refills write into buf in place
    buf_start = np.arange(n_runs)[:, None] * _BLOCK
    cursor = np.zeros(n_runs, np.int64)

    state, _ = env.reset()
    live = np.ones((n_runs, n_agents), bool)
    total = np.zeros(n_runs, np.float64)
    steps = np.zeros(n_runs, np.int64)
    totals: list[list[float]] = [[] for _ in range(n_runs)]
    lengths: list[list[int]] = [[] for _ in range(n_runs)]
    exits: list[list[int]] = [[] for _ in range(n_runs)]
    exited = np.zeros(n_runs, np.int64)
    finished = np.zeros(n_runs, np.int64)
    learning = np.ones(n_runs, bool)  # finished < episodes: a finished run's tables stay
    resetting = np.zeros(n_runs, bool)
    # Each numpy call costs about a microsecond whatever its size, and a few runs make
    # small arrays: the loop keeps the calls per step few (flat takes, one masked update).
    need = 2 * n_agents
    while learning.any():
        # Two uniforms per live agent, in agent order, from each run's own stream.
        if cursor.max() + need > _BLOCK:
            for run in np.flatnonzero(cursor + need > _BLOCK):
                rest = buf[run, cursor[run] :]
                buf[run] = np.concatenate([rest, rngs[run].random(_BLOCK - len(rest))])
                cursor[run] = 0
        offset = buf_start + cursor[:, None] + 2 * (np.cumsum(live, axis=1) - live)
        u_explore = buf_flat.take(offset)
        u_pick = buf_flat.take(offset + 1)
        cursor += 2 * live.sum(axis=1)

        row_id = base_row + state
        values = q[:, row_id]  # (A, R, N)
        best = values.max(axis=0)
        ties = values == best
        k = (u_pick * ties.sum(axis=0)).astype(np.int64)  # the k-th tied action, 0-based
        greedy = (np.cumsum(ties, axis=0) > k).argmax(axis=0)
        explore = u_explore < epsilon
        actions = np.where(explore, (u_pick * n_actions).astype(np.int64), greedy)
        actions = np.where(live, actions, 0)

        next_state, rewards, terminated, truncated, _ = env.step(actions)
        r64 = rewards.astype(np.float64)
        bootstrap = r64 + gamma * q[:, base_row + next_state].max(axis=0)
        target = np.where(terminated, r64, bootstrap)
        # Every (run, agent) owns its rows, so the indices are distinct; where nothing is
        # learned (agent done, run finished) the old value is written back unchanged.
        cells = actions * n_rows + row_id
        old = q_flat.take(cells)
        q_flat[cells] = np.where(live & learning[:, None], old + alpha * (target - old), old)

        stepped = ~resetting
        for i in range(n_agents):
            total += np.where(live[:, i], r64[:, i], 0.0)
        steps += stepped
        exited += (live & terminated).sum(axis=1)
        live = live & ~terminated & ~truncated
        ended = stepped & ~live.any(axis=1)
        for run in np.flatnonzero(ended):
            if finished[run] < episodes:
                totals[run].append(float(total[run]))
                lengths[run].append(int(steps[run]))
                exits[run].append(int(exited[run]))
            finished[run] += 1
            learning[run] = finished[run] < episodes
        total[ended] = 0.0
        steps[ended] = 0
        exited[ended] = 0
        # NEXT_STEP autoreset: an ended run's next step is its reset step (no learning).
        live[resetting] = True
        resetting = ended
        state = next_state

    tables = []
    for r in range(n_runs):
        # position_targets: the batch pads targets; a run's own states are the first ones.
        world = env.worlds[int(env.env_scenario[r])]
        keep = n_states if config.obs_mode == "position" else env.n_cells * 2**world.n_targets
        start = base_row[r]
        tables.append([np.ascontiguousarray(q[:, start[i] : start[i] + keep].T) for i in range(n_agents)])
    return BatchResult(
        totals=totals, lengths=lengths, exits=exits, q_tables=tables, agents=list(env.possible_agents)
    )


# ---------------------------------------------------------------------- backend


def exact_in_float32(scenario: Scenario) -> bool:
    """Whether every reward of ``scenario`` is exact in the batched env's float32: all reward
    constants and the shaping are integers well inside float32's exact range, so any step's
    reward (a sum of a few of them) is too, and the batched learner's numbers are the scalar
    learner's bit for bit."""
    r = scenario.rewards
    values = [r.step, r.bump, r.collision, r.exit, scenario.shaping]
    values += [v for row in r.find.values() for v in row.values()]
    return all(float(v).is_integer() and abs(v) <= 2**20 for v in values)


def groups(specs: Sequence[RunSpec]) -> list[list[RunSpec]]:
    """The specs that can share one batched env (same config, episodes and rules; targets may
    differ), in the order of their first spec."""
    found: list[tuple[RunSpec, Scenario, list[RunSpec]]] = []
    for spec in specs:
        scn = spec.scenario()
        for head, head_scn, members in found:
            if head.config == spec.config and head.episodes == spec.episodes and compatible(head_scn, scn):
                members.append(spec)
                break
        else:
            found.append((spec, scn, [spec]))
    return [members for _, _, members in found]


def _batches(specs: Sequence[RunSpec], max_batch: int, jobs: int = 1) -> list[list[RunSpec]]:
    """:func:`groups` split into batches of at most ``max_batch``; while there are fewer batches
    than ``jobs``, the largest is halved (down to ``MIN_SPLIT`` runs). Largest first."""
    batches = []
    for members in groups(specs):
        limit = max(1, min(max_batch, TABLE_BYTES // _table_bytes(members)))
        count = -(-len(members) // limit)
        size = -(-len(members) // count)
        batches += [members[i : i + size] for i in range(0, len(members), size)]
    batches.sort(key=len, reverse=True)
    while len(batches) < jobs and len(batches[0]) >= 2 * MIN_SPLIT:
        largest = batches.pop(0)
        half = -(-len(largest) // 2)
        batches += [largest[:half], largest[half:]]
        batches.sort(key=len, reverse=True)
    return batches


def _table_bytes(members: Sequence[RunSpec]) -> int:
    """Bytes of one run's Q-tables in a batch of ``members`` (targets padded to the most)."""
    worlds = [World.from_scenario(m.scenario()) for m in members]
    w = worlds[0]
    states = w.n_cells
    if members[0].config.obs_mode == "position_targets":
        states *= 2 ** max(x.n_targets for x in worlds)
    return states * w.n_agents * w.n_actions * 8


def run_batch(batch: Sequence[RunSpec]) -> list[RunResult]:
    """Train one batch and evaluate each run's greedy policy with the scalar rollout."""
    start = time.perf_counter()
    scns = [s.scenario() for s in batch]
    config: QConfig = batch[0].config
    trained = train_batch(scns, config, [s.seed for s in batch], episodes=batch[0].episodes)
    share = (time.perf_counter() - start) / len(batch)
    results = []
    for r, scn in enumerate(scns):
        t0 = time.perf_counter()
        greedy = greedy_rollout(scn, trained.q_tables[r], config)
        results.append(
            RunResult(
                totals=trained.totals[r],
                lengths=trained.lengths[r],
                exits=trained.exits[r],
                greedy_total=greedy.total,
                greedy_length=greedy.length,
                greedy_trajectory=greedy.trajectory,
                greedy_events=greedy.events,
                agents=trained.agents,
                wall_time=share + time.perf_counter() - t0,
            )
        )
    return results


def _run_vector(specs: Sequence[RunSpec], options: BackendOptions) -> Iterator[tuple[RunSpec, RunResult]]:
    """Batches in this process for ``jobs == 1`` (or one batch), else in ``jobs`` spawned
    worker processes; every run of a batch is yielded when the batch finishes."""
    if not specs:
        return
    jobs = max(1, options.jobs)
    batches = _batches(specs, MAX_BATCH, jobs)
    if jobs == 1 or len(batches) == 1:
        for batch in batches:
            yield from zip(batch, run_batch(batch), strict=True)
        return
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(batches)), mp_context=get_context("spawn"))
    try:
        pending: dict[Future[list[RunResult]], list[RunSpec]] = {
            pool.submit(run_batch, b): b for b in batches
        }
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield from zip(pending.pop(fut), fut.result(), strict=True)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


VECTOR = Backend(name="vector", learner="vector-v1", run=_run_vector)
