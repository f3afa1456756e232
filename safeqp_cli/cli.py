"""The ``safeqp`` command line: find scenarios, run them, analyze the traces.

Each command loads its inputs, calls one library function and writes results;
all the work lives in the library. Errors in the user's inputs end with a
message naming what to fix and exit code 2, never a traceback.
"""

from __future__ import annotations

import json
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Iterator, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.measure import Measurement
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from .config import Config, ConfigError, load_config, with_overrides
from .interrupts import interruptible
from .parallel import default_workers
from .robot import RobotModelError

app = typer.Typer(
    name="safeqp",
    help=(
        "Human-safety QP constraints for robot control: reproduce and extend the study of impact-energy "
        "and contact-force limits on a 6-DoF manipulator.\n\n"
        "Typical use:  safeqp find-scenarios configs/paper.yaml;  safeqp run;  safeqp analyze results/run.h5"
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode="markdown",
)
console = Console(stderr=True)
out = Console()

EXIT_USAGE = 2


class UsageError(Exception):
    """A problem with the user's inputs or outputs."""


@contextmanager
def _user_errors() -> Iterator[None]:
    from .store import StoreError

    try:
        yield
    except (ConfigError, StoreError, RobotModelError, UsageError) as exc:
        console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_USAGE) from None


def _check_output(path: Path, overwrite: bool, what: str = "output file") -> None:
    """Refuse an existing file without --overwrite; make sure its folder is writable now."""
    if path.exists() and not overwrite:
        raise UsageError(f"{path}: {what} exists; pass --overwrite to replace it, or choose another --out")
    _check_folder(path.parent)


