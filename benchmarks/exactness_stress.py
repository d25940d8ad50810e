"""A stress check, not a speed figure: mtp against exhaustive on random configs and beliefs.

    python benchmarks/exactness_stress.py [--seconds 240] [--seed 123] [--discount 1]

Draws N in 2..7, h in 2..5, ASK, goto_accrues_wait_penalty, arrivals, time_max and the discount
at random, plans two mid-episode beliefs per draw with both planners, and prints every case
where the values differ by more than 1e-9 (relative) or the actions differ. ``--discount`` fixes
the discount instead (the draws stay the same, so a seed's configs and beliefs do too): at 1,
equal-valued plans tie to the last bit, where a rounding slip changes the action.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from machine import describe
import policies
from restaurant_marl import RestaurantConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_planners import mid_episode_beliefs  # noqa: E402


def random_config(rng: np.random.Generator) -> tuple[RestaurantConfig, int, float]:
    n, h = int(rng.integers(2, 8)), int(rng.integers(2, 6))
    ask, arrivals = bool(rng.random() < 0.4), float(rng.choice([0.0, 0.0, 0.1]))
    h = min(h, 4) if ask else h
    n = min(n, 4) if arrivals else n
    cfg = RestaurantConfig(n_tables=n, enable_ask=ask, goto_accrues_wait_penalty=bool(rng.random() < 0.5),
                           arrival_prob=arrivals, time_max=[None, 5, 9][int(rng.integers(3))])
    return cfg, h, float(rng.choice([0.95, 1.0, 0.8]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=240.0)
    parser.add_argument("--seed", type=int, default=123)
    parser.add_argument("--discount", type=float, default=None,
                        help="use this discount in (0, 1] for every draw instead of drawing it")
    args = parser.parse_args()
    if args.discount is not None:
        try:  # the planners' own check of the discount (policies/base.py), before any draw
            policies.make("exhaustive", RestaurantConfig(), discount=args.discount)
        except ValueError as err:
            parser.error(f"--discount: {err}")
    print(f"machine: {describe()}")
    rng = np.random.default_rng(args.seed)
    checked = mismatches = 0
    start = time.perf_counter()
    while time.perf_counter() - start < args.seconds:
        cfg, h, gamma = random_config(rng)
        gamma = gamma if args.discount is None else args.discount
        for belief in mid_episode_beliefs(cfg, 2, seed=int(rng.integers(10**6))):
            ex = policies.make("exhaustive", cfg, horizon=h, discount=gamma, time_budget=20).plan(belief)
            if ex.timed_out:
                continue
            mtp = policies.make("mtp", cfg, horizon=h, discount=gamma).plan(belief)
            checked += 1
            if abs(mtp.value - ex.value) > 1e-9 * max(1.0, abs(ex.value)) or mtp.action != ex.action:
                mismatches += 1
                print(f"MISMATCH {cfg} h={h} gamma={gamma}: exhaustive {ex.value} a={ex.action}, "
                      f"mtp {mtp.value} a={mtp.action}", flush=True)
    print(f"checked {checked} beliefs in {args.seconds:g} s: {mismatches} mismatches")


if __name__ == "__main__":
    main()
