"""MTP, the multi-task planner: the optimal value of M7, fast, by the independence of the tables.

The joint value splits as ``V_h(b) = sum_i W_i(b_i, h) + G(b, h)``: every table's value left
alone under NOOP (``W``, one number per table, the same for every plan) plus the *gain* of the
best plan over leaving everyone alone. An action on table j changes only j's term, by
``delta_j``; every other table's reward and future are already in its ``W``. So the search
(a) tracks explicitly only the tables a plan has touched: the others are their NOOP chains,
shared by every node at the same tick; (b) bounds a node's gain with single-table values
(:mod:`policies.bounds`) and prunes the actions whose bound cannot beat the best found. Bounds
are lazy (a cheap one first, tighter ones only for the actions it cannot prune), and each
searched successor gets the floor it must beat to matter, below which it stops with a bound.
ASK readings and arrivals branch as in the exact recursion, so different branches may attend
different tables. docs/planners.md has the argument in full.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from typing import NamedTuple

from restaurant_marl import BeliefState, Kind, Tick
from restaurant_marl.codes import tick_of
from restaurant_marl.validate import check_int

from .base import Planner, PlannerTimeout, PlanResult, best_action, tie_tolerance
from .bounds import GainBounds, Touched
from .layout import Layout
from .table_values import TableValues

__all__ = ["MTPPlanner", "GainSearch", "Child", "Move", "MAX_RELAX_CAP"]

Cell = tuple[int, int]
MAX_RELAX_CAP = 32  # the relaxed single-table search recurses once per tick


class Child(NamedTuple):
    """A successor node of an action: its probability, the robot's cell and the touched tables."""

    p: float
    robot: Cell
    touched: Touched


class Move(NamedTuple):
    """An action at a node, as far as the search has looked at it.

    ``bound`` is its optimistic Q-gain so far; ``child_bounds`` the successors' refined bounds,
    or None while only the quick bound is known; ``delta`` what the action changes in its own
    table's term; ``ticks`` its duration; ``children`` its successors.
    """

    bound: float
    child_bounds: list[float] | None
    delta: float
    ticks: int
    children: list[Child]


