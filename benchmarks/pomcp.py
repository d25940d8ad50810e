"""Seconds per decision and discounted return of `pomcp` beside `fcfs` and `mtp`, on paired seeds.

    python benchmarks/pomcp.py [--tables 3] [--sims 200,1000] [--episodes 10] [--seed 0] [--workers 2]

Every policy plays episodes ``seed .. seed + episodes - 1`` of the same restaurant (common random
numbers, as ``restaurant-marl evaluate`` does), so the paired differences compare them on the same
customers. Needs the extra: ``pip install ".[pomdp]"``.
"""

from __future__ import annotations

import argparse
import time

from machine import describe
from policies.lab.evaluate import aggregate, evaluate, paired_difference
from restaurant_marl import RestaurantConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=3)
    parser.add_argument("--sims", default="200,1000", help="pomcp's num_sims, one row each")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    cfg = RestaurantConfig(n_tables=args.tables)
    specs = ["fcfs", "mtp"] + [f"pomcp:num_sims={int(n)}" for n in args.sims.split(",")]
    print(f"machine: {describe()}")
    print(f"N = {args.tables}, seeds {args.seed} .. {args.seed + args.episodes - 1}, discount 0.95, "
          f"{args.workers} workers; pomcp at its defaults otherwise (max_depth 20 ticks, fcfs rollouts)")
    print(f"{'policy':<20} {'discounted return (95% CI)':>30} {'ticks':>6} {'mean s':>8} {'p95 s':>8} {'max s':>8}")
    start = time.perf_counter()
    results = []
    for spec in specs:  # one policy at a time: the workers' timings are not shared with another policy's
        results += evaluate(cfg, [spec], args.episodes, args.seed, 0.95, workers=args.workers)
        s = aggregate(results)[spec]
        r, d = s["discounted_return"], s["decision_seconds"]
        print(f"{spec:<20} {r['mean']:>9.1f} [{r['ci95'][0]:>8.1f}, {r['ci95'][1]:>8.1f}] {s['ticks']['mean']:>6.0f} "
              f"{d['mean']:>8.4f} {d['p95']:>8.4f} {d['max']:>8.4f}", flush=True)
    for spec in specs[2:]:
        for other in ("fcfs", "mtp"):
            diff = paired_difference(results, spec, other)
            print(f"paired {spec} - {other}: {diff['mean']:.1f}, 95% CI [{diff['ci95'][0]:.1f}, "
                  f"{diff['ci95'][1]:.1f}]")
    print(f"wall time {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
