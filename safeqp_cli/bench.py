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

from .config import Config, with_overrides
from .robot import load_robot, wire_points
from .scenarios import Scenario, evaluate_try
from .simulation import simulate

#: Reference start [rad] and goal [m], and where its obstacles sit on the free motion: (sample, link, s).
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
    free = Scenario(BENCH_Q0, BENCH_GOAL)
    trace = simulate(config, free, with_constraints=False, robot=robot)
    data = robot.create_data()
    placed = []
    for sample, link, s in BENCH_PLACEMENTS:
        # A config with a shorter duration puts the obstacle on the last sample it has.
        p = wire_points(robot, data, trace.q[min(sample, trace.samples - 1)])
        placed.append(Scenario(BENCH_Q0, BENCH_GOAL, [p[link - 1] + s * (p[link] - p[link - 1])]))
    return free, placed


def _step_times(config: Config, scenarios: list[Scenario], with_constraints: bool, repeats: int) -> list[float]:
    """Per-step cost [us] of each repeat: a repeat simulates every scenario once."""
    robot = load_robot(config.robot)
    out = []
    for _ in range(repeats):
        steps, elapsed = 0, 0.0
        for scenario in scenarios:
            started = time.perf_counter()
            trace = simulate(config, scenario, with_constraints, robot=robot)
            elapsed += time.perf_counter() - started
            steps += trace.samples
        out.append(1e6 * elapsed / steps)
    return out


def bench_steps(config: Config, repeats: int = 5) -> list[BenchRow]:
    """Median cost of one time step in free motion, with an obstacle, and with both constraints."""
    free, placed = bench_scenarios(config)
    clarabel = with_overrides(config, "solver", name="clarabel")
    daqp = with_overrides(config, "solver", name="daqp")
    return [
        _row("step, free motion (scenario search)", "us", _step_times(config, [free], False, repeats), 30.0),
        _row("step, obstacle, constraints off", "us", _step_times(config, placed, False, repeats), 50.0),
        _row("step, both constraints, Clarabel", "us", _step_times(clarabel, placed, True, repeats), 100.0),
        _row("step, both constraints, DAQP", "us", _step_times(daqp, placed, True, repeats), 100.0),
    ]


def _search_time(config: Config, tries: int, workers: int) -> float:
    from .parallel import map_tasks

    started = time.perf_counter()
    for _ in map_tasks(evaluate_try, config, range(tries), workers):
        pass
    return time.perf_counter() - started


def bench_scaling(config: Config, tries: int = 64, repeats: int = 3) -> BenchRow:
    """Throughput ratio of the scenario search on 2 workers over 1 (same tries, pool start-up included)."""
    ratios = [_search_time(config, tries, 1) / _search_time(config, tries, 2) for _ in range(repeats)]
    return _row(f"workers 1 -> 2 throughput ({tries} search tries)", "x", ratios, 1.8, higher=True)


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
    """cProfile of the constrained obstacle scenarios: where a step's time goes."""
    _, placed = bench_scenarios(config)
    robot = load_robot(config.robot)
    profiler = cProfile.Profile()
    profiler.enable()
    for scenario in placed:
        simulate(config, scenario, True, robot=robot)
    profiler.disable()
    buffer = io.StringIO()
    pstats.Stats(profiler, stream=buffer).sort_stats("tottime").print_stats(top)
    return buffer.getvalue()


def run_benchmarks(
    config: Config,
    repeats: int = 5,
    study: bool = True,
    on_stage: Callable[[str], None] | None = None,
    scaling_tries: int = 64,
) -> tuple[list[BenchRow], dict[str, float]]:
    """Every benchmark row; ``study=False`` skips the minute-long whole-study row."""
    say = on_stage or (lambda _: None)
    say("step costs")
    rows = bench_steps(config, repeats)
    say("worker scaling")
    rows.append(bench_scaling(config, tries=scaling_tries, repeats=min(repeats, 3)))
    stages: dict[str, float] = {}
    if study:
        say("whole paper study")
        row, stages = bench_study(config)
        rows.append(row)
    return rows, stages
