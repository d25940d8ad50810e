"""``restaurant-marl sweep`` and ``report``: a grid's episodes into SQLite, resumable, and their tables.

A sweep turns a grid (:mod:`policies.lab.grid`) into one task per (scenario, policy, seed),
skips those the database already holds as 'ok', and runs the rest on a backend
(:mod:`policies.lab.backends`), storing each episode as it ends (:mod:`policies.lab.store`).
Episodes are the same ``run_episode`` as ``evaluate``'s, seeded by their seed alone, so a
grid gives the same rows on any backend and worker count (timings aside). The report reads the
database back through ``evaluate``'s own tabulation (``summarize``, ``paired_difference``,
``format_table``).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any, Callable, Iterator

from restaurant_marl import RestaurantConfig

from . import evaluate as ev
from . import report
from .backends import Outcome
from .grid import Grid
from .store import Store, scenario_key

__all__ = ["sweep_tasks", "run_sweep", "load_report", "format_report", "plot_report"]


def sweep_tasks(grid: Grid, finished: set[tuple[str, str, int]]) -> Iterator[ev.Task]:
    """The grid's episodes not yet finished, scenario by scenario, policy by policy, seed by seed."""
    for config in grid.scenarios:
        key = scenario_key(config)
        for spec in grid.policies:
            for task in ev.episode_tasks(config, [spec], len(grid.seeds), grid.seeds.start, grid.discount,
                                         grid.params):
                if (key, spec, task.seed) not in finished:
                    yield task


def run_sweep(grid: Grid, folder: Path, backend, on_outcome: Callable[[Outcome], None] | None = None,
              progress: bool = False) -> dict[str, int]:
    """Run what the database lacks; returns the counts (tasks, skipped, ok, failed)."""
    with Store(folder) as store:
        store.claim_discount(grid.discount)
        store.add_grid(list(grid.swept), list(grid.policies), [scenario_key(c) for c in grid.scenarios])
        finished = store.finished()
        keys = {scenario_key(c) for c in grid.scenarios}
        skipped = sum(1 for k, p, s in finished if k in keys and p in grid.params and s in grid.seeds)
        counts = {"tasks": grid.n_tasks, "skipped": skipped, "ok": 0, "failed": 0}
        bar = _bar(grid.n_tasks - skipped) if progress else None
        memo: dict[RestaurantConfig, str] = {}
        try:
            for outcome in backend.run(sweep_tasks(grid, finished)):
                config = outcome.task.config
                store.record(outcome, memo.setdefault(config, scenario_key(config)))
                counts["ok" if outcome.error is None else "failed"] += 1
                if on_outcome is not None:
                    on_outcome(outcome)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(failed=counts["failed"], refresh=False)
        finally:
            if bar is not None:
                bar.close()
    return counts


def _bar(total: int):
    from tqdm import tqdm
    return tqdm(total=total, desc="episodes", unit="ep", file=sys.stderr)


# -- the report ------------------------------------------------------------------------------
def load_report(folder: Path) -> dict[str, Any]:
    """Per scenario: its config, swept values, the policies' statistics, and paired differences
    to the best policy; plus the failed episodes."""
    with Store(folder, create=False) as store:
        rows = list(store.rows())
        discount, swept = store.discount(), store.listed("swept")
        order, scenario_order = store.listed("policies"), store.listed("scenarios")
    rank = {p: k for k, p in enumerate(order)}
    where = {key: k for k, key in enumerate(scenario_order)}
    rows.sort(key=lambda r: (where.get(r["scenario"], len(where)), rank.get(r["policy"], len(rank))))  # the grids'
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] == "failed"]
    configs = {key: json.loads(key) for key in dict.fromkeys(r["scenario"] for r in rows)}
    varying = [f for f in swept if f in _varying(list(configs.values()))]
    shown = varying + _distinguishing(list(configs.values()), varying)
    scenarios = []
    for key, config in configs.items():
        mine = [r for r in ok if r["scenario"] == key]
        stats = ev.summarize(mine)
        best = max(stats, key=lambda p: stats[p]["discounted_return"]["mean"]) if stats else None
        diffs = {f"{p} - {best}": ev.paired_difference(mine, p, best) for p in stats if p != best}
        scenarios.append({"key": key, "config": config, "point": {f: config[f] for f in shown}, "policies": stats,
                          "best": best, "paired_differences": diffs,
                          "failed": sum(1 for r in failed if r["scenario"] == key)})
    points = {s["key"]: s["point"] for s in scenarios}
    return {"discount": discount, "varying": varying, "scenarios": scenarios, "episodes": len(ok), "rows": ok,
            "failed": [{"point": points.get(r["scenario"], {}), **{k: r[k] for k in ("policy", "seed", "error")}}
                       for r in failed]}


