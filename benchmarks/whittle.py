"""Seconds per decision of `whittle` as N grows: the first episode (chunks computed as states
appear) and the same episode again (every index cached), beside `fcfs`.

    python benchmarks/whittle.py [--tables 3,12,100] [--decisions 300] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import policies
from machine import describe
from restaurant_marl import Coordinator, RestaurantConfig


def episode(policy, cfg: RestaurantConfig, seed: int, decisions: int) -> list[float]:
    """Seconds of each of the first ``decisions`` decisions of one seeded episode."""
    coord, seconds = Coordinator(cfg, seed=seed), []
    while not coord.done and len(seconds) < decisions:
        belief = coord.belief_state()
        start = time.perf_counter()
        action = policy.act_belief(belief)
        seconds.append(time.perf_counter() - start)
        coord.step(action)
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", default="3,12,100")
    parser.add_argument("--decisions", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    print(f"the first {args.decisions} decisions of the episode with seed {args.seed}; milliseconds per decision")
    print(f"{'N':>4} {'whittle, first (mean)':>22} {'chunks':>7} {'whittle, cached (mean, p95)':>28} "
          f"{'fcfs (mean)':>12}")
    for n in (int(x) for x in args.tables.split(",")):
        cfg = RestaurantConfig(n_tables=n)
        whittle = policies.make("whittle", cfg)
        first = episode(whittle, cfg, args.seed, args.decisions)
        chunks = whittle.indices.chunks
        again = np.array(episode(whittle, cfg, args.seed, args.decisions)) * 1e3
        fcfs = np.mean(episode(policies.make("fcfs", cfg), cfg, args.seed, args.decisions)) * 1e3
        print(f"{n:>4} {np.mean(first) * 1e3:>22.3f} {chunks:>7} {again.mean():>17.3f} {np.percentile(again, 95):>10.3f} "
              f"{fcfs:>12.3f}", flush=True)


if __name__ == "__main__":
    main()