def _check_folder(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".safeqp-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"{folder}: cannot write there ({exc.strerror})") from None


def _load_robot(config: Config, source: str, stored: bool = False):
    """The robot of ``config``; a bad URDF or robot key is reported with the config it came from.

    ``stored``: the config is the one a result file recorded, whose ``robot.urdf`` is the
    absolute path of the machine and checkout that made it.
    """
    from .robot import load_robot

    try:
        return load_robot(config.robot)
    except RobotModelError as exc:
        hint = ""
        if stored and not Path(config.robot.urdf).is_file():
            hint = ("; the file was made in another checkout or on another machine: pass --config with the "
                    "study's YAML (its robot.urdf resolves against the YAML's folder)")
        raise RobotModelError(f"{source}: {exc}{hint}") from None


def _progress() -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


WorkersOpt = Annotated[
    Optional[int], typer.Option("--workers", "-j", min=1, help="worker processes [default: the machine's cores]")
]
OverwriteOpt = Annotated[bool, typer.Option("--overwrite", help="replace an existing output file")]
ExecutorOpt = Annotated[
    str,
    typer.Option("--executor", help="'local' worker processes, or 'dask' to send the tasks to a Dask cluster"),
]
SchedulerOpt = Annotated[
    Optional[str], typer.Option("--scheduler", help="Dask scheduler address (tcp://HOST:PORT) for --executor dask")
]


def _executor(kind: str, workers: int | None, scheduler: str | None):
    from .parallel import Executor

    if kind not in ("local", "dask"):
        raise UsageError(f"--executor must be 'local' or 'dask', not {kind!r}")
    if kind == "dask" and not scheduler:
        raise UsageError("--executor dask needs --scheduler tcp://HOST:PORT")
    if kind == "dask":
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise UsageError("--executor dask needs the cluster extra: pip install 'safeqp[cluster]'") from None
    return Executor(kind, workers or default_workers(), scheduler)


@app.command("find-scenarios")
def find_scenarios_cmd(
    config_path: Annotated[Path, typer.Argument(metavar="CONFIG", help="YAML config (keys override the paper's defaults)")],
    out_path: Annotated[Path, typer.Option("--out", "-o", help="scenarios file to write")] = Path("results/scenarios.h5"),
    seed: Annotated[Optional[int], typer.Option(help="override scenarios.seed")] = None,
    count: Annotated[Optional[int], typer.Option(help="override scenarios.count")] = None,
    workers: WorkersOpt = None,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    resume: Annotated[bool, typer.Option("--resume", help="continue an interrupted search in --out")] = False,
    overwrite: OverwriteOpt = False,
) -> None:
    """Find randomized scenarios whose free motion reaches its goal, and place obstacles on each path.

    Goals and starts are drawn at random; each try is simulated for the configured duration without
    obstacles and kept if the end-effector settles on the goal (SPEC section 7). Its scenarios.obstacles
    obstacles (default 1) are then put on the robot's wire at random samples, links and positions, each
    at a sample of its own and on a link of its own while obstacle_links has one left. Scenarios listed
    under scenarios.explicit are stored as given instead. The same seed and config give the same scenarios, with any --workers.
    """
    from .scenarios import check_scenarios, explicit_scenarios, search_scenarios
    from .store import read_scenarios, write_scenarios

    with _user_errors():
        config = load_config(config_path)
        if seed is not None:
            config = with_overrides(config, "scenarios", seed=seed)
        if count is not None:
            if config.scenarios.explicit:
                raise UsageError(f"{config_path}: --count does not apply to scenarios.explicit (all are stored)")
            config = with_overrides(config, "scenarios", count=count)
        previous = None
        if resume and out_path.exists():
            previous, stored, _ = read_scenarios(out_path)
            if stored.to_yaml() != config.to_yaml():
                raise UsageError(f"{out_path}: a search with another config; --resume needs the same config and options")
            if previous.complete:
                out.print(f"{out_path}: the search is already complete ({previous.accepted} scenarios)")
                return
        else:
            _check_output(out_path, overwrite)
        robot = _load_robot(config, str(config_path))  # report a bad URDF before any work
        sc = config.scenarios
        if not sc.explicit and sc.obstacle_links[1] > robot.n_links:
            raise UsageError(f"{config_path}: scenarios.obstacle_links {list(sc.obstacle_links)} goes past the "
                             f"robot's {robot.n_links} links (robot.points)")
        started = time.perf_counter()
        if sc.explicit:
            sset = explicit_scenarios(config)
            check_scenarios(sset.scenarios, robot, source=str(config_path), key="scenarios.explicit")
            console.print(f"{sset.accepted} explicit scenarios from {config_path}")
        else:
            jobs = _executor(executor, workers, scheduler)
            with _progress() as progress, interruptible() as check_interrupt:
                task = progress.add_task("scenarios", total=sc.count, info="")

                def on_try(result, accepted: int) -> None:
                    check_interrupt()
                    tries = result.index + 1
                    progress.update(task, completed=accepted,
                                    info=f"tries {tries}  accepted {accepted}  rate {100 * accepted / tries:.1f} %")

                try:
                    sset = search_scenarios(config, workers=jobs, on_try=on_try, resume_from=previous,
                                            on_checkpoint=lambda partial: write_scenarios(out_path, partial, config))
                    check_interrupt()  # one that came while the workers were being ended
                except (RuntimeError, ConfigError) as exc:
                    raise UsageError(f"{config_path}: {exc}") from None
                except KeyboardInterrupt:
                    progress.stop()
                    console.print(f"[yellow]interrupted:[/] {out_path} holds the search so far (marked incomplete); "
                                  "continue with --resume", soft_wrap=True)
                    raise typer.Exit(130) from None
        write_scenarios(out_path, sset, config)
    elapsed = time.perf_counter() - started
    out.print(
        f"{sset.accepted} scenarios from {sset.tries} tries "
        f"({100 * sset.accepted / max(sset.tries, 1):.1f} % accepted) in {elapsed:.1f} s -> {out_path}"
    )


@app.command("run")
def run_cmd(
    scenarios_path: Annotated[Path, typer.Option("--scenarios", "-s", help="scenarios file from find-scenarios")] = Path(
        "results/scenarios.h5"
    ),
    config_path: Annotated[
        Optional[Path], typer.Option("--config", "-c", help="YAML config to use instead of the one stored with the scenarios")
    ] = None,
    with_constraints: Annotated[
        Optional[bool],
        typer.Option(
            "--with-constraints/--without-constraints",
            help="run only the arm with (or without) the safety constraints [default: both arms]",
            show_default=False,
        ),
    ] = None,
    out_path: Annotated[Path, typer.Option("--out", "-o", help="run file to write")] = Path("results/run.h5"),
    workers: WorkersOpt = None,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    resume: Annotated[bool, typer.Option("--resume", help="continue an interrupted run from its checkpoints")] = False,
    overwrite: OverwriteOpt = False,
) -> None:
    """Simulate every scenario with and/or without the safety constraints and store every trace.

    With one arm flag, that arm is added to the output file next to the other arm if the file already
    holds it for the same scenarios and config. Every finished scenario is checkpointed in OUT.parts/,
    so an interrupted run continues with --resume.
    """
    from .scenarios import check_scenarios
    from .store import RunWriter, read_scenarios
    from .study import run_arms

    arms = ("without", "with") if with_constraints is None else (("with",) if with_constraints else ("without",))
    with _user_errors():
        sset, stored_config, digest = read_scenarios(scenarios_path)
        if not sset.complete:
            raise UsageError(f"{scenarios_path}: an interrupted scenario search ({sset.accepted} found so far); "
                             "finish it with 'safeqp find-scenarios CONFIG --resume'")
        config = load_config(config_path) if config_path else stored_config
        robot = _load_robot(config, str(config_path) if config_path else f"{scenarios_path}:/config",
                            stored=config_path is None)
        check_scenarios(sset.scenarios, robot, source=str(scenarios_path))
        _check_folder(out_path.parent)
        writer = RunWriter(out_path, sset, digest, config, arms)
        jobs = _executor(executor, workers, scheduler)
        writer.open(resume=resume, overwrite=overwrite)
        started = time.perf_counter()
        reached = {arm: 0 for arm in arms}
        with _progress() as progress, interruptible() as check_interrupt:
            task = progress.add_task("scenarios", total=sset.accepted * len(arms), info="")

            def on_done(arm: str, index: int, outcome) -> None:
                check_interrupt()
                if outcome is not None and outcome.goal_reached:
                    reached[arm] += 1
                info = "  ".join(f"{a}: goal {n}" for a, n in reached.items())
                progress.update(task, advance=1, info=info + ("" if outcome is not None else "  (resumed)"))

            try:
                run_arms(config, sset, arms, writer, workers=jobs, resume=resume, on_done=on_done)
                check_interrupt()  # one that came while the workers were being ended
            except KeyboardInterrupt:
                progress.stop()
                writer.sync()  # the signal may have come between a checkpoint and its index
                console.print(
                    f"[yellow]interrupted:[/] {out_path} holds the finished scenarios (marked incomplete); "
                    "continue with --resume",
                    soft_wrap=True,
                )
                raise typer.Exit(130) from None
            complete = writer.finish()
    note = "" if complete else " (incomplete: an arm kept from the earlier file is partial)"
    out.print(f"{sset.accepted} scenarios x {len(arms)} arm(s) in {time.perf_counter() - started:.1f} s -> {out_path}{note}")


def _table(title: str, headers: list[str], rows: list[list[str]], label_header: str = "") -> Table:
    """A rich table whose label column (header ``label_header``) is left-aligned and the others right-aligned."""
    table = Table(title=escape(title), title_justify="left")
    for h in headers:
        table.add_column(escape(h), justify="left" if h == label_header else "right", overflow="fold")
    for row in rows:
        table.add_row(*map(escape, row))  # units such as [s] are text, not rich markup
    return table


def _print_wide_table(title: str, headers: list[str], rows: list[list[str]], label_header: str = "") -> None:
    """One row per item if that fits the terminal unwrapped, else transposed (one column per item)."""
    table = _table(title, headers, rows, label_header)
    if Measurement.get(out, out.options.update_width(1_000_000), table).maximum > out.width:
        transposed = [[h, *(row[i] for row in rows)] for i, h in enumerate(headers) if i]
        table = _table(title, [headers[0], *(row[0] for row in rows)], transposed, headers[0])
    out.print(table)


def _print_tables(tables: dict) -> None:
    from .analysis.tables import table_cells

    titles = {"table1": "Table I: impact energy E_imp - E_lim", "table2": "Table II: contact force F - F_safe",
              "summary": "Summary"}
    for section, title in titles.items():
        out.print(_table(title, *table_cells(tables, section)))


@app.command("analyze")
def analyze_cmd(
    run_path: Annotated[Path, typer.Argument(metavar="RUN.h5", help="run file from 'safeqp run'")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="folder for tables and figures")] = Path("results/analysis"),
    overwrite: OverwriteOpt = False,
) -> None:
    """Tables I and II and Figures 5-14 of the paper from the stored traces (nothing is re-simulated).

    Writes tables.md, tables.json and fig05a.png ... fig14.png to the output folder and prints the tables,
    then the scenarios with the largest energy and force excesses per arm, each with the 'safeqp show'
    command that opens it.
    """
    from .analysis import build_tables, make_figures, tables_markdown
    from .analysis.tables import ARM_TITLES, DEGENERATE_REASON
    from .analysis.worst import worst_lines, worst_markdown, worst_scenarios
    from .store import provenance, read_run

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
            console.print(f"[yellow]note:[/] {run_path} is an interrupted run; analysing the "
                          f"{len(next(iter(arms.values())))} scenarios finished in arm(s) {', '.join(arms)}",
                          soft_wrap=True)
        tables = build_tables(arms, run.config)
        tables["worst_scenarios"] = worst_scenarios(arms, run.config, run.common_indices(), str(run_path))
        # What the numbers come from and what computed them, as the HDF5 files record it.
        tables["source"] = {"run_file": str(Path(run_path).resolve()), "run_complete": run.complete,
                            "scenarios_sha256": run.scenarios_sha256, "run": run.provenance, "analysis": provenance()}
        (out_dir / "tables.json").write_text(json.dumps(tables, indent=2, allow_nan=False) + "\n")
        (out_dir / "tables.md").write_text(tables_markdown(tables) + worst_markdown(tables["worst_scenarios"]))
        figures = make_figures(arms, run.config, out_dir)
    _print_tables(tables)
    if tables["excluded_degenerate"]:
        out.print(DEGENERATE_REASON)
        for e in tables["excluded_degenerate"]:
            out.print(f"  excluded: scenario {e['scenario']} ({e['arm']}), {e['degenerate_samples']} degenerate samples")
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
#: Values of --arm (compare, show): one arm, or every arm a file holds.
ARM_CHOICES = ("with", "without", "both")


