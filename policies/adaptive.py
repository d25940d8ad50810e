"""mtp-adaptive: MTP's best first actions, each valued to the episode's end by MTP itself (rollout).

A fixed-horizon plan does not see what comes after its horizon: one that ends just after a
serve misses the penalties that follow (docs/planners.md, the horizon tables). This planner
keeps MTP as its *base policy* and looks further: MTP at its default horizon ranks the first
actions, and the best ``candidates`` of them are each valued exactly, on the belief, by
playing them and then the base policy to the end of the target horizon (by default the
episode's end, ``max_ticks``; ``rollout_value``: expectations, no sampling). It acts on the
best of those values, which are values of real policies, hence certified lower bounds; the
upper bounds are MTP's gain bounds over the same target.

Rollout policy improvement: the base policy's own action is always a candidate, and its value
is the base policy's value, so the chosen action is worth at least as much; with exact values
(no ASK or arrivals, where the belief follows the actions, B3) the whole episode then returns
at least the base policy's. The base policy's decisions are cached by belief, so the rollouts
of successive decisions share their common future. Within ``time_budget`` the candidates are
valued in rank order; when even the base action's value does not fit, it acts as the base
policy does, reporting the value of that action followed by leaving every table alone; and
when the base policy itself does not decide in time, it leaves every table alone (NOOP). Those
fallback values get a grace period as long as the budget (a few single-table sums), after
which they are -inf, as every planner's are when not even leaving the tables alone was valued
(it still plays the base action).
"""

from __future__ import annotations

import math
import time

from restaurant_marl import NOOP, BeliefState
from restaurant_marl.validate import check_int

from .base import PlannerTimeout, PlanResult, best_action
from .mtp import GainSearch, MTPPlanner
from .rollout import rollout_value

__all__ = ["AdaptiveMTPPlanner"]

_BASE_CACHE = 100_000  # base-policy decisions kept (beliefs recur across decisions and episodes)


