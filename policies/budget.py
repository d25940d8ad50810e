"""A planner's time budget, shared by its search and the single-table values it computes."""

from __future__ import annotations

import math
import time

__all__ = ["PlannerTimeout", "expired"]


class PlannerTimeout(Exception):
    """Raised inside a search when its time budget runs out."""


def expired(deadline: float) -> bool:
    """Whether the ``time.perf_counter()`` deadline has passed (``math.inf``: never)."""
    return deadline != math.inf and time.perf_counter() > deadline
