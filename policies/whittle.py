"""whittle: a Whittle-index policy for the restless bandit of tables sharing one robot.

The tables evolve whether the robot attends them or not, so this is a restless bandit, made
partially observable by the hidden satisfaction. A table's *index* is the price on the robot's
time at which attending it now is exactly as good as leaving it alone, in its single-table
relaxation (:mod:`policies.single_table`: satisfaction revealed after this move, a robot of its
own that pays the price for every tick it spends on the table). Attending means the best legal
local action when the robot is at the table, and the trip there (its real duration and travel
reward, M6 and M11: the correction for travel) when it is not; leaving alone means the table
left to itself for good (``passive="alone"``, the default) or NOOP for one tick (``"noop"``).
The first move is chosen on the belief, the continuation knows the sat, over ``horizon`` ticks.

The robot attends the table with the highest index, and there does the local action that is
best at the runner-up's index (what the robot's time is worth elsewhere); with every index at
or below 0 it waits (NOOP). Ties go to the lower table.

Indices are cached per (observed state, belief, robot's distance). Their Q-values come from one
induction per *chunk*: the states within ``horizon + reach`` ticks of a new observed state; its
values are exact for every state within ``reach`` ticks of it (the tables share one model, so a
chunk serves them all). A decision is then a dictionary lookup per table.
"""

from __future__ import annotations

import numpy as np

from restaurant_marl import NOOP, BeliefState, Kind, encode_action
from restaurant_marl.validate import check_choice, check_int, check_real

from .base import Policy
from .layout import Layout
from .single_table import TableMDP, TableStates

__all__ = ["WhittlePolicy", "TableIndex", "PRICES", "PASSIVE"]

PRICES = np.concatenate([[0.0], 0.25 * 2.0 ** np.arange(32)])  # 0 and 0.25 .. 2**29 per robot tick
_LOCAL_KINDS = (Kind.SERVE, Kind.FOOD_NOT_READY, Kind.BE_BACK)  # single_table's local ticks, in order
PASSIVE = ("alone", "noop")
_CACHE_LIMIT = 20_000  # observed states whose Q-values are kept (a few KB each)


