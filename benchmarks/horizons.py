"""Seconds per decision of `mtp` over whole episodes, per horizon: how the default horizons were chosen.

    python benchmarks/horizons.py [--cases 3:off:10,11,12 6:off:8,10 ...] [--episodes 3] [--cap 40]

A case is N:ASK:horizons, e.g. ``6:off:8,10`` (6 tables, ASK off, horizons 8 and 10). Each episode starts from seed 0, 1, ...; the policy is mtp itself, one
planner per row (what it keeps between decisions carries over, as on a robot), at most
``--cap`` decisions per episode.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from machine import describe
import policies
from restaurant_marl import Coordinator, RestaurantConfig

DEFAULT_CASES = ["3:off:11,12", "6:off:8,10", "12:off:6,8", "20:off:6", "3:on:5,6", "6:on:4,5"]


def latencies(cfg: RestaurantConfig, horizon: int, episodes: int, cap: int) -> list[float]:
    planner = policies.make("mtp", cfg, horizon=horizon)
    out = []
    for seed in range(episodes):
        c = Coordinator(cfg, seed=seed)
        for _ in range(cap):
            if c.done:
                break
            start = time.perf_counter()
            action = planner.act_belief(c.belief_state())
            out.append(time.perf_counter() - start)
            c.step(action)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="*", default=DEFAULT_CASES)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--cap", type=int, default=40, help="decisions per episode at most")
    args = parser.parse_args()
    print(f"machine: {describe()}")
    print(f"{'N':>3} {'ASK':>4} {'h':>3} {'decisions':>9} {'mean s':>8} {'p95 s':>8} {'max s':>8}")
    for case in args.cases:
        n, ask, horizons = case.split(":")
        cfg = RestaurantConfig(n_tables=int(n), enable_ask=ask == "on")
        for h in (int(x) for x in horizons.split(",")):
            t = latencies(cfg, h, args.episodes, args.cap)
            print(f"{n:>3} {ask:>4} {h:>3} {len(t):>9} {np.mean(t):>8.3f} {np.percentile(t, 95):>8.3f} "
                  f"{max(t):>8.3f}", flush=True)


if __name__ == "__main__":
    main()
