"""Scenarios: the map, agent types, target kinds and rewards of one rescue world.

A :class:`Scenario` is plain, frozen data. It is validated when it is built, so an
invalid world cannot exist, and it round-trips through TOML so every result can store
the exact world it was made with. The rules that act on it live in :mod:`hadq_env.core`.

One module per job: :mod:`.parts` (the kinds, types, rewards, events and parsed map a
scenario is made of), :mod:`.model` (the :class:`Scenario`), :mod:`.validation` (every
check, each error naming where), :mod:`.derive` (the defaults of a text map),
:mod:`.toml_io` (TOML in and out) and :mod:`.layout` (reading the map, drawing layouts).
"""

from __future__ import annotations

from hadq_env.scenario.layout import MAX_OBSTACLE_DRAWS as MAX_OBSTACLE_DRAWS
from hadq_env.scenario.layout import passable as passable
from hadq_env.scenario.model import LAYOUT_CACHE as LAYOUT_CACHE
from hadq_env.scenario.model import Scenario
from hadq_env.scenario.parts import EVENT_KINDS, AgentType, Layout, Rewards, TargetKind, WorldEvent
from hadq_env.scenario.parts import EXIT as EXIT
from hadq_env.scenario.parts import FREE as FREE
from hadq_env.scenario.parts import OBSTACLE as OBSTACLE
from hadq_env.scenario.parts import DerivationRule as DerivationRule
from hadq_env.scenario.parts import JointPayout as JointPayout
from hadq_env.scenario.parts import LayoutMode as LayoutMode
from hadq_env.scenario.parts import RewardMode as RewardMode
from hadq_env.scenario.parts import TypeCounts as TypeCounts
from hadq_env.scenario.validation import IdleAgentTypeWarning, idle_agent_types

__all__ = [
    "EVENT_KINDS",
    "AgentType",
    "IdleAgentTypeWarning",
    "Layout",
    "Rewards",
    "Scenario",
    "TargetKind",
    "WorldEvent",
    "idle_agent_types",
]