class TableIndex:
    """The Whittle index of one table's belief, for one config, discount and index horizon."""

    def __init__(self, config, discount: float, horizon: int, reach: int, passive: str = "alone") -> None:
        self.config, self.horizon, self.reach, self.passive = config, horizon, reach, passive
        self.layout = Layout(config)
        self._returns = self.layout.cheapest_trips()
        cells = (config.robot_start,) + tuple(config.table_positions)
        self.trips = tuple(sorted({self.layout.trip(c, i) for c in cells for i in range(config.n_tables)
                                   if c != config.table_positions[i]}))
        self._trip_index = {t: k for k, t in enumerate(self.trips)}
        self._discount = discount
        self._can_leave = config.n_tables > 1
        self._rows: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}  # obs -> (Q[move, price, sat], legal)
        self._index: dict[tuple, float] = {}
        self.chunks = 0  # inductions run, for benchmarks

    def index(self, obs: tuple[int, ...], sat: tuple[float, ...], trip: tuple[int, float] | None) -> float:
        """The index of a table in ``obs`` with sat distribution ``sat``; ``trip`` is the robot's
        (duration, travel reward) to it, None when it is there."""
        if trip is not None and trip not in self._trip_index:
            self._add_trip(trip)
        key = (obs, sat, trip)
        found = self._index.get(key)
        if found is None:
            active, passive = self._moves(obs, sat, trip)
            found = self._index[key] = _crossing(active - passive)
            if len(self._index) > _CACHE_LIMIT:
                self._index.clear()
        return found

    def _add_trip(self, trip: tuple[int, float]) -> None:
        """A trip from a cell no table or door is on (a hand-built belief): the chunks are
        recomputed with it."""
        self.trips = tuple(sorted(self.trips + (trip,)))
        self._trip_index = {t: k for k, t in enumerate(self.trips)}
        self._rows.clear()

    def best_local(self, obs: tuple[int, ...], sat: tuple[float, ...], price: float) -> int:
        """The local kind whose Q-value on the belief is best at ``price`` (the grid point at or
        below it), among the legal ones; -1 when none is."""
        rows, legal = self._row(obs)
        if not legal[:3].any():
            return -1
        k = max(0, int(np.searchsorted(PRICES, price, side="right")) - 1)
        q = np.where(legal[:3], rows[:3, k] @ np.asarray(sat), -np.inf)
        return int(np.argmax(q))

    def _moves(self, obs, sat, trip) -> tuple[np.ndarray, np.ndarray]:
        """Attending's and leaving alone's Q-values on the belief, per price."""
        (rows, legal), b = self._row(obs), np.asarray(sat)
        alone = rows[-1] @ b
        if trip is None:
            active = (rows[:3][legal[:3]] @ b).max(axis=0) if legal[:3].any() else np.full(len(PRICES), -np.inf)
            return active, (alone if self.passive == "alone" else rows[3] @ b)
        k = self._trip_index[trip]
        go, wait = 4 + k, 4 + len(self.trips) + k
        active = rows[go] @ b if legal[go] else np.full(len(PRICES), -np.inf)
        return active, (alone if self.passive == "alone" else rows[wait] @ b)

    def _row(self, obs: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        found = self._rows.get(obs)
        if found is None:
            self._chunk(obs)
            found = self._rows[obs]
        return found

    def _chunk(self, root: tuple[int, ...]) -> None:
        """One induction from ``root``; keeps the rows of the states within ``reach`` of it."""
        if len(self._rows) > _CACHE_LIMIT:
            self._rows.clear()
        states = TableStates(self.config, roots=(root,), depth=self.horizon + self.reach)
        mdp = TableMDP(states, self._returns, self._discount, self._can_leave)
        q = mdp.action_values(PRICES, self.horizon, self.trips)
        near = np.flatnonzero(states.depth <= self.reach)
        alone = np.broadcast_to(q.alone, q.stay.shape)[None]
        moves = np.concatenate([q.local, q.stay[None], q.go, q.wait, alone])[:, :, near]  # (move, price, state, sat)
        legal = np.isfinite(moves[:, 0, :, 0]).T  # M5 does not depend on the price or the sat
        moves = np.ascontiguousarray(np.moveaxis(np.where(legal.T[:, None, :, None], moves, 0.0), 2, 0))
        for j, i in enumerate(near):
            self._rows[states.obs[i]] = (moves[j], legal[j])
        self.chunks += 1


def _crossing(diff: np.ndarray) -> float:
    """The price where attending stops paying (``diff``, attending minus leaving alone, crosses
    0), linear between grid points; ``diff[0]`` (<= 0) when it never pays, and past the grid's
    end by ``diff[-1]`` when it always does."""
    diff = np.nan_to_num(diff, nan=-np.inf)
    if not diff[0] > 0.0:
        return float(diff[0]) if np.isfinite(diff[0]) else -np.inf
    below = np.flatnonzero(diff <= 0.0)
    if len(below) == 0:
        return float(PRICES[-1] + diff[-1])
    k = below[0]
    lo, hi = PRICES[k - 1], PRICES[k]
    return float(lo + (hi - lo) * diff[k - 1] / (diff[k - 1] - diff[k]))


class WhittlePolicy(Policy):
    """Attend the table with the highest Whittle index (module docstring).

    ``horizon``: ticks of the single-table relaxation behind an index; ``reach``: how far from
    a chunk's root its values serve (a larger reach, fewer and larger inductions); ``passive``:
    what attending is compared with, the table left alone for good ("alone") or for one tick
    ("noop", the textbook index; in this model it delays every serve, docs/planners.md).
    """

    name = "whittle"

    def __init__(self, config, discount: float = 0.95, horizon: int = 8, reach: int = 20, passive: str = "alone",
                 seed: int | None = None) -> None:
        self.discount = check_real(self.name, "discount", discount, 0.0, 1.0, "a number in (0, 1]", low_open=True)
        self.horizon = check_int(self.name, "horizon", horizon, 1, 100, "an int in [1, 100] (ticks)")
        self.reach = check_int(self.name, "reach", reach, 0, 100, "an int in [0, 100] (ticks)")
        self.passive = check_choice(self.name, "passive", passive, PASSIVE)
        super().__init__(config, seed)
        self.indices = TableIndex(config, self.discount, self.horizon, self.reach, self.passive)
        self.layout = self.indices.layout

    def table_indices(self, belief: BeliefState) -> list[float]:
        """Every table's index at this belief (-inf for an empty table the robot is not at); the
        belief is checked as planners check theirs."""
        return self._indices(self.model.check_belief(belief))

    def _shaped(self, belief) -> bool:
        """The belief has this config's shape (tables, sat levels): what the lookups need."""
        n_sat = self.config.sat_max + 1
        try:
            return (len(belief.tables) == self.config.n_tables and len(belief.robot) == 2
                    and all(len(tb.sat) == n_sat and len(tb.obs) == 8 for tb in belief.tables))
        except (AttributeError, TypeError):
            return False

    def _indices(self, belief: BeliefState) -> list[float]:
        cells = self.config.table_positions
        out = []
        for i, tb in enumerate(belief.tables):
            trip = None if belief.robot == cells[i] else self.layout.trip(belief.robot, i)
            out.append(self.indices.index(tb.obs, tb.sat, trip))
        return out

    def act_belief(self, belief: BeliefState) -> int:
        if not self._shaped(belief):  # a full check costs more than the decision at large N
            self.model.check_belief(belief)  # raises, naming what is wrong
        indices = self._indices(belief)
        best = max(range(len(indices)), key=lambda i: (indices[i], -i))
        if not indices[best] > 0.0:
            return NOOP
        if belief.robot != self.config.table_positions[best]:
            return encode_action(self.config, Kind.GOTO, best)
        runner_up = max((x for i, x in enumerate(indices) if i != best), default=0.0)
        tb = belief.tables[best]
        k = self.indices.best_local(tb.obs, tb.sat, max(0.0, runner_up))
        return NOOP if k < 0 else encode_action(self.config, _LOCAL_KINDS[k], best)

