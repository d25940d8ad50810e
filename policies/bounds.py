"""Upper bounds on the gain of a plan over leaving every table alone (docs/planners.md, step 3).

A search node is ``(tick, robot cell, touched)``: ``touched`` maps the tables a plan has acted
on (or whose NOOP chain branched, with arrivals) to their beliefs; every other table is its NOOP
chain at that tick, shared by every node. Each table's gain vector ``gains[m] = U(m) - W``
(:class:`~policies.table_values.TableValues`) says what spending at most m robot ticks on it can
add; a plan's ``left`` ticks split among the tables, so the best split (a small knapsack) bounds
the gain. Three bounds, from cheap to tight, serve the search's lazy pruning: ``first_bounds``
(before an action's outcome is known), ``quick_bound`` and ``gain_bound``; ``reward_bound`` is
the cheap bound for long horizons.
"""

from __future__ import annotations

import math
from typing import Callable

from restaurant_marl import BeliefState, Kind, RestaurantConfig, TableBelief, Tick

from .layout import Layout
from .table_values import TableValues

__all__ = ["GainBounds", "add_item"]

Cell = tuple[int, int]
Touched = dict[int, TableBelief]
Gains = tuple[float, ...]


def add_item(best: list[float], gains: Gains) -> list[float]:
    """Knapsack over robot ticks: ``best[c]`` after adding an item worth ``gains[m]`` for m ticks."""
    if gains[-1] <= 0.0:
        return best
    return [max(best[c - m] + gains[m] for m in range(c + 1)) for c in range(len(best))]


