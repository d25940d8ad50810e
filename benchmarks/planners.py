"""Seconds per decision of `exhaustive` and `mtp` on the same beliefs, with value equality and speedup.

    python benchmarks/planners.py [--tables 2,3,4,6,8,12,20] [--horizons 2,3,4,6] [--decisions 8]
                                  [--budget 60] [--ask] [--cold]

A row is ``--decisions`` consecutive decisions of one seeded random-play episode of the default
restaurant with N tables (after 2N random steps, so the tables are mid-episode), planned in
order by both planners, as a robot would plan them: one planner of each kind per row, so what
mtp keeps between decisions (its single-table memo) carries over. ``--cold`` gives every
decision a fresh planner instead (nothing carried, rule tables rebuilt). `exhaustive` gets a
time budget per decision; beyond it the row says "timeout" and the speedup is a lower bound
(">").
"""

from __future__ import annotations

import argparse
import functools
import time

import numpy as np

from machine import describe
import policies
from restaurant_marl import Coordinator, RestaurantConfig


def beliefs(n_tables: int, count: int, seed: int = 0, ask: bool = False):
    """``count`` consecutive decision beliefs of a random episode (biased to act), mid-episode."""
    cfg = RestaurantConfig(n_tables=n_tables, enable_ask=ask)
    rng = np.random.default_rng(seed)
    c = Coordinator(cfg, seed=seed)
    out = []
    for step in range(2 * n_tables + count):
        if step >= 2 * n_tables:
            out.append(c.belief_state())
        legal = np.flatnonzero(c.action_mask())
        c.step(int(rng.choice(legal[1:])) if len(legal) > 1 and rng.random() < 0.85 else 0)
        if c.done:
            c.reset()
    return cfg, out


def timed(planner, belief):
    start = time.perf_counter()
    result = planner.plan(belief)
    return result, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", default="2,3,4,6,8,12,20")
    parser.add_argument("--horizons", default="2,3,4,6")
    parser.add_argument("--decisions", type=int, default=8)
    parser.add_argument("--budget", type=float, default=60.0, help="exhaustive seconds per decision")
    parser.add_argument("--ask", action="store_true", help="enable ASK (reading branches)")
    parser.add_argument("--cold", action="store_true", help="a fresh planner for every decision")
    args = parser.parse_args()
    print(f"machine: {describe()}")
    print(f"mean seconds per decision over {args.decisions} consecutive decisions per N; discount 0.95"
          + ("; ASK enabled" if args.ask else "") + ("; a fresh planner per decision" if args.cold else ""))
    print(f"{'N':>3} {'h':>2} {'exhaustive s':>13} {'mtp s':>9} {'mtp max s':>9} {'speedup':>9} {'values':>8}"
          f" {'ex nodes':>9} {'mtp nodes':>9}")
    for n in (int(x) for x in args.tables.split(",")):
        cfg, bs = beliefs(n, args.decisions, seed=n, ask=args.ask)
        for h in (int(x) for x in args.horizons.split(",")):
            make_ex = functools.partial(policies.make, "exhaustive", cfg, horizon=h, time_budget=args.budget)
            make_mtp = functools.partial(policies.make, "mtp", cfg, horizon=h)
            kept = (make_ex(), make_mtp())
            ex_times, mtp_times, equal, timeout = [], [], True, False
            ex_nodes, mtp_nodes = [], []
            for b in bs:
                ex, mtp = (make_ex(), make_mtp()) if args.cold else kept
                r_m, t_m = timed(mtp, b)
                mtp_times.append(t_m)
                mtp_nodes.append(r_m.nodes)
                if timeout:
                    continue
                r_e, t_e = timed(ex, b)
                ex_times.append(t_e)
                ex_nodes.append(r_e.nodes)
                if r_e.timed_out:
                    timeout = True
                    continue
                equal &= abs(r_e.value - r_m.value) <= 1e-9 * max(1, abs(r_e.value)) and r_e.action == r_m.action
            m_mean = float(np.mean(mtp_times))
            e_mean = float(np.mean(ex_times))
            ex_text = f"timeout>{args.budget:g}" if timeout else f"{e_mean:.4f}"
            speed = (">" if timeout else "") + f"{(args.budget if timeout else e_mean) / m_mean:,.0f}x"
            check = "n/a" if timeout else ("equal" if equal else "DIFFER")
            ex_count = "n/a" if timeout else f"{np.mean(ex_nodes):.0f}"
            print(f"{n:>3} {h:>2} {ex_text:>13} {m_mean:>9.4f} {max(mtp_times):>9.4f} {speed:>9} {check:>8}"
                  f" {ex_count:>9} {np.mean(mtp_nodes):>9.1f}", flush=True)


if __name__ == "__main__":
    main()
