"""Exact beliefs (B1-B3) and the belief-side model the planners search with.

A :class:`TableBelief` is a table's observed variables plus an exact
distribution over its hidden ``sat``; a :class:`BeliefState` is the joint belief
(B2): the robot's cell and one ``TableBelief`` per table, immutable and hashable
so planners can memoize on it. :class:`BeliefModel` steps a joint belief by a
robot action without any coordinator, giving each tick's expected reward and the
successor beliefs (one per ASK reading and M14 arrival outcome).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .actions import action_mask, decode_action
from .codes import Kind, Request, Tick, tick_of
from .config import RestaurantConfig, check_config
from .robot import goto_duration, goto_reward
from .table import NEW_PARTY, REQUEST, TableModel, Transition, obs_highs
from .validate import is_int, is_real

__all__ = ["TableBelief", "BeliefState", "TableOutcome", "BeliefStep", "BeliefModel",
           "propagate", "expected_reward", "reading_distribution", "posterior"]

Cell = tuple[int, int]


class TableBelief(NamedTuple):
    """A table's observed variables (M12) and the exact distribution of its sat (B1)."""

    obs: tuple[int, ...]
    sat: tuple[float, ...]

    @property
    def empty(self) -> bool:
        return self.obs[REQUEST] == Request.EMPTY


@dataclass(frozen=True)
class BeliefState:
    """The joint belief (B2): robot cell plus per-table beliefs; hashable."""

    robot: Cell
    tables: tuple[TableBelief, ...]

    def sat_matrix(self) -> np.ndarray:
        """Every table's sat distribution as an ``(N, sat_max + 1)`` float array."""
        return np.array([tb.sat for tb in self.tables], dtype=np.float64)


def propagate(tb: TableBelief, tr: Transition) -> TableBelief:
    """The belief after one tick (M8 mixes, M10 shifts), given the tick's transition."""
    if tr.keeps_sat:
        return TableBelief(tr.next_obs, tb.sat)
    out = [0.0] * len(tb.sat)
    for s, mass in enumerate(tb.sat):
        if mass:
            for s2, p in tr.moves[s]:
                out[s2] += mass * p
    return TableBelief(tr.next_obs, tuple(out))


def expected_reward(tb: TableBelief, tr: Transition) -> float:
    """The tick's reward expected under the belief (M11)."""
    return sum(mass * r for mass, r in zip(tb.sat, tr.expected) if mass)


def reading_distribution(model: TableModel, sat: tuple[float, ...]) -> list[tuple[int, float]]:
    """``(z, P(z))`` for every ASK reading with positive probability (M13); a reading z comes
    only from sat in {z - 1, z, z + 1}, so this is linear in ``sat_max``."""
    totals = [0.0] * len(sat)
    for s, mass in enumerate(sat):
        if mass:
            for z, p in model.readings(s):
                totals[z] += p * mass
    return [(z, p) for z, p in enumerate(totals) if p > 0.0]


def posterior(model: TableModel, sat: tuple[float, ...], z: int) -> tuple[float, ...]:
    """Bayes' correction of the sat distribution by reading ``z`` (M13, B1)."""
    joint = [0.0] * len(sat)
    for s in range(max(0, z - 1), min(len(sat), z + 2)):
        joint[s] = model.reading_likelihood(z, s) * sat[s]
    total = sum(joint)
    if total <= 0.0:
        raise ValueError(f"reading z={z} has probability 0 under the belief {sat}")
    return tuple(j / total for j in joint)


class TableOutcome(NamedTuple):
    """One table over one action: expected reward per tick, and ``(p, reading, belief)`` branches."""

    rewards: tuple[float, ...]
    branches: tuple[tuple[float, int, TableBelief], ...]


class BeliefStep(NamedTuple):
    """A joint belief stepped by one action: per-tick expected rewards and successor beliefs.

    ``outcomes`` holds ``(probability, reading, BeliefState)``; ``reading`` is the
    ASK reading (-1 without ASK). Without ASK and arrivals there is one outcome (B3).
    """

    ticks: int
    tick_rewards: tuple[float, ...]
    outcomes: tuple[tuple[float, int, BeliefState], ...]