def _check_choice(option: str, value: str, choices: tuple[str, ...]) -> None:
    """Refuse an option value that is not one of ``choices``."""
    if value not in choices:
        listed = ", ".join(repr(c) for c in choices[:-1]) + f" or {choices[-1]!r}"
        raise UsageError(f"{option} must be {listed}, not {value!r}")


def _compare_rows(run_paths: list[Path], runs: list, arm: str) -> list[tuple[str, str, dict, Config]]:
    """(file, arm, {scenario index: trace}, config) per row; the files must hold the same scenarios and the arm."""
    if len({r.scenarios_sha256 for r in runs}) > 1:
        detail = ", ".join(f"{p} ({r.scenarios_sha256[:12] or 'none'})" for p, r in zip(run_paths, runs))
        raise UsageError(f"run files of different scenario sets (scenarios_sha256 differ): {detail}; "
                         "compare runs of the same scenarios file")
    rows = []
    for path, run in zip(run_paths, runs):
        rows += [(str(path), a, dict(zip(run.indices[a], run.arms[a])), run.config)
                 for a in _arms_asked(path, run, arm)]
    return rows


def _arms_asked(path: Path, run, arm: str) -> list[str]:
    """The arms of ``run`` that ``--arm`` asks for: ``arm``, or with "both" every arm the file holds."""
    from .store import ARMS

    held = [a for a in ARMS if run.arms.get(a)]
    if not held:
        raise UsageError(f"{path}: holds no arm; run 'safeqp run' first")
    if arm != "both" and arm not in held:
        raise UsageError(f"{path}: has no arm {arm!r} (it holds: {', '.join(held)}); "
                         "pass --arm with one it holds, or --arm both")
    return held if arm == "both" else [arm]


