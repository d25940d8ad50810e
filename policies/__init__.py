"""Policies and planners for restaurant-marl: baselines, the exhaustive reference, MTP.

``policies.make(name, config, **kwargs)`` builds any of them by name; ``policies.available()``
lists them with their parameters. This package imports :mod:`restaurant_marl`, never the reverse.
"""

from __future__ import annotations

import inspect
from typing import Any

from restaurant_marl import RestaurantConfig

from .base import Planner, PlanResult, Policy
from .baselines import FCFSPolicy, GreedyPolicy, RandomPolicy
from .exhaustive import ExhaustivePlanner
from .mtp import MTPPlanner
from .adaptive import AdaptiveMTPPlanner

__all__ = ["make", "available", "Policy", "Planner", "PlanResult", "RandomPolicy", "FCFSPolicy",
           "GreedyPolicy", "ExhaustivePlanner", "MTPPlanner", "AdaptiveMTPPlanner", "REGISTRY"]

REGISTRY: dict[str, type[Policy]] = {
    "random": RandomPolicy,
    "fcfs": FCFSPolicy,
    "greedy": GreedyPolicy,
    "exhaustive": ExhaustivePlanner,
    "mtp": MTPPlanner,
    "mtp-adaptive": AdaptiveMTPPlanner,
}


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
