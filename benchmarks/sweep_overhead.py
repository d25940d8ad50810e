"""Episodes per second of the sweep machinery beside a bare loop over the same episodes.

    python benchmarks/sweep_overhead.py [--episodes 400] [--workers 2] [--backends processes,ray] [--repeats 3]

Cheap policies (random, fcfs) at N=3 make the machinery's own cost visible: task generation,
the backend's submission and results, and one SQLite transaction per episode. "bare" is
``run_episode`` called in a loop in this process; "bare pool" maps it over a process pool of the
same workers, with no database. The rows without Ray run in ``--repeats`` interleaved rounds and
report their best; Ray's row is one run, on a Ray started before timing. The overhead per episode is ``1/rate - 1/bare_rate`` for the
serial row and ``1/rate - 1/pool_rate`` for the parallel ones, in milliseconds.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from machine import describe
from policies.lab import evaluate as ev
from policies.lab.backends import ProcessBackend, RayBackend, SerialBackend
from policies.lab.grid import parse_grid
from policies.lab.sweep import run_sweep, sweep_tasks


def grid(episodes: int):
    return parse_grid({"scenario": {"n_tables": 3}, "run": {"policies": ["random", "fcfs"], "seeds": episodes // 2}})


def bare(g) -> float:
    tasks = list(sweep_tasks(g, set()))
    start = time.perf_counter()
    for task in tasks:
        ev.run_episode(task)
    return len(tasks) / (time.perf_counter() - start)


def bare_pool(g, workers: int) -> float:
    tasks = list(sweep_tasks(g, set()))
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(ev.run_episode, tasks[:workers]))  # start the workers before timing
        start = time.perf_counter()
        list(pool.map(ev.run_episode, tasks, chunksize=1))
        return len(tasks) / (time.perf_counter() - start)


def swept(g, backend) -> float:
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        counts = run_sweep(g, Path(folder), backend)
        assert counts["ok"] == g.n_tasks, counts
        return g.n_tasks / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--backends", default="processes,ray")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds; each row is its best")
    args = parser.parse_args()
    g = grid(args.episodes)
    print(describe())
    print(f"{g.n_tasks} episodes (random and fcfs, N=3), episodes/s (higher is better)\n")
    print("| run | episodes/s | overhead per episode |")
    print("|---|---|---|")
    runs = {"bare": lambda: bare(g), "pool": lambda: bare_pool(g, args.workers),
            "serial": lambda: swept(g, SerialBackend())}
    if "processes" in args.backends:
        runs["processes"] = lambda: swept(g, ProcessBackend(args.workers))
    best = dict.fromkeys(runs, 0.0)
    for _ in range(args.repeats):  # interleaved rounds, best of each: the machine is shared and noisy
        for name, run in runs.items():
            best[name] = max(best[name], run())
    serial_bare, pool_bare = best["bare"], best["pool"]
    print(f"| bare loop, 1 process | {serial_bare:.1f} | - |")
    print(f"| bare pool.map, {args.workers} processes | {pool_bare:.1f} | - |")
    print(f"| sweep, processes, 1 worker | {best['serial']:.1f} | {1e3 * (1 / best['serial'] - 1 / serial_bare):.2f} ms |")
    if "processes" in runs:
        rate = best["processes"]
        print(f"| sweep, processes, {args.workers} workers | {rate:.1f} | "
              f"{1e3 * (1 / rate - 1 / pool_bare):.2f} ms |", flush=True)
    if "ray" in args.backends:
        backend = RayBackend(args.workers)
        start = time.perf_counter()
        backend.ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
        backend.ray.get([backend.ray.remote(lambda: 0).remote() for _ in range(args.workers)])  # workers up
        started = time.perf_counter() - start
        try:
            rate = swept(g, backend)  # Ray already up: the sweep joins it and leaves it running
        finally:
            backend.ray.shutdown()
        print(f"| sweep, ray (local), {args.workers} workers | {rate:.1f} | "
              f"{1e3 * (1 / rate - 1 / pool_bare):.2f} ms |", flush=True)
        print(f"\nstarting the local Ray and its workers took {started:.1f} s (once per sweep)")


if __name__ == "__main__":
    main()
