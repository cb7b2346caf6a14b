"""How every benchmark algorithm is evaluated and timed, the same for all of them (no torch).

:func:`evaluate` plays a fixed number of episodes of a policy on the task's evaluation
scenario, one environment per episode of a :class:`~hadq_env.vector.RescueVectorEnv`, and
returns one record per episode (``layout``: the layout it played, -1 for a fixed map):

- ``return``: the reward of every agent summed over the episode;
- ``rescue_rate``: the fraction of targets removed (targets on the map at the start plus
  those that appeared during the episode; a target counts once when an agent's visit
  removes it, the ``CLEAR`` event);
- ``success``: every target removed and every agent out through the exit;
- ``discounted_return``: the same sum with step ``t`` (from 0) weighted by ``DISCOUNT ** t``,
  the learners' discount;
- ``makespan``: the episode's length in steps (``max_cycles`` when it was cut);
- ``collisions``: the agents' ``COLLISION`` events summed over the episode (how often moves
  were blocked by other agents: what deadlocks a memoryless greedy policy).

A policy draws any randomness from the generator that :func:`evaluate` hands it, made from
the evaluation's seed: the same policy plays the same episodes every time it is evaluated.

:class:`RunTracker` is the loop's bookkeeping every learner shares: it counts training
env-steps, reports them to a progress callback, evaluates the policy as trained
(``"sampled"``: actions drawn from its distribution) and its ``"greedy"`` version (the most
probable action) on the same seeded episodes before training, every ``eval_every``
env-steps and at the end, and times the training alone (evaluation excluded) for
``train_env_steps_per_s``. A policy with no greedy version (``random``, the reference
policies) is evaluated as ``"sampled"`` only.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from hadq_env.core import Event

__all__ = [
    "DISCOUNT",
    "EVAL_SEED_OFFSET",
    "POLICY_KINDS",
    "LearnerResult",
    "Policies",
    "Policy",
    "RunTracker",
    "evaluate",
    "present_targets",
    "random_legal_actions",
]

EVAL_SEED_OFFSET = 1_000_003
"""A run of seed ``s`` evaluates on environments seeded ``s + EVAL_SEED_OFFSET``: the same
episodes at every evaluation of the run and for every algorithm, never the training ones."""

DISCOUNT = 0.99
"""The discount of ``discounted_return``: the deep learners' gamma."""

POLICY_KINDS = ("sampled", "greedy")
"""How a trained policy is played at evaluation: as trained, or its most probable action."""

Policy = Callable[[np.ndarray, dict[str, np.ndarray], np.random.Generator], np.ndarray]
"""``(observations (E, N, ...), infos, rng) -> actions (E, N)`` on a ``grid`` RescueVectorEnv;
``rng`` is the evaluation's generator (module docstring)."""

Policies = Mapping[str, Policy]
"""A learner's policies by kind (``POLICY_KINDS``): ``{"sampled": ..., "greedy": ...}``."""


class TaskLike(Protocol):
    @property
    def name(self) -> str: ...
    @property
    def eval_every(self) -> int: ...
    @property
    def eval_episodes(self) -> int: ...

    def make_env(
        self, num_envs: int, *, seed: int, evaluation: bool = False, obs_mode: str = "grid"
    ) -> Any: ...


def present_targets(env: Any, obs: np.ndarray) -> np.ndarray:
    """Targets present in each environment, ``(num_envs,)``: from the target channels of
    ``env.state()`` when the env has it, else of the ``grid`` observations (all agents' views
    or-ed, since an agent off the grid may see nothing). Channels are found by name
    (``hadq_env.observations``), so terrain channels before them are skipped."""
    from_state = hasattr(env, "state")
    grid = np.asarray(env.state()) if from_state else obs.max(axis=1)
    channels = _target_channels(env.world, from_state)
    return grid[:, channels].reshape(len(grid), -1).sum(axis=1).round().astype(np.int64)


@functools.cache
def _target_channels(world: Any, from_state: bool) -> list[int]:
    """The indices of the target channels of ``state()`` or of the ``grid`` view (once per
    world: the evaluation asks every step)."""
    from hadq_env.observations import grid_channels, state_channels

    names = state_channels(world) if from_state else grid_channels(world)
    return [c for c, name in enumerate(names) if name.startswith("targets:")]


def _distinct_clears(infos: dict[str, np.ndarray], cols: int) -> np.ndarray:
    """Targets removed in this step per environment: distinct cells of ``CLEAR`` events."""
    pos = infos["position"]
    cell = np.where(infos["event"] == int(Event.CLEAR), pos[..., 0] * cols + pos[..., 1], -1)
    cell = np.sort(cell, axis=1)
    first = np.ones_like(cell, bool)
    first[:, 1:] = cell[:, 1:] != cell[:, :-1]
    return np.count_nonzero(first & (cell >= 0), axis=1)


