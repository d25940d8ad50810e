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

from restaurant_marl import BeliefState

from .base import PlannerTimeout, PlanResult, best_action, tie_tolerance
from .baselines import FCFSPolicy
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

    def __init__(self, config, horizon: int | None = 20, discount: float = 0.95, time_budget: float | None = 1.0,
                 max_depth: int = 6, relax_cap: int = 6, rollout: bool = True, seed: int | None = None) -> None:
        if horizon is None and not (discount < 1.0 and config.arrival_prob == 0.0):
            raise ValueError("horizon=None (infinite) needs discount < 1 and arrival_prob = 0")
        if not isinstance(max_depth, int) or max_depth < 1:
            raise ValueError(f"max_depth={max_depth!r} is invalid: allowed an int >= 1 (ticks)")
        self.max_depth = max_depth
        self._infinite = horizon is None
        self.rollout = rollout and config.arrival_prob == 0.0
        self._fcfs = FCFSPolicy(config)
        super().__init__(config, 1 if horizon is None else horizon, discount, time_budget, relax_cap, seed)

    @classmethod
    def default_horizon_for(cls, config) -> int:
        return cls.default_horizon

    @property
    def target(self) -> int | float:
        return math.inf if self._infinite else self.horizon

    def plan(self, belief: BeliefState, horizon: int | None = None) -> PlanResult:
        target = self.target if horizon is None else horizon
        start, deadline = time.perf_counter(), self._deadline()
        tables = self.tables
        tables.trim()
        result, nodes, depth = None, 0, 1
        rollouts = self._rollouts(belief, target, tables) if self.rollout and target > 1 else {}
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
            result = PlanResult(action, lower[action], lower, nodes, time.perf_counter() - start,
                                lower=lower[action], upper=max(upper.values()), depth=depth, q_upper=upper)
            exact = depth >= target
            if exact or all(lower[action] >= u + tie_tolerance(u) for u in others):
                break
            depth += 1
        if result is None:  # not even depth 1 fitted in the budget: leave everyone alone this decision
            return PlanResult(0, math.nan, {}, nodes, time.perf_counter() - start, timed_out=True)
        timed_out = time.perf_counter() > deadline
        return result._replace(seconds=time.perf_counter() - start, timed_out=timed_out)

    def _rollouts(self, belief, target, tables) -> dict[int, float]:
        """Each first action followed by FCFS: its exact value, a lower bound on its Q-value."""
        choose = self._fcfs.act_belief
        return {a: rollout_value(self.model, choose, belief, target, self.discount, tables, first=a)
                for a in self.model.legal_actions(belief) if self.model.duration(belief, a) <= target}

    def _bounds(self, belief, target, depth, tables, deadline):
        """Per first action: lower bounds (plan ``depth`` ticks, then NOOP) and upper bounds."""
        low = GainSearch(self, belief, target=target, depth=depth, leaf="noop", deadline=deadline, tables=tables)
        high = GainSearch(self, belief, target=target, depth=depth, leaf="bound", deadline=deadline, tables=tables)
        lower_gain, base = low.root_q()
        upper_gain = high.root_all()
        lower = {a: base + g for a, g in lower_gain.items()}
        upper = {a: base + g for a, g in upper_gain.items()}
        return lower, upper, low.nodes + high.nodes
