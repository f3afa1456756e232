"""Running independent per-scenario tasks on local worker processes or a Dask cluster.

Tasks are pure functions of (config, robot, context, item): results do not depend
on the number of workers, the executor or the order in which tasks finish. Each
worker process loads the robot model once and keeps it for its tasks, from the URDF
text it is given (the text the caller's robot was read from, which the run file
stores) or else from ``robot.urdf``; BLAS threads are pinned to 1 so low bits do not
change with thread counts.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator, TypeVar

from .config import Config, config_from_text
from .robot import RobotModel, load_robot

T = TypeVar("T")

_BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

# Per-process context of a worker: (config, robot), set once by the pool initializer.
_worker_context: tuple[Config, RobotModel, Any] | None = None


def _init_worker(config_text: str, context: Any, urdf: str | None = None) -> None:
    global _worker_context
    # Ctrl-C reaches the whole process group: the parent handles it and ends the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    config = config_from_text(config_text)
    _worker_context = (config, load_robot(config.robot, urdf=urdf), context)


def _call(args: tuple[Callable, Any]):
    fn, item = args
    assert _worker_context is not None
    config, robot, context = _worker_context
    return fn(config, robot, context, item)


def default_workers() -> int:
    """The machine's cores."""
    return os.cpu_count() or 1


@dataclass(frozen=True)
class Executor:
    """Where tasks run: ``local`` worker processes, or a Dask ``scheduler`` address."""

    kind: str = "local"
    workers: int = 1
    scheduler: str | None = None


def map_tasks(
    fn: Callable[[Config, RobotModel, Any, Any], T],
    config: Config,
    items: Iterable[Any],
    workers: int | Executor,
    context: Any = None,
    urdf: str | None = None,
) -> Iterator[T]:
    """Yield ``fn(config, robot, context, item)`` for each item, in order.

    ``items`` may be endless (the scenario search stops consuming when it has
    enough); at most a few tasks per worker are in flight. ``context`` (read-only
    data shared by all tasks, e.g. the scenarios) is sent once per worker. ``fn``
    must be a module-level function. ``workers`` is a count of local processes or an
    ``Executor``. With one local worker everything runs in this process; otherwise in a
    pool of spawned processes (or on the Dask cluster), closed when the consumer stops.
    ``urdf``: the URDF text every worker builds the robot from (``RobotModel.urdf`` of the caller's
    robot), so that all simulate the robot the caller checked and stores; None reads ``robot.urdf``.
    """
    executor = workers if isinstance(workers, Executor) else Executor("local", workers)
    if executor.kind == "dask":
        yield from _map_dask(fn, config, items, executor, context, urdf)
        return
    if executor.workers <= 1:
        robot = load_robot(config.robot, urdf=urdf)
        for item in items:
            yield fn(config, robot, context, item)
        return
    with LocalPool(config, executor.workers, context, urdf) as pool:
        yield from pool.map(fn, items)


class LocalPool:
    """Spawned worker processes that each hold the config, the robot model and ``context``.

    ``map`` may be called several times (the benchmark times a warm pool); leaving the
    ``with`` block, or an exception in the consumer, terminates the workers.
    """

    def __init__(self, config: Config, workers: int, context: Any = None, urdf: str | None = None):
        self.workers = workers
        ctx = mp.get_context("spawn")
        # Spawned workers read the environment when they start: pin their BLAS threads, not ours.
        saved = {var: os.environ.get(var) for var in _BLAS_THREAD_VARS}
        os.environ.update({var: "1" for var in _BLAS_THREAD_VARS})
        try:
            self._pool = ctx.Pool(workers, initializer=_init_worker, initargs=(config.to_yaml(), context, urdf))
        finally:
            for var, value in saved.items():
                if value is None:
                    os.environ.pop(var, None)
                else:
                    os.environ[var] = value

    def map(self, fn: Callable[[Config, RobotModel, Any, Any], T], items: Iterable[Any]) -> Iterator[T]:
        """Yield ``fn(config, robot, context, item)`` for each item, in order, a few tasks per worker in flight.

        A consumer that stops early leaves the tasks in flight running on the pool until it
        is closed (``map_tasks`` closes it at once).
        """
        window = 4 * self.workers
        pending: deque = deque()
        for item in items:
            pending.append(self._pool.apply_async(_call, ((fn, item),)))
            if len(pending) >= window:
                yield pending.popleft().get()
        while pending:
            yield pending.popleft().get()

    def wait_ready(self) -> None:
        """Return once every worker has started (imported the engine and loaded the robot)."""
        seen: set[int] = set()
        while len(seen) < self.workers:
            # A task held briefly lets the other workers take the rest.
            seen.update(self._pool.map(_worker_pid, range(2 * self.workers), chunksize=1))

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, *exc) -> None:
        self._pool.terminate()
        self._pool.join()


def _worker_pid(_: int) -> int:
    time.sleep(0.05)
    return os.getpid()


# ----------------------------------------------------------------------------- Dask

# Robot models loaded on a Dask worker process, by config and URDF text (strings: immutable).
_dask_robots: dict[tuple[str, str | None], tuple[Config, RobotModel]] = {}


def _dask_call(fn: Callable, config_text: str, urdf: str | None, context: Any, item: Any):
    key = (config_text, urdf)
    if key not in _dask_robots:
        config = config_from_text(config_text)
        _dask_robots[key] = (config, load_robot(config.robot, urdf=urdf))
    config, robot = _dask_robots[key]
    return fn(config, robot, context, item)


class SchedulerUnreachable(ConnectionError):
    """The Dask scheduler of ``Executor.scheduler`` cannot be reached; the message names it."""


def _connect(executor: Executor):
    """A Dask client of ``executor.scheduler``; ``SchedulerUnreachable`` if no scheduler answers there."""
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - depends on the optional extra
        raise RuntimeError("the dask executor needs the cluster extra: pip install 'safeqp[cluster]'") from None
    if not executor.scheduler:
        raise ValueError("the dask executor needs a scheduler address (--scheduler tcp://HOST:PORT)")
    try:
        return Client(executor.scheduler, set_as_default=False)
    except OSError as exc:  # no scheduler there, or it does not answer (TimeoutError is an OSError)
        raise SchedulerUnreachable(f"--scheduler {executor.scheduler}: cannot connect ({exc})") from None


def check_scheduler(executor: Executor) -> None:
    """Connect to the Dask scheduler once and disconnect: a command calls this before it writes anything,
    so that a scheduler that is not there leaves no output behind. Nothing to check for local workers."""
    if executor.kind == "dask":
        _connect(executor).close()


def _map_dask(fn: Callable, config: Config, items: Iterable[Any], executor: Executor, context: Any,
              urdf: str | None = None) -> Iterator:
    client = _connect(executor)
    try:
        text = config.to_yaml()
        shared = client.scatter(context, broadcast=True) if context is not None else None
        window = 4 * max(sum(client.nthreads().values()), 1)
        pending: deque = deque()
        for item in items:
            pending.append(client.submit(_dask_call, fn, text, urdf, shared, item, pure=False))
            if len(pending) >= window:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        client.close()