@app.command("compare")
def compare_cmd(
    run_paths: Annotated[list[Path], typer.Argument(metavar="RUN.h5", help="run files of the same scenarios")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="folder for the comparison")] = Path("results/compare"),
    arm: Annotated[str, typer.Option("--arm", help="arm of each file: 'with', 'without' or 'both' (every arm it holds)")]
    = "with",
    seed: Annotated[int, typer.Option(min=0, help="seed of the bootstrap over scenarios")] = 0,
    resamples: Annotated[int, typer.Option(min=1, help="bootstrap resamples")] = 1000,
    label: Annotated[
        Optional[list[str]],
        typer.Option("--label", help="name of a row, once per row in order [default: the config keys that differ]"),
    ] = None,
    overwrite: OverwriteOpt = False,
) -> None:
    """Compare runs of the same scenarios: one row per (run file, arm), with 95 % bootstrap intervals.

    Each row is labelled by the config keys whose values differ between the rows, or by --label. Columns: shares of samples
    over the energy and force limits, worst and mean excesses, contact, goals reached and time to the goal,
    QP fallbacks, slack use and step cost (docs/api.md, "Comparing runs"). Writes compare.md, compare.json
    and compare.png to the output folder and prints the table.
    """
    from .analysis.compare import build_comparison, comparison_cells, comparison_figure, comparison_markdown, row_labels
    from .store import provenance, read_run

    with _user_errors():
        _check_choice("--arm", arm, ARM_CHOICES)
        resolved = [p.resolve() for p in run_paths]
        for i, p in enumerate(resolved):
            if p in resolved[:i]:
                raise UsageError(f"{run_paths[i]}: given twice")
        runs = [read_run(p) for p in run_paths]
        rows = _compare_rows(run_paths, runs, arm)
        common = sorted(set.intersection(*(set(r[2]) for r in rows)))
        if not common:
            raise UsageError(f"{', '.join(map(str, run_paths))}: no scenario is finished in every run compared; "
                             "continue the interrupted ones with 'safeqp run --resume'")
        for name in COMPARE_OUTPUTS:
            _check_output(out_dir / name, overwrite, "comparison")
        if any(len(r[2]) > len(common) for r in rows):
            console.print(f"[yellow]note:[/] comparing the {len(common)} scenarios finished in every run", soft_wrap=True)
        labels, differing = row_labels([r[3] for r in rows], [r[1] for r in rows], [r[0] for r in rows])
        if label:
            if len(label) != len(rows):
                raise UsageError(f"--label given {len(label)} times for {len(rows)} rows (one per run file and arm)")
            labels = list(label)
        inputs = [(label, [r[2][i] for i in common], r[3]) for label, r in zip(labels, rows)]
        comparison = build_comparison(inputs, seed=seed, resamples=resamples, scenario_ids=common)
        for row, r in zip(comparison["rows"], rows):
            row.update(file=str(Path(r[0]).resolve()), arm=r[1])
        comparison["source"] = {
            "scenarios_sha256": runs[0].scenarios_sha256, "differing_keys": differing,
            "runs": [{"run_file": str(p), "run_complete": r.complete, "run": r.provenance} for p, r in zip(resolved, runs)],
            "analysis": provenance(),
        }  # fmt: skip
        (out_dir / "compare.json").write_text(json.dumps(comparison, indent=2, allow_nan=False) + "\n")
        (out_dir / "compare.md").write_text(comparison_markdown(comparison))
        comparison_figure(inputs, out_dir / "compare.png")
    title = f"Comparison over {len(common)} scenarios [95 % bootstrap interval]"
    _print_wide_table(title, *comparison_cells(comparison), label_header="run")
    out.print(f"comparison: {', '.join(str(out_dir / name) for name in COMPARE_OUTPUTS)}")


