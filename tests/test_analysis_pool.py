"""Comparisons of several scenario sets pooled (safeqp_cli.analysis.pool)."""

from __future__ import annotations

import pytest

from safeqp_cli.analysis.compare import mcnemar_p
from safeqp_cli.analysis.pool import PoolError, per_set_cells, pool_comparisons, pooled_cells, pooled_markdown


def row(label, scenarios, goals, within, energy=0, force=0, slack=0, vs=None, within_vs=None):
    """A compare.json row with the keys a pool reads; ``vs``, ``within_vs``: (lost, gained) or None (baseline)."""
    paired = lambda p: None if p is None else {"baseline": "paper", "lost": p[0], "gained": p[1],
                                               "difference": p[1] - p[0], "difference_ci": [0, 0], "mcnemar_p": 1.0}
    return {"label": label, "scenarios": scenarios, "energy": {"breach_samples": energy},
            "force": {"breach_samples": force}, "qp": {"slack_samples": slack},
            "goal": {"reached": goals, "within_limits": within, "vs_baseline": paired(vs),
                     "within_limits_vs_baseline": paired(within_vs)}}


def comparison(digest, *rows):
    return {"rows": list(rows), "source": {"scenarios_sha256": digest}}


# As make ablation orders them: the baseline is not the first row.
SET_A = comparison("a", row("no constraints", 50, 25, 10, energy=900, force=500, vs=(1, 5), within_vs=(6, 1)),
                   row("paper", 50, 21, 15, energy=211, force=43, slack=230),
                   row("safest", 50, 18, 18, slack=0, vs=(5, 2), within_vs=(3, 6)),
                   row("per_link", 50, 20, 14, vs=(2, 1), within_vs=(1, 0)))
SET_B = comparison("b", row("no constraints", 200, 110, 40, energy=3000, force=900, vs=(2, 31), within_vs=(30, 7)),
                   row("paper", 200, 81, 63, energy=500, force=773, slack=90),
                   row("safest", 200, 70, 70, slack=11, vs=(14, 3), within_vs=(9, 16)))


def test_pool_sums_each_label_over_the_sets_with_the_mcnemar_p_of_the_sums():
    pooled = pool_comparisons([SET_A, SET_B], ["paper_set", "heldout2"])
    assert pooled["sets"] == ["paper_set", "heldout2"] and pooled["baseline"] == "paper"
    free, paper, safest = pooled["rows"]
    assert free["label"] == "no constraints" and free["vs_baseline"]["lost"] == 3 and free["goals"] == 135
    assert paper == {"label": "paper", "sets": 2, "scenarios": 250, "energy_breaches": 711, "force_breaches": 816,
                     "slack_samples": 320, "goals": 102, "goals_within_limits": 78, "vs_baseline": None,
                     "within_limits_vs_baseline": None}
    assert (safest["scenarios"], safest["goals"], safest["goals_within_limits"],
            safest["slack_samples"]) == (250, 88, 88, 11)
    # 5 + 14 lost and 2 + 3 gained: the p of the sums, not a combination of the sets' p-values.
    assert safest["vs_baseline"] == {"lost": 19, "gained": 5, "difference": -14, "mcnemar_p": mcnemar_p(19, 5)}
    assert safest["vs_baseline"]["mcnemar_p"] < 0.01 < mcnemar_p(5, 2)
    assert safest["within_limits_vs_baseline"] == {"lost": 12, "gained": 22, "difference": 10,
                                                   "mcnemar_p": mcnemar_p(12, 22)}
    assert pooled["left_out"] == ["per_link"]  # in one set only: its sums would mean another set of scenarios
    assert pooled["horizon_s"] is None  # comparisons without a horizon recorded
    # A set of the baseline alone pairs nothing: the other rows are then not paired in every set.
    alone = pool_comparisons([SET_A, comparison("c", row("paper", 10, 1, 1), row("safest", 10, 1, 1))], ["a", "c"])
    assert alone["baseline"] == "paper" and [r["label"] for r in alone["rows"]] == ["paper", "safest"]
    assert alone["rows"][1]["vs_baseline"] is None
    assert pooled_cells(alone)[1][1][pooled_cells(alone)[0].index("goals lost / gained vs baseline")] == "-"


def test_pooled_table_names_the_sets_and_marks_the_baseline():
    pooled = pool_comparisons([SET_A, SET_B], ["paper_set", "heldout2"])
    headers, cells = pooled_cells(pooled)
    assert len(headers) == len(cells[0]) and [c[0] for c in cells] == ["no constraints", "paper", "safest"]
    column = headers.index("goals lost / gained vs baseline")
    assert cells[0][column] == f"3 / 36 (+33; p {mcnemar_p(3, 36):.2g})" and cells[1][column] == "baseline"
    assert cells[2][column] == f"19 / 5 (-14; p {mcnemar_p(19, 5):.2g})"
    md = pooled_markdown(pooled)
    assert "paper_set, heldout2" in md and "| safest | 2 | 250 | 0 | 0 | 11 | 88 |" in md
    assert "left out: `per_link`." in md
    # A label with a comma stays one name in the list.
    torque = comparison("a", *SET_A["rows"], row("safest, torque norm", 50, 18, 18, vs=(5, 2), within_vs=(3, 6)))
    assert "left out: `per_link`, `safest, torque norm`." in pooled_markdown(
        pool_comparisons([torque, SET_B], ["paper_set", "heldout2"]))


