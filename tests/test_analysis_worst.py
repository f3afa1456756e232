"""The largest-excess scenario lists of ``safeqp analyze`` on hand-built traces (nothing simulated)."""

from __future__ import annotations

import shlex

import numpy as np

from safeqp_cli import Config
from safeqp_cli.analysis.worst import show_command, worst_lines, worst_markdown, worst_scenarios

from test_analysis_tables import DT, F_SAFE, NAN, make_trace, set_contact, set_energy

CONFIG = Config()


def _traces():
    # energy excess (limit 3 J): scenario 0 peaks at 7 J (sample 3), scenario 1 at 0.5 J, scenario 2 never over
    # force: scenario 1 peaks at 90 N over (sample 2, link 1); scenario 2 at 10 N over, degenerate
    a, b, c = make_trace(), make_trace(), make_trace()
    set_energy(a, 0, [NAN, 5.0, 1.0, 10.0, NAN, 4.5])
    set_energy(b, 0, [3.5, NAN, NAN, NAN, NAN, NAN])
    set_energy(c, 0, [1.0, 2.0, NAN, NAN, NAN, NAN])
    set_contact(b, 1, {1: F_SAFE + 20.0, 2: F_SAFE + 90.0})
    set_contact(c, 0, {4: F_SAFE + 10.0}, degenerate=True)
    return [a, b, c]


def test_lists_scenarios_by_their_largest_excess_with_the_run_files_indices():
    indices = [4, 7, 9]  # an interrupted run's common scenarios need not be 0, 1, 2
    worst = worst_scenarios({"with": _traces()}, CONFIG, indices, "results/run.h5", count=5)
    energy = [(e["scenario"], e["sample"], e["excess"]) for e in worst["energy"]]
    assert energy == [(4, 3, 7.0), (7, 0, 0.5)]  # scenario 9 is never over: not listed
    assert worst["energy"][0]["t"] == 3 * DT
    force = [(e["scenario"], e["sample"], e["excess"], e["degenerate"]) for e in worst["force"]]
    assert force == [(7, 2, 90.0, False), (9, 4, 10.0, True)]


def test_count_caps_each_arms_list_and_arms_are_listed_separately():
    traces = _traces()
    worst = worst_scenarios({"without": traces, "with": traces}, CONFIG, [0, 1, 2], "r.h5", count=1)
    assert [(e["arm"], e["scenario"]) for e in worst["energy"]] == [("without", 0), ("with", 0)]
    assert [(e["arm"], e["scenario"]) for e in worst["force"]] == [("without", 1), ("with", 1)]


def test_command_opens_the_scenario_and_survives_a_path_with_spaces():
    command = show_command("my results/run 1.h5", 12, "with")
    assert shlex.split(command) == ["safeqp", "show", "my results/run 1.h5", "--scenario", "12", "--arm", "with"]
    worst = worst_scenarios({"with": _traces()}, CONFIG, [0, 1, 2], "my results/run 1.h5")
    assert worst["energy"][0]["command"] == show_command("my results/run 1.h5", 0, "with")


def test_markdown_and_lines_name_every_entry_and_say_when_nothing_is_over():
    clean = make_trace()
    worst = worst_scenarios({"with": [clean]}, CONFIG, [0], "r.h5")
    assert worst == {"energy": [], "force": []}
    assert [lines for _, lines in worst_lines(worst)] == [["no sample over the limit"]] * 2
    text = worst_markdown(worst_scenarios({"with": _traces()}, CONFIG, [0, 1, 2], "r.h5"))
    assert "`safeqp show r.h5 --scenario 0 --arm with`" in text  # code in Markdown, plain on the terminal
    assert worst_lines(worst_scenarios({"with": _traces()}, CONFIG, [0, 1, 2], "r.h5"))[0][1][0].endswith(
        ": safeqp show r.h5 --scenario 0 --arm with")
    assert "(degenerate contact Jacobian)" in text
    assert np.isfinite([e["excess"]
                        for e in worst_scenarios({"with": _traces()}, CONFIG, [0, 1, 2], "r")["force"]]).all()