REPRODUCTION_OUTPUTS = ("reproduction.md", "reproduction.json", "reproduction.png")


@app.command("reproduction")
def reproduction_cmd(
    run_paths: Annotated[list[Path], typer.Argument(metavar="RUN.h5", help="run files with both arms, one per column")],
    label: Annotated[Optional[list[str]], typer.Option("--label", help="name of a column, once per run file in order "
                                                                       "[default: the file names]")] = None,
    scenario50: Annotated[Optional[Path], typer.Option(
        "--scenario50", metavar="RUN.h5", help="a run of hand-built degenerate-contact scenarios, reported per scenario "
        "(configs/reproduction/scenario50.yaml)")] = None,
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
    from .analysis.reproduction import degenerate_rows, reproduction_column, reproduction_figure, reproduction_markdown
    from .store import provenance, read_run

    with _user_errors():
        labels = list(label) if label else [p.stem for p in run_paths]
        if len(labels) != len(run_paths):
            raise UsageError(f"--label given {len(labels)} times for {len(run_paths)} run files")
        columns, sources = [], []
        for path, name in zip(run_paths, labels):
            run = read_run(path)
            if set(run.finished_in_every_arm()) != {"without", "with"}:
                raise UsageError(f"{path}: needs both arms finished (it holds: {', '.join(run.arms) or 'none'}); "
                                 "run 'safeqp run' without --with-constraints / --without-constraints, or --resume it")
            columns.append(reproduction_column(name, run.finished_in_every_arm(), run.config, run.common_indices(),
                                               seed, resamples))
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
        (out_dir / "reproduction.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
        (out_dir / "reproduction.md").write_text(reproduction_markdown(report))
        reproduction_figure(report, out_dir / "reproduction.png")
    out.print(reproduction_markdown(report), highlight=False, markup=False, soft_wrap=True)
    out.print(f"report: {', '.join(str(out_dir / name) for name in REPRODUCTION_OUTPUTS)}")
#: Values of show --video: show.VIDEO_FORMATS and "none" (spelt out: matplotlib loads only when a command draws).
SHOW_VIDEOS = ("gif", "mp4", "none")


def _index_ranges(indices: list[int]) -> str:
    """Sorted indices as runs: [0, 1, 2, 5] -> "0-2, 5"."""
    runs: list[list[int]] = []
    for i in sorted(indices):
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs) or "none"


def _show_traces(run_path: Path, run, scenario: int, arm: str) -> dict:
    """{arm: trace} of ``scenario`` in the arms asked (``both``: those it is finished in).

    A scenario index out of range, an arm the file lacks or a scenario not finished in the arm asked is a
    usage error that names what the file holds.
    """
    asked = _arms_asked(run_path, run, arm)
    count = len(run.scenarios.scenarios)
    if not 0 <= scenario < count:
        raise UsageError(f"{run_path}: has no scenario {scenario}; its scenarios are 0-{count - 1} (groups s000 ...)")
    traces = {a: run.arms[a][run.indices[a].index(scenario)] for a in asked if scenario in run.indices[a]}
    missing = [a for a in asked if a not in traces]
    if missing and (arm != "both" or not traces):
        finished = "; ".join(f"arm {a!r}: {_index_ranges(run.indices[a])}" for a in asked)
        raise UsageError(f"{run_path}: scenario {scenario} is not finished in arm {', '.join(missing)} (an interrupted "
                         f"run); finished: {finished}")
    if missing:
        console.print(f"[yellow]note:[/] scenario {scenario} is not finished in arm {missing[0]!r}; showing "
                      f"{', '.join(traces)}", soft_wrap=True)
    return traces


@app.command("show")
def show_cmd(
    run_path: Annotated[Path, typer.Argument(metavar="RUN.h5", help="run file from 'safeqp run'")],
    scenario: Annotated[int, typer.Option("--scenario", "-n", help="scenario index, 0-based as the run file's groups "
                                          "s000, s001, ...", show_default=False)],
    arm: Annotated[str, typer.Option("--arm", help="'with', 'without' or 'both' (the arms the file holds, overlaid "
                                     "in the dashboard and side by side in the animation)")] = "both",
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="folder for scenario-NNN-dashboard.png and "
                                          "scenario-NNN.gif / .mp4")] = Path("results/show"),
    speed: Annotated[float, typer.Option("--speed", help="playback speed: simulated seconds per second of video "
                                         "(1.0 = real time); at least fps * dt, so that no two frames show one "
                                         "sample")] = 1.0,
    fps: Annotated[int, typer.Option("--fps", help="video frames per second [1/s]; frame f shows the sample nearest "
                                     "to t = f * speed / fps [s]")] = 20,
    video: Annotated[str, typer.Option("--video", help="animation format: 'gif' (matplotlib and Pillow), 'mp4' (needs "
                                       "ffmpeg) or 'none' (the dashboard only)")] = "gif",
    config_path: Annotated[
        Optional[Path], typer.Option("--config", "-c", help="the study's YAML, whose robot (robot.urdf) draws the "
                                     "animation when the run file was made in another checkout or on another machine; "
                                     "the limits drawn stay the run's [default: the run's config]")
    ] = None,
    overwrite: OverwriteOpt = False,
) -> None:
    """Watch one scenario of a run: a dashboard PNG of its stored quantities over time and an animation of the robot.

    The dashboard shows, from the stored traces only, the approaching point's distance to each obstacle
    [m], E_imp against E_lim(d) [J], the contact force per link against F_safe [N], the links approached
    and in contact, the joints whose torque saturated and the goal error [m], every sample over a limit
    marked. The animation draws the robot's wire (forward kinematics of the stored q), the obstacles,
    the approaching point coloured by E_imp / E_lim and each contact force as an arrow.
    """
    from .show import PlaybackError, check_playback, check_robot, mp4_available, write_animation, write_dashboard
    from .store import read_run

    with _user_errors():
        _check_choice("--arm", arm, ARM_CHOICES)
        _check_choice("--video", video, SHOW_VIDEOS)
        if video == "mp4" and not mp4_available():
            raise UsageError("--video mp4 needs ffmpeg, which matplotlib does not find (on PATH or at rcParams "
                             "animation.ffmpeg_path): install ffmpeg (e.g. apt-get install ffmpeg) or use --video gif")
        run = read_run(run_path)
        traces = _show_traces(run_path, run, scenario, arm)
        name = f"scenario-{scenario:03d}"
        outputs = [out_dir / f"{name}-dashboard.png"] + ([out_dir / f"{name}.{video}"] if video != "none" else [])
        robot = None
        if video != "none":
            try:
                check_playback(fps, speed, run.config.simulation.dt)
            except PlaybackError as exc:
                raise UsageError(f"--fps {fps} --speed {speed:g}: {exc}") from None
            source = str(config_path) if config_path else f"{run_path}:/config"
            robot = _load_robot(load_config(config_path) if config_path else run.config, source,
                                stored=config_path is None)
            try:
                check_robot(robot, traces)
            except ValueError as exc:
                raise UsageError(f"{source}: {exc}") from None
        for path in outputs:
            _check_output(path, overwrite)
        write_dashboard(traces, run.config, outputs[0], f"{run_path.name}, scenario {scenario}")
        out.print(f"dashboard: {outputs[0]}")
        if robot is not None:
            started = time.perf_counter()
            with _progress() as progress:
                task = progress.add_task("frames", total=None, info="")
                frames = write_animation(traces, run.scenarios.scenarios[scenario], run.config, robot, outputs[1],
                                         fps=fps, speed=speed, video=video,
                                         on_frame=lambda done, total: progress.update(task, completed=done, total=total))
            out.print(f"animation: {outputs[1]} ({frames} frames at {fps} fps, speed {speed:g}, "
                      f"{outputs[1].stat().st_size / 1e6:.2f} MB, {time.perf_counter() - started:.1f} s)")


