"""The comparison of runs (safeqp_cli.analysis.compare) on hand-built traces.

Expected values are computed by hand from the numbers written into the traces (the helpers
of test_analysis_tables); nothing is simulated.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from safeqp_cli import Config
from safeqp_cli.analysis.compare import (
    NEAR_AXIS_JACOBIAN,
    build_comparison,
    flatten,
    goal_share,
    goal_time,
    paired_times,
    ratio_intervals,
    resample_weights,
    row_labels,
    compare_summaries,
    mcnemar_p,
    summarize,
    summarize_run,
)
from safeqp_cli.analysis.compare_table import comparison_cells, comparison_markdown
from safeqp_cli.analysis.tables import contact_table, impact_table
from safeqp_cli.config import with_overrides

from test_analysis_tables import CONFIG, DT, F_SAFE, NAN, REL_TOL, make_trace, set_contact, set_energy

E_LIM = 3.0  # [J], the limit set_energy writes


def known_runs():
    """Two scenarios with hand-placed energies, forces, QP failures and a goal."""
    a = make_trace()  # energy excess 2, -2, 7, 1.5; contact forces 100, 160 (excess -50, 10) on link 1
    set_energy(a, 0, [NAN, 5.0, 1.0, 10.0, NAN, 4.5])
    set_contact(a, 0, {2: 100.0, 3: 160.0})
    a.arrays["qp_status"][[1, 4]] = 2  # infeasible twice: fallback torque
    b = make_trace()  # energy excess -1, -1.5; forces 150 (excess 0, not over), 200 (excess 50) on links 0 and 1
    set_energy(b, 0, [1.5, 2.0, NAN, NAN, NAN, NAN])
    set_contact(b, 0, {5: 150.0})
    set_contact(b, 1, {5: 200.0})
    b.arrays["goal_error"][:] = [0.5, 0.005, 0.2, 0.008, 0.001, 0.0]  # within 0.01 from sample 3 on
    b.arrays["goal_velocity"][:] = 0.0
    b.goal_reached = True
    return [a, b]


def test_shares_worst_excess_and_counts_on_hand_made_traces():
    traces = known_runs()
    row = build_comparison([("known", traces, CONFIG)], resamples=50)["rows"][0]
    e, f = row["energy"], row["force"]
    assert e["samples"] == 6 and e["positive_error_pct"] == pytest.approx(100 * 3 / 6, rel=REL_TOL)
    assert e["mean_positive_error"] == pytest.approx(10.5 / 3, rel=REL_TOL)
    assert (e["worst_excess"], e["worst_scenario"], e["worst_sample"]) == (7.0, 0, 3)
    assert e["worst_excess_pct"] == pytest.approx(100 * 7.0 / E_LIM, rel=REL_TOL)
    assert f["samples"] == 4 and f["positive_error_pct"] == pytest.approx(100 * 2 / 4, rel=REL_TOL)
    assert f["mean_positive_error"] == pytest.approx(30.0, rel=REL_TOL)
    assert (f["worst_excess"], f["worst_scenario"], f["worst_sample"]) == (50.0, 1, 5)
    assert f["worst_excess_pct"] == pytest.approx(100 * 50.0 / F_SAFE, rel=REL_TOL)
    # The same sample sets as Tables I and II.
    assert {k: e[k] for k in ("samples", "positive_error_pct", "std_positive_error")} == {
        k: impact_table(traces, CONFIG)[k] for k in ("samples", "positive_error_pct", "std_positive_error")}
    table2 = contact_table(traces, CONFIG)
    assert f["scenarios_with_contact"] == 2 == table2["scenarios_with_contact"]
    assert f["contact_seconds"] == pytest.approx(3 * DT, rel=REL_TOL) and \
        f["contact_seconds"] == table2["contact_seconds"]
    assert row["goal"]["reached"] == 1 and row["goal"]["mean_time"] == pytest.approx(3 * DT, rel=REL_TOL)
    assert row["qp"] == {"fallback_samples": 2, "slack_samples": 0, "step_cost_us": None}


def test_breaches_count_samples_over_one_percent_and_those_after_a_step_with_slack():
    """A sample more than 1 % over its limit is a breach; it is 'after slack' when the step into it
    (qp_slack at k-1) could not hold its rows. Energy excesses 2, 7, 1.5 J (all > 0.03 J) and -2 J; force
    excess 10 N (> 1.5 N) and 50 N. Slack at sample 2 of scenario 0 precedes its 7 J breach (sample 3)."""
    traces = known_runs()
    for trace in traces:
        trace.arrays["qp_slack"][:] = 0.0
    traces[0].arrays["qp_slack"][2] = 5.0
    row = build_comparison([("x", traces, CONFIG)], resamples=10)["rows"][0]
    assert (row["energy"]["breach_samples"], row["energy"]["breach_after_slack"]) == (3, 1)
    assert (row["force"]["breach_samples"], row["force"]["breach_after_slack"]) == (2, 1)
    traces[0].arrays["qp_slack"][2] = 0.0
    row = build_comparison([("x", traces, CONFIG)], resamples=10)["rows"][0]
    assert row["energy"]["breach_after_slack"] == 0 and row["force"]["breach_after_slack"] == 0


def test_energy_breaches_near_a_joint_axis_are_counted_apart():
    """An energy breach at an approaching point with |J_ap| < NEAR_AXIS_JACOBIAN counts as near an axis; one
    at |J_ap| just above it, and every force breach, does not (the force block has no such count)."""
    traces = known_runs()
    traces[0].arrays["approach_jacobian_norm"][:] = 0.5
    traces[0].arrays["approach_jacobian_norm"][3] = 0.1 * NEAR_AXIS_JACOBIAN  # the 7 J breach
    traces[0].arrays["approach_jacobian_norm"][1] = NEAR_AXIS_JACOBIAN  # the 2 J breach, at the threshold
    row = build_comparison([("x", traces, CONFIG)], resamples=10)["rows"][0]
    assert row["energy"]["breach_samples"] == 3 and row["energy"]["breach_near_axis"] == 1
    assert "breach_near_axis" not in row["force"]


def start_contact_runs():
    """Scenario 0 touches the human at samples 0-1, comes free at 2 and touches again at 4-5; scenario 1
    starts free and touches at sample 1. Every energy (10 J against 3 J) and force (200 N) is a breach."""
    a = make_trace()
    set_energy(a, 0, [NAN, 10.0, NAN, NAN, 10.0, NAN])
    set_contact(a, 0, {0: 200.0, 1: 200.0, 4: 200.0, 5: 200.0})
    b = make_trace()
    set_energy(b, 0, [10.0, NAN, NAN, NAN, NAN, NAN])
    set_contact(b, 0, {1: 200.0})
    return [a, b]


def test_breaches_in_the_contact_a_scenario_starts_in_are_counted_apart():
    """Only scenario 0's breaches at samples 0 and 1 are in a start in contact: not its later contact's,
    nor scenario 1's energy breach at sample 0 (that scenario starts free)."""
    comparison = build_comparison([("x", start_contact_runs(), CONFIG)], resamples=10)
    row = comparison["rows"][0]
    assert (row["energy"]["breach_samples"], row["energy"]["breach_start_contact"]) == (3, 1)
    assert (row["force"]["breach_samples"], row["force"]["breach_start_contact"]) == (5, 2)
    headers, rows = comparison_cells(comparison)
    assert dict(zip(headers, rows[0]))["F > 1.01 F_safe: samples (after slack; in a start in contact)"] == "5 (0; 2)"


