"""The policy interface every baseline and planner implements, and the plan result planners report.

A policy acts for the robot in the AEC loop or the Gymnasium env: ``reset(seed=None)`` at the
start of an episode, then ``act(observation, info) -> int`` each decision. It keeps its own
exact belief with :class:`restaurant_marl.tracker.BeliefTracker` (what a real robot would do),
so it needs nothing but the robot's observation. Planners also expose ``plan(belief)``, which
validates what it is given like the constructors do.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from typing import Any, NamedTuple

import numpy as np

from restaurant_marl import NOOP, BeliefModel, BeliefState, RestaurantConfig, action_name
from restaurant_marl.observation import robot_obs_length
from restaurant_marl.rewards import discounted
from restaurant_marl.tracker import BeliefTracker
from restaurant_marl.config import check_config
from restaurant_marl.validate import check_int, check_real, check_seed, fail, is_real

from .budget import PlannerTimeout
from .table_values import TableValues

__all__ = ["Policy", "Planner", "PlanResult", "PlannerTimeout", "PrecisionWarning", "best_action", "tie_tolerance",
           "discounted", "MAX_HORIZON"]

MAX_HORIZON = 100  # ticks an exact search may branch over: it recurses once per decision
ROUNDING = 64 * sys.float_info.epsilon  # relative rounding of a value summed from many terms, with room


class PrecisionWarning(RuntimeWarning):
    """A plan's value carries more floating-point error than the tie tolerance: its bracket says how much."""


class PlanResult(NamedTuple):
    """A planner's answer: the action, its value (M7, discounted over ``horizon`` ticks) and statistics.

    ``q_values`` maps each evaluated first action to its value (a lower bound for ``mtp-adaptive``,
    whose ``q_upper`` holds every first action's upper bound). ``lower`` / ``upper`` bound the
    optimal value; exact planners report both equal to ``value``. ``timed_out``: the time budget
    ran out before the search finished; ``action`` is then the best first action whose value is
    known (NOOP when none is), ``value`` = ``lower`` the value of a real plan that starts with it
    (so a lower bound on the optimum; ``-inf`` when not even leaving every table alone could be
    valued in time), and ``upper`` what is still known above (``inf`` if nothing). Values are
    never NaN. Where floating point cannot resolve the optimum to the tie tolerance (penalties
    that dwarf the gains), ``lower`` and ``upper`` bracket the value by its rounding and a
    :class:`PrecisionWarning` says so.
    """

    action: int
    value: float
    q_values: dict[int, float]
    nodes: int
    seconds: float
    timed_out: bool = False
    lower: float = -math.inf
    upper: float = math.inf
    depth: int = 0
    q_upper: dict[int, float] | None = None

    @property
    def gap(self) -> float:
        """``upper - lower``: 0 when the value is exact."""
        return self.upper - self.lower


def tie_tolerance(value: float) -> float:
    """Values this close count as equal, so every planner breaks ties the same way."""
    return 1e-9 * max(1.0, abs(value))


def best_action(q_values: dict[int, float]) -> int:
    """The lowest action index whose value is within tolerance of the best (shared tie rule)."""
    top = max(q_values.values())
    return min(a for a, q in q_values.items() if q >= top - tie_tolerance(top))


class Policy:
    """Base class: belief tracking from observations, and ``act`` built on ``act_belief``."""

    name = "policy"

    def __init__(self, config: RestaurantConfig, seed: int | None = None) -> None:
        check_config(self.name, config)
        self.config = config
        self.model = BeliefModel(config)
        self.tracker = BeliefTracker(config, self.model)
        self._seed = check_seed(self.name, seed)
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: the belief goes back to the initial one; a seed re-seeds."""
        seed = check_seed(self.name, seed)
        if seed is not None or not hasattr(self, "rng"):
            self.rng = np.random.default_rng(seed if seed is not None else self._seed)
        self.tracker.reset()
        self._last_action: int | None = None

    def prepare(self) -> None:
        """One-off heavy setup (loading a model) that ``evaluate`` runs before timing an episode's
        decisions; a no-op here. A policy must also work without it (then its first ``act`` pays)."""

    def act(self, observation: Any, info: dict | None = None) -> int:
        """The robot's action for an observation from ``env.last()`` or ``gymnasium`` ``step``."""
        vector = self._robot_vector(observation)
        if self._last_action is None and not self.tracker.is_start(vector):
            raise ValueError(f"{self.name}: a policy starts from an episode's first observation, and this is not "
                             "one: call policy.reset() right after env.reset() and act from there (plan() "
                             "takes any belief)")
        if self._last_action is not None:
            try:
                self.tracker.update_from_vector(self._last_action, vector)
            except ValueError:
                raise ValueError(
                    f"{self.name}: the observation does not follow from its last action "
                    f"({action_name(self.config, self._last_action)}) and its belief. Call "
                    "policy.reset() at the start of every episode (after env.reset()), and build the "
                    "policy with the env's config.") from None
        action = int(self.act_belief(self.tracker.belief))
        self._last_action = action
        return action

    def _robot_vector(self, observation: Any) -> np.ndarray:
        """The robot's observation vector (M12) out of a Dict or a flat observation."""
        cfg = self.config
        if isinstance(observation, dict) and "observation" not in observation:
            raise ValueError(f"{self.name}: a Dict observation holds the robot's vector under 'observation'; "
                             f"got keys {sorted(observation)}")
        vector = np.asarray(observation["observation"] if isinstance(observation, dict) else observation)
        size = robot_obs_length(cfg)
        sizes = (size,) if isinstance(observation, dict) else (size, size + cfg.n_tables * (cfg.sat_max + 1))
        if vector.ndim != 1 or len(vector) not in sizes:
            lengths = " or ".join(map(str, sizes))
            raise ValueError(f"{self.name}: an observation of shape {vector.shape} does not come from one env with "
                             f"this policy's config (n_tables={cfg.n_tables}, enable_ask={cfg.enable_ask}: a vector "
                             f"of {lengths} entries); build the policy with the env's config, and give it one env's "
                             "observation at a time")
        return vector[:size]

    def act_belief(self, belief: BeliefState) -> int:  # pragma: no cover - abstract
        raise NotImplementedError


