"""Agent types and groups, read from the agent ids, and the check that a library which needs
a constant agent list gets one. Library-free: every integration module builds on these."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pettingzoo import ParallelEnv

if TYPE_CHECKING:
    from hadq_env.vector import RescueVectorEnv


def agent_type(agent_id: str) -> str:
    """The agent type of an id: ``"H_0"`` -> ``"H"`` (ids are ``"{type}_{i}"``)."""
    kind, sep, index = agent_id.rpartition("_")
    if not sep or not kind or not index.isdigit():
        raise ValueError(f"agent id {agent_id!r} is not of the form '<type>_<index>'")
    return kind


def agent_groups(env: ParallelEnv | RescueVectorEnv) -> dict[str, list[str]]:
    """Agents grouped by type, in ``possible_agents`` order: ``{"H": ["H_0"], "M": ["M_0"]}``.
    This is TorchRL's ``group_map`` with one group per agent type."""
    groups: dict[str, list[str]] = {}
    for agent in env.possible_agents:
        groups.setdefault(agent_type(agent), []).append(agent)
    return groups


def check_constant_agents(
    helper: str, env: Any, library: str, kinds: tuple[str, ...], where: str = "rescue_v0.parallel_env"
) -> None:
    """A ``ValueError`` when ``env`` is a rescue env with the dynamic roster whose scenario
    has world events of ``kinds`` (agents arriving or leaving during an episode), which
    ``library`` cannot take; other envs pass unchecked."""
    base = getattr(env, "unwrapped", env)
    scenario: Any = getattr(base, "scenario", None)
    if getattr(base, "roster", None) != "dynamic" or not hasattr(scenario, "events"):
        return
    found = [f"events[{i}]: {ev.kind}" for i, ev in enumerate(scenario.events) if ev.kind in kinds]
    if not found:
        return
    what = {("join",): "join", ("join", "leave"): "join or are recalled"}.get(kinds, "/".join(kinds))
    raise ValueError(
        f"{helper}: scenario {scenario.name!r} has agents that {what} during an episode "
        f"({', '.join(found)}), and {library} needs a constant agent list; "
        f'pass roster="fixed" to {where}: every agent stays in env.agents for the whole episode, '
        "inactive while off the grid"
    )
