"""This checkout's `mtp` against another revision's, side by side in one process.

    python benchmarks/compare_versions.py REV [--cases 6:3 8:4 12:6] [--decisions 40] [--repeats 5]

Extracts ``policies/`` at git revision REV into a temporary package and, per case N:h (default
restaurant, N tables, horizon h), plays one episode with REV's mtp, then plans its decisions in
order with a fresh pair of planners per repetition, REV's and this checkout's interleaved
decision by decision (so the machine's noise hits both alike). Prints each one's mean seconds
per decision (best repetition) and the ratio. ``restaurant_marl`` is this checkout's for both,
so REV must plan with it; both must choose the same action at every decision.
"""

from __future__ import annotations

import argparse
import importlib
import io
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

from machine import describe
import policies
from restaurant_marl import Coordinator, RestaurantConfig

ROOT = Path(__file__).resolve().parents[1]


def load_policies_at(rev: str, into: Path):
    """REV's ``policies`` package, imported as ``policies_at_rev`` (its imports are relative)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "policies"],
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    (into / "policies").rename(into / "policies_at_rev")
    sys.path.insert(0, str(into))
    try:
        return importlib.import_module("policies_at_rev")
    except ImportError as err:
        raise SystemExit(f"revision {rev}'s policies cannot run on this checkout's restaurant_marl ({err}); "
                         "compare against a revision whose policies use the same restaurant_marl API") from None


def episode(old, cfg: RestaurantConfig, horizon: int, decisions: int, seed: int) -> list:
    planner, c, beliefs = old.make("mtp", cfg, horizon=horizon), Coordinator(cfg, seed=seed), []
    while len(beliefs) < decisions and not c.done:
        beliefs.append(c.belief_state())
        c.step(planner.plan(beliefs[-1]).action)
    return beliefs


def compare(old, cfg: RestaurantConfig, horizon: int, beliefs: list, repeats: int) -> tuple[float, float]:
    best_old, best_new = np.inf, np.inf
    for _ in range(repeats):
        p_old, p_new = old.make("mtp", cfg, horizon=horizon), policies.make("mtp", cfg, horizon=horizon)
        t_old = t_new = 0.0
        for b in beliefs:
            start = time.perf_counter()
            a_old = p_old.plan(b).action
            middle = time.perf_counter()
            a_new = p_new.plan(b).action
            t_old, t_new = t_old + middle - start, t_new + time.perf_counter() - middle
            if a_old != a_new:
                raise SystemExit(f"the two revisions disagree: action {a_old} vs {a_new}")
        best_old, best_new = min(best_old, t_old / len(beliefs)), min(best_new, t_new / len(beliefs))
    return best_old, best_new


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rev", help="a git revision, e.g. HEAD~3 or a commit id")
    parser.add_argument("--cases", nargs="+", default=["6:3", "8:4", "12:6"], help="N:h")
    parser.add_argument("--decisions", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"machine: {describe()}")
    print(f"mtp at {args.rev} vs this checkout, one episode per case, best of {args.repeats} repetitions")
    print(f"{'N':>3} {'h':>2} {'decisions':>9} {'rev ms':>8} {'this ms':>8} {'this/rev':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        old = load_policies_at(args.rev, Path(tmp))
        for case in args.cases:
            n, h = (int(x) for x in case.split(":"))
            cfg = RestaurantConfig(n_tables=n)
            beliefs = episode(old, cfg, h, args.decisions, seed=n)
            t_old, t_new = compare(old, cfg, h, beliefs, args.repeats)
            print(f"{n:>3} {h:>2} {len(beliefs):>9} {t_old * 1e3:>8.2f} {t_new * 1e3:>8.2f} {t_new / t_old:>9.2f}",
                  flush=True)


if __name__ == "__main__":
    main()
