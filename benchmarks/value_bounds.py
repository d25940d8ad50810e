"""value_bounds at the first belief of the default restaurant with N tables: how close the best
real policy comes to the best possible episode, certified, and what the bound costs.

    python benchmarks/value_bounds.py [--tables 1,2,3] [--discount 0.95]
"""

from __future__ import annotations

import argparse
import time

from machine import describe
from policies.value_bounds import value_bounds
from restaurant_marl import Coordinator, RestaurantConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", default="1,2,3")
    parser.add_argument("--discount", type=float, default=0.95)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    print(f"whole episode (max_ticks) from the first belief; discount {args.discount}")
    print(f"{'N':>3} {'ticks':>6} {'lower':>9} {'upper':>9} {'gap':>8} {'seconds':>8}")
    for n in (int(x) for x in args.tables.split(",")):
        cfg = RestaurantConfig(n_tables=n)
        start = time.perf_counter()
        b = value_bounds(cfg, Coordinator(cfg, seed=0).belief_state(), discount=args.discount)
        print(f"{n:>3} {b.horizon:>6} {b.lower:>9.1f} {b.upper:>9.1f} {b.gap:>8.1f} {time.perf_counter() - start:>8.1f}",
              flush=True)


if __name__ == "__main__":
    main()
