"""The bench command."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.table import Table

from ..config import Config, load_config

from .common import app, console, out, _user_errors


@app.command("bench")
def bench_cmd(
    config_path: Annotated[
        Optional[Path], typer.Option("--config", "-c", help="YAML config [default: the paper's setup]")
    ] = None,
    repeats: Annotated[int, typer.Option(min=1, help="repeats of each step benchmark")] = 5,
    study: Annotated[bool, typer.Option("--study/--no-study", help="also time the whole paper study (about "
                                        "a minute)")] = True,
    as_json: Annotated[bool, typer.Option("--json", help="print the results as JSON instead of a table")] = False,
    as_markdown: Annotated[bool, typer.Option("--markdown", help="print the table as Markdown (for docs)")] = False,
    profile: Annotated[bool, typer.Option("--profile", help="also print where a constrained step's time goes")] = False,
) -> None:
    """Measure the cost of a time step, the 1 -> 2 worker scaling and the whole paper study.

    Medians over repeats on a fixed, seeded set of scenarios, with the interquartile range, against the
    project's targets; a missed target says by how much. Timings depend on the machine and its load.
    """
    from ..bench import profile_step, run_benchmarks

    with _user_errors():
        config = load_config(config_path) if config_path else Config()
        rows, stages = run_benchmarks(config, repeats=repeats, study=study,
                                      on_stage=lambda name: console.print(f"[dim]measuring {name} ...[/]"))
    columns = ("what", "median", "IQR", "target", "verdict")
    cells = [[r.name, f"{r.median:.3g} {r.unit}", f"{r.q25:.3g} - {r.q75:.3g}",
              "" if r.target is None else f"{'>=' if r.higher_is_better else '<='} {r.target:g} {r.unit}", r.verdict]
             for r in rows]
    if as_json:
        out.print_json(json.dumps({"rows": [r.as_dict() for r in rows], "study_stages_s": stages}))
    elif as_markdown:
        from ..analysis.tables import markdown_table

        out.print("\n".join(markdown_table(columns, cells)), markup=False, highlight=False, soft_wrap=True)
    else:
        table = Table(title="safeqp bench (median, interquartile range)", title_justify="left")
        for column in columns:
            table.add_column(column, justify="left" if column in ("what", "verdict") else "right")
        for row in cells:
            table.add_row(*row)
        out.print(table)
        if stages:
            out.print("study stages: " + ", ".join(f"{k} {v:.1f} s" for k, v in stages.items()))
    if profile:
        out.print(profile_step(config))
