"""hadq-env: the heterogeneous rescue grid of the HADQ paper as a PettingZoo environment."""

from __future__ import annotations

from hadq_env import rescue_v0, scenarios
from hadq_env.core import Event
from hadq_env.scenario import AgentType, Rewards, Scenario, TargetKind, WorldEvent

__all__ = [
    "AgentType",
    "Event",
    "Rewards",
    "Scenario",
    "TargetKind",
    "WorldEvent",
    "__version__",
    "rescue_v0",
    "scenarios",
]

__version__ = "0.1.0"


def _register() -> None:
    """Register ``hadq/rescue-v0`` with PettingZoo's registry (pettingzoo >= 1.27)."""
    try:
        from pettingzoo import register
    except ImportError:  # older pettingzoo has no registry
        return
    from pettingzoo import aec_registry, parallel_registry

    if "hadq/rescue-v0" not in parallel_registry:
        register("parallel", "hadq/rescue-v0", entry_point="hadq_env.rescue_v0:parallel_env")
    if "hadq/rescue-v0" not in aec_registry:
        register("aec", "hadq/rescue-v0", entry_point="hadq_env.rescue_v0:env")


_register()
