"""tasks.py: the controller's tasks and their QP objective terms; the posture and orientation tasks in closed loop."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from safeqp_cli import Config, Scenario, load_config, load_robot, simulate
from safeqp_cli.config import OrientationTaskConfig, PostureTaskConfig, TaskConfig, with_overrides
from safeqp_cli.qp import objective_qp, task_objective
from safeqp_cli.robot import RobotModelError, compute_state
from safeqp_cli.safety import ConstraintRows
from safeqp_cli.tasks import (
    TASK_TYPES,
    EndPointNullSpace,
    EndPointTask,
    OrientationTask,
    PostureTask,
    TaskContext,
    build_tasks,
    end_point_rotation,
    task_start,
)

EPS = 0.01  # the paper's regularization
#: Entries of the projectors are O(1): a few roundings of a 3 x 6 SVD and of 6 x 6 products.
PROJECTOR_TOL = 1e-13
#: Torques ~1e2 N m through products with entries up to ~1e2 (M^-1 in folded poses): relative 1e-13 [N m].
TORQUE_TOL = 1e-10
#: End-point acceleration of a torque difference, J M^-1 entries up to ~1e2 m/s^2 per N m [m/s^2].
ACCELERATION_TOL = 1e-10
#: Finite-difference step [s] of the orientation error along a joint velocity, and the error it leaves: the
#: first-order model e(t + h) = e(t) - h J_w dq is off by O(h^2 |J_w dq|^2) ~ 1e-10 rad at |J_w dq| ~ 3 rad/s.
FD_STEP = 1e-5
FD_TOL = 1e-8


def _context(robot, data, q, dq, tau_star, start_q=None) -> TaskContext:
    state = compute_state(robot, data, q, dq)
    start = task_start(robot, data, q if start_q is None else start_q)
    return TaskContext(state, end_point_rotation(robot, data, q), tau_star, EPS, start)


def _minimizer(tasks, context) -> np.ndarray:
    return objective_qp(task_objective(tasks, context), ConstraintRows.empty(len(context.tau_star), "torque")
                        ).unconstrained_minimizer()


def test_end_point_task_is_the_papers_term(robot, data, rng, random_state):
    """The end-point task alone is ||tau* - tau||^2 + eps ||tau||^2 (H = 2 (1 + eps) I kept as the float, c = -2 tau*),
    and its QP's minimiser is tau*/(1 + eps) bit for bit (the closed form of today's QP)."""
    task = EndPointTask(EPS)
    for _ in range(20):
        context = _context(robot, data, *random_state(), rng.normal(0.0, 150.0, 6))
        hessian, c = task_objective((task,), context)
        assert hessian == 2.0 * (1.0 + EPS) and not isinstance(hessian, np.ndarray)
        assert c.tobytes() == (-2.0 * context.tau_star).tobytes()
        assert _minimizer((task,), context).tobytes() == (context.tau_star / (1.0 + EPS)).tobytes()


def test_null_space_projectors(robot, data, random_state, rng):
    """P is the orthogonal projector onto the torques that do not accelerate the end point (symmetric, idempotent,
    J M^-1 P = 0, rank n - 3 off singularities); N^T is dynamically consistent: J M^-1 N^T = 0, N^T J^T = 0,
    P N^T = N^T, and M^-1 (tau - N^T tau) is M-orthogonal to every joint velocity that does not move the end point."""
    for _ in range(20):
        state = compute_state(robot, data, *random_state())
        space = EndPointNullSpace.at(state)
        p, acc = space.projector, space.acceleration
        np.testing.assert_array_equal(acc, state.point_jacobians[-1] @ state.mass_matrix_inv)
        np.testing.assert_allclose(p, p.T, rtol=0, atol=PROJECTOR_TOL)
        np.testing.assert_allclose(p @ p, p, rtol=0, atol=PROJECTOR_TOL)
        assert round(np.trace(p)) == 3
        np.testing.assert_allclose(acc @ p / np.abs(acc).max(), 0.0, rtol=0, atol=PROJECTOR_TOL)
        tau = rng.normal(0.0, 100.0, 6)
        consistent = space.consistent(tau)
        np.testing.assert_allclose(acc @ consistent, 0.0, rtol=0, atol=ACCELERATION_TOL)
        np.testing.assert_allclose(space.consistent(space.jacobian.T @ rng.normal(0.0, 100.0, 3)), 0.0, rtol=0,
                                   atol=TORQUE_TOL)
        np.testing.assert_allclose(p @ consistent, consistent, rtol=0, atol=TORQUE_TOL)
        still = np.linalg.svd(space.jacobian)[2][3:]  # joint velocities with J v = 0, (3, n)
        removed = state.mass_matrix_inv @ (tau - consistent)
        np.testing.assert_allclose(still @ state.mass_matrix @ removed, 0.0, rtol=0, atol=TORQUE_TOL)


def test_null_space_at_a_singular_end_point(robot, data):
    """Stretched straight up (q = 0) every x joint moves the end point along y and no z joint moves it: J has rank 1,
    P keeps the torques of the lost directions too (rank n - 1) and everything stays finite (no division by the
    vanishing singular values)."""
    state = compute_state(robot, data, np.zeros(6), np.zeros(6))
    assert np.linalg.matrix_rank(state.point_jacobians[-1]) == 1
    space = EndPointNullSpace.at(state)
    assert np.all(np.isfinite(space.projector)) and np.all(np.isfinite(space.inertia))
    assert round(np.trace(space.projector)) == 5
    tau = np.arange(6.0) - 2.5
    np.testing.assert_allclose(space.acceleration @ space.consistent(tau), 0.0, rtol=0, atol=ACCELERATION_TOL)


def test_added_tasks_leave_the_end_point_acceleration(robot, data, rng, random_state):
    """With a posture and an orientation task the unconstrained optimum is tau_0 + sum_i w_i N^T tau_i /
    (1 + eps + sum_i w_i) (docs/method.md), whose end-point acceleration is exactly that of tau_0 = tau*/(1 + eps)."""
    posture = PostureTask(PostureTaskConfig(stiffness=50.0, damping=2.0, weight=2.0), 6)
    orientation = OrientationTask(OrientationTaskConfig(stiffness=30.0, damping=1.0, weight=3.0))
    tasks = (EndPointTask(EPS), posture, orientation)
    for _ in range(20):
        q, dq = random_state()
        context = _context(robot, data, q, dq, rng.normal(0.0, 100.0, 6), start_q=q + rng.normal(0.0, 0.3, 6))
        x, space = _minimizer(tasks, context), context.null_space
        expected = context.end_point_optimum + (
            2.0 * space.consistent(posture.torque(context)) + 3.0 * space.consistent(orientation.torque(context))
        ) / (1.0 + EPS + 5.0)
        np.testing.assert_allclose(x, expected, rtol=0, atol=TORQUE_TOL)
        assert np.abs(x - context.end_point_optimum).max() > 1.0  # the tasks do change the torque
        np.testing.assert_allclose(space.acceleration @ (x - context.end_point_optimum), 0.0, rtol=0,
                                   atol=ACCELERATION_TOL)


def test_posture_torque(robot, data, rng, random_state):
    """tau_p = K_p (q_n - q) - D_p dq, q_n the start configuration by default or the configured one."""
    q, dq = random_state()
    start = q + rng.normal(0.0, 0.5, 6)
    context = _context(robot, data, q, dq, np.zeros(6), start_q=start)
    task = PostureTask(PostureTaskConfig(stiffness=40.0, damping=3.0), 6)
    np.testing.assert_allclose(task.torque(context), 40.0 * (start - q) - 3.0 * dq, rtol=0, atol=1e-12)
    nominal = tuple(rng.uniform(-1.0, 1.0, 6))
    task = PostureTask(PostureTaskConfig(stiffness=40.0, nominal=nominal), 6)
    np.testing.assert_allclose(task.torque(context), 40.0 * (np.array(nominal) - q), rtol=0, atol=1e-12)


def test_a_nominal_configuration_must_fit_the_robot(robot):
    """A posture nominal with the wrong number of joints is an error naming its key."""
    config = with_overrides(Config(), "controller", tasks=[{"type": "posture", "nominal": [0.0] * 5}])
    with pytest.raises(RobotModelError, match=r"controller\.tasks\.0\.nominal: 5 values given, but the robot has 6"):
        build_tasks(config, robot)


def test_orientation_error_is_the_world_rotation_vector(robot, data, rng, random_state):
    """e = log3(R_d R^T) is the rotation vector in world axes that turns R into R_d: for R_d = exp3(e0) R it is e0;
    a configured rpy is R_d = Rz(yaw) Ry(pitch) Rx(roll) (the URDF convention)."""
    for _ in range(10):
        q, dq = random_state()
        context = _context(robot, data, q, dq, np.zeros(6))
        e0 = rng.normal(0.0, 0.5, 3)
        rpy = tuple(pin.rpy.matrixToRpy(pin.exp3(e0) @ context.rotation))
        task = OrientationTask(OrientationTaskConfig(rpy=rpy))
        np.testing.assert_allclose(task.error(context), e0, rtol=0, atol=1e-12)
    roll, pitch, yaw = 0.3, -0.2, 1.1
    rz, ry, rx = (pin.exp3(angle * axis) for angle, axis in ((yaw, np.eye(3)[2]), (pitch, np.eye(3)[1]),
                                                             (roll, np.eye(3)[0])))
    np.testing.assert_allclose(OrientationTask(OrientationTaskConfig(rpy=(roll, pitch, yaw))).desired, rz @ ry @ rx,
                               rtol=0, atol=1e-15)
    # Held at the start by default: R_0 R^T is I up to rounding.
    np.testing.assert_allclose(OrientationTask(OrientationTaskConfig()).error(context), 0.0, rtol=0, atol=1e-15)


def test_orientation_error_moves_against_the_frames_angular_velocity(robot, data, random_state):
    """Finite differences: held at R_d = R(q), moving the joints by h dq changes e by -h J_w dq, J_w the angular rows
    of the end-effector's LOCAL_WORLD_ALIGNED Jacobian (world axes). A LOCAL Jacobian or R^T R_d would fail this."""
    for _ in range(10):
        q, dq = random_state(speed=1.0)
        context = _context(robot, data, q, dq, np.zeros(6))
        task = OrientationTask(OrientationTaskConfig())
        moved = _context(robot, data, q + FD_STEP * dq, dq, np.zeros(6), start_q=q)
        change = task.error(moved) - task.error(context)
        np.testing.assert_allclose(change, -FD_STEP * context.state.ee_angular_jacobian @ dq, rtol=0, atol=FD_TOL)


