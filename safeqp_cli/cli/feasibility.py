"""The feasibility command: which safety constraints conflict at the steps of a scenario whose rows could not hold."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer

from .common import (
    app, _check_folder, _check_output, console, _load_robot, _note, out, OverwriteOpt, _staged, _table, UsageError,
    _user_errors,
)

#: Steps listed at most when --steps is not given (the first ones with qp_slack > 0).
DEFAULT_STEPS_SHOWN = 40
FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def _parse_steps(text: str, samples: int) -> list[int]:
    """'1203-1212,1300' -> [1203, ..., 1212, 1300], each step below ``samples``."""
    steps: list[int] = []
    for part in text.split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not match:
            raise UsageError(f"--steps {text!r}: expected steps and ranges such as 1203-1212,1300")
        first, last = int(match[1]), int(match[2] or match[1])
        if last < first:
            raise UsageError(f"--steps {text!r}: the range {first}-{last} runs backwards")
        if last >= samples:
            raise UsageError(f"--steps {text!r}: step {last}: the scenario's steps are 0-{samples - 1}")
        steps += range(first, last + 1)
    return sorted(set(steps))


def _number(value: float | None) -> float | str | None:
    """A least violation for JSON: inf (a zero row that fails whatever the torque) as the string "inf"."""
    return "inf" if value == float("inf") else value


def _cell(value: float | None) -> str:
    return "-" if value is None else f"{value:+.3g}"


@app.command("feasibility")
def feasibility_cmd(
    run_path: Annotated[Path, typer.Argument(metavar="RUN.h5", help="run file from 'safeqp run' with the arm 'with'")],
    scenario: Annotated[int, typer.Option("--scenario", "-n", help="scenario index, 0-based as the run file's groups "
                                          "s000, s001, ...", show_default=False)],
    steps: Annotated[Optional[str], typer.Option(
        "--steps", help="steps k (sample k to k + 1) to examine, e.g. 1203-1212,1300 [default: the steps whose rows "
        f"were softened, qp_slack > 0, the first {DEFAULT_STEPS_SHOWN}]", show_default=False)] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the results as JSON instead of a table")] = False,
    figure: Annotated[Optional[Path], typer.Option(
        "--figure", metavar="FILE", help="also draw the examined steps to this .png, .svg or .pdf: E_imp/E_lim and "
        "F/F_safe, the least violations, the joint speeds and m_ap over the samples they span (widen it with --steps)",
        show_default=False)] = None,
    overwrite: OverwriteOpt = False,
) -> None:
    """Which safety constraints conflict at a step: the least violation of each one's rows alone, of all but one, and
    of all, within the torque limits.

    The scenario is simulated again under the run's config with each constraint's rows kept. For a set of rows
    scaled to unit norm, a linear program finds the torque within +-tau_max that violates the worst row least:
    v* <= 0 [N m], the rows hold together with |v*| to spare; v* > 0, no torque within the torque limits holds
    them (docs/method.md, "Why rows could not hold"). The rerun must give the stored trace bit for bit; a
    difference (another version of safeqp or its libraries) is reported.
    """
    from ..feasibility import scenario_feasibility
    from ..store import read_run

    with _user_errors():
        run = read_run(run_path, arms=("with",), fields=("t", "q"))  # q: the rerun is checked against it
        if "with" not in run.arms or not run.arms["with"]:
            raise UsageError(f"{run_path}: holds no scenario of the arm 'with' (run it with --with-constraints)")
        count = len(run.scenarios.scenarios)
        if not 0 <= scenario < count:
            raise UsageError(f"{run_path}: has no scenario {scenario}; its scenarios are 0-{count - 1}")
        if scenario not in run.indices["with"]:
            raise UsageError(f"{run_path}: scenario {scenario} is not finished in the arm 'with' (an interrupted run)")
        if not run.config.constraints.safety:
            raise UsageError(f"{run_path}: its config has no safety constraints (constraints.safety is empty)")
        stored = run.arms["with"][run.indices["with"].index(scenario)]
        asked = None if steps is None else _parse_steps(steps, run.config.simulation.samples)
        if figure is not None:
            if figure.suffix.lower() not in FIGURE_SUFFIXES:
                raise UsageError(f"--figure {figure}: give a file name ending in {', '.join(FIGURE_SUFFIXES)}")
            # Its folder is made when the figure is drawn: a command that draws none leaves nothing behind.
            _check_output(figure, overwrite, "figure", "--figure", make_folder=False)
        robot = _load_robot(run.config, f"{run_path}:/config", stored=True, urdf=run.robot_urdf)
        try:
            with console.status(f"simulating scenario {scenario} again, with its rows kept ..."):
                trace, results = scenario_feasibility(run.config, run.scenarios.scenarios[scenario], asked, robot,
                                                      limit=DEFAULT_STEPS_SHOWN)
        except ValueError as exc:
            raise UsageError(f"{run_path}, scenario {scenario}: {exc}") from None
    same = np.array_equal(trace.arrays["q"], stored.arrays["q"], equal_nan=True)
    if not same:
        _note(f"the rerun of scenario {scenario} differs from the trace stored in {run_path} "
              "(made by another version of safeqp or of its libraries): the rows are the rerun's")
    softened = int(np.sum(trace.arrays["qp_slack"] > 0))
    if asked is None and not results:
        unwritten = f" (no figure written to {figure})" if figure is not None else ""
        out.print(f"scenario {scenario}: no step with qp_slack > 0; give --steps to examine others{unwritten}")
        return
    shown = results
    if figure is not None:
        from ..analysis.feasibility_figure import feasibility_figure

        with _user_errors():
            _check_folder(figure.parent)
        with _staged(figure.parent) as stage:
            feasibility_figure(trace, shown, run.config, stage / figure.name,
                               f"{run_path}, scenario {scenario}: least violation of the rows within the torque limits")
        console.print(f"wrote {figure}")
    if as_json:
        steps_out = [{**dataclasses.asdict(r), "alone": {n: _number(v) for n, v in r.alone.items()},
                      "without": {n: _number(v) for n, v in r.without.items()}, "together": _number(r.together)}
                     for r in shown]
        out.print_json(json.dumps({"scenario": scenario, "rerun_matches_stored": same, "unit": "N m",
                                   "softened_steps": softened, "steps": steps_out}))
        return
    names = list(shown[0].alone)
    dt = run.config.simulation.dt
    headers = (["step k", "t_k [s]", "qp_slack [N m]"] + [f"{n} alone" for n in names]
               + ([f"without {n}" for n in names] if len(names) > 1 else []) + ["all"])
    rows = [[str(r.step), f"{r.step * dt:.3f}", f"{r.slack:.3g}"] + [_cell(r.alone[n]) for n in names]
            + [_cell(r.without[n]) for n in r.without] + [_cell(r.together)] for r in shown]
    out.print(_table(f"Least violation v* [N m] of the rows within the torque limits, scenario {scenario}", headers,
                     rows))
    if asked is None and len(shown) < softened:
        out.print(f"(the first {len(shown)} of {softened} steps with qp_slack > 0; --steps shows others)")
