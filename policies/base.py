"""The policy interface every baseline and planner implements, and the plan result planners report.

A policy acts for the robot in the AEC loop or the Gymnasium env: ``reset(seed=None)`` at the
start of an episode, then ``act(observation, info) -> int`` each decision. It keeps its own
exact belief with :class:`restaurant_marl.tracker.BeliefTracker` (what a real robot would do),
so it needs nothing but the robot's observation. Planners also expose ``plan(belief)``.
"""

from __future__ import annotations

import math
import time
from typing import Any, NamedTuple

import numpy as np

from restaurant_marl import BeliefModel, BeliefState, RestaurantConfig
from restaurant_marl.observation import robot_obs_length
from restaurant_marl.tracker import BeliefTracker

__all__ = ["Policy", "Planner", "PlanResult", "best_action", "tie_tolerance", "discounted"]


class PlanResult(NamedTuple):
    """A planner's answer: the action, its value (M7, discounted over ``horizon`` ticks) and statistics.

    ``q_values`` maps each evaluated first action to its value (a lower bound for ``mtp-adaptive``,
    whose ``q_upper`` holds every first action's upper bound). ``lower`` / ``upper`` bound the
    optimal value; exact planners report both equal to ``value``.
    """

    action: int
    value: float
    q_values: dict[int, float]
    nodes: int
    seconds: float
    timed_out: bool = False
    lower: float = math.nan
    upper: float = math.nan
    depth: int = 0
    q_upper: dict[int, float] | None = None

    @property
    def gap(self) -> float:
        """``upper - lower``: 0 when the value is exact."""
        return self.upper - self.lower


def discounted(rewards, discount: float) -> float:
    """``sum_k discount**k * rewards[k]``: a decision's tick rewards discounted from its first tick (M7)."""
    total, weight = 0.0, 1.0
    for r in rewards:
        total += weight * r
        weight *= discount
    return total


def tie_tolerance(value: float) -> float:
    """Values this close count as equal, so every planner breaks ties the same way."""
    return 1e-9 * max(1.0, abs(value))


def best_action(q_values: dict[int, float]) -> int:
    """The lowest action index whose value is within tolerance of the best (shared tie rule)."""
    top = max(q_values.values())
    return min(a for a, q in q_values.items() if q >= top - tie_tolerance(top))


class Policy:
    """Base class: belief tracking from observations, and ``act`` built on ``act_belief``."""

    name = "policy"

    def __init__(self, config: RestaurantConfig, seed: int | None = None) -> None:
        self.config = config
        self.model = BeliefModel(config)
        self.tracker = BeliefTracker(config, self.model)
        self._seed = seed
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: the belief goes back to the initial one; a seed re-seeds."""
        if seed is not None or not hasattr(self, "rng"):
            self.rng = np.random.default_rng(seed if seed is not None else self._seed)
        self.tracker.reset()
        self._last_action: int | None = None

    def act(self, observation: Any, info: dict | None = None) -> int:
        """The robot's action for an observation from ``env.last()`` or ``gymnasium`` ``step``."""
        vector = observation["observation"] if isinstance(observation, dict) else observation
        if self._last_action is not None:
            self.tracker.update_from_vector(self._last_action, np.asarray(vector)[:robot_obs_length(self.config)])
        action = int(self.act_belief(self.tracker.belief))
        self._last_action = action
        return action

    def act_belief(self, belief: BeliefState) -> int:  # pragma: no cover - abstract
        raise NotImplementedError


class Planner(Policy):
    """A policy that plans over ``horizon`` ticks with ``discount`` per tick (M7)."""

    default_horizon = 3

    def __init__(self, config: RestaurantConfig, horizon: int | None = None, discount: float = 0.95,
                 time_budget: float | None = None, seed: int | None = None) -> None:
        horizon = self.default_horizon_for(config) if horizon is None else horizon
        if not isinstance(horizon, int) or isinstance(horizon, bool) or horizon < 1:
            raise ValueError(f"horizon={horizon!r} is invalid: allowed an int >= 1 (ticks)")
        if not isinstance(discount, (int, float)) or not 0.0 < discount <= 1.0:
            raise ValueError(f"discount={discount!r} is invalid: allowed a number in (0, 1]")
        if time_budget is not None and not time_budget > 0:
            raise ValueError(f"time_budget={time_budget!r} is invalid: allowed None or seconds > 0")
        self.horizon, self.discount, self.time_budget = horizon, float(discount), time_budget
        super().__init__(config, seed)

    @classmethod
    def default_horizon_for(cls, config: RestaurantConfig) -> int:
        """The horizon used when none is given."""
        return cls.default_horizon

    def plan(self, belief: BeliefState) -> PlanResult:  # pragma: no cover - abstract
        raise NotImplementedError

    def act_belief(self, belief: BeliefState) -> int:
        return self.plan(belief).action

    def _deadline(self) -> float:
        return math.inf if self.time_budget is None else time.perf_counter() + self.time_budget


class PlannerTimeout(Exception):
    """Raised inside a search when its time budget runs out."""
