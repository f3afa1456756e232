"""Tests of analysis/compare_figure.py: compare.png from the runs' summaries."""

from __future__ import annotations

import warnings

import numpy as np
from matplotlib.colors import to_rgba

from safeqp_cli.analysis.compare import NEAR_AXIS_JACOBIAN, summarize
from safeqp_cli.analysis.compare_figure import comparison_figure, comparison_plot, run_colors
from safeqp_cli.config import config_from_text
from safeqp_cli.obstacles import design_note

from test_analysis_compare import known_runs, start_contact_runs
from test_analysis_tables import CONFIG, DT, make_trace


def test_every_run_has_a_colour_of_its_own():
    for count in range(1, 26):
        colors = [to_rgba(c) for c in run_colors(count)]
        assert len(set(colors)) == count
    assert run_colors(10) == [f"C{i}" for i in range(10)]
    assert [to_rgba(c) for c in run_colors(20)[:10]] == [to_rgba(f"C{i}") for i in range(10)]  # tab10's hues first


def near_axis_runs():
    runs = known_runs()
    for trace in runs:
        trace.arrays["approach_jacobian_norm"][:, 0] = 0.1 * NEAR_AXIS_JACOBIAN
    return runs


#: How far [px] a legend may reach past the figure's edge: antialiasing of its frame.
EDGE_PX = 1.0


def test_figure_of_many_runs_keeps_every_legend_inside(tmp_path):
    # 17 runs with breaches near an axis: a legend per panel with an entry per run overflowed the figure.
    runs = [(f"run {i}", near_axis_runs(), CONFIG) for i in range(17)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. "constrained_layout not applied"
        fig = comparison_plot(summarize(runs))
        fig.savefig(tmp_path / "many.png")
    renderer, box = fig.canvas.get_renderer(), fig.bbox
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend())]
    assert len(fig.legends) == 1 and len(fig.legends[0].get_texts()) == 17  # each run named once
    for legend in legends:
        extent = legend.get_window_extent(renderer)
        assert box.x0 - EDGE_PX <= extent.x0 and extent.x1 <= box.x1 + EDGE_PX
        assert box.y0 - EDGE_PX <= extent.y0 and extent.y1 <= box.y1 + EDGE_PX


def test_figure_is_a_png_also_without_samples(tmp_path):
    runs = [("known", known_runs(), CONFIG), ("empty", [make_trace(), make_trace()], CONFIG)]
    for name, chosen in (("both.png", runs), ("empty.png", runs[1:])):
        path = comparison_figure(summarize(chosen), tmp_path / name)
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_body_region_notes_head_the_legend_of_runs():
    regions = config_from_text("limits: {body_region: chest}")
    fig = comparison_plot(summarize([("paper limits", known_runs(), CONFIG), ("chest", known_runs(), regions)]))
    assert fig.legends[0].get_title().get_text() == design_note(regions)
    assert fig.legends[0].get_title().get_text() != "" and design_note(CONFIG) is None


def test_breaches_in_a_start_in_contact_are_drawn_as_hollow_squares():
    """start_contact_runs: 3 of its 8 breaches are in the contact scenario 0 starts in."""
    fig = comparison_plot(summarize([("start", start_contact_runs(), CONFIG)]))
    slack_ax = fig.axes[2]
    hollow = [c for c in slack_ax.collections if len(c.get_offsets()) and not c.get_facecolors().size]
    assert sum(len(c.get_offsets()) for c in hollow) == 3
    assert "in the contact the scenario starts in" in [t.get_text() for t in slack_ax.get_legend().get_texts()]


def test_the_last_panel_draws_each_runs_share_of_scenarios_at_the_goal_over_time():
    runs = [("known", known_runs(), CONFIG), ("start", start_contact_runs(), CONFIG)]
    summaries = summarize(runs)
    goal_ax = comparison_plot(summaries).axes[3]
    lines = [line for line in goal_ax.get_lines() if len(line.get_xdata())]
    assert len(lines) == 2
    for line, summary in zip(lines, summaries):
        np.testing.assert_array_equal(line.get_ydata(), summary.at_goal)
        np.testing.assert_allclose(line.get_xdata(), DT * np.arange(len(summary.at_goal)), rtol=0, atol=1e-15)
    assert goal_ax.get_ylim() == (0.0, 100.0)
