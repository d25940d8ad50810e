"""A sweep's results database: ``DIR/results.sqlite``, one row per episode, written as each ends.

Schema (``episodes``, unique on ``scenario, policy, seed``):

| column | type | content |
|---|---|---|
| scenario | TEXT | the episode's full RestaurantConfig as canonical JSON (sorted keys, no spaces) |
| policy | TEXT | the policy spec, as written in the grid (``mtp:horizon=6``) |
| seed | INTEGER | the episode's seed |
| status | TEXT | ``'ok'``, or ``'failed'`` (the policy raised, or its worker died) |
| discounted_return, return | REAL | the per-tick discounted return (M7) and the plain sum; NULL if failed |
| ticks, decisions | INTEGER | the episode's length in ticks and in robot decisions |
| terminated | INTEGER | 1 when every table emptied (E1), 0 when truncated at ``max_ticks`` |
| parties_left, mean_leave_satisfaction, waiting_penalty | | as ``episodes.csv`` of ``evaluate`` |
| mean_decision_seconds, max_decision_seconds | REAL | the policy's seconds per decision on its worker |
| version | TEXT | the restaurant-marl version that ran it |
| error | TEXT | the traceback of a failed episode |
| finished_at | TEXT | UTC, ISO 8601 |

The ``meta`` table holds the discount (one per database: a return's meaning depends on it), the
fields the grids swept (the report's axes), and their policy specs and scenarios in the grids'
order.
The database runs in WAL mode and every episode is one transaction, so a killed run loses at
most the episodes still in flight; a rerun skips every ``'ok'`` row and runs the rest, failed
ones included, replacing their row: one row per (scenario, policy, seed), whatever happened.
"""

from __future__ import annotations

import datetime
import json
import sqlite3
from pathlib import Path
from typing import Any, Iterator

from restaurant_marl import RestaurantConfig, __version__

from .backends import Outcome

__all__ = ["Store", "StoreError", "scenario_key", "DB_NAME", "COLUMNS"]

DB_NAME = "results.sqlite"
COLUMNS = ("scenario", "policy", "seed", "status", "discounted_return", "return", "ticks", "decisions",
           "terminated", "parties_left", "mean_leave_satisfaction", "waiting_penalty", "mean_decision_seconds",
           "max_decision_seconds", "version", "error", "finished_at")
_SCHEMA = """
CREATE TABLE IF NOT EXISTS episodes (
    scenario TEXT NOT NULL, policy TEXT NOT NULL, seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    discounted_return REAL, "return" REAL, ticks INTEGER, decisions INTEGER, terminated INTEGER,
    parties_left INTEGER, mean_leave_satisfaction REAL, waiting_penalty REAL,
    mean_decision_seconds REAL, max_decision_seconds REAL,
    version TEXT NOT NULL, error TEXT, finished_at TEXT NOT NULL,
    UNIQUE (scenario, policy, seed));
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


def scenario_key(config: RestaurantConfig) -> str:
    """A config as canonical JSON: equal configs, equal text."""
    return json.dumps(config.to_dict(), sort_keys=True, separators=(",", ":"))


class StoreError(ValueError):
    """A results.sqlite that is not a sweep's database."""


