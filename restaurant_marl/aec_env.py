# noqa: D212, D415
"""
# Waiting Tables (AEC)

| Creation           | `restaurant_marl.env()`, `pettingzoo.make("aec", "restaurant_marl/WaitingTables-v0")` |
|--------------------|-------------------------------------------------------------------|
| Actions            | Discrete                                                          |
| Parallel API       | Yes: `restaurant_marl.parallel_env()`                             |
| Agents             | `["robot", "table_0", ..., "table_{N-1}"]`                        |
| Agents             | N + 1 (N = `n_tables`, default 3)                                 |
| Action shape       | robot: Discrete(`n_actions`) = Discrete(1 + N * K); tables: Discrete(1) |
| Observation shape  | robot: Dict(observation (2 + 8N [+ N],), action_mask (n_actions,)[, belief (N, sat_max + 1)]); tables: Dict(observation (9,), action_mask (1,)); `obs_mode="flat"`: float32 Box (2 + 8N [+ N] [+ N(sat_max + 1)],), tables (9,) |

One robot waiter serves N tables. The robot is the acting agent; every table is an
environment agent that lives by its own hidden Markov chain (`docs/spec.md`).
Turns go robot, table_0, ..., table_{N-1}, robot, ...: the robot's step runs the whole
decision (1 to 3 ticks of every table); each table's turn then lets it observe what it lived
through. Tables cannot choose: their only action is 0.

### Observations
See :mod:`restaurant_marl.observation` for the exact layout. The robot sees its cell and every
table's observed variables (never the hidden satisfaction), the ASK readings when `enable_ask`,
and `action_mask` (M5). `include_belief=True` adds `belief`, the exact N x (sat_max + 1)
satisfaction distributions. A table sees its own 9 variables, true satisfaction included.
`obs_mode="flat"` gives every agent one float32 vector instead (the robot's `observation` then
`belief`; the robot's `action_mask` moves to `infos["robot"]["action_mask"]`), which an MLP
policy takes as it is.

### Actions
Robot: 0 is NOOP; table i's action of kind k is `1 + i * K + k`, kinds GOTO, SERVE,
FOOD_NOT_READY, BE_BACK (, ASK), K = 4 (5 with `enable_ask`). Use `encode_action` /
`decode_action`. An illegal or out-of-range action follows M15: NOOP plus `illegal_reward` with
`illegal_action="penalize"` (the env's default unless a config object is passed), or
`IllegalActionError` with `"raise"` (nothing changes).

### Rewards
Each table agent gets its own reward of the decision (the sum of its tick rewards, M7, M11);
the robot gets the sum over tables (plus an M15 penalty). Rewards are undiscounted per
decision; `infos["robot"]["tick_rewards"]` holds the per-tick totals for tick-discounting.

### Termination and truncation
A table agent terminates when its table is cleaned and `arrival_prob` = 0; everyone terminates
when every table is empty (E1). Everyone is truncated when the tick count reaches `max_ticks`.
Dead agents are stepped with `None` as PettingZoo requires.

### Infos
Robot: `ticks` (of the last decision), `tick` (elapsed), `tick_rewards`, `reading` (ASK reading
or -1), `illegal`. Tables: `{}`.

### Arguments
`env(render_mode=None, include_belief=False, obs_mode="dict", config=None, **config_fields)`: any
`RestaurantConfig` field (`n_tables=5`, `enable_ask=True`, ...), or a whole `config`.
`render_mode` in `"ansi"`, `"rgb_array"`, `"human"` (needs `pip install ".[human]"`).

### Version history
* v0: initial release (restaurant-marl 0.1.0).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pettingzoo import AECEnv
from pettingzoo.utils import wrappers

from .agents import (ROBOT, agent_names, agent_observation, agent_spaces, check_table_action, robot_info, table_agent,
                     table_finished)
from .config import RestaurantConfig, env_config
from .coordinator import Coordinator, StepResult
from .render import RENDER_MODES, RenderMixin, check_render_mode
from .spaces import check_obs_mode, flatten_observation, robot_observation
from .validate import check_flag

__all__ = ["env", "raw_env"]


def env(**kwargs: Any) -> AECEnv:
    """The AEC env wrapped the PettingZoo way (order enforcing); M15 handles bad actions."""
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))


class raw_env(RenderMixin, AECEnv):
    metadata = {"render_modes": list(RENDER_MODES), "name": "waiting_tables_v0",
                "is_parallelizable": True, "render_fps": 4}

    def __init__(self, render_mode: str | None = None, include_belief: bool = False, obs_mode: str = "dict",
                 config: RestaurantConfig | None = None, **config_fields: Any) -> None:
        super().__init__()
        self.config = env_config(config, **config_fields)
        self.render_mode = check_render_mode(render_mode, self.config)
        self.include_belief = check_flag("raw_env", "include_belief", include_belief)
        self.obs_mode = check_obs_mode("raw_env", obs_mode, self.config)
        self.coordinator = Coordinator(self.config)
        self.possible_agents = agent_names(self.config)
        self._index = {a: i - 1 for i, a in enumerate(self.possible_agents)}
        self.observation_spaces, self.action_spaces = agent_spaces(self.config, include_belief, obs_mode)

    def observation_space(self, agent: str):
        return self.observation_spaces[agent]

    def action_space(self, agent: str):
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        self.coordinator.reset(seed)
        self.agents = self.possible_agents[:]
        self.rewards = dict.fromkeys(self.agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(self.agents, 0.0)
        self.terminations = dict.fromkeys(self.agents, False)
        self.truncations = dict.fromkeys(self.agents, False)
        self.infos = {a: {} for a in self.agents}
        self.infos[ROBOT] = robot_info(self.coordinator, None, with_mask=self.obs_mode == "flat")
        self.agent_selection = ROBOT
        self._rewards_dirty = False
        self._robot_obs = None
        if self.render_mode == "human":
            self.render()

    def observe(self, agent: str) -> dict[str, np.ndarray] | np.ndarray:
        if agent != ROBOT:
            return agent_observation(self.coordinator, agent, self.include_belief, self.obs_mode)
        if self._robot_obs is None:  # one per decision, however often it is observed
            self._robot_obs = robot_observation(self.coordinator, self.include_belief)
        if self.obs_mode == "flat":
            return flatten_observation(self._robot_obs)
        return {k: v.copy() for k, v in self._robot_obs.items()}

    def step(self, action) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            self._was_dead_step(action)
            return
        if agent != ROBOT:
            self._table_step(agent, action)
            return
        result = self.coordinator.step(action)  # M15 may raise here, before anything changes
        self._cumulative_rewards[agent] = 0.0
        self._robot_step(result)
        self._accumulate_rewards()
        self._rewards_dirty = True
        self.agent_selection = self._next_live(agent)
        self._deads_step_first()

    def _table_step(self, agent: str, action) -> None:
        """A table's turn: it observed its ticks already; nobody can die on it."""
        penalized = check_table_action(self.config, agent, action)
        self._cumulative_rewards[agent] = 0.0
        if self._rewards_dirty:
            self._clear_rewards()
            self._rewards_dirty = False
        if penalized:
            self.rewards[agent] = self.config.illegal_reward
            self._accumulate_rewards()
            self._rewards_dirty = True
        self.agent_selection = self._next_live(agent)

    def _robot_step(self, result: StepResult) -> None:
        self._robot_obs = None
        self._clear_rewards()
        self.rewards[ROBOT] = float(result.reward)
        for i, r in enumerate(result.table_rewards):
            agent = table_agent(i)
            if agent in self.rewards:
                self.rewards[agent] = float(r)
        self.infos[ROBOT] = robot_info(self.coordinator, result, with_mask=self.obs_mode == "flat")
        for agent in self.agents:
            if agent != ROBOT and table_finished(self.coordinator, self._index[agent]):
                self.terminations[agent] = True
        if result.terminated:
            self.terminations = dict.fromkeys(self.agents, True)
        if result.truncated:
            self.truncations = dict.fromkeys(self.agents, True)
        if self.render_mode == "human":
            self.render()

    def _next_live(self, agent: str) -> str:
        order = self.agents
        start = order.index(agent)
        for k in range(1, len(order) + 1):
            candidate = order[(start + k) % len(order)]
            if not (self.terminations[candidate] or self.truncations[candidate]):
                return candidate
        return agent
