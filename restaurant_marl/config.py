"""`RestaurantConfig`: every parameter of the model, validated once, immutable.

The defaults are the spec's parameter table (``docs/spec.md``). Derived defaults
(``time_max``, ``table_positions``, ``max_ticks``, ``initial_satisfaction``) are resolved at
construction, so a config always reads as the exact numbers the simulator uses. Validation
also guarantees what a run relies on later (V1): every counter fits the int32 spaces, every
reward and every return is a finite float, and nothing is sized by more than the episode uses.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping


from .rewards import log_largest_penalty, max_serve_reward
from .validate import check_choice, check_flag, check_int, check_real, fail, is_int, is_real, is_sized

__all__ = ["RestaurantConfig", "spread_layout", "make_config", "env_config",
           "check_config", "INT32_MAX", "MAX_TABLES", "MAX_SAT"]

Cell = tuple[int, int]

INT32_MAX = 2**31 - 1  # counters and cells are int32 in the observation spaces
MAX_TABLES = 10_000  # V1: every table is simulated and tracked
MAX_SAT = 1_000  # V1: beliefs hold sat_max + 1 probabilities per table
_LOG_FLOAT_LIMIT = math.log(1e300)  # a whole episode's return must stay below this

_DEFAULT_3_TABLES: tuple[Cell, ...] = ((2, 3), (8, 2), (5, 9))
ILLEGAL_ACTION_MODES = ("raise", "penalize")
_DERIVED = ("table_positions", "time_max", "initial_satisfaction", "max_ticks")
LEVEL_DROP_MODES = ("once", "each")


def spread_layout(n_tables: int, grid: Cell, robot_start: Cell) -> tuple[Cell, ...]:
    """A deterministic layout of ``n_tables`` distinct cells spread over ``grid``.

    Cells are ranked row by row, skipping ``robot_start``, and taken at evenly spaced centred
    ranks, so any N up to ``width * height - 1`` fits; O(N), whatever the grid's size.
    """
    width, height = grid
    free = width * height - 1
    skipped = robot_start[1] * width + robot_start[0]
    cells = []
    for k in range(n_tables):
        rank = ((2 * k + 1) * free) // (2 * n_tables)
        index = rank if rank < skipped else rank + 1
        cells.append((index % width, index // width))
    return tuple(cells)


def _fail(name: str, value: Any, allowed: str) -> None:
    fail("RestaurantConfig", name, value, allowed)


def _is_pair(value: Any) -> bool:
    return is_sized(value) and len(value) == 2


def _cell(name: str, value: Any, grid: Cell) -> Cell:
    ok = (_is_pair(value) and all(is_int(v) for v in value)
          and 0 <= value[0] < grid[0] and 0 <= value[1] < grid[1])
    if not ok:
        _fail(name, value, f"a cell (x, y) of ints with 0 <= x < {grid[0]} and 0 <= y < {grid[1]}")
    return (int(value[0]), int(value[1]))


def _probability(name: str, value: Any) -> float:
    return check_real("RestaurantConfig", name, value, 0.0, 1.0, "a probability in [0, 1]")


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
        self._resolve_floor(set_)
        set_("sat_max", check_int("RestaurantConfig", "sat_max", self.sat_max, 1, MAX_SAT))
        if self.time_max is None:
            set_("time_max", self.n_tables * self.sat_max)
        else:
            set_("time_max", check_int("RestaurantConfig", "time_max", self.time_max, 1, INT32_MAX,
                                       f"an int in [1, {INT32_MAX}] (default n_tables * sat_max)"))
        check_choice("RestaurantConfig", "level_drop", self.level_drop, LEVEL_DROP_MODES)
        if self.time_max == 1 and self.level_drop == "once":
            _fail("time_max", self.time_max, ">= 2 with level_drop='once' (with 1, food and water "
                  "would stop at 2 and no party could finish); or set level_drop='each'")
        self._resolve_initial_satisfaction(set_)
        set_("p_up_very_unsatisfied", _probability("p_up_very_unsatisfied", self.p_up_very_unsatisfied))
        set_("p_up", _probability("p_up", self.p_up))
        bases = self.penalty_bases
        if not (is_sized(bases) and len(bases) >= 1
                and all(is_real(b) and b > 0 for b in bases)):
            _fail("penalty_bases", bases, "one or more positive finite numbers (base k for sat' = k)")
        set_("penalty_bases", tuple(float(b) for b in bases))
        set_("penalty_time_cap", check_int("RestaurantConfig", "penalty_time_cap", self.penalty_time_cap, 0))
        for flag in ("goto_accrues_wait_penalty", "enable_ask"):
            set_(flag, check_flag("RestaurantConfig", flag, getattr(self, flag)))
        set_("ask_accuracy", _probability("ask_accuracy", self.ask_accuracy))
        set_("arrival_prob", _probability("arrival_prob", self.arrival_prob))
        if self.max_ticks is None:
            set_("max_ticks", 12 * self.time_max)
        else:
            set_("max_ticks", check_int("RestaurantConfig", "max_ticks", self.max_ticks, 1, 2**62,
                                        "an int in [1, 2**62] (default 12 * time_max)"))
        check_choice("RestaurantConfig", "illegal_action", self.illegal_action, ILLEGAL_ACTION_MODES)
        set_("illegal_reward", check_real("RestaurantConfig", "illegal_reward", self.illegal_reward,
                                          allowed="a finite number"))
        self._check_rewards_are_finite()

    def _resolve_floor(self, set_) -> None:
        """grid, robot_start, n_tables and table_positions (M1, M2)."""
        grid = self.grid
        if not (_is_pair(grid) and all(is_int(g) and 1 <= g <= INT32_MAX for g in grid)
                and int(grid[0]) * int(grid[1]) >= 2):
            _fail("grid", grid, f"(width, height) of ints in [1, {INT32_MAX}] with at least 2 cells")
        grid = (int(grid[0]), int(grid[1]))
        set_("grid", grid)
        set_("robot_start", _cell("robot_start", self.robot_start, grid))
        most = min(grid[0] * grid[1] - 1, MAX_TABLES)
        set_("n_tables", check_int("RestaurantConfig", "n_tables", self.n_tables, 1, most,
                                   f"an int in [1, {most}] (grid cells - 1, at most {MAX_TABLES})"))
        if self.table_positions is None:
            if self.n_tables == 3 and grid == (11, 11) and self.robot_start not in _DEFAULT_3_TABLES:
                positions = _DEFAULT_3_TABLES
            else:
                positions = spread_layout(self.n_tables, grid, self.robot_start)
        else:
            raw = self.table_positions
            if not is_sized(raw) or len(raw) != self.n_tables:
                _fail("table_positions", raw, f"a sequence of n_tables = {self.n_tables} cells")
            positions = tuple(_cell("table_positions", c, grid) for c in raw)
            if len(set(positions)) != len(positions):
                _fail("table_positions", raw, "distinct cells")
            if self.robot_start in positions:
                _fail("table_positions", raw, f"cells other than robot_start {self.robot_start}")
        set_("table_positions", tuple(positions))

    def _resolve_initial_satisfaction(self, set_) -> None:
        value, size = self.initial_satisfaction, self.sat_max + 1
        allowed = f"an int in [0, {self.sat_max}] or {size} non-negative probabilities summing to 1"
        if value is None:
            value = self.sat_max
        if is_int(value):
            if not 0 <= value <= self.sat_max:
                _fail("initial_satisfaction", value, allowed)
            value = int(value)
            dist = tuple(1.0 if s == value else 0.0 for s in range(size))
        else:
            ok = (is_sized(value) and len(value) == size
                  and all(is_real(p) and p >= 0 for p in value))
            if not ok or abs(math.fsum(float(p) for p in value) - 1.0) > 1e-9:
                _fail("initial_satisfaction", value, allowed)
            total = math.fsum(float(p) for p in value)
            dist = value = tuple(float(p) / total for p in value)
        set_("initial_satisfaction", value)
        set_("_initial_sat_dist", dist)

    def _check_rewards_are_finite(self) -> None:
        """Every tick reward (M11) and every episode's return must be a finite float (V1).

        A decision sums ``n_tables`` tables over up to 3 ticks, an episode runs ``max_ticks`` ticks
        (plus a last GOTO's 2), so the bound is ``n_tables * (max_ticks + 2) * largest |tick reward|``.
        """
        log_penalty = self._log_largest_penalty()
        if log_penalty > _LOG_FLOAT_LIMIT - math.log(self.n_tables * 3):
            name = "penalty_time_cap" if self.penalty_time_cap > 10 else "penalty_bases"
            _fail(name, getattr(self, name),
                  f"penalties -(base ** min(penalty_time_cap, time_max)) that stay finite; here "
                  f"penalty_bases={self.penalty_bases}, penalty_time_cap={self.penalty_time_cap}, "
                  f"time_max={self.time_max} give exp({log_penalty:.0f})")
        largest = self.log_largest_tick_reward()
        if math.log(self.n_tables) + math.log(self.max_ticks + 2) + largest > _LOG_FLOAT_LIMIT:
            _fail("max_ticks", self.max_ticks, "a length whose return n_tables * (max_ticks + 2) * "
                  f"largest tick reward (exp({largest:.0f})) stays finite; lower max_ticks or the penalties")

    # -- derived quantities ---------------------------------------------------------------
    def log_largest_tick_reward(self) -> float:
        """``log`` of a bound on any one table's ``|reward|`` in a tick (M11), or of the M15 penalty."""
        return max(self._log_largest_penalty(), math.log(max_serve_reward(self.sat_max)), math.log(self.dist_max / 3.0 + 1.0),
                   math.log(abs(self.illegal_reward) + 1.0))

    def _log_largest_penalty(self) -> float:
        return log_largest_penalty(self.penalty_bases, min(self.penalty_time_cap, self.time_max))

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
        _refuse_unknown(changes)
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
        if not isinstance(values, Mapping):
            raise ValueError(f"RestaurantConfig.from_mapping needs a mapping of field names to values, not "
                             f"{type(values).__name__}")
        _refuse_unknown(values)
        converted = {k: _tupled(v) for k, v in values.items()}
        return cls(**converted)

    def to_dict(self) -> dict[str, Any]:
        """Every field as plain JSON-ready values (lists for tuples); ``from_mapping`` reads it back."""
        return {name: _listed(getattr(self, name)) for name in self.field_names()}


def _tupled(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tupled(v) for v in value)
    return value


def _listed(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_listed(v) for v in value]
    return value


def check_config(owner: str, config: Any) -> RestaurantConfig:
    """``config`` if it is a ``RestaurantConfig``; else the library's ``ValueError``."""
    if not isinstance(config, RestaurantConfig):
        fail(owner, "config", config, "a RestaurantConfig")
    return config


def make_config(config: RestaurantConfig | None = None, **fields: Any) -> RestaurantConfig:
    """A config from an optional base and field overrides; unknown names are refused by name."""
    if config is not None and not isinstance(config, RestaurantConfig):
        raise ValueError(f"config={config!r} is invalid: allowed a RestaurantConfig or None")
    if config is None:
        return RestaurantConfig.from_mapping(fields)
    if not fields:
        return config
    return config.replace(**{k: _tupled(v) for k, v in fields.items()})


def env_config(config: RestaurantConfig | None = None, **fields: Any) -> RestaurantConfig:
    """The config of an env adapter: ``make_config``, except that without a config object
    ``illegal_action`` defaults to "penalize" (M15), so that checkers and unmasked learners that
    step random actions are not crashed; a config object passed in keeps its own."""
    if config is None:
        fields.setdefault("illegal_action", "penalize")
    return make_config(config, **fields)


def _refuse_unknown(values: dict[str, Any]) -> None:
    unknown = sorted(set(values) - set(RestaurantConfig.field_names()))
    if unknown:
        raise ValueError(f"unknown RestaurantConfig field(s) {unknown}; valid fields: "
                         f"{', '.join(RestaurantConfig.field_names())}")
