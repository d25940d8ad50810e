"""Decisions per second of the Coordinator under random masked play, for N = 3, 10, 50.

    python benchmarks/coordinator.py [--decisions 20000] [--repeats 3]

Prints the best of ``repeats`` runs per N (the machine is shared; best-of is the least noisy).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from machine import describe
from restaurant_marl import Coordinator, RestaurantConfig


def throughput(cfg: RestaurantConfig, decisions: int, seed: int = 0) -> tuple[float, float]:
    """(decisions/s, table-ticks/s) of random masked play, resets included."""
    c = Coordinator(cfg, seed=seed)
    rng = np.random.default_rng(seed)
    ticks = 0
    start = time.perf_counter()
    for _ in range(decisions):
        if c.done:
            c.reset()
        legal = np.flatnonzero(c.action_mask())
        ticks += c.step(int(legal[rng.integers(len(legal))])).ticks
    elapsed = time.perf_counter() - start
    return decisions / elapsed, ticks * cfg.n_tables / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--decisions", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    print(f"random masked play, arrival_prob 0.05, best of {args.repeats}")
    print(f"{'N':>4} {'decisions/s':>12} {'table-ticks/s':>14}")
    for n in (3, 10, 50):
        cfg = RestaurantConfig(n_tables=n, arrival_prob=0.05)
        best = max(throughput(cfg, args.decisions // (1 + n // 10)) for _ in range(args.repeats))
        print(f"{n:>4} {best[0]:>12,.0f} {best[1]:>14,.0f}")


if __name__ == "__main__":
    main()
