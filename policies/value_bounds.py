"""Certified bounds on the best possible rest of an episode: ``value_bounds(config, belief)``.

``lower`` is the exact value, on the belief, of a real policy: the best of leaving every table
alone, first-come-first-served and (without ASK and arrivals, where the belief follows the
actions, B3) MTP at its default horizon replanning every decision (exact expectations, no
sampling). ``upper`` holds for every
policy: the Lagrangian bound of :mod:`policies.single_table` (each table with its satisfaction
revealed and a robot of its own that pays a price per tick), minimized over a family of price
profiles. docs/planners.md has both arguments.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from restaurant_marl import BeliefModel, BeliefState, RestaurantConfig
from restaurant_marl.config import check_config
from restaurant_marl.robot import goto_duration
from restaurant_marl.validate import check_int, check_real

from .baselines import FCFSPolicy
from .layout import Layout
from .mtp import MTPPlanner
from .rollout import rollout_value
from .single_table import HERE, TableMDP, TableStates
from .table_values import TableValues

__all__ = ["value_bounds", "Bounds", "LagrangianBound", "price_profiles"]

_FLAT = (0.0, 1.0, 3.0, 10.0)
_STEPS = ((10, 3.0), (20, 1.0), (20, 3.0), (20, 10.0), (40, 1.0), (40, 3.0))


class Bounds(NamedTuple):
    """``lower <= V* <= upper`` for the optimal discounted value over ``horizon`` ticks."""

    lower: float
    upper: float
    horizon: int

    @property
    def gap(self) -> float:
        return self.upper - self.lower


def price_profiles(ticks: int) -> np.ndarray:
    """The prices the bound is minimized over, one row per profile and a column per tick: flat
    prices, and prices on the first few ticks only (the robot is scarcest when every table needs it
    at once). Any profile of prices >= 0 gives a valid bound; these are a cheap, good family."""
    rows = [np.full(ticks, p) for p in _FLAT]
    for until, price in _STEPS:
        row = np.zeros(ticks)
        row[:until] = price
        rows.append(row)
    return np.array(rows)


class LagrangianBound:
    """The upper bound for one config and discount, its single-table values computed once per
    horizon and kept. Every table gets the cheapest return trip of any table per duration (only
    more optimistic), so one induction serves them all."""

    def __init__(self, config: RestaurantConfig, discount: float = 0.95) -> None:
        self.config = check_config("LagrangianBound", config)
        self.discount = check_real("LagrangianBound", "discount", discount, 0.0, 1.0, "a number in (0, 1]",
                                   low_open=True)
        self.states = TableStates(config)
        self.options = Layout(config).cheapest_trips()
        self._values: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def upper(self, belief: BeliefState, ticks: int) -> float:
        """``min`` over the price profiles of ``sum_i V_i + sum_t gamma**t price_t``."""
        if ticks <= 0:
            return 0.0
        self._cover(belief)
        prices, values = self._table_values(ticks)
        cfg, st = self.config, self.states
        total = (prices * self.discount ** np.arange(ticks)).sum(axis=1)
        for cell, tb in zip(cfg.table_positions, belief.tables):
            mode = HERE if belief.robot == cell else 1 + goto_duration(cfg, belief.robot, cell)
            total = total + values[:, mode, st.index[tb.obs], :] @ np.asarray(tb.sat)
        return float(total.min())

    def _table_values(self, ticks: int) -> tuple[np.ndarray, np.ndarray]:
        found = self._values.get(ticks)
        if found is None:
            prices = price_profiles(ticks)
            mdp = TableMDP(self.states, self.options, self.discount, can_leave=self.config.n_tables > 1)
            found = self._values[ticks] = (prices, mdp.values(prices, ticks).value)
        return found

    def _cover(self, belief: BeliefState) -> None:
        """Rebuild the states (and forget the values) if the belief holds an observed state that a
        new party cannot reach, as a hand-built belief may."""
        missing = [tb.obs for tb in belief.tables if tb.obs not in self.states.index]
        if missing:
            self.states = TableStates(self.config, roots=tuple(self.states.obs) + tuple(missing))
            self._values.clear()


def value_bounds(config: RestaurantConfig, belief: BeliefState, discount: float = 0.95,
                 horizon: int | None = None, bound: LagrangianBound | None = None) -> Bounds:
    """Certified ``(lower, upper)`` on the optimal discounted value of ``horizon`` ticks from
    ``belief`` (``None``: ``max_ticks``, the whole episode from its start; pass the ticks left for a
    belief in mid-episode). A real episode's last GOTO may run past ``max_ticks``; both bounds
    hold for its first ``horizon`` ticks too. Pass a ``LagrangianBound`` to reuse its values."""
    model = BeliefModel(config)
    belief = model.check_belief(belief)
    ticks = config.max_ticks if horizon is None else check_int("value_bounds", "horizon", horizon, 1)
    discount = check_real("value_bounds", "discount", discount, 0.0, 1.0, "a number in (0, 1]", low_open=True)
    if bound is None or bound.config != config or bound.discount != discount:
        bound = LagrangianBound(config, discount)
    return Bounds(_lower(config, model, belief, ticks, discount), bound.upper(belief, ticks), ticks)


def _lower(config: RestaurantConfig, model: BeliefModel, belief: BeliefState, ticks: int, discount: float) -> float:
    """The best exact value of the real policies that can be evaluated exactly here: with arrivals
    a rollout branches on every empty table, and with ASK on every reading MTP takes."""
    tables = TableValues(model, discount)
    values = [tables.leave_alone(belief, ticks)]
    if config.arrival_prob == 0.0:
        values.append(rollout_value(model, FCFSPolicy(config).act_belief, belief, ticks, discount, tables))
        if not config.enable_ask:
            mtp = MTPPlanner(config, discount=discount)
            values.append(rollout_value(model, mtp.act_belief, belief, ticks, discount, tables))
    return max(values)
