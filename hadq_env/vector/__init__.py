"""A batched rescue world: ``num_envs`` copies stepped in lockstep with numpy.

:class:`RescueVectorEnv` steps every environment at once with the rules of
:mod:`hadq_env.core` (docs/rules.md), the whole world included: per-episode layouts and level
sets, world events, joins and recalls, both rosters, ordered, timed and blocking kinds, and
capabilities per agent type (terrain and ``passes``, hidden targets and discovery, needs per
type). It
returns the same :class:`~hadq_env.core.Event` codes as the ParallelEnv;
``tests/vector/`` checks it step for step against ``rescue_v0.parallel_env``.

The package, by subject:

- :mod:`~hadq_env.vector.tables`: the tables compiled once from the worlds of a batch;
- :mod:`~hadq_env.vector.engine`: the state of every environment and the step, phase by
  phase under the core's names (:mod:`~hadq_env.vector.collisions`: the table that finds
  phase 2's conflicts); :mod:`~hadq_env.vector.world_events` (phase 7) and
  :mod:`~hadq_env.vector.debris` (where random debris may fall), which take the engine's
  state by the protocol of :mod:`~hadq_env.vector.batch_state` (so imports run one way);
- :mod:`~hadq_env.vector.observe`: observations (the egocentric ``view_radius`` windows
  included), infos and ``state()``;
- :mod:`~hadq_env.vector.env`: the facade, :class:`RescueVectorEnv` (its ``render()`` draws
  each environment with :mod:`hadq_env.render`).

``roster`` has the ParallelEnv's meaning, for every batch: with ``"dynamic"`` (default)
``terminated``/``truncated`` are true only in the step in which the agent leaves (exit,
recall, or the end of the episode), and an environment's episode ends when no agent is on
the grid (pending joins are dropped) or at ``max_cycles``; with ``"fixed"`` every flag is held
back until the episode ends for all (no agent on the grid and no join pending, or
``max_cycles``), then agents that exited are terminated and all others truncated. Arrays keep
their shape: the row of an agent not yet joined, or gone in an earlier step, is that of an
inactive fixed-roster agent (event ``INACTIVE``, reward 0, a zero observation or, in the
``position`` modes, its last or entry cell, one legal action).

Autoreset follows Gymnasium's ``AutoresetMode.NEXT_STEP``: the step in which an
environment's episode ends returns its final observation; the *next* ``step`` call ignores
its actions, resets it and returns the reset observation with reward 0, ``terminated =
truncated = False`` and the reset infos.

Randomness: sub-env ``e`` owns a generator ``gymnasium.utils.seeding.np_random(seed + e)``,
made at its first episode from the constructor's ``seed`` (else fresh entropy) and remade by
every ``reset(seed=...)``; each of its episodes, the autoresets included, draws from it the
layout index (per-episode layouts only) and then the event-stream entropy
(:func:`hadq_env.core.draw_episode`). So sub-env ``e`` plays exactly the episodes of a
ParallelEnv reset first with ``seed + e`` and then without a seed. Scenarios with a fixed
layout and no world events draw nothing (their episodes are all alike).
"""

from hadq_env.vector.env import ROSTERS, VECTOR_OBS_MODES, RescueVectorEnv
from hadq_env.vector.tables import compatible

__all__ = ["ROSTERS", "VECTOR_OBS_MODES", "RescueVectorEnv", "compatible"]
