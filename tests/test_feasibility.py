"""feasibility.py: the least violation of rows within the torque limits, and the rows of a rerun's steps."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from safeqp_cli import Scenario
from safeqp_cli.config import load_config, with_overrides
from safeqp_cli.config import ContactForceConfig
from safeqp_cli.feasibility import constraint_names, least_violation, scenario_feasibility, step_rows
from safeqp_cli.simulation import SLACK_ROUNDOFF
from safeqp_cli.safety.rows import ConstraintRows
from safeqp_cli.simulation import simulate_many

from cli_helpers import assert_usage_error, invoke
from conftest import SHORT_DURATION

SAFEST = Path(__file__).resolve().parents[1] / "configs" / "safest.yaml"
#: HiGHS's primal feasibility tolerance (1e-7) on rows of unit norm and torques of a few N m [N m].
LP_TOL = 1e-6


def _rows(a, b) -> ConstraintRows:
    return ConstraintRows(np.array(a, dtype=float), np.array(b, dtype=float), "torque")


def test_rows_that_conflict_are_missed_by_half_their_gap():
    # tau_0 <= 1 and tau_0 >= 3: the best torque, tau_0 = 2, misses each by 1.
    assert least_violation(_rows([[1, 0], [-1, 0]], [1, -3]), np.array([10.0, 10.0])) == pytest.approx(1.0, abs=LP_TOL)


def test_rows_that_hold_have_their_spare_at_the_torque_limit():
    # (tau_0 + tau_1) / sqrt 2 <= 1 / sqrt 2, least at tau = (-2, -2): -5 / sqrt 2 to spare.
    assert least_violation(_rows([[1, 1]], [1]), np.array([2.0, 2.0])) == pytest.approx(-5 / np.sqrt(2), abs=LP_TOL)


def test_the_torque_limits_decide_feasibility():
    # tau_0 >= 5 [N m] holds at 10 N m limits, not at 2 N m ones (missed by 3 at tau_0 = 2). Rows are scaled first.
    row = _rows([[-4, 0]], [-20])
    assert least_violation(row, np.array([10.0, 10.0])) == pytest.approx(-5.0, abs=LP_TOL)
    assert least_violation(row, np.array([2.0, 2.0])) == pytest.approx(3.0, abs=LP_TOL)


def test_zero_rows_are_left_out_as_the_qp_leaves_them_and_acceleration_rows_refused():
    assert least_violation(ConstraintRows.empty(2, "torque"), np.ones(2)) is None
    assert least_violation(_rows([[0, 0]], [1]), np.ones(2)) is None
    assert least_violation(_rows([[1e-12, 0]], [5e-3]), np.ones(2)) is None  # a bound at 5e9 N m: no torque reaches it
    assert least_violation(_rows([[0, 0], [1, 0]], [-1, 0]), np.ones(2)) == np.inf  # 0 <= -1 fails whatever tau
    with pytest.raises(ValueError, match="on the torque"):
        least_violation(ConstraintRows(np.eye(2), np.ones(2), "acceleration"), np.ones(2))


def test_constraint_names_number_a_repeated_type():
    assert constraint_names(load_config(SAFEST)) == ["impact_energy", "contact_force", "joint_velocity"]
    assert constraint_names(_with_safety(load_config(SAFEST), ContactForceConfig())) == [
        "impact_energy", "contact_force", "joint_velocity", "contact_force#2"]


def _with_safety(config, *added, **changed):
    """``config`` with ``constraints.safety`` entries added, and the options ``changed`` on entries of type ``type``."""
    kind = changed.pop("type", None)
    entries = tuple(e.model_copy(update=changed) if e.type == kind else e for e in config.constraints.safety)
    return config.model_copy(update={"constraints": config.constraints.model_copy(update={"safety": entries + added})})


def _assert_rows_are_those_solved_under(trace, per_step, nv):
    """At every step the applied torque violates the kept rows by exactly the recorded qp_slack: the rows of
    step k (not of k - 1 or k + 1, nor of an earlier prediction pass) are those its torque was solved under."""
    tau, slack = trace.arrays["tau"], trace.arrays["qp_slack"]
    for k, rows in enumerate(per_step):
        violation = ConstraintRows.stacked(rows.values(), nv).largest_violation(tau[k])
        assert (violation if violation > SLACK_ROUNDOFF else 0.0) == slack[k], k


def _scenario(entry: dict) -> Scenario:
    return Scenario(entry["q0"], entry["goal"], entry["obstacles"])


@pytest.fixture(scope="module")
def safest_short():
    return with_overrides(load_config(SAFEST), "simulation", duration=SHORT_DURATION)


def test_keeping_the_rows_leaves_the_trace_bit_for_bit(safest_short, wire_scenarios, robot):
    scenario = _scenario(wire_scenarios[0])
    trace, per_step = step_rows(safest_short, scenario, robot)
    (plain,) = simulate_many(safest_short, [scenario], True, robot)
    for name, values in plain.arrays.items():
        np.testing.assert_array_equal(trace.arrays[name], values, err_msg=name)
    assert len(per_step) == safest_short.simulation.samples
    assert all(list(rows) == constraint_names(safest_short) for rows in per_step)
    _assert_rows_are_those_solved_under(trace, per_step, robot.nv)
    # Where no row was softened, the applied torque met every row within the limits: the LP finds one too.
    _, steps = scenario_feasibility(safest_short, scenario, list(range(0, len(per_step), 10)), robot)
    assert steps and all(s.slack == 0 and s.together <= LP_TOL for s in steps)
    assert all(set(s.without) == set(s.alone) == set(constraint_names(safest_short)) for s in steps)


def test_softened_steps_are_those_no_torque_within_the_limits_holds(safest_short, wire_scenarios):
    # 1 N m cannot hold the arm against gravity, so it falls faster than a 0.05 rad/s velocity limit allows.
    weak = _with_safety(with_overrides(safest_short, "robot", torque_limit=1.0), type="joint_velocity", limit=0.05)
    scenario = _scenario(wire_scenarios[0])
    trace, per_step = step_rows(weak, scenario)  # its robot: the 1 N m limits
    _assert_rows_are_those_solved_under(trace, per_step, len(scenario.q0))
    _, steps = scenario_feasibility(weak, scenario)
    assert steps, "the falling arm should need softened steps"
    assert [s.step for s in steps] == list(np.nonzero(trace.arrays["qp_slack"] > 0)[0])
    for s in steps:
        assert s.together > LP_TOL and s.alone["joint_velocity"] > LP_TOL
        # The applied torque lies within the limits, so its largest violation is at least the least one.
        assert s.slack >= s.together - LP_TOL
    assert len(scenario_feasibility(weak, scenario, limit=3)[1]) == 3


def test_the_rows_of_the_acceleration_form_and_of_a_repeated_constraint_are_kept_on_the_torque(safest_short,
                                                                                               wire_scenarios):
    config = _with_safety(with_overrides(with_overrides(safest_short, "robot", torque_limit=1.0), "constraints",
                                         formulation="acceleration"), ContactForceConfig())
    scenario = _scenario(wire_scenarios[0])
    trace, per_step = step_rows(config, scenario)
    (plain,) = simulate_many(config, [scenario], True)
    np.testing.assert_array_equal(trace.arrays["q"], plain.arrays["q"])
    assert list(per_step[0]) == ["impact_energy", "contact_force", "joint_velocity", "contact_force#2"]
    assert all(r.variable == "torque" for rows in per_step for r in rows.values())
    _assert_rows_are_those_solved_under(trace, per_step, len(scenario.q0))


def test_a_step_after_a_divergence_is_refused_with_its_cause(safest_short, wire_scenarios, robot):
    diverging = with_overrides(safest_short, "simulation", max_joint_velocity=0.5)
    stopped = r"stopped after step 4 \(joint speed .* exceeds simulation.max_joint_velocity"
    with pytest.raises(ValueError, match=stopped):
        scenario_feasibility(diverging, _scenario(wire_scenarios[0]), [150], robot)


def test_a_step_the_rerun_does_not_have_is_refused(safest_short, wire_scenarios, robot):
    scenario = _scenario(wire_scenarios[0])
    with pytest.raises(ValueError, match="steps are 0-150"):
        scenario_feasibility(safest_short, scenario, [151], robot)
    free = _scenario(wire_scenarios[2])  # no obstacle
    with pytest.raises(ValueError, match="no obstacle"):
        scenario_feasibility(safest_short, free, None, robot)


# ----------------------------------------------------------------------------- safeqp feasibility


@pytest.fixture(scope="module")
def constrained_run(tmp_path_factory, safest_short, wire_scenarios):
    """A run file of the arm 'with' under safest for 0.3 s: scenario 0 with an obstacle, 2 without."""
    from safeqp_cli.scenarios import ScenarioSet
    from safeqp_cli.store import write_scenarios

    folder = tmp_path_factory.mktemp("feasibility")
    scen, run = folder / "scenarios.h5", folder / "run.h5"
    write_scenarios(scen, ScenarioSet([_scenario(e) for e in wire_scenarios], seed=0, tries=3), safest_short)
    result = invoke("run", "-s", scen, "-o", run, "--with-constraints", "-j", "1")
    assert result.exit_code == 0, result.text
    return run


def test_feasibility_command_gives_the_library_numbers(constrained_run, safest_short, wire_scenarios):
    result = invoke("feasibility", constrained_run, "--scenario", 0, "--steps", "0-2,10", "--json")
    assert result.exit_code == 0, result.text
    printed = json.loads(result.stdout)
    assert printed["rerun_matches_stored"] is True and printed["unit"] == "N m"
    assert [s["step"] for s in printed["steps"]] == [0, 1, 2, 10]
    _, steps = scenario_feasibility(safest_short, _scenario(wire_scenarios[0]), [0, 1, 2, 10])
    assert printed["steps"] == [dataclasses.asdict(s) for s in steps]
    table = invoke("feasibility", constrained_run, "--scenario", 0, "--steps", "10")
    assert table.exit_code == 0 and "Least violation" in table.text and "without joint_velocity" in table.text


def test_feasibility_command_draws_the_examined_steps(constrained_run, tmp_path):
    figure = tmp_path / "new folder" / "steps.png"
    result = invoke("feasibility", constrained_run, "--scenario", 0, "--steps", "3-8", "--figure", figure)
    assert result.exit_code == 0, result.text
    assert f"wrote {figure}" in result.text.replace("\n", "")
    assert figure.read_bytes().startswith(b"\x89PNG")
    assert_usage_error(invoke("feasibility", constrained_run, "--scenario", 0, "--steps", "3", "--figure",
                              tmp_path / "steps.jpg"), "--figure", ".png, .svg, .pdf")
    assert not (tmp_path / "steps.jpg").exists()
    drawn = figure.read_bytes()
    again = ("feasibility", constrained_run, "--scenario", 0, "--steps", "3", "--figure", figure)
    assert_usage_error(invoke(*again), "figure exists", "--overwrite", "another --figure")
    assert figure.read_bytes() == drawn
    assert invoke(*again, "--overwrite").exit_code == 0 and figure.read_bytes() != drawn  # steps 3 alone now
    (tmp_path / "folder.png").mkdir()
    assert_usage_error(invoke(*again[:-1], tmp_path / "folder.png"), "a folder", "another --figure")
    assert_usage_error(invoke(*again[:-1], figure / "below.png"), "is not a folder", "another --figure")


def test_feasibility_command_without_softened_steps_says_so(constrained_run, tmp_path):
    result = invoke("feasibility", constrained_run, "--scenario", 0, "--figure", tmp_path / "made" / "none.png")
    assert result.exit_code == 0, result.text
    assert "no step with qp_slack > 0" in result.text and "no figure written" in result.text
    assert not (tmp_path / "made").exists()  # not even its folder


@pytest.mark.parametrize("args, fragments", [
    (("--scenario", 7), ("has no scenario 7", "0-2")),
    (("--scenario", 2), ("no obstacle",)),
    (("--scenario", 0, "--steps", "5-3"), ("runs backwards",)),
    (("--scenario", 0, "--steps", "a"), ("expected steps and ranges",)),
    (("--scenario", 0, "--steps", "151"), ("steps are 0-150",)),
    (("--scenario", 0, "--steps", ""), ("expected steps and ranges",)),
    (("--scenario", 0, "--steps", "0-1000000000"), ("step 1000000000", "steps are 0-150")),
])
def test_feasibility_command_refuses_bad_input(constrained_run, args, fragments):
    assert_usage_error(invoke("feasibility", constrained_run, *args), *fragments)


def test_feasibility_command_notes_a_rerun_that_differs_from_the_file(constrained_run, tmp_path):
    import shutil

    import h5py

    changed = shutil.copy(constrained_run, tmp_path / "changed.h5")
    with h5py.File(changed, "r+") as f:
        f["with/s000/q"][5, 0] += 1e-12  # as a file of another version would hold it
    result = invoke("feasibility", changed, "--scenario", 0, "--steps", "5")
    assert result.exit_code == 0, result.text
    assert "differs from the trace stored" in result.text


def test_feasibility_command_refuses_a_file_it_cannot_examine(tmp_path, safest_short, wire_scenarios):
    from safeqp_cli.config import Config
    from safeqp_cli.scenarios import ScenarioSet
    from safeqp_cli.store import write_scenarios

    scen = tmp_path / "scenarios.h5"
    write_scenarios(scen, ScenarioSet([_scenario(wire_scenarios[0])], seed=0, tries=1), safest_short)
    assert invoke("run", "-s", scen, "-o", tmp_path / "without.h5", "--without-constraints", "-j", "1").exit_code == 0
    assert_usage_error(invoke("feasibility", tmp_path / "without.h5", "--scenario", 0), "no scenario of the arm 'with'")
    none = with_overrides(Config(), "simulation", duration=SHORT_DURATION)
    none = none.model_copy(update={"constraints": none.constraints.model_copy(update={"safety": ()})})
    bare = tmp_path / "bare.h5"
    write_scenarios(bare, ScenarioSet([_scenario(wire_scenarios[0])], seed=0, tries=1), none)
    assert invoke("run", "-s", bare, "-o", tmp_path / "bare_run.h5", "--with-constraints", "-j", "1").exit_code == 0
    assert_usage_error(invoke("feasibility", tmp_path / "bare_run.h5", "--scenario", 0), "no safety constraints")
