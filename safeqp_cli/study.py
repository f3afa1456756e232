"""Running a study: every scenario of a set, in one or both constraint arms.

The command line is a thin layer over ``run_arms``: it loads the config and the
scenarios, hands them here with a ``store.RunWriter``, and reports progress.
"""

from __future__ import annotations

import contextlib
import itertools
from dataclasses import dataclass
from typing import Callable

from .config import Config
from .parallel import Executor, map_tasks
from .robot import RobotModel
from .scenario import Scenario
from .scenarios import ScenarioSet
from .simulation import simulate_many
from .store import RunWriter, encode_trace

#: Arm name -> with_constraints flag.
ARM_CONSTRAINTS = {"without": False, "with": True}


@dataclass(frozen=True)
class Outcome:
    """How one simulated scenario ended (the trace itself goes to the checkpoint)."""

    status: str
    message: str
    goal_reached: bool


#: Scenarios of one arm per task, stepped in lockstep (``simulation.simulate_many``): they share
#: the per-step arithmetic; an interruption loses at most the tasks under way.
SCENARIOS_PER_TASK = 5


def simulate_task(config: Config, robot: RobotModel, scenarios: list[Scenario], item: tuple[str, list[int]]):
    """Task of ``parallel.map_tasks``: simulate the scenarios ``item[1]`` in arm ``item[0]``.

    Returns [(arm, index, trace)]; see ``encoded_simulate_task`` for the form the
    study sends back from workers.
    """
    arm, indices = item
    traces = simulate_many(config, [scenarios[i] for i in indices], ARM_CONSTRAINTS[arm], robot=robot)
    return [(arm, index, trace) for index, trace in zip(indices, traces)]


def encoded_simulate_task(config: Config, robot: RobotModel, scenarios: list[Scenario], item: tuple[str, list[int]]):
    """``simulate_task`` returning [(arm, index, Outcome, checkpoint bytes)]: the worker compresses."""
    return [
        (arm, index, Outcome(trace.status, trace.message, trace.goal_reached), encode_trace(trace))
        for arm, index, trace in simulate_task(config, robot, scenarios, item)
    ]


def run_arms(
    config: Config,
    scenario_set: ScenarioSet,
    arms: tuple[str, ...],
    writer: RunWriter,
    workers: int | Executor = 1,
    resume: bool = False,
    on_done: Callable[[str, int, Outcome | None], None] | None = None,
) -> list[tuple[str, int]]:
    """Simulate every scenario of ``scenario_set`` in each arm and checkpoint it with ``writer``.

    ``writer`` must be open (``RunWriter.open``). With ``resume``, scenarios already
    checkpointed are skipped (``on_done`` is called with ``None`` for them). Returns
    the (arm, index) pairs simulated now. The caller assembles the run file with
    ``writer.finish``.
    """
    todo = []
    done = {arm: writer.done(arm) if resume else set() for arm in arms}
    # Scenarios in order, both arms of each block together: an interrupted run holds comparable arms.
    for index in range(scenario_set.accepted):
        for arm in arms:
            if index in done[arm]:
                if on_done is not None:
                    on_done(arm, index, None)
            else:
                todo.append((arm, index))
    # Tasks of SCENARIOS_PER_TASK consecutive scenarios of one arm, block after block, arm after arm.
    by_block: dict[tuple[int, str], list[int]] = {}
    for arm, index in todo:
        by_block.setdefault((index // SCENARIOS_PER_TASK, arm), []).append(index)
    tasks = [(arm, by_block[block, arm]) for block in sorted({b for b, _ in by_block}) for arm in arms
             if (block, arm) in by_block]
    # closing(): the workers are ended in this frame, not later by a finalizer (see search_scenarios).
    # The workers build the robot from the URDF text the run file stores (when the writer has one).
    results = map_tasks(encoded_simulate_task, config, tasks, workers, context=scenario_set.scenarios,
                        urdf=writer.urdf or None)
    with contextlib.closing(results):
        for arm, index, outcome, blob in itertools.chain.from_iterable(results):
            writer.save_encoded(arm, index, blob)
            if on_done is not None:
                on_done(arm, index, outcome)
    return todo
