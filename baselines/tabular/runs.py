"""The data every part of the paper pipeline passes around: a learner's hyper-parameters
(:class:`QConfig`), one training run (:class:`RunSpec`) and what was computed for it
(:class:`RunResult`).

Plain dataclasses with no numpy, no environment and no plotting imported, so the store, the
report and any backend can share them without pulling in each other's dependencies.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hadq_env.scenario import Scenario

__all__ = ["QConfig", "Results", "RunResult", "RunSpec", "scenario_from_toml"]


@dataclass(frozen=True)
class QConfig:
    """Hyper-parameters of the independent Q-learners (paper values by default)."""

    alpha: float = 0.01
    """learning rate (paper: 0.01)"""
    gamma: float = 0.9
    """discount factor (paper: 0.9)"""
    epsilon: float = 0.1
    """probability of a uniformly random action, else greedy with random tie-break (paper: 0.1)"""
    obs_mode: str = "position"
    """tabular state: 'position' (the agent's cell, paper) or 'position_targets' (cell + present targets)"""

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"QConfig.alpha must be in (0, 1], got {self.alpha!r}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"QConfig.gamma must be in [0, 1], got {self.gamma!r}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"QConfig.epsilon must be in [0, 1], got {self.epsilon!r}")
        if self.obs_mode not in ("position", "position_targets"):
            raise ValueError(
                f"QConfig.obs_mode must be 'position' or 'position_targets', got {self.obs_mode!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class RunSpec:
    """One training run: everything its result depends on."""

    experiment: str  # "experiment1", "experiment2", "experiment3"
    key: str  # the configuration within the experiment, e.g. "heterogeneous", "targets-6"
    scenario_toml: str  # Scenario.to_toml() of the exact world
    seed: int  # seeds the learners' numpy Generator (and the env's reset)
    config: QConfig
    episodes: int

    @property
    def run_id(self) -> str:
        return f"{self.experiment}/{self.key}/seed-{self.seed}"

    def scenario(self) -> Scenario:
        return scenario_from_toml(self.scenario_toml)


@functools.lru_cache(maxsize=1024)
def scenario_from_toml(text: str) -> Scenario:
    """Parsed once per text: planning a call looks at each run's scenario several times, and a
    Scenario is immutable, so the runs of one text share it."""
    from hadq_env.scenario import Scenario

    return Scenario.from_toml(text)


@dataclass
class RunResult:
    """What a backend computed for one :class:`RunSpec`."""

    totals: list[float]  # per training episode: reward summed over agents and steps
    lengths: list[int]  # per training episode: joint steps
    # one episode of the greedy policy (deterministic ties), reset with the run's seed
    greedy_total: float  # its total reward
    greedy_length: int
    greedy_trajectory: list[list[tuple[int, int]]]  # per agent: (row, col) cells of the greedy episode
    greedy_events: list[list[int]]  # per agent: Event value of each of its greedy steps
    agents: list[str]  # possible_agents order of the per-agent lists
    exits: list[int] = field(default_factory=list)  # per training episode: agents that reached the exit
    wall_time: float = 0.0  # seconds spent on this run (not part of the result's identity)
    q_tables: list[Any] | None = None  # optional per-agent numpy arrays; not saved


# experiment -> configuration key -> (spec, result) of every seed
Results = dict[str, dict[str, list[tuple[RunSpec, RunResult]]]]
