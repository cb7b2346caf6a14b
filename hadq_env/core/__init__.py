"""The rules of the rescue world (docs/rules.md), in one place.

Pure Python (plus NumPy for the event stream) with no PettingZoo, Gymnasium or pygame: a
:class:`World` (:mod:`~hadq_env.core.world`) holds the static tables compiled from one layout
of a :class:`~hadq_env.scenario.Scenario`, a :class:`State` (:mod:`~hadq_env.core.state`)
everything that changes during an episode, and :func:`step` (:mod:`~hadq_env.core.phases`)
advances every agent at once as the phases of docs/rules.md in order, phase 7 being the
world events (:mod:`~hadq_env.core.world_events`). Every front (ParallelEnv, AEC, the
batched env's reference, the renderer, the baselines) reads the world through this package.
"""

from __future__ import annotations

from hadq_env.core.phases import (  # noqa: F401
    blocked_movers,
    discover,
    end_of_step,
    expire_windows,
    intents,
    move,
    payouts,
    reach_exit,
    reset,
    resolve_collisions,
    step,
    visit_targets,
    work_on_rubble,
)

# The public names (``__all__``), and beside them what the package offers by name: the phases
# of a step, the other move constants, the helpers the batched env and the baselines import.
from hadq_env.core.state import (  # noqa: F401
    State,
    action_mask,
    agent_moves,
    draw_episode,
    rubble_bumps,
    world_event_stream,
    world_event_uniforms,
)
from hadq_env.core.world import (  # noqa: F401
    DOWN,
    LEFT,
    MOVES,
    NO_CELL,
    RIGHT,
    STAY,
    UP,
    WORLD_CACHE,
    Event,
    Outcome,
    World,
    WorldEventSpec,
    _next_cells,
    moves_mask,
    world_at,
)
from hadq_env.core.world_events import (  # noqa: F401
    apply_world_events,
    cut_cells,
    debris_eligible,
    debris_eligible_by_type,
    open_eligible,
    passable_cells,
    spawn_eligible,
    spawn_reachable,
)

__all__ = [
    "MOVES",
    "NO_CELL",
    "STAY",
    "Event",
    "State",
    "World",
    "WorldEventSpec",
    "action_mask",
    "cut_cells",
    "debris_eligible",
    "draw_episode",
    "moves_mask",
    "open_eligible",
    "reset",
    "spawn_eligible",
    "step",
    "world_at",
    "world_event_stream",
    "world_event_uniforms",
]
