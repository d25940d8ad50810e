"""Agent-steps per second of our envs beside PettingZoo's tictactoe_v3, in one run.

The wrapped and raw AEC envs, and the Gymnasium robot env (decisions/s there: one agent).

    python benchmarks/env_throughput.py [--steps 60000] [--repeats 3]

Every env runs the same loop: ``last()``, a uniformly random legal action from the mask, ``step``,
and ``reset`` at the end of an episode. Needs ``pygame`` for tictactoe (pip install pygame).
"""

from __future__ import annotations

import argparse
import time
import warnings

import gymnasium
import numpy as np

from machine import describe
import restaurant_marl


def aec_rate(make, steps: int, seed: int = 0) -> float:
    env = make()
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    done = 0
    start = time.perf_counter()
    while done < steps:
        for _ in env.agent_iter():
            obs, _, term, trunc, _ = env.last()
            if term or trunc:
                action = None
            else:
                legal = np.flatnonzero(obs["action_mask"])
                action = int(legal[rng.integers(len(legal))])
            env.step(action)
            done += 1
            if done >= steps:
                break
        env.reset()
    return done / (time.perf_counter() - start)


def gym_rate(steps: int, seed: int = 0) -> float:
    env = gymnasium.make(restaurant_marl.ENV_ID)
    _, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    for _ in range(steps):
        legal = np.flatnonzero(info["action_mask"])
        _, _, term, trunc, info = env.step(int(legal[rng.integers(len(legal))]))
        if term or trunc:
            _, info = env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=60_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    from pettingzoo.classic import tictactoe_v3

    runs = {
        "tictactoe_v3 (wrapped)": lambda: aec_rate(tictactoe_v3.env, args.steps),
        "restaurant env() (wrapped)": lambda: aec_rate(restaurant_marl.env, args.steps),
        "restaurant raw_env()": lambda: aec_rate(restaurant_marl.raw_env, args.steps),
        "restaurant gymnasium.make": lambda: gym_rate(args.steps // 4),
    }
    best = {name: 0.0 for name in runs}
    for _ in range(args.repeats):  # interleaved, so every env sees the same machine load
        for name, run in runs.items():
            best[name] = max(best[name], run())
    print(f"machine: {describe()}")
    print(f"best of {args.repeats} interleaved runs, default 3-table restaurant (4 agents)")
    base = best["tictactoe_v3 (wrapped)"]
    print(f"{'env':<28} {'steps/s':>10} {'vs tictactoe':>13}")
    for name, rate in best.items():
        unit = " (decisions)" if "gymnasium" in name else ""
        print(f"{name:<28} {rate:>10,.0f} {rate / base:>12.2f}x{unit}")


if __name__ == "__main__":
    main()
