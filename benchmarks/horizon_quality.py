"""Return and decision time of `mtp` per horizon on paired seeds: how the default horizon was chosen.

    python benchmarks/horizon_quality.py [--tables 3] [--horizons 4,5,6,7,8,9,10,11,12]
                                         [--episodes 20] [--seed 0] [--workers 2]

Receding-horizon quality is not monotone in the horizon here: a SERVE pays more the less
satisfied the table (M11), and a plan that stops just past a serve does not see the penalties
a low satisfaction brings later.
"""

from __future__ import annotations

import argparse
import time

from machine import describe
from policies.lab.evaluate import aggregate, evaluate
from restaurant_marl import RestaurantConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=3)
    parser.add_argument("--horizons", default="4,5,6,7,8,9,10,11,12")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    cfg = RestaurantConfig(n_tables=args.tables)
    print(f"machine: {describe()}")
    print(f"N = {args.tables}, seeds {args.seed} .. {args.seed + args.episodes - 1}, discount 0.95, "
          f"{args.workers} workers")
    print(f"{'h':>3} {'discounted return (95% CI)':>30} {'ticks':>6} {'mean s':>7} {'p95 s':>7} {'max s':>7}")
    for h in (int(x) for x in args.horizons.split(",")):
        start = time.perf_counter()
        results = evaluate(cfg, ["mtp"], args.episodes, args.seed, 0.95, {"mtp": {"horizon": h}}, args.workers)
        s = aggregate(results)["mtp"]
        r, d = s["discounted_return"], s["decision_seconds"]
        print(f"{h:>3} {r['mean']:>9.1f} [{r['ci95'][0]:>8.1f}, {r['ci95'][1]:>8.1f}] {s['ticks']['mean']:>6.0f} "
              f"{d['mean']:>7.3f} {d['p95']:>7.3f} {d['max']:>7.3f}   ({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
