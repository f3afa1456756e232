"""Tests of analysis/feasibility_figure.py: the figure of `safeqp feasibility --figure`."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from safeqp_cli.analysis.feasibility_figure import feasibility_figure, figure_series
from safeqp_cli.config import config_from_text, load_config
from safeqp_cli.feasibility import StepFeasibility
from safeqp_cli.obstacles import part_table

from test_analysis_tables import CONFIG, NAN, make_trace, set_contact, set_energy

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SAFEST = CONFIGS / "safest.yaml"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _known() -> tuple:
    """A trace of 8 samples: an approaching point at samples 1-6, link 1 in contact at 3-4, link 0 at 4 and,
    through a degenerate contact Jacobian, at 5; the rows of steps 3 and 4 softened; steps 2, 3 and 5 examined."""
    trace = make_trace(samples=8)
    set_energy(trace, 0, [NAN, 1.0, 2.0, 3.3, 6.0, 2.7, 1.5, NAN], limit=3.0)
    set_contact(trace, 1, {3: 75.0, 4: 300.0})
    set_contact(trace, 0, {4: 30.0})
    set_contact(trace, 0, {5: 600.0}, degenerate=True)
    a = trace.arrays
    a["qp_slack"][:] = 0.0
    a["qp_slack"][[3, 4]] = [12.0, 40.0]
    a["dq"][:, 0] = np.arange(8.0)
    a["approach_mass"][:, 0] = np.linspace(1.0, 8.0, 8)
    results = [
        StepFeasibility(2, 0.0, {"impact_energy": -50.0, "contact_force": None},
                        {"impact_energy": None, "contact_force": -50.0}, -50.0),
        StepFeasibility(3, 12.0, {"impact_energy": 4.0, "contact_force": -1.0},
                        {"impact_energy": -1.0, "contact_force": 4.0}, 9.0),
        StepFeasibility(5, 0.0, {"impact_energy": -3.0, "contact_force": float("inf")},
                        {"impact_energy": float("inf"), "contact_force": -3.0}, float("inf")),
    ]
    return trace, results


def test_series_span_the_samples_of_the_examined_steps_and_place_each_value_at_its_own():
    trace, results = _known()
    s = figure_series(trace, results, CONFIG)
    assert s.samples.tolist() == [2, 3, 4, 5, 6]  # step 5 ends at sample 6
    np.testing.assert_array_equal(s.energy_ratio[:, 0], np.array([2.0, 3.3, 6.0, 2.7, 1.5]) / 3.0)
    f_safe = CONFIG.limits.force_safe
    # Sample 4: the larger of links 0 and 1; sample 5's degenerate contact is drawn apart.
    np.testing.assert_array_equal(s.force_ratio[:, 0], [NAN, 75.0 / f_safe, 300.0 / f_safe, NAN, NAN])
    np.testing.assert_array_equal(s.degenerate_ratio[:, 0], [NAN, NAN, NAN, 600.0 / f_safe, NAN])
    assert s.steps.tolist() == [2, 3, 5]
    np.testing.assert_array_equal(s.alone["impact_energy"], [-50.0, 4.0, -3.0])
    np.testing.assert_array_equal(s.alone["contact_force"], [NAN, -1.0, np.inf])  # None: no rows
    np.testing.assert_array_equal(s.together, [-50.0, 9.0, np.inf])
    assert s.softened.tolist() == [False, True, True, False, False]
    np.testing.assert_array_equal(s.dq[:, 0], [2.0, 3.0, 4.0, 5.0, 6.0])
    np.testing.assert_array_equal(s.mass[:, 0], [3.0, 4.0, 5.0, 6.0, 7.0])
    assert s.speed_limit is None  # the paper's constraints have no joint-velocity rows


def test_the_window_stops_at_the_last_sample_and_the_speed_limit_is_the_runs():
    trace, results = _known()
    last = StepFeasibility(7, 0.0, {"impact_energy": -1.0}, {}, -1.0)
    safest = config_from_text(SAFEST.read_text(), source=str(SAFEST), base=SAFEST.parent)
    s = figure_series(trace, [last], safest)
    assert s.samples.tolist() == [7]  # no sample 8 to draw
    assert s.speed_limit == 6.0


def test_figure_is_written_with_infinite_and_missing_values(tmp_path):
    trace, results = _known()
    bare = make_trace(samples=4)  # no approaching point, no contact, no slack recorded
    only = [StepFeasibility(1, 0.0, {"impact_energy": None}, {}, None)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. matplotlib's on a legend without entries
        path = feasibility_figure(trace, results, CONFIG, tmp_path / "steps.png", "known steps")
        empty = feasibility_figure(bare, only, CONFIG, tmp_path / "bare.png", "bare")
    assert path.read_bytes().startswith(PNG_MAGIC) and empty.read_bytes().startswith(PNG_MAGIC)


def test_each_obstacle_has_its_own_series_and_its_part_s_force_limit(tmp_path):
    # The standing human: obstacle j is part j, with its region's F_safe.
    (tmp_path / "run.yaml").write_text(f"human: {{model: {CONFIGS / 'humans' / 'standing.yaml'}}}\n")
    config = load_config(tmp_path / "run.yaml")
    f_safe = part_table(config).force_safe
    trace = make_trace(samples=5, n_obstacles=2)
    a = trace.arrays
    a["approach_energy"][2:4, 1], a["approach_energy_limit"][2:4, 1] = [1.0, 2.0], 4.0  # obstacle 0: none
    a["contact_force"][3, 1, 0], a["contact_degenerate"][3, 1, 0] = 90.0, 0
    a["approach_mass"][:, 1] = [2.0, 3.0, np.inf, 5.0, 6.0]  # J_ap M^-1 J_ap^T = 0 at sample 2
    results = [StepFeasibility(k, 0.0, {"impact_energy": -1.0}, {}, -1.0) for k in (1, 3)]
    s = figure_series(trace, results, config)
    assert s.energy_ratio.shape == s.force_ratio.shape == (4, 2)
    assert np.isnan(s.energy_ratio[:, 0]).all() and np.isnan(s.force_ratio[:, 0]).all()
    np.testing.assert_array_equal(s.energy_ratio[:, 1], [NAN, 0.25, 0.5, NAN])
    np.testing.assert_array_equal(s.force_ratio[:, 1], [NAN, NAN, 90.0 / f_safe[1], NAN])
    assert f_safe[1] != CONFIG.limits.force_safe  # the face's 65 N, not the run's F_safe
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        path = feasibility_figure(trace, results, config, tmp_path / "two.svg", "two obstacles")
    assert path.read_text().lstrip().startswith("<?xml")


def test_no_step_is_refused():
    trace, _ = _known()
    with pytest.raises(ValueError, match="no step was examined"):
        figure_series(trace, [], CONFIG)
