"""How close each policy comes to the best possible evening: one table per scenario.

    python benchmarks/quality.py [--scenarios n3,n6,n12,n3-ask,n6-arrivals] [--episodes 100]
                                 [--slow-episodes 30] [--policies ...] [--seed 0] [--workers 2]

Rows: the policies (``name[:key=value]`` specs); columns: mean discounted return with its 95%
CI over paired seeds, the paired difference to the best row with its CI, seconds per decision
(mean, p95), and the gap of the best row to ``value_bounds``' certified upper bound at the
first belief. Policies in ``SLOW`` run ``--slow-episodes`` seeds (the table says so); the paired
differences then use the seeds both ran. ``optimal`` joins a scenario only where it finishes
(no ASK or arrivals; it is refused elsewhere), and then every row's regret to it is shown.
"""

from __future__ import annotations

import argparse
import time

from machine import describe
from policies import value_bounds
from policies.lab.evaluate import aggregate, evaluate, paired_difference
from restaurant_marl import BeliefModel, RestaurantConfig

SCENARIOS = {
    "n3": {"n_tables": 3},
    "n6": {"n_tables": 6},
    "n12": {"n_tables": 12},
    "n3-ask": {"n_tables": 3, "enable_ask": True},
    "n6-arrivals": {"n_tables": 6, "arrival_prob": 0.05},
}
POLICIES = ("fcfs,greedy,whittle,pomcp:num_sims=200,pomcp:num_sims=1000,mtp:horizon=4,mtp:horizon=6,"
            "mtp:horizon=8,mtp:horizon=10,mtp-adaptive")
SLOW = ("pomcp", "mtp-adaptive", "mtp:horizon=10", "optimal")


def _run(cfg: RestaurantConfig, specs: list[str], episodes: int, slow: int, seed: int, workers: int) -> list:
    results = []
    for spec in specs:
        n = slow if spec.startswith(SLOW) else episodes
        results += evaluate(cfg, [spec], n, seed, 0.95, None, workers)
    return results


def table(key: str, specs: list[str], episodes: int, slow: int, seed: int, workers: int) -> None:
    cfg = RestaurantConfig(**SCENARIOS[key])
    start = time.perf_counter()
    results = _run(cfg, specs, episodes, slow, seed, workers)
    stats = aggregate(results)
    best = max(stats, key=lambda s: stats[s]["discounted_return"]["mean"])
    first = BeliefModel(cfg).initial_belief()
    bounds = value_bounds(cfg, first) if cfg.n_tables <= 6 else None
    print(f"\n## {key}: {SCENARIOS[key]}, seeds from {seed}, discount 0.95")
    print(f"{'policy':<28} {'n':>4} {'discounted return (95% CI)':>30} {'vs best (95% CI)':>28} "
          f"{'mean s':>8} {'p95 s':>8}")
    for spec, s in stats.items():
        r, d = s["discounted_return"], s["decision_seconds"]
        vs = "best" if spec == best else _diff(paired_difference(results, best, spec), negate=True)
        print(f"{spec:<28} {r['n']:>4} {r['mean']:>9.1f} [{r['ci95'][0]:>8.1f}, {r['ci95'][1]:>8.1f}] {vs:>28} "
              f"{d['mean']:>8.4f} {d['p95']:>8.4f}")
    if bounds is not None:
        gap = bounds.upper - stats[best]["discounted_return"]["mean"]
        print(f"value_bounds at the first belief: lower {bounds.lower:.1f}, upper {bounds.upper:.1f}; "
              f"best row's gap to the upper bound {gap:.1f}")
    else:
        print("value_bounds: not computed at this N (its single-table states grow like time_max^2)")
    print(f"({time.perf_counter() - start:.0f} s)", flush=True)


def _diff(d: dict, negate: bool = False) -> str:
    sign = -1.0 if negate else 1.0
    lo, hi = sorted((sign * d["ci95"][0], sign * d["ci95"][1]))
    return f"{sign * d['mean']:.1f} [{lo:.1f}, {hi:.1f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--policies", default=POLICIES)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--slow-episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    print(f"{args.episodes} paired seeds per row, {args.slow_episodes} for {', '.join(SLOW)}; {args.workers} workers")
    for key in args.scenarios.split(","):
        table(key, args.policies.split(","), args.episodes, args.slow_episodes, args.seed, args.workers)


if __name__ == "__main__":
    main()
