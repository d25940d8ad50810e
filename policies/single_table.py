"""One table as a small MDP with its hidden satisfaction revealed, and a price on the robot's time.

Two relaxations make a table's value cheap and optimistic, hence an upper bound:

- *Sat revealed*: a policy that knows the table's true satisfaction can do everything one that
  only knows the belief can (an information relaxation), so ``sum_s b(s) V(o, s)`` bounds the
  belief's value. The states are then the reachable (observed state, sat) pairs, a few thousand
  at the default config, and a value is a backward induction vectorized over all of them.
- *A dedicated robot at a price*: the table gets its own robot, which pays ``price`` for every
  tick it spends on the table (a trip's ticks and each local action; NOOP and leaving are free),
  may leave (a tick under NOOP while it walks elsewhere) and come back from any cell at the
  cheapest trip per duration, and arrives the first time no sooner than the direct trip from
  where it is (M6). Leaving matters: a trip's ticks earn no waiting penalty (M11), so going and
  coming back can beat waiting at the table. Every joint plan spends at most one robot
  tick per tick, so for every ``price >= 0`` the optimal joint value is at most
  ``sum_i V_i(price) + price * sum_{t<T} gamma**t`` (Lagrangian duality; docs/planners.md).

The induction runs for a vector of prices at once. A trip longer than the ticks left counts the
ticks that fit (a real episode's last GOTO may run past ``max_ticks``), so the bound holds for the
horizon-``T`` value of M7 and for a real episode's first ``T`` ticks alike.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from restaurant_marl import RestaurantConfig, TableModel, Tick
from restaurant_marl.table import EMPTY, NEW_PARTY

__all__ = ["TableStates", "TableMDP", "Values", "ActionValues", "MODES"]

MODES = 5  # robot here (0), or away with the first arrival at least w = 0 .. 3 ticks off (1 + w)
HERE = 0
_LOCAL = (Tick.SERVE, Tick.FOOD_NOT_READY, Tick.BE_BACK)  # ASK is dominated once sat is known
_TICKS = (Tick.NOOP, Tick.TRAVEL) + _LOCAL


class TableStates:
    """The observed states a table can reach from a new party (M3), or from given ``roots``, and
    every tick's arrays.

    With ``depth``, only the states within ``depth`` ticks of ``roots`` (and of a new party, with
    arrivals), plus a *sink*: a zero-reward state that every tick leading further goes to. An
    induction over ``h`` ticks is then exact at every state within ``depth - h`` ticks of a root.

    For tick kind ``k``: ``nxt[k]`` the next observed state's index, ``low[k]`` / ``high[k]`` the
    next sat without / with M8's rise, ``rise[k]`` its probability, ``reward[k]`` the tick's expected
    reward (M11) per (state, sat); ``legal[k]`` (local kinds) whether the robot here may act (M5).
    """

    def __init__(self, config: RestaurantConfig, model: TableModel | None = None,
                 roots: tuple[tuple[int, ...], ...] | None = None, depth: int | None = None) -> None:
        self.config = config
        model = model or TableModel(config)
        if roots is None:
            roots = ()
        roots = (NEW_PARTY, EMPTY) + tuple(roots) if depth is None or config.arrival_prob > 0 else tuple(roots)
        self.obs, self.depth = self._reachable(model, roots, depth)
        self.index = {o: i for i, o in enumerate(self.obs)}
        self.n, self.n_sat = len(self.obs) + (depth is not None), config.sat_max + 1
        self.sink = len(self.obs) if depth is not None else None
        self.empty = self.index.get(EMPTY)
        self.new_party = self.index.get(NEW_PARTY)
        self.seated = np.array([o != EMPTY for o in self.obs] + [False] * (depth is not None))
        self.nxt, self.low, self.high, self.rise, self.reward, self.legal = {}, {}, {}, {}, {}, {}
        self._flat_low: dict[Tick, np.ndarray] = {}
        self._flat_high: dict[Tick, np.ndarray] = {}
        for tick in _TICKS:
            self._tick_arrays(model, tick)

    @staticmethod
    def _reachable(model: TableModel, roots: tuple[tuple[int, ...], ...],
                   depth: int | None) -> tuple[list[tuple[int, ...]], np.ndarray]:
        """Every observed state some tick sequence reaches from ``roots`` (within ``depth`` ticks
        if given), in a fixed order, and the fewest ticks each takes."""
        seen = dict.fromkeys(roots, 0)
        frontier, ticks = list(seen), 0
        while frontier and (depth is None or ticks < depth):
            ticks += 1
            nxt = []
            for o in frontier:
                for tick in _TICKS:
                    o2 = model.transition(o, tick).next_obs
                    if o2 not in seen:
                        seen[o2] = ticks
                        nxt.append(o2)
            frontier = nxt
        return list(seen), np.array(list(seen.values()), dtype=np.intp)

    def _tick_arrays(self, model: TableModel, tick: Tick) -> None:
        n, n_sat, sats = self.n, self.n_sat, np.arange(self.n_sat)
        nxt = np.full(n, n - 1, dtype=np.intp)  # the sink, if any, stays put with sat unchanged
        low, high = np.tile(sats, (n, 1)), np.tile(sats, (n, 1))
        rise, reward = np.zeros((n, n_sat)), np.zeros((n, n_sat))
        sink = self.sink
        for i, o in enumerate(self.obs):
            tr = model.transition(o, tick)
            nxt[i] = self.index.get(tr.next_obs, sink)
            for s in sats:
                moves = tr.moves[s]
                low[i, s] = high[i, s] = moves[0][0]
                if len(moves) > 1:
                    high[i, s], rise[i, s] = moves[1][0], moves[1][1]
                reward[i, s] = tr.expected[s]
        self.nxt[tick], self.low[tick], self.high[tick], self.rise[tick] = nxt, low, high, rise
        self.reward[tick] = reward
        self._flat_low[tick] = nxt[:, None] * n_sat + low  # one gather from a flat (state, sat) axis
        self._flat_high[tick] = nxt[:, None] * n_sat + high
        if tick in _LOCAL:
            legal = [model.legal_kinds(o, True)[int(tick)] for o in self.obs]
            self.legal[tick] = np.array(legal + [False] * (sink is not None))

    def expect(self, tick: Tick, values: np.ndarray) -> np.ndarray:
        """``E[values(o', s')]`` after one tick from every (o, s) (M8, M10), for values of shape
        ``(..., n, n_sat)`` taken after the tick's arrivals (see ``arrive``)."""
        flat = values.reshape(values.shape[:-2] + (-1,))
        low, high = flat[..., self._flat_low[tick]], flat[..., self._flat_high[tick]]
        return low + self.rise[tick] * (high - low)

    def arrive(self, values: np.ndarray) -> np.ndarray:
        """Values at the end of a tick, before arrivals, from values after them (M14): an empty
        table is seated by a new party with ``arrival_prob``."""
        p = self.config.arrival_prob
        if p == 0.0 or self.empty is None:
            return values
        party = values[..., self.new_party, :] @ np.asarray(self.config.initial_sat_distribution)
        out = values.copy()
        out[..., self.empty, :] = (1.0 - p) * values[..., self.empty, :] + p * party[..., None]
        return out


