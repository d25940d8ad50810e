"""Random masked play of whole episodes, through the PettingZoo AEC loop and through gymnasium.make.

    python examples/random_play.py [--episodes 2] [--tables 3] [--seed 0]
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np

import restaurant_marl


def aec_episode(seed: int, n_tables: int) -> tuple[float, int]:
    env = restaurant_marl.env(n_tables=n_tables)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    robot_return = 0.0
    for agent in env.agent_iter():
        obs, reward, termination, truncation, info = env.last()
        if agent == "robot":
            robot_return += reward
        if termination or truncation:
            action = None  # dead agents are stepped with None
        elif agent == "robot":
            action = int(rng.choice(np.flatnonzero(obs["action_mask"])))
        else:
            action = 0  # tables live by their own dynamics: their only action is 0
        env.step(action)
    tick = env.unwrapped.coordinator.tick
    env.close()
    return robot_return, tick


def gym_episode(seed: int, n_tables: int) -> tuple[float, int, bool]:
    env = gymnasium.make("restaurant_marl/WaitingTables-v0", n_tables=n_tables)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    total, terminated, truncated = 0.0, False, False
    while not (terminated or truncated):
        action = int(rng.choice(np.flatnonzero(info["action_mask"])))
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
    env.close()
    return total, info["tick"], terminated


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--tables", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for k in range(args.episodes):
        seed = args.seed + k
        ret, ticks = aec_episode(seed, args.tables)
        print(f"AEC       seed {seed}: robot return {ret:12.2f} over {ticks} ticks, every agent done")
        ret, ticks, terminated = gym_episode(seed, args.tables)
        end = "terminated" if terminated else "truncated"
        print(f"Gymnasium seed {seed}: return       {ret:12.2f} over {ticks} ticks, {end}")


if __name__ == "__main__":
    main()
