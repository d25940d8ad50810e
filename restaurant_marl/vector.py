"""B robots' restaurants as one Gymnasium ``VectorEnv``, stepped by numpy (:mod:`restaurant_marl.batch`).

``gymnasium.make_vec("restaurant_marl/WaitingTables-v0", num_envs=B,
vectorization_mode="vector_entry_point", **config_fields)``, or ``WaitingTablesVectorEnv(B, ...)``.
Each env is :class:`~restaurant_marl.gym_env.RobotEnv` (same spaces, rewards, rules and M15
default, ``illegal_action="penalize"``), B of them in arrays:

### Observation
The batch of RobotEnv's: ``obs_mode="dict"`` gives ``observation`` (B, L) int32, ``action_mask``
(B, n_actions) int8 and with ``include_belief`` ``belief`` (B, N, sat_max + 1) float32;
``obs_mode="flat"`` gives (B, L [+ N (sat_max + 1)]) float32.

### Action
An integer array of shape (B,), one ``Discrete(n_actions)`` action per env (M4, M15).

### Reward, episode end, autoreset
Per env as RobotEnv: the decision's total, undiscounted; ``info["ticks"]`` is each decision's
length (discount a decision by ``gamma ** ticks``; ``info["tick_rewards"]`` (B, 3) has the
per-tick totals). ``autoreset_mode="next_step"`` (Gymnasium 1.x's default): the step after an
env terminates or truncates resets it, ignoring its action, with reward 0 and both flags False.
``"same_step"``: an env that ends is reset in the same step, as in Gymnasium's SyncVectorEnv: the
step returns its reset observation and info, and its last ones are in ``info["final_obs"]`` and
``info["final_info"]`` (the batch, valid where ``info["_final_obs"]``). Gymnasium's vector
``NormalizeObservation`` accepts next-step autoreset only.

### Seeding
``reset(seed=s)`` seeds env i with ``s + i`` (a list gives one seed per env), so env i replays
``RobotEnv().reset(seed=s + i)`` under the same actions, draw for draw.

### Info
Arrays over the batch, each with Gymnasium's ``_key`` mask: ``action_mask``, ``ticks``, ``tick``,
``tick_rewards``, ``reading``, ``illegal``, ``table_rewards``. ``action_masks()`` gives the mask
as bool (B, n_actions).

### Arguments
``num_envs``, ``include_belief``, ``obs_mode``, ``autoreset_mode``, ``config`` (a
``RestaurantConfig``) and any ``RestaurantConfig`` field as a keyword. No rendering (render one
env with RobotEnv). ``step`` before ``reset`` raises ``ResetNeeded``, after ``close``
``ClosedEnvironmentError``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.spaces import Discrete
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .batch import MAX_TICKS_PER_DECISION, BatchResult, BatchSimulator
from .config import RestaurantConfig, env_config
from .spaces import check_obs_mode, flat_observation_space, robot_observation_space
from .validate import check_flag, check_int, check_seed, fail, is_int

__all__ = ["WaitingTablesVectorEnv"]

MAX_ENVS = 1_000_000


_AUTORESET = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}


def _autoreset_mode(mode: Any) -> AutoresetMode:
    """An ``AutoresetMode`` (next or same step), its value ("NextStep"), or "next_step" / "same_step"."""
    for name, member in _AUTORESET.items():
        if mode is member or mode == name or mode == member.value:
            return member
    fail("WaitingTablesVectorEnv", "autoreset_mode", mode,
         "AutoresetMode.NEXT_STEP or SAME_STEP, or 'next_step' / 'same_step'")


class WaitingTablesVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, include_belief: bool = False, obs_mode: str = "dict",
                 config: RestaurantConfig | None = None, render_mode: str | None = None,
                 autoreset_mode: str | AutoresetMode = "next_step", **config_fields: Any) -> None:
        owner = "WaitingTablesVectorEnv"
        self.num_envs = check_int(owner, "num_envs", num_envs, 1, MAX_ENVS)
        self.metadata = {**self.metadata, "autoreset_mode": _autoreset_mode(autoreset_mode)}
        self.config = env_config(config, **config_fields)
        self.include_belief = check_flag(owner, "include_belief", include_belief)
        self.obs_mode = check_obs_mode(owner, obs_mode, self.config)
        if render_mode is not None:
            fail(owner, "render_mode", render_mode, "None (render one env with RobotEnv)")
        self.render_mode = None
        self.single_observation_space = (robot_observation_space(self.config, include_belief) if obs_mode == "dict"
                                         else flat_observation_space(self.config, include_belief))
        self.single_action_space = Discrete(self.config.n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.sim = BatchSimulator(self.config, self.num_envs, with_belief=include_belief)
        self._all = np.arange(self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        self._check_open()
        self.sim.reset(self._all, self._seeds(seed))
        self._autoreset[:] = False
        return self._observation(), self._info(None, self._all)

    def _seeds(self, seed) -> list[int | None]:
        owner = "WaitingTablesVectorEnv.reset"
        if seed is None or is_int(seed):
            first = check_seed(owner, seed)
            return [None if first is None else first + i for i in range(self.num_envs)]
        if isinstance(seed, (list, tuple)) and len(seed) == self.num_envs:
            return [check_seed(owner, s) for s in seed]
        fail(owner, "seed", seed, f"None, an int >= 0, or a list of {self.num_envs} of them")

    def _check_open(self) -> None:
        if getattr(self, "closed", False):
            raise ClosedEnvironmentError("WaitingTablesVectorEnv: the env is closed")

    def step(self, actions):
        self._check_open()
        if not self.sim.started.all():
            raise ResetNeeded("WaitingTablesVectorEnv: call reset() before step()")
        actions = self._actions(actions)
        fresh = np.flatnonzero(self._autoreset)
        live = np.flatnonzero(~self._autoreset)
        result = self.sim.step(actions[live], live)
        if fresh.size:
            self.sim.reset(fresh)
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        rewards[live], terminated[live], truncated[live] = result.reward, result.terminated, result.truncated
        ended = terminated | truncated
        obs, info = self._observation(), self._info(result, live)
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            if ended.any():  # Gymnasium's convention: the reset's obs and info, the last ones under final_
                final_obs, final_info = obs, info
                rows = np.flatnonzero(ended)
                self.sim.reset(rows)
                obs = self._observation()
                info = self._info(result, live, fresh=rows)
                info.update(final_obs=final_obs, _final_obs=ended, final_info=final_info, _final_info=ended)
        else:
            self._autoreset = ended
        return obs, rewards, terminated, truncated, info

    def _actions(self, actions) -> np.ndarray:
        array = np.asarray(actions)
        if array.shape != (self.num_envs,) or not np.issubdtype(array.dtype, np.integer):
            raise ValueError(f"WaitingTablesVectorEnv.step: actions are invalid ({array.dtype} array of shape "
                             f"{array.shape}); allowed an integer array of shape ({self.num_envs},), one action "
                             "per env")
        return array.astype(np.int64, copy=False)

    def _observation(self) -> Any:
        sim = self.sim
        parts = [sim.places[sim.robot[:, 0]], sim.tables.obs[sim.obs_id].reshape(self.num_envs, -1)]
        if self.config.enable_ask:
            parts.append(sim.readings)
        vector = np.concatenate(parts, axis=1).astype(np.int32)
        if self.obs_mode == "flat":
            flat = [vector.astype(np.float32)]
            if self.include_belief:
                flat.append(sim.belief.reshape(self.num_envs, -1).astype(np.float32))
            return np.concatenate(flat, axis=1)
        obs = {"observation": vector, "action_mask": sim.mask.copy()}
        if self.include_belief:
            obs["belief"] = sim.belief.astype(np.float32)
        return obs

    def _info(self, result: BatchResult | None, live: np.ndarray, fresh: np.ndarray | None = None) -> dict:
        """Per-env info arrays of the stepped envs ``live``; an env not stepped, or reset since
        (``fresh``), has RobotEnv's reset values."""
        b, n = self.num_envs, self.config.n_tables
        info = {"action_mask": self.sim.mask.copy(), "ticks": np.zeros(b, dtype=np.int64),
                "tick": self.sim.tick.copy(), "tick_rewards": np.zeros((b, MAX_TICKS_PER_DECISION)),
                "reading": np.full(b, -1, dtype=np.int64), "illegal": np.zeros(b, dtype=bool),
                "table_rewards": np.zeros((b, n))}
        if result is not None:
            info["ticks"][live], info["tick_rewards"][live] = result.ticks, result.tick_rewards
            info["reading"][live], info["illegal"][live] = result.reading, result.illegal
            info["table_rewards"][live] = result.table_rewards
        if fresh is not None:
            info["ticks"][fresh], info["tick_rewards"][fresh], info["table_rewards"][fresh] = 0, 0.0, 0.0
            info["reading"][fresh], info["illegal"][fresh] = -1, False
        for key in list(info):
            info["_" + key] = np.ones(b, dtype=bool)
        return info

    def action_masks(self) -> np.ndarray:
        """The legal actions as bool (B, n_actions), the mask-aware learners' convention."""
        return self.sim.mask.astype(bool)
