"""What the world events (phase 7) and the debris rule take of a batch: a protocol.

:mod:`hadq_env.vector.world_events` and :mod:`hadq_env.vector.debris` read and write the
state arrays of the :class:`~hadq_env.vector.engine.Batch` that calls them; they name it by
this protocol, so that they do not import the engine and imports run one way (engine, then
world events, then debris). The arrays' shapes are those of the engine's.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from hadq_env.vector.tables import Tables

__all__ = ["BatchState"]


class BatchState(Protocol):
    """The parts of a :class:`~hadq_env.vector.engine.Batch` that phase 7 uses."""

    tables: Tables
    num_envs: int
    ev: dict[str, np.ndarray]
    fired: np.ndarray
    waiting: np.ndarray
    uniforms: np.ndarray | None
    pos: np.ndarray
    active: np.ndarray
    on_grid: np.ndarray
    joined: np.ndarray
    events: np.ndarray
    obstacle: np.ndarray
    cell_slot: np.ndarray
    cell_present: np.ndarray
    cell_rubble: np.ndarray
    target_cell: np.ndarray
    target_kind: np.ndarray
    present: np.ndarray

    def refresh_masks(self, env: np.ndarray, cell: np.ndarray) -> None: ...
