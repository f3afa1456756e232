"""Tables I/II, the degenerate exclusion, QP report and summary on hand-built traces.

Every expected value below is computed by hand from the numbers written into the
traces; nothing is simulated.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from safeqp_cli import Config, Trace
from safeqp_cli.analysis import (
    build_tables,
    contact_samples,
    contact_table,
    degenerate_report,
    degenerate_scenarios,
    impact_samples,
    impact_table,
    qp_report,
    summary,
    tables_markdown,
)
from safeqp_cli.analysis.samples import STEP_NAMES, start_contact_samples

CONFIG = Config()
DT = CONFIG.simulation.dt
F_SAFE = CONFIG.limits.force_safe  # 150 N
REL_TOL = 1e-12  # hand-computed values are exact up to float rounding
NAN = np.nan


def make_trace(samples: int = 6, n_obstacles: int = 1, n_links: int = 2, nv: int = 2) -> Trace:
    """A recorded trace with zero motion and no approaching point or contact anywhere."""
    trace = Trace.allocate(samples, nv, n_obstacles, n_links)
    a = trace.arrays
    a["t"][:] = np.arange(samples) * DT
    a["qp_status"][:] = 0  # every sample simulated and solved
    for name in ("q", "dq", "tau_qp", "tau"):
        a[name][:] = 0.0
    return trace


def set_energy(trace: Trace, obstacle: int, energy: list[float], limit: float = 3.0) -> None:
    e = np.array(energy, dtype=float)
    trace.arrays["approach_energy"][:, obstacle] = e
    trace.arrays["approach_energy_limit"][:, obstacle] = np.where(np.isnan(e), NAN, limit)


def set_contact(trace: Trace, link: int, forces: dict[int, float], degenerate: bool = False) -> None:
    for k, force in forces.items():
        trace.arrays["contact_force"][k, 0, link] = force
        trace.arrays["contact_distance"][k, 0, link] = 0.005
        trace.arrays["contact_degenerate"][k, 0, link] = int(degenerate)


# ---------------------------------------------------------------- Table I


def impact_traces() -> list[Trace]:
    # obstacle 0: excess 2, -2, 7, 1.5 (samples 0 and 4 have no approaching point)
    # obstacle 1: excess 1 at sample 2 only
    a = make_trace(n_obstacles=2)
    set_energy(a, 0, [NAN, 5.0, 1.0, 10.0, NAN, 4.5])
    set_energy(a, 1, [NAN, NAN, 4.0, NAN, NAN, NAN])
    b = make_trace()  # no approaching point at all
    return [a, b]


def test_impact_table_counts_every_sample_obstacle_pair_and_uses_ddof_1():
    table = impact_table(impact_traces(), CONFIG)
    positives = [2.0, 7.0, 1.5, 1.0]
    mean = 11.5 / 4
    # sum of squared deviations from 2.875: 0.765625 + 17.015625 + 1.890625 + 3.515625 = 23.1875
    std = math.sqrt(23.1875 / 3)
    assert table["samples"] == 5
    assert table["positive_error_pct"] == pytest.approx(100 * 4 / 5, rel=REL_TOL)
    assert table["mean_positive_error"] == pytest.approx(mean, rel=REL_TOL)
    assert table["std_positive_error"] == pytest.approx(std, rel=REL_TOL)
    assert table["std_positive_error"] != pytest.approx(float(np.std(positives)), rel=1e-3)  # not ddof = 0


def test_impact_table_single_positive_has_mean_but_no_std():
    t = make_trace()
    set_energy(t, 0, [NAN, 1.0, 5.0, 2.0, NAN, NAN])
    table = impact_table([t], CONFIG)
    assert table == {"samples": 3, "positive_error_pct": pytest.approx(100 / 3, rel=REL_TOL),
                     "mean_positive_error": pytest.approx(2.0, rel=REL_TOL), "std_positive_error": None}  # fmt: skip


def test_impact_table_without_positive_or_any_sample_reports_none():
    t = make_trace()
    set_energy(t, 0, [1.0, 2.0, NAN, NAN, NAN, NAN])
    assert impact_table([t], CONFIG) == {
        "samples": 2, "positive_error_pct": 0.0, "mean_positive_error": None, "std_positive_error": None,
    }  # fmt: skip
    assert impact_table([make_trace()], CONFIG) == {
        "samples": 0, "positive_error_pct": None, "mean_positive_error": None, "std_positive_error": None,
    }  # fmt: skip


def test_non_finite_energy_is_left_out_of_table1_and_counted_in_summary():
    t = make_trace()
    set_energy(t, 0, [NAN, 5.0, np.inf, 1.0, NAN, NAN])
    table = impact_table([t], CONFIG)
    assert table["samples"] == 2
    assert table["mean_positive_error"] == pytest.approx(2.0, rel=REL_TOL)
    assert summary([t], CONFIG)["energy_nonfinite_samples"] == 1


def test_samples_after_divergence_are_ignored():
    t = make_trace()
    set_energy(t, 0, [NAN, 5.0, 5.0, 5.0, 5.0, 5.0])
    t.arrays["t"][3:] = NAN  # the simulation stopped after sample 2
    t.status, t.message = "diverged", "boom"
    assert impact_table([t], CONFIG)["samples"] == 2


# ---------------------------------------------------------------- Table II


def contact_traces() -> list[Trace]:
    a = make_trace()
    set_contact(a, 0, {1: 100.0, 2: 160.0, 3: 200.0})  # excess -50, 10, 50
    set_contact(a, 1, {2: 150.0, 3: 170.0})  # excess 0 (not positive), 20
    b = make_trace()  # never in contact
    c = make_trace()
    set_contact(c, 0, {4: 1e6}, degenerate=True)
    return [a, b, c]


def test_contact_table_counts_a_sample_once_with_two_links_in_contact():
    table = contact_table(contact_traces()[:2], CONFIG)
    assert table["scenarios_with_contact"] == 1
    # samples 1, 2, 3 have a link in contact; 2 and 3 have two: 3 samples, not 5
    assert table["contact_seconds"] == pytest.approx(3 * DT, rel=REL_TOL)
    assert table["samples"] == 5
    assert table["positive_error_pct"] == pytest.approx(100 * 3 / 5, rel=REL_TOL)
    assert table["mean_positive_error"] == pytest.approx(80 / 3, rel=REL_TOL)
    # positives 10, 50, 20: sum of squares 3000 - 3 (80/3)^2 = 2600/3, over n - 1 = 2
    assert table["std_positive_error"] == pytest.approx(math.sqrt(1300 / 3), rel=REL_TOL)


def test_contact_table_leaves_excluded_scenarios_out():
    traces = contact_traces()
    kept = contact_table(traces, CONFIG, excluded=[2])
    assert kept == contact_table(traces[:2], CONFIG)
    everything = contact_table(traces, CONFIG)
    assert everything["scenarios_with_contact"] == 2
    assert everything["samples"] == 6
    assert everything["mean_positive_error"] == pytest.approx((80 + 1e6 - F_SAFE) / 4, rel=REL_TOL)


def test_degenerate_scenario_in_one_arm_is_excluded_from_both_and_reported():
    without = contact_traces()
    with_ = contact_traces()[:2] + [make_trace()]  # the constrained arm never touches in scenario 2
    set_contact(with_[1], 1, {0: 10.0, 1: 20.0}, degenerate=True)  # ... but is degenerate in scenario 1
    arms = {"without": without, "with": with_}
    assert degenerate_scenarios(arms) == [1, 2]
    tables = build_tables(arms, CONFIG)
    assert tables["table2"]["without"] == contact_table(without[:1], CONFIG)
    assert tables["table2"]["with"] == contact_table(with_[:1], CONFIG)
    report = {(e["scenario"], e["arm"]): e for e in tables["excluded_degenerate"]}
    assert set(report) == {(1, "without"), (1, "with"), (2, "without"), (2, "with")}
    assert report[(2, "without")]["degenerate_samples"] == 1
    assert report[(2, "without")]["max_force"] == pytest.approx(1e6, rel=REL_TOL)
    assert report[(2, "with")] == {"scenario": 2, "arm": "with", "degenerate_samples": 0, "contact_seconds": 0.0,
                                   "max_force": None, "max_abs_force": None}  # fmt: skip
    assert report[(1, "with")]["degenerate_samples"] == 2
    assert report[(1, "with")]["contact_seconds"] == pytest.approx(2 * DT, rel=REL_TOL)
    assert report == {(e["scenario"], e["arm"]): e for e in degenerate_report(arms, [1, 2], CONFIG)}


# ------------------------------------------------- attribution convention


def test_step_quantities_are_those_of_the_step_k_minus_1_to_k():
    t = make_trace(samples=4, nv=2)
    a = t.arrays
    a["q"][:] = [[0, 0], [3, 4], [3, 4], [3, 4]]  # |q_1 - q_0| = 5
    a["dq"][:] = [[0, 0], [0, 0], [6, 8], [6, 8]]  # |dq_2 - dq_1| = 10
    a["tau_qp"][1] = [400.0, 0.0]
    a["tau"][1] = [320.0, 0.0]  # clipped by 80 N m at sample 1
    set_energy(t, 0, [4.0, 4.0, 4.0, 4.0])
    a["approach_link"][:, 0] = [2, 2, 5, 3]
    a["approach_jacobian_norm"][:, 0] = [0.1, 0.2, 0.3, 0.4]
    rec = impact_samples([t])
    np.testing.assert_array_equal(rec.step_q, [NAN, 5.0, 0.0, 0.0])
    np.testing.assert_array_equal(rec.step_dq, [NAN, 0.0, 10.0, 0.0])
    np.testing.assert_array_equal(rec.prev_clip, [NAN, 0.0, 80.0, 0.0])
    np.testing.assert_array_equal(rec.clip, [0.0, 80.0, 0.0, 0.0])
    np.testing.assert_array_equal(rec.link_change, [NAN, 0.0, 3.0, -2.0])
    np.testing.assert_array_equal(rec.prev_jacobian_norm, [NAN, 0.1, 0.2, 0.3])


def test_first_contact_marks_the_start_of_each_episode():
    t = make_trace(samples=7)
    set_contact(t, 0, {0: 1.0, 1: 1.0, 4: 1.0})
    set_contact(t, 1, {1: 1.0, 2: 1.0, 5: 1.0, 6: 1.0})
    rec = contact_samples([t], F_SAFE)
    first = {(int(k), int(link)) for k, link, f in zip(rec.sample, rec.link, rec.first) if f}
    assert first == {(0, 1), (4, 1), (1, 2), (5, 2)}  # links are 1-based


# ------------------------------------------------------ QP, summary, JSON


def test_records_without_step_quantities_need_no_joint_trajectory_and_match_the_full_ones():
    """steps=False leaves out STEP_NAMES (and reads no q, dq, tau, tau_qp); every other column is the same."""
    full_traces = impact_traces() + contact_traces()
    impact, contact = impact_samples(full_traces), contact_samples(full_traces, F_SAFE)
    for trace in full_traces:
        for name in ("q", "dq", "tau", "tau_qp"):
            del trace.arrays[name]
    lean_impact, lean_contact = (impact_samples(full_traces, steps=False),
                                 contact_samples(full_traces, F_SAFE, steps=False))
    assert set(impact) - set(lean_impact) == set(STEP_NAMES) and set(contact) - set(lean_contact) == {"step_q"}
    for full, lean in ((impact, lean_impact), (contact, lean_contact)):
        assert full.count == lean.count > 0
        for name in lean:
            np.testing.assert_array_equal(lean[name], full[name])


def test_the_contact_a_scenario_starts_in_ends_at_its_first_free_sample():
    trace = make_trace()
    assert start_contact_samples(trace) == 0  # no contact at all
    set_contact(trace, 1, {1: 100.0})
    assert start_contact_samples(trace) == 0  # touches later, starts free
    set_contact(trace, 0, {0: 100.0})
    set_contact(trace, 1, {2: 100.0, 4: 100.0})  # link 0 at 0, link 1 at 1-2: one contact until sample 3
    assert start_contact_samples(trace) == 3
    set_contact(trace, 0, {3: 100.0, 5: 100.0})
    assert start_contact_samples(trace) == 6  # never free
    trace.arrays["t"][4:] = np.nan  # diverged after sample 3: its unrecorded samples touch nothing
    assert start_contact_samples(trace) == 4


def test_qp_report_counts_statuses_fallbacks_and_divergences():
    a = make_trace()
    a.arrays["qp_status"][:] = [0, 0, 1, 2, 5, 0]
    b = make_trace()
    b.arrays["qp_status"][:] = [3, 4, 0, 2, 2, 2]
    b.arrays["t"][3:] = NAN  # diverged after sample 2: the rest is not a recorded sample
    b.status, b.message = "diverged", "joint speed too high"
    report = qp_report([a, b])
    assert report["status_samples"]["SOLVED"] == 4
    assert report["status_samples"]["ALMOST_SOLVED"] == 1
    assert report["status_samples"]["INFEASIBLE"] == 1
    assert report["status_samples"]["MAX_ITERATIONS"] == 1
    assert report["fallback_samples"] == 4  # codes 2, 5, 3, 4
    assert report["diverged"] == [{"scenario": 1, "message": "joint speed too high"}]


def test_summary_counts_goals_samples_and_exceedances():
    traces = contact_traces()[:2]
    set_energy(traces[1], 0, [NAN, 5.0, 1.0, 1.0, 1.0, NAN])
    traces[0].goal_reached = True
    s = summary(traces, CONFIG)
    assert (s["scenarios"], s["goal_reached"], s["samples"], s["fallback_samples"]) == (2, 1, 12, 0)
    assert s["energy_exceedance_pct"] == pytest.approx(25.0, rel=REL_TOL)
    assert s["force_exceedance_pct"] == pytest.approx(60.0, rel=REL_TOL)


def test_build_tables_layout_is_strict_json_and_markdown_has_both_arms():
    arms = {"without": impact_traces() + [contact_traces()[2]], "with": contact_traces()}
    tables = build_tables(arms, CONFIG)
    assert list(tables) == ["table1", "table2", "excluded_degenerate", "summary", "qp"]
    assert set(tables["table1"]["with"]) == {"samples", "positive_error_pct", "mean_positive_error",
                                             "std_positive_error"}  # fmt: skip
    assert set(tables["table2"]["without"]) == {"scenarios_with_contact", "contact_seconds", "samples",
                                                "positive_error_pct", "mean_positive_error",
                                                "std_positive_error"}  # fmt: skip
    json.dumps(tables, allow_nan=False)  # None, never NaN
    md = tables_markdown(tables)
    assert "Without constraints" in md and "With constraints" in md
    assert "[J]" in md and "[N]" in md
    assert "scenario 2" in md


def test_one_arm_and_bad_arms():
    tables = build_tables({"with": contact_traces()[:2]}, CONFIG)
    assert list(tables["table1"]) == ["with"]
    md = tables_markdown(tables)
    assert "With constraints" in md and "Without constraints" not in md
    with pytest.raises(ValueError):
        build_tables({"both": contact_traces()}, CONFIG)
    with pytest.raises(ValueError):
        build_tables({"with": contact_traces(), "without": contact_traces()[:2]}, CONFIG)


def test_fields_declared_by_constraints_are_summarised_and_absent_otherwise():
    """build_tables picks the constraints' declared fields up from Trace.fields: their unit and the
    mean and maximum over simulated, finite samples; the paper's run (no declared field) has no such key."""
    from safeqp_cli.trace import FieldSpec

    assert "constraint_diagnostics" not in build_tables({"with": [make_trace()]}, CONFIG)
    declared = (FieldSpec("barrier_margin", "m/s", "(S, K)", "smallest margin"),)
    traces = []
    for values in ([0.5, 1.5, np.nan, 2.0, 0.0, 1.0], [3.0, 1.0, 1.0, 1.0, 1.0, 1.0]):
        trace = Trace.allocate(6, 2, 1, 2, declared)
        for name in ("t", "q", "dq"):
            trace.arrays[name][...] = 0.0
        trace.arrays["barrier_margin"][:, 0] = values
        traces.append(trace)
    tables = build_tables({"with": traces}, CONFIG)
    d = tables["constraint_diagnostics"]["with"]["barrier_margin"]
    assert (d["unit"], d["samples"], d["max"]) == ("m/s", 11, 3.0)
    assert d["mean"] == pytest.approx(13.0 / 11)
    assert "`barrier_margin` [m/s] mean 1.182, max 3" in tables_markdown(tables)