def test_time_to_goal_is_the_start_of_the_last_stretch_that_passes_the_test():
    trace = make_trace()
    trace.arrays["goal_error"][:] = [0.001, 0.001, 0.5, 0.001, 0.001, 0.001]
    trace.arrays["goal_velocity"][:] = [0.0, 0.0, 0.0, 0.02, 0.0, 0.0]  # too fast toward the goal at sample 3
    assert goal_time(trace, 0.01, 0.01) == pytest.approx(4 * DT, rel=REL_TOL)
    trace.arrays["goal_error"][-1] = 0.02
    assert goal_time(trace, 0.01, 0.01) is None
    # Scenarios that do not reach the goal have no time: the mean is undefined without any.
    row = build_comparison([("none", [make_trace()], CONFIG)], resamples=10)["rows"][0]
    assert row["goal"] == {"reached": 0, "mean_time": None, "mean_time_ci": None, "within_limits": 0,
                           "vs_baseline": None, "within_limits_vs_baseline": None, "time_vs_baseline": None}


def test_time_to_goal_vs_baseline_pairs_the_scenarios_both_reach():
    # Scenario 0: 0.1 s against the baseline's 0.2 s; 1: both at 0.3 s; 2: the baseline's only; 3: neither.
    run = {"time": np.array([0.1, 0.3, 0.0, 0.0]), "timed": np.array([1.0, 1.0, 0.0, 0.0])}
    base = {"time": np.array([0.2, 0.3, 0.1, 0.0]), "timed": np.array([1.0, 1.0, 1.0, 0.0])}
    paired = paired_times(run, base, resample_weights(4, 200, 0))
    assert paired["both_reached"] == 2
    assert paired["delay_mean"] == pytest.approx(-0.05, abs=1e-12) and \
        paired["delay_median"] == pytest.approx(-0.05, abs=1e-12)
    lo, hi = paired["delay_mean_ci"]
    assert -0.1 - 1e-12 <= lo <= paired["delay_mean"] <= hi <= 1e-12  # resamples of -0.1 and 0 only
    assert paired_times(run, {"time": np.zeros(4), "timed": np.zeros(4)}, resample_weights(4, 10, 0)) == {
        "both_reached": 0, "delay_mean": None, "delay_mean_ci": None, "delay_median": None}


