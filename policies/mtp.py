"""MTP, the multi-task planner: the optimal value of M7, fast, by the independence of the tables.

The joint value splits as ``V_h(b) = sum_i W_i(b_i, h) + G(b, h)``: every table's value left
alone under NOOP (``W``, one number per table, the same for every plan) plus the *gain* of the
best plan over leaving everyone alone. An action on table j changes only j's term, by
``delta_j``; every other table's reward and future are already in its ``W``. So the search
(a) tracks explicitly only the tables a plan has touched: the others are their NOOP chains,
shared by every node at the same tick; (b) bounds a node's gain with single-table values
``U_i(m)`` (table i with a dedicated robot that spends at most m ticks on it and may come from
any origin): the plan's ``tau`` ticks split among the tables, a small knapsack; and prunes the
actions whose bound cannot beat the best found. Bounds are lazy (a cheap one first, the knapsack
only for the actions it cannot prune), and each searched successor gets the floor it must beat
to matter, below which it stops with a bound. ASK readings and arrivals branch as in the exact
recursion, so different branches may attend different tables. docs/planners.md has the argument
in full.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time

from restaurant_marl import BeliefState, Kind, TableBelief, Tick, decode_action
from restaurant_marl.codes import tick_of
from restaurant_marl.robot import goto_duration, manhattan

from .base import Planner, PlannerTimeout, PlanResult, best_action, tie_tolerance
from .search import TableSearch

__all__ = ["MTPPlanner", "GainSearch"]


class GainSearch:
    """One decision's search from ``root``: gains over NOOP with bounds (see module docstring).

    ``target`` is the horizon the values count (W over the remaining target ticks); ``depth``
    is how far the search branches. At the depth limit a node's gain is 0 (``leaf="noop"``: the
    plan then leaves everyone alone, a lower bound) or its upper bound (``leaf="bound"``).
    A node is ``(t, robot cell, explicit)``: ``explicit`` maps the tables a plan has touched (or
    whose NOOP chain branched, with arrivals) to their beliefs; every other table is its NOOP
    chain at tick ``t``.
    """

    def __init__(self, planner: "MTPPlanner", root: BeliefState, target: int | float, depth: int,
                 leaf: str = "noop", deadline: float = math.inf, tables: TableSearch | None = None) -> None:
        self.cfg = cfg = planner.config
        self.g = planner.discount
        self.tables = tables if tables is not None else TableSearch(planner.model, planner.discount)
        self.root, self.target, self.depth, self.leaf = root, target, depth, leaf
        self.deadline = deadline
        self.nodes = 0
        self.n = cfg.n_tables
        self._memo: dict = {}
        self._chains: list[list[TableBelief | None]] = [[tb] for tb in root.tables]
        layout = planner.layout
        self._may_branch = cfg.arrival_prob > 0  # only arrivals make a NOOP chain branch
        self._options = layout.options(root.robot, tuple(self._may_branch or not tb.empty for tb in root.tables))
        self._relax_cap = planner.relax_cap
        self._ask = cfg.enable_ask
        self._cell_table = layout.cell_table
        self._n_kinds = cfg.n_kinds
        self._implicit_gains: dict[tuple, tuple] = {}
        self._anywhere_cache: dict[int, tuple] = {}
        self._gain_cache: dict[tuple, tuple[float, ...]] = {}
        self._decoded = layout.decoded
        self._trip = layout.trip

    # -- per-table pieces -----------------------------------------------------------------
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

    def belief(self, i: int, t: int, explicit: dict[int, TableBelief]) -> TableBelief:
        found = explicit.get(i)
        return found if found is not None else self.chain(i, t)

    def remaining(self, t: int) -> int | float:
        return self.target - t

    def _gains(self, b: TableBelief, robot, tau: int, i: int) -> tuple[float, ...]:
        """``f[m]``: what spending at most m robot ticks on table i can add over leaving it
        alone, ``U_i(m) - W_i``, for m = 0 .. tau (nondecreasing; ``f[0] = 0``)."""
        here = robot == self.cfg.table_positions[i]
        return self._gain_vector(i, b, here, 0 if here else self._trip(robot, i)[0], tau)

    def _gain_vector(self, i: int, b: TableBelief, here: bool, wait: int, tau: int) -> tuple[float, ...]:
        key = (i, b, here, wait, tau)
        found = self._gain_cache.get(key)
        if found is None:
            w = self.tables.noop_value(b, tau)
            found = self._gain_cache[key] = tuple(
                max(0.0, u - w) for u in self.tables.relaxed_values(b, here, tau, self._options[i], wait))
        return found

    def _implicit(self, t: int, robot) -> tuple[list[tuple[tuple[float, ...], int]], list[tuple[float, ...]]]:
        """Gain vectors of every table left alone until tick t, robot at ``robot``, best ``f(tau)``
        first; and their suffix maxima (``rest[k][m]``: the largest ``f[m]`` from entry k on)."""
        key = (t, robot)
        found = self._implicit_gains.get(key)
        if found is None:
            tau = int(self.remaining(t))
            entries = sorted(((self._gains(b, robot, tau, i), i) for i in range(self.n)
                              if (b := self.chain(i, t)) is not None), key=lambda e: -e[0][-1])
            rest = [(0.0,) * (tau + 1)] * (len(entries) + 1)
            for k in range(len(entries) - 1, -1, -1):
                rest[k] = tuple(map(max, rest[k + 1], entries[k][0]))
            found = self._implicit_gains[key] = (entries, rest)
        return found

    def gain_bound(self, t: int, robot, explicit: dict[int, TableBelief]) -> float:
        """An upper bound on the gain of any plan from this node (docs/planners.md, step 3).

        With ``f_i[m]`` what spending at most m robot ticks on table i can add (``_gains``):
        without ASK and arrivals a plan is a fixed sequence that spends its ``tau`` ticks on the
        tables, so the gain is at most the best split of the ticks (a knapsack; the tables past
        the ``tau`` best by ``f[tau]`` enter as copies of one item, their largest ``f[m]`` for
        every m). With ASK a branch may spend its ticks elsewhere, but each path touches at most
        ``tau`` tables: the ``tau`` largest ``f[tau]``. With arrivals, the sum of every ``f[tau]``.
        Past ``relax_cap`` ticks, the reward bound of ``_long_bound``.
        """
        return self._bound(t, robot, explicit, self._split)

    def _bound(self, t: int, robot, explicit: dict[int, TableBelief], split) -> float:
        """What both knapsack bounds share: 0 with no ticks left, ``_long_bound`` past
        ``relax_cap``, else ``split(t, robot, explicit, tau, items)`` with the touched tables' gain
        vectors as items."""
        tau = self.remaining(t)
        if tau <= 0:
            return 0.0
        if tau > self._relax_cap:
            return self._long_bound(t, explicit, tau)
        tau = int(tau)
        return split(t, robot, explicit, tau, [self._gains(b, robot, tau, i) for i, b in explicit.items()])

    def _split(self, t: int, robot, explicit: dict[int, TableBelief], tau: int, items: list) -> float:
        """``gain_bound``'s split of the ticks, the untouched tables from the robot's cell."""
        entries, rest = self._implicit(t, robot)
        if self._may_branch:  # arrivals: every table may gain
            return sum(f[-1] for f in items) + sum(f[-1] for f, i in entries if i not in explicit)
        spare = rest[-1]
        for k, (f, i) in enumerate(entries):
            if i in explicit:
                continue
            if len(items) - len(explicit) == tau:
                spare = rest[k]  # every table from here on gains at most spare[m] from m ticks
                break
            items.append(f)
        if self._ask:
            return sum(sorted((f[-1] for f in items), reverse=True)[:tau])
        best = [0.0] * (tau + 1)  # best[c]: the most gain from the items with c ticks
        for f in items:
            best = _add_item(best, f)
        if spare[-1] > 0.0:  # any number of the remaining tables, each at most spare
            for c in range(1, tau + 1):
                best[c] = max(best[c], max(best[c - m] + spare[m] for m in range(1, c + 1)))
        return best[tau]

    def quick_bound(self, t: int, robot, explicit: dict[int, TableBelief]) -> float:
        """A looser bound than ``gain_bound`` at a fraction of its cost: the untouched tables away
        from the robot count as if the robot could set off from any cell at any time (``wait =
        0``, which only widens every first-arrival restriction), so their part is one summary
        per tick shared by every node (``_anywhere``). The second of ``_expand``'s three bounds:
        ``gain_bound`` is computed only for the actions it cannot prune."""
        return self._bound(t, robot, explicit, self._quick_split)

    def _quick_split(self, t: int, robot, explicit: dict[int, TableBelief], tau: int, items: list) -> float:
        """``quick_bound``'s split of the ticks, the untouched tables from anywhere."""
        i = self._cell_table.get(robot)
        if i is not None and i not in explicit and (b := self.chain(i, t)) is not None:
            items.append(self._gain_vector(i, b, True, 0, tau))  # the robot's own table: local actions too
        knapsack, largest, total = self._anywhere(t, tau)
        if self._may_branch:
            return total + sum(f[-1] for f in items)
        if self._ask:
            return sum(sorted(largest + [f[-1] for f in items], reverse=True)[:tau])
        for f in items:
            knapsack = _add_item(knapsack, f)
        return knapsack[tau]

    def _anywhere(self, t: int, tau: int) -> tuple[list[float], list[float], float]:
        """Over every table left alone until tick t, robot anywhere (``wait = 0``, not at the
        table): the knapsack of their gain vectors, their ``tau`` largest ``f[tau]``, and the sum
        of all ``f[tau]``. Extra items only raise each of the three, so a node's touched tables
        may stay in."""
        found = self._anywhere_cache.get(t)
        if found is None:
            vectors = [self._gain_vector(i, b, False, 0, tau) for i in range(self.n)
                       if (b := self.chain(i, t)) is not None]
            knapsack = [0.0] * (tau + 1)
            if not (self._ask or self._may_branch):
                for f in vectors:
                    knapsack = _add_item(knapsack, f)
            last = sorted((f[-1] for f in vectors), reverse=True)
            found = self._anywhere_cache[t] = (knapsack, last[:tau], sum(last))
        return found

    def _long_bound(self, t: int, explicit: dict[int, TableBelief], tau) -> float:
        """Touched tables earn at most ``max_tick_reward`` per tick in all (one table is acted on
        per tick, the others earn NOOP rewards <= 0); untouched ones earn their ``W``, so the gain
        is at most that reward bound plus the ``tau`` largest ``-W_i`` (every ``-W_i`` with
        arrivals, whose paths may depend on a table's own arrivals)."""
        beliefs = [self.belief(i, t, explicit) for i in range(self.n)]
        k = self.n if (tau == math.inf or self._may_branch) else int(min(tau, self.n))
        lost = sorted((max(0.0, -self.tables.noop_value(b, tau)) for b in beliefs), reverse=True)[:k]
        g = self.g
        return self.tables.max_tick_reward * ((1 - g ** tau) / (1 - g) if g < 1 else tau) + sum(lost)

    # -- the search -------------------------------------------------------------------------
    def root_q(self) -> tuple[dict[int, float], float]:
        """Gains of the root actions that could be best (the rest are pruned); and sum_i W_i."""
        base = sum(self.tables.noop_value(tb, self.target) for tb in self.root.tables)
        return self._expand(0, self.root.robot, {}, root=True)[0], base

    def root_all(self) -> dict[int, float]:
        """Upper bounds on the gain of every root action: the explored ones exactly as searched,
        the others by their optimistic bound (both are valid upper bounds with ``leaf="bound"``)."""
        exact, bounds, _ = self._expand(0, self.root.robot, {}, root=True, keep_bounds=True)
        return {**bounds, **exact}

    def gain(self, t: int, robot, explicit: dict[int, TableBelief]) -> float:
        """The node's gain (exact)."""
        return self._gain_above(t, robot, explicit, -math.inf)[0]

    def _gain_above(self, t: int, robot, explicit: dict[int, TableBelief], floor: float) -> tuple[float, bool]:
        """``(gain, True)`` if the node's gain is above ``floor``; else ``(u, False)`` with an upper
        bound ``u <= floor``: a parent that only needs to beat ``floor`` stops there."""
        if self.remaining(t) <= 0:
            return 0.0, True
        if t >= self.depth:
            return (0.0 if self.leaf == "noop" else self.gain_bound(t, robot, explicit)), True
        key = (t, robot, tuple(sorted(explicit.items())))
        found = self._memo.get(key)
        if found is None or not (found[1] or found[0] <= floor):
            exact, _, upper = self._expand(t, robot, explicit, root=False, floor=floor)
            best = max(exact.values(), default=-math.inf)
            found = self._memo[key] = (best, True) if best >= upper else (upper, False)
        return found

    def _expand(self, t: int, robot, explicit: dict[int, TableBelief], root: bool, floor: float = -math.inf,
                keep_bounds: bool = False) -> tuple[dict[int, float], dict[int, float], float]:
        """The node's exact Q-gains for the actions that could be best or beat ``floor``, upper
        bounds for the others that were looked at, and the largest of those bounds.

        Best bound first, bounds from cheap to tight: every action enters with its first bound
        (``_first_bounds``, no outcome needed); the best one left gets its outcome and
        ``quick_bound``, then ``gain_bound``, each time put back; it is searched only when its
        refined bound is the best left and beats the cut (the best exact value, or ``floor`` if
        higher), its successors with the floors they must beat to matter (``_successors``).
        With ``keep_bounds`` every action is reported, the unsearched ones by their refined
        bound."""
        self.nodes += 1
        if time.perf_counter() > self.deadline:
            raise PlannerTimeout
        first = self._first_bounds(t, robot, explicit)
        heap = [(-bound, a, None) for a in self._legal(t, robot, explicit) if (bound := first(a)) is not None]
        heapq.heapify(heap)
        exact: dict[int, float] = {}
        bounds: dict[int, float] = {}
        best = -math.inf
        while heap:
            optimistic = -heap[0][0]
            cut = max(best - 2 * tie_tolerance(best), floor) if root else max(best, floor)
            if optimistic < cut if root else optimistic <= cut:
                break
            _, a, move = heapq.heappop(heap)
            if move is None:  # only the first bound so far: the quick bound needs the outcome
                move = self._move(t, robot, explicit, a)
                move = (min(move[0], optimistic), *move[1:])
                heapq.heappush(heap, (-move[0], a, move))
                continue
            bound, child_bounds, delta, d, children = move
            if child_bounds is None:
                bound, child_bounds = self._refine(t, delta, d, children, bound)
                heapq.heappush(heap, (-bound, a, (bound, child_bounds, delta, d, children)))
                continue
            value, known = self._successors(t + d, children, child_bounds, (cut - delta) / self.g ** d)
            q = delta + self.g ** d * value
            if known:
                exact[a] = q
                best = max(best, q)
            else:  # q <= cut but for the rounding of the floor, which must not unsettle this node
                bounds[a] = q if root else min(q, cut)
        upper = max([-heap[0][0]] if heap else [], default=-math.inf)
        if keep_bounds:
            for neg, a, move in heap:
                bound, child_bounds, delta, d, children = move or self._move(t, robot, explicit, a)
                bound = min(bound, -neg)
                bounds[a] = bound if child_bounds is not None else self._refine(t, delta, d, children, bound)[0]
        return exact, bounds, max([upper, *bounds.values()])

    def _first_bounds(self, t: int, robot, explicit: dict[int, TableBelief]):
        """The bound each action enters the queue with, before its outcome is computed (None:
        it does not fit). Without ASK and arrivals, for an action of d ticks on table j: j
        gains at most ``f_j[m]`` from this node with m >= d ticks, a touched table at most its
        ``f[m]`` from this node, an untouched one at most ``gamma**d`` times its gain from
        tick t + d with the robot anywhere; the best split of the ticks, with one knapsack of
        the others per d shared by every action (a table may appear twice: only looser)."""
        tau = self.remaining(t)
        simple = not (self._ask or self._may_branch) and tau <= self._relax_cap
        tau = int(tau) if simple else tau
        touched = [self._gains(b, robot, tau, i) for i, b in explicit.items()] if simple else []
        others: dict[int, list[float]] = {}

        def bound(a: int) -> float | None:
            kind, j = self._decoded[a]
            d = self._trip(robot, j)[0] if kind == Kind.GOTO else 1
            if d > tau:
                return None
            if not simple or j is None:
                return math.inf
            rest = others.get(d)
            if rest is None:
                scale = self.g ** d
                rest = [scale * v for v in self._anywhere(t + d, tau - d)[0]] if tau > d else [0.0]
                for f in touched:
                    rest = _add_item(rest, f[:tau - d + 1])
                others[d] = rest
            f = self._gains(self.belief(j, t, explicit), robot, tau, j)
            return max(f[m] + rest[tau - m] for m in range(d, tau + 1))
        return bound

    def _successors(self, t: int, children: list, child_bounds: list[float], need: float) -> tuple[float, bool]:
        """An action's expected gain over its successors if it is above ``need`` (exact, True);
        else an upper bound at most ``need`` (False). Each successor in turn gets the floor it
        must beat for the sum to beat ``need``, with the successors still to come at their
        bounds; the first that cannot stops the rest (docs/planners.md, step 4)."""
        done = 0.0
        for k, (p, robot, explicit) in enumerate(children):
            rest = sum(q * u for (q, _, _), u in zip(children[k + 1:], child_bounds[k + 1:]))
            value, known = self._gain_above(t, robot, explicit, (need - done - rest) / p)
            done += p * value
            if not known:
                return done + rest, False
        return done, True

    def _refine(self, t: int, delta: float, d: int, children: list, quick: float) -> tuple[float, list[float]]:
        """An action's optimistic Q-gain by ``gain_bound``, the tighter and costlier bound (or
        its quick bound if lower), and each successor's ``gain_bound``."""
        child_bounds = [self.gain_bound(t + d, r, ex) for _, r, ex in children]
        refined = delta + self.g ** d * sum(p * u for (p, _, _), u in zip(children, child_bounds))
        return min(quick, refined), child_bounds

    def _legal(self, t: int, robot, explicit: dict[int, TableBelief]) -> list[int]:
        """The legal actions (M5) without building the joint belief."""
        k, actions = self._n_kinds, [0]
        legal_kinds, here_table = self.tables.table_model.legal_kinds, self._cell_table.get(robot)
        for i in range(self.n):
            legal = legal_kinds(self.belief(i, t, explicit).obs, i == here_table)
            actions.extend(1 + i * k + kind for kind in range(k) if legal[kind])
        return actions

    def _move(self, t, robot, explicit, a):
        """(optimistic gain, the successors' refined bounds or None while only the quick bound is
        known, delta, ticks, children) for an action a that fits in the remaining ticks."""
        cfg, tau = self.cfg, self.remaining(t)
        kind, j = self._decoded[a]
        d, bonus = self._trip(robot, j) if kind == Kind.GOTO else (1, 0.0)
        outcomes, delta = [], 0.0
        if j is not None:
            tb = self.belief(j, t, explicit)
            out = self.tables.outcome(tb, tick_of(kind), d, bonus, ask=kind == Kind.ASK)
            after = sum(p * self.tables.noop_value(b, tau - d) for p, _, b in out.branches)
            delta = self.tables.discounted(out.rewards) + self.g ** d * after - self.tables.noop_value(tb, tau)
            outcomes.append((j, out.branches))
        others = (i for i in range(self.n) if i in explicit or self.chain(i, t + d) is None) \
            if self._may_branch else explicit
        for i in others:
            if i != j:
                outcomes.append((i, self.tables.outcome(self.belief(i, t, explicit), Tick.NOOP, d).branches))
        new_robot = cfg.table_positions[j] if kind == Kind.GOTO else robot
        children = []
        for combo in itertools.product(*(branches for _, branches in outcomes)):
            p, child = 1.0, dict(explicit)
            for (i, _), (q, _, b) in zip(outcomes, combo):
                p *= q
                child[i] = b
            children.append((p, new_robot, child))
        if t + d >= self.depth and self.leaf == "noop":
            return delta, [0.0] * len(children), delta, d, children
        quick = delta + self.g ** d * sum(p * self.quick_bound(t + d, r, ex) for p, r, ex in children)
        return quick, None, delta, d, children