def evaluate(
    task: TaskLike, policy: Policy, *, seed: int, episodes: int | None = None
) -> list[dict[str, Any]]:
    """Play ``episodes`` (default: the task's) episodes of ``policy``, one per environment,
    on the task's evaluation scenario seeded ``seed`` (env ``e``: ``seed + e``), the policy's
    generator ``default_rng(seed)``; one record per episode (module docstring)."""
    n = task.eval_episodes if episodes is None else episodes
    env = task.make_env(n, seed=seed, evaluation=True)
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    cols = env.world.cols
    per_episode = env.scenario.layout_mode == "per_episode"
    layout = infos["layout"][:, 0].copy() if per_episode else np.full(n, -1)
    present = present_targets(env, obs)
    seen = present.copy()
    cleared = np.zeros(n, np.int64)
    returns = np.zeros(n, np.float64)
    discounted = np.zeros(n, np.float64)
    collisions = np.zeros(n, np.int64)
    length = np.zeros(n, np.int64)
    exited = np.zeros((n, env.n_agents), bool)
    finished = np.zeros(n, bool)
    success = np.zeros(n, bool)
    while not finished.all():
        actions = policy(obs, infos, rng)
        obs, rewards, terminated, _, infos = env.step(actions)
        running = ~finished
        team = np.where(running, rewards.sum(axis=1, dtype=np.float64), 0.0)
        returns += team
        collisions += np.where(running, np.count_nonzero(infos["event"] == int(Event.COLLISION), axis=1), 0)
        discounted += team * DISCOUNT ** length.astype(np.float64)
        length += running
        removed = np.where(running, _distinct_clears(infos, cols), 0)
        now = present_targets(env, obs)
        seen += np.where(running, np.maximum(now - present + removed, 0), 0)
        cleared += removed
        present = now
        exited |= terminated
        ended = running & env.episode_ended  # an agent that never joined has no flag
        success |= ended & (now == 0) & exited.all(axis=1)
        finished |= ended
    env.close()
    rate = np.where(seen > 0, cleared / np.maximum(seen, 1), 1.0)
    return [
        {
            "episode": e,
            "layout": int(layout[e]),
            "return": float(returns[e]),
            "discounted_return": float(discounted[e]),
            "rescue_rate": float(rate[e]),
            "success": bool(success[e]),
            "makespan": int(length[e]),
            "collisions": int(collisions[e]),
        }
        for e in range(n)
    ]


def random_legal_actions(
    obs: np.ndarray, infos: dict[str, np.ndarray], rng: np.random.Generator
) -> np.ndarray:
    """Uniformly random legal actions (the action masks)."""
    mask = infos["action_mask"]
    return np.asarray((rng.random(mask.shape) * mask).argmax(axis=-1))


@dataclass
class LearnerResult:
    """What a learner hands back: its evaluations and how fast it trained."""

    train_env_steps: int
    train_seconds: float
    evals: list[dict[str, Any]] = field(default_factory=list)  # per episode: ``env_steps``, ``policy``
    extra: dict[str, Any] = field(default_factory=dict)
    weights: dict[str, Any] | None = None
    """the final policy's parameters (``torch.save``-able), saved beside the run file"""

    @property
    def train_env_steps_per_s(self) -> float | None:
        if self.train_env_steps == 0 or self.train_seconds <= 0:
            return None
        return self.train_env_steps / self.train_seconds


class RunTracker:
    """The bookkeeping of one training run (module docstring). Call :meth:`start` once with
    the policies, :meth:`advance` after every batch of env-steps, :meth:`maybe_evaluate`
    between updates and :meth:`finish` at the end."""

    def __init__(
        self, task: TaskLike, seed: int, budget: int, on_steps: Callable[[int], None] | None = None
    ) -> None:
        self.task = task
        self.seed = seed
        self.budget = budget
        self.steps = 0
        self._on_steps = on_steps
        self._evals: list[dict[str, Any]] = []
        self._next_eval = 0
        self._last_eval = -1
        self._seconds = 0.0
        self._since: float | None = None

    @property
    def done(self) -> bool:
        return self.steps >= self.budget

    def _evaluate(self, policies: Policies) -> None:
        if self._since is not None:
            self._seconds += time.perf_counter() - self._since
        unknown = set(policies) - set(POLICY_KINDS)
        if unknown or "sampled" not in policies:
            raise ValueError(f"policies must be 'sampled' and optionally 'greedy', got {sorted(policies)}")
        for kind in POLICY_KINDS:
            if kind in policies:
                for record in evaluate(self.task, policies[kind], seed=self.seed + EVAL_SEED_OFFSET):
                    self._evals.append({"env_steps": self.steps, "policy": kind, **record})
        self._last_eval = self.steps
        while self._next_eval <= self.steps:
            self._next_eval += self.task.eval_every
        self._since = time.perf_counter()

    def start(self, policies: Policies) -> None:
        self._evaluate(policies)

    def advance(self, env_steps: int) -> None:
        self.steps += env_steps
        if self._on_steps is not None:
            self._on_steps(env_steps)

    def maybe_evaluate(self, policies: Policies) -> None:
        if self.steps >= self._next_eval and not self.done:
            self._evaluate(policies)

    def finish(
        self, policies: Policies, weights: dict[str, Any] | None = None, **extra: Any
    ) -> LearnerResult:
        if self._since is not None:
            self._seconds += time.perf_counter() - self._since
            self._since = None
        if self._last_eval != self.steps:
            self._evaluate(policies)
            self._since = None
        return LearnerResult(self.steps, self._seconds, self._evals, dict(extra), weights)