class AdaptiveMTPPlanner(MTPPlanner):
    """MTP with rollouts of MTP to the episode's end (module docstring).

    ``horizon``: the ticks the values count; None (default) counts to the episode's end, the
    ``max_ticks`` of the config less the ticks played (``plan(belief)`` alone counts
    ``max_ticks``), at most ``max_target``. ``base_horizon``: the base MTP's horizon (None:
    MTP's default for the config). ``candidates``: how many of the base's best first actions
    are rolled out.
    """

    name = "mtp-adaptive"
    max_target = 10**6  # ticks of a target horizon; only the base policy's horizon is searched

    def __init__(self, config, horizon: int | None = None, discount: float = 0.95, time_budget: float | None = 0.5,
                 base_horizon: int | None = None, candidates: int = 3, relax_cap: int = 6,
                 seed: int | None = None) -> None:
        self._to_end = horizon is None
        target = min(config.max_ticks, self.max_target) if horizon is None else horizon
        super().__init__(config, target, discount, time_budget, relax_cap, seed)
        if self._to_end:
            self.horizon = None  # as given: the episode's end, however much of it is left
        if base_horizon is None:
            base_horizon = MTPPlanner.default_horizon_for(config)
        base_horizon = check_int(self.name, "base_horizon", base_horizon, 1, MTPPlanner.max_unbudgeted_horizon,
                                 f"None or an int in [1, {MTPPlanner.max_unbudgeted_horizon}] (ticks: the base MTP "
                                 "plans every decision of every rollout without a budget)")
        self.base = MTPPlanner(config, base_horizon, discount, None, relax_cap)
        self.base.tables = self.tables  # one single-table memo for both
        self.candidates = check_int(self.name, "candidates", candidates, 1, config.n_actions,
                                    f"an int in [1, {config.n_actions}] (first actions rolled out)")
        self._base_actions: dict[BeliefState, tuple[int, dict[int, float]]] = {}

    def _check_horizon(self, horizon, name: str = "horizon") -> int:
        """The target horizon: any number of ticks up to ``max_target`` (the base plans what searches)."""
        return check_int(self.name, name, horizon, 1, self.max_target,
                         f"None (the episode's end) or an int in [1, {self.max_target}] (ticks)")

    @classmethod
    def default_horizon_for(cls, config) -> None:
        """None: the default counts to the episode's end, whatever is left of it."""
        return None

    @property
    def target(self) -> int:
        """A plan's ticks by default: ``horizon``, or ``max_ticks`` (at most ``max_target``)."""
        return min(self.config.max_ticks, self.max_target) if self._to_end else self.horizon

    def act_belief(self, belief: BeliefState) -> int:
        if self._to_end:
            left = min(self.config.max_ticks - self.tracker.tick, self.max_target)
            return self.plan(belief, horizon=max(1, left)).action
        return self.plan(belief).action

    def base_plan(self, belief: BeliefState, deadline: float = math.inf) -> tuple[int, dict[int, float]]:
        """The base policy's action and first-action values at ``belief``: ``self.base.plan``'s,
        cached; ``PlannerTimeout`` past ``deadline`` (only finished decisions are cached, so every
        decision is the same whatever the budget)."""
        found = self._base_actions.get(belief)
        if found is None:
            h = self.base.horizon
            search = GainSearch(self.base, belief, target=h, depth=h, deadline=deadline, tables=self.tables)
            alone = search.leave_alone()
            q = {a: alone + g for a, g in search.root_q().items()}
            if len(self._base_actions) >= _BASE_CACHE:
                self._base_actions.clear()
            found = self._base_actions[belief] = (best_action(q), q)
        return found

    def _plan(self, belief: BeliefState, target: int, start: float) -> PlanResult:
        deadline = self._deadline(start)
        try:
            base_action, ranking = self.base_plan(belief, deadline)
        except PlannerTimeout:  # not even the base policy decided in time: NOOP, valued in a grace period
            self._grace()
            return self._timed_out(belief, target, {}, 0, start)
        rest = (a for a in self.model.legal_actions(belief) if a != base_action)  # MTP's pruned actions last
        order = [base_action] + sorted(rest, key=lambda a: (-ranking.get(a, -math.inf), a))
        upper = self._upper(belief, target, deadline)  # {} if it did not fit: nothing is known above

        def choose(b: BeliefState) -> int:
            return self.base_plan(b, deadline)[0]

        lower: dict[int, float] = {}
        for a in order[:self.candidates]:
            if self.model.duration(belief, a) > target:
                continue
            try:
                lower[a] = rollout_value(self.model, choose, belief, target, self.discount, self.tables, first=a,
                                         deadline=deadline)
            except PlannerTimeout:
                break
        bounded = bool(upper)
        if not lower:  # the base action, valued (in a grace period) as if every table were then left alone
            self._grace()
            try:
                value = rollout_value(self.model, _noop, belief, target, self.discount, self.tables,
                                      first=base_action, max_decisions=1)
            except PlannerTimeout:  # the base decided: follow it, its value unknown
                value = -math.inf
            high = max(max(upper.values()), value) if bounded else math.inf
            return PlanResult(base_action, value, {base_action: value}, 0, time.perf_counter() - start,
                              timed_out=True, lower=value, upper=high, depth=0, q_upper=upper)
        action = best_action(lower)
        for a, q in lower.items():  # float noise never inverts a bracket
            upper[a] = max(upper.get(a, -math.inf), q)
        self._grace()  # the bracket's rounding estimate is owed even past the budget
        try:
            magnitude = self.tables.magnitude(belief, target)
        except PlannerTimeout:  # no time left even for that: the value's own size
            magnitude = abs(lower[action])
        low, high = self._bracket(lower[action], max(upper.values()) if bounded else math.inf, magnitude)
        return PlanResult(action, lower[action], lower, len(lower), time.perf_counter() - start,
                          timed_out=time.perf_counter() > deadline, lower=low, upper=high, depth=target,
                          q_upper=upper)

    def _grace(self) -> None:
        """A second budget for the fallback values: as long again as the first."""
        self.tables.deadline = time.perf_counter() + (self.time_budget or math.inf)

    def _upper(self, belief: BeliefState, target: int, deadline: float) -> dict[int, float]:
        """Every first action's upper bound: MTP's gain bound one decision deep, over ``target``."""
        try:
            search = GainSearch(self, belief, target=target, depth=1, leaf="bound", deadline=deadline,
                                tables=self.tables)
            base = search.leave_alone()
            return {a: base + g for a, g in search.root_all().items()}
        except PlannerTimeout:
            return {}


def _noop(belief: BeliefState) -> int:
    return NOOP
