"""Value checks shared by the scenario's validation and the batched env's arguments."""

from __future__ import annotations

from typing import Any

import numpy as np


def is_int(value: Any) -> bool:
    """A Python or NumPy integer, not a ``bool``: ``True`` is an ``int`` to Python but never a
    count, a step or a seed here."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)
