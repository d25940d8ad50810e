"""M11's reward terms and M7's discounting, each written once: the simulator, the beliefs, the
planners, the evaluation and the config's overflow check all call these.
"""

from __future__ import annotations

import math
from typing import Sequence

__all__ = ["serve_reward", "max_serve_reward", "waiting_penalty", "LIFT_BONUS", "travel_reward",
           "log_largest_penalty", "discounted"]

LIFT_BONUS = 1.0  # a communication that lifts sat' to neutral or better (M11)


def serve_reward(sat_max: int, sat_after: int) -> float:
    """SERVE earns ``5 * (sat_max - sat' + 1)``: more the less satisfied the table (M11)."""
    return 5.0 * (sat_max - sat_after + 1)


def max_serve_reward(sat_max: int) -> float:
    """The largest reward of any tick: a SERVE at sat' = 0 (M11)."""
    return serve_reward(sat_max, 0)


def waiting_penalty(base: float, t: int) -> float:
    """``-(base ** t)``, t the capped time since the request (M11)."""
    return -(base ** t)


def travel_reward(distance: int) -> float:
    """GOTO's target earns ``-dist / 3`` once, in the first tick of the trip (M7, M11)."""
    return -distance / 3.0


def log_largest_penalty(bases: Sequence[float], t_max: int) -> float:
    """``log`` of the largest ``|waiting_penalty|`` with t up to ``t_max``, without overflowing."""
    return max(t_max * math.log(b) if b > 1.0 else 0.0 for b in bases)


def discounted(rewards: Sequence[float], discount: float, first_tick: int = 0) -> float:
    """``sum_k discount**(first_tick + k) * rewards[k]``: every tick discounted on its own (M7)."""
    total, weight = 0.0, discount ** first_tick
    for r in rewards:
        total += weight * r
        weight *= discount
    return total
