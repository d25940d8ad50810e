"""What an evaluation reports: results.json (with its schema), the CSV rows, the table, the plot.

results.json is strict JSON: a statistic that does not exist (the confidence interval of one
episode) is ``null``, never ``NaN``, which standard parsers refuse. Its ``schema`` entry says
what each group of fields holds, so the file explains itself. Policies are keyed by their spec
(``mtp:horizon=6``, or a bare name), as given on the command line.
"""

from __future__ import annotations

import csv
import json
import math
import platform
from pathlib import Path
from typing import Any

from restaurant_marl import RestaurantConfig, __version__

from . import evaluate as ev

__all__ = ["SCHEMA", "make_report", "differences", "versions", "results_json", "write_csv", "format_table", "plot"]

SCHEMA: dict[str, Any] = {
    "version": 1,
    "config": "the RestaurantConfig fields of the restaurant every episode ran in",
    "episodes": "episodes per policy spec",
    "seed": "episode k used seed + k for every policy (paired seeds: the same customers' luck)",
    "discount": "the per-tick discount of discounted_return, also given to the planners",
    "policy_parameters": "per policy spec (name[:key=value...]), the keyword arguments it was built with; the "
                         "rest at their defaults",
    "versions": "the software and platform that produced this file",
    "policies": "per policy spec: {mean, std, ci95, n} of discounted_return, return, ticks and decisions, "
                "ci95 the 95% Student-t interval of the mean; std null and ci95 [null, null] with fewer than 2 "
                "episodes; "
                "decision_seconds {mean, p50, p95, max}, measured on this machine",
    "paired_differences": "'b - a': {mean, std, ci95, n} of b's discounted return minus a's on the same "
                          "seeds; std null and ci95 [null, null] with fewer than 2 seeds",
}


def make_report(config: RestaurantConfig, episodes: int, seed: int, discount: float,
                params: dict[str, dict[str, Any]], results: list[ev.EpisodeResult], names: list[str]) -> dict:
    """The content of results.json (non-finite numbers still as floats; see :func:`results_json`)."""
    return {"schema": SCHEMA, "config": config.to_dict(), "episodes": episodes, "seed": seed,
            "discount": discount, "policy_parameters": params, "versions": versions(),
            "policies": ev.aggregate(results), "paired_differences": differences(results, names)}


def differences(results: list[ev.EpisodeResult], names: list[str]) -> dict[str, Any]:
    """Every later-named policy against every earlier one (baselines first), on the same seeds."""
    rows = [r.row() for r in results]  # once, not once per pair
    return {f"{b} - {a}": ev.paired_difference(rows, b, a)
            for k, a in enumerate(names) for b in names[k + 1:]}


def versions() -> dict[str, str]:
    import gymnasium
    import numpy
    import pettingzoo
    return {"restaurant-marl": __version__, "python": platform.python_version(), "numpy": numpy.__version__,
            "gymnasium": gymnasium.__version__, "pettingzoo": pettingzoo.__version__,
            "platform": platform.platform()}


def _finite(value: Any) -> Any:
    """``value`` with NaN and infinities as None and tuples as lists: JSON without extensions."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def results_json(report: dict[str, Any]) -> str:
    return json.dumps(_finite(report), indent=2, allow_nan=False) + "\n"


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        if not rows:
            return
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def format_table(summary: dict[str, Any], diffs: dict[str, Any], discount: float, seconds: str = "p95") -> str:
    """The paired comparison table; ``seconds`` names the column beside the mean seconds per
    decision: "p95" (evaluate, which has every decision's time) or "max" (a sweep's database)."""
    width = max([14, *(len(name) + 1 for name in summary)])  # a spec may be longer than a name
    lines = [f"{'policy':<{width}} {'episodes':>8} {'discounted return (95% CI)':>34} {'return':>10} {'ticks':>6} "
             f"{'s/decision':>11} {seconds + ' s':>8} {'leave sat':>9}"]
    for name, s in summary.items():
        d = s["discounted_return"]
        ci = f"{d['mean']:10.1f} [{d['ci95'][0]:9.1f}, {d['ci95'][1]:9.1f}]"
        sat = s["mean_leave_satisfaction"]
        lines.append(f"{name:<{width}} {s['episodes']:>8} {ci:>34} {s['return']['mean']:>10.1f} "
                     f"{s['ticks']['mean']:>6.1f} {s['decision_seconds']['mean']:>11.5f} "
                     f"{s['decision_seconds'][seconds]:>8.4f} {'-' if sat is None else f'{sat:.2f}':>9}")
    for label, d in diffs.items():
        lines.append(f"paired {label}: {d['mean']:.1f}, 95% CI [{d['ci95'][0]:.1f}, {d['ci95'][1]:.1f}] "
                     f"over {d['n']} seeds (discount {discount})")
    return "\n".join(lines)


def plot(path: Path, summary: dict[str, Any]) -> None:
    """comparison.png: each policy's mean discounted return (95% CI) and seconds per decision."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    means = [summary[n]["discounted_return"]["mean"] for n in names]
    lows = [summary[n]["discounted_return"]["ci95"][0] for n in names]
    highs = [summary[n]["discounted_return"]["ci95"][1] for n in names]
    err = [[0 if math.isnan(lo) else m - lo for m, lo in zip(means, lows)],  # NaN: one episode, no CI
           [0 if math.isnan(hi) else hi - m for m, hi in zip(means, highs)]]
    secs = [summary[n]["decision_seconds"]["mean"] for n in names]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    try:
        left.bar(names, means, yerr=err, capsize=6, color="#4c72b0")
        left.set_ylabel("discounted return (mean, 95% CI)")
        left.axhline(0, color="black", linewidth=0.8)
        left.set_title("return")
        right.bar(names, secs, color="#dd8452")
        right.set_yscale("log")
        right.set_ylabel("seconds per decision (mean, log)")
        right.set_title("decision time")
        if max(map(len, names)) > 8:  # specs: slanted, so long labels do not overlap
            for axis in (left, right):
                axis.tick_params(axis="x", labelrotation=30)
                plt.setp(axis.get_xticklabels(), ha="right")
        fig.tight_layout()
        fig.savefig(path, dpi=100, format="png")
    finally:
        plt.close(fig)
