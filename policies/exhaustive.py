"""The reference planner: the V_h recursion of M7 over the joint belief of every table.

Plain and obviously correct: every legal action, every ASK reading and arrival outcome,
memoized on (joint belief, ticks left). Exponential in N and h; a time budget makes it report
a timeout instead of hanging.
"""

from __future__ import annotations

import math
import time

from restaurant_marl import BeliefState

from .base import Planner, PlannerTimeout, PlanResult, best_action, discounted

__all__ = ["ExhaustivePlanner"]


class ExhaustivePlanner(Planner):
    """The reference: M7's recursion over the whole joint belief, memoized; exponential in N and h."""

    name = "exhaustive"
    default_horizon = 3
    max_unbudgeted_horizon = 8

    def _plan(self, belief: BeliefState, horizon: int, start: float) -> PlanResult:
        self._deadline_at = self._deadline(start)
        self._nodes = 0
        memo: dict = {}
        q: dict[int, float] = {}
        try:
            for a in self.model.legal_actions(belief):
                value = self._q(belief, a, horizon, memo)
                if value is not None:
                    q[a] = value
        except PlannerTimeout:
            return self._timed_out(belief, horizon, q, self._nodes, start)
        action = best_action(q)
        return PlanResult(action, q[action], q, self._nodes, time.perf_counter() - start,
                          lower=q[action], upper=q[action], depth=horizon)

    def _q(self, b: BeliefState, a: int, h: int, memo: dict) -> float | None:
        """Q_h(b, a) of M7, or None when the action does not fit in h ticks."""
        if time.perf_counter() > self._deadline_at:
            raise PlannerTimeout
        step = self.model.step(b, a)
        if step.ticks > h:
            return None
        g = self.discount
        immediate = discounted(step.tick_rewards, g)
        future = sum(p * self._value(nb, h - step.ticks, memo) for p, _, nb in step.outcomes)
        return immediate + g ** step.ticks * future

    def _value(self, b: BeliefState, h: int, memo: dict) -> float:
        if h == 0:
            return 0.0
        key = (b, h)
        found = memo.get(key)
        if found is not None:
            return found
        self._nodes += 1
        best = -math.inf
        for a in self.model.legal_actions(b):
            value = self._q(b, a, h, memo)
            if value is not None and value > best:
                best = value
        memo[key] = best
        return best
