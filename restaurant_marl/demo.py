"""A short scripted episode printed to the terminal: ``restaurant-marl-demo [--tables N] [--seed S]``.

The script is a plain rule (serve here if possible, else walk to the table that has
waited longest, else wait); the planners live in ``policies``.
"""

from __future__ import annotations

import argparse

import numpy as np

from .actions import NOOP, Kind, action_name, encode_action
from .config import RestaurantConfig
from .coordinator import Coordinator

REQUESTS = ("empty", "menu", "order", "food", "drinks", "bill", "cash", "collect", "clean")


def scripted_action(c: Coordinator) -> int:
    cfg, mask = c.config, c.action_mask()
    here = [i for i, cell in enumerate(cfg.table_positions) if cell == c.robot_position]
    for i in here:
        for kind in (Kind.SERVE, Kind.FOOD_NOT_READY):
            a = encode_action(cfg, kind, i)
            if mask[a]:
                return a
    waiting = [(obs[7], -i) for i, obs in enumerate(c.observations())
               if obs[3] != 0 and mask[encode_action(cfg, Kind.GOTO, i)]
               and (obs[3] != 3 or obs[2] == 2) and not (obs[3] == 5 and (obs[0] < 3 or obs[1] < 3))]
    if waiting:
        return encode_action(cfg, Kind.GOTO, -max(waiting)[1])
    return NOOP


def describe_tables(c: Coordinator) -> str:
    parts = []
    for i, obs in enumerate(c.observations()):
        mean = float(np.dot(np.arange(c.config.sat_max + 1), c.belief(i)))
        parts.append(f"T{i}:{REQUESTS[obs[3]]:<7} E[sat]={mean:.2f}")
    return "  ".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="restaurant-marl-demo", description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=3, help="number of tables (default 3)")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    args = parser.parse_args(argv)
    try:
        cfg = RestaurantConfig(n_tables=args.tables)
    except ValueError as err:
        parser.error(str(err))
    c = Coordinator(cfg, seed=args.seed)
    total = 0.0
    print(f"restaurant: {cfg.n_tables} tables at {cfg.table_positions}, robot at {cfg.robot_start}")
    print(f"{'tick':>4}  {'action':<18} {'reward':>9}  tables")
    while not c.done:
        a = scripted_action(c)
        r = c.step(a)
        total += r.reward
        print(f"{c.tick:>4}  {action_name(cfg, a):<18} {r.reward:>9.2f}  {describe_tables(c)}")
    end = "every table served and cleaned" if c.terminated else f"truncated at {cfg.max_ticks} ticks"
    print(f"episode over after {c.tick} ticks ({end}); return {total:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