class BeliefModel:
    """The agent POMDP on beliefs: what the planners search, no simulator involved."""

    def __init__(self, config: RestaurantConfig, table_model: TableModel | None = None) -> None:
        self.config = check_config("BeliefModel", config)
        self.table_model = table_model or TableModel(config)
        self._new_party = TableBelief(NEW_PARTY, config.initial_sat_distribution)
        self._arrivals_on = config.arrival_prob > 0.0

    def initial_belief(self) -> BeliefState:
        """Every table with a new party (M3), the robot at ``robot_start``."""
        cfg = self.config
        return BeliefState(cfg.robot_start, (self._new_party,) * cfg.n_tables)

    def new_party(self) -> TableBelief:
        return self._new_party

    def check_belief(self, belief: Any) -> BeliefState:
        """``belief`` if it is a joint belief of this config (B2); else a ``ValueError`` naming
        what is wrong. Planners call it on what they are given."""
        cfg = self.config
        if not isinstance(belief, BeliefState):
            raise ValueError(f"belief={belief!r} is invalid: allowed a BeliefState "
                             "(Coordinator.belief_state(), BeliefModel.initial_belief())")
        robot = belief.robot
        if not (isinstance(robot, tuple) and len(robot) == 2 and all(is_int(v) for v in robot)
                and 0 <= robot[0] < cfg.grid[0] and 0 <= robot[1] < cfg.grid[1]):
            raise ValueError(f"belief.robot={robot!r} is invalid: allowed a cell (x, y) of the grid {cfg.grid}")
        if not isinstance(belief.tables, tuple) or len(belief.tables) != cfg.n_tables:
            count = len(belief.tables) if isinstance(belief.tables, tuple) else belief.tables
            raise ValueError(f"belief.tables has {count!r} entries but the config has n_tables = "
                             f"{cfg.n_tables}: plan with a belief of this config")
        for i, tb in enumerate(belief.tables):
            problem = self._table_problem(tb)
            if problem:
                raise ValueError(f"belief.tables[{i}] is invalid: {problem}")
        return belief

    def _table_problem(self, tb: Any) -> str:
        cfg = self.config
        if not isinstance(tb, TableBelief):
            return f"{tb!r} is not a TableBelief"
        highs = obs_highs(cfg)
        obs = tb.obs
        if not (isinstance(obs, tuple) and len(obs) == len(highs)
                and all(is_int(v) and 0 <= v <= hi for v, hi in zip(obs, highs))):
            return f"obs={obs!r} is not 8 ints within (food, water, cook, request, hand, ts, tr, tq) <= {highs}"
        sat = tb.sat
        if not (isinstance(sat, tuple) and len(sat) == cfg.sat_max + 1):
            return f"sat has {len(sat) if isinstance(sat, tuple) else sat!r} entries, not sat_max + 1 = {cfg.sat_max + 1}"
        if not all(is_real(p) and p >= 0.0 for p in sat):
            return f"sat={sat!r} holds a value that is not a finite probability"
        if abs(sum(sat) - 1.0) > 1e-9:
            return f"sat sums to {sum(sat)!r}, not 1"
        return ""

    def action_mask(self, belief: BeliefState) -> np.ndarray:
        return action_mask(self.config, belief.robot, [tb.obs for tb in belief.tables], self.table_model)

    def legal_actions(self, belief: BeliefState) -> list[int]:
        return [int(a) for a in np.flatnonzero(self.action_mask(belief))]

    def duration(self, belief: BeliefState, action: int) -> int:
        """Ticks the action takes (M6)."""
        kind, table = decode_action(self.config, action)
        if kind == Kind.GOTO:
            return goto_duration(self.config, belief.robot, self.config.table_positions[table])
        return 1

    # -- one table ---------------------------------------------------------------------
    def table_outcome(self, tb: TableBelief, tick: Tick, ticks: int, first_bonus: float = 0.0,
                      ask: bool = False) -> TableOutcome:
        """One table living ``ticks`` ticks under ``tick`` (M7), arrivals (M14) and ASK (M13) included.

        ``first_bonus`` is added to the first tick's reward (GOTO's -dist / 3).
        """
        model, rewards = self.table_model, []
        frontier: list[tuple[float, TableBelief]] = [(1.0, tb)]
        for k in range(ticks):
            total, nxt = (first_bonus if k == 0 else 0.0), []
            for p, b in frontier:
                tr = model.transition(b.obs, tick)
                total += p * expected_reward(b, tr)
                if self._arrivals_on:
                    nxt.extend(self._arrivals(p, propagate(b, tr)))
                else:
                    nxt.append((p, propagate(b, tr)))
            rewards.append(total)
            frontier = nxt
        if not ask:
            return TableOutcome(tuple(rewards), tuple((p, -1, b) for p, b in frontier))
        branches = []
        for p, b in frontier:
            for z, pz in reading_distribution(model, b.sat):
                if p * pz > 0.0:  # an underflowing branch has no weight to carry
                    branches.append((p * pz, z, TableBelief(b.obs, posterior(model, b.sat, z))))
        return TableOutcome(tuple(rewards), tuple(branches))

    def _arrivals(self, p: float, b: TableBelief) -> list[tuple[float, TableBelief]]:
        """The belief's branches at the end of a tick: a new party sits down or not (M14)."""
        seat = self.table_model.arrival_probability(b.obs)
        if seat == 0.0:
            return [(p, b)]
        if seat == 1.0:
            return [(p, self._new_party)]
        stays = [(p * (1.0 - seat), b)]
        return stays + [(p * seat, self._new_party)] if p * seat > 0.0 else stays

    def noop_outcome(self, tb: TableBelief, ticks: int) -> TableOutcome:
        return self.table_outcome(tb, Tick.NOOP, ticks)

    # -- the joint belief --------------------------------------------------------------
    def step(self, belief: BeliefState, action: int) -> BeliefStep:
        """Step the joint belief by a legal ``action`` (M7, B2): expected tick rewards and successors."""
        d, robot, per_table = self._per_table(belief, action)
        tick_rewards = tuple(sum(o.rewards[k] for o in per_table) for k in range(d))
        return BeliefStep(d, tick_rewards, tuple(_joint_branches(robot, per_table)))

    def filter(self, belief: BeliefState, action: int, robot: Cell, observations, reading: int = -1) -> BeliefState:
        """The successor of ``belief`` after ``action`` that explains what the robot observed: its
        cell, every table's observed variables and the ASK reading (B1, M12, M13). Table by table
        (B2), so it costs O(N) where the joint outcomes, with arrivals, number 2^N; ``ValueError``
        when no successor explains the observation."""
        _, after, per_table = self._per_table(belief, action)
        if tuple(robot) != after:
            raise ValueError(f"the robot observed itself at {tuple(robot)}, but action {action} leaves it at {after}")
        tables = []
        for i, (out, obs) in enumerate(zip(per_table, observations)):
            want = reading if any(z >= 0 for _, z, _ in out.branches) else -1
            match = next((b for _, z, b in out.branches if z == want and b.obs == tuple(obs)), None)
            if match is None:
                raise ValueError(f"table {i}'s observation {tuple(obs)} (reading {reading}) follows from none of "
                                 f"its successors after action {action}")
            tables.append(match)
        return BeliefState(after, tuple(tables))

    def _per_table(self, belief: BeliefState, action: int) -> tuple[int, Cell, list[TableOutcome]]:
        """The action's duration, the robot's cell after it, and every table's outcome (M6, M7)."""
        cfg = self.config
        kind, target = decode_action(cfg, action)
        d = self.duration(belief, action)
        per_table = []
        for i, tb in enumerate(belief.tables):
            if i == target:
                bonus = goto_reward(belief.robot, cfg.table_positions[i]) if kind == Kind.GOTO else 0.0
                per_table.append(self.table_outcome(tb, tick_of(kind), d, bonus, ask=kind == Kind.ASK))
            else:
                per_table.append(self.noop_outcome(tb, d))
        robot = cfg.table_positions[target] if kind == Kind.GOTO else belief.robot
        return d, robot, per_table


def _joint_branches(robot: Cell, per_table: list[TableOutcome]):
    """Product of independent per-table branches (B2); the reading comes from the ASKed table."""
    for combo in itertools.product(*(o.branches for o in per_table)):
        p, reading = 1.0, -1
        for q, z, _ in combo:
            p *= q
            reading = z if z >= 0 else reading
        if p > 0.0:  # a product that underflows has no weight to carry
            yield p, reading, BeliefState(robot, tuple(b for _, _, b in combo))