def test_goals_within_the_limits_leave_out_scenarios_with_a_breach_of_either_limit():
    """Scenario 1 of known_runs reaches its goal with a 200 N contact (a force breach): not within the limits.
    At 150 N (excess 0) it is; with a 10 J energy sample as well (a breach of E_lim) it is not again. The
    cleaned run gains that goal against the baseline, the others neither gain nor lose one."""
    breached = known_runs()
    clean = known_runs()
    set_contact(clean[1], 1, {5: 150.0})
    energy = known_runs()
    set_contact(energy[1], 1, {5: 150.0})
    set_energy(energy[1], 0, [1.5, 2.0, NAN, NAN, NAN, 10.0])
    comparison = build_comparison([("breached", breached, CONFIG), ("clean", clean, CONFIG),
                                   ("energy", energy, CONFIG)], resamples=20)
    goals = [r["goal"] for r in comparison["rows"]]
    assert [g["reached"] for g in goals] == [1, 1, 1]
    assert [g["within_limits"] for g in goals] == [0, 1, 0]
    assert goals[0]["within_limits_vs_baseline"] is None
    assert (goals[1]["within_limits_vs_baseline"]["lost"], goals[1]["within_limits_vs_baseline"]["gained"]) == (0, 1)
    assert (goals[2]["within_limits_vs_baseline"]["lost"], goals[2]["within_limits_vs_baseline"]["gained"]) == (0, 0)
    headers, rows = comparison_cells(comparison)
    cells = [dict(zip(headers, row))["goals within the limits (lost / gained vs baseline)"] for row in rows]
    assert cells[0] == "0/2" and cells[1].startswith("1/2 (0 / 1 (")
    assert "without a sample more than 1 % over either limit" in comparison_markdown(comparison)


