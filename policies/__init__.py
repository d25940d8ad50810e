"""Policies and planners for restaurant-marl: baselines, the exhaustive reference, MTP, POMCP.

``policies.make(name, config, **kwargs)`` builds any of them by name; ``policies.available()``
lists them with their parameters; ``policies.register(name, cls)`` adds one of your own, which
``make``, ``available`` and the ``restaurant-marl`` command then run like the built-in ones.
``policies.value_bounds(config, belief)`` bounds the best possible rest of an episode. This
package imports :mod:`restaurant_marl`, never the reverse.
"""

from __future__ import annotations

import inspect
from typing import Any

from restaurant_marl import RestaurantConfig
from restaurant_marl.validate import check_flag, fail

from .base import Planner, PlanResult, Policy
from .baselines import FCFSPolicy, GreedyPolicy, RandomPolicy
from .exhaustive import ExhaustivePlanner
from .mtp import MTPPlanner
from .adaptive import AdaptiveMTPPlanner
from .pomcp import PomcpPlanner  # imports pomdp_py only when one is built (pip install ".[pomdp]")
from .value_bounds import Bounds, value_bounds
from .whittle import WhittlePolicy
from .optimal import OptimalPlanner
from .learned import SB3Policy  # imports torch and sb3-contrib only when the agent acts (pip install ".[rl]")

__all__ = ["make", "available", "register", "value_bounds", "Bounds", "Policy", "Planner", "PlanResult",
           "RandomPolicy", "FCFSPolicy", "GreedyPolicy", "ExhaustivePlanner", "MTPPlanner", "AdaptiveMTPPlanner",
           "PomcpPlanner", "WhittlePolicy", "OptimalPlanner", "SB3Policy", "REGISTRY"]

REGISTRY: dict[str, type[Policy]] = {
    "random": RandomPolicy,
    "fcfs": FCFSPolicy,
    "greedy": GreedyPolicy,
    "whittle": WhittlePolicy,
    "exhaustive": ExhaustivePlanner,
    "mtp": MTPPlanner,
    "mtp-adaptive": AdaptiveMTPPlanner,
    "optimal": OptimalPlanner,
    "pomcp": PomcpPlanner,
    "sb3": SB3Policy,
}

NAME_SEPARATORS = ",:="  # the command line's policy specs split on these (name:key=value,...)


def register(name: str, cls: type[Policy], *, replace: bool = False) -> None:
    """Add ``cls`` under ``name``: ``make``, ``available`` and ``restaurant-marl evaluate`` / ``render``
    then run it like a built-in policy. A name already taken is refused unless ``replace=True``,
    so a built-in is never shadowed by accident; registering the same class again is a no-op."""
    owner = "policies.register"
    if not isinstance(name, str) or not name or any(c in NAME_SEPARATORS or c.isspace() for c in name):
        fail(owner, "name", name, f"a non-empty str without whitespace or any of {' '.join(NAME_SEPARATORS)} "
             "(they separate the command line's policy specs)")
    if not (isinstance(cls, type) and issubclass(cls, Policy)):
        fail(owner, "cls", cls, "a subclass of policies.Policy")
    if list(inspect.signature(cls.__init__).parameters)[1:2] != ["config"]:
        fail(owner, "cls", cls, "a Policy whose __init__ takes config first (make calls cls(config, **kwargs))")
    if not check_flag(owner, "replace", replace) and REGISTRY.get(name, cls) is not cls:
        fail(owner, "name", name, f"a name not yet taken (it is {REGISTRY[name].__qualname__}'s); pass "
             "replace=True to replace it")
    REGISTRY[name] = cls


def available(config: RestaurantConfig | None = None) -> dict[str, dict[str, Any]]:
    """Every policy name with its one-line description and keyword parameters, with the defaults
    ``make(name, config)`` would use: a planner's default horizon depends on the config (MTP
    plans fewer ticks ahead in bigger restaurants), so pass the config you will build with."""
    config = config if config is not None else RestaurantConfig()
    out = {}
    for name, cls in REGISTRY.items():
        doc = (cls.__doc__ or "").strip().splitlines()
        description = doc[0].replace("``", "") if doc else ""  # plain text: reST markup reads as noise
        out[name] = {"description": description, "parameters": _parameters(cls, config)}
    return out


def _parameters(cls: type[Policy], config: RestaurantConfig) -> dict[str, Any]:
    """``cls``'s keyword parameters and their defaults for ``config`` (horizon=None resolved)."""
    params = {p.name: p.default for p in inspect.signature(cls.__init__).parameters.values()
              if p.name not in ("self", "config")}
    if "horizon" in params and params["horizon"] is None:
        params["horizon"] = cls.default_horizon_for(config)
    return params


def make(name: str, config: RestaurantConfig | None = None, **kwargs: Any) -> Policy:
    """Build a policy by name; unknown names and parameters are refused with what is valid."""
    if not isinstance(name, str) or name not in REGISTRY:
        raise ValueError(f"unknown policy {name!r}; available: {', '.join(REGISTRY)}")
    cls = REGISTRY[name]
    config = config if config is not None else RestaurantConfig()
    valid = set(_parameters(cls, config))
    unknown = sorted(set(kwargs) - valid)
    if unknown:
        raise ValueError(f"policy {name!r} has no parameter(s) {unknown}; valid: {', '.join(sorted(valid))}")
    return cls(config, **kwargs)
