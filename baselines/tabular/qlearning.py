"""Independent tabular Q-learning, the paper's algorithm (HADQ, section II.C), top to bottom.

Every agent keeps its own zero-initialised Q-table over its own tabular state (its cell,
``obs_mode="position"``, as in the paper; or cell plus the set of present targets,
``obs_mode="position_targets"``). Each step every live agent picks an epsilon-greedy action
(probability ``epsilon`` of a uniformly random action, else the greedy one with ties broken
at random), all agents move at once, and each agent updates its own table with

    Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))

where the bootstrap term is dropped when the agent terminated (reached the exit) and kept
when it was only truncated (``max_cycles`` reached, or recalled: the episode was cut for it,
not finished).

An agent acts and learns only while it is in ``env.agents`` (PettingZoo's convention). One
that joins during an episode takes its first state from the observation of the step in which
it joins (a step it took no part in: no action, no update, no random draw), so its table
holds nothing from before it was on the grid; one that never joined in a run keeps an
all-zero table.

The learner drives the environment only through the public PettingZoo ParallelEnv API
(``rescue_v0.parallel_env(scenario=..., obs_mode=...)``). All randomness of a run comes from
one ``numpy.random.Generator`` seeded with the run's seed, so a seed fixes the result bit for
bit. For speed the tables are Python lists in the inner loop (scalar indexing of a list is
several times faster than of a numpy array) and random numbers are drawn in blocks; both give
the same IEEE doubles as numpy would, and the final tables are returned as numpy arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines.tabular.runs import QConfig
from hadq_env import rescue_v0
from hadq_env.scenario import Scenario

__all__ = ["GreedyRollout", "QConfig", "TrainResult", "greedy_rollout", "train"]

QTable = list[list[float]]


@dataclass
class TrainResult:
    """What one training run produced."""

    totals: list[float]  # per episode: reward summed over agents and steps
    lengths: list[int]  # per episode: number of joint steps
    q_tables: list[np.ndarray]  # per agent (possible_agents order): (n_states, n_actions) float64
    agents: list[str] = field(default_factory=list)
    exits: list[int] = field(default_factory=list)  # per episode: agents that reached the exit


@dataclass
class GreedyRollout:
    """One episode of the greedy joint policy."""

    # per agent: (row, col) from its first cell (at reset, or where it joined) until it is
    # done; empty for an agent that never joined
    trajectory: list[list[tuple[int, int]]]
    total: float  # reward summed over agents and steps
    events: list[list[int]]  # per agent: the Event of each step it acted in (one fewer than cells)
    length: int  # joint steps until every agent was done


class _Uniforms:
    """Uniform [0, 1) numbers from one Generator, drawn in blocks to avoid a numpy call per draw.
    The sequence is the generator's own ``random()`` stream, so a seed fixes it."""

    def __init__(self, rng: np.random.Generator, block: int = 8192) -> None:
        self._rng = rng
        self._block = block
        self._buf: list[float] = []
        self._i = 0

    def next(self) -> float:
        if self._i == len(self._buf):
            self._buf = self._rng.random(self._block).tolist()
            self._i = 0
        u = self._buf[self._i]
        self._i += 1
        return u


def _epsilon_greedy(row: list[float], epsilon: float, uniforms: _Uniforms) -> int:
    """Random action with probability epsilon, else a greedy one, ties broken at random. Always
    draws exactly two uniforms, so the random stream does not depend on the Q-values' ties."""
    explore = uniforms.next() < epsilon
    u = uniforms.next()
    n = len(row)
    if explore:
        return int(u * n)
    best = max(row)
    if row.count(best) == 1:
        return row.index(best)
    ties = [a for a in range(n) if row[a] == best]
    return ties[int(u * len(ties))]


def _greedy(row: list[float]) -> int:
    """The greedy action for evaluation; ties go to the lowest action index (up, down, left,
    right), so an evaluation is a deterministic function of the tables."""
    return row.index(max(row))


def _make_env(scenario: Scenario, config: QConfig) -> Any:
    return rescue_v0.parallel_env(scenario=scenario, obs_mode=config.obs_mode)