class Planner(Policy):
    """A policy that plans over ``horizon`` ticks with ``discount`` per tick (M7).

    ``time_budget`` (seconds, or None) bounds each ``plan``; without one, horizons beyond
    ``max_unbudgeted_horizon`` are refused, since an exact search grows exponentially with the
    horizon and would not finish.
    """

    default_horizon = 3
    max_unbudgeted_horizon = 16

    def __init__(self, config: RestaurantConfig, horizon: int | None = None, discount: float = 0.95,
                 time_budget: float | None = None, seed: int | None = None) -> None:
        check_config(self.name, config)
        self.discount = check_real(self.name, "discount", discount, 0.0, 1.0, "a number in (0, 1]", low_open=True)
        if time_budget is not None and not (is_real(time_budget) and time_budget > 0):
            fail(self.name, "time_budget", time_budget, "None or a number of seconds > 0")
        self.time_budget = None if time_budget is None else float(time_budget)
        self.horizon = self._check_horizon(self.default_horizon_for(config) if horizon is None else horizon)
        super().__init__(config, seed)
        self.tables = TableValues(self.model, self.discount)  # kept across decisions: exact keys

    @classmethod
    def default_horizon_for(cls, config: RestaurantConfig) -> int:
        """The horizon used when none is given."""
        return cls.default_horizon

    def _check_horizon(self, horizon: Any, name: str = "horizon") -> int:
        """A horizon this planner can search to the end (see the class docstring)."""
        h = check_int(self.name, name, horizon, 1, MAX_HORIZON, f"an int in [1, {MAX_HORIZON}] (ticks)")
        if self.time_budget is None and h > self.max_unbudgeted_horizon:
            fail(self.name, name, h, f"at most {self.max_unbudgeted_horizon} ticks without a time_budget: an exact "
                 "search grows exponentially with the horizon and would not finish; pass time_budget=seconds "
                 "for the best plan found in time, or use mtp-adaptive for long horizons")
        return h

    def plan(self, belief: BeliefState, horizon: int | None = None) -> PlanResult:
        """The best first action from ``belief`` over ``horizon`` ticks (default: the planner's)."""
        belief = self.model.check_belief(belief)
        h = self.target if horizon is None else self._check_horizon(horizon)
        self.tables.trim()
        start = time.perf_counter()
        self.tables.deadline = self._deadline(start)  # long single-table sums stop at it too
        try:
            return self._plan(belief, h, start)
        finally:
            self.tables.deadline = math.inf

    @property
    def target(self) -> int | float:
        """The horizon a plan counts by default, in ticks (``math.inf``: infinite)."""
        return self.horizon

    def _plan(self, belief: BeliefState, horizon: int | float, start: float) -> PlanResult:  # pragma: no cover
        raise NotImplementedError

    def act_belief(self, belief: BeliefState) -> int:
        return self.plan(belief).action

    def _bracket(self, lower: float, upper: float, magnitude: float) -> tuple[float, float]:
        """``(lower, upper)`` widened by the rounding of values computed from terms of total size
        ``magnitude``, when that rounding exceeds the tie tolerance (huge penalties beside small
        gains: the decomposition subtracts numbers far larger than its result); warns once."""
        error = ROUNDING * magnitude
        if error <= tie_tolerance(lower):
            return lower, upper
        if not getattr(self, "_warned_precision", False):
            self._warned_precision = True
            warnings.warn(f"{self.name}: values near {lower:.3g} are computed from terms of size {magnitude:.3g}; "
                          f"their rounding (about {error:.3g}) exceeds the tie tolerance, so plans are optimal "
                          "only within the bracket [lower, upper] they report", PrecisionWarning, stacklevel=3)
        return lower - error, upper + error

    def _deadline(self, start: float) -> float:
        return math.inf if self.time_budget is None else start + self.time_budget

    def _timed_out(self, belief: BeliefState, horizon: int | float, exact: dict[int, float], nodes: int,
                   start: float, upper: float = math.inf) -> PlanResult:
        """The answer when the budget ran out: the best first action whose exact value is known, or
        NOOP with the value of leaving every table alone, whichever is higher (both values of
        real plans, so lower bounds on the optimum). When not even that value fits in the budget (a
        target of many ticks), NOOP with value ``-inf``: a bound, still never NaN."""
        try:
            alone = self.tables.leave_alone(belief, horizon)
        except PlannerTimeout:
            alone = -math.inf
        action = best_action(exact) if exact else NOOP
        value = exact[action] if exact else alone
        if alone > value and NOOP not in exact:
            action, value = NOOP, alone
        return PlanResult(action, value, dict(exact), nodes, time.perf_counter() - start, timed_out=True,
                          lower=value, upper=max(upper, value))
