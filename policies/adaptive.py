"""mtp-adaptive: long and infinite horizons by iterative deepening with bounds.

At depth D the search branches over the first D ticks and values the rest of the target
horizon two ways: *lower*, by leaving every table alone after the plan (a real policy's value,
exact on the belief); *upper*, by the gain bound of :class:`GainSearch` (per-table relaxed
values for short tails, the one-serve-per-tick reward bound for long ones). It stops as soon as
the best first action's lower bound reaches every other first action's upper bound, or at the
target horizon (where both are exact), the depth limit or the time budget; the result reports
the bounds, which always bracket the optimal value of the target horizon.
"""

from __future__ import annotations

import math
import time

from typing import Any

from restaurant_marl import BeliefState
from restaurant_marl.validate import check_flag, check_int, fail

from .base import PlannerTimeout, PlanResult, best_action, tie_tolerance
from .baselines import FCFSPolicy
from .bounds import GainBounds
from .mtp import GainSearch, MTPPlanner
from .rollout import rollout_value

__all__ = ["AdaptiveMTPPlanner"]


class AdaptiveMTPPlanner(MTPPlanner):
    """Iterative deepening MTP with lower and upper bounds; ``horizon=None`` is infinite.

    ``max_depth`` caps the search depth in ticks; ``time_budget`` (seconds) stops deepening.
    Each first action's lower bound is also at least its value followed by FCFS, computed
    exactly on the belief (``rollout=False`` turns that off; with arrivals it is off).
    """

    name = "mtp-adaptive"
    default_horizon = 20
    max_target = 10**6  # ticks of a finite target horizon; its search branches only max_depth deep

    def __init__(self, config, horizon: int | None = 20, discount: float = 0.95, time_budget: float | None = 1.0,
                 max_depth: int = 6, relax_cap: int = 6, rollout: bool = True, seed: int | None = None) -> None:
        self._infinite = horizon is None
        self.rollout = check_flag(self.name, "rollout", rollout)
        super().__init__(config, 1 if self._infinite else horizon, discount, time_budget, relax_cap, seed)
        if self._infinite and not (self.discount < 1.0 and config.arrival_prob == 0.0):
            fail(self.name, "horizon", None, "an int with discount = 1 or arrivals (None, infinite, needs "
                 "discount < 1 and arrival_prob = 0)")
        if self._infinite and (math.log(config.n_tables) + config.log_largest_tick_reward()
                               - math.log1p(-self.discount) > math.log(1e300)):
            fail(self.name, "horizon", None, f"an int here (None, infinite: the discounted sum of rewards up to "
                 f"exp({config.log_largest_tick_reward():.0f}) per tick at discount {self.discount} overflows a float)")
        self.max_depth = super()._check_horizon(max_depth, "max_depth")
        self.rollout = self.rollout and config.arrival_prob == 0.0
        self._fcfs = FCFSPolicy(config)

    def _check_horizon(self, horizon: Any, name: str = "horizon") -> int:
        """The target horizon: any number of ticks up to ``max_target`` (the depth is what searches)."""
        return check_int(self.name, name, horizon, 1, self.max_target,
                         f"None (infinite) or an int in [1, {self.max_target}] (ticks)")

    @classmethod
    def default_horizon_for(cls, config) -> int:
        return cls.default_horizon

    @property
    def target(self) -> int | float:
        return math.inf if self._infinite else self.horizon

    def _plan(self, belief: BeliefState, target: int | float, start: float) -> PlanResult:
        deadline = self._deadline(start)
        tables = self.tables
        result, nodes, depth = None, 0, 1
        rollouts = self._rollouts(belief, target, tables, deadline) if self.rollout and target > 1 else {}
        while depth <= min(self.max_depth, target):
            try:
                lower, upper, n = self._bounds(belief, target, depth, tables, deadline)
            except PlannerTimeout:
                break
            if depth < target:
                for a, value in rollouts.items():  # also for actions the search pruned
                    lower[a] = max(lower.get(a, -math.inf), value)
            for a in lower:
                upper[a] = max(upper.get(a, -math.inf), lower[a])  # float noise never inverts a bracket
            nodes += n
            action = best_action(lower)
            others = [u for a, u in upper.items() if a != action]
            low, high = self._bracket(lower[action], max(upper.values()), tables.magnitude(belief, target))
            result = PlanResult(action, lower[action], lower, nodes, time.perf_counter() - start,
                                lower=low, upper=high, depth=depth, q_upper=upper)
            exact = depth >= target
            if exact or all(lower[action] >= u + tie_tolerance(u) for u in others):
                break
            depth += 1
        if result is None:  # not even depth 1 fitted in the budget: the best rollout, or leave everyone alone
            try:
                bounds = GainBounds(self.config, tables, self.layout, belief, target, self.relax_cap)
                upper = tables.leave_alone(belief, target) + bounds.reward_bound(0, {}, target)
            except PlannerTimeout:
                upper = math.inf
            return self._timed_out(belief, target, rollouts, nodes, start, upper)
        timed_out = time.perf_counter() > deadline
        return result._replace(seconds=time.perf_counter() - start, timed_out=timed_out)

    def _rollouts(self, belief, target, tables, deadline) -> dict[int, float]:
        """Each first action followed by FCFS: its exact value, a lower bound on its Q-value;
        those finished by the deadline."""
        choose, values = self._fcfs.act_belief, {}
        try:
            for a in self.model.legal_actions(belief):
                if self.model.duration(belief, a) <= target:
                    values[a] = rollout_value(self.model, choose, belief, target, self.discount, tables, first=a,
                                              deadline=deadline)
        except PlannerTimeout:
            pass
        return values

    def _bounds(self, belief, target, depth, tables, deadline):
        """Per first action: lower bounds (plan ``depth`` ticks, then NOOP) and upper bounds."""
        low = GainSearch(self, belief, target=target, depth=depth, leaf="noop", deadline=deadline, tables=tables)
        high = GainSearch(self, belief, target=target, depth=depth, leaf="bound", deadline=deadline, tables=tables)
        base = low.leave_alone()
        lower_gain = low.root_q()
        upper_gain = high.root_all()
        lower = {a: base + g for a, g in lower_gain.items()}
        upper = {a: base + g for a, g in upper_gain.items()}
        return lower, upper, low.nodes + high.nodes
