"""The shared-robot coordinator: N table models and one robot as one joint step (M7).

It owns the true state (hidden ``sat`` included), the robot's exact belief, the
tick counter and the random generator; every rule it applies comes from
:mod:`restaurant_marl.table` (one table's tick, arrivals) and :mod:`restaurant_marl.belief`
(the belief update). The environments are thin adapters around it.

Sample-based planners simulate on copies of it: ``get_state`` / ``set_state`` snapshot and
restore everything but the generator, and ``clone`` gives a copy a generator of its own. A
``copy.deepcopy`` copies the generator too, so it replays the real episode's future draws: a
planner simulating on it would see the future.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, NamedTuple

import numpy as np

from .actions import NOOP, action_mask, decode_action, illegal_reason, raise_illegal
from .belief import BeliefModel, BeliefState, TableBelief, posterior, propagate
from .codes import Kind, Tick, tick_of
from .config import RestaurantConfig, check_config
from .robot import goto_duration, goto_reward
from .table import EMPTY, STATE_FIELDS, TableModel
from .validate import check_seed, fail

__all__ = ["Coordinator", "CoordinatorState", "StepResult"]


class StepResult(NamedTuple):
    """What one robot decision produced (M7, M13, M15).

    ``reward`` is the decision total (every table's tick rewards, plus an M15
    penalty); ``tick_rewards[k]`` is the total of tick ``k`` of the decision, so
    ``sum(gamma**(t0 + k) * tick_rewards[k])`` is its discounted contribution.
    ``waiting_penalty`` is the part of ``reward`` that is M11's waiting penalties (<= 0).
    """

    reward: float
    table_rewards: tuple[float, ...]
    tick_rewards: tuple[float, ...]
    ticks: int
    terminated: bool
    truncated: bool
    reading: int
    action: int
    illegal: bool = False
    waiting_penalty: float = 0.0


@dataclass(frozen=True)
class CoordinatorState:
    """A coordinator's episode, all but the generator: immutable, hashable, equal for equal states.

    ``sats`` are the tables' true (hidden) satisfactions and ``beliefs`` the robot's exact beliefs,
    whose ``obs`` are the observed variables (M2, M12, B1), so ``sats[i]`` with ``beliefs[i].obs``
    is table i's true state. ``config`` is the config it was taken under: ``set_state`` refuses a
    snapshot of another restaurant.
    """

    config: RestaurantConfig
    robot: tuple[int, int]
    sats: tuple[int, ...]
    beliefs: tuple[TableBelief, ...]
    tick: int
    terminated: bool
    truncated: bool
    readings: tuple[int, ...]

    @property
    def belief_state(self) -> BeliefState:
        """The joint belief of this state (B2), as ``Coordinator.belief_state()`` gives it."""
        return BeliefState(self.robot, self.beliefs)


class Coordinator:
    """The agent POMDP simulated: ``reset``, ``action_mask``, ``step``, beliefs and true state."""

    def __init__(self, config: RestaurantConfig | None = None, seed: int | None = None) -> None:
        self.config = check_config("Coordinator", config) if config is not None else RestaurantConfig()
        self.table_model = TableModel(self.config)
        self._new_belief = BeliefModel(self.config, self.table_model).new_party()
        self.reset(seed)

    # -- episode control ---------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Start an episode (M3). A seed re-seeds; without one the generator carries on."""
        seed = check_seed("Coordinator", seed)
        if seed is not None or not hasattr(self, "_rng"):
            self._rng = np.random.default_rng(seed)
        n = self.config.n_tables
        self._robot = self.config.robot_start
        self._sat = [self.table_model.sample_initial_sat(self._rng) for _ in range(n)]
        self._beliefs = [self._new_belief] * n
        self._tick = 0
        self._terminated = False
        self._truncated = False
        self._readings = [-1] * n

    # -- state snapshots (for planners that simulate) --------------------------------------
    def get_state(self) -> CoordinatorState:
        """Everything but the generator, as an immutable snapshot that ``set_state`` restores."""
        return CoordinatorState(self.config, self._robot, tuple(self._sat), tuple(self._beliefs), self._tick,
                                self._terminated, self._truncated, tuple(self._readings))

    def set_state(self, state: CoordinatorState) -> None:
        """Restore a snapshot from ``get_state`` of a coordinator with this config. The generator is
        untouched: what follows is drawn from this coordinator's own stream, not the snapshot's."""
        if not isinstance(state, CoordinatorState):
            fail("Coordinator", "state", state, "a CoordinatorState from Coordinator.get_state()")
        if state.config != self.config:
            raise ValueError(f"Coordinator.state is invalid: it was taken under another config "
                             f"({_differences(state.config, self.config)}); allowed a snapshot of a "
                             "coordinator with this coordinator's config")
        self._robot, self._tick = state.robot, state.tick
        self._sat, self._beliefs, self._readings = list(state.sats), list(state.beliefs), list(state.readings)
        self._terminated, self._truncated = state.terminated, state.truncated

    def clone(self, seed: int | None = None) -> Coordinator:
        """A coordinator of this config in this state, with an independent generator of its own.

        ``seed`` given: ``np.random.default_rng(seed)``. ``None``: a child of this coordinator's
        generator (``Generator.spawn``), so clones are reproducible from the parent's seed (E2),
        each clone gets another child, and none replays the parent's future draws, which cloning
        leaves as they were. (``copy.deepcopy`` would replay them: a planner would see the future.)
        The clone shares no episode state with this one; it shares the config and the table model,
        whose memo of transitions depends on the config alone.
        """
        seed = check_seed("Coordinator", seed)
        twin = type(self).__new__(type(self))  # not __init__: its reset would draw initial sats
        twin.config, twin.table_model, twin._new_belief = self.config, self.table_model, self._new_belief
        twin._rng = self._rng.spawn(1)[0] if seed is None else np.random.default_rng(seed)
        twin.set_state(self.get_state())
        return twin

    @property
    def rng(self) -> np.random.Generator:
        """The generator every random draw comes from (E2)."""
        return self._rng

    @property
    def tick(self) -> int:
        """Ticks elapsed in this episode."""
        return self._tick

    @property
    def robot_position(self) -> tuple[int, int]:
        return self._robot

    @property
    def terminated(self) -> bool:
        """Every table empty with arrivals off (E1)."""
        return self._terminated

    @property
    def truncated(self) -> bool:
        """``max_ticks`` reached (E1)."""
        return self._truncated

    @property
    def done(self) -> bool:
        return self._terminated or self._truncated

    @property
    def readings(self) -> tuple[int, ...]:
        """The last decision's ASK reading per table, -1 where none (M13)."""
        return tuple(self._readings)

    def observations(self) -> list[tuple[int, ...]]:
        """Every table's observed variables (M12)."""
        return [b.obs for b in self._beliefs]

    def table_state(self, i: int) -> Mapping[str, int]:
        """Table ``i``'s true state, hidden ``sat`` included (read-only mapping)."""
        return MappingProxyType(dict(zip(STATE_FIELDS, self.table_state_tuple(i))))

    def table_state_tuple(self, i: int) -> tuple[int, ...]:
        """Table ``i``'s true state as a tuple in ``STATE_FIELDS`` order."""
        return (self._sat[i],) + self._beliefs[i].obs

    def table_states(self) -> np.ndarray:
        """All true states as an ``(N, 9)`` int array, columns ``STATE_FIELDS``."""
        return np.array([self.table_state_tuple(i) for i in range(self.config.n_tables)], dtype=np.int64)

    def belief(self, i: int) -> np.ndarray:
        """Table ``i``'s exact sat distribution (B1), length ``sat_max + 1``."""
        return np.array(self._beliefs[i].sat, dtype=np.float64)

    def belief_state(self) -> BeliefState:
        """An immutable snapshot of the joint belief (B2)."""
        return BeliefState(self._robot, tuple(self._beliefs))

    def action_mask(self) -> np.ndarray:
        """Legal actions of the current state (M4-M5) as ``np.int8``; NOOP is always legal."""
        return action_mask(self.config, self._robot, self.observations(), self.table_model)

    # -- the joint step ----------------------------------------------------------------
    def step(self, action: int) -> StepResult:
        """Run one robot decision: the action's ticks for every table (M6-M14), legality per M15."""
        if self.done:
            raise RuntimeError("the episode is over (terminated or truncated): call reset() first")
        cfg = self.config
        reason = illegal_reason(cfg, self._robot, self.observations(), action, self.table_model)
        if reason is not None and cfg.illegal_action == "raise":
            raise_illegal(cfg, action, reason, self.action_mask())
        illegal = reason is not None
        act = NOOP if illegal else int(action)
        kind, target = decode_action(cfg, act)
        ticks, d, bonus = self._schedule(kind, target)
        table_rewards = [0.0] * cfg.n_tables
        lived = [self._tick_all(ticks, table_rewards) for _ in range(d)]
        tick_rewards = [total for total, _ in lived]
        if kind == Kind.GOTO:  # the trip's cost, in its first tick (M7, M11)
            table_rewards[target] += bonus
            tick_rewards[0] += bonus
        if illegal:
            tick_rewards[0] += cfg.illegal_reward
        self._readings = [-1] * cfg.n_tables
        if kind == Kind.ASK:
            self._ask(target)
        if kind == Kind.GOTO:
            self._robot = cfg.table_positions[target]
        self._tick += d
        self._terminated = cfg.arrival_prob == 0.0 and all(b.obs == EMPTY for b in self._beliefs)
        self._truncated = not self._terminated and self._tick >= cfg.max_ticks
        reward = sum(table_rewards) + (cfg.illegal_reward if illegal else 0.0)
        return StepResult(reward, tuple(table_rewards), tuple(tick_rewards), d, self._terminated,
                          self._truncated, self._readings[target] if kind == Kind.ASK else -1, act, illegal,
                          sum(penalty for _, penalty in lived))

    def _schedule(self, kind: Kind | None, target: int | None) -> tuple[list[Tick], int, float]:
        """Each table's tick for this action, its duration (M6), and GOTO's first-tick cost."""
        ticks = [Tick.NOOP] * self.config.n_tables
        if kind is None:
            return ticks, 1, 0.0
        ticks[target] = tick_of(kind)
        if kind != Kind.GOTO:
            return ticks, 1, 0.0
        cell = self.config.table_positions[target]
        return ticks, goto_duration(self.config, self._robot, cell), goto_reward(self._robot, cell)

    def _tick_all(self, ticks: list[Tick], table_rewards: list[float]) -> tuple[float, float]:
        """One tick of every table (M8-M11), then arrivals (M14): the tick's total reward and its
        waiting penalties (the only negative tick rewards: SERVE earns >= 5, a lift +1, and the
        travel cost is added by ``step``)."""
        transition, sample, rng = self.table_model.transition, self.table_model.sample_sat, self._rng
        beliefs, sats, total, penalty = self._beliefs, self._sat, 0.0, 0.0
        for i, tick in enumerate(ticks):
            b = beliefs[i]
            tr = transition(b.obs, tick)
            sat = sats[i]
            sats[i] = sat2 = sample(sat, tr, rng)
            r = tr.reward(sat, sat2)
            table_rewards[i] += r
            total += r
            if r < 0.0:
                penalty += r
            beliefs[i] = propagate(b, tr)
        if self.config.arrival_prob > 0.0:
            self._arrivals()
        return total, penalty

    def _arrivals(self) -> None:
        for i, sat in self.table_model.sample_arrivals([b.obs for b in self._beliefs], self._rng):
            self._sat[i] = sat
            self._beliefs[i] = self._new_belief

    def _ask(self, i: int) -> None:
        """Read table ``i``'s sat (M13) and correct the belief by Bayes (B1)."""
        z = self.table_model.sample_reading(self._sat[i], self._rng)
        self._readings[i] = z
        b = self._beliefs[i]
        self._beliefs[i] = TableBelief(b.obs, posterior(self.table_model, b.sat, z))


def _differences(theirs: RestaurantConfig, ours: RestaurantConfig, shown: int = 3) -> str:
    """The first fields in which two configs differ, as ``field=theirs (here ours)``."""
    names = [n for n in RestaurantConfig.field_names() if getattr(theirs, n) != getattr(ours, n)]
    return ", ".join(f"{n}={getattr(theirs, n)!r} (here {getattr(ours, n)!r})" for n in names[:shown])