def test_goals_per_set_are_each_sets_own_with_its_lost_and_gained():
    pooled = pool_comparisons([SET_A, SET_B], ["paper_set", "heldout2"])
    assert pooled["per_set"][1] == {"set": "heldout2", "scenarios": 200, "goals": {
        "no constraints": {"reached": 110, "lost": 2, "gained": 31},
        "paper": {"reached": 81, "lost": None, "gained": None},
        "safest": {"reached": 70, "lost": 14, "gained": 3}}}
    # The per-set goals add up to the pooled rows: one source for both tables.
    for row in pooled["rows"]:
        assert sum(entry["goals"][row["label"]]["reached"] for entry in pooled["per_set"]) == row["goals"]
    headers, cells = per_set_cells(pooled)
    assert headers == ["set", "scenarios", "no constraints", "paper", "safest"]
    assert cells == [["paper_set", "50", "25 (1 / 5)", "21", "18 (5 / 2)"],
                     ["heldout2", "200", "110 (2 / 31)", "81", "70 (14 / 3)"]]
    assert "| heldout2 | 200 | 110 (2 / 31) | 81 | 70 (14 / 3) |" in pooled_markdown(pooled)


def test_pool_refuses_what_it_cannot_sum():
    with pytest.raises(PoolError, match="heldout2 and paper_set compare the same scenarios"):
        pool_comparisons([SET_A, SET_A], ["paper_set", "heldout2"])
    other_baseline = comparison("c", row("safest", 50, 18, 18), row("paper", 50, 21, 15, vs=(2, 5), within_vs=(6, 3)))
    for row_ in other_baseline["rows"]:
        if row_["goal"]["vs_baseline"]:
            row_["goal"]["vs_baseline"]["baseline"] = "safest"
    with pytest.raises(PoolError, match="different baselines .*'paper'.*'safest'"):
        pool_comparisons([SET_A, other_baseline], ["a", "c"])
    with pytest.raises(PoolError, match="no row label is in every comparison"):
        pool_comparisons([SET_A, comparison("d", row("barrier", 50, 1, 1), row("speed", 50, 1, 1, vs=(0, 0)))],
                         ["a", "d"])
    for not_rows in ({"tables": {}}, {"rows": [1]}, {"rows": [{"label": "paper", "goal": {}}]}):
        with pytest.raises(PoolError, match="d: not a compare.json"):
            pool_comparisons([SET_A, not_rows], ["a", "d"])
    twice = comparison("e", row("paper", 50, 21, 15), row("paper", 50, 20, 15, vs=(1, 0), within_vs=(0, 0)))
    with pytest.raises(PoolError, match="e: two rows are labelled 'paper'"):
        pool_comparisons([SET_A, twice], ["a", "e"])
    with pytest.raises(PoolError, match="both named 'heldout'"):
        pool_comparisons([SET_A, SET_B], ["heldout", "heldout"])
    unknown = [comparison("", *SET_A["rows"]), comparison("", *SET_B["rows"])]  # no digest: not taken for one set
    assert pool_comparisons(unknown, ["a", "b"])["rows"][2]["vs_baseline"]["lost"] == 19
    with pytest.raises(PoolError, match="no comparison"):
        pool_comparisons([], [])


def test_pool_sums_sets_judged_at_one_horizon_only():
    at = lambda c, seconds: {**c, "horizon_s": seconds}
    pooled = pool_comparisons([at(SET_A, 6.0), at(SET_B, 6.0)], ["paper_set", "heldout2"])
    assert pooled["horizon_s"] == 6.0 and "every run judged over 0 <= t <= 6 s" in pooled_markdown(pooled)
    assert pooled["rows"] == pool_comparisons([SET_A, SET_B], ["paper_set", "heldout2"])["rows"]
    # A set judged at 5 s pooled with one judged at 8 s would count goals of different tests.
    with pytest.raises(PoolError, match=r"different horizons \(a: 5 s, b: 8 s\).*same --until"):
        pool_comparisons([at(SET_A, 5.0), at(SET_B, 8.0)], ["a", "b"])
    with pytest.raises(PoolError, match=r"different horizons \(a: unknown, b: 8 s\)"):
        pool_comparisons([SET_A, at(SET_B, 8.0)], ["a", "b"])
    with pytest.raises(PoolError, match="b: horizon_s is 'abc', not a number of seconds"):
        pool_comparisons([at(SET_A, 5.0), at(SET_B, "abc")], ["a", "b"])
