"""Runs judged at an earlier horizon: the first T seconds of each trace, as a T-second run records them.

``safeqp compare --until T`` compares runs over 0 <= t <= T only. A run simulated for longer than the
5 s of the paper's success test thus also gives its 5-s comparison, bit for bit, and shows when the
goals arrive that the test misses (docs/horizon.md). ``safeqp horizon`` draws the goals a run reaches
against the horizon T, for every T at once (``goals_by_horizon``), pooled over scenario sets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import STEP_TOL, Config
from ..trace import Trace, truncated
from .compare import at_goal


def judged_over(seconds: float | None) -> str:
    """What a table of runs judged up to ``seconds`` [s] says of them ("" for None: the whole runs)."""
    return "" if seconds is None else f"judged over 0 <= t <= {seconds:g} s"


def horizon_samples(config: Config, seconds: float) -> int:
    """Samples t = k dt with t <= ``seconds`` [s] of a run of ``config``.

    Raises:
        ValueError: ``seconds`` is not a positive finite number, not a whole number of the run's steps, shorter
            than one step, or beyond its duration.
    """
    sim = config.simulation
    if not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"a horizon must be a positive number of seconds, got {seconds:g}")
    steps = seconds / sim.dt
    if abs(steps - round(steps)) > STEP_TOL:
        raise ValueError(f"{seconds:g} s is not a whole number of the run's time steps (dt = {sim.dt:g} s)")
    if round(steps) < 1:
        raise ValueError(f"{seconds:g} s is shorter than the run's time step (dt = {sim.dt:g} s)")
    if round(steps) + 1 > sim.samples:
        raise ValueError(f"{seconds:g} s is beyond the run's simulated {sim.duration:g} s")
    return int(round(steps)) + 1


def on_grid(config: Config, seconds: float) -> float:
    """``seconds`` [s] as the time of the last sample ``horizon_samples`` keeps, k dt (to 1e-9 s): a horizon
    within round-off of the grid is recorded as the grid's time."""
    return round((horizon_samples(config, seconds) - 1) * config.simulation.dt, 9)


def judged_at(traces: Sequence[Trace], config: Config, seconds: float) -> list[Trace]:
    """``traces`` of a run of ``config`` judged over 0 <= t <= ``seconds`` (``trace.truncated``)."""
    samples, sc = horizon_samples(config, seconds), config.scenarios
    return [truncated(t, samples, sc.success_tolerance, sc.success_velocity, sc.success_samples) for t in traces]


def goals_by_horizon(trace: Trace, config: Config) -> np.ndarray:
    """Per sample k, whether ``trace`` judged at t_k = k dt reaches its goal, (S,) bool:
    ``truncated(trace, k + 1, ...).goal_reached`` for every k at once.

    That is the success test's per-sample condition (``compare.at_goal``) at each of the
    ``scenarios.success_samples`` samples ending at k. A sample after a divergence has no goal error
    (NaN), so a trace judged past its divergence reaches nothing, and one judged before it is judged as
    completed, as ``truncated`` does.
    """
    sc = config.scenarios
    if trace.status not in ("completed", "diverged"):
        return np.zeros(trace.samples, dtype=bool)
    held = np.concatenate([[0], np.cumsum(at_goal(trace, sc.success_tolerance, sc.success_velocity))])
    n = sc.success_samples
    reached = np.zeros(trace.samples, dtype=bool)
    reached[n - 1:] = held[n:] - held[:-n] == n  # samples k-n+1 .. k all at the goal
    return reached


@dataclass(frozen=True)
class HorizonCurve:
    """The goals one run (or one label's runs, pooled over scenario sets) reaches against the horizon.

    Attributes:
        label: the run's name.
        files: the run files pooled, one per scenario set.
        scenarios: scenarios judged, over all files.
        t: horizons T = k dt [s], (S,).
        goals: scenarios whose success test passes when judged at T, (S,).
    """

    label: str
    files: tuple[str, ...]
    scenarios: int
    t: np.ndarray
    goals: np.ndarray

    def at(self, seconds: float) -> int:
        """Goals when judged at the horizon nearest ``seconds`` [s]."""
        return int(self.goals[int(np.argmin(np.abs(self.t - seconds)))])