def _distinguishing(configs: list[dict[str, Any]], swept: list[str]) -> list[str]:
    """Fields beyond the swept ones that tell apart scenarios with the same swept values (a fixed
    value changed between two grids), so no two scenarios share a heading."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for c in configs:
        groups.setdefault(json.dumps([c[f] for f in swept]), []).append(c)
    fields = [f for f in (configs[0] if configs else {}) if f not in swept]
    return [f for f in fields if any(any(c[f] != g[0][f] for c in g) for g in groups.values())]


def _varying(configs: list[dict[str, Any]]) -> list[str]:
    """The fields whose value differs between scenarios: what the sweep swept."""
    if not configs:
        return []
    return [f for f in configs[0] if any(c[f] != configs[0][f] for c in configs)]


def format_report(content: dict[str, Any]) -> str:
    if not content["scenarios"]:
        return "no episodes in the database yet"
    lines = []
    for scenario in content["scenarios"]:
        point = _heading(scenario["point"])
        failed = f", {scenario['failed']} failed" if scenario["failed"] else ""
        lines.append(f"\n== {point}{failed} ==")
        if scenario["policies"]:
            lines.append(report.format_table(scenario["policies"], scenario["paired_differences"],
                                             content["discount"], seconds="max"))
    if content["failed"]:
        lines.append(f"\n{len(content['failed'])} failed episodes (each traceback is in the database's error column):")
    for row in content["failed"][:20]:
        last = row["error"].strip().splitlines()[-1] if row["error"] else ""
        lines.append(f"failed: {_heading(row['point'])}: {row['policy']} seed {row['seed']}: {last}")
    if len(content["failed"]) > 20:
        lines.append(f"... and {len(content['failed']) - 20} more")
    return "\n".join(lines).lstrip("\n")


def _heading(point: dict[str, Any]) -> str:
    """A scenario's name: its fields as TOML writes them (``enable_ask=false``)."""
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in point.items()) or "the one scenario"


def plot_report(path: Path, content: dict[str, Any]) -> None:
    """report.png: per swept field, each policy's mean return (95% CI) and seconds per decision
    (log axis) against the field's values, episodes pooled over the other fields (``summarize``
    of those rows, as the tables)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fields = content["varying"] or ["n_tables"]
    fig, axes = plt.subplots(2, len(fields), figsize=(5 * len(fields), 7), squeeze=False)
    try:
        rows = content["rows"]  # in the grids' order, policies too
        policies = list(dict.fromkeys(r["policy"] for r in rows))
        for col, field in enumerate(fields):
            value_of = {r["scenario"]: json.dumps(json.loads(r["scenario"])[field]) for r in rows}
            values = [json.loads(v) for v in dict.fromkeys(value_of.values())]
            numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
            if numeric:
                values.sort()  # a line from left to right, whatever order the episodes were stored in
            labels = values if numeric else [json.dumps(v) for v in values]
            xs = labels if numeric else list(range(len(values)))
            span = (max(xs) - min(xs)) if len(xs) > 1 else 1.0
            for k, policy in enumerate(policies):
                shift = (k - (len(policies) - 1) / 2) * 0.012 * span  # side by side: equal values stay visible
                at = [x + shift for x in xs]
                means, errs, secs = [], [], []
                for value in values:
                    text = json.dumps(value)
                    mine = [r for r in rows if r["policy"] == policy and value_of[r["scenario"]] == text]
                    stats = ev.summarize(mine).get(policy)
                    if stats is None:  # this policy has no episode at this value
                        means.append(math.nan)
                        errs.append(0.0)
                        secs.append(math.nan)
                        continue
                    ret = stats["discounted_return"]
                    means.append(ret["mean"])
                    errs.append(0.0 if math.isnan(ret["ci95"][0]) else ret["mean"] - ret["ci95"][0])
                    secs.append(stats["decision_seconds"]["mean"])
                axes[0][col].errorbar(at, means, yerr=errs, marker="o", capsize=4, label=policy)
                axes[1][col].plot(at, secs, marker="o", label=policy)
            for row in (0, 1):
                axes[row][col].set_xlabel(field)
                if not numeric:
                    axes[row][col].set_xticks(xs, [str(v) for v in labels])
            if numeric and all(isinstance(v, int) for v in values):
                for row in (0, 1):
                    axes[row][col].xaxis.set_major_locator(MaxNLocator(integer=True))
            axes[0][col].set_ylabel("discounted return (mean, 95% CI)")
            axes[1][col].set_ylabel("seconds per decision (mean, log)")
            axes[1][col].set_yscale("log")
        axes[0][0].legend(fontsize="small")
        fig.tight_layout()
        fig.savefig(path, dpi=100, format="png")
    finally:
        plt.close(fig)
