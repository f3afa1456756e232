"""safeqp's tables beside the paper's, on hand-built traces (nothing simulated)."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli import Config
from safeqp_cli.analysis import contact_table, impact_table
from safeqp_cli.analysis.reproduction import (
    PAPER,
    RATIOS,
    _verdict,
    degenerate_rows,
    reproduction_column,
    reproduction_figure,
    reproduction_markdown,
)

from test_analysis_tables import F_SAFE, NAN, REL_TOL, make_trace, set_contact, set_energy

CONFIG = Config()
RESAMPLES = 200  # enough for an interval that must hold the point estimate; kept small for speed
#: The paper rounds the contact time per scenario to 0.2 s and 0.12 s (Sec. VII-C) [s].
PAPER_ROUNDING = 0.005


def _arm(scale: float) -> list:
    """Four scenarios: energy and force excesses scaled by ``scale``; scenario 3 touches with a degenerate Jacobian."""
    traces = [make_trace() for _ in range(4)]
    set_energy(traces[0], 0, [NAN, 3.0 + 2 * scale, 1.0, 3.0 + 4 * scale, NAN, 2.0])
    set_energy(traces[1], 0, [1.0, 3.0 + scale, NAN, NAN, NAN, NAN])
    set_energy(traces[2], 0, [2.0, 2.5, NAN, NAN, NAN, NAN])
    set_contact(traces[1], 1, {1: F_SAFE + 10 * scale, 2: F_SAFE - 5.0})
    set_contact(traces[2], 0, {3: F_SAFE + 30 * scale, 4: F_SAFE + 20 * scale, 5: 50.0})
    set_contact(traces[3], 0, {0: 1e9}, degenerate=True)
    return traces


def _column(seed: int = 0):
    arms = {"without": _arm(2.0), "with": _arm(1.0)}
    return arms, reproduction_column("hand", arms, CONFIG, [10, 11, 12, 13], seed=seed, resamples=RESAMPLES)


def test_values_are_those_of_tables_one_and_two_with_the_degenerate_scenario_left_out():
    arms, column = _column()
    assert column["excluded_degenerate"] == [13] and column["table2_scenarios"] == 3
    for arm, traces in arms.items():
        t1, t2 = impact_table(traces, CONFIG), contact_table(traces, CONFIG, excluded=[3])
        cells = column["arms"][arm]
        assert cells["energy_pct"]["value"] == pytest.approx(t1["positive_error_pct"], rel=REL_TOL)
        assert cells["energy_mean"]["value"] == pytest.approx(t1["mean_positive_error"], rel=REL_TOL)
        assert cells["energy_std"]["value"] == pytest.approx(t1["std_positive_error"], rel=REL_TOL)
        assert cells["force_pct"]["value"] == pytest.approx(t2["positive_error_pct"], rel=REL_TOL)
        assert cells["force_mean"]["value"] == pytest.approx(t2["mean_positive_error"], rel=REL_TOL)
        assert cells["contact_scenarios"] == t2["scenarios_with_contact"] == 2
        assert cells["contact_scenarios_pct"]["value"] == pytest.approx(100 * 2 / 3, rel=REL_TOL)
        assert cells["contact_seconds"]["value"] == pytest.approx(t2["contact_seconds"], rel=REL_TOL)
        assert cells["contact_seconds_per_scenario"]["value"] == pytest.approx(t2["contact_seconds"] / 2, rel=REL_TOL)
        for key, cell in cells.items():
            if not isinstance(cell, dict):  # counts beside the paper's rows
                continue
            assert cell["paper"] == PAPER[arm][key]
            if cell["ci"] is not None:
                assert cell["ci"][0] <= cell["value"] * (1 + REL_TOL) and cell["value"] <= cell["ci"][1] * (1 + REL_TOL)


def test_ratios_are_with_over_without_and_the_bootstrap_is_seeded():
    arms, column = _column()
    for key in RATIOS:
        cell = column["with_over_without"][key]
        expected = column["arms"]["with"][key]["value"] / column["arms"]["without"][key]["value"]
        assert cell["value"] == pytest.approx(expected, rel=REL_TOL)
        assert cell["paper"] == pytest.approx(PAPER["with"][key] / PAPER["without"][key], rel=REL_TOL)
    # every excess of "with" is half that of "without" and the shares are equal: paired draws give exact ratios
    assert column["with_over_without"]["energy_mean"]["ci"] == pytest.approx([0.5, 0.5], rel=REL_TOL)
    assert column["with_over_without"]["energy_pct"]["ci"] == pytest.approx([1.0, 1.0], rel=REL_TOL)
    assert _column(seed=0)[1] == column and _column(seed=1)[1] != column


def test_verdict_says_where_the_paper_value_lies_against_the_interval():
    assert _verdict(2.0, [1.0, 3.0]) == "agrees" and _verdict(1.0, [1.0, 3.0]) == "agrees"
    assert _verdict(5.0, [1.0, 3.0]) == "lower"  # safeqp's interval lies below the paper's value
    assert _verdict(0.5, [1.0, 3.0]) == "higher"
    assert _verdict(None, [1.0, 3.0]) is None and _verdict(2.0, None) is None


def test_paper_transcription_is_consistent_with_itself():
    for arm in ("without", "with"):
        p = PAPER[arm]
        assert p["contact_seconds"] / p["contact_scenarios"] == pytest.approx(p["contact_seconds_per_scenario"],
                                                                               abs=PAPER_ROUNDING)
    assert PAPER["without"]["contact_scenarios"] <= PAPER["table2_scenarios"] == PAPER["scenarios"] - 1


def test_a_column_needs_both_arms():
    with pytest.raises(ValueError, match="both arms"):
        reproduction_column("x", {"with": _arm(1.0)}, CONFIG, [0, 1, 2, 3])


def test_degenerate_rows_flag_each_scenario_and_name_its_links_and_obstacle():
    arms = {"without": _arm(2.0), "with": _arm(1.0)}
    obstacles = [np.array([[0.0, 0.0, float(i)]]) for i in range(4)]
    rows = degenerate_rows(arms, CONFIG, obstacles)
    assert [(r["scenario"], r["arm"]) for r in rows] == [(i, a) for i in range(4) for a in ("without", "with")]
    by = {(r["scenario"], r["arm"]): r for r in rows}
    assert by[3, "with"]["flagged"] and not by[1, "with"]["flagged"]
    assert by[1, "with"]["links_in_contact"] == [2] and by[0, "with"]["links_in_contact"] == []
    assert by[3, "without"]["max_abs_force"] == 1e9 and by[2, "with"]["obstacle"] == [0.0, 0.0, 2.0]


def test_markdown_and_figure_show_the_papers_values_beside_the_columns(tmp_path):
    arms, column = _column()
    report = {"columns": [column], "scenario50": degenerate_rows(arms, CONFIG, [np.zeros((1, 3))] * 4)}
    text = reproduction_markdown(report)
    assert "| Positive error E_imp - E_lim > 0 | 6.20 % |" in text and "| paper | hand |" in text
    assert "The paper's scenario 50" in text and "| 1 (scenario 13) |" in text  # the flagged scenario, by its id
    path = reproduction_figure(report, tmp_path / "r.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_oscillation_is_an_acceleration_alternating_in_sign_over_three_samples_above_the_threshold():
    from safeqp_cli.analysis.reproduction import OSCILLATION_DDQ, oscillating

    trace = make_trace(samples=8)
    big = 2 * OSCILLATION_DDQ
    trace.arrays["ddq"][:] = 0.0
    trace.arrays["ddq"][:, 1] = [0.0, big, -big, big, -big, 10.0, -10.0, 10.0]  # flips at 1-2, 2-3, 3-4; small after
    assert oscillating(trace).tolist() == [False, True, True, False, False, False, False, False]
    # flips every other step: not the instability
    trace.arrays["ddq"][:, 1] = [big, big, -big, -big, big, big, -big, -big]
    assert not oscillating(trace).any()