def test_goal_share_is_the_share_of_scenarios_meeting_the_success_condition_at_each_sample():
    a, b = make_trace(), make_trace()
    a.arrays["goal_error"][:] = [0.5, 0.005, 0.2, 0.008, 0.001, 0.0]
    a.arrays["goal_velocity"][:] = [0.0, 0.0, 0.0, 0.02, 0.0, 0.0]  # too fast toward the goal at sample 3
    b.arrays["goal_error"][:] = [0.5, 0.5, 0.5, 0.005, 0.005, NAN]  # diverged before the last sample
    b.arrays["goal_velocity"][:] = 0.0
    np.testing.assert_array_equal(goal_share([a, b], 0.01, 0.01), [0.0, 50.0, 0.0, 50.0, 100.0, 50.0])
    assert goal_share([], 0.01, 0.01).size == 0
    summary = summarize_run("x", [a, b], CONFIG, [])
    np.testing.assert_array_equal(summary.at_goal, goal_share([a, b], CONFIG.scenarios.success_tolerance,
                                                               CONFIG.scenarios.success_velocity))
    assert summary.dt == DT


def test_slack_samples_and_step_cost_when_recorded():
    traces = known_runs()
    for trace, slack in zip(traces, ([0.0, 0.1, 0.0, 0.0, 2.0, 0.0], [0.0] * 5 + [1e-9])):
        trace.arrays["qp_slack"] = np.array(slack)
        trace.extra["step_seconds"] = 50e-6
    traces[1].extra["step_seconds"] = np.array([10e-6] * 6)
    qp = build_comparison([("x", traces, CONFIG)], resamples=10)["rows"][0]["qp"]
    assert qp["slack_samples"] == 3
    assert qp["step_cost_us"] == pytest.approx(30.0, rel=REL_TOL)  # 6 steps at 50 us, 6 at 10 us
    del traces[0].extra["step_seconds"]  # not recorded for every scenario: not invented
    assert build_comparison([("x", traces, CONFIG)], resamples=10)["rows"][0]["qp"]["step_cost_us"] is None


# ---------------------------------------------------------------- bootstrap


def random_traces(rng, count: int = 30, scale: float = 1.0, offset: float = 0.0):
    """``count`` scenarios with random energies E (limit 3 J); excess = scale * (E - 3) + offset."""
    traces = []
    for _ in range(count):
        trace = make_trace(samples=20)
        energy = rng.uniform(0.0, 4.5, 20)
        energy[rng.random(20) < 0.3] = NAN
        set_energy(trace, 0, list(E_LIM + scale * (energy - E_LIM) + offset))
        set_contact(trace, 0, {k: float(rng.uniform(50, 200)) for k in range(int(rng.integers(0, 4)))})
        traces.append(trace)
    return traces


def test_resample_weights_draw_every_scenario_count_with_replacement():
    weights = resample_weights(7, 500, seed=3)
    assert weights.shape == (500, 7) and np.all(weights.sum(axis=1) == 7)
    assert np.array_equal(weights, resample_weights(7, 500, seed=3))
    draws = np.random.default_rng(3).integers(0, 7, size=(500, 7))
    assert np.array_equal(weights[11], np.bincount(draws[11], minlength=7))


def test_ratio_intervals_are_the_percentiles_of_the_resampled_ratio():
    num, den = np.array([[1.0, 0.0, 3.0]]), np.array([[2.0, 2.0, 4.0]])
    weights = resample_weights(3, 2000, seed=0)
    ratios = (weights @ num[0]) / (weights @ den[0])
    ((lo, hi),) = ratio_intervals(num, den, weights)
    assert (lo, hi) == tuple(np.percentile(ratios, [2.5, 97.5]))
    assert ratio_intervals(np.zeros((1, 3)), np.zeros((1, 3)), weights) == [None]  # never defined


