"""The robot alone as a Gymnasium env: ``gymnasium.make("restaurant_marl/WaitingTables-v0", **config)``.

### Observation
``obs_mode="dict"`` (default): the robot's Dict of :mod:`restaurant_marl.spaces` (the vector's
layout is tabled in :mod:`restaurant_marl.observation`)
(``observation`` int32 vector, ``action_mask`` int8, and ``belief`` float32 N x (sat_max + 1)
with ``include_belief=True``). ``obs_mode="flat"``: one float32 vector, the ``observation``
vector followed by the flattened belief when ``include_belief``; the mask is then in
``info["action_mask"]`` and ``action_masks()``.

### Action
``Discrete(n_actions)``, the spec's index scheme (M4). A masked or out-of-range action follows
M15: NOOP plus ``illegal_reward`` with ``illegal_action="penalize"`` (``info["illegal"]`` is
True; the env's default unless a config object is passed), or ``IllegalActionError`` with
``"raise"`` (nothing changes).

### Reward
The decision's total over every table (M7), undiscounted; ``info["tick_rewards"]`` has the
per-tick totals, ``info["ticks"]`` the decision's length, for tick discounting.

### Episode end
Terminated when every table is empty and arrivals are off (E1); truncated at ``max_ticks``.

### Info
``action_mask`` (int8, for mask-aware learners; ``action_masks()`` gives it as bool),
``ticks``, ``tick``, ``tick_rewards``, ``reading``, ``illegal``, ``table_rewards``.

### Arguments
``render_mode`` (``"ansi"``, ``"rgb_array"``, ``"human"``), ``include_belief``, ``obs_mode``,
``config`` (a ``RestaurantConfig``) and any ``RestaurantConfig`` field as a keyword.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium.spaces import Discrete

from .agents import robot_info
from .config import RestaurantConfig, env_config
from .coordinator import Coordinator, StepResult
from .render import RENDER_MODES, RenderMixin, check_render_mode
from .spaces import (OBS_MODES, check_obs_mode, flat_observation_space, flatten_observation, robot_observation,
                     robot_observation_space)
from .validate import check_flag

__all__ = ["RobotEnv", "OBS_MODES"]


class RobotEnv(RenderMixin, gymnasium.Env):
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 4}

    def __init__(self, render_mode: str | None = None, include_belief: bool = False, obs_mode: str = "dict",
                 config: RestaurantConfig | None = None, **config_fields: Any) -> None:
        self.config = env_config(config, **config_fields)
        check_render_mode(render_mode, self.config)
        include_belief = check_flag("RobotEnv", "include_belief", include_belief)
        check_obs_mode("RobotEnv", obs_mode, self.config)
        self.render_mode, self.include_belief, self.obs_mode = render_mode, include_belief, obs_mode
        self.coordinator = Coordinator(self.config)
        self.action_space = Discrete(self.config.n_actions)
        self.observation_space = (robot_observation_space(self.config, include_belief) if obs_mode == "dict"
                                  else flat_observation_space(self.config, include_belief))

    def _observation(self) -> tuple[Any, np.ndarray]:
        obs = robot_observation(self.coordinator, self.include_belief)
        return (obs if self.obs_mode == "dict" else flatten_observation(obs)), obs["action_mask"]

    def _info(self, mask: np.ndarray, result: StepResult | None) -> dict[str, Any]:
        info = robot_info(self.coordinator, result)
        info["action_mask"] = mask
        info["table_rewards"] = result.table_rewards if result is not None else ()
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.coordinator.reset(seed)  # validates the seed (None or an int >= 0, NumPy's too)
        super().reset(seed=None if seed is None else int(seed))
        self._np_random = self.coordinator.rng  # the generator the episode really draws from
        obs, mask = self._observation()
        if self.render_mode == "human":
            self.render()
        return obs, self._info(mask, None)

    def step(self, action):
        result = self.coordinator.step(action)
        obs, mask = self._observation()
        if self.render_mode == "human":
            self.render()
        return obs, float(result.reward), result.terminated, result.truncated, self._info(mask, result)

    def action_masks(self) -> np.ndarray:
        """The legal actions as a bool vector (the mask-aware learners' convention)."""
        return self.coordinator.action_mask().astype(bool)
