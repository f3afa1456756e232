"""Running independent per-scenario tasks on local worker processes.

Tasks are pure functions of (config, robot, context, item): results do not depend
on the number of workers or the order in which they finish. Each worker process loads the robot
model once and keeps it for its tasks; BLAS threads are pinned to 1 so low bits do
not change with thread counts.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections import deque
from typing import Any, Callable, Iterable, Iterator, TypeVar

from .config import Config, config_from_text
from .robot import RobotModel, load_robot

T = TypeVar("T")

_BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

# Per-process context of a worker: (config, robot), set once by the pool initializer.
_worker_context: tuple[Config, RobotModel, Any] | None = None


def _init_worker(config_text: str, context: Any) -> None:
    global _worker_context
    config = config_from_text(config_text)
    _worker_context = (config, load_robot(config.robot), context)


def _call(args: tuple[Callable, Any]):
    fn, item = args
    assert _worker_context is not None
    config, robot, context = _worker_context
    return fn(config, robot, context, item)


def default_workers() -> int:
    """The machine's cores."""
    return os.cpu_count() or 1


def map_tasks(
    fn: Callable[[Config, RobotModel, Any, Any], T],
    config: Config,
    items: Iterable[Any],
    workers: int,
    context: Any = None,
) -> Iterator[T]:
    """Yield ``fn(config, robot, context, item)`` for each item, in order.

    ``items`` may be endless (the scenario search stops consuming when it has
    enough); at most a few tasks per worker are in flight. ``context`` (read-only
    data shared by all tasks, e.g. the scenarios) is sent once per worker. ``fn``
    must be a module-level function. With ``workers == 1`` everything runs in this process;
    otherwise in a pool of spawned processes, which is closed when the consumer stops.
    """
    if workers <= 1:
        robot = load_robot(config.robot)
        for item in items:
            yield fn(config, robot, context, item)
        return
    for var in _BLAS_THREAD_VARS:
        os.environ.setdefault(var, "1")
    ctx = mp.get_context("spawn")
    window = 4 * workers
    pool = ctx.Pool(workers, initializer=_init_worker, initargs=(config.to_yaml(), context))
    try:
        pending: deque = deque()
        for item in items:
            pending.append(pool.apply_async(_call, ((fn, item),)))
            if len(pending) >= window:
                yield pending.popleft().get()
        while pending:
            yield pending.popleft().get()
        pool.close()
    finally:
        pool.terminate()
        pool.join()