def train(
    scenario: Scenario,
    config: QConfig,
    seed: int,
    *,
    episodes: int,
    on_episode: Callable[[int], None] | None = None,
) -> TrainResult:
    """Train one independent Q-learner per agent for ``episodes`` episodes. The environment is
    reset with ``seed`` once; the learners' randomness is ``numpy.random.default_rng(seed)``.
    ``on_episode(i)`` is called after each episode (for progress bars)."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"train: episodes must be a positive integer, got {episodes!r}")
    env = _make_env(scenario, config)
    agents = list(env.possible_agents)
    index = {a: i for i, a in enumerate(agents)}
    n_states = int(env.observation_space(agents[0]).n)
    n_actions = int(env.action_space(agents[0]).n)
    q: list[QTable] = [[[0.0] * n_actions for _ in range(n_states)] for _ in agents]
    uniforms = _Uniforms(np.random.default_rng(seed))
    alpha, gamma, epsilon = config.alpha, config.gamma, config.epsilon

    totals: list[float] = []
    lengths: list[int] = []
    exits: list[int] = []
    obs, _ = env.reset(seed=seed)
    for episode in range(episodes):
        if episode:
            obs, _ = env.reset()
        # Only the agents on the grid have a state: one that joins later gets it from the
        # observation of the step in which it joins, and acts from the next step on.
        state = {a: int(o) for a, o in obs.items()}
        total = 0.0
        steps = 0
        exited = 0
        while env.agents:
            actions = {a: _epsilon_greedy(q[index[a]][state[a]], epsilon, uniforms) for a in env.agents}
            obs, rewards, terminations, _, _ = env.step(actions)
            if len(obs) > len(actions):  # agents joined in this step: no action, nothing to learn
                state.update((a, int(o)) for a, o in obs.items() if a not in actions)
            for a, action in actions.items():
                table = q[index[a]]
                s = state[a]
                r = rewards[a]
                total += r
                s_next = int(obs[a])
                if terminations[a]:  # reached the exit: no bootstrap
                    target = r
                    exited += 1
                else:
                    target = r + gamma * max(table[s_next])
                row = table[s]
                row[action] += alpha * (target - row[action])
                state[a] = s_next
            steps += 1
        totals.append(total)
        lengths.append(steps)
        exits.append(exited)
        if on_episode is not None:
            on_episode(episode)
    env.close()
    tables = [np.array(t, dtype=np.float64) for t in q]
    return TrainResult(totals=totals, lengths=lengths, q_tables=tables, agents=agents, exits=exits)


def greedy_rollout(
    scenario: Scenario,
    q_tables: list[np.ndarray] | list[QTable],
    config: QConfig,
    seed: int | None = None,
) -> GreedyRollout:
    """Run one episode, reset with ``seed``, with every agent acting greedily on its table
    while it is in ``env.agents`` (ties: lowest action index: the policy draws nothing; the
    seed fixes what the world draws, per-episode layouts and world events). Returns each
    agent's path, the total reward and each agent's events."""
    env = _make_env(scenario, config)
    agents = list(env.possible_agents)
    tables = [t.tolist() if isinstance(t, np.ndarray) else t for t in q_tables]
    if len(tables) != len(agents):
        raise ValueError(f"greedy_rollout: {len(tables)} Q-tables for {len(agents)} agents")
    index = {a: i for i, a in enumerate(agents)}
    obs, infos = env.reset(seed=seed)
    trajectory: list[list[tuple[int, int]]] = [[] for _ in agents]
    events: list[list[int]] = [[] for _ in agents]
    for a in obs:  # the agents on the grid at reset; joiners start where they join
        trajectory[index[a]].append(_cell(infos[a]))
    total = 0.0
    length = 0
    while env.agents:
        actions = {a: _greedy(tables[index[a]][int(obs[a])]) for a in env.agents}
        obs, rewards, _, _, infos = env.step(actions)
        for a in obs:
            i = index[a]
            trajectory[i].append(_cell(infos[a]))
            if a in actions:
                total += rewards[a]
                events[i].append(int(infos[a]["event"]))
        length += 1
    env.close()
    return GreedyRollout(trajectory=trajectory, total=total, events=events, length=length)


def _cell(info: dict[str, Any]) -> tuple[int, int]:
    row, col = info["position"]
    return int(row), int(col)
