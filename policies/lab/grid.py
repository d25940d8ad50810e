"""Sweep grids: a TOML file naming scenarios (RestaurantConfig fields), policies, seeds and a discount.

```toml
[scenario]            # RestaurantConfig fields: a list is swept, a scalar is fixed
n_tables = [2, 3, 6]
enable_ask = false
grid = {sweep = [[11, 11], [15, 15]]}   # a field whose value is itself a list: sweep it this way
[run]
policies = ["fcfs", "mtp:horizon=6"]    # the specs of `evaluate`
seeds = 20            # seeds 0..19; or [start, count]
discount = 0.95       # optional, 0.95
```

The scenarios are the product of the swept lists, in the file's order. Every scenario is built
and every policy spec built once in every scenario before any episode runs, so a bad field, value
or policy is a :class:`GridError` naming it, never a failure halfway through a sweep.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import policies
from restaurant_marl import RestaurantConfig

from .scenario import ScenarioError, read_toml
from .specs import parse_specs

__all__ = ["Grid", "GridError", "load_grid", "parse_grid", "SEQUENCE_FIELDS", "MAX_TASKS", "MAX_SCENARIOS"]

SEQUENCE_FIELDS = ("grid", "robot_start", "table_positions", "penalty_bases", "initial_satisfaction")
MAX_TASKS = 10_000_000  # a grid that expands past this is a typo, not a study
MAX_SCENARIOS = 10_000  # each is built, and every policy built in it, before the sweep starts
MAX_SEED = 2**63 - 1  # SQLite's INTEGER
_RUN_KEYS = ("policies", "seeds", "discount")


class GridError(ValueError):
    """A grid file that does not give a valid sweep."""


@dataclass(frozen=True)
class Grid:
    """A checked grid: its scenarios, what each sweeps, the policy specs, seeds and discount."""

    scenarios: tuple[RestaurantConfig, ...]
    swept: dict[str, tuple[Any, ...]]  # field -> its values, in the file's order
    points: tuple[dict[str, Any], ...]  # per scenario, its swept fields' values
    policies: tuple[str, ...]  # specs, as written: the results' labels
    params: dict[str, dict[str, Any]]  # per spec, what it is built with
    seeds: range
    discount: float

    @property
    def n_tasks(self) -> int:
        return len(self.scenarios) * len(self.policies) * len(self.seeds)


def load_grid(path: str) -> Grid:
    try:
        document = read_toml(path)
    except ScenarioError as err:
        raise GridError(str(err).replace("scenario", "grid", 1)) from None
    return parse_grid(document, str(path))


def parse_grid(document: dict[str, Any], source: str = "grid") -> Grid:
    unknown = sorted(set(document) - {"scenario", "run"})
    if unknown:
        raise GridError(f"{source}: unknown table(s) {unknown}; a grid has [scenario] and [run]")
    scenario, run = document.get("scenario", {}), document.get("run")
    if not isinstance(scenario, dict):
        raise GridError(f"{source}: 'scenario' must be a table of RestaurantConfig fields")
    if not isinstance(run, dict):
        raise GridError(f"{source}: a grid needs a [run] table with policies = [...] and seeds = N")
    swept, fixed = _axes(source, scenario)
    discount = _discount(source, run)
    seeds = _seeds(source, run.get("seeds"))
    unknown = sorted(set(run) - set(_RUN_KEYS))
    if unknown:
        raise GridError(f"{source}: [run] has unknown key(s) {unknown}; allowed {list(_RUN_KEYS)}")
    n_scenarios = math.prod(len(v) for v in swept.values())
    n_policies = len(run["policies"]) if isinstance(run.get("policies"), list) else 1
    if n_scenarios > MAX_SCENARIOS or n_scenarios * n_policies * len(seeds) > MAX_TASKS:  # counted before building
        raise GridError(f"{source}: {n_scenarios} scenarios x {n_policies} policies x {len(seeds)} seeds: at most "
                        f"{MAX_SCENARIOS} scenarios and {MAX_TASKS} episodes")
    points = [dict(zip(swept, values)) for values in itertools.product(*swept.values())]
    scenarios = [_config(source, {**fixed, **point}) for point in points]
    specs, params = _policies(source, run.get("policies"), scenarios, points, discount)
    return Grid(tuple(scenarios), {k: tuple(v) for k, v in swept.items()}, tuple(points), specs, params, seeds,
                discount)


def _axes(source: str, scenario: dict[str, Any]) -> tuple[dict[str, list], dict[str, Any]]:
    """Split the fields into swept lists and fixed values; refuse unknown fields by name."""
    names = RestaurantConfig.field_names()
    unknown = sorted(set(scenario) - set(names))
    if unknown:
        raise GridError(f"{source}: [scenario] field(s) {unknown} are not RestaurantConfig fields; allowed: "
                        f"{', '.join(names)}")
    swept, fixed = {}, {}
    for name, value in scenario.items():
        if isinstance(value, dict):
            if set(value) != {"sweep"} or not isinstance(value["sweep"], list) or not value["sweep"]:
                raise GridError(f"{source}: [scenario] {name} = {value!r}: a table here must be {{sweep = [v1, v2, "
                                "...]}}, a non-empty list of values")
            swept[name] = value["sweep"]
        elif isinstance(value, list) and name not in SEQUENCE_FIELDS:
            if not value:
                raise GridError(f"{source}: [scenario] {name} = []: a swept field needs at least one value")
            swept[name] = value
        else:
            fixed[name] = value
    return swept, fixed


def _config(source: str, values: dict[str, Any]) -> RestaurantConfig:
    try:
        return RestaurantConfig.from_mapping(values)
    except (ValueError, TypeError, OverflowError) as err:
        shown = ", ".join(f"{k}={v!r}" for k, v in values.items())
        raise GridError(f"{source}: the scenario {{{shown}}} is invalid: {err}") from None


def _seeds(source: str, value: Any) -> range:
    def whole(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    if whole(value) and 1 <= value <= MAX_SEED:
        return range(value)
    if isinstance(value, list) and len(value) == 2 and all(whole(v) for v in value) and value[0] >= 0 \
            and value[1] >= 1 and value[0] + value[1] - 1 <= MAX_SEED:
        return range(value[0], value[0] + value[1])
    raise GridError(f"{source}: [run] seeds = {value!r} is invalid: allowed a count N >= 1 (seeds 0..N-1) or "
                    f"[start, count] with start >= 0, count >= 1 and start + count - 1 <= {MAX_SEED}")


def _discount(source: str, run: dict[str, Any]) -> float:
    value = run.get("discount", 0.95)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1:
        raise GridError(f"{source}: [run] discount = {value!r} is invalid: allowed a number in (0, 1]")
    return float(value)


def _policies(source: str, value: Any, scenarios: list[RestaurantConfig], points: list[dict[str, Any]],
              discount: float) -> tuple[tuple[str, ...], dict[str, dict[str, Any]]]:
    """The specs, each built once in every scenario (a planner refuses some configs: ASK, size)."""
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and "," not in v for v in value):
        raise GridError(f"{source}: [run] policies = {value!r} is invalid: allowed a non-empty list of policy "
                        "specs such as [\"fcfs\", \"mtp:horizon=6\"], one spec per item (no commas)")
    try:
        specs = parse_specs(",".join(value))
    except ValueError as err:
        raise GridError(f"{source}: [run] policies: {str(err).replace('--policies', 'the list')}") from None
    params = {}
    for spec in specs:
        accepted = policies.available(scenarios[0]).get(spec.name, {"parameters": {}})["parameters"]
        built = {"discount": discount} if "discount" in accepted else {}
        built.update(spec.params)
        for config, point in zip(scenarios, points):
            try:
                policies.make(spec.name, config, **built)
            except (ValueError, TypeError) as err:
                where = ", ".join(f"{k}={v!r}" for k, v in point.items()) or "the one scenario"
                raise GridError(f"{source}: [run] policy {spec.label!r} in the scenario {where}: {err}") from None
        params[spec.label] = built
    return tuple(params), params
