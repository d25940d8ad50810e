"""Where episodes run: this process, a process pool, or a Ray cluster; outcomes as they finish.

Every backend runs :func:`attempt` on each task (``evaluate.run_episode``, its exception caught
as a traceback) and yields :class:`Outcome` s in the order they finish, with at most
``2 * workers`` tasks in flight, so a stream of a million tasks never sits in memory.
``evaluate`` puts them back in task order (:func:`in_order`); ``sweep`` stores each as it comes.

A worker process that dies (killed, out of memory) takes its episodes with it: the process pool
is rebuilt and those episodes are run again, up to ``MAX_TRIES`` times each, then recorded as
failed; Ray retries a task whose worker died by itself (``max_retries``).
"""

from __future__ import annotations

import multiprocessing
import os
import socket
import threading
import time
import traceback
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Iterable, Iterator

from .evaluate import EpisodeResult, Task, run_episode

__all__ = ["Outcome", "attempt", "in_order", "SerialBackend", "ProcessBackend", "RayBackend", "make_backend",
           "BACKENDS", "MAX_TRIES", "MIN_RAY"]

BACKENDS = ("processes", "ray")
MAX_TRIES = 3
MIN_RAY = (2, 61)  # token authentication on by default for every cluster


@dataclass(frozen=True)
class Outcome:
    """One task's end: its result, or the traceback of what it raised (``result`` None)."""

    index: int  # the task's position in the stream
    task: Task
    result: EpisodeResult | None
    error: str | None = None


def attempt(index: int, task: Task) -> Outcome:
    """Run one episode; a policy's exception becomes a failed outcome, not a crash of the run."""
    try:
        return Outcome(index, task, run_episode(task))
    except Exception:  # noqa: BLE001 - recorded with its traceback, and the sweep goes on
        return Outcome(index, task, None, traceback.format_exc())


def in_order(outcomes: Iterable[Outcome]) -> Iterator[Outcome]:
    """Outcomes in task order (``index`` 0, 1, 2, ...), held back only until their turn."""
    waiting: dict[int, Outcome] = {}
    turn = 0
    for outcome in outcomes:
        waiting[outcome.index] = outcome
        while turn in waiting:
            yield waiting.pop(turn)
            turn += 1


class SerialBackend:
    """In this process, one task after another (``--workers 1``)."""

    workers = 1

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        for index, task in enumerate(tasks):
            yield attempt(index, task)


