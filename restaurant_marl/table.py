"""One table's rules: the tick (M8-M11), legality (M5), ASK readings (M13), arrivals (M14).

A table's state is a tuple of ints ``(sat, food, water, cook, request, hand, ts, tr, tq)``; its
observed part (M12) is the same tuple without ``sat``. Every observed variable evolves
deterministically and independently of ``sat``, so a tick splits into a cached deterministic
:class:`Transition` of the observed part and a small Markov kernel on ``sat`` (M8 mixes up, M10
shifts down). The true state and the exact belief (B1) both step through the same
``Transition``; this module is the one place those rules live. Every cost is linear in
``sat_max``: the kernel moves each sat to at most two others, the reward is a base by sat' plus
a bonus for a rise, and an ASK reading is one of at most three values.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .codes import Kind, Request, Tick
from .config import RestaurantConfig, check_config
from .rewards import LIFT_BONUS, serve_reward, waiting_penalty

__all__ = [
    "Transition", "TickReward", "TableModel", "InverseCDF", "EMPTY", "NEW_PARTY", "OBS_FIELDS", "STATE_FIELDS",
    "is_busy", "is_waiting", "can_serve", "obs_highs",
]

STATE_FIELDS = ("sat", "food", "water", "cook", "request", "hand", "ts", "tr", "tq")
OBS_FIELDS = STATE_FIELDS[1:]
FOOD, WATER, COOK, REQUEST, HAND, TS, TR, TQ = range(8)  # indices into an observed tuple
Obs = tuple[int, ...]

EMPTY: Obs = (0, 0, 0, int(Request.EMPTY), 0, 0, 0, 0)  # no party seated (M2)
NEW_PARTY: Obs = (0, 0, 0, int(Request.WANT_MENU), 1, 0, 0, 0)  # hand raised, all else 0 (M3)

_RAISES_SAT = (Tick.SERVE, Tick.FOOD_NOT_READY, Tick.BE_BACK)  # M8
_CACHE_LIMIT = 200_000  # entries per cache: a long episode with a huge time_max meets new states every tick


def obs_highs(config: RestaurantConfig) -> tuple[int, ...]:
    """The largest value of each observed variable, in ``OBS_FIELDS`` order (M2); all start at 0."""
    t = config.time_max
    return (3, 3, 2, len(Request) - 1, 1, t, t, t)


def is_busy(obs: Obs) -> bool:
    """Eating or drinking: food or water in {1, 2}."""
    return obs[FOOD] in (1, 2) or obs[WATER] in (1, 2)


def is_waiting(obs: Obs) -> bool:
    """Hand raised and not busy."""
    return obs[HAND] == 1 and not is_busy(obs)


def can_serve(obs: Obs) -> bool:
    """SERVE is legal (M5 via M9): a seated party whose request can be advanced now."""
    request = obs[REQUEST]
    if request == Request.WANT_FOOD:
        return obs[COOK] == 2
    if request == Request.WANT_BILL:
        return obs[FOOD] == 3 and obs[WATER] == 3
    return request != Request.EMPTY


class TickReward:
    """M11's reward of one tick as a function of ``(sat, sat')``: ``base[sat']``, plus
    ``lift[sat']`` when ``sat' > sat`` (the bonus of a communication that lifts sat')."""

    __slots__ = ("base", "lift")

    def __init__(self, base: tuple[float, ...], lift: tuple[float, ...]) -> None:
        self.base, self.lift = base, lift

    def __call__(self, sat: int, sat_after: int) -> float:
        reward = self.base[sat_after]
        return reward + self.lift[sat_after] if sat_after > sat else reward

    def __getitem__(self, sat: int) -> tuple[float, ...]:
        """The rewards of every sat' from pre-tick ``sat`` (``reward[sat][sat']``)."""
        return tuple(self(sat, s2) for s2 in range(len(self.base)))


class Transition(NamedTuple):
    """One tick from an observed state under one ``Tick``, for every possible ``sat``.

    ``moves[s]`` lists ``(s', p)``; ``reward(s, s')`` is the tick's reward (M11);
    ``expected[s]`` is the reward expected from pre-tick ``s``.
    """

    next_obs: Obs
    up: bool
    drop: int
    moves: tuple[tuple[tuple[int, float], ...], ...]
    reward: TickReward
    expected: tuple[float, ...]
    keeps_sat: bool  # no M8 and no M10 drop: the sat distribution is unchanged


class InverseCDF(NamedTuple):
    """Sampling one value from one uniform draw ``u``: the first ``values[k]`` with ``u < cum[k]``
    (``cum`` summed left to right), else ``fallback``. The scalar and the batched simulators both
    sample by these tables, so they turn the same draw into the same value."""

    cum: tuple[float, ...]
    values: tuple[int, ...]
    fallback: int

    def value(self, u: float) -> int:
        for c, v in zip(self.cum, self.values):
            if u < c:
                return v
        return self.fallback


def _inverse_cdf(probabilities, values=None) -> InverseCDF:
    """The table of a distribution; the fallback (float round-off) is the last value of positive mass."""
    values = tuple(range(len(probabilities))) if values is None else tuple(values)
    cum, acc = [], 0.0
    for p in probabilities:
        acc += p
        cum.append(acc)
    return InverseCDF(tuple(cum), values, max(v for v, p in zip(values, probabilities) if p > 0.0))


class TableModel:
    """The rules of one table under a config; caches transitions per (obs, tick).

    The cache is per instance (no global state) and holds the reachable observed states, which
    are few with the default counters; past ``_CACHE_LIMIT`` entries it starts over, so a long
    run with a huge ``time_max`` keeps bounded memory.
    """

    def __init__(self, config: RestaurantConfig) -> None:
        self.config = check_config("TableModel", config)
        self.n_sat = config.sat_max + 1
        self._p_up = tuple(
            config.p_up_very_unsatisfied if s == 0 else (0.0 if s == config.sat_max else config.p_up)
            for s in range(self.n_sat)
        )
        self._cache: dict[tuple[Obs, int], Transition] = {}
        self._moves_cache: dict[tuple[bool, int], tuple] = {}
        self._legal_cache: dict[tuple[Obs, bool], tuple[bool, ...]] = {}
        self._reward_cache: dict[tuple, TickReward] = {}
        self._readings = self._reading_table()
        self.initial_cdf = _inverse_cdf(config.initial_sat_distribution)
        self.reading_cdfs = tuple(_inverse_cdf([p for _, p in row], [z for z, _ in row]) for row in self._readings)

    # -- M9 + M10: the observed part -------------------------------------------------
    def _observed_tick(self, obs: Obs, tick: Tick) -> tuple[Obs, bool, int]:
        """Next observed state, whether M8 applies, and how far sat drops (M10)."""
        cfg = self.config
        food, water, cook, request, hand, ts, tr, tq = obs
        if request == Request.EMPTY:
            return obs, False, 0
        up = tick in _RAISES_SAT and hand == 1
        reset_tq = reset_ts = reset_tr = False
        if tick == Tick.SERVE:  # M9, by the pre-state request
            if request == Request.READY_TO_ORDER:
                cook, tr, reset_tr = 0, 0, True
            elif request == Request.WANT_FOOD:
                food, ts, reset_ts = 1, 0, True
            elif request == Request.WANT_DRINKS:
                water, ts, reset_ts = 1, 0, True
            elif request == Request.CASH_COLLECTED:
                hand = 0
            elif request == Request.NEEDS_CLEANING:
                return EMPTY, up, 0
            request += 1
            tq, reset_tq = 0, True
        time_max, drop = cfg.time_max, 0
        busy = food in (1, 2) or water in (1, 2)
        if hand == 1 and not busy and not reset_tq and tq < time_max:  # M10 waiting
            q = cfg.sat_max + 1 if request == Request.WANT_FOOD else cfg.sat_max
            drop = self._levels(tq, q)
            tq += 1
        if busy and not reset_ts and ts < time_max:  # M10 eating / drinking
            grow = self._levels(ts, 3)
            ts += 1
            food = min(3, food + grow) if food in (1, 2) else food
            water = min(3, water + grow) if water in (1, 2) else water
        if request == Request.WANT_FOOD:  # M10 cooking
            if cook == 2 and not reset_tr and tr < time_max:
                tr += 1
            cook = min(2, (tq * 3) // time_max)
        return (food, water, cook, request, hand, ts, tr, tq), up, drop

    def _levels(self, counter: int, q: int) -> int:
        """Steps taken when ``counter`` advances by one: integer thresholds (spec)."""
        time_max = self.config.time_max
        grown = ((counter + 1) * q) // time_max - (counter * q) // time_max
        return min(grown, 1) if self.config.level_drop == "once" else grown

    # -- M8 + M10 on sat, and M11 -----------------------------------------------------
    def _moves(self, up: bool, drop: int) -> tuple[tuple[tuple[int, float], ...], ...]:
        found = self._moves_cache.get((up, drop))
        if found is None:
            found = self._moves_cache[(up, drop)] = self._build_moves(up, drop)
        return found

    def _build_moves(self, up: bool, drop: int) -> tuple[tuple[tuple[int, float], ...], ...]:
        rows = []
        for s in range(self.n_sat):
            p = self._p_up[s] if up else 0.0
            outcomes = [(max(0, s - drop), 1.0 - p)]
            if p > 0.0:
                outcomes.append((max(0, s + 1 - drop), p))
            rows.append(tuple((s2, q) for s2, q in outcomes if q > 0.0))
        return tuple(rows)

    def _rewards(self, obs: Obs, tick: Tick) -> TickReward:
        """The tick's reward (M11); it depends on obs only through waiting and t."""
        cfg = self.config
        if obs[REQUEST] == Request.EMPTY or (tick == Tick.TRAVEL and not cfg.goto_accrues_wait_penalty):
            key = ("zero",)
        elif tick == Tick.SERVE:
            key = ("serve",)
        else:
            key = ("wait", is_waiting(obs), min(obs[TQ], cfg.penalty_time_cap))
        found = self._reward_cache.get(key)
        if found is None:
            found = self._reward_cache[key] = self._build_reward(key)
        return found

    def _build_reward(self, key: tuple) -> TickReward:
        """M11 by sat': SERVE's reward; otherwise the waiting penalty for sat' below the bases'
        length, and the lift bonus at or above it."""
        cfg, sats = self.config, range(self.n_sat)
        zeros = (0.0,) * self.n_sat
        if key[0] == "zero":
            return TickReward(zeros, zeros)
        if key[0] == "serve":
            return TickReward(tuple(serve_reward(cfg.sat_max, s2) for s2 in sats), zeros)
        _, waiting, t = key
        low = len(cfg.penalty_bases)
        base = tuple(waiting_penalty(cfg.penalty_bases[s2], t) if waiting and s2 < low else 0.0 for s2 in sats)
        return TickReward(base, tuple(LIFT_BONUS if s2 >= low else 0.0 for s2 in sats))

    def transition(self, obs: Obs, tick: Tick | int) -> Transition:
        """The (cached) tick of a table in observed state ``obs`` under ``tick``."""
        key = (obs, tick)
        found = self._cache.get(key)
        if found is not None:
            return found
        tick = Tick(tick)
        next_obs, up, drop = self._observed_tick(obs, tick)
        moves = self._moves(up, drop)
        reward = self._rewards(obs, tick)
        expected = tuple(sum(p * reward(s, s2) for s2, p in moves[s]) for s in range(self.n_sat))
        keeps_sat = drop == 0 and not (up and any(self._p_up))
        found = Transition(next_obs, up, drop, moves, reward, expected, keeps_sat)
        if len(self._cache) >= _CACHE_LIMIT:
            self._cache.clear()
        self._cache[key] = found
        return found

    # -- the true state ----------------------------------------------------------------
    def sample_sat(self, sat: int, tr: Transition, rng: np.random.Generator) -> int:
        """Draw sat' for a true ``sat`` (M8 is a tick's only stochastic rule)."""
        if tr.up and self._p_up[sat] > 0.0:
            sat = sat + 1 if rng.random() < self._p_up[sat] else sat
        return max(0, sat - tr.drop)

    @property
    def p_up(self) -> tuple[float, ...]:
        """M8's chance that a raising tick lifts sat, per pre-tick sat."""
        return self._p_up

    def sample_initial_sat(self, rng: np.random.Generator) -> int:
        """A new party's sat drawn from ``initial_satisfaction`` (M3), by ``initial_cdf``."""
        return self.initial_cdf.value(rng.random())

    def tick_distribution(self, state: tuple[int, ...], tick: Tick | int) -> list[tuple[float, tuple[int, ...], float]]:
        """Exact outcomes ``(probability, next state, reward)`` of one tick of one table, M14 included."""
        sat, obs = state[0], tuple(state[1:])
        tr = self.transition(obs, tick)
        seat = self.arrival_probability(tr.next_obs)
        outcomes = []
        for s2, p in tr.moves[sat]:
            reward = tr.reward(sat, s2)
            if seat > 0.0:
                outcomes.append((p * (1.0 - seat), (s2,) + tr.next_obs, reward))
                outcomes.extend((p * seat * q, (s0,) + NEW_PARTY, reward)
                                for s0, q in enumerate(self.config.initial_sat_distribution) if q > 0.0)
            else:
                outcomes.append((p, (s2,) + tr.next_obs, reward))
        return [o for o in outcomes if o[0] > 0.0]

    # -- M14 ---------------------------------------------------------------------------
    def arrival_probability(self, obs: Obs) -> float:
        """The chance that a new party (M3) sits at this table at the end of a tick (M14)."""
        return self.config.arrival_prob if obs[REQUEST] == Request.EMPTY else 0.0

    def sample_arrivals(self, observations: list[Obs], rng: np.random.Generator) -> list[tuple[int, int]]:
        """``(table, sat)`` of every new party that sits down at the end of this tick (M14, M3):
        per empty table in index order, one draw, then the party's sat when it comes."""
        p, empty = self.config.arrival_prob, Request.EMPTY
        if p == 0.0:
            return []
        return [(i, self.sample_initial_sat(rng)) for i, obs in enumerate(observations)
                if obs[REQUEST] == empty and rng.random() < p]

    # -- M13 ---------------------------------------------------------------------------
    def _reading_table(self) -> tuple[tuple[tuple[int, float], ...], ...]:
        """Per true sat s: ``(z, P(z | s))`` for the readings of positive probability, z ascending (M13)."""
        n, acc = self.n_sat, self.config.ask_accuracy
        table = []
        for s in range(n):
            neighbours = [z for z in (s - 1, s + 1) if 0 <= z < n]
            row = {s: acc, **{z: (1.0 - acc) / len(neighbours) for z in neighbours}}
            table.append(tuple((z, p) for z, p in sorted(row.items()) if p > 0.0))
        return tuple(table)

    def readings(self, sat: int) -> tuple[tuple[int, float], ...]:
        """The ASK readings of a true ``sat`` and their probabilities (M13)."""
        return self._readings[sat]

    def reading_likelihood(self, z: int, sat: int) -> float:
        """``P(reading z | sat)`` (M13)."""
        return next((p for r, p in self._readings[sat] if r == z), 0.0)

    def sample_reading(self, sat: int, rng: np.random.Generator) -> int:
        """An ASK reading of a true ``sat`` (M13), by ``reading_cdfs[sat]``."""
        return self.reading_cdfs[sat].value(rng.random())

    # -- M5 ----------------------------------------------------------------------------
    def legal_kinds(self, obs: Obs, robot_here: bool) -> tuple[bool, ...]:
        """Legality of every kind on this table, in index order (cached)."""
        key = (obs, robot_here)
        found = self._legal_cache.get(key)
        if found is None:
            found = tuple(self.legal(obs, k, robot_here) for k in range(self.config.n_kinds))
            if len(self._legal_cache) >= _CACHE_LIMIT:
                self._legal_cache.clear()
            self._legal_cache[key] = found
        return found

    @staticmethod
    def legal(obs: Obs, kind: int, robot_here: bool) -> bool:
        """Whether per-table action ``kind`` (``Kind`` value) is legal (M5)."""
        if kind == Kind.GOTO:
            return not robot_here and obs[REQUEST] != Request.EMPTY
        if not robot_here:
            return False
        if kind == Kind.SERVE:
            return can_serve(obs)
        if kind == Kind.FOOD_NOT_READY:
            return obs[REQUEST] == Request.WANT_FOOD and obs[COOK] < 2
        return obs[HAND] == 1  # BE_BACK, ASK