def test_intervals_contain_the_estimate_and_are_deterministic_for_the_seed(rng):
    runs = [("r", random_traces(rng), CONFIG)]
    first = build_comparison(runs, seed=1, resamples=1000)
    again = build_comparison(runs, seed=1, resamples=1000)
    other = build_comparison(runs, seed=2, resamples=1000)
    assert json.dumps(first, allow_nan=False) == json.dumps(again, allow_nan=False)
    e, f = first["rows"][0]["energy"], first["rows"][0]["force"]
    for block in (e, f):
        for key in ("positive_error_pct", "mean_positive_error"):
            lo, hi = block[f"{key}_ci"]
            assert lo <= block[key] <= hi and lo < hi, key
    assert other["rows"][0]["energy"]["positive_error_pct_ci"] != e["positive_error_pct_ci"]
    assert first["bootstrap"] == {"seed": 1, "resamples": 1000, "level": 0.95, "unit": "scenario",
                                  "interval": "percentile; the same resampled scenario indices for every row"}


def test_rows_are_paired_over_the_same_resampled_scenarios(rng):
    base = random_traces(np.random.default_rng(5))
    doubled = random_traces(np.random.default_rng(5), scale=2.0)  # every excess twice the base's
    unrelated = random_traces(rng)
    both = build_comparison([("base", base, CONFIG), ("doubled", doubled, CONFIG)], seed=4, resamples=300)["rows"]
    alone = build_comparison([("base", base, CONFIG)], seed=4, resamples=300)["rows"][0]
    three = build_comparison([("u", unrelated, CONFIG), ("base", base, CONFIG)], seed=4, resamples=300)["rows"][1]
    # Each resample takes the same scenarios in both rows: the same shares, twice the mean excess, in every resample.
    assert both[1]["energy"]["positive_error_pct_ci"] == both[0]["energy"]["positive_error_pct_ci"]
    np.testing.assert_allclose(both[1]["energy"]["mean_positive_error_ci"],
                               2 * np.array(both[0]["energy"]["mean_positive_error_ci"]), rtol=1e-12)
    # A row's intervals do not depend on the other rows.
    assert alone["energy"] == both[0]["energy"] == three["energy"]


def goal_runs(reached):
    """One run per string of 0/1 (a scenario each): which scenarios reach the goal."""
    runs = []
    for i, pattern in enumerate(reached):
        traces = [make_trace() for _ in pattern]
        for trace, flag in zip(traces, pattern):
            trace.goal_reached = flag == "1"
        runs.append((f"run {i}", traces, CONFIG))
    return runs


def test_goals_are_paired_with_the_baseline_scenario_by_scenario():
    runs = goal_runs(["110100", "011110", "110100"])
    result = build_comparison(runs, resamples=500, baseline=0)
    first, second, same = (r["goal"]["vs_baseline"] for r in result["rows"])
    assert first is None  # the baseline itself
    assert second["baseline"] == "run 0"
    assert (second["lost"], second["gained"], second["difference"]) == (1, 2, 1)  # lost scenario 0, gained 2 and 4
    # Each resample draws scenarios with replacement and counts gained - lost over the draws of both runs.
    draws = np.random.default_rng(0).integers(0, 6, size=(500, 6))
    change = np.array([-1, 0, 1, 0, 1, 0])
    assert second["difference_ci"] == pytest.approx(list(np.percentile(change[draws].sum(axis=1), [2.5, 97.5])))
    assert second["difference_ci"][0] <= 1 <= second["difference_ci"][1]
    assert (same["lost"], same["gained"], same["difference"], same["difference_ci"]) == (0, 0, 0, [0.0, 0.0])
    assert (second["mcnemar_p"], same["mcnemar_p"]) == (1.0, 1.0)  # 1 against 2, and no discordant scenario
    other = build_comparison(runs, resamples=500, baseline=1)["rows"]
    assert other[1]["goal"]["vs_baseline"] is None
    assert (other[0]["goal"]["vs_baseline"]["lost"], other[0]["goal"]["vs_baseline"]["gained"]) == (2, 1)
    with pytest.raises(ValueError, match="baseline row 3"):
        build_comparison(runs, baseline=3)


