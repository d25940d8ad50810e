"""The restaurant's geometry for a planner, computed once per config: decoded actions, the table at
each cell, GOTO trips (M6, M11) and the return trips of the relaxed bound."""

from __future__ import annotations

import math

from restaurant_marl import Kind, RestaurantConfig, decode_action
from restaurant_marl.rewards import travel_reward
from restaurant_marl.robot import goto_duration, goto_reward, manhattan

__all__ = ["Layout"]

Cell = tuple[int, int]


class Layout:
    """Decoded actions, cells and trips of one config, memoized across a planner's decisions."""

    def __init__(self, config: RestaurantConfig) -> None:
        self.config = config
        self.decoded: tuple[tuple[Kind | None, int | None], ...] = tuple(
            decode_action(config, a) for a in range(config.n_actions))
        self.cell_table = {cell: i for i, cell in enumerate(config.table_positions)}
        self._trips: dict[tuple, tuple[int, float]] = {}
        self._options: dict[tuple, tuple] = {}

    def duration(self, robot: Cell, action: int) -> int:
        """Ticks ``action`` takes from ``robot`` (M6)."""
        kind, target = self.decoded[action]
        return self.trip(robot, target)[0] if kind == Kind.GOTO else 1

    def trip(self, robot: Cell, target: int) -> tuple[int, float]:
        """GOTO(target)'s ticks and first-tick reward from ``robot`` (M6, M11)."""
        key = (robot, target)
        found = self._trips.get(key)
        if found is None:
            cell = self.config.table_positions[target]
            found = self._trips[key] = (goto_duration(self.config, robot, cell), goto_reward(robot, cell))
        return found

    def options(self, robot: Cell, occupied: tuple[bool, ...]) -> tuple:
        """Per table i: (duration, travel reward) of the cheapest trip to i per duration, from any
        cell the robot can stand on during a decision (its cell, and the cells of the other tables
        that are ``occupied``: seated, or may be seated by an arrival)."""
        key = (robot, occupied)
        found = self._options.get(key)
        if found is None:
            found = self._options[key] = tuple(self._options_to(i, robot, occupied) for i in range(len(occupied)))
        return found

    def cheapest_trips(self) -> tuple[tuple[int, float], ...]:
        """``(duration, travel reward)`` of the cheapest trip per duration to any table from any
        cell the robot may stand on: the return trips of a single-table relaxation, the same for
        every table (only more optimistic than each table's own)."""
        best: dict[int, float] = {}
        for per_table in self.options(self.config.robot_start, (True,) * self.config.n_tables):
            for ticks, travel in per_table:
                best[ticks] = max(travel, best.get(ticks, -math.inf))
        return tuple(sorted(best.items()))

    def _options_to(self, table: int, robot: Cell, occupied: tuple[bool, ...]) -> tuple:
        cells = self.config.table_positions
        origins = {robot} | {cells[j] for j, seated in enumerate(occupied) if j != table and seated}
        origins.discard(cells[table])
        best: dict[int, int] = {}
        for origin in origins:
            ticks, distance = goto_duration(self.config, origin, cells[table]), manhattan(origin, cells[table])
            best[ticks] = min(distance, best.get(ticks, distance))
        return tuple((ticks, travel_reward(distance)) for ticks, distance in sorted(best.items()))