def _one_grid(runs: Sequence[tuple[str, Sequence[Trace], Config]], what: str) -> tuple[float, int]:
    """(dt [s], samples) shared by every run of ``runs``; ValueError naming each file's otherwise."""
    grids = {(config.simulation.dt, config.simulation.samples) for _, _, config in runs}
    if len(grids) != 1:
        listed = ", ".join(f"{f} (dt {c.simulation.dt:g} s, {c.simulation.duration:g} s)" for f, _, c in runs)
        raise ValueError(f"{what}: runs of different time steps or durations: {listed}")
    return grids.pop()


def horizon_curve(label: str, runs: Sequence[tuple[str, Sequence[Trace], Config]]) -> HorizonCurve:
    """The ``HorizonCurve`` of ``runs`` = (file, traces, config) of one label, summed over the files.

    Raises:
        ValueError: the runs have different time steps or durations, so their horizons differ.
    """
    dt, samples = _one_grid(runs, f"{label}: cannot be summed")
    goals = np.zeros(samples, dtype=int)
    for _, traces, config in runs:
        for trace in traces:
            goals += goals_by_horizon(trace, config)
    return HorizonCurve(label, tuple(f for f, _, _ in runs), sum(len(traces) for _, traces, _ in runs),
                        np.arange(samples) * dt, goals)


def horizon_curves(groups: dict[str, Sequence[tuple[str, Sequence[Trace], Config]]]) -> list[HorizonCurve]:
    """A ``horizon_curve`` per label of ``groups`` (label -> its runs), all on one time grid so that they
    can be set against each other.

    Raises:
        ValueError: two runs, of one label or of two, have different time steps or durations.
    """
    _one_grid([run for runs in groups.values() for run in runs], "the curves cannot be compared")
    return [horizon_curve(label, runs) for label, runs in groups.items()]


def horizon_table(curves: Sequence[HorizonCurve], horizons: Sequence[float]) -> tuple[list[str], list[list[str]]]:
    """Headers and cells: per curve its scenarios and its goals at each of ``horizons`` [s] (and the
    difference to the first curve's)."""
    headers = ["run", "scenarios", *(f"goals at {h:g} s" for h in horizons)]
    first = curves[0]
    rows = []
    for c in curves:
        cells = [str(c.at(h)) if c is first else f"{c.at(h)} ({c.at(h) - first.at(h):+d})" for h in horizons]
        rows.append([c.label, str(c.scenarios), *cells])
    return headers, rows


def table_horizons(curves: Sequence[HorizonCurve]) -> list[float]:
    """The whole seconds at which some curve has a goal, up to the runs' end, and the end itself."""
    end = float(curves[0].t[-1])
    whole = [float(s) for s in range(1, int(np.floor(end + STEP_TOL)) + 1) if any(c.at(s) for c in curves)]
    return whole if whole and abs(whole[-1] - end) < STEP_TOL else [*whole, end]


def horizon_figure(curves: Sequence[HorizonCurve], path: Path) -> None:
    """horizon.png: each curve's goals [% of its scenarios] against the horizon, and the difference of each
    to the first curve's [scenarios], from shortly before the first goal."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .compare_figure import run_colors

    fig = Figure(figsize=(12.0, 4.4), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    share, diff = fig.subplots(1, 2)
    reached = [np.flatnonzero(c.goals) for c in curves]
    start = min((float(c.t[r[0]]) for c, r in zip(curves, reached) if r.size), default=0.0)
    left = max(0.0, start - 0.5)
    first = curves[0]
    for c, color in zip(curves, run_colors(len(curves))):
        share.plot(c.t, 100.0 * c.goals / c.scenarios, color=color, lw=1.2,
                   label=f"{c.label} ({c.scenarios} scenarios)")
        if c is not first:
            diff.plot(c.t, c.goals - first.goals, color=color, lw=1.2, label=f"{c.label} - {first.label}")
    share.set(xlabel="horizon T [s]: the success test at the samples ending at T",
              ylabel="goals reached [% of scenarios]", xlim=(left, float(first.t[-1])), ylim=(0, 100),
              title="goals reached when judged at T")
    diff.axhline(0.0, color="k", lw=0.8)
    diff.set(xlabel="horizon T [s]", ylabel="goals reached, difference [scenarios]", xlim=(left, float(first.t[-1])),
             title=f"against {first.label}")
    for ax in (share, diff):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", fontsize=9)
    fig.savefig(path, dpi=100)
