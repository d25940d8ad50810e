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


def available() -> dict[str, dict[str, Any]]:
    """Every policy name with its one-line description and keyword parameters (with defaults)."""
    out = {}
    for name, cls in REGISTRY.items():
        params = {p.name: p.default for p in inspect.signature(cls.__init__).parameters.values()
                  if p.name not in ("self", "config")}
        if "horizon" in params and params["horizon"] is None:
            params["horizon"] = cls.default_horizon
        doc = (cls.__doc__ or "").strip().splitlines()
        out[name] = {"description": doc[0] if doc else "", "parameters": params}
    return out


def make(name: str, config: RestaurantConfig | None = None, **kwargs: Any) -> Policy:
    """Build a policy by name; unknown names and parameters are refused with what is valid."""
    if name not in REGISTRY:
        raise ValueError(f"unknown policy {name!r}; available: {', '.join(REGISTRY)}")
    cls = REGISTRY[name]
    valid = set(available()[name]["parameters"])
    unknown = sorted(set(kwargs) - valid)
    if unknown:
        raise ValueError(f"policy {name!r} has no parameter(s) {unknown}; valid: {', '.join(sorted(valid))}")
    return cls(config if config is not None else RestaurantConfig(), **kwargs)