def test_orientation_torque(robot, data, rng, random_state):
    """tau_o = J_w^T (K_o e - D_o J_w dq)."""
    q, dq = random_state()
    context = _context(robot, data, q, dq, np.zeros(6), start_q=q + rng.normal(0.0, 0.2, 6))
    task = OrientationTask(OrientationTaskConfig(stiffness=30.0, damping=2.0))
    angular = context.state.ee_angular_jacobian
    expected = angular.T @ (30.0 * task.error(context) - 2.0 * angular @ dq)
    assert np.linalg.norm(task.error(context)) > 0.05
    np.testing.assert_allclose(task.torque(context), expected, rtol=0, atol=1e-12)


def test_tasks_come_from_the_config_in_order(robot):
    """build_tasks: the end-point task first, then controller.tasks in their order; every task type of the config
    has a factory."""
    assert set(TASK_TYPES) == {entry.model_fields["type"].default for entry in TaskConfig.__origin__.__args__}
    config = with_overrides(Config(), "controller", tasks=[{"type": "orientation"}, {"type": "posture"}])
    assert [type(t) for t in build_tasks(config, robot)] == [EndPointTask, OrientationTask, PostureTask]
    assert [type(t) for t in build_tasks(Config(), robot)] == [EndPointTask]


# ----------------------------------------------------------------------------- closed loop


