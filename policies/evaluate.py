"""The evaluation harness: paired-seed episodes of several policies, their statistics and outputs.

Episode k runs with seed ``seed + k`` for every policy (common random numbers), so policies are
compared on the same customers' luck. Tasks go through any executor with ``map`` (a process
pool by default); results are sorted by (policy, seed), so ``workers=1`` and ``workers=W`` give
the same rows. Policies act through ``Policy.act`` on the robot's observation, as in the envs.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

import policies
from restaurant_marl import Coordinator, RestaurantConfig, Request, action_name
from restaurant_marl.spaces import robot_observation
from restaurant_marl.table import REQUEST

from .stats import summary

__all__ = ["EpisodeResult", "Task", "run_episode", "run_tasks", "evaluate", "aggregate", "paired_difference"]


@dataclass(frozen=True)
class Task:
    """One episode to run: everything a worker process needs, picklable."""

    config: RestaurantConfig
    policy: str
    params: tuple[tuple[str, Any], ...]
    seed: int
    discount: float
    trace: bool = False


@dataclass
class EpisodeResult:
    policy: str
    seed: int
    discounted_return: float
    episode_return: float
    ticks: int
    decisions: int
    terminated: bool
    leave_satisfaction: list[int]
    waiting_penalty: float
    decision_seconds: list[float] = field(repr=False)
    trace: list[dict] = field(default_factory=list, repr=False)

    def row(self) -> dict[str, Any]:
        """The episodes.csv row; timing columns last (they are measurements, not results)."""
        sats = self.leave_satisfaction
        return {"policy": self.policy, "seed": self.seed, "discounted_return": self.discounted_return,
                "return": self.episode_return, "ticks": self.ticks, "decisions": self.decisions,
                "terminated": self.terminated, "parties_left": len(sats),
                "mean_leave_satisfaction": (sum(sats) / len(sats)) if sats else math.nan,
                "waiting_penalty": self.waiting_penalty,
                "mean_decision_seconds": float(np.mean(self.decision_seconds)) if self.decision_seconds else 0.0}


def run_episode(task: Task) -> EpisodeResult:
    """One seeded episode of one policy on the coordinator, timing every decision."""
    cfg = task.config
    coord = Coordinator(cfg, seed=task.seed)
    policy = policies.make(task.policy, cfg, **dict(task.params))
    policy.reset(seed=task.seed)
    g = task.discount
    disc = total = penalty = 0.0
    seconds, leave, trace = [], [], []
    while not coord.done:
        obs = robot_observation(coord)
        start = time.perf_counter()
        action = policy.act(obs, {})
        seconds.append(time.perf_counter() - start)
        tick0 = coord.tick
        before = [table[REQUEST] for table in coord.observations()]
        result = coord.step(action)
        disc += sum(g ** (tick0 + k) * r for k, r in enumerate(result.tick_rewards))
        total += result.reward
        penalty += result.waiting_penalty
        after = coord.observations()
        for i, request in enumerate(before):
            if request == Request.CASH_COLLECTED and after[i][REQUEST] == Request.NEEDS_CLEANING:  # M9: it leaves
                leave.append(coord.table_state(i)["sat"])
        if task.trace:
            trace.append(_trace_row(coord, tick0, action, result))
    return EpisodeResult(task.policy, task.seed, disc, total, coord.tick, len(seconds), coord.terminated,
                         leave, penalty, seconds, trace)


def _trace_row(coord: Coordinator, tick0: int, action: int, result) -> dict[str, Any]:
    row = {"tick": tick0, "action": action, "action_name": action_name(coord.config, action),
           "ticks": result.ticks, "reward": result.reward, "reading": result.reading,
           "tick_rewards": " ".join(f"{r:.6g}" for r in result.tick_rewards)}
    for i in range(coord.config.n_tables):
        row[f"table_{i}_reward"] = result.table_rewards[i]
        row[f"table_{i}_belief"] = " ".join(f"{p:.6g}" for p in coord.belief(i))
    return row


def run_tasks(tasks: list[Task], workers: int = 1, executor: Executor | None = None,
              progress: Callable[[Iterable], Iterable] | None = None) -> list[EpisodeResult]:
    """Run every task; with ``workers > 1`` in a process pool (or the given ``executor``)."""
    wrap = progress or (lambda it: it)
    if executor is not None:
        results = list(wrap(executor.map(run_episode, tasks)))
    elif workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(wrap(pool.map(run_episode, tasks, chunksize=1)))
    else:
        results = [run_episode(t) for t in wrap(tasks)]
    return sorted(results, key=lambda r: (r.policy, r.seed))


def aggregate(results: list[EpisodeResult]) -> dict[str, Any]:
    """Per-policy statistics for results.json."""
    out: dict[str, Any] = {}
    for name in dict.fromkeys(r.policy for r in results):
        rs = [r for r in results if r.policy == name]
        secs = np.concatenate([r.decision_seconds for r in rs]) if rs else np.zeros(0)
        sats = [s for r in rs for s in r.leave_satisfaction]
        out[name] = {
            "episodes": len(rs),
            "discounted_return": summary([r.discounted_return for r in rs]),
            "return": summary([r.episode_return for r in rs]),
            "ticks": summary([r.ticks for r in rs]),
            "decisions": summary([r.decisions for r in rs]),
            "terminated_fraction": sum(r.terminated for r in rs) / len(rs),
            "decision_seconds": {"mean": float(secs.mean()), "p50": float(np.percentile(secs, 50)),
                                 "p95": float(np.percentile(secs, 95)), "max": float(secs.max())},
            "mean_leave_satisfaction": (sum(sats) / len(sats)) if sats else None,
            "parties_left": len(sats),
            "total_waiting_penalty": sum(r.waiting_penalty for r in rs),
        }
    return out


def paired_difference(results: list[EpisodeResult], a: str, b: str) -> dict[str, Any]:
    """Discounted return of ``a`` minus ``b`` on the same seeds: mean and 95% CI."""
    by_seed = {(r.policy, r.seed): r.discounted_return for r in results}
    seeds = sorted(s for (p, s) in by_seed if p == a and (b, s) in by_seed)
    return summary([by_seed[(a, s)] - by_seed[(b, s)] for s in seeds])


def evaluate(config: RestaurantConfig, names: list[str], episodes: int, seed: int = 0, discount: float = 0.95,
             params: dict[str, dict[str, Any]] | None = None, workers: int = 1, trace: bool = False,
             executor: Executor | None = None, progress=None) -> list[EpisodeResult]:
    """Every policy on episodes ``seed .. seed + episodes - 1`` (paired seeds)."""
    params = params or {}
    tasks = [Task(config, name, tuple(sorted(params.get(name, {}).items())), seed + k, discount, trace)
             for name in names for k in range(episodes)]
    return run_tasks(tasks, workers, executor, progress)

