"""Exact value of following a policy from a belief (no sampling): lower bounds for the planners."""

from __future__ import annotations

import math
from typing import Callable

from restaurant_marl import NOOP, BeliefModel, BeliefState

from restaurant_marl.rewards import discounted

from .budget import PlannerTimeout, expired
from .table_values import TableValues

__all__ = ["rollout_value"]


def rollout_value(model: BeliefModel, choose: Callable[[BeliefState], int], belief: BeliefState,
                  ticks: int | float, discount: float, tables: TableValues, first: int | None = None,
                  max_decisions: int = 2000, deadline: float = math.inf) -> float:
    """E[sum_t discount**t r_t] over ``ticks`` ticks of ``first`` then ``choose`` (M7), on the belief.

    Branches on every outcome (readings, arrivals), so it is exact; single-outcome stretches run
    as a loop. An action longer than the ticks left is replaced by NOOP; after ``max_decisions``
    the tables are left alone (their exact NOOP value), so the result stays a real policy's value.
    """
    total, weight, action = 0.0, 1.0, first
    for _ in range(max_decisions):
        if ticks <= 0:
            return total
        if expired(deadline):
            raise PlannerTimeout
        if ticks == math.inf and all(tb.empty for tb in belief.tables) and model.config.arrival_prob == 0:
            return total
        step = model.step(belief, choose(belief) if action is None else action)
        if step.ticks > ticks:
            step = model.step(belief, NOOP)
        total += weight * discounted(step.tick_rewards, discount)
        weight *= discount ** step.ticks
        ticks -= step.ticks
        action = None
        if len(step.outcomes) > 1:
            return total + weight * sum(p * rollout_value(model, choose, b, ticks, discount, tables, None,
                                                          max_decisions, deadline) for p, _, b in step.outcomes)
        belief = step.outcomes[0][2]
    return total + weight * sum(tables.noop_value(tb, ticks) for tb in belief.tables)