@dataclass(frozen=True)
class Reach:
    """A reaching motion of a redundant arm: its config (robot and controller), start q0 [rad], end-point goal [m],
    the posture task, and the null-space drift with the task / without it that the reach may reach at most.

    Another robot is another entry of REACHES (its config, a reach within its workspace).
    """

    config: Config
    q0: tuple[float, ...]
    goal: tuple[float, float, float]
    posture: PostureTaskConfig
    drift_ratio: float


PRESETS = Path(__file__).resolve().parent.parent / "configs"
#: Each arm has a null space for the 3-D point task: 3-D for the 6-DoF arms, 4-D for the Panda. Every reach
#: settles within the paper's success test with and without the posture task. Drift bounds over the measured
#: ratios: the paper's arm 0.19 (0.069 rad against 0.373 rad; the default K_p = 20 N m/rad gives 0.33), the UR5
#: 0.21 (scenario 1 of make robots' UR5 set), the Panda 0.34 (scenario 5 of its set, the preset's K_p = 20).
REACHES = [
    pytest.param(Reach(Config(), (-1.663, 1.899, 2.308, -2.333, -0.207, -1.4), (-0.127, 0.556, 0.733),
                       PostureTaskConfig(stiffness=50.0), 0.3), id="paper-6dof"),
    pytest.param(Reach(load_config(PRESETS / "ur5.yaml"), (2.8944, -0.8302, 1.7221, 2.6996, 2.8762, -3.0074),
                       (0.1304, -0.5444, 0.3701), PostureTaskConfig(stiffness=50.0), 0.3), id="ur5"),
    pytest.param(Reach(load_config(PRESETS / "panda.yaml"), (-2.3289, 1.7116, 1.3379, -1.8677, -0.7764, 1.7203,
                                                              -1.0837), (-0.7923, -0.2454, 0.261),
                       PostureTaskConfig(stiffness=20.0), 0.45), id="panda-7dof"),
]


