"""Batched independent tabular Q-learning: many runs learn at once on one RescueVectorEnv.

The algorithm is the scalar learner's (:mod:`baselines.tabular.qlearning`), run for ``R`` runs in
lockstep: run ``r`` owns environment ``r`` of a :class:`~hadq_env.vector.RescueVectorEnv`,
its Q-tables ``q[r]`` (``(n_agents, n_states, n_actions)``) and its own
``numpy.random.default_rng(seed)``. Each step every live agent of every run picks an
epsilon-greedy action (probability ``epsilon`` of a uniformly random action, else greedy
with ties broken at random), all environments step, and every live agent updates

    Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))

without the bootstrap term when it terminated and with it when it was truncated.

An agent is live while it is on the grid (in the scalar env's ``env.agents``): one that has not
joined yet, or has left, neither draws random numbers nor learns, and a joiner acts from the
step after the one in which it joins. A run consumes its random stream exactly as the scalar
learner does (two uniforms per live agent per step, agents in order), and the environments
implement the same rules, so a run here reproduces the scalar run of the same seed bit for bit
whenever every reward is an integer (every preset: integer rewards and shaping 1), so that each
sum of rewards is exact whatever the order of its terms; the env's float64 rewards
(:meth:`~hadq_env.vector.RescueVectorEnv.step_agent_major`) usually match otherwise too, but
nothing promises it. Runs that differ only in their targets (experiment 3's target counts and
layouts) or in their kinds' ``clear_by``, ``needs`` and find rewards (experiment 1 next to
experiment 2) share one batched environment.

The ``vector`` backend (``--backend vector``) groups the specs it is given into batches,
trains the batches in ``--jobs`` worker processes and evaluates each run's greedy policy
with the scalar :func:`~baselines.tabular.qlearning.greedy_rollout`.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from baselines.tabular import pool
from baselines.tabular.backends import Backend, BackendOptions
from baselines.tabular.qlearning import greedy_rollout
from baselines.tabular.runs import QConfig, RunResult, RunSpec, scenario_from_toml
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
    "halves",
    "run_batch",
    "train_batch",
]

# Runs per batched environment. A lockstep step costs about 120 us plus 0.4 us per run on a
# 2-core machine, so batches are made as large as possible and split only to feed every job.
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
    scenarios: Sequence[Scenario],
    config: QConfig,
    seeds: Sequence[int],
    *,
    episodes: int,
    on_episodes: Callable[[int], None] | None = None,
    max_env_steps: int | None = None,
) -> BatchResult:
    """Train ``len(seeds)`` independent runs at once; run ``r`` learns on ``scenarios[r]``
    with ``numpy.random.default_rng(seeds[r])`` for ``episodes`` episodes, or until every run
    has taken ``max_env_steps`` steps if that comes first (the episode then running is cut and
    not reported: a budget in env-steps, as the deep learners count it). ``on_episodes(n)`` is
    called whenever ``n`` of the runs' first ``episodes`` episodes have just ended (for
    progress bars)."""
    _check_budget(scenarios, seeds, episodes, max_env_steps)
    n_runs = len(seeds)
    env = RescueVectorEnv(list(scenarios), n_runs, obs_mode=config.obs_mode)
    n_agents, n_actions = env.n_agents, env.n_actions
    n_states = int(env.single_observation_space.n)  # type: ignore[attr-defined]
    ties = _TieBreak(n_actions)
    width = ties.width
    q, base_row = _zero_tables(n_agents, n_runs, n_states, n_actions, width)
    q_flat = q.reshape(-1)
    # Speed trick: constants as 0-d arrays, which numpy does not convert on every call.
    alpha, gamma, epsilon = (np.array(x, np.float64) for x in (config.alpha, config.gamma, config.epsilon))
    width_0d = np.array(width, np.int64)

    uniforms = _Uniforms(seeds, n_agents)
    state, _ = env.reset(seed=list(seeds))  # run r's episodes from seeds[r], as the scalar learner's
    state = np.ascontiguousarray(state.T)
    # Live: in the scalar env's ``env.agents``, i.e. on the grid, as the env says: an agent not
    # yet joined neither draws nor learns (its row is an inactive one).
    live = env.active.T
    log = _EpisodeLog(n_runs, episodes)
    t = 0  # lockstep steps so far
    # A numpy call costs about a microsecond whatever its size and the arrays are small, so
    # the step is written in few calls: no reductions over short axes, no Python loop over runs.
    while log.n_learning:
        u_explore, u_pick = uniforms.draw(live)
        rows = base_row + state
        values = q.take(rows, axis=0)  # (n_agents, n_runs, width)
        actions = ties.choose(values, u_pick, u_explore < epsilon)

        # An ended episode's env resets in this step, and the bootstrap reads its final state.
        next_state, rewards, terminated, _truncated, final = env.step_agent_major(actions, reset_ended=True)
        best_next = ties.best(q.take(base_row + final, axis=0))
        target = np.where(terminated, rewards, rewards + gamma * best_next)
        # Every (agent, run) owns its rows, so the cells are distinct; where nothing is
        # learned (agent done, run finished) the old value is written back unchanged.
        cells = rows * width_0d + actions
        old = q_flat[cells]
        q_flat[cells] = np.where(live & log.learning, old + alpha * (target - old), old)

        log.add(rewards, terminated)
        ended = env.episode_ended  # not "no agent live": one that never joined has no flag
        if np.count_nonzero(ended):
            counted = log.end(ended, t)
            if on_episodes is not None:
                on_episodes(counted)
        live = env.active.T  # after this step and the resets: a joiner acts from the next step
        state = next_state
        t += 1
        if t == max_env_steps:
            break

    totals, lengths, exits = log.per_run()
    tables = [_run_tables(env, q, base_row, r, n_states, config.obs_mode) for r in range(n_runs)]
    return BatchResult(
        totals=totals, lengths=lengths, exits=exits, q_tables=tables, agents=list(env.possible_agents)
    )


def _zero_tables(
    n_agents: int, n_runs: int, n_states: int, n_actions: int, width: int
) -> tuple[np.ndarray, np.ndarray]:
    """Every run's Q-tables in one array, and each (agent, run)'s first row. Arrays are
    agent-major, (n_agents, n_runs), like the env's: row (i * n_runs + r) * n_states + s is
    agent i's Q-values in run r and state s, padded to ``width`` with -inf."""
    q = np.zeros((n_agents * n_runs * n_states, width), np.float64)
    q[:, n_actions:] = -np.inf
    base_row = (np.arange(n_agents)[:, None] * n_runs + np.arange(n_runs)[None, :]) * n_states
    return q, base_row


