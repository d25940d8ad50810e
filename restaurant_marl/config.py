"""`RestaurantConfig`: every parameter of the model, validated once, immutable.

The defaults are the spec's parameter table (``shared/spec/restaurant-model.md``).
Derived defaults (``time_max``, ``table_positions``, ``max_ticks``,
``initial_satisfaction``) are resolved at construction, so a config always reads
as the exact numbers the simulator uses.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["RestaurantConfig", "spread_layout", "make_config"]

Cell = tuple[int, int]

_DEFAULT_3_TABLES: tuple[Cell, ...] = ((2, 3), (8, 2), (5, 9))
ILLEGAL_ACTION_MODES = ("raise", "penalize")
_DERIVED = ("table_positions", "time_max", "initial_satisfaction", "max_ticks")
LEVEL_DROP_MODES = ("once", "each")


def spread_layout(n_tables: int, grid: Cell, robot_start: Cell) -> tuple[Cell, ...]:
    """A deterministic layout of ``n_tables`` distinct cells spread over ``grid``.

    Cells are taken row by row, skipping ``robot_start``, at evenly spaced
    centred ranks, so any N up to ``width * height - 1`` fits.
    """
    width, height = grid
    free = [(x, y) for y in range(height) for x in range(width) if (x, y) != tuple(robot_start)]
    m = len(free)
    return tuple(free[((2 * k + 1) * m) // (2 * n_tables)] for k in range(n_tables))


def _fail(name: str, value: Any, allowed: str) -> None:
    raise ValueError(f"RestaurantConfig.{name}={value!r} is invalid: allowed {allowed}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _cell(name: str, value: Any, grid: Cell) -> Cell:
    ok = (
        isinstance(value, (tuple, list))
        and len(value) == 2
        and all(_is_int(v) for v in value)
        and 0 <= value[0] < grid[0]
        and 0 <= value[1] < grid[1]
    )
    if not ok:
        _fail(name, value, f"a cell (x, y) of ints with 0 <= x < {grid[0]} and 0 <= y < {grid[1]}")
    return (int(value[0]), int(value[1]))


def _probability(name: str, value: Any) -> float:
    if not _is_real(value) or not 0.0 <= value <= 1.0:
        _fail(name, value, "a probability in [0, 1]")
    return float(value)


@dataclass(frozen=True)
class RestaurantConfig:
    """The restaurant model's parameters (spec table; rule ids in comments).

    Leave a derived field as ``None`` to get the spec's default for it.
    ``level_drop`` closes a corner the spec's M10 leaves open: when a threshold
    level ``floor(t * q / time_max)`` grows by more than one in a tick (only if
    ``q > time_max``, e.g. ``n_tables=1``), ``"once"`` (the spec's text) moves
    satisfaction / food / water one step, ``"each"`` one step per level crossed.
    """

    n_tables: int = 3
    grid: Cell = (11, 11)
    robot_start: Cell = (0, 0)
    table_positions: tuple[Cell, ...] | None = None
    sat_max: int = 5
    time_max: int | None = None
    initial_satisfaction: int | tuple[float, ...] | None = None
    p_up_very_unsatisfied: float = 0.3
    p_up: float = 0.6
    penalty_bases: tuple[float, ...] = (2.0, 1.7, 1.4)
    penalty_time_cap: int = 10
    goto_accrues_wait_penalty: bool = False
    enable_ask: bool = False
    ask_accuracy: float = 0.8
    arrival_prob: float = 0.0
    max_ticks: int | None = None
    illegal_action: str = "raise"
    illegal_reward: float = -10.0
    level_drop: str = "once"
    _initial_sat_dist: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _explicit: frozenset[str] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("_explicit", frozenset(n for n in _DERIVED if getattr(self, n) is not None))
        grid = self.grid
        if not (isinstance(grid, (tuple, list)) and len(grid) == 2 and all(_is_int(g) and g >= 1 for g in grid)
                and grid[0] * grid[1] >= 2):
            _fail("grid", grid, "(width, height) of positive ints with at least 2 cells")
        grid = (int(grid[0]), int(grid[1]))
        set_("grid", grid)
        set_("robot_start", _cell("robot_start", self.robot_start, grid))
        cells = grid[0] * grid[1]
        if not _is_int(self.n_tables) or not 1 <= self.n_tables <= cells - 1:
            _fail("n_tables", self.n_tables, f"an int in [1, {cells - 1}] (grid cells - 1)")
        self._resolve_positions(set_)
        if not _is_int(self.sat_max) or self.sat_max < 1:
            _fail("sat_max", self.sat_max, "an int >= 1")
        if self.time_max is None:
            set_("time_max", self.n_tables * self.sat_max)
        elif not _is_int(self.time_max) or self.time_max < 1:
            _fail("time_max", self.time_max, "an int >= 1 (default n_tables * sat_max)")
        if self.level_drop not in LEVEL_DROP_MODES:
            _fail("level_drop", self.level_drop, f"one of {LEVEL_DROP_MODES}")
        if self.time_max == 1 and self.level_drop == "once":
            _fail("time_max", self.time_max, ">= 2 with level_drop='once' (with 1, food and water "
                  "would stop at 2 and no party could finish); or set level_drop='each'")
        self._resolve_initial_satisfaction(set_)
        set_("p_up_very_unsatisfied", _probability("p_up_very_unsatisfied", self.p_up_very_unsatisfied))
        set_("p_up", _probability("p_up", self.p_up))
        bases = self.penalty_bases
        if not (isinstance(bases, (tuple, list)) and len(bases) >= 1
                and all(_is_real(b) and b > 0 for b in bases)):
            _fail("penalty_bases", bases, "one or more positive finite numbers (base k for sat' = k)")
        set_("penalty_bases", tuple(float(b) for b in bases))
        if not _is_int(self.penalty_time_cap) or self.penalty_time_cap < 0:
            _fail("penalty_time_cap", self.penalty_time_cap, "an int >= 0")
        for flag in ("goto_accrues_wait_penalty", "enable_ask"):
            if not isinstance(getattr(self, flag), bool):
                _fail(flag, getattr(self, flag), "True or False")
        set_("ask_accuracy", _probability("ask_accuracy", self.ask_accuracy))
        set_("arrival_prob", _probability("arrival_prob", self.arrival_prob))
        if self.max_ticks is None:
            set_("max_ticks", 12 * self.time_max)
        elif not _is_int(self.max_ticks) or self.max_ticks < 1:
            _fail("max_ticks", self.max_ticks, "an int >= 1 (default 12 * time_max)")
        if self.illegal_action not in ILLEGAL_ACTION_MODES:
            _fail("illegal_action", self.illegal_action, f"one of {ILLEGAL_ACTION_MODES}")
        if not _is_real(self.illegal_reward):
            _fail("illegal_reward", self.illegal_reward, "a finite number")
        set_("illegal_reward", float(self.illegal_reward))

    def _resolve_positions(self, set_) -> None:
        if self.table_positions is None:
            if self.n_tables == 3 and self.grid == (11, 11) and self.robot_start not in _DEFAULT_3_TABLES:
                positions = _DEFAULT_3_TABLES
            else:
                positions = spread_layout(self.n_tables, self.grid, self.robot_start)
        else:
            raw = self.table_positions
            if not isinstance(raw, (tuple, list)) or len(raw) != self.n_tables:
                _fail("table_positions", raw, f"a sequence of n_tables = {self.n_tables} cells")
            positions = tuple(_cell("table_positions", c, self.grid) for c in raw)
            if len(set(positions)) != len(positions):
                _fail("table_positions", raw, "distinct cells")
            if self.robot_start in positions:
                _fail("table_positions", raw, f"cells other than robot_start {self.robot_start}")
        set_("table_positions", tuple(positions))

    def _resolve_initial_satisfaction(self, set_) -> None:
        value, size = self.initial_satisfaction, self.sat_max + 1
        if value is None:
            value = self.sat_max
        if _is_int(value):
            if not 0 <= value <= self.sat_max:
                _fail("initial_satisfaction", value, f"an int in [0, {self.sat_max}] or {size} probabilities")
            dist = tuple(1.0 if s == value else 0.0 for s in range(size))
        else:
            try:
                dist = tuple(float(p) for p in value)
            except TypeError:
                dist = ()
            if (len(dist) != size or not all(math.isfinite(p) and p >= 0 for p in dist)
                    or abs(sum(dist) - 1.0) > 1e-9):
                _fail("initial_satisfaction", value,
                      f"an int in [0, {self.sat_max}] or {size} non-negative probabilities summing to 1")
            total = sum(dist)
            dist = tuple(p / total for p in dist)
            value = dist
        set_("initial_satisfaction", value)
        set_("_initial_sat_dist", dist)

    # -- derived quantities ---------------------------------------------------------------
    @property
    def n_kinds(self) -> int:
        """Action kinds per table (M4): GOTO, SERVE, FOOD_NOT_READY, BE_BACK[, ASK]."""
        return 5 if self.enable_ask else 4

    @property
    def n_actions(self) -> int:
        """NOOP plus ``n_kinds`` actions per table (M4)."""
        return 1 + self.n_tables * self.n_kinds

    @property
    def dist_max(self) -> int:
        """Largest Manhattan distance on the grid (M6)."""
        return (self.grid[0] - 1) + (self.grid[1] - 1)

    @property
    def initial_sat_distribution(self) -> tuple[float, ...]:
        """``initial_satisfaction`` as a probability vector of length ``sat_max + 1`` (M3)."""
        return self._initial_sat_dist

    def replace(self, **changes: Any) -> "RestaurantConfig":
        """A new validated config with ``changes``; derived fields are re-derived unless given."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}
        for derived in _DERIVED:
            if derived not in self._explicit:
                fields[derived] = None
        fields.update(changes)
        return RestaurantConfig(**fields)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The names a user may pass (scenario files, env keyword arguments)."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> "RestaurantConfig":
        """Build from a plain mapping (TOML, kwargs), refusing unknown keys by name."""
        _refuse_unknown(values)
        converted = {k: _tupled(v) for k, v in values.items()}
        return cls(**converted)


def _tupled(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tupled(v) for v in value)
    return value


def make_config(config: RestaurantConfig | None = None, **fields: Any) -> RestaurantConfig:
    """A config from an optional base and field overrides; unknown names are refused by name."""
    if config is not None and not isinstance(config, RestaurantConfig):
        raise ValueError(f"config={config!r} is invalid: allowed a RestaurantConfig or None")
    if config is None:
        return RestaurantConfig.from_mapping(fields)
    if not fields:
        return config
    _refuse_unknown(fields)
    return config.replace(**{k: _tupled(v) for k, v in fields.items()})


def _refuse_unknown(values: dict[str, Any]) -> None:
    unknown = sorted(set(values) - set(RestaurantConfig.field_names()))
    if unknown:
        raise ValueError(f"unknown RestaurantConfig field(s) {unknown}; valid fields: "
                         f"{', '.join(RestaurantConfig.field_names())}")
