"""Waiting Tables, parallel API: every live agent acts at once (`restaurant_marl.parallel_env()`).

Same agents, spaces, rewards, termination and arguments as the AEC env
(:mod:`restaurant_marl.aec_env`); one ``step(actions)`` is one robot decision. ``actions`` must
hold the robot's action; a table's action, when given, must be 0 (M15 for anything else).
Agents that terminate or truncate are reported once and then leave ``agents``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from .agents import ROBOT, agent_names, agent_observation, agent_spaces, check_table_action, robot_info, table_finished
from .config import RestaurantConfig, env_config
from .coordinator import Coordinator
from .render import RENDER_MODES, RenderMixin, check_render_mode
from .spaces import check_obs_mode
from .validate import check_flag

__all__ = ["parallel_env"]


class parallel_env(RenderMixin, ParallelEnv):
    metadata = {"render_modes": list(RENDER_MODES), "name": "waiting_tables_v0", "render_fps": 4}

    def __init__(self, render_mode: str | None = None, include_belief: bool = False, obs_mode: str = "dict",
                 config: RestaurantConfig | None = None, **config_fields: Any) -> None:
        self.config = env_config(config, **config_fields)
        self.render_mode = check_render_mode(render_mode, self.config)
        self.include_belief = check_flag("parallel_env", "include_belief", include_belief)
        self.obs_mode = check_obs_mode("parallel_env", obs_mode, self.config)
        self.coordinator = Coordinator(self.config)
        self.possible_agents = agent_names(self.config)
        self.agents = self.possible_agents[:]
        self.observation_spaces, self.action_spaces = agent_spaces(self.config, include_belief, obs_mode)
        self._index = {a: i - 1 for i, a in enumerate(self.possible_agents)}

    def observation_space(self, agent: str):
        return self.observation_spaces[agent]

    def action_space(self, agent: str):
        return self.action_spaces[agent]

    def _observe(self, agent: str) -> dict[str, np.ndarray] | np.ndarray:
        return agent_observation(self.coordinator, agent, self.include_belief, self.obs_mode)

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.coordinator.reset(seed)
        self.agents = self.possible_agents[:]
        infos = {a: {} for a in self.agents}
        infos[ROBOT] = robot_info(self.coordinator, None, with_mask=self.obs_mode == "flat")
        if self.render_mode == "human":
            self.render()
        return {a: self._observe(a) for a in self.agents}, infos

    def step(self, actions: dict[str, Any]):
        if ROBOT not in self.agents:
            raise RuntimeError("the episode is over: call reset() first")
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict of agent name to action, not {type(actions).__name__}")
        unknown = sorted(set(actions) - set(self.agents))
        if unknown:
            raise ValueError(f"actions for {unknown}, which are not live agents; live agents: {self.agents}")
        if ROBOT not in actions:
            raise ValueError(f"actions must hold the robot's action under {ROBOT!r}; got keys {sorted(actions)}")
        penalized = {a: check_table_action(self.config, a, act) for a, act in actions.items()
                     if a != ROBOT and a in self.agents}
        result = self.coordinator.step(actions[ROBOT])
        rewards = {ROBOT: float(result.reward)}
        terminations, truncations = {ROBOT: result.terminated}, {ROBOT: result.truncated}
        for agent in self.agents[1:]:
            i = self._index[agent]
            rewards[agent] = float(result.table_rewards[i]) + (self.config.illegal_reward if penalized.get(agent) else 0.0)
            terminations[agent] = result.terminated or table_finished(self.coordinator, i)
            truncations[agent] = result.truncated
        observations = {a: self._observe(a) for a in self.agents}
        infos = {a: {} for a in self.agents}
        infos[ROBOT] = robot_info(self.coordinator, result, with_mask=self.obs_mode == "flat")
        self.agents = [a for a in self.agents if not (terminations[a] or truncations[a])]
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos
