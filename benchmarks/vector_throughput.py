"""Table-ticks per second of the batched env beside Gymnasium's SyncVectorEnv of the scalar env.

    python benchmarks/vector_throughput.py [--tables 3] [--sizes 1,64,1024] [--seconds 3]

Every row runs the same loop: a uniformly random legal action per env from ``info["action_mask"]``
(drawn with one vectorized numpy call, the same for both), ``step``, autoreset, after 200 untimed
warm-up steps (the batched env builds its rule rows for the states it meets). A table-tick is
one table living one tick: a decision of ``ticks`` ticks at N tables counts ``N * ticks``. The
two envs of a row are timed one after the other, each for ``--seconds``, in one run.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

from machine import describe
import restaurant_marl


def random_legal(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One uniformly random legal action per row of a (B, n_actions) mask."""
    scores = rng.random(mask.shape) * mask
    return scores.argmax(axis=1)


def rate(env, n_tables: int, seconds: float, seed: int = 0) -> float:
    """Table-ticks per second of ``env`` over about ``seconds``."""
    _, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(200):  # warm-up, untimed
        _, _, _, _, info = env.step(random_legal(info["action_mask"], rng))
    table_ticks, start, elapsed = 0, time.perf_counter(), 0.0
    while elapsed < seconds:
        for _ in range(20):
            _, _, _, _, info = env.step(random_legal(info["action_mask"], rng))
            table_ticks += int(np.sum(info["ticks"])) * n_tables
        elapsed = time.perf_counter() - start
    return table_ticks / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, default=3)
    parser.add_argument("--sizes", default="1,64,1024")
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    print(describe())
    print(f"N={args.tables}, random legal play, table-ticks/s (higher is better)\n")
    print("| B | batched (vector_entry_point) | SyncVectorEnv of RobotEnv | ratio |")
    print("|---|---|---|---|")
    for b in sizes:
        batched = gymnasium.make_vec(restaurant_marl.ENV_ID, num_envs=b, vectorization_mode="vector_entry_point",
                                     n_tables=args.tables)
        sync = gymnasium.make_vec(restaurant_marl.ENV_ID, num_envs=b, vectorization_mode="sync", n_tables=args.tables)
        fast = rate(batched, args.tables, args.seconds)
        slow = rate(sync, args.tables, args.seconds)
        print(f"| {b} | {fast:,.0f} | {slow:,.0f} | {fast / slow:.1f}x |", flush=True)


if __name__ == "__main__":
    main()
