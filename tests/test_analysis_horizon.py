"""analysis/horizon.py: a run judged at an earlier horizon is the run of that duration, bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safeqp_cli.analysis.horizon import horizon_samples, judged_at
from safeqp_cli.config import Config, with_overrides
from safeqp_cli.simulation import simulate_many


SAFEST = Path(__file__).resolve().parent.parent / "configs" / "safest.yaml"


def test_horizon_samples_counts_the_samples_up_to_the_horizon_and_refuses_the_others():
    paper = Config()  # dt = 2 ms, 5 s
    assert horizon_samples(paper, 5.0) == 2501 and horizon_samples(paper, 0.002) == 2
    assert horizon_samples(with_overrides(paper, "simulation", dt=0.0005), 1.0) == 2001
    for seconds, message in ((0.0, "must be positive"), (-1.0, "must be positive"),
                             (1.001, "not a whole number of the run's time steps \\(dt = 0.002 s\\)"),
                             (5.002, "beyond the run's simulated 5 s")):
        with pytest.raises(ValueError, match=message):
            horizon_samples(paper, seconds)


@pytest.mark.parametrize("with_constraints", [False, True])
def test_a_longer_run_judged_at_a_horizon_is_the_run_of_that_duration(robot, wire_scenarios, with_constraints):
    # The safest config's rows at predicted poses and its prediction passes included: nothing a step does
    # may depend on the duration.
    from safeqp_cli.config import load_config
    from safeqp_cli.scenario import Scenario

    base = load_config(SAFEST)
    scenarios = [Scenario(np.array(s["q0"]), np.array(s["goal"]), np.array(s["obstacles"]).reshape(-1, 3))
                 for s in wire_scenarios[:2]]
    long = simulate_many(with_overrides(base, "simulation", duration=0.3), scenarios, with_constraints, robot)
    short_config = with_overrides(base, "simulation", duration=0.2)
    short = simulate_many(short_config, scenarios, with_constraints, robot)
    for judged, alone in zip(judged_at(long, short_config, 0.2), short):
        assert judged.arrays.keys() == alone.arrays.keys()
        for name in alone.arrays:
            np.testing.assert_array_equal(judged[name], alone[name], err_msg=name, strict=True)
        assert (judged.status, judged.goal_reached) == (alone.status, alone.goal_reached)
