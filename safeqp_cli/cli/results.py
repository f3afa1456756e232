"""The commands that read run files and their comparisons: analyze, compare, pool and reproduction."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..config import Config

from .common import (
    app, ARM_CHOICES, _arms_asked, _check_choice, _check_labels, _check_output, _distinct, _note, out, OverwriteOpt,
    _print_wide_table, _staged, _table, _times, UsageError, _user_errors,
)


def _print_tables(tables: dict) -> None:
    from ..analysis.tables import table_cells

    titles = {"table1": "Table I: impact energy E_imp - E_lim", "table2": "Table II: contact force F - F_safe",
              "summary": "Summary"}
    for section, title in titles.items():
        out.print(_table(title, *table_cells(tables, section)))


@app.command("analyze")
def analyze_cmd(
    run_path: Annotated[Path, typer.Argument(metavar="RUN.h5", help="run file from 'safeqp run'")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="folder for tables "
                                          "and figures")] = Path("results/analysis"),
    overwrite: OverwriteOpt = False,
) -> None:
    """Tables I and II and Figures 5-14 of the paper from the stored traces (nothing is re-simulated).

    Writes tables.md, tables.json and fig05a.png ... fig14.png to the output folder and prints the tables,
    then the scenarios with the largest energy and force excesses per arm, each with the 'safeqp show'
    command that opens it.
    """
    from ..analysis import build_tables, make_figures, tables_markdown
    from ..analysis.tables import ARM_TITLES, DEGENERATE_REASON
    from ..analysis.worst import worst_lines, worst_markdown, worst_scenarios
    from ..store import provenance, read_run

    with _user_errors():
        run = read_run(run_path)
        if not run.arms:
            raise UsageError(f"{run_path}: holds no arm; run 'safeqp run' first")
        arms = run.finished_in_every_arm()
        if not arms:
            raise UsageError(f"{run_path}: an interrupted run with no scenario finished in every arm it holds; "
                             "continue it with 'safeqp run --resume'")
        _check_output(out_dir / "tables.json", overwrite, "analysis")
        if not run.complete:
            _note(f"{run_path} is an interrupted run; analysing the "
                  f"{len(next(iter(arms.values())))} scenarios finished in arm(s) {', '.join(arms)}")
        tables = build_tables(arms, run.config)
        tables["worst_scenarios"] = worst_scenarios(arms, run.config, run.common_indices(), str(run_path))
        # What the numbers come from and what computed them, as the HDF5 files record it.
        tables["source"] = {"run_file": str(Path(run_path).resolve()), "run_complete": run.complete,
                            "scenarios_sha256": run.scenarios_sha256, "run": run.provenance, "analysis": provenance()}
        with _staged(out_dir) as stage:
            (stage / "tables.json").write_text(json.dumps(tables, indent=2, allow_nan=False) + "\n")
            (stage / "tables.md").write_text(tables_markdown(tables) + worst_markdown(tables["worst_scenarios"]))
            figures = [out_dir / Path(f).name for f in make_figures(arms, run.config, stage)]  # where they end up
    _print_tables(tables)
    if "limits_note" in tables:
        out.print(f"note: {tables['limits_note']}", soft_wrap=True)
    if tables["excluded_degenerate"]:
        out.print(DEGENERATE_REASON)
        for e in tables["excluded_degenerate"]:
            out.print(f"  excluded: scenario {e['scenario']} ({e['arm']}), {e['degenerate_samples']} degenerate "
                      "samples")
    for arm, s in tables["summary"].items():
        qp = tables["qp"][arm]
        out.print(
            f"{ARM_TITLES[arm]}: {s['scenarios']} scenarios, goal reached {s['goal_reached']}, "
            f"{s['samples']} samples, E_imp > E_lim at {s['energy_exceedance_pct'] or 0:.2f} %, "
            f"F > F_safe at {s['force_exceedance_pct'] or 0:.2f} % of contact samples, "
            f"fallback torque at {qp['fallback_samples']} samples, diverged {s['diverged']}"
        )
    for heading, lines in worst_lines(tables["worst_scenarios"]):
        out.print(f"{heading}:", highlight=False)
        for line in lines:
            out.print(f"  {line}", highlight=False, soft_wrap=True)
    out.print(f"tables: {out_dir / 'tables.md'}, {out_dir / 'tables.json'}")
    out.print(f"figures: {len(figures)} PNG files in {out_dir}/ (fig05a.png ... fig14.png)")


COMPARE_OUTPUTS = ("compare.md", "compare.json", "compare.png")


def _compare_rows(run_paths: list[Path], runs: list, arm: str,
                  until: float | None) -> list[tuple[str, str, dict, Config]]:
    """(file, arm, {scenario index: trace}, config) per row; the files must hold the same scenarios and the arm,
    and each must reach the horizon ``until`` [s] (None: the whole run)."""
    if len({r.scenarios_sha256 for r in runs}) > 1:
        detail = ", ".join(f"{p} ({r.scenarios_sha256[:12] or 'none'})" for p, r in zip(run_paths, runs))
        raise UsageError(f"run files of different scenario sets (scenarios_sha256 differ): {detail}; "
                         "compare runs of the same scenarios file")
    rows = []
    for path, run in zip(run_paths, runs):
        for a in _arms_asked(path, run, arm):
            rows.append((str(path), a, dict(zip(run.indices[a], _judged(path, run.arms[a], run.config, until))),
                         run.config))
    return rows


def _judged(path: Path | str, traces: list, config: Config, until: float | None) -> list:
    """``traces`` of the run file ``path`` judged over 0 <= t <= ``until`` (``analysis.horizon``)."""
    from ..analysis.horizon import judged_at

    if until is None:
        return traces
    try:
        return judged_at(traces, config, until)
    except ValueError as exc:
        raise UsageError(f"--until: {path}: {exc}") from None


def _summaries(rows: list, labels: list[str], common: list[int], excluded: list[int], sha256: str,
               until: float | None) -> list:
    """``compare.summarize_run`` of every row (in the rows' order), reading one run file at a time with the
    trace fields the comparison needs: the traces of one file are held at a time, whatever the number of rows.
    Each trace is judged up to ``until`` [s] (None: whole). A file whose scenarios changed since its index was
    read (``sha256``) is refused."""
    from ..analysis.compare import COMPARE_FIELDS, summarize_run
    from ..store import read_run

    summaries: list = [None] * len(rows)
    for path in dict.fromkeys(r[0] for r in rows):  # the files in order, each once
        mine = [j for j, r in enumerate(rows) if r[0] == path]
        run = read_run(Path(path), arms=tuple(rows[j][1] for j in mine), fields=COMPARE_FIELDS)
        if run.scenarios_sha256 != sha256:
            raise UsageError(f"{path}: rewritten while it was compared (its scenarios_sha256 changed); compare again")
        for j in mine:
            _, arm, _, config = rows[j]
            traces = dict(zip(run.indices[arm], _judged(path, run.arms[arm], config, until)))
            summaries[j] = summarize_run(labels[j], [traces[i] for i in common], config, excluded)
        del run, traces  # before the next file is read
    return summaries


@app.command("compare")
def compare_cmd(
    run_paths: Annotated[list[Path], typer.Argument(metavar="RUN.h5", help="run files of the same scenarios")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="folder for the comparison")] = Path("results/compare"),
    arm: Annotated[str, typer.Option("--arm", help="arm of each file: 'with', 'without' or 'both' (every arm it "
                                     "holds)")] = "with",
    seed: Annotated[int, typer.Option(min=0, help="seed of the bootstrap over scenarios")] = 0,
    resamples: Annotated[int, typer.Option(min=1, help="bootstrap resamples")] = 1000,
    label: Annotated[
        Optional[list[str]],
        typer.Option("--label", help="name of a row, once per row in order [default: the config keys that differ]"),
    ] = None,
    baseline: Annotated[Optional[str], typer.Option(
        "--baseline", metavar="LABEL", help="the row whose goals every other row's are set against, scenario by "
        "scenario [default: the first row]")] = None,
    until: Annotated[Optional[float], typer.Option(
        "--until", metavar="SECONDS", help="judge every run as a run of SECONDS [s]: limits and contacts over "
        "0 <= t <= SECONDS, the success test at SECONDS [default: each run's whole duration]")] = None,
    overwrite: OverwriteOpt = False,
) -> None:
    """Compare runs of the same scenarios: one row per (run file, arm), with 95 % bootstrap intervals.

    Each row is labelled by the config keys whose values differ between the rows, or by --label. Columns:
    shares of samples over the energy and force limits, worst and mean excesses, contact, goals reached and
    time to the goal, the goals each row lost and gained against the --baseline row, QP fallbacks, slack
    use and step cost
    (docs/api.md, "Comparing runs"). Writes compare.md, compare.json and compare.png to the output folder
    and prints the table.
    """
    from ..analysis.compare import EXCLUSION_FIELDS, compare_summaries, excluded_scenarios, row_labels
    from ..analysis.compare_table import comparison_cells, comparison_markdown
    from ..analysis.compare_figure import comparison_figure
    from ..analysis.horizon import judged_over
    from ..store import provenance, read_run

    with _user_errors():
        _check_choice("--arm", arm, ARM_CHOICES)
        resolved = _distinct(run_paths)
        # First the index of each file (its scenarios, config and degenerate contacts), then one file at a time.
        runs = [read_run(p, fields=EXCLUSION_FIELDS) for p in run_paths]
        rows = _compare_rows(run_paths, runs, arm, until)
        if until is not None:  # every file accepted it: record it on the time grid (of the first; all fit it)
            from ..analysis.horizon import on_grid

            until = on_grid(rows[0][3], until)
        common = sorted(set.intersection(*(set(r[2]) for r in rows)))
        if not common:
            raise UsageError(f"{', '.join(map(str, run_paths))}: no scenario is finished in every run compared; "
                             "continue the interrupted ones with 'safeqp run --resume'")
        labels, differing = row_labels([r[3] for r in rows], [r[1] for r in rows], [r[0] for r in rows])
        if label:
            if len(label) != len(rows):
                raise UsageError(f"--label given {_times(len(label))} for {len(rows)} rows (one per run file and arm)")
            labels = list(label)
            _check_labels(labels)
        if baseline is not None and baseline not in labels:  # labels are distinct: given ones are checked above
            raise UsageError(f"--baseline {baseline!r}: no row has that label; the rows: "
                             f"{', '.join(map(repr, labels))}")
        for name in COMPARE_OUTPUTS:
            _check_output(out_dir / name, overwrite, "comparison")
        if any(len(r[2]) > len(common) for r in rows):
            _note(f"comparing the {len(common)} scenarios finished in every run")
        excluded = excluded_scenarios([[r[2][i] for i in common] for r in rows])
        summaries = _summaries(rows, labels, common, excluded, runs[0].scenarios_sha256, until)
        comparison = compare_summaries(summaries, seed=seed, resamples=resamples, scenario_ids=common,
                                       baseline=0 if baseline is None else labels.index(baseline))
        for row, r in zip(comparison["rows"], rows):
            row.update(file=str(Path(r[0]).resolve()), arm=r[1])
        comparison["until_s"] = until
        # The time every row is judged up to, which the pool checks: --until, or the rows' one duration.
        durations = {r[3].simulation.duration for r in rows}
        comparison["horizon_s"] = until if until is not None else durations.pop() if len(durations) == 1 else None
        if comparison["horizon_s"] is None:
            lasting = ", ".join(f"{d:g}" for d in sorted(durations))
            _note(f"the runs last {lasting} s, and each row is judged over its own duration: "
                  "goals and contact times are not comparable between them; --until "
                  f"{min(durations):g} judges every row up to the same time")
        comparison["source"] = {
            "scenarios_sha256": runs[0].scenarios_sha256, "differing_keys": differing,
            "runs": [{"run_file": str(p), "run_complete": r.complete, "run": r.provenance}
                     for p, r in zip(resolved, runs)],
            "analysis": provenance(),
        }  # fmt: skip
        with _staged(out_dir) as stage:
            (stage / "compare.json").write_text(json.dumps(comparison, indent=2, allow_nan=False) + "\n")
            (stage / "compare.md").write_text(comparison_markdown(comparison))
            comparison_figure(summaries, stage / "compare.png")
    judged = "" if until is None else f", {judged_over(until)}"
    title = f"Comparison over {len(common)} scenarios{judged} [95 % bootstrap interval]"
    _print_wide_table(title, *comparison_cells(comparison), label_header="run")
    for note in comparison.get("limits_notes", []):
        out.print(f"note: {note}", soft_wrap=True)
    out.print(f"comparison: {', '.join(str(out_dir / name) for name in COMPARE_OUTPUTS)}")


POOL_OUTPUTS = ("pool.md", "pool.json")


@app.command("pool")
def pool_cmd(
    compare_paths: Annotated[list[Path], typer.Argument(
        metavar="COMPARE.json", help="compare.json of 'safeqp compare', one per scenario set")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="folder for the pooled table")] = Path("results/pool"),
    overwrite: OverwriteOpt = False,
) -> None:
    """Pool comparisons of different scenario sets: each row label's counts summed over the sets.

    For every label that is in each comparison: scenarios, samples over each limit, slack samples, goals,
    goals within the limits, and the goals lost and gained against the baseline summed over the sets, with
    the exact McNemar p of the sums (the sets' scenarios are independent draws). Each set is named by the
    folder that holds its compare folder (results/ablation/fresh/compare/compare.json: fresh), or else by
    the file's own folder. Refuses a scenario set given twice, two sets of one name and sets with
    different baselines or judged at different horizons (run durations, or compare --until). Writes
    pool.md and pool.json to the output folder and prints the table, and each set's goals beside it.
    """
    from ..analysis.horizon import judged_over
    from ..analysis.pool import NOT_A_COMPARISON, PoolError, is_comparison, per_set_cells, pool_comparisons, \
        pooled_cells, pooled_markdown
    from ..store import provenance

    with _user_errors():
        resolved = _distinct(compare_paths)
        comparisons = []
        for path in compare_paths:
            try:
                comparisons.append(json.loads(path.read_text()))
            except OSError as exc:
                raise UsageError(f"{path}: cannot read it ({exc.strerror})") from None
            except (json.JSONDecodeError, UnicodeDecodeError):
                raise UsageError(f"{path}: not JSON; give the compare.json files of 'safeqp compare'") from None
            if not is_comparison(comparisons[-1]):
                raise UsageError(f"{path}: {NOT_A_COMPARISON}")
        names = [_set_name(p) for p in resolved]
        try:
            pooled = pool_comparisons(comparisons, names)
        except PoolError as exc:
            raise UsageError(str(exc)) from None
        for name in POOL_OUTPUTS:
            _check_output(out_dir / name, overwrite, "pooled table")
        pooled["source"] = {
            "comparisons": [{"file": str(p), "scenarios_sha256": (c.get("source") or {}).get("scenarios_sha256")}
                            for p, c in zip(resolved, comparisons)],
            "analysis": provenance(),
        }
        with _staged(out_dir) as stage:
            (stage / "pool.json").write_text(json.dumps(pooled, indent=2, allow_nan=False) + "\n")
            (stage / "pool.md").write_text(pooled_markdown(pooled))
    horizon = "" if pooled["horizon_s"] is None else f", {judged_over(pooled['horizon_s'])}"
    _print_wide_table(f"Pooled over {len(names)} scenario sets (baseline {pooled['baseline']!r}{horizon})",
                      *pooled_cells(pooled), label_header="run")
    _print_wide_table("Goals per set (lost / gained vs baseline)", *per_set_cells(pooled), label_header="set")
    out.print(f"pooled: {', '.join(str(out_dir / name) for name in POOL_OUTPUTS)}")


def _set_name(resolved: Path) -> str:
    """A comparison's set, from its resolved path: the folder of its compare folder
    (results/ablation/fresh/compare/compare.json: fresh)."""
    folder = resolved.parent
    return folder.parent.name if folder.name == "compare" else folder.name


def _file_labels(resolved: list[Path]) -> list[str]:
    """A column name per file: its name without .h5, or, where two share it, its folder and name
    (results/reproduction/point/run.h5: point/run), or else its path."""
    stems = [p.stem for p in resolved]
    labels = [f"{p.parent.name}/{p.stem}" if stems.count(p.stem) > 1 else p.stem for p in resolved]
    return labels if len(set(labels)) == len(labels) else [str(p) for p in resolved]


REPRODUCTION_OUTPUTS = ("reproduction.md", "reproduction.json", "reproduction.png")


@app.command("reproduction")
def reproduction_cmd(
    run_paths: Annotated[list[Path], typer.Argument(metavar="RUN.h5", help="run files with both arms, one per column")],
    label: Annotated[Optional[list[str]], typer.Option("--label", help="name of a column, once per run file in order "
                                                                       "[default: the file names]")] = None,
    scenario50: Annotated[Optional[Path], typer.Option(
        "--scenario50", metavar="RUN.h5", help="a run of hand-built degenerate-contact scenarios, reported per "
        "scenario (configs/reproduction/scenario50.yaml)")] = None,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="folder for the report")] = Path("results/reproduction"),
    seed: Annotated[int, typer.Option(min=0, help="seed of the bootstrap over scenarios")] = 0,
    resamples: Annotated[int, typer.Option(min=1, help="bootstrap resamples")] = 1000,
    overwrite: OverwriteOpt = False,
) -> None:
    """The paper's Tables I and II beside each run's, with 95 % bootstrap intervals over its scenarios.

    One column per run file (each its own scenario set, with both arms): Table I, Table II, the contact time per
    scenario with contact, the with / without ratios, the scenarios flagged degenerate; each number says whether
    the paper's value lies in its interval. Writes reproduction.md, reproduction.json and reproduction.png.
    """
    from ..analysis.reproduction import degenerate_rows, reproduction_column, reproduction_figure, reproduction_markdown
    from ..store import provenance, read_run

    with _user_errors():
        resolved = _distinct(run_paths)
        if label:
            labels = list(label)
            if len(labels) != len(run_paths):
                raise UsageError(f"--label given {_times(len(labels))} for {len(run_paths)} run files")
            _check_labels(labels)
        else:
            labels = _file_labels(resolved)
        columns, sources = [], []
        for path, name in zip(run_paths, labels):
            run = read_run(path)
            arms = run.finished_in_every_arm()
            if set(arms) != {"without", "with"}:
                raise UsageError(f"{path}: needs both arms finished (it holds: {', '.join(run.arms) or 'none'}); "
                                 "run 'safeqp run' without --with-constraints / --without-constraints, or --resume it")
            columns.append(reproduction_column(name, arms, run.config, run.common_indices(), seed, resamples))
            sources.append({"run_file": str(path.resolve()), "run_complete": run.complete, "run": run.provenance})
        degenerate = None
        if scenario50 is not None:
            run = read_run(scenario50)
            arms = run.finished_in_every_arm()
            degenerate = degenerate_rows(arms, run.config, [run.scenarios.scenarios[i].obstacles
                                                            for i in run.common_indices()])
            sources.append({"run_file": str(scenario50.resolve()), "run_complete": run.complete, "run": run.provenance})
        for name in REPRODUCTION_OUTPUTS:
            _check_output(out_dir / name, overwrite, "report")
        report = {"columns": columns, "scenario50": degenerate,
                  "bootstrap": {"seed": seed, "resamples": resamples, "level": 0.95, "unit": "scenario"},
                  "source": {"runs": sources, "analysis": provenance()}}
        with _staged(out_dir) as stage:
            (stage / "reproduction.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
            (stage / "reproduction.md").write_text(reproduction_markdown(report))
            reproduction_figure(report, stage / "reproduction.png")
    out.print(reproduction_markdown(report), highlight=False, markup=False, soft_wrap=True)
    out.print(f"report: {', '.join(str(out_dir / name) for name in REPRODUCTION_OUTPUTS)}")
#: Values of show --video: show.VIDEO_FORMATS and "none" (spelt out: matplotlib loads only when a command draws).