def _null_space_drift(robot, trace, q0) -> np.ndarray:
    """|(I - J^+ J)(q_k - q0)| [rad] at every 25th sample: the joints' displacement from the start that the end
    point, to first order, does not see (J: the end point's LOCAL_WORLD_ALIGNED linear rows at q_k)."""
    data = robot.create_data()
    drift = []
    for k in range(0, trace.samples, 25):
        jacobian = compute_state(robot, data, trace.q[k], trace.dq[k], wire=False).point_jacobians[-1]
        drift.append(np.linalg.norm((np.eye(robot.nv) - np.linalg.pinv(jacobian) @ jacobian) @ (trace.q[k] - q0)))
    return np.array(drift)


@pytest.mark.parametrize("reach", REACHES)
def test_posture_task_holds_the_null_space_of_a_reach(reach):
    """Over 5 s of a reach the end point meets the paper's success test (last 10 samples within 1 cm, at most
    1 cm/s toward the goal) with the posture task, and the arm's null-space drift from its start stays below
    ``drift_ratio`` of the drift without it, which grows until the end (the null space is left to itself)."""
    base = with_overrides(reach.config, "controller", tasks=[])
    robot = load_robot(base.robot)
    scenario = Scenario(reach.q0, reach.goal)
    free = simulate(base, scenario, False, robot=robot)
    held = simulate(with_overrides(base, "controller", tasks=[reach.posture]), scenario, False, robot=robot)
    assert held.status == "completed" and held.goal_reached
    loose, kept = _null_space_drift(robot, free, np.array(reach.q0)), _null_space_drift(robot, held, np.array(reach.q0))
    assert loose.argmax() == len(loose) - 1, "without the task the drift should still grow at the end"
    assert kept.max() <= reach.drift_ratio * loose.max()
    assert kept[-1] < kept.max()  # and the posture task is pulling it back


#: A 0.5 m reach from a generic pose of the paper's arm (both arms meet the success test).
ORIENTATION_Q0 = (-1.863, -1.493, 1.573, -1.38, -0.093, 3.021)
ORIENTATION_GOAL = (0.831, -0.155, 0.67)
#: Orientation error [rad]: the paper's controller lets the frame turn by 0.47 rad on this reach (measured); held by
#: the task at most 0.054 rad (measured), and 0.0062 rad at the end, where the error is that of the 1 % of gravity
#: the end-point task's eps leaves uncompensated.
FREE_TURN = 0.3
HELD_TURN = 0.1
HELD_END = 0.02


def test_orientation_task_holds_the_end_effector_orientation(robot):
    """Over 5 s of a reach the orientation task holds the end-effector frame near its start orientation, which the
    paper's controller alone lets turn, and the error decays; the end point still meets the success test."""
    scenario = Scenario(ORIENTATION_Q0, ORIENTATION_GOAL)
    config = with_overrides(Config(), "controller", tasks=[{"type": "orientation"}])
    data = robot.create_data()
    start = end_point_rotation(robot, data, np.array(ORIENTATION_Q0))

    def turn(trace):
        return np.array([np.linalg.norm(pin.log3(start @ end_point_rotation(robot, data, trace.q[k]).T))
                         for k in range(0, trace.samples, 25)])

    free, held = simulate(Config(), scenario, False, robot=robot), simulate(config, scenario, False, robot=robot)
    assert held.goal_reached
    assert turn(free).max() > FREE_TURN
    held_turn = turn(held)
    assert held_turn.max() < HELD_TURN and held_turn[-1] < HELD_END