def _check_budget(
    scenarios: Sequence[Scenario], seeds: Sequence[int], episodes: int, max_env_steps: int | None
) -> None:
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"train_batch: episodes must be a positive integer, got {episodes!r}")
    if max_env_steps is not None and (
        isinstance(max_env_steps, bool) or not isinstance(max_env_steps, int) or max_env_steps < 1
    ):
        raise ValueError(f"train_batch: max_env_steps must be a positive integer, got {max_env_steps!r}")
    if len(scenarios) != len(seeds) or not seeds:
        raise ValueError(f"train_batch: got {len(scenarios)} scenarios for {len(seeds)} seeds")


def _run_tables(
    env: RescueVectorEnv, q: np.ndarray, base_row: np.ndarray, r: int, n_states: int, obs_mode: str
) -> list[np.ndarray]:
    """Run ``r``'s Q-tables, one per agent, copied out of the batch's ``q``."""
    # position_targets: the batch pads targets; a run's own states are the first ones.
    world = env.worlds[int(env.env_scenario[r])]
    keep = n_states if obs_mode == "position" else env.n_cells * 2**world.n_targets
    return [np.ascontiguousarray(q[start : start + keep, : env.n_actions]) for start in base_row[:, r]]


class _EpisodeLog:
    """Each run's running episode (its reward total and exits) and the episodes ended so far,
    and which runs still learn (fewer than ``episodes`` finished: a finished run's tables stay)."""

    def __init__(self, n_runs: int, episodes: int) -> None:
        self.episodes = episodes
        self.learning = np.ones(n_runs, bool)
        self.n_learning = n_runs
        self._n_runs = n_runs
        self._finished = np.zeros(n_runs, np.int64)
        self._total = np.zeros(n_runs, np.float64)
        self._exited = np.zeros(n_runs, np.int64)
        self._ended: list[tuple[np.ndarray, np.ndarray, int, np.ndarray]] = []  # (runs, totals, step, exits)

    def add(self, rewards: np.ndarray, terminated: np.ndarray) -> None:
        for i in range(len(rewards)):  # agents in order, as the scalar learner adds them
            self._total += rewards[i]  # 0 for agents that are done
            self._exited += terminated[i]

    def end(self, ended: np.ndarray, t: int) -> int:
        """Log the episodes that ended in step ``t``; how many of them were learning episodes."""
        done = ended.nonzero()[0]
        self._ended.append((done, self._total[done], t, self._exited[done]))
        counted = int(np.count_nonzero(ended & self.learning))
        self._finished += ended
        np.less(self._finished, self.episodes, out=self.learning)
        self.n_learning = int(np.count_nonzero(self.learning))
        np.putmask(self._total, ended, 0.0)
        np.putmask(self._exited, ended, 0)
        return counted

    def per_run(self) -> tuple[list[list[float]], list[list[int]], list[list[int]]]:
        """Each run's first ``episodes`` episodes: reward totals, lengths and exits."""
        log = [*self._ended, (np.arange(0), np.zeros(0), 0, np.zeros(0, np.int64))]  # concatenate needs one
        runs = np.concatenate([e[0] for e in log])
        order = np.argsort(runs, kind="stable")  # each run's episodes in the order they ended
        first = np.searchsorted(runs[order], np.arange(self._n_runs))
        end_step = np.concatenate([np.full(len(e[0]), e[2]) for e in log])[order]
        total_col, exit_col = (np.concatenate([e[k] for e in log])[order] for k in (1, 3))
        n = self.episodes
        totals = [total_col[f : f + n].tolist() for f in first]
        exits = [exit_col[f : f + n].tolist() for f in first]
        # Episode k of a run ends at step end[k] and the next one starts at end[k] + 1.
        lengths = [np.diff(end_step[f : f + n], prepend=-1).tolist() for f in first]
        return totals, lengths, exits