def test_mcnemar_p_is_the_exact_two_sided_binomial_tail():
    assert mcnemar_p(4, 0) == mcnemar_p(0, 4) == pytest.approx(2 / 16)  # 2 (1/2)^4
    assert mcnemar_p(8, 5) == pytest.approx(2 * sum(math.comb(13, k) for k in range(6)) / 2**13)
    assert mcnemar_p(10, 0) == pytest.approx(2 / 1024)
    assert mcnemar_p(3, 3) == mcnemar_p(0, 0) == 1.0  # capped at 1
    # Sweeps of thousands of scenarios: 2.0 ** n overflows a float past n = 1023.
    assert mcnemar_p(1500, 1500) == 1.0
    assert 0.0 < mcnemar_p(1400, 1600) < 1e-3


def test_summaries_give_the_comparison_of_the_traces_and_stay_as_made():
    runs = [("known", known_runs(), CONFIG), ("empty", [make_trace(), make_trace()], CONFIG)]
    summaries = summarize(runs)
    before = json.dumps([s.row for s in summaries])
    first = compare_summaries(summaries, resamples=100, baseline=1)
    assert first == build_comparison(runs, resamples=100, baseline=1)
    assert json.dumps([s.row for s in summaries]) == before  # the intervals went into copies
    assert compare_summaries(summaries, resamples=100, baseline=1) == first


def test_summaries_of_other_exclusions_are_refused():
    runs = [("a", known_runs(), CONFIG), ("b", known_runs(), CONFIG)]
    one = summarize_run(*runs[0], excluded=[])
    other = summarize_run(*runs[1], excluded=[1])
    with pytest.raises(ValueError, match="different excluded scenarios"):
        compare_summaries([one, other])


def test_runs_of_different_sizes_are_refused():
    with pytest.raises(ValueError, match="same, non-zero number of scenarios"):
        build_comparison([("a", [make_trace()], CONFIG), ("b", [make_trace(), make_trace()], CONFIG)])
    with pytest.raises(ValueError, match="nothing to compare"):
        build_comparison([])


def test_a_degenerate_scenario_in_any_run_leaves_the_force_columns_of_every_run():
    a, b = known_runs(), known_runs()
    set_contact(b[1], 0, {5: 150.0}, degenerate=True)
    result = build_comparison([("a", a, CONFIG), ("b", b, CONFIG)], resamples=10)
    assert result["excluded_degenerate"] == [1]
    for row in result["rows"]:
        assert row["force"]["samples"] == 2 and row["force"]["scenarios_with_contact"] == 1
        assert row["energy"]["samples"] == 6  # energy keeps every scenario, as Table I


def test_scenario_ids_name_the_scenarios_of_the_output():
    a, b = known_runs(), known_runs()
    set_contact(b[1], 0, {5: 150.0}, degenerate=True)
    result = build_comparison([("a", a, CONFIG), ("b", b, CONFIG)], resamples=10, scenario_ids=[4, 9])
    assert result["scenario_indices"] == [4, 9] and result["excluded_degenerate"] == [9]
    assert result["rows"][0]["energy"]["worst_scenario"] == 4
    with pytest.raises(ValueError, match="1 scenario ids for 2 scenarios"):
        build_comparison([("a", a, CONFIG)], scenario_ids=[0])


# ---------------------------------------------------------------- labels


def test_flatten_names_nested_keys_and_list_items_by_index():
    assert flatten({"a": {"b": 1, "c": [{"d": 2}, {"d": 3}]}, "e": []}) == {"a.b": 1, "a.c.0.d": 2, "a.c.1.d": 3}
    flat = flatten(CONFIG.model_dump(mode="json"))
    assert flat["limits.force_safe"] == 150.0 and flat["robot.friction.viscous.0"] == CONFIG.robot.friction.viscous[0]


