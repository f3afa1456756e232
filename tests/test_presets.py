"""The robot presets configs/ur5.yaml and configs/panda.yaml (example-robot-data URDFs) from search to traces.

One short study per arm (module-scoped): two scenarios found with the preset's search, simulated in both
arms. What the issue asks of a second robot: the URDF's torque limits are applied and never exceeded,
locked joints are not in q, the starts lie inside the joint position limits, and the paper's pipeline
runs unchanged on it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safeqp_cli import load_config, load_robot, simulate_many
from safeqp_cli.config import with_overrides
from safeqp_cli.scenarios import search_scenarios, start_bounds

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
#: (preset, joints in q, torque limits of the URDF [N m])
PRESETS = {
    "ur5": (6, [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]),
    "panda": (7, [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]),
}
DURATION = 5.0  # [s] of each scenario, the paper's: shorter ones fail the success test far more often
COUNT = 1  # scenarios per preset
#: Share of the URDF's torque limits in the run whose limits bind (the presets' controller stays below them).
TIGHT = 0.2


@pytest.fixture(scope="module", params=sorted(PRESETS))
def study(request):
    config = load_config(CONFIGS / f"{request.param}.yaml")
    config = with_overrides(with_overrides(config, "simulation", duration=DURATION), "scenarios", count=COUNT)
    robot = load_robot(config.robot)
    sset = search_scenarios(config)
    arms = {arm: simulate_many(config, sset.scenarios, with_constraints=arm == "with", robot=robot)
            for arm in ("without", "with")}
    tight = with_overrides(config, "robot", torque_limit=tuple(TIGHT * robot.torque_limit))
    tight_robot = load_robot(tight.robot)
    arms["tight"] = simulate_many(tight, sset.scenarios, with_constraints=True, robot=tight_robot)
    return request.param, config, robot, sset, arms, tight_robot


def test_preset_loads_the_urdfs_limits_and_locks_the_fingers(study):
    name, config, robot, _, arms, _ = study
    joints, efforts = PRESETS[name]
    assert config.robot.urdf.startswith("package://example-robot-data/")
    assert robot.nv == robot.model.nq == joints and robot.torque_limit.tolist() == efforts
    assert not any("finger" in robot.model.names[j] for j in range(1, robot.model.njoints))
    for traces in arms.values():
        assert all(t.q.shape[1] == joints for t in traces)  # locked joints are absent from q


def test_starts_lie_inside_the_position_limits(study):
    _, config, robot, sset, _, _ = study
    lower, upper = start_bounds(robot, config.scenarios.joint_range)
    assert np.all(lower >= robot.model.lowerPositionLimit) and np.all(upper <= robot.model.upperPositionLimit)
    for scenario in sset.scenarios:
        assert np.all(scenario.q0 >= lower) and np.all(scenario.q0 <= upper)


def test_per_joint_torque_limits_are_never_exceeded(study):
    """The URDF's limits hold in both arms; at TIGHT x those limits, which bind, every joint stays within its own."""
    _, _, robot, _, arms, tight_robot = study
    for arm, traces in arms.items():
        limit = tight_robot.torque_limit if arm == "tight" else robot.torque_limit
        for t in traces:
            assert t.status == "completed"
            assert np.all(np.abs(t.tau) <= limit) and np.all(np.abs(t.tau_des) <= limit)
    saturated = np.any([np.abs(t.tau_des) == tight_robot.torque_limit for t in arms["tight"]], axis=(0, 1))
    assert saturated.any()  # a limit binds: the check is not vacuous


def test_the_search_places_the_human_on_the_free_motion_and_the_robot_meets_it(study):
    _, _, _, sset, arms, _ = study
    assert len(sset.scenarios) == COUNT
    touched = [bool(np.isfinite(t.contact_force).any()) for t in arms["without"]]
    assert all(touched)  # the obstacle sits on the unconstrained path
