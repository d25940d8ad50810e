"""B restaurants stepped at once with numpy: the coordinator's joint step (M6-M15), batched.

State, for B envs of N tables and R robots (R = 1 today):

| array | shape | content |
|---|---|---|
| ``obs_id`` | (B, N) | each table's observed state, an id into :class:`TableArrays` (M12) |
| ``sat`` | (B, N) | the hidden satisfactions |
| ``robot`` | (B, R) | each robot's place: 0 the start cell, 1 + i table i's cell (M1) |
| ``tick`` | (B,) | ticks elapsed |
| ``readings`` | (B, N) | the last decision's ASK readings, -1 where none (M13) |
| ``belief`` | (B, N, sat_max + 1) | the exact sat distributions (B1), only with ``with_belief`` |

The rules are the scalar ones, read off the same :class:`~restaurant_marl.table.TableModel`
(:mod:`restaurant_marl.batch_tables`); the robot's travel (M6, M11) is :mod:`restaurant_marl.robot`'s
array form of the same integer formula. Randomness follows the scalar coordinator draw
for draw: env b has its own generator, and every draw it makes (initial sats, M8 rises, M14
arrivals, M13 readings) is taken in the coordinator's order, so env b given the generator of a
coordinator replays that coordinator's trajectory exactly, bit for bit.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from .actions import IllegalActionError, illegal_reason, raise_illegal
from .batch_tables import TableArrays, cdf_arrays, sample_cdf
from .codes import Kind, tick_of
from .config import RestaurantConfig, check_config
from .robot import goto_durations, goto_rewards
from .table import TableModel
from .validate import check_flag, check_int, check_seed, fail

__all__ = ["BatchSimulator", "BatchResult", "UniformStreams", "MAX_TICKS_PER_DECISION", "MAX_TABLE_SLOTS"]

MAX_TICKS_PER_DECISION = 3  # M6: a GOTO lasts 1 to 3 ticks, every other action 1
MAX_TABLE_SLOTS = 10**8  # n_envs * n_tables: about 100 bytes each in the state and observation arrays
_TICK_OF_KIND = np.array([int(tick_of(Kind(k))) for k in range(len(Kind))], dtype=np.int64)


class BatchResult(NamedTuple):
    """One decision of each stepped env (rows in the order of ``rows``), as :class:`StepResult`."""

    reward: np.ndarray  # (m,)
    table_rewards: np.ndarray  # (m, N)
    tick_rewards: np.ndarray  # (m, 3): tick k's total, 0 past the decision's length
    ticks: np.ndarray  # (m,)
    terminated: np.ndarray
    truncated: np.ndarray
    reading: np.ndarray  # (m,): the ASK reading, -1 without ASK
    action: np.ndarray  # (m,): the action applied (NOOP for an illegal one, M15)
    illegal: np.ndarray


class UniformStreams:
    """Env b's uniform draws, in the order its generator makes them, buffered ``width`` at a time.

    ``Generator.random(n)`` yields the same doubles as n calls of ``random()``, so taking draws
    from the buffer is drawing from the generator one by one, as the scalar coordinator does.
    Any object with ``random(size)`` serves as a generator (tests inject scripted draws).
    """

    def __init__(self, n_envs: int, width: int) -> None:
        self.width = width
        self.generators: list = [None] * n_envs
        self.buffer = np.zeros((n_envs, width))
        self.cursor = np.full(n_envs, width, dtype=np.int64)

    def set(self, env: int, generator) -> None:
        """Env ``env`` draws from ``generator`` from now on (its buffer is dropped)."""
        self.generators[env] = generator
        self.cursor[env] = self.width

    def _reserve(self, rows: np.ndarray, counts: np.ndarray) -> None:
        for b in rows[self.cursor[rows] + counts > self.width]:
            left = self.buffer[b, self.cursor[b]:]
            fresh = np.asarray(self.generators[b].random(self.width - len(left)), dtype=np.float64)
            self.buffer[b] = np.concatenate([left, fresh])
            self.cursor[b] = 0

    def take(self, rows: np.ndarray, need: np.ndarray) -> np.ndarray:
        """One draw for every True of ``need`` (m, k), row by row, left to right; other entries
        are filler."""
        counts = need.sum(axis=1)
        self._reserve(rows, counts)
        start = self.cursor[rows]
        position = np.minimum(start[:, None] + np.cumsum(need, axis=1) - need, self.width - 1)
        self.cursor[rows] = start + counts
        return self.buffer[rows[:, None], position]

    def take_one(self, rows: np.ndarray) -> np.ndarray:
        """One draw for each of ``rows`` (distinct envs)."""
        self._reserve(rows, np.ones(len(rows), dtype=np.int64))
        u = self.buffer[rows, self.cursor[rows]]
        self.cursor[rows] += 1
        return u


class BatchSimulator:
    """``reset`` and ``step`` on any subset of B envs; every argument and result is an array."""

    def __init__(self, config: RestaurantConfig, n_envs: int, with_belief: bool = False) -> None:
        self.config = cfg = check_config("BatchSimulator", config)
        n_envs = check_int("BatchSimulator", "n_envs", n_envs, 1)
        if n_envs * cfg.n_tables > MAX_TABLE_SLOTS:
            fail("BatchSimulator", "n_envs", n_envs, f"at most {MAX_TABLE_SLOTS // cfg.n_tables} with n_tables="
                 f"{cfg.n_tables}: n_envs * n_tables <= {MAX_TABLE_SLOTS} (about 100 bytes each)")
        self.n_envs, self.n_robots = n_envs, 1
        self.with_belief = check_flag("BatchSimulator", "with_belief", with_belief)
        self.started = np.zeros(n_envs, dtype=bool)
        self.model = TableModel(cfg)
        self.tables = TableArrays(self.model)
        n, self.n_sat = cfg.n_tables, cfg.sat_max + 1
        self.places = np.array((cfg.robot_start,) + cfg.table_positions, dtype=np.int64)
        self.start_here = (self.places[1:] == self.places[0]).all(axis=1)  # a table at the door's cell
        self.initial = cdf_arrays((self.model.initial_cdf,))
        self.readings_cdf = cdf_arrays(self.model.reading_cdfs)
        self.likelihood = np.array([[self.model.reading_likelihood(z, s) for s in range(self.n_sat)]
                                    for z in range(self.n_sat)])
        self.new_belief = np.array(cfg.initial_sat_distribution, dtype=np.float64)
        self.streams = UniformStreams(n_envs, max(256, 4 * n))
        self.obs_id = np.full((n_envs, n), self.tables.new_party_id, dtype=np.int64)
        self.sat = np.zeros((n_envs, n), dtype=np.int64)
        self.robot = np.zeros((n_envs, self.n_robots), dtype=np.int64)
        self.tick = np.zeros(n_envs, dtype=np.int64)
        self.readings = np.full((n_envs, n), -1, dtype=np.int64)
        self.belief = np.zeros((n_envs, n, self.n_sat)) if with_belief else None
        self.mask = np.zeros((n_envs, cfg.n_actions), dtype=np.int8)

    # -- episodes ----------------------------------------------------------------------
    def reset(self, rows: np.ndarray, seeds: Sequence[int | None] | None = None) -> None:
        """Start episodes in ``rows`` (M3). A seed re-seeds that env's generator
        (``np.random.default_rng(seed)``, as ``Coordinator.reset``); None carries it on."""
        rows = self._rows(rows)
        if seeds is not None and (not isinstance(seeds, Sequence) or len(seeds) != len(rows)):
            fail("BatchSimulator.reset", "seeds", seeds, f"None or one seed (None or an int >= 0) per row ({len(rows)})")
        seeds = [check_seed("BatchSimulator.reset", s) for s in seeds] if seeds is not None else None
        for k, b in enumerate(rows):
            seed = None if seeds is None else seeds[k]
            if seed is not None or self.streams.generators[b] is None:
                self.streams.set(int(b), np.random.default_rng(seed))
        n = self.config.n_tables
        u = self.streams.take(rows, np.ones((len(rows), n), dtype=bool))
        self.sat[rows] = self._initial_sats(u.ravel()).reshape(len(rows), n)
        self.obs_id[rows] = self.tables.new_party_id
        self.robot[rows] = 0
        self.tick[rows] = 0
        self.readings[rows] = -1
        if self.with_belief:
            self.belief[rows] = self.new_belief
        self.started[rows] = True
        self._update_mask(rows)

    def _rows(self, rows) -> np.ndarray:
        """Env indices: distinct ints in [0, n_envs), as an int64 vector."""
        array = np.asarray(rows)
        if array.ndim != 1 or not (np.issubdtype(array.dtype, np.integer) or array.size == 0):
            fail("BatchSimulator", "rows", rows, "a 1-D array of env indices (ints)")
        array = array.astype(np.int64)
        if array.size and (array.min() < 0 or array.max() >= self.n_envs or len(np.unique(array)) != len(array)):
            fail("BatchSimulator", "rows", rows, f"distinct env indices in [0, {self.n_envs - 1}]")
        return array

    def _initial_sats(self, u: np.ndarray) -> np.ndarray:
        cum, values, fallback = self.initial
        return sample_cdf(np.broadcast_to(cum, (len(u), cum.shape[1])),
                          np.broadcast_to(values, (len(u), values.shape[1])), fallback[0], u)

    def _update_mask(self, rows: np.ndarray) -> None:
        """M5's legal actions; NOOP always."""
        legal = self.tables.legal[self.obs_id[rows], self._here(rows).astype(np.int64)]
        self.mask[rows, 0] = 1
        self.mask[rows, 1:] = legal.reshape(len(rows), self.config.n_actions - 1)

    def _here(self, rows: np.ndarray) -> np.ndarray:
        """(m, N): the robot stands at table i's cell (place 1 + i, or the door where a table is)."""
        place = self.robot[rows, 0]
        return (place[:, None] == np.arange(1, self.config.n_tables + 1)) | ((place == 0)[:, None] & self.start_here)

    def observations(self, b: int) -> list[tuple[int, ...]]:
        """Env b's tables' observed variables, as ``Coordinator.observations``."""
        return [tuple(int(v) for v in self.tables.obs[i]) for i in self.obs_id[b]]

    def robot_cell(self, b: int) -> tuple[int, int]:
        x, y = self.places[self.robot[b, 0]]
        return int(x), int(y)

    # -- the joint step ----------------------------------------------------------------
    def step(self, actions: np.ndarray, rows: np.ndarray) -> BatchResult:
        """One decision of each env in ``rows`` (``actions[k]`` for env ``rows[k]``), M6-M15."""
        cfg = self.config
        rows = self._rows(rows)
        actions = np.asarray(actions)
        if actions.shape != rows.shape or not (np.issubdtype(actions.dtype, np.integer) or actions.size == 0):
            fail("BatchSimulator.step", "actions", actions, f"one int action per row: shape {rows.shape}")
        if not self.started[rows].all():
            raise RuntimeError(f"BatchSimulator.step: env(s) {rows[~self.started[rows]][:5].tolist()} were never "
                               "reset: call reset() first")
        actions = actions.astype(np.int64)
        m = len(rows)
        inside = (actions >= 0) & (actions < cfg.n_actions)
        legal = inside & (self.mask[rows, np.where(inside, actions, 0)] == 1)
        illegal = ~legal
        if cfg.illegal_action == "raise" and illegal.any():
            self._raise(rows, actions, int(np.flatnonzero(illegal)[0]))
        act = np.where(legal, actions, 0)
        acting = np.flatnonzero(act != 0)
        kind = (act - 1) % cfg.n_kinds
        target = (act - 1) // cfg.n_kinds
        codes = np.zeros((m, cfg.n_tables), dtype=np.int64)  # Tick.NOOP for every table
        codes[acting, target[acting]] = _TICK_OF_KIND[kind[acting]]
        goto = np.flatnonzero((act != 0) & (kind == Kind.GOTO))
        place = self.robot[rows, 0]
        ticks = np.ones(m, dtype=np.int64)
        cells, targets = self.places[place[goto]], self.places[1 + target[goto]]
        ticks[goto] = goto_durations(cfg, cells, targets)
        table_rewards = np.zeros((m, cfg.n_tables))
        tick_rewards = np.zeros((m, MAX_TICKS_PER_DECISION))
        for k in range(int(ticks.max(initial=1))):
            live = np.flatnonzero(ticks > k)
            r = self._tick_all(rows[live], codes[live])
            table_rewards[live] += r
            tick_rewards[live, k] = np.cumsum(r, axis=1)[:, -1]
        bonus = goto_rewards(cells, targets)  # the trip's cost, in its first tick (M7, M11)
        table_rewards[goto, target[goto]] += bonus
        tick_rewards[goto, 0] += bonus
        tick_rewards[illegal, 0] += cfg.illegal_reward
        self.readings[rows] = -1
        reading = np.full(m, -1, dtype=np.int64)
        ask = np.flatnonzero((act != 0) & (kind == Kind.ASK))
        if ask.size:
            reading[ask] = self._ask(rows[ask], target[ask])
        self.robot[rows[goto], 0] = target[goto] + 1
        self.tick[rows] += ticks
        terminated = (cfg.arrival_prob == 0.0) & self.tables.empty[self.obs_id[rows]].all(axis=1)
        truncated = ~terminated & (self.tick[rows] >= cfg.max_ticks)
        reward = np.cumsum(table_rewards, axis=1)[:, -1] + np.where(illegal, cfg.illegal_reward, 0.0)
        self._update_mask(rows)
        return BatchResult(reward, table_rewards, tick_rewards, ticks, terminated, truncated, reading, act, illegal)

    def _raise(self, rows: np.ndarray, actions: np.ndarray, k: int) -> None:
        """M15's ``"raise"``: the scalar message, naming the env."""
        b, action = int(rows[k]), int(actions[k])
        reason = illegal_reason(self.config, self.robot_cell(b), self.observations(b), action, self.model)
        try:
            raise_illegal(self.config, action, reason, self.mask[b])
        except IllegalActionError as error:
            raise IllegalActionError(f"env {b}: {error}") from None

    def _tick_all(self, rows: np.ndarray, codes: np.ndarray) -> np.ndarray:
        """One tick of every table of ``rows`` (M8-M11), then arrivals (M14): the rewards (m, N)."""
        tables = self.tables
        ids = self.obs_id[rows]
        tables.ensure(ids)
        sat = self.sat[rows]
        p_up = tables.p_up[sat]
        need = tables.up[ids, codes] & (p_up > 0.0)
        rise = need & (self.streams.take(rows, need) < p_up) if need.any() else need
        sat2 = np.maximum(sat + rise - tables.drop[ids, codes], 0)
        rid = tables.reward_id[ids, codes]
        base = tables.bases[rid, sat2]
        reward = np.where(sat2 > sat, base + tables.lifts[rid, sat2], base)
        if self.with_belief:
            self.belief[rows] = self._propagate(self.belief[rows], tables.kernel_id[ids, codes])
        self.sat[rows] = sat2
        self.obs_id[rows] = tables.next[ids, codes]
        if self.config.arrival_prob > 0.0:
            self._arrivals(rows)
        return reward

    def _propagate(self, belief: np.ndarray, kernel: np.ndarray) -> np.ndarray:
        """``belief.propagate`` for every table: the same products added in the same order."""
        dest, prob = self.tables.kernel_dest[kernel], self.tables.kernel_p[kernel]
        out = np.zeros_like(belief)
        lead = np.indices(belief.shape[:-1])
        for s in range(self.n_sat):
            for j in range(2):
                out[lead[0], lead[1], dest[..., s, j]] += belief[..., s] * prob[..., s, j]
        return out

    def _arrivals(self, rows: np.ndarray) -> None:
        """M14 then M3, per empty table in index order: a draw, and a new party's sat on a seat."""
        p, tables = self.config.arrival_prob, self.tables
        for i in range(self.config.n_tables):
            empty = rows[tables.empty[self.obs_id[rows, i]]]
            if not empty.size:
                continue
            seated = empty[self.streams.take_one(empty) < p]
            if seated.size:
                self.sat[seated, i] = self._initial_sats(self.streams.take_one(seated))
                self.obs_id[seated, i] = tables.new_party_id
                if self.with_belief:
                    self.belief[seated, i] = self.new_belief

    def _ask(self, rows: np.ndarray, target: np.ndarray) -> np.ndarray:
        """M13's reading of each target table, and Bayes' correction of its belief (B1)."""
        sat = self.sat[rows, target]
        cum, values, fallback = self.readings_cdf
        z = sample_cdf(cum[sat], values[sat], fallback[sat], self.streams.take_one(rows))
        self.readings[rows, target] = z
        if self.with_belief:
            joint = self.likelihood[z] * self.belief[rows, target]
            self.belief[rows, target] = joint / np.cumsum(joint, axis=1)[:, -1:]
        return z
