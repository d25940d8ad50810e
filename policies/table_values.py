"""One table's values, memoized, for every planner: outcomes, NOOP values W, relaxed values U.

Everything here is one table at a time (B2: tables are independent given the robot's actions),
keyed on the table's exact belief, so a search over many tables pays for each table once, and
a planner that keeps it pays again only for what changed since its last decision. These are the
leaf values of the searches: W is the value of a real plan (leave the table alone), U an
admissible optimistic value (a robot dedicated to the table).
"""

from __future__ import annotations

import math

from restaurant_marl import BeliefModel, BeliefState, Kind, TableBelief, TableOutcome, Tick
from restaurant_marl.belief import expected_reward
from restaurant_marl.codes import tick_of
from restaurant_marl.rewards import discounted, max_serve_reward

from .budget import PlannerTimeout, expired

__all__ = ["TableValues", "LOCAL_KINDS"]

LOCAL_KINDS = (Kind.SERVE, Kind.FOOD_NOT_READY, Kind.BE_BACK, Kind.ASK)


class TableValues:
    """Per-table memo tables for one model and discount.

    Every entry is a pure function of its key (an exact belief, a tick, a horizon, the robot's
    options), so a planner keeps one across its decisions: the next decision's tables are
    mostly this one's, a tick on. ``trim`` bounds the memory.
    """

    def __init__(self, model: BeliefModel, discount: float) -> None:
        self.model = model
        self.table_model = model.table_model
        self.discount = discount
        self.max_tick_reward = max_serve_reward(model.config.sat_max)
        self.deadline = math.inf  # a planner's, while it plans: the long NOOP sums stop at it
        self._outcomes: dict = {}
        self._noop: dict = {}
        self._relaxed: dict = {}
        self._rewards: dict = {}
        n_kinds = model.config.n_kinds
        self._local = tuple((int(k), tick_of(k), k == Kind.ASK) for k in LOCAL_KINDS if k < n_kinds)

    def __len__(self) -> int:
        return len(self._outcomes) + len(self._noop) + len(self._relaxed) + len(self._rewards)

    def trim(self, limit: int = 100_000) -> None:
        """Forget everything once more than ``limit`` entries are kept (values stay the same)."""
        if len(self) > limit:
            for memo in (self._outcomes, self._noop, self._relaxed, self._rewards):
                memo.clear()

    def outcome(self, tb: TableBelief, tick: Tick, ticks: int, bonus: float = 0.0, ask: bool = False) -> TableOutcome:
        key = (tb, tick, ticks, bonus, ask)
        found = self._outcomes.get(key)
        if found is None:
            found = self._outcomes[key] = self.model.table_outcome(tb, tick, ticks, bonus, ask)
        return found

    def discounted(self, rewards) -> float:
        return discounted(rewards, self.discount)

    # -- W: the value of a table left alone ------------------------------------------------
    def noop_value(self, tb: TableBelief, ticks: int | float) -> float:
        """W(b, R): discounted expected reward of R ticks of NOOP (``math.inf`` for R: infinite,
        needs discount < 1). Up to 64 ticks by the recursion W(b, R) = r + g E[W(b', R - 1)], memoized;
        longer, iterates to the fixed point of the NOOP chain and sums the rest in closed form."""
        key = (tb, ticks)
        found = self._noop.get(key)
        if found is not None:
            return found
        g = self.discount
        if ticks <= 0:
            return 0.0
        if ticks <= 64:  # short: recurse, so a NOOP chain's values share their tails
            out = self.outcome(tb, Tick.NOOP, 1)
            reward = out.rewards[0]
            if ticks == 1:
                total = reward
            elif len(out.branches) == 1 and out.branches[0][2] == tb:  # fixed point: reward repeats
                total = reward * ((1 - g ** ticks) / (1 - g) if g < 1 else ticks)
            else:
                total = reward + g * sum(p * self.noop_value(b, ticks - 1) for p, _, b in out.branches)
            self._noop[key] = total
            return total
        frontier = {tb: 1.0}
        total, weight, k = 0.0, 1.0, 0
        while k < ticks and frontier:
            if k % 64 == 0 and expired(self.deadline):
                raise PlannerTimeout
            nxt: dict[TableBelief, float] = {}
            expected = 0.0
            for b, p in frontier.items():
                out = self.outcome(b, Tick.NOOP, 1)
                expected += p * out.rewards[0]
                for q, _, b2 in out.branches:
                    nxt[b2] = nxt.get(b2, 0.0) + p * q
            total += weight * expected
            k += 1
            if len(nxt) == 1 and nxt.keys() == frontier.keys():  # fixed point: reward repeats
                remaining = ticks - k
                tail = expected * (g / (1 - g) if remaining == math.inf else
                                   (g * (1 - g ** remaining) / (1 - g) if g < 1 else remaining))
                total += weight * tail
                break
            weight *= g
            frontier = nxt
        self._noop[key] = total
        return total

    # -- U: an admissible optimistic value of one table ---------------------------------------
    def relaxed_values(self, tb: TableBelief, here: bool, ticks: int, options: tuple,
                       wait: int = 0) -> tuple[float, ...]:
        """``U[m]``, m = 0 .. R: the best value of this table alone over R = ``ticks`` ticks with a
        robot that spends at most m ticks on it (GOTO's ticks and each local action; NOOP and
        leaving are free), may leave at no cost and come back from any origin ``options`` =
        ((duration, travel reward), ...), its first arrival no sooner than ``wait`` ticks from now (no
        route beats the direct trip, M6). ``U[m]`` bounds the table's contribution under every
        joint plan that spends at most m ticks on it (see docs/planners.md)."""
        if ticks <= 0:
            return (0.0,)
        key = (tb, here, ticks, options, wait)
        found = self._relaxed.get(key)
        if found is not None:
            return found
        if ticks == 1:
            found = self._relaxed[key] = self._last_tick(tb, here, options, wait)
            return found
        if expired(self.deadline):  # with ASK and arrivals this recursion branches widely
            raise PlannerTimeout
        best = [-math.inf] * (ticks + 1)
        self._continue(best, self.outcome(tb, Tick.NOOP, 1), here, ticks, options, max(0, wait - 1), 0)
        if here:
            legal = self.table_model.legal_kinds(tb.obs, True)
            for kind, tick, ask in self._local:
                if legal[kind]:
                    self._continue(best, self.outcome(tb, tick, 1, ask=ask), True, ticks, options, 0, 1)
            for m, v in enumerate(self.relaxed_values(tb, False, ticks, options)):
                if v > best[m]:
                    best[m] = v
        elif not tb.empty:
            for d, travel in options:
                if wait <= d <= ticks:
                    self._continue(best, self.outcome(tb, Tick.TRAVEL, d, travel), True, ticks, options, 0, d)
        found = self._relaxed[key] = tuple(best)
        return found

    def _last_tick(self, tb: TableBelief, here: bool, options: tuple, wait: int) -> tuple[float, float]:
        """``U`` over one tick, the DP's leaves: NOOP's reward without budget, the best single
        action's with one tick; rewards only, no successor beliefs."""
        noop = best = self._tick_reward(tb, Tick.NOOP)
        if here:
            legal = self.table_model.legal_kinds(tb.obs, True)
            for kind, tick, _ in self._local:
                if legal[kind]:
                    best = max(best, self._tick_reward(tb, tick))
            best = max(best, self.relaxed_values(tb, False, 1, options)[1])
        elif not tb.empty:
            for d, travel in options:
                if wait <= d <= 1:
                    best = max(best, self._tick_reward(tb, Tick.TRAVEL) + travel)
        return noop, best

    def _tick_reward(self, tb: TableBelief, tick: Tick) -> float:
        key = (tb, tick)
        found = self._rewards.get(key)
        if found is None:
            found = self._rewards[key] = expected_reward(tb, self.table_model.transition(tb.obs, tick))
        return found

    def _continue(self, best: list[float], out: TableOutcome, here: bool, ticks: int, options: tuple,
                  wait: int, cost: int) -> None:
        """Raise ``best[m]``, m = cost .. ticks, to the value of ``out`` (``cost`` budget ticks) and
        then the best with what is left."""
        rewards, branches = out
        d = len(rewards)
        now, left = (rewards[0] if d == 1 else self.discounted(rewards)), ticks - d
        if left <= 0:
            later: tuple[float, ...] | list[float] = (0.0,)
            left = 0
        elif len(branches) == 1:  # one successor (p = 1): no mixing
            later = self.relaxed_values(branches[0][2], here, left, options, wait)
        else:
            later = [0.0] * (left + 1)
            for p, _, b in branches:
                later = [acc + p * v for acc, v in zip(later, self.relaxed_values(b, here, left, options, wait))]
        g = self.discount ** d
        for m in range(cost, ticks + 1):
            v = now + g * later[m - cost if m - cost < left else left]
            if v > best[m]:
                best[m] = v

    def magnitude(self, belief: BeliefState, ticks: int | float) -> float:
        """``sum_i |W_i|``: the size of the terms a gain over leaving the tables alone is taken from."""
        return sum(abs(self.noop_value(tb, ticks)) for tb in belief.tables)

    def leave_alone(self, belief: BeliefState, ticks: int | float) -> float:
        """The value of leaving every table alone for ``ticks`` ticks: the sum of their W (B2, M7).
        A real plan's value, so a lower bound on the optimum from ``belief``."""
        return sum(self.noop_value(tb, ticks) for tb in belief.tables)