def _orphan_guard(parent: int) -> None:
    """In a pool worker: exit when the driver is gone (killed with SIGKILL, it cannot stop its
    pool), so no orphan keeps running episodes or holds the output folder's lock."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="orphan-guard").start()


class ProcessBackend:
    """A pool of ``workers`` processes on this machine, rebuilt when a worker dies; or the given
    ``executor`` (used as is, never rebuilt)."""

    def __init__(self, workers: int, start_method: str | None = None, executor: Executor | None = None) -> None:
        self.workers, self.executor = workers, executor
        self.context = multiprocessing.get_context(start_method) if start_method else None

    def _pool(self) -> Executor:
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=self.context, initializer=_orphan_guard,
                                   initargs=(os.getpid(),))

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        stream = enumerate(tasks)
        retry: deque[tuple[int, Task, int]] = deque()
        pending: dict[Future, tuple[int, Task, int]] = {}
        owned = self.executor is None
        pool = self._pool() if owned else self.executor

        def fill() -> None:
            while len(pending) < 2 * self.workers:
                item = retry.popleft() if retry else next(((i, t, 0) for i, t in stream), None)
                if item is None:
                    return
                pending[pool.submit(attempt, item[0], item[1])] = item

        try:
            fill()
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                broken = False
                for future in sorted(done, key=lambda f: pending[f][0]):
                    index, task, tries = pending.pop(future)
                    try:
                        outcome = future.result()
                    except BrokenProcessPool:
                        if not owned:
                            raise
                        broken = True
                        if tries + 1 < MAX_TRIES:
                            retry.append((index, task, tries + 1))
                            continue
                        outcome = Outcome(index, task, None, f"the worker process running this episode died "
                                                             f"{MAX_TRIES} times (killed, or out of memory)")
                    yield outcome
                    if not broken:
                        fill()
                if broken:  # every episode still in the dead pool runs again in a new one
                    retry.extend((i, t, n + 1) for i, t, n in pending.values())
                    pending.clear()
                    pool.shutdown(wait=False, cancel_futures=True)
                    pool = self._pool()
                fill()
        finally:
            if owned:
                pool.shutdown(wait=False, cancel_futures=True)


class RayBackend:
    """Tasks on Ray: a local Ray started (and shut down) here, or the cluster at ``address``.

    A local Ray runs no dashboard, hence no job server, and Ray's token authentication stays on
    (``RAY_AUTH_MODE=disabled`` is refused). Each task asks for one CPU; ``workers`` bounds the
    tasks in flight (and a local Ray's CPUs).
    """

    def __init__(self, workers: int, address: str | None = None) -> None:
        self.workers, self.address = workers, address
        self.ray = _import_ray()
        if address is not None:
            _check_reachable(address)

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        ray = self.ray
        started = not ray.is_initialized()
        if started:
            os.environ.setdefault("RAY_AUTH_MODE", "token")  # the default from 2.61, stated
            if self.address:
                ray.init(address=self.address, log_to_driver=False)
            else:  # this machine only: no dashboard, and Ray's ports on the loopback address
                ray.init(num_cpus=self.workers, include_dashboard=False, log_to_driver=False,
                         _node_ip_address="127.0.0.1")
        remote = ray.remote(num_cpus=1, max_retries=MAX_TRIES)(attempt)
        stream = enumerate(tasks)
        pending: dict = {}
        try:
            while True:
                while len(pending) < 2 * self.workers:
                    item = next(stream, None)
                    if item is None:
                        break
                    pending[remote.remote(*item)] = item
                if not pending:
                    return
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    index, task = pending.pop(ref)
                    try:
                        yield ray.get(ref)
                    except ray.exceptions.RayError as err:  # the worker died MAX_TRIES times, or Ray failed
                        yield Outcome(index, task, None, f"Ray could not run this episode: {err}")
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
            if started:
                ray.shutdown()


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Refuse, before any work, a Ray address nothing answers on (ray.init would wait minutes)."""
    host, _, port = address.rpartition(":")
    if address == "auto":
        return
    if not host or not port.isdigit() or host.startswith("ray://"):
        raise ValueError(f"--ray-address {address} is invalid: allowed HOST:PORT of the cluster's head (its GCS "
                         "port, 6379 by default), or auto")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as err:
        raise ValueError(f"--ray-address {address}: nothing answers there ({err.strerror or err}); is the head "
                         "started (`ray start --head`), and is this host allowed through its firewall?") from None


def _import_ray():
    if os.environ.get("RAY_AUTH_MODE", "token") not in ("token", "k8s"):
        raise ValueError(f"RAY_AUTH_MODE={os.environ['RAY_AUTH_MODE']} is refused: whoever reaches a Ray cluster's "
                         "ports can run code on it, so the sweep runs Ray only with token authentication; unset "
                         "it (docs/sweeps.md says how to secure a cluster)")
    try:
        import ray
    except ImportError as err:
        raise ImportError(f"--backend ray needs the [ray] extra: pip install \".[ray]\" ({err})") from None
    version = tuple(int(p) for p in ray.__version__.split(".")[:2])
    if version < MIN_RAY:
        raise ImportError(f"--backend ray needs Ray >= {'.'.join(map(str, MIN_RAY))} (token authentication on by "
                          f"default); this is Ray {ray.__version__}: pip install \".[ray]\"")
    return ray


def make_backend(name: str, workers: int, ray_address: str | None = None, executor: Executor | None = None):
    """The backend a command line names; ``processes`` with one worker and no executor runs in this process."""
    if name == "ray":
        return RayBackend(workers, ray_address)
    if executor is None and workers == 1:
        return SerialBackend()
    return ProcessBackend(workers, executor=executor)