class Store:
    """The results database of one output folder; ``create=False`` only reads one that exists."""

    def __init__(self, folder: str | Path, create: bool = True) -> None:
        self.path = Path(folder) / DB_NAME
        if create:
            Path(folder).mkdir(parents=True, exist_ok=True)
        elif not self.path.is_file():
            raise StoreError(f"{Path(folder)} holds no {DB_NAME}: give a sweep's --out folder")
        try:
            self.db = sqlite3.connect(self.path if create else f"{self.path.as_uri()}?mode=ro", timeout=60,
                                      uri=not create)
            if create:
                self.db.execute("PRAGMA journal_mode=WAL")
                self.db.execute("PRAGMA synchronous=NORMAL")  # with WAL: a commit survives a killed process
                with self.db:
                    self.db.executescript(_SCHEMA)
            found = {row[1] for row in self.db.execute("PRAGMA table_info(episodes)")}
        except sqlite3.DatabaseError as err:
            raise StoreError(f"{self.path} is not a sweep's results database ({err})") from None
        if not set(COLUMNS) <= found:
            self.db.close()
            raise StoreError(f"{self.path} is not a sweep's results database (its episodes table lacks "
                             f"{sorted(set(COLUMNS) - found)}); choose another --out")

    def close(self) -> None:
        self.db.close()

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def claim_discount(self, discount: float) -> None:
        """Record this database's discount, or refuse a grid with another one."""
        with self.db:
            self.db.execute("INSERT OR IGNORE INTO meta VALUES ('discount', ?)", (repr(float(discount)),))
        stored = float(self.db.execute("SELECT value FROM meta WHERE key = 'discount'").fetchone()[0])
        if stored != float(discount):
            raise ValueError(f"{self.path} holds returns discounted by {stored}; this grid's discount is {discount}: "
                             "use another --out, or the same discount")

    def add_grid(self, swept: list[str], specs: list[str], scenarios: list[str]) -> None:
        """Remember the fields grids swept (the report's axes), their policies and scenarios, in order."""
        for key, values in (("swept", swept), ("policies", specs), ("scenarios", scenarios)):
            known = self.listed(key)
            merged = known + [v for v in values if v not in known]
            with self.db:
                self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, json.dumps(merged)))

    def listed(self, key: str) -> list[str]:
        """A list kept in ``meta`` ('swept', 'policies' or 'scenarios'), empty if none."""
        try:
            row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        except sqlite3.OperationalError:  # a read-only database of an older layout
            return []
        return [] if row is None else json.loads(row[0])

    def discount(self) -> float | None:
        try:
            row = self.db.execute("SELECT value FROM meta WHERE key = 'discount'").fetchone()
        except sqlite3.OperationalError:
            return None
        return None if row is None else float(row[0])

    def finished(self) -> set[tuple[str, str, int]]:
        """The (scenario, policy, seed) of every episode that ended 'ok'."""
        return set(self.db.execute("SELECT scenario, policy, seed FROM episodes WHERE status = 'ok'"))

    def record(self, outcome: Outcome, scenario: str) -> None:
        """One episode's row, in its own transaction; a rerun's row replaces a failed one."""
        task, result = outcome.task, outcome.result
        row: dict[str, Any] = dict.fromkeys(COLUMNS)
        row.update(scenario=scenario, policy=task.policy, seed=task.seed, version=__version__,
                   finished_at=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"))
        if result is None:
            row.update(status="failed", error=outcome.error)
        else:
            values = result.row()
            secs = result.decision_seconds
            row.update({k: values[k] for k in ("discounted_return", "return", "ticks", "decisions",
                                                "parties_left", "mean_leave_satisfaction", "waiting_penalty",
                                                "mean_decision_seconds")})
            row.update(status="ok", terminated=int(result.terminated),
                       max_decision_seconds=float(secs.max()) if secs.size else 0.0)
        names = ", ".join(f'"{c}"' for c in COLUMNS)
        marks = ", ".join("?" for _ in COLUMNS)
        updates = ", ".join(f'"{c}" = excluded."{c}"' for c in COLUMNS[3:])
        with self.db:
            self.db.execute(f"INSERT INTO episodes ({names}) VALUES ({marks}) ON CONFLICT (scenario, policy, seed) "
                            f"DO UPDATE SET {updates} WHERE episodes.status != 'ok'", [row[c] for c in COLUMNS])

    def rows(self, status: str | None = None) -> Iterator[dict[str, Any]]:
        """Every row as a dict (of one status if given), ordered by scenario, policy, seed."""
        query = "SELECT * FROM episodes" + (" WHERE status = ?" if status else "") + " ORDER BY scenario, policy, seed"
        cursor = self.db.execute(query, (status,) if status else ())
        names = [d[0] for d in cursor.description]
        for values in cursor:
            yield dict(zip(names, values))