class Values(NamedTuple):
    """``value[price, mode, state, sat]`` of one table over ``ticks`` ticks, per price."""

    prices: np.ndarray
    ticks: int
    value: np.ndarray


class ActionValues(NamedTuple):
    """The relaxed Q-value of each first move with ``ticks`` ticks left, per ``[price, state, sat]``.

    ``local[k]``: the k-th local kind (SERVE, FOOD_NOT_READY, BE_BACK; -inf where M5 forbids it);
    ``stay``: NOOP with the robot here. For each fixed trip ``trips[k] = (duration, travel
    reward)`` of a robot elsewhere: ``go[k]``, taking it now (-inf to an empty table, M5);
    ``wait[k]``, NOOP with the robot staying where it is, the same trip open later. ``alone``
    (per ``[state, sat]``): the table left alone for good, free of any price.
    """

    prices: np.ndarray
    ticks: int
    trips: tuple[tuple[int, float], ...]
    local: np.ndarray
    stay: np.ndarray
    wait: np.ndarray
    go: np.ndarray
    alone: np.ndarray


class TableMDP:
    """One table's relaxed problem (see the module docstring) for one set of return trips.

    ``options`` are ``(duration, travel reward)`` pairs: the cheapest trip to this table per
    duration from any cell the robot may stand on (``policies.layout.Layout.options``).
    """

    def __init__(self, states: TableStates, options: tuple[tuple[int, float], ...], discount: float,
                 can_leave: bool = True) -> None:
        self.states, self.options, self.discount = states, tuple(options), discount
        self.can_leave = can_leave  # False with one table: GOTO needs another table to go to (M5)
        self._trips = {d: self._trip(d) for d, _ in self.options}

    def _trip(self, ticks: int) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """Where ``ticks`` TRAVEL ticks lead every (o, s) (deterministic: travel never raises sat)
        and each tick's reward on the way (M11: 0, or NOOP's with goto_accrues_wait_penalty)."""
        st, n_sat = self.states, self.states.n_sat
        obs = np.arange(st.n)
        sat = np.broadcast_to(np.arange(n_sat), (st.n, n_sat)).copy()
        rewards = []
        for _ in range(ticks):
            rewards.append(np.take_along_axis(st.reward[Tick.TRAVEL][obs], sat, axis=1))
            sat = np.take_along_axis(st.low[Tick.TRAVEL][obs], sat, axis=1)
            obs = st.nxt[Tick.TRAVEL][obs]
        return obs, sat, rewards

    def values(self, prices: np.ndarray, ticks: int) -> Values:
        """Backward induction over ``ticks`` ticks for every price at once (the module docstring).
        Only "here" and "away" (wait 0) run through every tick; the first-arrival waits 1 .. 3 are
        needed only at the last, and come from the layers before it."""
        st = self.states
        prices = np.asarray(prices, dtype=np.float64)
        if prices.ndim == 1:  # one price for every tick
            prices = np.repeat(prices[:, None], max(ticks, 1), axis=1)
        layers = [np.zeros((len(prices), 2, st.n, st.n_sat))]  # layers[-k]: k - 1 fewer ticks left
        for left in range(1, ticks + 1):
            layers.append(self._layer(layers, left, prices[:, ticks - left:], waits=(0,)))
            layers = layers[-4:]  # a trip lands at most 3 ticks later
        last = (self._layer(layers[:-1], ticks, prices, waits=(1, 2, 3)) if ticks
                else np.zeros_like(layers[-1]))
        return Values(prices, ticks, np.concatenate([layers[-1], last[:, 1:]], axis=1))

    def action_values(self, prices: np.ndarray, ticks: int, trips: tuple[tuple[int, float], ...]) -> ActionValues:
        """The first move's Q-values over ``ticks`` ticks (>= 1) for every price at once: the
        induction of ``values`` to ``ticks - 1`` beside, for each fixed trip, the value of a robot
        that stays away until it takes that trip; then one step by hand for each first move."""
        st, g = self.states, self.discount
        prices = np.asarray(prices, dtype=np.float64)
        if prices.ndim == 1:
            prices = np.repeat(prices[:, None], ticks, axis=1)
        travel = np.array([t for _, t in trips])[:, None, None, None]
        layers = [np.zeros((len(prices), 2, st.n, st.n_sat))]
        away = np.zeros((len(trips), len(prices), st.n, st.n_sat))
        alone = np.zeros((st.n, st.n_sat))
        for left in range(1, ticks + 1):
            alone = st.reward[Tick.NOOP] + g * st.expect(Tick.NOOP, st.arrive(alone))
            price = prices[:, ticks - left:]
            go = np.stack([self._go(layers, left, d, price) for d, _ in trips]) + travel
            if left == ticks:
                break
            away = np.maximum(st.reward[Tick.NOOP] + g * st.expect(Tick.NOOP, st.arrive(away)), go)
            layers.append(self._layer(layers, left, price, waits=(0,)))
            layers = layers[-4:]
        after = st.arrive(layers[-1])
        here, price = after[:, HERE], prices[:, 0, None, None]
        local = np.stack([np.where(st.legal[tick][:, None], st.reward[tick] - price + g * st.expect(tick, here),
                                   -np.inf) for tick in _LOCAL])
        then = np.maximum(here, after[:, 1]) if self.can_leave else here
        stay = st.reward[Tick.NOOP] + g * st.expect(Tick.NOOP, then)
        wait = st.reward[Tick.NOOP] + g * st.expect(Tick.NOOP, st.arrive(away))
        return ActionValues(prices, ticks, tuple(trips), local, stay, wait, go, alone)

    def _go(self, layers: list[np.ndarray], left: int, ticks: int, prices: np.ndarray) -> np.ndarray:
        """A trip of ``ticks`` ticks here with ``left`` ticks left, its travel reward aside."""
        st, g = self.states, self.discount
        end_obs, end_sat, rewards = self._trips[ticks] if ticks in self._trips else self._trip(ticks)
        q = sum(g ** k * (rewards[k] - prices[:, k, None, None]) for k in range(min(ticks, left)))
        if ticks <= left:
            landed = layers[-ticks][:, HERE][:, end_obs]
            q = q + g ** ticks * np.take_along_axis(landed, np.broadcast_to(end_sat, landed.shape), axis=-1)
        return np.where(st.seated[:, None], q, -np.inf)

    def _layer(self, layers: list[np.ndarray], left: int, price: np.ndarray, waits: tuple[int, ...]) -> np.ndarray:
        """Values with ``left`` ticks left from the layers before: here, and away with each wait;
        ``price[:, k]`` is the price of the k-th tick from now."""
        after = self.states.arrive(layers[-1])
        here = self._here(after, price[:, 0, None, None])
        away = [self._away(after, layers, left, w, price) for w in waits]
        return np.stack([here] + away, axis=1)

    def _here(self, after: np.ndarray, price: np.ndarray) -> np.ndarray:
        """The robot here: a legal local action at ``price`` a tick, or a NOOP tick (free) after
        which it is here or gone. Leaving takes a tick the table lives under NOOP (the robot walks
        to another table), after which it may come back from there: going and returning would
        otherwise shield the table's every tick from its waiting penalty (M11 pays none on a trip)."""
        st, g = self.states, self.discount
        here = after[:, HERE]
        then = np.maximum(here, after[:, 1]) if self.can_leave else here
        best = st.reward[Tick.NOOP] + g * st.expect(Tick.NOOP, then)
        for tick in _LOCAL:
            q = st.reward[tick] - price + g * st.expect(tick, here)
            best = np.where(st.legal[tick][:, None], np.maximum(best, q), best)
        return best

    @staticmethod
    def _waiting(after: np.ndarray, wait: int) -> np.ndarray:
        """The away values with a first-arrival wait of ``wait`` (0 when negative). A layer that holds
        only wait 0 gives those for every wait: a longer wait only removes options, so they bound
        it from above and the bound stays a bound."""
        return after[:, 1 + (max(0, wait) if after.shape[1] > 2 else 0)]

    def _away(self, after: np.ndarray, layers: list[np.ndarray], left: int, wait: int,
              price: np.ndarray) -> np.ndarray:
        """The robot away, arriving no sooner than ``wait`` ticks: NOOP (free), or a trip of d >= wait
        ticks at ``price`` a tick, counted for the ticks that fit in ``left``."""
        st, g = self.states, self.discount
        best = st.reward[Tick.NOOP] + g * st.expect(Tick.NOOP, self._waiting(after, wait - 1))
        for ticks, travel in self.options:
            if ticks < wait:
                continue
            end_obs, end_sat, rewards = self._trips[ticks]
            fit = min(ticks, left)
            q = travel + sum(g ** k * (rewards[k] - price[:, k, None, None]) for k in range(fit))
            if ticks <= left:
                landed = layers[-ticks][:, HERE][:, end_obs]
                q = q + g ** ticks * np.take_along_axis(landed, np.broadcast_to(end_sat, landed.shape), axis=-1)
            best = np.where(st.seated[:, None], np.maximum(best, q), best)  # M5: no GOTO to an empty table
        return best
