"""Exact value of following a policy from a belief (no sampling): lower bounds for the planners."""

from __future__ import annotations

import math
from typing import Callable

from restaurant_marl import NOOP, BeliefModel, BeliefState

from .search import TableSearch

__all__ = ["rollout_value"]


def rollout_value(model: BeliefModel, choose: Callable[[BeliefState], int], belief: BeliefState,
                  ticks: int | float, discount: float, tables: TableSearch, first: int | None = None,
                  max_decisions: int = 2000) -> float:
    """E[sum_t discount**t r_t] over ``ticks`` ticks of ``first`` then ``choose`` (M7), on the belief.

    Branches on every outcome (readings, arrivals), so it is exact. An action longer than the
    ticks left is replaced by NOOP; after ``max_decisions`` the tables are left alone (their
    exact NOOP value), so the result stays the value of a real policy.
    """
    if ticks <= 0:
        return 0.0
    if max_decisions <= 0:
        return sum(tables.noop_value(tb, ticks) for tb in belief.tables)
    if ticks == math.inf and all(tb.empty for tb in belief.tables) and model.config.arrival_prob == 0:
        return 0.0
    action = choose(belief) if first is None else first
    step = model.step(belief, action)
    if step.ticks > ticks:
        step = model.step(belief, NOOP)
    now = sum(discount ** k * r for k, r in enumerate(step.tick_rewards))
    later = sum(p * rollout_value(model, choose, b, ticks - step.ticks, discount, tables, None, max_decisions - 1)
                for p, _, b in step.outcomes)
    return now + discount ** step.ticks * later