@app.command("bench")
def bench_cmd(
    config_path: Annotated[
        Optional[Path], typer.Option("--config", "-c", help="YAML config [default: the paper's setup]")
    ] = None,
    repeats: Annotated[int, typer.Option(min=1, help="repeats of each step benchmark")] = 5,
    study: Annotated[bool, typer.Option("--study/--no-study", help="also time the whole paper study (about a minute)")] = True,
    as_json: Annotated[bool, typer.Option("--json", help="print the results as JSON instead of a table")] = False,
    profile: Annotated[bool, typer.Option("--profile", help="also print where a constrained step's time goes")] = False,
) -> None:
    """Measure the cost of a time step, the 1 -> 2 worker scaling and the whole paper study.

    Medians over repeats on a fixed, seeded set of scenarios, with the interquartile range, against the
    project's targets; a missed target says by how much. Timings depend on the machine and its load.
    """
    from .bench import profile_step, run_benchmarks

    with _user_errors():
        config = load_config(config_path) if config_path else Config()
        rows, stages = run_benchmarks(config, repeats=repeats, study=study,
                                      on_stage=lambda name: console.print(f"[dim]measuring {name} ...[/]"))
    if as_json:
        out.print_json(json.dumps({"rows": [r.as_dict() for r in rows], "study_stages_s": stages}))
    else:
        table = Table(title="safeqp bench (median, interquartile range)", title_justify="left")
        for column in ("what", "median", "IQR", "target", "verdict"):
            table.add_column(column, justify="left" if column in ("what", "verdict") else "right")
        for r in rows:
            target = "" if r.target is None else (f">= {r.target:g} {r.unit}" if r.higher_is_better else f"<= {r.target:g} {r.unit}")
            table.add_row(r.name, f"{r.median:.3g} {r.unit}", f"{r.q25:.3g} - {r.q75:.3g}", target, r.verdict)
        out.print(table)
        if stages:
            out.print("study stages: " + ", ".join(f"{k} {v:.1f} s" for k, v in stages.items()))
    if profile:
        out.print(profile_step(config))


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