def test_labels_name_only_the_config_keys_that_differ():
    soft = with_overrides(CONFIG, "limits", force_safe=120.0)
    accel = with_overrides(soft, "constraints", formulation="acceleration")
    labels, differing = row_labels([CONFIG, soft, accel], ["with"] * 3, ["a.h5", "b.h5", "c.h5"])
    assert differing == ["limits.force_safe", "constraints.formulation"]
    assert labels == ["limits.force_safe=150.0, constraints.formulation=torque",
                      "limits.force_safe=120.0, constraints.formulation=torque",
                      "limits.force_safe=120.0, constraints.formulation=acceleration"]


def test_labels_of_alike_rows_are_file_names_and_arms():
    assert row_labels([CONFIG, CONFIG], ["with", "with"], ["a.h5", "b.h5"]) == (["a.h5", "b.h5"], [])
    labels, differing = row_labels([CONFIG] * 4, ["without", "with"] * 2, ["a.h5", "a.h5", "b.h5", "b.h5"])
    assert differing == ["arm"]
    assert labels == ["a.h5, arm=without", "a.h5, arm=with", "b.h5, arm=without", "b.h5, arm=with"]
    soft = with_overrides(CONFIG, "limits", force_safe=120.0)
    assert row_labels([CONFIG, CONFIG, soft], ["without", "with", "with"], ["a", "a", "b"])[0] == [
        "limits.force_safe=150.0, arm=without", "limits.force_safe=150.0, arm=with",
        "limits.force_safe=120.0, arm=with"]


def test_labels_of_lists_of_other_lengths_mark_the_missing_items():
    two = Config.model_validate({"scenarios": {"explicit": [{"q0": [0.0] * 6, "goal": [1.0, 0.0, 0.5]}] * 2}})
    one = Config.model_validate({"scenarios": {"explicit": [{"q0": [0.0] * 6, "goal": [1.0, 0.0, 0.5]}]}})
    labels, differing = row_labels([two, one], ["with", "with"], ["a", "b"])
    assert differing == [f"scenarios.explicit.1.{k}" for k in ("q0.0", "q0.1", "q0.2", "q0.3", "q0.4", "q0.5",
                                                              "goal.0", "goal.1", "goal.2", "velocities", "paths")]
    assert labels[1].startswith("scenarios.explicit.1.q0.0=(absent)")


# ---------------------------------------------------------------- outputs


def test_markdown_and_cells_show_intervals_and_na():
    result = build_comparison([("known", known_runs(), CONFIG), ("empty", [make_trace(), make_trace()], CONFIG)],
                              resamples=100)
    headers, rows = comparison_cells(result)
    assert len(headers) == len(rows[0]) == 21 and rows[0][0] == "known" and rows[1][0] == "empty"
    later = headers.index("time to goal vs baseline [s]: mean; median (scenarios both reach)")
    assert (rows[0][later], rows[1][later]) == ("baseline", "n/a")  # "empty" reaches no goal
    assert rows[0][headers.index("E > 1.01 E_lim: samples (after slack; near an axis; in a start in contact)")] == \
        "3 (0; 0; 0)"
    assert rows[0][headers.index("F > 1.01 F_safe: samples (after slack; in a start in contact)")] == "2 (0; 0)"
    assert rows[0][headers.index("E > E_lim [%]")].startswith("50.00 % [")
    assert rows[0][headers.index("worst E excess [J] (% E_lim)")] == "7 (233.33 %)"
    assert rows[0][headers.index("goals reached")] == "1/2"
    paired = headers.index("goals lost / gained vs baseline (difference; McNemar p)")
    assert rows[0][paired] == "baseline"
    assert rows[1][paired].startswith("1 / 0 (-1 [") and rows[1][paired].endswith("; p 1)")
    assert rows[1][headers.index("F > F_safe [%]")] == "n/a" and rows[1][headers.index("slack samples")] == "0"
    md = comparison_markdown(result)
    assert md.startswith("## Comparison of runs") and "| known |" in md and "100 resamples, seed 0" in md
    json.dumps(result, allow_nan=False)
