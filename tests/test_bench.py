"""bench.py: the benchmark runs end to end and judges its targets (no timing is asserted)."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from safeqp_cli.bench import BenchRow, _row, run_benchmarks
from safeqp_cli.cli import app
from safeqp_cli.config import Config, with_overrides


def test_verdicts():
    """A target is met or missed by the ratio of median to target (inverted for throughput)."""
    assert BenchRow("a", "us", 20.0, 19.0, 21.0, 3, 30.0).verdict == "met"
    assert BenchRow("a", "us", 45.0, 40.0, 50.0, 3, 30.0).verdict == "missed by 1.50x"
    assert BenchRow("b", "x", 1.5, 1.4, 1.6, 3, 1.8, higher_is_better=True).verdict == "missed by 1.20x"
    assert BenchRow("c", "s", 1.0, 1.0, 1.0, 1, None).met is None


def test_row_statistics():
    row = _row("r", "us", [1.0, 2.0, 3.0, 4.0, 100.0], 10.0)
    assert (row.median, row.q25, row.q75, row.repeats) == (3.0, 2.0, 4.0, 5)


def test_run_benchmarks_on_a_short_config():
    """Every row is measured (positive, finite) on a 0.2 s config, without the whole-study row."""
    config = with_overrides(Config(), "simulation", duration=0.2)
    rows, stages = run_benchmarks(config, repeats=1, study=False, scaling_tasks=2)
    assert [r.unit for r in rows] == ["us"] * 8 + ["x", "s"]
    assert all(r.median > 0 for r in rows) and stages == {}
    assert [r.target is None for r in rows] == [False] * 9 + [True]  # the pool start-up is information


@pytest.mark.parametrize("form", ["table", "--json", "--markdown"])
def test_bench_command(tmp_path, form):
    cfg = tmp_path / "short.yaml"
    cfg.write_text("simulation:\n  duration: 0.1\n")
    args = ["bench", "--config", str(cfg), "--repeats", "1", "--no-study"] + ([form] if form != "table" else [])
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    if form == "--json":
        doc = json.loads(result.stdout)
        assert len(doc["rows"]) == 10 and {"median", "q25", "q75", "target", "verdict"} <= set(doc["rows"][0])
    elif form == "--markdown":
        lines = result.stdout.strip().splitlines()
        assert lines[0] == "| what | median | IQR | target | verdict |" and len(lines) == 2 + 10
        assert lines[2].startswith("| step, free motion")
    else:
        assert "step, free motion" in result.output and "workers 1 -> 2" in result.output


def test_bench_scenarios_fit_another_robot():
    """The Panda preset (7 joints, 5 links): the bench draws its start and goal from the preset's own search
    (try 0) and puts the obstacles on its links; the paper's arm keeps the reference scenario."""
    from pathlib import Path

    from safeqp_cli import load_config
    from safeqp_cli.bench import BENCH_Q0, bench_scenarios

    configs = Path(__file__).resolve().parent.parent / "configs"
    free, placed = bench_scenarios(load_config(configs / "panda.yaml"))
    assert len(free.q0) == 7 and len(placed) == 4 and all(p.q0.tobytes() == free.q0.tobytes() for p in placed)
    paper_free, _ = bench_scenarios(load_config(configs / "paper.yaml"))
    assert paper_free.q0.tolist() == list(BENCH_Q0)
