"""Agent names and the per-agent bookkeeping both PettingZoo adapters share (E1, M7)."""

from __future__ import annotations

from typing import Any

import numpy as np

from gymnasium.spaces import Discrete, Space

from .actions import IllegalActionError, as_action
from .codes import Request
from .config import RestaurantConfig
from .coordinator import Coordinator, StepResult
from .spaces import (flat_observation_space, flat_table_observation_space, flatten_observation,
                     robot_observation, robot_observation_space, table_observation, table_observation_space)
from .table import REQUEST

__all__ = ["ROBOT", "table_agent", "agent_names", "agent_spaces", "agent_observation",
           "table_finished", "robot_info", "check_table_action"]

ROBOT = "robot"


def table_agent(i: int) -> str:
    return f"table_{i}"


def table_index(agent: str) -> int:
    """The table of a table agent's name (``"table_3"`` -> 3)."""
    return int(agent.removeprefix("table_"))


def agent_names(config: RestaurantConfig) -> list[str]:
    """``["robot", "table_0", ..., "table_{N-1}"]``: the robot first."""
    return [ROBOT] + [table_agent(i) for i in range(config.n_tables)]


def agent_spaces(config: RestaurantConfig, include_belief: bool,
                 obs_mode: str = "dict") -> tuple[dict[str, Space], dict[str, Space]]:
    """Every agent's observation space (one object per kind) and its own action space; with
    ``obs_mode="flat"`` float32 Boxes (the robot's mask then travels in its info)."""
    if obs_mode == "flat":
        robot_obs, table_obs = flat_observation_space(config, include_belief), flat_table_observation_space(config)
    else:
        robot_obs, table_obs = robot_observation_space(config, include_belief), table_observation_space(config)
    names = agent_names(config)
    return ({a: robot_obs if a == ROBOT else table_obs for a in names},
            {a: Discrete(config.n_actions if a == ROBOT else 1) for a in names})


def agent_observation(coord: Coordinator, agent: str, include_belief: bool, obs_mode: str) -> Any:
    """One agent's observation now, as its space says."""
    obs = robot_observation(coord, include_belief) if agent == ROBOT else table_observation(coord, table_index(agent))
    if obs_mode == "dict":
        return obs
    return flatten_observation(obs) if agent == ROBOT else obs["observation"].astype(np.float32)


def table_finished(coord: Coordinator, i: int) -> bool:
    """A table agent's task is complete: cleaned, and no new party can come (M14, E1)."""
    return coord.config.arrival_prob == 0.0 and coord.observations()[i][REQUEST] == Request.EMPTY


def robot_info(coord: Coordinator, result: StepResult | None, with_mask: bool = False) -> dict[str, Any]:
    """The robot's info: the last decision's ticks, tick rewards, reading; the elapsed ticks; with
    ``with_mask`` its ``action_mask`` too (a flat observation has no room for it)."""
    if result is None:
        info = {"ticks": 0, "tick": coord.tick, "tick_rewards": (), "reading": -1, "illegal": False}
    else:
        info = {"ticks": result.ticks, "tick": coord.tick, "tick_rewards": result.tick_rewards,
                "reading": result.reading, "illegal": result.illegal}
    if with_mask:
        info["action_mask"] = coord.action_mask()
    return info


def check_table_action(config: RestaurantConfig, agent: str, action) -> bool:
    """Tables cannot choose: 0 is their only action (M15 applies). True when penalized."""
    if as_action(action) == 0:
        return False
    if config.illegal_action == "raise":
        raise IllegalActionError(f"illegal action {action!r} for {agent}: a table agent's only action is 0")
    return True