class GainSearch:
    """One decision's search from ``root``: gains over NOOP with bounds (see module docstring).

    ``target`` is the horizon the values count (W over the remaining target ticks); ``depth``
    is how far the search branches. At the depth limit a node's gain is 0 (``leaf="noop"``: the
    plan then leaves everyone alone, a lower bound) or its upper bound (``leaf="bound"``).
    ``root_exact`` holds the root actions whose exact gain is known so far, for a timeout.
    """

    def __init__(self, planner: "MTPPlanner", root: BeliefState, target: int | float, depth: int,
                 leaf: str = "noop", deadline: float = math.inf, tables: TableValues | None = None) -> None:
        self.config = planner.config
        self.discount = planner.discount
        self.tables = tables if tables is not None else TableValues(planner.model, planner.discount)
        self.layout = planner.layout
        self.bounds = GainBounds(self.config, self.tables, self.layout, root, target, planner.relax_cap)
        self.root, self.target, self.depth, self.leaf = root, target, depth, leaf
        self.deadline = deadline
        self.nodes = 0
        self.root_exact: dict[int, float] = {}
        self._memo: dict = {}

    # -- the search -------------------------------------------------------------------------
    def leave_alone(self) -> float:
        """``sum_i W_i``: the root's value if the robot leaves every table alone."""
        return self.tables.leave_alone(self.root, self.target)

    def root_q(self) -> dict[int, float]:
        """Gains of the root actions that could be best (the rest are pruned)."""
        return self._expand(0, self.root.robot, {}, root=True)[0]

    def root_all(self) -> dict[int, float]:
        """Upper bounds on the gain of every root action: the explored ones exactly as searched,
        the others by their optimistic bound (both are valid upper bounds with ``leaf="bound"``)."""
        exact, bounds, _ = self._expand(0, self.root.robot, {}, root=True, keep_bounds=True)
        return {**bounds, **exact}

    def gain(self, tick: int, robot: Cell, touched: Touched) -> float:
        """The node's gain (exact)."""
        return self.gain_above(tick, robot, touched, -math.inf)[0]

    def gain_above(self, tick: int, robot: Cell, touched: Touched, floor: float) -> tuple[float, bool]:
        """``(gain, True)`` if the node's gain is above ``floor``; else ``(u, False)`` with an upper
        bound ``u <= floor``: a parent that only needs to beat ``floor`` stops there."""
        if self.bounds.remaining(tick) <= 0:
            return 0.0, True
        if tick >= self.depth:
            return (0.0 if self.leaf == "noop" else self.bounds.gain_bound(tick, robot, touched)), True
        key = (tick, robot, tuple(sorted(touched.items())))
        found = self._memo.get(key)
        if found is None or not (found[1] or found[0] <= floor):
            exact, _, upper = self._expand(tick, robot, touched, root=False, floor=floor)
            best = max(exact.values(), default=-math.inf)
            found = self._memo[key] = (best, True) if best >= upper else (upper, False)
        return found

    def _expand(self, tick: int, robot: Cell, touched: Touched, root: bool, floor: float = -math.inf,
                keep_bounds: bool = False) -> tuple[dict[int, float], dict[int, float], float]:
        """The node's exact Q-gains for the actions that could be best or beat ``floor``, upper
        bounds for the others that were looked at, and the largest of those bounds.

        Best bound first, bounds from cheap to tight: every action enters with its first bound
        (no outcome needed); the best one left gets its ``move`` (outcome and quick bound), then
        its refined bound, each time put back; it is searched only when its refined bound is the
        best left and beats the cut (the best exact value, or ``floor`` if higher), its
        successors with the floors they must beat to matter (``_successors``). With
        ``keep_bounds`` every action is reported, the unsearched ones by their refined bound."""
        self.nodes += 1
        if time.perf_counter() > self.deadline:
            raise PlannerTimeout
        first = self.bounds.first_bounds(tick, robot, touched)
        heap: list[tuple[float, int, Move | None]] = [
            (-bound, a, None) for a in self._legal(tick, robot, touched) if (bound := first(a)) is not None]
        heapq.heapify(heap)
        exact: dict[int, float] = {}
        bounds: dict[int, float] = {}
        best = -math.inf
        while heap:
            optimistic = -heap[0][0]
            cut = max(best - 2 * tie_tolerance(best), floor) if root else max(best, floor)
            if optimistic < cut if root else optimistic <= cut:
                break
            _, action, move = heapq.heappop(heap)
            if move is None:  # only the first bound so far: the quick bound needs the outcome
                move = self.move(tick, robot, touched, action)
                move = Move(min(move.bound, optimistic), *move[1:])
                heapq.heappush(heap, (-move.bound, action, move))
                continue
            if move.child_bounds is None:
                move = self._refine(tick, move)
                heapq.heappush(heap, (-move.bound, action, move))
                continue
            scale = self.discount ** move.ticks
            if scale > 0.0:
                value, known = self._successors(tick + move.ticks, move, (cut - move.delta) / scale)
            else:  # the discount underflowed: nothing after this action counts
                value, known = 0.0, True
            q = move.delta + scale * value
            if known:
                exact[action] = q
                best = max(best, q)
                if root:
                    self.root_exact[action] = q
            else:  # q <= cut but for the rounding of the floor, which must not unsettle this node
                bounds[action] = q if root else min(q, cut)
        upper = -heap[0][0] if heap else -math.inf
        if keep_bounds:
            for negative, action, move in heap:
                move = move or self.move(tick, robot, touched, action)
                move = Move(min(move.bound, -negative), *move[1:])
                bounds[action] = (move if move.child_bounds is not None else self._refine(tick, move)).bound
        return exact, bounds, max([upper, *bounds.values()])

    def _successors(self, tick: int, move: Move, need: float) -> tuple[float, bool]:
        """An action's expected gain over its successors if it is above ``need`` (exact, True);
        else an upper bound at most ``need`` (False). Each successor in turn gets the floor it
        must beat for the sum to beat ``need``, with the successors still to come at their
        bounds; the first that cannot stops the rest (docs/planners.md, step 4)."""
        done = 0.0
        children, child_bounds = move.children, move.child_bounds
        for k, child in enumerate(children):
            rest = sum(later.p * u for later, u in zip(children[k + 1:], child_bounds[k + 1:]))
            value, known = self.gain_above(tick, child.robot, child.touched, (need - done - rest) / child.p)
            done += child.p * value
            if not known:
                return done + rest, False
        return done, True

    def _refine(self, tick: int, move: Move) -> Move:
        """The move with its optimistic Q-gain by ``gain_bound``, the tighter and costlier bound
        (or its quick bound if lower), and each successor's ``gain_bound``."""
        child_bounds = [self.bounds.gain_bound(tick + move.ticks, c.robot, c.touched) for c in move.children]
        refined = move.delta + self.discount ** move.ticks * sum(c.p * u for c, u in zip(move.children, child_bounds))
        return Move(min(move.bound, refined), child_bounds, move.delta, move.ticks, move.children)

    def _legal(self, tick: int, robot: Cell, touched: Touched) -> list[int]:
        """The legal actions (M5) without building the joint belief."""
        n_kinds, actions = self.config.n_kinds, [0]
        legal_kinds, here = self.tables.table_model.legal_kinds, self.layout.cell_table.get(robot)
        for i in range(self.config.n_tables):
            legal = legal_kinds(self.bounds.belief(i, tick, touched).obs, i == here)
            actions.extend(1 + i * n_kinds + kind for kind in range(n_kinds) if legal[kind])
        return actions

    def move(self, tick: int, robot: Cell, touched: Touched, action: int) -> Move:
        """An action that fits in the remaining ticks, with its outcome and quick bound (B2, M7)."""
        left = self.bounds.remaining(tick)
        kind, target = self.layout.decoded[action]
        ticks, bonus = self.layout.trip(robot, target) if kind == Kind.GOTO else (1, 0.0)
        outcomes, delta = [], 0.0
        if target is not None:
            tb = self.bounds.belief(target, tick, touched)
            out = self.tables.outcome(tb, tick_of(kind), ticks, bonus, ask=kind == Kind.ASK)
            after = sum(p * self.tables.noop_value(b, left - ticks) for p, _, b in out.branches)
            delta = (self.tables.discounted(out.rewards) + self.discount ** ticks * after
                     - self.tables.noop_value(tb, left))
            outcomes.append((target, out.branches))
        for i in self._branching(tick, ticks, touched):
            if i != target:
                branches = self.tables.outcome(self.bounds.belief(i, tick, touched), Tick.NOOP, ticks).branches
                outcomes.append((i, branches))
        new_robot = self.config.table_positions[target] if kind == Kind.GOTO else robot
        children = []
        for combo in itertools.product(*(branches for _, branches in outcomes)):
            p, child = 1.0, dict(touched)
            for (i, _), (q, _, b) in zip(outcomes, combo):
                p *= q
                child[i] = b
            if p > 0.0:  # an underflowing branch has no weight to carry
                children.append(Child(p, new_robot, child))
        if tick + ticks >= self.depth and self.leaf == "noop":
            return Move(delta, [0.0] * len(children), delta, ticks, children)
        scale = self.discount ** ticks
        quick = delta + scale * sum(c.p * self.bounds.quick_bound(tick + ticks, c.robot, c.touched) for c in children)
        return Move(quick, None, delta, ticks, children)

    def _branching(self, tick: int, ticks: int, touched: Touched):
        """The tables other than the target that a successor must track: the touched ones, and
        with arrivals those whose NOOP chain branches by ``tick + ticks``."""
        if not self.bounds.may_branch:
            return touched
        return (i for i in range(self.config.n_tables) if i in touched or self.bounds.chain(i, tick + ticks) is None)


