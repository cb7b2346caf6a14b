"""Version 0 of the rescue environment: ``parallel_env``, ``env`` and ``raw_env``.

The env card (actions, observations, arguments, version history) is ``docs/rescue.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from hadq_env.env import RescueParallelEnv
from hadq_env.scenario import Scenario

__all__ = ["env", "parallel_env", "raw_env"]


def parallel_env(
    scenario: str | Path | Scenario = "experiment2",
    *,
    obs_mode: str = "flat",
    view_radius: int | None = None,
    render_mode: str | None = None,
    roster: str = "dynamic",
    mask_in_obs: bool = False,
    **overrides: Any,
) -> RescueParallelEnv:
    """The rescue grid as a ParallelEnv. ``scenario`` is a preset name, a ``.toml`` path or
    a :class:`Scenario`; other keywords override scenario fields (``max_cycles=100``)."""
    return RescueParallelEnv(
        scenario,
        obs_mode=obs_mode,
        view_radius=view_radius,
        render_mode=render_mode,
        roster=roster,
        mask_in_obs=mask_in_obs,
        **overrides,
    )


def raw_env(
    scenario: str | Path | Scenario = "experiment2",
    *,
    obs_mode: str = "flat",
    view_radius: int | None = None,
    render_mode: str | None = None,
    roster: str = "dynamic",
    mask_in_obs: bool = False,
    **overrides: Any,
) -> AECEnv:
    """The AEC version with no wrappers: PettingZoo's ``parallel_to_aec`` conversion."""
    par = parallel_env(
        scenario,
        obs_mode=obs_mode,
        view_radius=view_radius,
        render_mode=render_mode,
        roster=roster,
        mask_in_obs=mask_in_obs,
        **overrides,
    )
    return parallel_to_aec_wrapper(par)


def env(
    scenario: str | Path | Scenario = "experiment2",
    *,
    obs_mode: str = "flat",
    view_radius: int | None = None,
    render_mode: str | None = None,
    roster: str = "dynamic",
    mask_in_obs: bool = False,
    **overrides: Any,
) -> AECEnv:
    """The AEC version, wrapped as PettingZoo's own envs are (order enforcing)."""
    aec = raw_env(
        scenario,
        obs_mode=obs_mode,
        view_radius=view_radius,
        render_mode=render_mode,
        roster=roster,
        mask_in_obs=mask_in_obs,
        **overrides,
    )
    return wrappers.OrderEnforcingWrapper(aec)
