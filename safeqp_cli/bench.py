"""Benchmarks of the step cost, the worker scaling and the whole paper study.

Times are wall-clock medians over repeats on a fixed, seeded set of scenarios (the
reference start and goal of ``configs/quick.yaml``, 5 s each), with the spread given
as the interquartile range. Nothing here is a test: machines are shared and noisy.
"""

from __future__ import annotations

import cProfile
import io
import pstats
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .config import DEFAULT_URDF, Config, with_overrides
from .robot import load_robot, wire_points
from .parallel import LocalPool
from .scenarios import TRIES_PER_TASK, Scenario, draw_try, evaluate_tries
from .simulation import simulate, simulate_many

#: Reference start [rad] and goal [m] of the paper's arm, and where its obstacles sit on the free motion:
#: (sample, link, s). Another robot starts and aims as try 0 of its own scenario search draws (the boxes of
#: its config), its links counted from the tip where it has fewer than the paper's six.
BENCH_Q0 = (1.578662, 2.06186, -0.095958, -1.745759, 0.829282, 2.577516)
BENCH_GOAL = (-1.667532, -0.327314, 0.220748)
BENCH_PLACEMENTS = ((300, 6, 0.8), (500, 4, 0.5), (650, 3, 0.3), (1000, 4, 0.5))


@dataclass
class BenchRow:
    """One measured quantity against its target."""

    name: str
    unit: str
    median: float
    q25: float
    q75: float
    repeats: int
    target: float | None
    higher_is_better: bool = False

    @property
    def met(self) -> bool | None:
        """Whether the median meets the target (None without a target)."""
        if self.target is None:
            return None
        return self.median >= self.target if self.higher_is_better else self.median <= self.target

    @property
    def verdict(self) -> str:
        """'met', or by how much the target is missed."""
        if self.target is None:
            return ""
        if self.met:
            return "met"
        ratio = self.target / self.median if self.higher_is_better else self.median / self.target
        return f"missed by {ratio:.2f}x"

    def as_dict(self) -> dict:
        """JSON-ready row."""
        return {**asdict(self), "met": self.met, "verdict": self.verdict}


def _row(name: str, unit: str, samples: list[float], target: float | None, higher: bool = False) -> BenchRow:
    q25, med, q75 = np.percentile(samples, [25, 50, 75])
    return BenchRow(name, unit, float(med), float(q25), float(q75), len(samples), target, higher)


def bench_scenarios(config: Config) -> tuple[Scenario, list[Scenario]]:
    """The free-motion scenario and the obstacle scenarios the step benchmarks use."""
    robot = load_robot(config.robot)
    data = robot.create_data()
    if Path(str(config.robot.urdf)) == DEFAULT_URDF and robot.nv == len(BENCH_Q0):
        free = Scenario(BENCH_Q0, BENCH_GOAL)
    else:
        free = draw_try(config, robot, data, 0)[1]
    trace = simulate(config, free, with_constraints=False, robot=robot)
    placed = []
    for sample, link, s in BENCH_PLACEMENTS:
        # A config with a shorter duration puts the obstacle on the last sample it has.
        p = wire_points(robot, data, trace.q[min(sample, trace.samples - 1)])
        link = link - max(0, 6 - robot.n_links)
        placed.append(Scenario(free.q0, free.goal, [p[link - 1] + s * (p[link] - p[link - 1])]))
    return free, placed


def _step_times(
    config: Config, scenarios: list[Scenario], with_constraints: bool, repeats: int, lockstep: bool = False
) -> list[float]:
    """Per scenario-step cost [us] of each repeat: a repeat simulates every scenario once, one by one
    (``simulate``) or all together (``simulate_many``, as the search and the run tasks do)."""
    robot = load_robot(config.robot)
    batches = [scenarios] if lockstep else [[s] for s in scenarios]
    out = []
    for _ in range(repeats):
        steps, elapsed = 0, 0.0
        for batch in batches:
            started = time.perf_counter()
            traces = simulate_many(config, batch, with_constraints, robot=robot)
            elapsed += time.perf_counter() - started
            steps += sum(int(np.isfinite(t.t).sum()) for t in traces)
        out.append(1e6 * elapsed / steps)
    return out


def search_tries(config: Config, count: int) -> list[Scenario]:
    """The free-motion scenarios of the search's first ``count`` tries (seeded by ``scenarios.seed``)."""
    robot = load_robot(config.robot)
    data = robot.create_data()
    return [draw_try(config, robot, data, index)[1] for index in range(count)]


