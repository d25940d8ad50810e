"""The Gymnasium spaces every env adapter shares, around the vectors of :mod:`restaurant_marl.observation`.

Robot: a ``Dict`` of ``"observation"`` (the int32 vector), ``"action_mask"`` (``int8`` of length
``n_actions``, M5) and, with ``include_belief``, ``"belief"`` (``float32`` of shape
``(N, sat_max + 1)``, the exact sat distributions, B1); or, flat, one ``float32`` vector: the
observation, then the flattened belief. Table: a ``Dict`` of its 9-entry ``"observation"`` and
``"action_mask"`` ``[1]``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from .config import RestaurantConfig
from .coordinator import Coordinator
from .observation import robot_obs_bounds, robot_observation_vector, table_obs_bounds, table_observation_vector
from .validate import check_choice

__all__ = ["robot_observation_space", "table_observation_space", "robot_observation",
           "table_observation", "flat_observation_space", "flat_table_observation_space", "flatten_observation",
           "check_obs_mode", "check_flat_exact", "OBS_MODES", "FLOAT32_EXACT"]

OBS_MODES = ("dict", "flat")  # the adapters' observation forms: a Dict, or one float32 vector
FLOAT32_EXACT = 2**24  # the largest integer below which every integer is a float32


def robot_observation_space(config: RestaurantConfig, include_belief: bool = False) -> spaces.Dict:
    low, high = robot_obs_bounds(config)
    parts = {
        "observation": spaces.Box(low, high, dtype=np.int32),
        "action_mask": spaces.Box(0, 1, shape=(config.n_actions,), dtype=np.int8),
    }
    if include_belief:
        parts["belief"] = spaces.Box(0.0, 1.0, shape=(config.n_tables, config.sat_max + 1), dtype=np.float32)
    return spaces.Dict(parts)


def table_observation_space(config: RestaurantConfig) -> spaces.Dict:
    low, high = table_obs_bounds(config)
    return spaces.Dict({
        "observation": spaces.Box(low, high, dtype=np.int32),
        "action_mask": spaces.Box(0, 1, shape=(1,), dtype=np.int8),
    })


def robot_observation(coord: Coordinator, include_belief: bool = False) -> dict[str, np.ndarray]:
    """The robot's Dict observation now (M12, M5, B1)."""
    obs = {"observation": robot_observation_vector(coord), "action_mask": coord.action_mask()}
    if include_belief:
        obs["belief"] = coord.belief_state().sat_matrix().astype(np.float32)
    return obs


_TABLE_MASK = np.ones(1, dtype=np.int8)


def table_observation(coord: Coordinator, i: int) -> dict[str, np.ndarray]:
    """Table ``i``'s Dict observation: its full state, true sat included (M12)."""
    return {"observation": table_observation_vector(coord, i), "action_mask": _TABLE_MASK.copy()}


def flat_observation_space(config: RestaurantConfig, include_belief: bool = False) -> spaces.Box:
    """The robot's observation as one ``float32`` vector: ``observation`` then, optionally, ``belief``."""
    low, high = robot_obs_bounds(config)
    size = config.n_tables * (config.sat_max + 1) if include_belief else 0
    low = np.concatenate([low, np.zeros(size)]).astype(np.float32)
    high = np.concatenate([high, np.ones(size)]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def flat_table_observation_space(config: RestaurantConfig) -> spaces.Box:
    """A table's observation as one ``float32`` vector (its 9 variables; its only action is 0)."""
    low, high = table_obs_bounds(config)
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


def check_obs_mode(owner: str, obs_mode: str, config: RestaurantConfig) -> str:
    """An adapter's ``obs_mode``: one of ``OBS_MODES``, and "flat" only where float32 is exact."""
    check_choice(owner, "obs_mode", obs_mode, OBS_MODES)
    if obs_mode == "flat":
        check_flat_exact(config)
    return obs_mode


def check_flat_exact(config: RestaurantConfig) -> None:
    """The flat observation is float32: refuse a config whose cells or counters it would round."""
    high = int(robot_obs_bounds(config)[1].max())
    if high > FLOAT32_EXACT:
        raise ValueError(f"obs_mode='flat' is invalid for this config: its observation reaches {high} (grid "
                         f"{config.grid}, time_max {config.time_max}), beyond the integers float32 holds exactly "
                         f"(2**24); allowed obs_mode='dict'")


def flatten_observation(obs: dict[str, np.ndarray]) -> np.ndarray:
    parts = [obs["observation"].astype(np.float32)]
    if "belief" in obs:
        parts.append(obs["belief"].ravel())
    return np.concatenate(parts)
