"""One table's rules as numpy arrays over observed-state ids, for the batched simulator.

Nothing here is a rule of its own: every row is read off :class:`restaurant_marl.table.TableModel`
(``transition``, ``legal_kinds``, ``p_up``, the inverse CDFs), the scalar simulator's one
definition of M5 and M8-M13. A table's observed part (M12) evolves deterministically, so each
observed state gets an integer id and each ``(id, tick)`` one row: the next id, whether M8
applies, M10's drop, and indices into small tables of M11 rewards and belief kernels.

Rows are built lazily, when a batch first reaches a state: the reachable observed states are
few in play (hundreds) but many in principle (hundreds of thousands at N=50), so nothing is
enumerated up front.
"""

from __future__ import annotations

import numpy as np

from .codes import Request, Tick
from .table import EMPTY, NEW_PARTY, REQUEST, InverseCDF, TableModel, Transition

__all__ = ["TableArrays", "cdf_arrays"]

N_TICKS = len(Tick)
_FIRST_CAPACITY = 256


def cdf_arrays(cdfs: tuple[InverseCDF, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack inverse CDFs as ``(cum, values, fallback)`` arrays; short rows are padded with a
    ``cum`` of -1, which no draw in [0, 1) is below."""
    width = max(len(c.cum) for c in cdfs)
    cum = np.full((len(cdfs), width), -1.0)
    values = np.zeros((len(cdfs), width), dtype=np.int64)
    for k, c in enumerate(cdfs):
        cum[k, :len(c.cum)], values[k, :len(c.values)] = c.cum, c.values
    return cum, values, np.array([c.fallback for c in cdfs], dtype=np.int64)


def sample_cdf(cum: np.ndarray, values: np.ndarray, fallback: np.ndarray, u: np.ndarray) -> np.ndarray:
    """:meth:`InverseCDF.value` for many draws at once; row ``k`` of the arrays serves draw ``k``."""
    below = u[:, None] < cum
    found = below.any(axis=1)
    first = below.argmax(axis=1)
    return np.where(found, values[np.arange(len(u)), first], fallback)


class TableArrays:
    """The rows of every observed state met so far; ids are stable, arrays grow by doubling.

    Read the arrays through the instance after any :meth:`ensure`: growing replaces them.
    """

    def __init__(self, model: TableModel) -> None:
        self.model = model
        self.n_sat = model.n_sat
        self._ids: dict[tuple[int, ...], int] = {}
        self._rewards: dict[tuple, int] = {}
        self._kernels: dict[tuple[bool, int], int] = {}
        self._allocate(_FIRST_CAPACITY)
        self.bases = np.zeros((0, self.n_sat))
        self.lifts = np.zeros((0, self.n_sat))
        self.kernel_dest = np.zeros((0, self.n_sat, 2), dtype=np.int64)
        self.kernel_p = np.zeros((0, self.n_sat, 2))
        self.p_up = np.array(model.p_up)
        self.empty_id = self.id_of(EMPTY)
        self.new_party_id = self.id_of(NEW_PARTY)

    def __len__(self) -> int:
        return len(self._ids)

    def _allocate(self, capacity: int) -> None:
        """(Re)size every per-state array to ``capacity`` rows, keeping the rows built so far."""
        n_kinds = self.model.config.n_kinds

        def grown(old: np.ndarray | None, shape: tuple[int, ...], dtype, fill) -> np.ndarray:
            new = np.full((capacity,) + shape, fill, dtype=dtype)
            if old is not None:
                new[:len(old)] = old
            return new

        get = lambda name: getattr(self, name, None)  # noqa: E731
        self.obs = grown(get("obs"), (8,), np.int32, 0)
        self.empty = grown(get("empty"), (), bool, False)
        self.legal = grown(get("legal"), (2, n_kinds), bool, False)
        self.built = grown(get("built"), (), bool, False)
        self.next = grown(get("next"), (N_TICKS,), np.int32, -1)
        self.up = grown(get("up"), (N_TICKS,), bool, False)
        self.drop = grown(get("drop"), (N_TICKS,), np.int64, 0)
        self.reward_id = grown(get("reward_id"), (N_TICKS,), np.int32, 0)
        self.kernel_id = grown(get("kernel_id"), (N_TICKS,), np.int32, 0)

    def id_of(self, obs: tuple[int, ...]) -> int:
        """The id of an observed state, added (with its legality, M5) when new."""
        found = self._ids.get(obs)
        if found is not None:
            return found
        found = self._ids[obs] = len(self._ids)
        if found >= len(self.obs):
            self._allocate(2 * len(self.obs))
        self.obs[found] = obs
        self.empty[found] = obs[REQUEST] == Request.EMPTY
        self.legal[found, 0] = self.model.legal_kinds(obs, False)
        self.legal[found, 1] = self.model.legal_kinds(obs, True)
        return found

    def ensure(self, ids: np.ndarray) -> None:
        """Build the tick rows of every state in ``ids`` not built yet."""
        todo = ids[~self.built[ids]]
        for i in np.unique(todo):
            self._build(int(i))

    def _build(self, i: int) -> None:
        obs = tuple(int(v) for v in self.obs[i])
        for tick in Tick:
            tr = self.model.transition(obs, tick)
            nxt = self.id_of(tr.next_obs)  # may grow the arrays: index them after
            self.next[i, tick], self.up[i, tick], self.drop[i, tick] = nxt, tr.up, tr.drop
            self.reward_id[i, tick] = self._reward(tr)
            self.kernel_id[i, tick] = self._kernel(tr)
        self.built[i] = True

    def _reward(self, tr: Transition) -> int:
        """M11 as ``base[s']`` plus ``lift[s']`` on a rise: an index into ``bases`` / ``lifts``."""
        key = (tr.reward.base, tr.reward.lift)
        found = self._rewards.get(key)
        if found is None:
            found = self._rewards[key] = len(self._rewards)
            self.bases = np.vstack([self.bases, tr.reward.base])
            self.lifts = np.vstack([self.lifts, tr.reward.lift])
        return found

    def _kernel(self, tr: Transition) -> int:
        """M8 + M10 on the belief as each sat's (at most two) ``(s', p)`` moves, in the scalar's
        order, so the batched belief adds the same products in the same order (exact, B1)."""
        key = (tr.up, tr.drop)
        found = self._kernels.get(key)
        if found is None:
            found = self._kernels[key] = len(self._kernels)
            dest = np.zeros((1, self.n_sat, 2), dtype=np.int64)
            prob = np.zeros((1, self.n_sat, 2))
            for s, row in enumerate(tr.moves):
                for j, (s2, p) in enumerate(row):
                    dest[0, s, j], prob[0, s, j] = s2, p
            self.kernel_dest = np.concatenate([self.kernel_dest, dest])
            self.kernel_p = np.concatenate([self.kernel_p, prob])
        return found
