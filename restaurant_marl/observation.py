"""The observation vectors (M12, M13): their layout, bounds, building and parsing; numpy only.

Robot observation, an ``int32`` vector of length ``2 + 8N (+ N with ASK)``:

| index | content | range |
|---|---|---|
| 0, 1 | robot cell x, y | [0, width - 1], [0, height - 1] |
| 2 + 8i .. 9 + 8i | table i: food, water, cook, request, hand, ts, tr, tq | [0,3] [0,3] [0,2] [0,8] [0,1] [0,T] [0,T] [0,T] |
| 2 + 8N + i | table i's ASK reading of the last decision, only with ``enable_ask`` | [-1, sat_max] (-1: none) |

Table observation, ``int32`` of length 9: the table's true state ``sat, food, water, cook,
request, hand, ts, tr, tq`` (the customers know how they feel). T is ``time_max``. The env
adapters wrap these in Gymnasium spaces (:mod:`restaurant_marl.spaces`); a robot's own belief
filter (:mod:`restaurant_marl.tracker`) reads them back without any env.
"""

from __future__ import annotations

import itertools
from typing import Sequence

import numpy as np

from .config import RestaurantConfig
from .coordinator import Coordinator
from .table import obs_highs

__all__ = ["robot_obs_length", "robot_obs_bounds", "table_obs_bounds", "robot_observation_vector",
           "table_observation_vector", "parse_robot_observation"]



def robot_obs_length(config: RestaurantConfig) -> int:
    return 2 + 8 * config.n_tables + (config.n_tables if config.enable_ask else 0)


def robot_obs_bounds(config: RestaurantConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of the robot's vector, as int32 arrays."""
    n = config.n_tables
    low = [0, 0] + [0] * 8 * n + ([-1] * n if config.enable_ask else [])
    high = [config.grid[0] - 1, config.grid[1] - 1] + list(obs_highs(config)) * n
    high += [config.sat_max] * n if config.enable_ask else []
    return np.array(low, dtype=np.int32), np.array(high, dtype=np.int32)


def table_obs_bounds(config: RestaurantConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of a table's vector, as int32 arrays."""
    return np.zeros(9, dtype=np.int32), np.array((config.sat_max,) + obs_highs(config), dtype=np.int32)


def robot_observation_vector(coord: Coordinator) -> np.ndarray:
    """The robot's observation now (M12): its cell, every table's observed part, ASK readings."""
    values = list(coord.robot_position)
    values.extend(itertools.chain.from_iterable(coord.observations()))
    if coord.config.enable_ask:
        values.extend(coord.readings)
    return np.array(values, dtype=np.int32)


def table_observation_vector(coord: Coordinator, i: int) -> np.ndarray:
    """Table ``i``'s own view: its full state, true sat included (M12)."""
    return np.array(coord.table_state_tuple(i), dtype=np.int32)


def parse_robot_observation(config: RestaurantConfig, vector: Sequence[int]) -> tuple[
        tuple[int, int], list[tuple[int, ...]], list[int]]:
    """Split the robot's observation vector (the layout above): cell, table obs, readings."""
    array = np.asarray(vector)
    if array.ndim != 1 or not np.issubdtype(array.dtype, np.number) or not np.all(np.isfinite(array)) \
            or not np.all(array == np.round(array)):
        raise ValueError(f"a robot observation is a vector of integers, not {array!r:.200}")
    values = [int(v) for v in array]
    expected = robot_obs_length(config)
    if len(values) != expected:
        raise ValueError(f"a robot observation of this config (n_tables={config.n_tables}, enable_ask="
                         f"{config.enable_ask}) has {expected} entries, not {len(values)}: "
                         "was it made by an env with another config?")
    n = config.n_tables
    robot = (values[0], values[1])
    tables = [tuple(values[2 + 8 * i:10 + 8 * i]) for i in range(n)]
    readings = values[2 + 8 * n:2 + 9 * n] if config.enable_ask else [-1] * n
    return robot, tables, readings
