"""Observation layouts and spaces shared by every env adapter (M12, M13).

Robot observation ``"observation"``, an ``int32`` vector of length ``2 + 8N (+ N with ASK)``:

| index | content | range |
|---|---|---|
| 0, 1 | robot cell x, y | [0, width - 1], [0, height - 1] |
| 2 + 8i .. 9 + 8i | table i: food, water, cook, request, hand, ts, tr, tq | [0,3] [0,3] [0,2] [0,8] [0,1] [0,T] [0,T] [0,T] |
| 2 + 8N + i | table i's ASK reading of the last decision, only with ``enable_ask`` | [-1, sat_max] (-1: none) |

``"action_mask"``: ``int8`` of length ``n_actions`` (M5). With ``include_belief``,
``"belief"``: ``float32`` of shape ``(N, sat_max + 1)``, the exact sat distributions (B1).

Table observation ``"observation"``: ``int32`` of length 9, the table's true state
``sat, food, water, cook, request, hand, ts, tr, tq`` (the customers know how they feel);
``"action_mask"``: ``[1]``.
"""

from __future__ import annotations

import itertools
from typing import Sequence

import numpy as np
from gymnasium import spaces

from .config import RestaurantConfig
from .coordinator import Coordinator

__all__ = ["robot_observation_space", "table_observation_space", "robot_observation",
           "table_observation", "robot_obs_length", "parse_robot_observation", "flat_observation_space",
           "flatten_observation"]

_OBS_HIGH = (3, 3, 2, 8, 1)  # food, water, cook, request, hand; then ts, tr, tq <= time_max


def robot_obs_length(config: RestaurantConfig) -> int:
    return 2 + 8 * config.n_tables + (config.n_tables if config.enable_ask else 0)


def parse_robot_observation(config: RestaurantConfig, vector: Sequence[int]) -> tuple[tuple[int, int],
                                                                                     list[tuple[int, ...]], list[int]]:
    """Split the robot's observation vector (the layout above): cell, table obs, readings."""
    values = [int(v) for v in vector]
    n = config.n_tables
    robot = (values[0], values[1])
    tables = [tuple(values[2 + 8 * i:10 + 8 * i]) for i in range(n)]
    readings = values[2 + 8 * n:2 + 9 * n] if config.enable_ask else [-1] * n
    return robot, tables, readings


def _robot_bounds(config: RestaurantConfig) -> tuple[np.ndarray, np.ndarray]:
    n, t = config.n_tables, config.time_max
    low = [0, 0] + [0] * 8 * n + ([-1] * n if config.enable_ask else [])
    high = [config.grid[0] - 1, config.grid[1] - 1] + list(_OBS_HIGH + (t, t, t)) * n
    high += [config.sat_max] * n if config.enable_ask else []
    return np.array(low, dtype=np.int32), np.array(high, dtype=np.int32)


def robot_observation_space(config: RestaurantConfig, include_belief: bool = False) -> spaces.Dict:
    low, high = _robot_bounds(config)
    parts = {
        "observation": spaces.Box(low, high, dtype=np.int32),
        "action_mask": spaces.Box(0, 1, shape=(config.n_actions,), dtype=np.int8),
    }
    if include_belief:
        parts["belief"] = spaces.Box(0.0, 1.0, shape=(config.n_tables, config.sat_max + 1), dtype=np.float32)
    return spaces.Dict(parts)


def table_observation_space(config: RestaurantConfig) -> spaces.Dict:
    t = config.time_max
    high = np.array((config.sat_max,) + _OBS_HIGH + (t, t, t), dtype=np.int32)
    return spaces.Dict({
        "observation": spaces.Box(np.zeros(9, dtype=np.int32), high, dtype=np.int32),
        "action_mask": spaces.Box(0, 1, shape=(1,), dtype=np.int8),
    })


def robot_observation(coord: Coordinator, include_belief: bool = False) -> dict[str, np.ndarray]:
    """The robot's observation now (M12): its cell, every table's observed part, ASK readings."""
    cfg = coord.config
    values = list(coord.robot_position)
    values.extend(itertools.chain.from_iterable(coord.observations()))
    if cfg.enable_ask:
        values.extend(coord.readings)
    obs = {"observation": np.array(values, dtype=np.int32), "action_mask": coord.action_mask()}
    if include_belief:
        obs["belief"] = coord.belief_state().sat_matrix().astype(np.float32)
    return obs


_TABLE_MASK = np.ones(1, dtype=np.int8)


def table_observation(coord: Coordinator, i: int) -> dict[str, np.ndarray]:
    """Table ``i``'s own view: its full state, true sat included (M12)."""
    return {"observation": np.array(coord.table_state_tuple(i), dtype=np.int32), "action_mask": _TABLE_MASK.copy()}


def flat_observation_space(config: RestaurantConfig, include_belief: bool = False) -> spaces.Box:
    """The robot's observation as one ``float32`` vector: ``observation`` then, optionally, ``belief``."""
    low, high = _robot_bounds(config)
    size = config.n_tables * (config.sat_max + 1) if include_belief else 0
    low = np.concatenate([low, np.zeros(size)]).astype(np.float32)
    high = np.concatenate([high, np.ones(size)]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def flatten_observation(obs: dict[str, np.ndarray]) -> np.ndarray:
    parts = [obs["observation"].astype(np.float32)]
    if "belief" in obs:
        parts.append(obs["belief"].ravel())
    return np.concatenate(parts)
