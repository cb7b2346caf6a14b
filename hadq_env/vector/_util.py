"""Small numpy helpers that the batched engine and its facade share."""

from __future__ import annotations

import numpy as np

__all__ = ["any_true"]


def any_true(a: np.ndarray) -> bool:
    """``a.any()`` for a bool array; a speed trick: ``count_nonzero`` skips the reduction
    machinery and costs about a third on the small arrays of a step."""
    return bool(np.count_nonzero(a))