class Layout:
    """The restaurant's geometry and action table, for every decision of a planner: decoded
    actions, the table at each cell, GOTO trips (M6, M11) and the relaxed bound's return trips."""

    def __init__(self, cfg) -> None:
        self.cfg = cfg
        self.decoded = tuple(decode_action(cfg, a) for a in range(cfg.n_actions))
        self.cell_table = {cell: i for i, cell in enumerate(cfg.table_positions)}
        self._trips: dict[tuple, tuple[int, float]] = {}
        self._options: dict[tuple, tuple] = {}

    def trip(self, robot, j: int) -> tuple[int, float]:
        """GOTO(j)'s ticks and first-tick reward from ``robot``."""
        key = (robot, j)
        found = self._trips.get(key)
        if found is None:
            cell = self.cfg.table_positions[j]
            found = self._trips[key] = (goto_duration(self.cfg, robot, cell), -manhattan(robot, cell) / 3.0)
        return found

    def options(self, robot, occupied: tuple[bool, ...]) -> tuple:
        """Per table i: (duration, distance) of the cheapest trip to i per duration, from any cell
        the robot can stand on during a decision (its cell, and the cells of the other tables
        that are ``occupied``: seated, or may be seated by an arrival)."""
        key = (robot, occupied)
        found = self._options.get(key)
        if found is None:
            found = self._options[key] = tuple(self._options_to(i, robot, occupied) for i in range(len(occupied)))
        return found

    def _options_to(self, i: int, robot, occupied: tuple[bool, ...]) -> tuple:
        cells = self.cfg.table_positions
        origins = {robot} | {cells[j] for j, seated in enumerate(occupied) if j != i and seated}
        origins.discard(cells[i])
        best: dict[int, int] = {}
        for o in origins:
            d, dist = goto_duration(self.cfg, o, cells[i]), manhattan(o, cells[i])
            best[d] = min(dist, best.get(d, dist))
        return tuple(sorted(best.items()))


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
        self.relax_cap = relax_cap
        super().__init__(config, horizon, discount, time_budget, seed)
        self.layout = Layout(config)
        self.tables = TableSearch(self.model, self.discount)  # kept across decisions: exact keys

    def plan(self, belief: BeliefState, horizon: int | None = None) -> PlanResult:
        h = self.horizon if horizon is None else horizon
        start = time.perf_counter()
        self.tables.trim()
        search = GainSearch(self, belief, target=h, depth=h, deadline=self._deadline(), tables=self.tables)
        try:
            gains, base = search.root_q()
        except PlannerTimeout:
            return PlanResult(0, math.nan, {}, search.nodes, time.perf_counter() - start, timed_out=True)
        q = {a: base + v for a, v in gains.items()}
        action = best_action(q)
        return PlanResult(action, q[action], q, search.nodes, time.perf_counter() - start,
                          lower=q[action], upper=q[action], depth=h)


def _add_item(best: list[float], f: tuple[float, ...]) -> list[float]:
    """Knapsack over robot ticks: ``best[c]`` after adding an item worth ``f[m]`` for m ticks."""
    if f[-1] <= 0.0:
        return best
    return [max(best[c - m] + f[m] for m in range(c + 1)) for c in range(len(best))]