class MTPPlanner(Planner):
    """Optimal over ``horizon`` ticks (the same value and tie-break as ``exhaustive``), fast.

    ``relax_cap``: remaining horizons up to this use the per-table relaxed bound (tight, costs a
    small single-table search); longer ones the reward bound.
    """

    name = "mtp"
    default_horizon = 8  # the best return among the horizons that plan in about 0.5 s at N = 3

    @classmethod
    def default_horizon_for(cls, config) -> int:
        """8 ticks up to N = 6: at N = 3 the best return of h = 4 .. 12, all within about 0.5 s;
        6 up to N = 20 (better than 8 at N = 12) and 4 beyond; with ASK, whose readings branch,
        5 up to N = 6 and 4 beyond (docs/planners.md)."""
        n = config.n_tables
        if config.enable_ask:
            return 5 if n <= 6 else 4
        return cls.default_horizon if n <= 6 else (6 if n <= 20 else 4)

    def __init__(self, config, horizon: int | None = None, discount: float = 0.95,
                 time_budget: float | None = None, relax_cap: int = 6, seed: int | None = None) -> None:
        self.relax_cap = check_int(self.name, "relax_cap", relax_cap, 0, MAX_RELAX_CAP)
        super().__init__(config, horizon, discount, time_budget, seed)
        self.layout = Layout(config)

    def _plan(self, belief: BeliefState, horizon: int, start: float) -> PlanResult:
        search = GainSearch(self, belief, target=horizon, depth=horizon, deadline=self._deadline(start),
                            tables=self.tables)
        try:
            base = search.leave_alone()
            gains = search.root_q()
        except PlannerTimeout:
            exact = {a: base + g for a, g in search.root_exact.items()}  # root_exact is empty until base is known
            return self._timed_out(belief, horizon, exact, search.nodes, start)
        q = {a: base + v for a, v in gains.items()}
        action = best_action(q)
        lower, upper = self._bracket(q[action], q[action], self.tables.magnitude(belief, horizon))
        return PlanResult(action, q[action], q, search.nodes, time.perf_counter() - start,
                          lower=lower, upper=upper, depth=horizon)
