"""The ``horizon`` command: the goals runs reach against the horizon of the success test."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from .common import (
    app, _check_choice, _check_labels, _check_output, _distinct, _note, out, OverwriteOpt, _print_wide_table, _staged,
    _times, UsageError, _user_errors,
)

HORIZON_OUTPUTS = ("horizon.md", "horizon.json", "horizon.png")
#: The trace fields the success test reads.
GOAL_FIELDS = ("t", "goal_error", "goal_velocity")


@app.command("horizon")
def horizon_cmd(
    run_paths: Annotated[list[Path], typer.Argument(metavar="RUN.h5", help="run files, of one or more scenario sets")],
    label: Annotated[Optional[list[str]], typer.Option(
        "--label", help="name of each file's curve, once per file in order; files of one label are summed, one "
        "scenario set each [default: one curve per file, named by it]")] = None,
    arm: Annotated[str, typer.Option("--arm", help="arm of each file: 'with' or 'without'")] = "with",
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="folder for the curves")] = Path("results/horizon"),
    overwrite: OverwriteOpt = False,
) -> None:
    """Goals reached against the horizon T: each run judged at every sample time T as if it ended there.

    A scenario counts at T when its success test passes at the samples ending at T (what 'safeqp compare
    --until T' counts), so one run longer than the paper's 5 s shows when its goals arrive and whether
    they stay. Files given one --label are summed into one curve (different scenario sets, e.g. the six
    sets of make horizon); every label must cover the same sets, each file the same time step and duration.
    Writes horizon.md (the goals at each whole second with a goal, and at the end), horizon.json (every
    sample) and horizon.png to the output folder and prints the table.
    """
    from ..analysis.horizon import horizon_curves, horizon_figure, horizon_table, table_horizons
    from ..analysis.tables import markdown_table
    from ..store import provenance, read_run

    with _user_errors():
        _check_choice("--arm", arm, ("with", "without"))
        labels = list(label) if label else [str(p) for p in run_paths]
        if len(labels) != len(run_paths):
            raise UsageError(f"--label given {_times(len(labels))} for {len(run_paths)} run files (one per file)")
        _check_labels(labels, distinct=False)
        _distinct(run_paths)
        groups: dict[str, list] = {}
        sets: dict[str, list[str]] = {}
        read = []
        for path, name in zip(run_paths, labels):
            run = read_run(path, arms=(arm,), fields=GOAL_FIELDS)
            if not run.arms.get(arm):
                raise UsageError(f"{path}: has no arm {arm!r}")
            if run.scenarios_sha256 in sets.setdefault(name, []):
                raise UsageError(f"{path}: --label {name!r} already has a file of these scenarios; a label sums "
                                 "different scenario sets, each once")
            sets[name].append(run.scenarios_sha256)
            read.append((name, path, run))
        first = labels[0]
        for name in sets:
            if set(sets[name]) != set(sets[first]):
                only = [str(p) for n, p, r in read if n in (name, first) and
                        r.scenarios_sha256 not in set(sets[name]) & set(sets[first])]
                what = f"--label {name!r} and {first!r}" if label else f"{name} and {first}"
                raise UsageError(f"{what} cover different scenario sets ({', '.join(only)} in one only); give every "
                                 "label the same sets")
        # An interrupted run holds fewer scenarios: each set is counted over the scenarios finished in all its files.
        finished: dict[str, set[int]] = {}
        for _, _, run in read:
            done = set(run.indices[arm])
            finished[run.scenarios_sha256] = finished.get(run.scenarios_sha256, done) & done
        for name, path, run in read:
            keep = finished[run.scenarios_sha256]
            if not keep:
                raise UsageError(f"{path}: no scenario of its set is finished in every file given; continue the "
                                 "interrupted runs with 'safeqp run --resume'")
            if len(keep) < run.scenarios.accepted:
                _note(f"{path}: counting the {len(keep)} of its {run.scenarios.accepted} "
                      "scenarios finished in every file of its set (an interrupted run)")
            traces = [t for i, t in zip(run.indices[arm], run.arms[arm]) if i in keep]
            groups.setdefault(name, []).append((str(path), traces, run.config))
        try:
            curves = horizon_curves(groups)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        for name in HORIZON_OUTPUTS:
            _check_output(out_dir / name, overwrite, "horizon output")
        headers, rows = horizon_table(curves, table_horizons(curves))
        document = {
            "arm": arm, "dt": float(curves[0].t[1] - curves[0].t[0]) if len(curves[0].t) > 1 else None,
            "curves": [{"label": c.label, "files": [str(Path(f).resolve()) for f in c.files], "scenarios": c.scenarios,
                        "goals": c.goals.tolist()} for c in curves],
            "source": {"analysis": provenance()},
        }
        note = (f"Goals reached when each run is judged at the horizon T (its success test at the samples ending "
                f"at T), arm '{arm}'; in brackets the difference to {curves[0].label!r}.")
        with _staged(out_dir) as stage:
            (stage / "horizon.json").write_text(json.dumps(document, indent=2, allow_nan=False) + "\n")
            (stage / "horizon.md").write_text("\n".join([note, "", *markdown_table(headers, rows)]) + "\n")
            horizon_figure(curves, stage / "horizon.png")
    _print_wide_table("Goals reached against the horizon", headers, rows, label_header="run")
    out.print(f"horizon: {', '.join(str(out_dir / name) for name in HORIZON_OUTPUTS)}")
