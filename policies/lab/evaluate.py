"""The evaluation harness: paired-seed episodes of several policies and their statistics.

Episode k runs with seed ``seed + k`` for every policy (common random numbers), so policies are
compared on the same customers' luck. Tasks are generated lazily and go through a backend of
:mod:`policies.lab.backends` (this process, a process pool, Ray: the machinery ``sweep`` runs
on too) in a bounded window (at most ``2 * workers`` submitted ahead), so a million episodes
never sit in memory as tasks; results come back in task order (policy as named, then seed), so
``workers=1`` and ``workers=W`` give the same rows. Policies act through ``Policy.act`` on the
robot's observation, as in the envs.

A policy is named by a spec, ``name[:key=value...]`` (:mod:`policies.lab.specs`), whose text
labels its results. A task carries the policy's class, which pickles by reference, so a worker
started with "spawn" (where the user's ``policies.register`` never ran) registers it itself.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator

import numpy as np

import policies
from restaurant_marl import Coordinator, RestaurantConfig, Request, action_name
from restaurant_marl.rewards import discounted
from restaurant_marl.spaces import robot_observation
from restaurant_marl.table import REQUEST

from .specs import parse_spec
from .stats import summary

__all__ = ["EpisodeResult", "EpisodeError", "Task", "episode_tasks", "run_episode", "iter_results", "run_tasks",
           "evaluate", "aggregate", "summarize", "paired_difference"]


@dataclass(frozen=True)
class Task:
    """One episode to run: everything a worker process needs, picklable.

    ``policy`` labels the results (a spec's text); ``name`` is the registered name it builds
    (default: ``policy``) and ``cls`` the class registered under it, if any.
    """

    config: RestaurantConfig
    policy: str
    params: tuple[tuple[str, Any], ...]
    seed: int
    discount: float
    trace: bool = False
    name: str = ""
    cls: type[policies.Policy] | None = None


@dataclass(slots=True)
class EpisodeResult:
    """One episode's outcome, compact: a long run keeps one of these per episode."""

    policy: str
    seed: int
    discounted_return: float
    episode_return: float
    ticks: int
    decisions: int
    terminated: bool
    leave_satisfaction: tuple[int, ...]
    waiting_penalty: float
    decision_seconds: np.ndarray = field(repr=False, compare=False)  # float32, one per decision
    trace: list[dict] = field(default_factory=list, repr=False)

    def row(self) -> dict[str, Any]:
        """The episodes.csv row; timing columns last (they are measurements, not results)."""
        sats = self.leave_satisfaction
        secs = self.decision_seconds
        return {"policy": self.policy, "seed": self.seed, "discounted_return": self.discounted_return,
                "return": self.episode_return, "ticks": self.ticks, "decisions": self.decisions,
                "terminated": self.terminated, "parties_left": len(sats),
                "mean_leave_satisfaction": (sum(sats) / len(sats)) if sats else math.nan,
                "waiting_penalty": self.waiting_penalty,
                "mean_decision_seconds": float(np.mean(secs, dtype=np.float64)) if secs.size else 0.0}


def run_episode(task: Task) -> EpisodeResult:
    """One seeded episode of one policy on the coordinator, timing every decision."""
    cfg = task.config
    coord = Coordinator(cfg, seed=task.seed)
    policy = _policy(task)
    policy.reset(seed=task.seed)
    policy.prepare()  # a model loaded here is not a decision's time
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
        disc += discounted(result.tick_rewards, g, tick0)
        total += result.reward
        penalty += result.waiting_penalty
        after = coord.observations()
        for i, request in enumerate(before):
            if request == Request.CASH_COLLECTED and after[i][REQUEST] == Request.NEEDS_CLEANING:  # M9: it leaves
                leave.append(coord.table_state(i)["sat"])
        if task.trace:
            trace.append(_trace_row(coord, tick0, action, result))
    return EpisodeResult(task.policy, task.seed, disc, total, coord.tick, len(seconds), coord.terminated,
                         tuple(leave), penalty, np.asarray(seconds, dtype=np.float32), trace)


def _policy(task: Task) -> policies.Policy:
    """The task's policy, built here: a class the parent registered and this process does not
    know (a "spawn" worker), or knows under another class, is registered first."""
    name = task.name or task.policy
    if task.cls is not None and policies.REGISTRY.get(name) is not task.cls:
        policies.register(name, task.cls, replace=True)
    return policies.make(name, task.config, **dict(task.params))


def _trace_row(coord: Coordinator, tick0: int, action: int, result) -> dict[str, Any]:
    row = {"tick": tick0, "action": action, "action_name": action_name(coord.config, action),
           "ticks": result.ticks, "reward": result.reward, "reading": result.reading,
           "tick_rewards": " ".join(f"{r:.6g}" for r in result.tick_rewards)}
    for i in range(coord.config.n_tables):
        row[f"table_{i}_reward"] = result.table_rewards[i]
        row[f"table_{i}_belief"] = " ".join(f"{p:.6g}" for p in coord.belief(i))
    return row


def episode_tasks(config: RestaurantConfig, names: Iterable[str], episodes: int, seed: int = 0,
                  discount: float = 0.95, params: dict[str, dict[str, Any]] | None = None,
                  trace: bool = False) -> Iterator[Task]:
    """The tasks of a paired evaluation, one at a time: policy by policy, seeds ascending.

    ``names`` are specs (``mtp:horizon=6``); ``params[spec]`` are defaults its own keys override.
    """
    params = params or {}
    for label in names:
        spec = parse_spec(label)
        frozen = tuple(sorted({**params.get(label, {}), **dict(spec.params)}.items()))
        cls = policies.REGISTRY.get(spec.name)
        for k in range(episodes):
            yield Task(config, label, frozen, seed + k, discount, trace, spec.name, cls)


class EpisodeError(RuntimeError):
    """An episode of ``evaluate`` raised: the task and the worker's traceback."""


def iter_results(tasks: Iterable[Task], workers: int = 1, executor: Executor | None = None,
                 backend=None) -> Iterator[EpisodeResult]:
    """Run tasks as they are drawn, yielding results in task order; with ``workers > 1`` in a
    process pool (or the given ``executor``, or any backend of :mod:`policies.lab.backends`),
    ``2 * workers`` tasks in flight at most. The first failed episode raises :class:`EpisodeError`."""
    from .backends import in_order, make_backend

    backend = backend or make_backend("processes", max(1, workers), executor=executor)
    outcomes = in_order(backend.run(tasks))
    try:
        for outcome in outcomes:
            if outcome.error is not None:
                task = outcome.task
                raise EpisodeError(f"policy {task.policy!r}, seed {task.seed}, failed:\n{outcome.error}")
            yield outcome.result
    finally:
        outcomes.close()


def run_tasks(tasks: Iterable[Task], workers: int = 1, executor: Executor | None = None,
              progress: Callable[[Iterable], Iterable] | None = None, backend=None) -> list[EpisodeResult]:
    """Every task's result, in task order; ``progress`` wraps the stream of results (a bar)."""
    wrap = progress or (lambda it: it)
    return list(wrap(iter_results(tasks, workers, executor, backend)))


def aggregate(results: list[EpisodeResult]) -> dict[str, Any]:
    """Per-policy statistics for results.json: :func:`summarize` of the rows, with the seconds of
    every single decision (p50, p95), which the rows only hold as means and maxima."""
    out = summarize([r.row() for r in results])
    for name, stats in out.items():
        rs = [r for r in results if r.policy == name]
        stats["decision_seconds"] = _seconds_summary(np.concatenate([r.decision_seconds for r in rs]).astype(np.float64))
        sats = [s for r in rs for s in r.leave_satisfaction]
        stats["mean_leave_satisfaction"] = sum(sats) / len(sats) if sats else None  # exact, not from rounded means
    return out


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-policy statistics of episode rows (``EpisodeResult.row()``, or a sweep's database rows):
    the one tabulation behind ``evaluate``'s results.json and ``report``'s tables."""
    out: dict[str, Any] = {}
    for name in dict.fromkeys(r["policy"] for r in rows):
        rs = [r for r in rows if r["policy"] == name]
        left = sum(r["parties_left"] for r in rs)
        sat_total = sum(r["mean_leave_satisfaction"] * r["parties_left"] for r in rs if r["parties_left"])
        decisions = sum(r["decisions"] for r in rs)
        out[name] = {
            "episodes": len(rs),
            "discounted_return": summary([r["discounted_return"] for r in rs]),
            "return": summary([r["return"] for r in rs]),
            "ticks": summary([r["ticks"] for r in rs]),
            "decisions": summary([r["decisions"] for r in rs]),
            "terminated_fraction": sum(bool(r["terminated"]) for r in rs) / len(rs),
            "decision_seconds": {
                "mean": sum(r["mean_decision_seconds"] * r["decisions"] for r in rs) / decisions if decisions
                else math.nan,
                "p50": math.nan, "p95": math.nan,
                "max": max((r.get("max_decision_seconds", math.nan) for r in rs), default=math.nan)},
            "mean_leave_satisfaction": sat_total / left if left else None,
            "parties_left": left,
            "total_waiting_penalty": sum(r["waiting_penalty"] for r in rs),
        }
    return out


def _seconds_summary(secs: np.ndarray) -> dict[str, float]:
    if not secs.size:  # episodes without a decision (max_ticks reached at once): nothing measured
        return {"mean": math.nan, "p50": math.nan, "p95": math.nan, "max": math.nan}
    return {"mean": float(secs.mean()), "p50": float(np.percentile(secs, 50)),
            "p95": float(np.percentile(secs, 95)), "max": float(secs.max())}


def paired_difference(results: list[EpisodeResult] | list[dict[str, Any]], a: str, b: str) -> dict[str, Any]:
    """Discounted return of ``a`` minus ``b`` on the same seeds: mean and 95% CI (results or rows)."""
    rows = [r if isinstance(r, dict) else r.row() for r in results]
    by_seed = {(r["policy"], r["seed"]): r["discounted_return"] for r in rows}
    seeds = sorted(s for (p, s) in by_seed if p == a and (b, s) in by_seed)
    return summary([by_seed[(a, s)] - by_seed[(b, s)] for s in seeds])


def evaluate(config: RestaurantConfig, names: list[str], episodes: int, seed: int = 0, discount: float = 0.95,
             params: dict[str, dict[str, Any]] | None = None, workers: int = 1, trace: bool = False,
             executor: Executor | None = None, progress=None, backend=None) -> list[EpisodeResult]:
    """Every policy spec in ``names`` on episodes ``seed .. seed + episodes - 1`` (paired seeds), in that order."""
    tasks = episode_tasks(config, names, episodes, seed, discount, params, trace)
    return run_tasks(tasks, workers, executor, progress, backend)