class GainBounds:
    """One decision's bounds from ``root`` over ``target`` ticks, and the untouched tables' chains."""

    def __init__(self, config: RestaurantConfig, tables: TableValues, layout: Layout, root: BeliefState,
                 target: int | float, relax_cap: int) -> None:
        self.config, self.tables, self.layout = config, tables, layout
        self.discount = tables.discount
        self.target, self.relax_cap = target, relax_cap
        self.n = config.n_tables
        self.ask = config.enable_ask
        self.may_branch = config.arrival_prob > 0  # only arrivals make a NOOP chain branch
        self._chains: list[list[TableBelief | None]] = [[tb] for tb in root.tables]
        occupied = tuple(self.may_branch or not tb.empty for tb in root.tables)
        self._options = layout.options(root.robot, occupied)
        self._implicit_gains: dict[tuple, tuple] = {}
        self._anywhere_cache: dict[int, tuple] = {}
        self._gain_cache: dict[tuple, Gains] = {}

    # -- the tables left alone ------------------------------------------------------------
    def chain(self, i: int, tick: int) -> TableBelief | None:
        """Table i at ``tick`` if left alone since the root, or None once its NOOP chain branches."""
        chain = self._chains[i]
        while len(chain) <= tick:
            last = chain[-1]
            if last is None:
                return None
            out = self.tables.outcome(last, Tick.NOOP, 1)
            chain.append(out.branches[0][2] if len(out.branches) == 1 else None)
        return chain[tick]

    def belief(self, i: int, tick: int, touched: Touched) -> TableBelief:
        found = touched.get(i)
        return found if found is not None else self.chain(i, tick)

    def remaining(self, tick: int) -> int | float:
        return self.target - tick

    # -- gain vectors -----------------------------------------------------------------------
    def gains(self, b: TableBelief, robot: Cell, left: int, i: int) -> Gains:
        """``gains[m]``: what spending at most m robot ticks on table i can add over leaving it
        alone, ``U_i(m) - W_i``, for m = 0 .. left (nondecreasing; ``gains[0] = 0``)."""
        here = robot == self.config.table_positions[i]
        return self._gain_vector(i, b, here, 0 if here else self.layout.trip(robot, i)[0], left)

    def _gain_vector(self, i: int, b: TableBelief, here: bool, wait: int, left: int) -> Gains:
        key = (i, b, here, wait, left)
        found = self._gain_cache.get(key)
        if found is None:
            alone = self.tables.noop_value(b, left)
            found = self._gain_cache[key] = tuple(
                max(0.0, u - alone) for u in self.tables.relaxed_values(b, here, left, self._options[i], wait))
        return found

    def _implicit(self, tick: int, robot: Cell) -> tuple[list[tuple[Gains, int]], list[Gains]]:
        """Gain vectors of every table left alone until ``tick``, robot at ``robot``, largest
        ``gains[left]`` first; and their suffix maxima (``rest[k][m]``: the largest ``gains[m]``
        from entry k on)."""
        key = (tick, robot)
        found = self._implicit_gains.get(key)
        if found is None:
            left = int(self.remaining(tick))
            entries = sorted(((self.gains(b, robot, left, i), i) for i in range(self.n)
                              if (b := self.chain(i, tick)) is not None), key=lambda e: -e[0][-1])
            rest = [(0.0,) * (left + 1)] * (len(entries) + 1)
            for k in range(len(entries) - 1, -1, -1):
                rest[k] = tuple(map(max, rest[k + 1], entries[k][0]))
            found = self._implicit_gains[key] = (entries, rest)
        return found

    def _anywhere(self, tick: int, left: int) -> tuple[list[float], list[float], float]:
        """Over every table left alone until ``tick``, robot anywhere (``wait = 0``, not at the
        table): the knapsack of their gain vectors, their ``left`` largest ``gains[left]``, and
        the sum of all ``gains[left]``. Extra items only raise each of the three, so a node's
        touched tables may stay in."""
        found = self._anywhere_cache.get(tick)
        if found is None:
            vectors = [self._gain_vector(i, b, False, 0, left) for i in range(self.n)
                       if (b := self.chain(i, tick)) is not None]
            knapsack = [0.0] * (left + 1)
            if not (self.ask or self.may_branch):
                for gains in vectors:
                    knapsack = add_item(knapsack, gains)
            last = sorted((gains[-1] for gains in vectors), reverse=True)
            found = self._anywhere_cache[tick] = (knapsack, last[:left], sum(last))
        return found

    # -- the bounds -----------------------------------------------------------------------------
    def gain_bound(self, tick: int, robot: Cell, touched: Touched) -> float:
        """An upper bound on the gain of any plan from this node (docs/planners.md, step 3).

        Without ASK and arrivals a plan is a fixed sequence that spends its ``left`` ticks on the
        tables, so the gain is at most the best split of the ticks (a knapsack; the tables past
        the ``left`` best by ``gains[left]`` enter as copies of one item, their largest
        ``gains[m]`` for every m). With ASK a branch may spend its ticks elsewhere, but each path
        touches at most ``left`` tables: the ``left`` largest ``gains[left]``. With arrivals, the
        sum of every ``gains[left]``. Past ``relax_cap`` ticks, ``reward_bound``.
        """
        return self._bound(tick, robot, touched, self._split)

    def quick_bound(self, tick: int, robot: Cell, touched: Touched) -> float:
        """A looser bound than ``gain_bound`` at a fraction of its cost: the untouched tables away
        from the robot count as if the robot could set off from any cell at any time (``wait =
        0``, which only widens every first-arrival restriction), so their part is one summary
        per tick shared by every node (``_anywhere``)."""
        return self._bound(tick, robot, touched, self._quick_split)

    def _bound(self, tick: int, robot: Cell, touched: Touched, split: Callable) -> float:
        """What both knapsack bounds share: 0 with no ticks left, ``reward_bound`` past
        ``relax_cap``, else ``split(tick, robot, touched, left, items)`` with the touched tables'
        gain vectors as items."""
        left = self.remaining(tick)
        if left <= 0:
            return 0.0
        if left > self.relax_cap:
            return self.reward_bound(tick, touched, left)
        left = int(left)
        return split(tick, robot, touched, left, [self.gains(b, robot, left, i) for i, b in touched.items()])

    def _split(self, tick: int, robot: Cell, touched: Touched, left: int, items: list[Gains]) -> float:
        """``gain_bound``'s split of the ticks, the untouched tables from the robot's cell."""
        entries, rest = self._implicit(tick, robot)
        if self.may_branch:  # arrivals: every table may gain
            return sum(gains[-1] for gains in items) + sum(gains[-1] for gains, i in entries if i not in touched)
        spare = rest[-1]
        for k, (gains, i) in enumerate(entries):
            if i in touched:
                continue
            if len(items) - len(touched) == left:
                spare = rest[k]  # every table from here on gains at most spare[m] from m ticks
                break
            items.append(gains)
        if self.ask:
            return sum(sorted((gains[-1] for gains in items), reverse=True)[:left])
        best = [0.0] * (left + 1)  # best[c]: the most gain from the items with c ticks
        for gains in items:
            best = add_item(best, gains)
        if spare[-1] > 0.0:  # any number of the remaining tables, each at most spare
            for c in range(1, left + 1):
                best[c] = max(best[c], max(best[c - m] + spare[m] for m in range(1, c + 1)))
        return best[left]

    def _quick_split(self, tick: int, robot: Cell, touched: Touched, left: int, items: list[Gains]) -> float:
        """``quick_bound``'s split of the ticks, the untouched tables from anywhere."""
        i = self.layout.cell_table.get(robot)
        if i is not None and i not in touched and (b := self.chain(i, tick)) is not None:
            items.append(self._gain_vector(i, b, True, 0, left))  # the robot's own table: local actions too
        knapsack, largest, total = self._anywhere(tick, left)
        if self.may_branch:
            return total + sum(gains[-1] for gains in items)
        if self.ask:
            return sum(sorted(largest + [gains[-1] for gains in items], reverse=True)[:left])
        for gains in items:
            knapsack = add_item(knapsack, gains)
        return knapsack[left]

    def reward_bound(self, tick: int, touched: Touched, left: int | float) -> float:
        """Touched tables earn at most ``max_tick_reward`` per tick in all (one table is acted on
        per tick, the others earn NOOP rewards <= 0); untouched ones earn their ``W``, so the gain
        is at most that reward bound plus the ``left`` largest ``-W_i`` (every ``-W_i`` with
        arrivals, whose paths may depend on a table's own arrivals)."""
        beliefs = [self.belief(i, tick, touched) for i in range(self.n)]
        k = self.n if (left == math.inf or self.may_branch) else int(min(left, self.n))
        lost = sorted((max(0.0, -self.tables.noop_value(b, left)) for b in beliefs), reverse=True)[:k]
        g = self.discount
        return self.tables.max_tick_reward * ((1 - g ** left) / (1 - g) if g < 1 else left) + sum(lost)

    def first_bounds(self, tick: int, robot: Cell, touched: Touched) -> Callable[[int], float | None]:
        """The bound each action enters the search's queue with, before its outcome is computed
        (None: it does not fit). Without ASK and arrivals, for an action of d ticks on table j: j
        gains at most ``gains_j[m]`` from this node with m >= d ticks, a touched table at most
        its ``gains[m]`` from this node, an untouched one at most ``discount**d`` times its gain
        from ``tick + d`` with the robot anywhere; the best split of the ticks, with one knapsack
        of the others per d shared by every action (a table may appear twice: only looser)."""
        left = self.remaining(tick)
        simple = not (self.ask or self.may_branch) and left <= self.relax_cap
        left = int(left) if simple else left
        touched_gains = [self.gains(b, robot, left, i) for i, b in touched.items()] if simple else []
        others: dict[int, list[float]] = {}

        def bound(action: int) -> float | None:
            kind, target = self.layout.decoded[action]
            ticks = self.layout.trip(robot, target)[0] if kind == Kind.GOTO else 1
            if ticks > left:
                return None
            if not simple or target is None:
                return math.inf
            rest = others.get(ticks)
            if rest is None:
                scale = self.discount ** ticks
                rest = [scale * v for v in self._anywhere(tick + ticks, left - ticks)[0]] if left > ticks else [0.0]
                for gains in touched_gains:
                    rest = add_item(rest, gains[:left - ticks + 1])
                others[ticks] = rest
            gains = self.gains(self.belief(target, tick, touched), robot, left, target)
            return max(gains[m] + rest[left - m] for m in range(ticks, left + 1))
        return bound
