"""MTP, the multi-task planner: the optimal value of M7, fast, by the independence of the tables.

The joint value splits as ``V_h(b) = sum_i W_i(b_i, h) + G(b, h)``: every table's value left
alone under NOOP (``W``, one number per table, the same for every plan) plus the *gain* of the
best plan over leaving everyone alone. An action on table j changes only j's term, by
``delta_j``; every other table's reward and future are already in its ``W``. So the search
(a) tracks explicitly only the tables a plan has touched: the others are their NOOP chains,
shared by every node at the same tick; (b) bounds a node's gain by the ``tau`` largest
single-table gains ``U_i - W_i`` (in ``tau`` ticks at most ``tau`` tables can be touched, and
``U_i`` bounds table i's value with a dedicated robot free to come from any origin), and prunes
the actions whose bound cannot beat the best found. ASK readings and arrivals branch as in the
exact recursion, so different branches may attend different tables. docs/planners.md has the
argument in full.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time

from restaurant_marl import BeliefState, Kind, TableBelief, Tick, decode_action
from restaurant_marl.belief import tick_of
from restaurant_marl.robot import goto_duration, manhattan

from .base import Planner, PlannerTimeout, PlanResult, best_action, tie_tolerance
from .search import TableSearch

__all__ = ["MTPPlanner", "GainSearch"]


class GainSearch:
    """One decision's search from ``root``: gains over NOOP with bounds (see module docstring).

    ``target`` is the horizon the values count (W over the remaining target ticks); ``depth``
    is how far the search branches. At the depth limit a node's gain is 0 (``leaf="noop"``: the
    plan then leaves everyone alone, a lower bound) or its upper bound (``leaf="bound"``).
    """

    def __init__(self, planner: "MTPPlanner", root: BeliefState, target: int | float, depth: int,
                 leaf: str = "noop", deadline: float = math.inf, tables: TableSearch | None = None) -> None:
        self.cfg = planner.config
        self.g = planner.discount
        self.tables = tables or TableSearch(planner.model, planner.discount)
        self.root, self.target, self.depth, self.leaf = root, target, depth, leaf
        self.deadline = deadline
        self.nodes = 0
        self._memo: dict = {}
        self._chains: list[list[TableBelief]] = [[tb] for tb in root.tables]
        self._options = tuple(self._goto_options(i) for i in range(self.cfg.n_tables))
        self._relax_cap = planner.relax_cap

    # -- per-table pieces -----------------------------------------------------------------
    def _goto_options(self, i: int) -> tuple:
        """(duration, distance) of the cheapest trip to table i per duration, from any cell the
        robot can stand on during this decision (its cell now, and the other tables' cells)."""
        cfg, cell = self.cfg, self.cfg.table_positions[i]
        arrivals = cfg.arrival_prob > 0
        origins = {self.root.robot} | {cfg.table_positions[j] for j, tb in enumerate(self.root.tables)
                                      if j != i and (arrivals or not tb.empty)}
        origins.discard(cell)
        best: dict[int, int] = {}
        for o in origins:
            d, dist = goto_duration(cfg, o, cell), manhattan(o, cell)
            best[d] = min(dist, best.get(d, dist))
        return tuple(sorted(best.items()))

    def chain(self, i: int, t: int) -> TableBelief | None:
        """Table i at tick t if left alone since the root, or None once its NOOP chain branches."""
        chain = self._chains[i]
        while len(chain) <= t:
            last = chain[-1]
            if last is None:
                return None
            out = self.tables.outcome(last, Tick.NOOP, 1)
            chain.append(out.branches[0][2] if len(out.branches) == 1 else None)
        return chain[t]

    def remaining(self, t: int) -> int | float:
        return self.target - t

    def gain_bound(self, t: int, robot, explicit: dict[int, TableBelief]) -> float:
        """An upper bound on the gain of any plan from this node (module docstring, (b))."""
        tau = self.remaining(t)
        if tau <= 0:
            return 0.0
        beliefs = [explicit[i] if i in explicit else self.chain(i, t) for i in range(self.cfg.n_tables)]
        if tau <= self._relax_cap:
            gains = (self.tables.relaxed_value(b, robot == self.cfg.table_positions[i], tau, self._options[i])
                     - self.tables.noop_value(b, tau) for i, b in enumerate(beliefs))
            return sum(heapq.nlargest(int(min(tau, len(beliefs))), gains))
        # long tails: one table is acted on per tick, so the touched tables earn at most
        # max_tick_reward per tick in all; untouched ones earn their W (<= 0 under NOOP).
        g = self.g
        span = (1 - g ** tau) / (1 - g) if g < 1 else tau
        lost = (max(0.0, -self.tables.noop_value(b, tau)) for b in beliefs)
        count = len(beliefs) if tau == math.inf else int(min(tau, len(beliefs)))
        return self.tables.max_tick_reward * span + sum(heapq.nlargest(count, lost))

    # -- the search -------------------------------------------------------------------------
    def root_q(self, tol_prune: bool = True) -> tuple[dict[int, float], float]:
        """Q-values (gains) of the root actions that could be best; and sum_i W_i."""
        base = sum(self.tables.noop_value(tb, self.target) for tb in self.root.tables)
        q = self._expand(0, self.root.robot, {}, root=True)
        return q, base

    def gain(self, t: int, robot, explicit: dict[int, TableBelief]) -> float:
        if self.remaining(t) <= 0:
            return 0.0
        if t >= self.depth:
            return 0.0 if self.leaf == "noop" else self.gain_bound(t, robot, explicit)
        key = (t, robot, tuple(sorted(explicit.items())))
        found = self._memo.get(key)
        if found is None:
            q = self._expand(t, robot, explicit, root=False)
            found = self._memo[key] = max(q.values())
        return found

    def _expand(self, t: int, robot, explicit: dict[int, TableBelief], root: bool) -> dict[int, float]:
        self.nodes += 1
        if self.nodes % 128 == 0 and time.perf_counter() > self.deadline:
            raise PlannerTimeout
        beliefs = BeliefState(robot, tuple(explicit[i] if i in explicit else self.chain(i, t)
                                           for i in range(self.cfg.n_tables)))
        candidates = []
        for a in self._legal(beliefs):
            move = self._move(t, robot, explicit, beliefs, a)
            if move is not None:
                candidates.append(move)
        candidates.sort(key=lambda m: (-m[0], m[1]))
        q: dict[int, float] = {}
        best = -math.inf
        for optimistic, a, delta, d, children in candidates:
            if optimistic < best - (tie_tolerance(best) if root else 0.0) or (not root and optimistic <= best):
                break
            future = sum(p * self.gain(t + d, r, ex) for p, r, ex in children)
            q[a] = delta + self.g ** d * future
            best = max(best, q[a])
        return q

    def _legal(self, beliefs: BeliefState) -> list[int]:
        return self.tables.model.legal_actions(beliefs)

    def _move(self, t, robot, explicit, beliefs, a):
        """(optimistic gain, action, delta, ticks, children) for action a, or None if it does not fit."""
        cfg, tau = self.cfg, self.remaining(t)
        kind, j = decode_action(cfg, a)
        d = goto_duration(cfg, robot, cfg.table_positions[j]) if kind == Kind.GOTO else 1
        if d > tau:
            return None
        outcomes, delta = [], 0.0
        for i, tb in enumerate(beliefs.tables):
            if i == j:
                bonus = -manhattan(robot, cfg.table_positions[j]) / 3.0 if kind == Kind.GOTO else 0.0
                out = self.tables.outcome(tb, tick_of(kind), d, bonus, ask=kind == Kind.ASK)
                after = sum(p * self.tables.noop_value(b, tau - d) for p, _, b in out.branches)
                delta = (self.tables.discounted(out.rewards) + self.g ** d * after
                         - self.tables.noop_value(tb, tau))
                outcomes.append((i, out.branches))
            elif i in explicit or self.chain(i, t + d) is None:
                outcomes.append((i, self.tables.outcome(tb, Tick.NOOP, d).branches))
        new_robot = cfg.table_positions[j] if kind == Kind.GOTO else robot
        children = []
        for combo in itertools.product(*(branches for _, branches in outcomes)):
            p, child = 1.0, dict(explicit)
            for (i, _), (q, _, b) in zip(outcomes, combo):
                p *= q
                child[i] = b
            children.append((p, new_robot, child))
        optimistic = delta + self.g ** d * sum(p * self._bound_or_zero(t + d, r, ex) for p, r, ex in children)
        return optimistic, a, delta, d, children

    def _bound_or_zero(self, t, robot, explicit) -> float:
        if t >= self.depth and self.leaf == "noop":
            return 0.0
        return self.gain_bound(t, robot, explicit)


class MTPPlanner(Planner):
    """Optimal over ``horizon`` ticks (the same value and tie-break as ``exhaustive``), fast.

    ``relax_cap``: remaining horizons up to this use the per-table relaxed bound (tight, costs a
    small single-table search); longer ones the reward bound.
    """

    name = "mtp"
    default_horizon = 4

    def __init__(self, config, horizon: int | None = None, discount: float = 0.95,
                 time_budget: float | None = None, relax_cap: int = 6, seed: int | None = None) -> None:
        self.relax_cap = relax_cap
        super().__init__(config, horizon, discount, time_budget, seed)

    def plan(self, belief: BeliefState, horizon: int | None = None) -> PlanResult:
        h = self.horizon if horizon is None else horizon
        start = time.perf_counter()
        search = GainSearch(self, belief, target=h, depth=h, deadline=self._deadline())
        try:
            gains, base = search.root_q()
        except PlannerTimeout:
            return PlanResult(0, math.nan, {}, search.nodes, time.perf_counter() - start, timed_out=True)
        q = {a: base + v for a, v in gains.items()}
        action = best_action(q)
        return PlanResult(action, q[action], q, search.nodes, time.perf_counter() - start,
                          lower=q[action], upper=q[action], depth=h)