class _Uniforms:
    """Each run's own ``default_rng(seed).random()`` stream, consumed as the scalar learner
    consumes it: two uniforms per live agent per step, agents in order. Buffered per run in
    blocks of ``_BLOCK`` uniforms, read as pairs (a run always stands at an even position);
    a refill keeps the unread rest."""

    def __init__(self, seeds: Sequence[int], n_agents: int) -> None:
        self._rngs = [np.random.default_rng(s) for s in seeds]
        self._buf = np.stack([g.random(_BLOCK) for g in self._rngs])
        self._pairs = self._buf.reshape(-1, 2)  # a view; refills write into the buffer in place
        self._block = _BLOCK // 2  # pairs per run
        self._start = np.arange(len(seeds), dtype=np.int64) * self._block
        self._at = self._start.copy()  # each run's next unread pair, as a row of _pairs
        self._need = n_agents  # at most this many pairs per run and step
        self._bound = 0  # no run has read more pairs than this of its current block

    def draw(self, live: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(for exploring, for picking), each ``live``'s shape (n_agents, n_runs)."""
        if self._bound + self._need > self._block:
            self._refill()
        self._bound += self._need
        row = np.empty(live.shape, np.int64)
        row[0] = self._at
        for i in range(1, len(live)):
            np.add(row[i - 1], live[i - 1], out=row[i])
        self._at = row[-1] + live[-1]
        pair = self._pairs.take(row, axis=0)
        return pair[..., 0], pair[..., 1]

    def _refill(self) -> None:
        read = self._at - self._start
        for run in np.flatnonzero(read + self._need > self._block):
            rest = self._buf[run, 2 * read[run] :]
            self._buf[run] = np.concatenate([rest, self._rngs[run].random(_BLOCK - len(rest))])
            self._at[run] = self._start[run]
        self._bound = int((self._at - self._start).max())


def _table_width(n_actions: int) -> int:
    """Q-values per table row: the actions padded to 4 or 8 (see :class:`_TieBreak`)."""
    return 4 if n_actions <= 4 else 8


class _TieBreak:
    """The scalar learner's greedy choice, ties broken at random, for many Q-rows at once: of
    the ``n`` best actions (lowest index first) the ``int(u * n)``-th.

    Rows are padded to ``width`` (4 or 8) values, so the row's ties, one byte per action, read
    as one unsigned integer; a multiplication gathers the bytes' low bits into a bit mask, and
    tables indexed by the mask give the number of ties and the k-th tied action. So a whole
    choice takes a dozen numpy calls on ``(n_agents, n_runs)`` arrays and no reduction."""

    def __init__(self, n_actions: int) -> None:
        if not 1 <= n_actions <= 8:
            raise ValueError(f"train_batch: at most 8 actions, got {n_actions}")
        self.n_actions = n_actions
        self.width = width = _table_width(n_actions)
        self._word = np.dtype("<u4" if width == 4 else "<u8")  # byte 0 is the low byte
        self._signed = np.dtype("<i4" if width == 4 else "<i8")  # for index arithmetic
        # Byte b (value 0 or 1) of the word lands on bit (8 * width - 8) + b of the product.
        # Speed trick: 0-d arrays, which numpy does not convert on every call.
        self._gather = np.array(sum(1 << (8 * width - 8 - 7 * b) for b in range(width)), self._word)
        self._shift = np.array(8 * width - 8, self._word)
        self._width = np.array(width, self._signed)
        self._every = np.array(2**n_actions - 1, self._signed)  # the mask of every action
        masks = range(2**width)
        self._count = np.array([bin(m).count("1") for m in masks], np.float64)
        kth = np.zeros((2**width, width), np.int64)
        for m in masks:
            tied = [a for a in range(width) if m >> a & 1] or [0]
            kth[m, : len(tied)] = tied
        self._kth = kth.reshape(-1)

    def best(self, values: np.ndarray) -> np.ndarray:
        """The row maxima of ``values`` (..., width), by maxima of halves (a numpy reduction
        over a short axis costs several times more; the -inf padding never wins)."""
        half = values
        while half.shape[-1] > 1:
            cut = half.shape[-1] // 2
            half = np.maximum(half[..., :cut], half[..., cut:])
        return half[..., 0]

    def choose(self, values: np.ndarray, u: np.ndarray, explore: np.ndarray) -> np.ndarray:
        """The scalar learner's epsilon-greedy action from the row ``values`` and its pick
        uniform ``u``: where ``explore``, action ``int(u * n_actions)`` (the mask of every
        action: its k-th is k), else the ``int(u * n)``-th of the ``n`` tied best actions."""
        tied = (values == self.best(values)[..., None]).view(self._word)[..., 0]
        mask = ((tied * self._gather) >> self._shift).view(self._signed)  # < 2**width: same bits
        np.putmask(mask, explore, self._every)
        k = (u * self._count[mask]).astype(np.int64)
        return self._kth[mask * self._width + k]


# ---------------------------------------------------------------------- backend


def exact_in_float32(scenario: Scenario) -> bool:
    """Whether every reward of ``scenario`` is exact in float32 (the batched env's public
    rewards): all reward constants and the shaping are integers well inside float32's exact
    range, so any step's reward (a sum of a few of them) and any episode's total are exact
    whatever the order of the sums, and the batched learner's numbers are the scalar
    learner's bit for bit."""
    r = scenario.rewards
    values = [r.step, r.bump, r.collision, r.exit, scenario.shaping]
    values += [v for row in r.find.values() for v in row.values()]
    return all(float(v).is_integer() and abs(v) <= 2**20 for v in values)


def groups(specs: Sequence[RunSpec]) -> list[list[RunSpec]]:
    """The specs that can share one batched env (same config, episodes and rules; targets may
    differ), in the order of their first spec."""
    found: list[tuple[RunSpec, World, list[RunSpec]]] = []
    for spec in specs:
        world = _world(spec.scenario_toml)
        for head, first, members in found:
            if head.config == spec.config and head.episodes == spec.episodes and compatible(first, world):
                members.append(spec)
                break
        else:
            found.append((spec, world, [spec]))
    return [members for _, _, members in found]


@functools.lru_cache(maxsize=1024)
def _world(scenario_toml: str) -> World:
    """A run's world, built once per scenario text while a call is planned."""
    return World.from_scenario(scenario_from_toml(scenario_toml))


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
        batches += halves(batches.pop(0))
        batches.sort(key=len, reverse=True)
    return batches


def halves(batch: list[RunSpec]) -> list[list[RunSpec]]:
    """A batch split in two by taking every other run, so that both halves mix its
    configurations alike: a batch takes as long as its slowest run, and its step costs more
    where the runs have more targets."""
    return [batch[0::2], batch[1::2]]


def _table_bytes(members: Sequence[RunSpec]) -> int:
    """Bytes of one run's Q-tables in a batch of ``members`` (targets padded to the most)."""
    worlds = [_world(m.scenario_toml) for m in members]
    w = worlds[0]
    states = w.n_cells
    if members[0].config.obs_mode == "position_targets":
        states *= 2 ** max(x.n_targets for x in worlds)
    return states * w.n_agents * _table_width(w.n_actions) * 8


def run_batch(batch: Sequence[RunSpec]) -> list[RunResult]:
    """Train one batch and evaluate each run's greedy policy with the scalar rollout."""
    start = time.perf_counter()
    scns = [s.scenario() for s in batch]
    config: QConfig = batch[0].config
    trained = train_batch(
        scns, config, [s.seed for s in batch], episodes=batch[0].episodes, on_episodes=pool.report
    )
    share = (time.perf_counter() - start) / len(batch)
    results = []
    for r, scn in enumerate(scns):
        t0 = time.perf_counter()
        greedy = greedy_rollout(scn, trained.q_tables[r], config, seed=batch[r].seed)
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
    """The batches in the process pool of ``jobs`` workers; every run of a batch is yielded
    when the batch finishes (its episodes are counted toward progress as they end)."""
    if not specs:
        return
    batches = _batches(specs, MAX_BATCH, max(1, options.jobs))
    for batch, results in pool.imap_unordered(run_batch, batches, options.jobs, options.progress):
        yield from zip(batch, results, strict=True)


# v2: the learner reads the env's float64 rewards (v1 read the float32 ones of ``step``).
VECTOR = Backend(name="vector", learner="vector-v2", run=_run_vector)
