"""The robot's part of the state: its cell (M1) and the cost of travel (M6, M11)."""

from __future__ import annotations

import numpy as np

from .config import RestaurantConfig
from .rewards import travel_reward

__all__ = ["manhattan", "goto_duration", "goto_reward", "goto_durations", "goto_rewards"]

Cell = tuple[int, int]


def manhattan(a: Cell, b: Cell) -> int:
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


def _thirds(distance, dist_max: int):
    """``ceil(3 * distance / dist_max)`` in integers (M6), for an int or an int array."""
    return -((-3 * distance) // dist_max)


def goto_duration(config: RestaurantConfig, robot: Cell, target: Cell) -> int:
    """Ticks of a GOTO: clamp(ceil(3 * dist / dist_max), 1, 3), in integers (M6)."""
    return min(3, max(1, _thirds(manhattan(robot, target), config.dist_max)))


def goto_reward(robot: Cell, target: Cell) -> float:
    """The target table's reward for the trip, earned once in its first tick (M11, M7)."""
    return travel_reward(manhattan(robot, target))


def goto_durations(config: RestaurantConfig, robots: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """:func:`goto_duration` for arrays of cells (..., 2): the same integers, for the batched env."""
    return np.clip(_thirds(np.abs(robots - targets).sum(axis=-1), config.dist_max), 1, 3)


def goto_rewards(robots: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """:func:`goto_reward` for arrays of cells (..., 2)."""
    return travel_reward(np.abs(robots - targets).sum(axis=-1))