def bench_steps(config: Config, repeats: int = 5) -> list[BenchRow]:
    """Median cost of one time step in free motion, with an obstacle, and with both constraints,
    for a scenario simulated alone and for scenarios stepped in lockstep as the study steps them."""
    free, placed = bench_scenarios(config)
    tries = search_tries(config, TRIES_PER_TASK)
    clarabel = with_overrides(config, "solver", name="clarabel")
    daqp = with_overrides(config, "solver", name="daqp")
    batch = f"{len(placed)} in lockstep"
    return [
        _row("step, free motion, alone", "us", _step_times(config, [free], False, repeats), 30.0),
        _row(f"step, free motion, {len(tries)} search tries in lockstep", "us",
             _step_times(config, tries, False, repeats, lockstep=True), 30.0),
        _row("step, obstacle, constraints off, alone", "us", _step_times(config, placed, False, repeats), 50.0),
        _row(f"step, obstacle, constraints off, {batch}", "us",
             _step_times(config, placed, False, repeats, lockstep=True), 50.0),
        _row("step, both constraints, Clarabel, alone", "us", _step_times(clarabel, placed, True, repeats), 100.0),
        _row(f"step, both constraints, Clarabel, {batch}", "us",
             _step_times(clarabel, placed, True, repeats, lockstep=True), 100.0),
        _row("step, both constraints, DAQP, alone", "us", _step_times(daqp, placed, True, repeats), 100.0),
        _row(f"step, both constraints, DAQP, {batch}", "us",
             _step_times(daqp, placed, True, repeats, lockstep=True), 100.0),
    ]


def _search_time(config: Config, blocks: list[range], pool: LocalPool | None) -> float:
    """Wall time [s] of the search tasks ``blocks`` in this process (``pool`` None) or on ``pool``."""
    robot = load_robot(config.robot)  # as the pool's workers have theirs before the clock starts
    started = time.perf_counter()
    if pool is None:
        for block in blocks:
            evaluate_tries(config, robot, None, block)
    else:
        for _ in pool.map(evaluate_tries, blocks):
            pass
    return time.perf_counter() - started


def bench_scaling(config: Config, tasks: int = 6, repeats: int = 3) -> list[BenchRow]:
    """Throughput of the scenario search on 2 workers over 1, and the start-up of a 2-worker pool.

    The throughput ratio is that of a started pool (``tasks`` search tasks of ``TRIES_PER_TASK``
    tries each); the pool's start-up, paid once per command, is its own row.
    """
    blocks = [range(i * TRIES_PER_TASK, (i + 1) * TRIES_PER_TASK) for i in range(tasks)]
    ratios, startups = [], []
    for _ in range(repeats):
        one = _search_time(config, blocks, None)
        started = time.perf_counter()
        with LocalPool(config, 2) as pool:
            pool.wait_ready()
            startups.append(time.perf_counter() - started)
            ratios.append(one / _search_time(config, blocks, pool))
    return [
        _row(f"workers 1 -> 2 throughput ({tasks * TRIES_PER_TASK} search tries, started pool)", "x",
             ratios, 1.8, higher=True),
        _row("start-up of a 2-worker pool", "s", startups, None),
    ]


def run_paper_study(config: Config, workers: int, folder: Path) -> dict[str, float]:
    """The whole study as ``make paper`` runs it (search, both arms, analysis); seconds per stage."""
    from .analysis import build_tables, make_figures
    from .scenarios import explicit_scenarios, search_scenarios
    from .store import RunWriter, read_run, write_scenarios
    from .study import run_arms

    times = {}
    started = time.perf_counter()
    sset = explicit_scenarios(config) if config.scenarios.explicit else search_scenarios(config, workers=workers)
    digest = write_scenarios(folder / "scenarios.h5", sset, config)
    times["find-scenarios"] = time.perf_counter() - started
    mark = time.perf_counter()
    writer = RunWriter(folder / "run.h5", sset, digest, config, ("without", "with"))
    writer.open()
    run_arms(config, sset, ("without", "with"), writer, workers=workers)
    writer.finish()
    times["run"] = time.perf_counter() - mark
    mark = time.perf_counter()
    run = read_run(folder / "run.h5")
    build_tables(run.arms, run.config)
    make_figures(run.arms, run.config, folder / "analysis")
    times["analyze"] = time.perf_counter() - mark
    times["total"] = time.perf_counter() - started
    return times


def bench_study(config: Config, workers: int = 2) -> tuple[BenchRow, dict[str, float]]:
    """Wall time of the whole paper study (one run: it takes about a minute)."""
    with tempfile.TemporaryDirectory(prefix="safeqp-bench-") as tmp:
        times = run_paper_study(config, workers, Path(tmp))
    return _row(f"whole study (find, run, analyze), --workers {workers}", "s", [times["total"]], 60.0), times


def profile_step(config: Config, top: int = 15) -> str:
    """cProfile of the constrained obstacle scenarios stepped in lockstep: where a step's time goes."""
    _, placed = bench_scenarios(config)
    robot = load_robot(config.robot)
    profiler = cProfile.Profile()
    profiler.enable()
    simulate_many(config, placed, True, robot=robot)
    profiler.disable()
    buffer = io.StringIO()
    pstats.Stats(profiler, stream=buffer).sort_stats("tottime").print_stats(top)
    return buffer.getvalue()


def run_benchmarks(
    config: Config,
    repeats: int = 5,
    study: bool = True,
    on_stage: Callable[[str], None] | None = None,
    scaling_tasks: int = 6,
) -> tuple[list[BenchRow], dict[str, float]]:
    """Every benchmark row; ``study=False`` skips the minute-long whole-study row."""
    say = on_stage or (lambda _: None)
    say("step costs")
    rows = bench_steps(config, repeats)
    say("worker scaling")
    rows.extend(bench_scaling(config, tasks=scaling_tasks, repeats=min(repeats, 3)))
    stages: dict[str, float] = {}
    if study:
        say("whole paper study")
        row, stages = bench_study(config)
        rows.append(row)
    return rows, stages
