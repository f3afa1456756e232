"""analysis/horizon.py: a run judged at an earlier horizon is the run of that duration, bit for bit, and the
goals against the horizon are the success test judged at every sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safeqp_cli.analysis.horizon import (
    HorizonCurve,
    goals_by_horizon,
    horizon_curve,
    horizon_curves,
    horizon_samples,
    horizon_table,
    judged_at,
    on_grid,
    table_horizons,
)
from safeqp_cli.config import Config, with_overrides
from safeqp_cli.simulation import simulate_many
from safeqp_cli.trace import Trace, truncated


SAFEST = Path(__file__).resolve().parent.parent / "configs" / "safest.yaml"


def test_horizon_samples_counts_the_samples_up_to_the_horizon_and_refuses_the_others():
    paper = Config()  # dt = 2 ms, 5 s
    assert horizon_samples(paper, 5.0) == 2501 and horizon_samples(paper, 0.002) == 2
    assert horizon_samples(with_overrides(paper, "simulation", dt=0.0005), 1.0) == 2001
    for seconds, message in ((0.0, "must be a positive number"), (-1.0, "must be a positive number"),
                             (float("inf"), "must be a positive number"), (float("nan"), "must be a positive number"),
                             (1.001, "not a whole number of the run's time steps \\(dt = 0.002 s\\)"),
                             (5.002, "beyond the run's simulated 5 s"),
                             (1e-9, "shorter than the run's time step")):
        with pytest.raises(ValueError, match=message):
            horizon_samples(paper, seconds)
    # A horizon within round-off of the grid is recorded as the grid's time.
    assert (on_grid(paper, 1.4999999999), on_grid(paper, 4.0), on_grid(paper, 0.002)) == (1.5, 4.0, 0.002)


def _simulated(config, scenarios, with_constraints, robot, duration):
    return simulate_many(with_overrides(config, "simulation", duration=duration), scenarios, with_constraints, robot)


@pytest.mark.parametrize("case", ["as run", "goal reached", "diverging"])
@pytest.mark.parametrize("with_constraints", [False, True])
def test_a_longer_run_judged_at_a_horizon_is_the_run_of_that_duration(robot, wire_scenarios, with_constraints, case):
    # The safest config's rows at predicted poses and its prediction passes included: nothing a step does
    # may depend on the duration. "goal reached": a success test loose enough that scenario 0 passes it by
    # 0.2 s; "diverging": a joint-speed limit that the arm passes between 0.2 and 0.3 s.
    from safeqp_cli.config import load_config
    from safeqp_cli.scenario import Scenario

    config = load_config(SAFEST)
    scenarios = [Scenario(np.array(s["q0"]), np.array(s["goal"]), np.array(s["obstacles"]).reshape(-1, 3))
                 for s in wire_scenarios[:2]]
    reference = _simulated(config, scenarios, with_constraints, robot, 0.3)[0]
    if case == "goal reached":
        config = with_overrides(config, "scenarios", success_tolerance=float(reference.goal_error[85:101].max()),
                                success_velocity=100.0)
    if case == "diverging":
        speed = np.abs(reference.dq).max(axis=1)  # the loop stops at k when |dq_k+1| passes the limit
        assert speed[102:].max() > speed[:102].max()  # the arm is still speeding up after 0.2 s
        config = with_overrides(config, "simulation", max_joint_velocity=float(speed[:102].max()) * (1 + 1e-9))
    long = _simulated(config, scenarios, with_constraints, robot, 0.3)
    for horizon in (0.2, 0.26):
        short = _simulated(config, scenarios, with_constraints, robot, horizon)
        for judged, alone in zip(judged_at(long, with_overrides(config, "simulation", duration=0.3), horizon), short):
            assert judged.arrays.keys() == alone.arrays.keys()
            for name in alone.arrays:
                np.testing.assert_array_equal(judged[name], alone[name], err_msg=name, strict=True)
            assert (judged.status, judged.message, judged.goal_reached) == (alone.status, alone.message,
                                                                            alone.goal_reached)
    # Each case does what it is named for, so that the checks above compared it.
    outcome = (long[0].status, truncated(long[0], 101, config.scenarios.success_tolerance,
                                         config.scenarios.success_velocity,
                                         config.scenarios.success_samples).goal_reached)
    assert outcome == {"as run": ("completed", False), "goal reached": ("completed", True),
                       "diverging": ("diverged", False)}[case]


def _random_goal_trace(rng, samples: int, diverged_after: int | None) -> Trace:
    """A trace whose end point drifts in and out of the success condition (within 1 cm, approaching at
    most 1 cm/s), with NaN after ``diverged_after`` as the loop leaves a diverged trace."""
    trace = Trace.allocate(samples, 6, 1, 6)
    trace.t[:] = np.arange(samples) * 0.002
    trace.goal_error[:] = np.abs(0.01 + 0.006 * np.cumsum(rng.standard_normal(samples)) / np.sqrt(samples))
    trace.goal_velocity[:] = 0.008 + 0.004 * rng.standard_normal(samples)
    if diverged_after is not None:
        for name in ("t", "goal_error", "goal_velocity"):
            trace.arrays[name][diverged_after + 1:] = np.nan
        trace.status = "diverged"
    return trace


@pytest.mark.parametrize("diverged_after", [None, 140])
def test_goals_by_horizon_is_the_success_test_of_the_trace_judged_at_every_sample(rng, diverged_after):
    config = Config()  # success: 10 samples within 1 cm, approaching at most 1 cm/s
    sc = config.scenarios
    for _ in range(20):
        trace = _random_goal_trace(rng, 200, diverged_after)
        curve = goals_by_horizon(trace, config)
        expected = [truncated(trace, k + 1, sc.success_tolerance, sc.success_velocity, sc.success_samples).goal_reached
                    for k in range(trace.samples)]
        assert curve.tolist() == expected
    assert curve.dtype == bool and not curve[:sc.success_samples - 1].any()
    # The random walks do reach and leave the goal: the check above compared both outcomes.
    assert 0 < np.mean([goals_by_horizon(_random_goal_trace(rng, 200, None), config).mean() for _ in range(20)]) < 1


def test_horizon_curves_sum_the_sets_of_a_label_and_refuse_other_time_grids(rng):
    config = with_overrides(Config(), "simulation", duration=0.398)  # 200 samples
    first = [_random_goal_trace(rng, 200, None) for _ in range(3)]
    second = [_random_goal_trace(rng, 200, 150) for _ in range(2)]
    curve = horizon_curve("paper", [("a.h5", first, config), ("b.h5", second, config)])
    assert (curve.label, curve.files, curve.scenarios) == ("paper", ("a.h5", "b.h5"), 5)
    np.testing.assert_array_equal(curve.goals, sum(goals_by_horizon(t, config).astype(int) for t in first + second))
    np.testing.assert_allclose(curve.t, np.arange(200) * 0.002)
    assert curve.at(0.2) == curve.goals[100] and curve.at(0.2009) == curve.goals[100]
    other = with_overrides(config, "simulation", duration=0.2)
    with pytest.raises(ValueError, match="paper: cannot be summed: runs of different time steps or durations.*"
                                         "b.h5 \\(dt 0.002 s, 0.2 s\\)"):
        horizon_curve("paper", [("a.h5", first, config), ("b.h5", first, other)])
    # Two labels, each on a grid of its own: their curves could not be set against each other.
    with pytest.raises(ValueError, match="the curves cannot be compared: .*c.h5 \\(dt 0.002 s, 0.2 s\\)"):
        horizon_curves({"paper": [("a.h5", first, config)], "safest": [("c.h5", first, other)]})
    assert [c.label for c in horizon_curves({"paper": [("a.h5", first, config)],
                                             "safest": [("c.h5", second, config)]})] == ["paper", "safest"]
    # The table: goals at each whole second with a goal, then the end; differences to the first curve.
    late = HorizonCurve("late", ("c.h5",), 4, np.arange(5) * 1.0, np.array([0, 0, 1, 3, 2]))
    early = HorizonCurve("early", ("d.h5",), 4, np.arange(5) * 1.0, np.array([0, 1, 2, 4, 4]))
    assert table_horizons([late, early]) == [1.0, 2.0, 3.0, 4.0]
    assert horizon_table([late, early], [2.0, 4.0]) == (
        ["run", "scenarios", "goals at 2 s", "goals at 4 s"],
        [["late", "4", "1", "2"], ["early", "4", "2 (+1)", "4 (+2)"]])
